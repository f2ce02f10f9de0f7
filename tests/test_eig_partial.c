/* test_eig_partial.c: Lanczos top eigenpairs and the Cholesky-proven bound
 * on λ_max, against matrices of known spectrum and against dsyevr. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "eig_partial.h"
#include "lapack.h"
#include "synth.h"

/* a = Q diag(ev) Qᵀ with Q a random orthogonal matrix (Householder product of
 * random reflections); with centred = 1, Q's first column is 1/√n (eigenvalue
 * ev[0]) so that a·1 = ev[0]·1. */
static double *known_matrix(int n, const double *ev, int centred, uint64_t seed)
{
    SynthRng r = {seed};
    double *Q = calloc((size_t)n * n, sizeof(double)), *a = calloc((size_t)n * n, sizeof(double));
    double *v = malloc((size_t)n * sizeof(double));
    for (int i = 0; i < n; i++)
        Q[(size_t)i * n + i] = 1;
    for (int h = 0; h < 3; h++) {
        /* Q <- (I - 2vvᵀ) Q, v ⟂ e_0 when centred so that Q e_0 = e_0 */
        double s = 0;
        for (int i = 0; i < n; i++)
            v[i] = synth_normal(&r);
        if (centred)
            v[0] = 0;
        for (int i = 0; i < n; i++)
            s += v[i] * v[i];
        for (int i = 0; i < n; i++)
            v[i] /= sqrt(s);
        for (int j = 0; j < n; j++) {
            double d = 0;
            for (int i = 0; i < n; i++)
                d += v[i] * Q[(size_t)j * n + i];
            for (int i = 0; i < n; i++)
                Q[(size_t)j * n + i] -= 2 * d * v[i];
        }
    }
    if (centred) {
        /* then H Q, H the reflection that maps e_0 to 1/√n */
        double *u = calloc((size_t)n, sizeof(double)), s = 0;
        for (int i = 0; i < n; i++)
            u[i] = 1 / sqrt((double)n) - (i == 0);
        for (int i = 0; i < n; i++)
            s += u[i] * u[i];
        for (int j = 0; j < n; j++) {
            double d = 0;
            for (int i = 0; i < n; i++)
                d += u[i] * Q[(size_t)j * n + i];
            for (int i = 0; i < n; i++)
                Q[(size_t)j * n + i] -= 2 * d * u[i] / s;
        }
        free(u);
    }
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double acc = 0;
            for (int c = 0; c < n; c++)
                acc += Q[(size_t)c * n + i] * ev[c] * Q[(size_t)c * n + j];
            a[(size_t)j * n + i] = acc;
        }
    free(Q);
    free(v);
    return a;
}

static void top_pairs_of_known_spectrum(void **state)
{
    (void)state;
    int n = 120, k = 5;
    double *ev = malloc((size_t)n * sizeof(double));
    for (int i = 0; i < n; i++)
        ev[i] = -3.0 + 4.0 * i / n; /* dense bulk in [-3, 1) */
    ev[7] = 9;
    ev[30] = 8;
    ev[50] = 7.5;
    ev[60] = 7;
    ev[90] = 6;
    double *a = known_matrix(n, ev, 0, 11);
    EigPartial *w = eigp_new(n, 80);
    assert_non_null(w);
    double vals[5], *vecs = malloc((size_t)n * k * sizeof(double)), res[5];
    int m = eigp_top(w, a, k, 0, 1e-9, vals, vecs, res);
    assert_int_equal(m, k);
    double want[5] = {6, 7, 7.5, 8, 9};
    for (int c = 0; c < k; c++) {
        assert_true(fabs(vals[c] - want[c]) < 1e-8);
        assert_true(vals[c] <= want[c] + 1e-12); /* Ritz values from below */
        /* residual ‖a v - θ v‖ and unit norm */
        const double *v = vecs + (size_t)c * n;
        double r2 = 0, nv = 0;
        for (int i = 0; i < n; i++) {
            double acc = 0;
            for (int j = 0; j < n; j++)
                acc += a[(size_t)j * n + i] * v[j];
            r2 += (acc - vals[c] * v[i]) * (acc - vals[c] * v[i]);
            nv += v[i] * v[i];
        }
        assert_true(sqrt(r2) < 1e-6);
        assert_true(fabs(sqrt(r2) - res[c]) < 1e-7); /* the reported residual */
        assert_true(fabs(nv - 1) < 1e-10);
    }
    eigp_free(w);
    free(vecs);
    free(a);
    free(ev);
}

