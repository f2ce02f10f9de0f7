/* batch_select.c: candidate enumeration, the IG selection rule with a
 * per-stimulus floor and cap, and random batches (rules in batch_select.h). */
#include "batch_select.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xrng.h"
#include "xstr.h"

void select_default_settings(SelectSettings *s)
{
    s->full_limit = 2000000;
    s->random_candidates = 100000;
    s->min_share = 0.25;
    s->max_share = 3.0;
}

uint64_t select_num_triplets(int n)
{
    if (n < 3)
        return 0;
    uint64_t u = (uint64_t)n;
    return u * (u - 1) * (u - 2) / 6;
}

static void sort3(int *a, int *b, int *c)
{
    int t;
    if (*a > *b) { t = *a; *a = *b; *b = t; }
    if (*b > *c) { t = *b; *b = *c; *c = t; }
    if (*a > *b) { t = *a; *a = *b; *b = t; }
}

uint64_t select_rank(int a, int b, int c)
{
    sort3(&a, &b, &c);
    uint64_t C = (uint64_t)c, B = (uint64_t)b;
    return (C * (C - 1) * (C - 2)) / 6 + (B * (B - 1)) / 2 + (uint64_t)a;
}

/* ---- a small open-addressing set of uint64 (value+1 stored, 0 = empty) ---- */
typedef struct {
    uint64_t *slot;
    size_t cap, len;
} USet;

static uint64_t mix(uint64_t x)
{
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdULL;
    x ^= x >> 33;
    return x;
}

static int uset_init(USet *s, size_t expect)
{
    s->cap = 16;
    while (s->cap < 2 * expect + 16)
        s->cap <<= 1;
    s->len = 0;
    s->slot = calloc(s->cap, sizeof *s->slot);
    return s->slot ? 0 : -1;
}

/* Returns 1 if added, 0 if present.  Never grows: callers size it. */
static int uset_add(USet *s, uint64_t v)
{
    size_t m = s->cap - 1, h = mix(v) & m;
    while (s->slot[h]) {
        if (s->slot[h] == v + 1)
            return 0;
        h = (h + 1) & m;
    }
    s->slot[h] = v + 1;
    s->len++;
    return 1;
}

static int uset_has(const USet *s, uint64_t v)
{
    size_t m = s->cap - 1, h = mix(v) & m;
    while (s->slot[h]) {
        if (s->slot[h] == v + 1)
            return 1;
        h = (h + 1) & m;
    }
    return 0;
}

static int check_asked(int n, const int *asked, size_t na, char **errmsg)
{
    for (size_t q = 0; q < na; q++) {
        int a = asked[3 * q], b = asked[3 * q + 1], c = asked[3 * q + 2];
        if (a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n || a == b || a == c || b == c) {
            put_err(errmsg, "batch selection: asked triplet %zu (%d,%d,%d) is not 3 distinct stimuli of [0,%d)",
                    q, a, b, c, n);
            return -1;
        }
    }
    return 0;
}

/* Every unasked triplet, in rank order. */
static int enumerate_unasked(int n, const int *asked, size_t na, int **abc_out, size_t *nc_out)
{
    uint64_t total = select_num_triplets(n);
    unsigned char *bits = calloc((size_t)(total / 8 + 1), 1);
    if (!bits)
        return -1;
    for (size_t q = 0; q < na; q++) {
        uint64_t r = select_rank(asked[3 * q], asked[3 * q + 1], asked[3 * q + 2]);
        bits[r >> 3] |= (unsigned char)(1u << (r & 7));
    }
    size_t cnt = 0;
    for (uint64_t r = 0; r < total; r++)
        cnt += !(bits[r >> 3] & (1u << (r & 7)));
    int *abc = malloc((cnt ? cnt : 1) * 3 * sizeof *abc);
    if (!abc) {
        free(bits);
        return -1;
    }
    size_t k = 0;
    uint64_t r = 0;
    for (int c = 2; c < n; c++)
        for (int b = 1; b < c; b++)
            for (int a = 0; a < b; a++, r++)
                if (!(bits[r >> 3] & (1u << (r & 7)))) {
                    abc[3 * k] = a;
                    abc[3 * k + 1] = b;
                    abc[3 * k + 2] = c;
                    k++;
                }
    free(bits);
    *abc_out = abc;
    *nc_out = k;
    return 0;
}

