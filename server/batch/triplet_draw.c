/* triplet_draw.c: uniform triplet draws (see triplet_draw.h). */
#include "triplet_draw.h"

#include <stdlib.h>
#include <string.h>

#include "util.h"

static int64_t choose(int64_t n, int k)
{
    if (n < k)
        return 0;
    if (k == 1)
        return n;
    if (k == 2)
        return n * (n - 1) / 2;
    return n * (n - 1) * (n - 2) / 6;
}

int64_t triplet_rank(int N, int a, int b, int c)
{
    /* Lexicographic rank: triplets with a smaller first element, then with
     * first a and a smaller second element, then with first a, second b. */
    return (choose(N, 3) - choose(N - a, 3)) + (choose(N - a - 1, 2) - choose(N - b, 2)) +
           (c - b - 1);
}

void triplet_unrank(int N, int64_t r, int *a, int *b, int *c)
{
    int x = 0;
    while (r >= choose(N - x - 1, 2)) {
        r -= choose(N - x - 1, 2);
        x++;
    }
    int y = x + 1;
    while (r >= N - y - 1) {
        r -= N - y - 1;
        y++;
    }
    *a = x;
    *b = y;
    *c = y + 1 + (int)r;
}

static int cmp_i64(const void *p, const void *q)
{
    int64_t a = *(const int64_t *)p, b = *(const int64_t *)q;
    return (a > b) - (a < b);
}

static int in_sorted(const int64_t *v, size_t n, int64_t x)
{
    return bsearch(&x, v, n, sizeof *v, cmp_i64) != NULL;
}

/* Uniform sample of k of the n values v[] (partial Fisher-Yates, in place):
 * the sample ends up in v[0..k-1]. */
static void partial_shuffle(Xrng *rng, int64_t *v, int64_t n, int64_t k)
{
    for (int64_t i = 0; i < k; i++) {
        int64_t j = i + (int64_t)xrng_below_exact(rng, (uint64_t)(n - i));
        int64_t t = v[i];
        v[i] = v[j];
        v[j] = t;
    }
}

int triplets_draw(uint64_t seed, int N, int n, const int (*asked)[3], int n_asked, int (*out)[3])
{
    Xrng rng;
    xrng_seed(&rng, seed);
    int64_t total = choose(N, 3);
    if (n > total)
        n = (int)total;
    int64_t *seen = malloc(((size_t)n_asked + 1) * sizeof *seen);
    int64_t *pick = NULL, *pool = NULL;
    int result = -1;
    if (!seen)
        goto cleanup;
    size_t n_seen = 0;
    for (int i = 0; i < n_asked; i++)
        seen[n_seen++] = triplet_rank(N, asked[i][0], asked[i][1], asked[i][2]);
    qsort(seen, n_seen, sizeof *seen, cmp_i64);
    size_t u = 0; /* deduplicate */
    for (size_t i = 0; i < n_seen; i++)
        if (!u || seen[u - 1] != seen[i])
            seen[u++] = seen[i];
    n_seen = u;
    int64_t unseen = total - (int64_t)n_seen;
    pick = malloc(((size_t)n + 1) * sizeof *pick);
    if (!pick)
        goto cleanup;
    int64_t got = 0;
    if (unseen >= 4 * (int64_t)n && total > 4000000) {
        /* Huge space, plenty unseen: rejection sampling (expected < 4/3 draws
         * each); duplicates among the draws are removed by sorting, then redrawn. */
        while (got < n) {
            while (got < n) {
                int64_t r = (int64_t)xrng_below_exact(&rng, (uint64_t)total);
                if (!in_sorted(seen, n_seen, r))
                    pick[got++] = r;
            }
            qsort(pick, (size_t)got, sizeof *pick, cmp_i64);
            int64_t w = 0;
            for (int64_t i = 0; i < got; i++)
                if (!w || pick[w - 1] != pick[i])
                    pick[w++] = pick[i];
            got = w;
        }
    } else {
        /* Enumerate the unseen ranks, then sample; top up from the seen ones. */
        pool = malloc(((size_t)(unseen > (int64_t)n_seen ? unseen : (int64_t)n_seen) + 1) * sizeof *pool);
        if (!pool)
            goto cleanup;
        int64_t m = 0;
        size_t s = 0;
        for (int64_t r = 0; r < total; r++) {
            while (s < n_seen && seen[s] < r)
                s++;
            if (!(s < n_seen && seen[s] == r))
                pool[m++] = r;
        }
        int64_t k = m < n ? m : n;
        partial_shuffle(&rng, pool, m, k);
        for (int64_t i = 0; i < k; i++)
            pick[got++] = pool[i];
        if (got < n) {
            memcpy(pool, seen, n_seen * sizeof *seen);
            partial_shuffle(&rng, pool, (int64_t)n_seen, n - got);
            for (int64_t i = 0; got < n; i++)
                pick[got++] = pool[i];
        }
    }
    qsort(pick, (size_t)got, sizeof *pick, cmp_i64);
    for (int64_t i = 0; i < got; i++)
        triplet_unrank(N, pick[i], &out[i][0], &out[i][1], &out[i][2]);
    result = (int)got;
cleanup:
    free(seen);
    free(pick);
    free(pool);
    return result;
}