/* The centred search skips the direction 1 even when its eigenvalue is the largest. */
static void centred_skips_ones(void **state)
{
    (void)state;
    int n = 60;
    double *ev = malloc((size_t)n * sizeof(double));
    for (int i = 0; i < n; i++)
        ev[i] = 0.01 * i;
    ev[0] = 100; /* on 1 */
    ev[10] = 5;
    double *a = known_matrix(n, ev, 1, 5);
    EigPartial *w = eigp_new(n, 40);
    double vals[2], vecs[2 * 60];
    assert_int_equal(eigp_top(w, a, 2, 1, 1e-10, vals, vecs, NULL), 2);
    assert_true(fabs(vals[1] - 5) < 1e-8);
    assert_true(fabs(vals[0] - 0.59) < 1e-6);
    double s = 0;
    for (int i = 0; i < n; i++)
        s += vecs[60 + i];
    assert_true(fabs(s) < 1e-10);
    /* uncentred, 100 is found */
    assert_int_equal(eigp_top(w, a, 1, 0, 1e-10, vals, vecs, NULL), 1);
    assert_true(fabs(vals[0] - 100) < 1e-7);
    eigp_free(w);
    free(a);
    free(ev);
}

/* The proven θ is never below λ_max, and close to it. */
static void bound_is_proven_and_tight(void **state)
{
    (void)state;
    int n = 80;
    double *ev = malloc((size_t)n * sizeof(double));
    for (int i = 0; i < n; i++)
        ev[i] = sin(0.7 * i) * 2;
    ev[33] = 4.5;
    double *a = known_matrix(n, ev, 0, 3);
    EigPartial *w = eigp_new(n, 60);
    double th;
    /* exact estimate: a θ a hair above 4.5 */
    assert_int_equal(eigp_max_bound(w, a, 4.5, 0, -INFINITY, &th), 0);
    assert_true(th >= 4.5 && th < 4.5 * (1 + 1e-8));
    /* an estimate too low: the slack grows until the proof succeeds, or it refuses */
    int rc = eigp_max_bound(w, a, 4.0, 1e-6, -INFINITY, &th);
    if (rc == 0)
        assert_true(th >= 4.5);
    else
        assert_int_equal(rc, 1);
    /* a floor above λ_max is proven as is */
    assert_int_equal(eigp_max_bound(w, a, 4.5, 0, 6.0, &th), 0);
    assert_true(th == 6.0);
    /* a floor below λ_max is not: θ ≥ λ_max */
    assert_int_equal(eigp_max_bound(w, a, 4.49999, 0, 4.4, &th), 0);
    assert_true(th >= 4.5);
    /* a far too low estimate with no room: refused, never a false bound */
    assert_int_equal(eigp_max_bound(w, a, -10, 1e-12, -INFINITY, &th), 1);
    a[5] = NAN;
    assert_int_equal(eigp_max_bound(w, a, 4.5, 0, 0, &th), -1);
    eigp_free(w);
    free(a);
    free(ev);
}

/* On a random dense matrix the Lanczos top pairs match dsyevr's. */
static void matches_dsyevr(void **state)
{
    (void)state;
    int n = 200, k = 8;
    SynthRng r = {99};
    double *a = malloc((size_t)n * n * sizeof(double));
    for (int j = 0; j < n; j++)
        for (int i = 0; i <= j; i++)
            a[(size_t)j * n + i] = a[(size_t)i * n + j] = synth_normal(&r);
    double *ev = malloc((size_t)n * sizeof(double)), *U = malloc((size_t)n * n * sizeof(double));
    EigWork *ew = eig_work_new(n);
    assert_int_equal(eig_sym(ew, a, ev, U), 0);
    EigPartial *w = eigp_new(n, n);
    double vals[8], *vecs = malloc((size_t)n * k * sizeof(double));
    assert_int_equal(eigp_top(w, a, k, 0, 1e-10, vals, vecs, NULL), k);
    for (int c = 0; c < k; c++)
        assert_true(fabs(vals[c] - ev[n - k + c]) < 1e-7 * fabs(ev[n - 1]));
    double th;
    assert_int_equal(eigp_max_bound(w, a, vals[k - 1], 0, -INFINITY, &th), 0);
    assert_true(th >= ev[n - 1] && th - ev[n - 1] < 1e-6);
    /* the zero matrix and k larger than the space */
    memset(a, 0, (size_t)n * n * sizeof(double));
    assert_int_equal(eigp_top(w, a, 3, 1, 1e-10, vals, vecs, NULL), 3);
    assert_true(vals[0] == 0 && vals[2] == 0);
    EigPartial *w2 = eigp_new(3, 10);
    double b[9] = {2, -1, -1, -1, 2, -1, -1, -1, 2}; /* Laplacian of K3: 0, 3, 3 */
    assert_int_equal(eigp_top(w2, b, 5, 1, 1e-12, vals, vecs, NULL), 2);
    assert_true(fabs(vals[0] - 3) < 1e-12 && fabs(vals[1] - 3) < 1e-12);
    assert_null(eigp_new(0, 4));
    eigp_free(w2);
    eigp_free(w);
    eig_work_free(ew);
    free(vecs);
    free(U);
    free(ev);
    free(a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(top_pairs_of_known_spectrum),
        cmocka_unit_test(centred_skips_ones),
        cmocka_unit_test(bound_is_proven_and_tight),
        cmocka_unit_test(matches_dsyevr),
    };
    return cmocka_run_group_tests_name("eig_partial", tests, NULL, NULL);
}