/* want distinct unasked triplets by rejection sampling (for large n). */
static int sample_unasked(int n, const int *asked, size_t na, size_t want, uint64_t seed,
                          int **abc_out, size_t *nc_out)
{
    int rc = -1;
    USet seen = {0}, got = {0};
    int *abc = NULL;
    uint64_t total = select_num_triplets(n);
    if (uset_init(&seen, na) < 0 || uset_init(&got, want) < 0)
        goto cleanup;
    for (size_t q = 0; q < na; q++)
        uset_add(&seen, select_rank(asked[3 * q], asked[3 * q + 1], asked[3 * q + 2]));
    uint64_t free_cnt = total - seen.len;
    if (want > free_cnt)
        want = (size_t)free_cnt;
    abc = malloc((want ? want : 1) * 3 * sizeof *abc);
    if (!abc)
        goto cleanup;
    Xrng r;
    xrng_seed(&r, seed);
    size_t k = 0;
    /* Attempts are bounded; with C(n,3) > full_limit and few asked triplets
     * nearly every draw is new. */
    for (uint64_t tries = 0; k < want && tries < 50 * (uint64_t)want + 1000; tries++) {
        int a = (int)xrng_below(&r, (uint64_t)n), b = (int)xrng_below(&r, (uint64_t)n),
            c = (int)xrng_below(&r, (uint64_t)n);
        if (a == b || a == c || b == c)
            continue;
        sort3(&a, &b, &c);
        uint64_t rk = select_rank(a, b, c);
        if (uset_has(&seen, rk) || !uset_add(&got, rk))
            continue;
        abc[3 * k] = a;
        abc[3 * k + 1] = b;
        abc[3 * k + 2] = c;
        k++;
    }
    *abc_out = abc;
    *nc_out = k;
    abc = NULL;
    rc = 0;
cleanup:
    free(seen.slot);
    free(got.slot);
    free(abc);
    return rc;
}

int select_candidates(int n, const int *asked, size_t na, const SelectSettings *s,
                      uint64_t seed, int **abc_out, size_t *nc_out, char **errmsg)
{
    SelectSettings st;
    if (s)
        st = *s;
    else
        select_default_settings(&st);
    *abc_out = NULL;
    *nc_out = 0;
    if (n < 3) {
        put_err(errmsg, "batch selection: need at least 3 stimuli (n=%d)", n);
        return -1;
    }
    if (check_asked(n, asked, na, errmsg) < 0)
        return -1;
    int rc = select_num_triplets(n) <= st.full_limit
                 ? enumerate_unasked(n, asked, na, abc_out, nc_out)
                 : sample_unasked(n, asked, na, st.random_candidates, seed, abc_out, nc_out);
    if (rc < 0)
        put_err(errmsg, "batch selection: out of memory");
    return rc;
}

int select_random(int n, const int *asked, size_t na, int batch_size, uint64_t seed,
                  int **abc_out, size_t *n_out, char **errmsg)
{
    *abc_out = NULL;
    *n_out = 0;
    if (n < 3 || batch_size < 0) {
        put_err(errmsg, "random batch: need n >= 3 and batch_size >= 0");
        return -1;
    }
    if (check_asked(n, asked, na, errmsg) < 0)
        return -1;
    SelectSettings st;
    select_default_settings(&st);
    int *abc = NULL;
    size_t nc = 0;
    if (select_num_triplets(n) <= st.full_limit) {
        if (enumerate_unasked(n, asked, na, &abc, &nc) < 0)
            goto oom;
        /* Partial Fisher-Yates: the first batch_size entries. */
        Xrng r;
        xrng_seed(&r, seed);
        size_t want = (size_t)batch_size < nc ? (size_t)batch_size : nc;
        for (size_t q = 0; q < want; q++) {
            size_t j = q + (size_t)xrng_below(&r, (uint64_t)(nc - q));
            for (int k = 0; k < 3; k++) {
                int t = abc[3 * q + k];
                abc[3 * q + k] = abc[3 * j + k];
                abc[3 * j + k] = t;
            }
        }
        nc = want;
    } else if (sample_unasked(n, asked, na, (size_t)batch_size, seed, &abc, &nc) < 0) {
        goto oom;
    }
    *abc_out = abc;
    *n_out = nc;
    return 0;
oom:
    put_err(errmsg, "random batch: out of memory");
    return -1;
}

/* ---- the selection rule ---- */

typedef struct {
    double ig;
    uint64_t rank;
    size_t idx;
} Ord;

static int ord_cmp(const void *x, const void *y)
{
    const Ord *a = x, *b = y;
    if (a->ig > b->ig)
        return -1;
    if (a->ig < b->ig)
        return 1;
    return a->rank < b->rank ? -1 : a->rank > b->rank;
}

