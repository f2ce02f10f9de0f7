/* embedding.c: Eq. 9 coordinates, variance explained, majority agreement. */
#include "embedding.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lapack.h"
#include "xstr.h"

void embedding_free(Embedding *e)
{
    if (!e)
        return;
    free(e->X);
    free(e->eigenvalues);
    free(e->explained);
    memset(e, 0, sizeof *e);
}

int embedding_choose_dimension(const double *explained, int n, double min_variance)
{
    double acc = 0;
    for (int d = 0; d < n; d++) {
        acc += explained[d];
        if (acc >= min_variance - 1e-12)
            return d + 1;
    }
    return n > 0 ? n : 1;
}

int embedding_from_gram(int n, const double *K, int dims, double min_variance, Embedding *out,
                        char **errmsg)
{
    memset(out, 0, sizeof *out);
    if (n < 1 || dims < 0) {
        put_err(errmsg, "embedding: bad sizes n = %d, dims = %d", n, dims);
        return -1;
    }
    int rc = -1;
    EigWork *w = eig_work_new(n);
    double *ev = malloc((size_t)n * sizeof(double));
    double *U = malloc((size_t)n * n * sizeof(double));
    out->eigenvalues = malloc((size_t)n * sizeof(double));
    out->explained = malloc((size_t)n * sizeof(double));
    if (!w || !ev || !U || !out->eigenvalues || !out->explained) {
        put_err(errmsg, "embedding: out of memory");
        goto cleanup;
    }
    if (eig_sym(w, K, ev, U) != 0) {
        put_err(errmsg, "embedding: eigensolver failed");
        goto cleanup;
    }
    double tot = 0;
    for (int c = 0; c < n; c++) {
        double l = ev[n - 1 - c]; /* dsyevr gives ascending order */
        out->eigenvalues[c] = l > 0 ? l : 0;
        tot += out->eigenvalues[c];
    }
    for (int c = 0; c < n; c++)
        out->explained[c] = tot > 0 ? out->eigenvalues[c] / tot : 0;
    int d = dims > 0 ? (dims < n ? dims : n)
                     : embedding_choose_dimension(out->explained, n, min_variance);
    out->n = n;
    out->d = d;
    out->X = malloc((size_t)n * d * sizeof(double));
    if (!out->X) {
        put_err(errmsg, "embedding: out of memory");
        goto cleanup;
    }
    for (int c = 0; c < d; c++) {
        const double *u = U + (size_t)(n - 1 - c) * n;
        double s = sqrt(out->eigenvalues[c]), big = 0;
        for (int i = 0; i < n; i++)
            if (fabs(u[i]) > fabs(big))
                big = u[i];
        if (big < 0)
            s = -s;
        for (int i = 0; i < n; i++)
            out->X[(size_t)i * d + c] = s * u[i];
    }
    rc = 0;
cleanup:
    if (rc != 0)
        embedding_free(out);
    eig_work_free(w);
    free(ev);
    free(U);
    return rc;
}

/* One response with its triplet key and the answer it gives. */
typedef struct {
    int key[3];   /* ODD: sorted stimuli; CLASSIC: head, min, max */
    int kind;
    int answer;   /* ODD: the odd stimulus; CLASSIC: the near one */
    double w;
} Vote;

static int vote_cmp(const void *pa, const void *pb)
{
    const Vote *a = pa, *b = pb;
    if (a->kind != b->kind) return a->kind < b->kind ? -1 : 1;
    for (int q = 0; q < 3; q++)
        if (a->key[q] != b->key[q]) return a->key[q] < b->key[q] ? -1 : 1;
    if (a->answer != b->answer) return a->answer < b->answer ? -1 : 1;
    return 0;
}

static double d2(const double *X, int d, int a, int b)
{
    double s = 0;
    for (int c = 0; c < d; c++) {
        double t = X[(size_t)a * d + c] - X[(size_t)b * d + c];
        s += t * t;
    }
    return s;
}

int majority_agreement(int n, int d, const double *X, const Triplet *t, size_t count,
                       MajorityResult *out, char **errmsg)
{
    memset(out, 0, sizeof *out);
    Vote *v = malloc((count ? count : 1) * sizeof(Vote));
    if (!v) {
        put_err(errmsg, "majority: out of memory");
        return -1;
    }
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &t[q];
        if (x->i < 0 || x->j < 0 || x->k < 0 || x->i >= n || x->j >= n || x->k >= n) {
            free(v);
            put_err(errmsg, "majority: response %zu has an index outside [0, %d)", q, n);
            return -1;
        }
        Vote z;
        z.kind = x->kind;
        z.w = x->w;
        if (x->kind == TRIPLET_ODD) {
            int a = x->i, b = x->j, c = x->k, s;
            if (a > b) { s = a; a = b; b = s; }
            if (b > c) { s = b; b = c; c = s; }
            if (a > b) { s = a; a = b; b = s; }
            z.key[0] = a;
            z.key[1] = b;
            z.key[2] = c;
            z.answer = x->k;
        } else {
            z.key[0] = x->i;
            z.key[1] = x->j < x->k ? x->j : x->k;
            z.key[2] = x->j < x->k ? x->k : x->j;
            z.answer = x->j;
        }
        v[q] = z;
    }
    qsort(v, count, sizeof(Vote), vote_cmp);
    size_t q = 0;
    while (q < count) {
        size_t e = q;
        while (e < count && v[e].kind == v[q].kind && !memcmp(v[e].key, v[q].key, sizeof v[q].key))
            e++;
        /* votes per answer (runs of equal answers inside the group) */
        double best = -1, second = -1;
        int ans = -1;
        size_t a = q;
        while (a < e) {
            size_t b = a;
            double wsum = 0;
            while (b < e && v[b].answer == v[a].answer)
                wsum += v[b++].w;
            if (wsum > best) {
                second = best;
                best = wsum;
                ans = v[a].answer;
            } else if (wsum > second) {
                second = wsum;
            }
            a = b;
        }
        out->triplets++;
        if (!(best > second) || best <= 0) {
            out->ties++;
        } else {
            int pred;
            const int *k = v[q].key;
            if (v[q].kind == TRIPLET_ODD) {
                double dab = d2(X, d, k[0], k[1]), dac = d2(X, d, k[0], k[2]),
                       dbc = d2(X, d, k[1], k[2]);
                if (dab < dac && dab < dbc) pred = k[2];
                else if (dac < dab && dac < dbc) pred = k[1];
                else if (dbc < dab && dbc < dac) pred = k[0];
                else pred = -1;
            } else {
                double d1 = d2(X, d, k[0], k[1]), dd2 = d2(X, d, k[0], k[2]);
                pred = d1 < dd2 ? k[1] : (dd2 < d1 ? k[2] : -1);
            }
            if (pred == ans)
                out->agree++;
        }
        q = e;
    }
    size_t scored = out->triplets - out->ties;
    out->agreement = scored ? (double)out->agree / (double)scored : 0;
    free(v);
    return 0;
}