int select_batch(int n, const int *abc, const double *ig, size_t nc, int batch_size,
                 const SelectSettings *s, size_t *chosen, size_t *nchosen, char **errmsg)
{
    int rc = -1;
    Ord *ord = NULL;
    int *cnt = NULL, *start = NULL, *fillp = NULL;
    size_t *memb = NULL, *ptr = NULL;
    unsigned char *taken = NULL;
    SelectSettings st;
    if (s)
        st = *s;
    else
        select_default_settings(&st);
    *nchosen = 0;
    if (n < 3 || batch_size < 0) {
        put_err(errmsg, "batch selection: need n >= 3 and batch_size >= 0");
        return -1;
    }
    if (check_asked(n, abc, nc, errmsg) < 0)
        return -1;
    size_t B = (size_t)batch_size < nc ? (size_t)batch_size : nc;
    if (B == 0)
        return 0;
    ord = malloc(nc * sizeof *ord);
    cnt = calloc((size_t)n, sizeof *cnt);
    start = calloc((size_t)n + 1, sizeof *start);
    fillp = calloc((size_t)n, sizeof *fillp);
    memb = malloc(3 * nc * sizeof *memb);
    ptr = calloc((size_t)n, sizeof *ptr);
    taken = calloc(nc, 1);
    if (!ord || !cnt || !start || !fillp || !memb || !ptr || !taken) {
        put_err(errmsg, "batch selection: out of memory");
        goto cleanup;
    }
    for (size_t q = 0; q < nc; q++) {
        ord[q].ig = isfinite(ig[q]) ? ig[q] : -INFINITY;
        ord[q].rank = select_rank(abc[3 * q], abc[3 * q + 1], abc[3 * q + 2]);
        ord[q].idx = q;
    }
    qsort(ord, nc, sizeof *ord, ord_cmp);
    /* For each stimulus, its candidates as positions into ord (IG order). */
    for (size_t q = 0; q < nc; q++)
        for (int k = 0; k < 3; k++)
            start[abc[3 * q + k] + 1]++;
    for (int i = 0; i < n; i++)
        start[i + 1] += start[i];
    for (size_t o = 0; o < nc; o++) {
        const int *t = abc + 3 * ord[o].idx;
        for (int k = 0; k < 3; k++)
            memb[start[t[k]] + fillp[t[k]]++] = o;
    }
    double fair = 3.0 * (double)B / n;
    /* In double first: a huge max_share means "no cap", not an overflow. */
    double fq = ceil(st.min_share * fair), cq = ceil(st.max_share * fair);
    int floor_q = fq > 3.0 * B ? (int)(3 * B) : (fq < 0 ? 0 : (int)fq);
    int cap_q = cq > 3.0 * B ? (int)(3 * B) : (int)cq;
    if (cap_q < floor_q)
        cap_q = floor_q;
    if (cap_q < 1)
        cap_q = 1;
    size_t got = 0;
#define TRIP(o) (abc + 3 * ord[(o)].idx)
#define UNDER_CAP(t) (cnt[(t)[0]] < cap_q && cnt[(t)[1]] < cap_q && cnt[(t)[2]] < cap_q)
#define TAKE(o)                                     \
    do {                                            \
        const int *t_ = TRIP(o);                    \
        taken[o] = 1;                               \
        cnt[t_[0]]++;                               \
        cnt[t_[1]]++;                               \
        cnt[t_[2]]++;                               \
        got++;                                      \
    } while (0)
    /* 1. floor, round-robin */
    int progress = 1;
    while (got < B && progress) {
        progress = 0;
        for (int i = 0; i < n && got < B; i++) {
            if (cnt[i] >= floor_q)
                continue;
            size_t end = (size_t)start[i + 1] - (size_t)start[i];
            while (ptr[i] < end) {
                size_t o = memb[start[i] + ptr[i]++];
                if (!taken[o] && UNDER_CAP(TRIP(o))) {
                    TAKE(o);
                    progress = 1;
                    break;
                }
            }
        }
    }
    /* 2. by IG under the cap; 3. by IG regardless */
    for (int pass = 0; pass < 2 && got < B; pass++)
        for (size_t o = 0; o < nc && got < B; o++)
            if (!taken[o] && (pass == 1 || UNDER_CAP(TRIP(o))))
                TAKE(o);
#undef TRIP
#undef UNDER_CAP
#undef TAKE
    size_t k = 0;
    for (size_t o = 0; o < nc && k < got; o++)
        if (taken[o])
            chosen[k++] = ord[o].idx;
    *nchosen = k;
    rc = 0;
cleanup:
    free(ord);
    free(cnt);
    free(start);
    free(fillp);
    free(memb);
    free(ptr);
    free(taken);
    return rc;
}
