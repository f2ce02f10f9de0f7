/* test_map_refine.c: the fit refined to the response model's most probable
 * embedding: closer to a planted truth than the GNMDS fit it starts from, a
 * higher log-posterior, principal axes, the CPU budget, and bad input
 * refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "adaptive.h"
#include "map_refine.h"
#include "synth.h"

enum { N = 20, D = 3, TRIP = 600, REPS = 3 };

/* Share of all C(N,3) triplets whose closest pair in X differs from the truth's. */
static double truth_error(const double *truth, const double *X, int d)
{
    size_t wrong = 0, all = 0;
    for (int a = 0; a < N; a++)
        for (int b = a + 1; b < N; b++)
            for (int c = b + 1; c < N; c++) {
                double t[3] = {synth_d2(truth, D, a, b), synth_d2(truth, D, a, c), synth_d2(truth, D, b, c)};
                double x[3] = {synth_d2(X, d, a, b), synth_d2(X, d, a, c), synth_d2(X, d, b, c)};
                int bt = t[1] < t[0] ? (t[2] < t[1] ? 2 : 1) : (t[2] < t[0] ? 2 : 0);
                int bx = x[1] < x[0] ? (x[2] < x[1] ? 2 : 1) : (x[2] < x[0] ? 2 : 0);
                wrong += bt != bx;
                all++;
            }
    return (double)wrong / (double)all;
}

/* The GNMDS fit of noisy answers, unrefined (refine 0) or refined. */
static void fit(const Triplet *t, size_t nt, int refine, AdaptiveResult *r)
{
    AdaptiveSettings st;
    adaptive_default_settings(&st);
    st.fit_only = 1;
    st.lambda = 5;
    st.gnmds.tol = 1e-4;
    st.refine_iterations = refine;
    char *err = NULL;
    assert_int_equal(adaptive_step(N, t, nt, NULL, 0, 1, NULL, &st, 1, r, &err), 0);
}

/* REPS answers to each of TRIP triplets of a planted truth (truth[N*D]) at
 * noise 0.3 of the mean squared distance: some answers differ from the
 * truth's, so the split of a triplet's answers carries information.  *t is
 * the caller's to free. */
static size_t answers(uint64_t seed, double *truth, Triplet **t)
{
    *t = malloc(TRIP * REPS * sizeof **t);
    assert_non_null(*t);
    return synth_responses(seed, N, D, TRIP, REPS, 0.3, truth, *t);
}

static void closer_to_the_truth(void **state)
{
    (void)state;
    double truth[N * D];
    Triplet *t;
    size_t nt = answers(7, truth, &t);
    AdaptiveResult plain, refined;
    fit(t, nt, 0, &plain);
    fit(t, nt, MAP_REFINE_ITERATIONS, &refined);
    assert_int_equal(plain.refine.iterations, 0);
    assert_true(refined.refine.iterations > 1);
    assert_true(refined.refine.logpost > refined.refine.logpost_start);
    assert_true(refined.refine.mean_loglik > refined.refine.mean_loglik_start);
    /* The log-likelihood reported with the noise is the refined X's. */
    assert_true(refined.noise.mean_loglik > plain.noise.mean_loglik);
    double e0 = truth_error(truth, plain.X, plain.d), e1 = truth_error(truth, refined.X, refined.d);
    assert_true(e1 < 0.8 * e0); /* 0.065 against 0.104 */
    adaptive_result_clear(&plain);
    adaptive_result_clear(&refined);
    free(t);
}

static void principal_axes(void **state)
{
    (void)state;
    double truth[N * D];
    Triplet *t;
    size_t nt = answers(11, truth, &t);
    AdaptiveResult r;
    fit(t, nt, MAP_REFINE_ITERATIONS, &r);
    int d = r.d;
    assert_true(d >= 2);
    double prev = INFINITY;
    for (int e = 0; e < d; e++) {
        double mean = 0, var = 0;
        for (int a = 0; a < N; a++) {
            mean += r.X[a * d + e];
            var += r.X[a * d + e] * r.X[a * d + e];
        }
        assert_true(fabs(mean / N) < 1e-9 * sqrt(var / N));
        assert_true(var <= prev * (1 + 1e-12)); /* decreasing variance */
        prev = var;
        for (int f = e + 1; f < d; f++) {
            double c = 0, vf = 0;
            for (int a = 0; a < N; a++) {
                c += r.X[a * d + e] * r.X[a * d + f];
                vf += r.X[a * d + f] * r.X[a * d + f];
            }
            assert_true(fabs(c) < 1e-9 * sqrt(var * vf)); /* uncorrelated */
        }
    }
    adaptive_result_clear(&r);
    free(t);
}

static void bad_input_is_an_error(void **state)
{
    (void)state;
    RespModel m = {RESP_SOFTMAX, 1.0};
    double X[4 * 2] = {0, 0, 1, 0, 0, 1, 1, 1}, keep[8];
    memcpy(keep, X, sizeof X);
    Triplet ok = {0, 1, 2, TRIPLET_ODD, 1.0}, out = {0, 1, 4, TRIPLET_ODD, 1.0}, none = {0, 1, 2, TRIPLET_ODD, 0};
    char *err = NULL;
    assert_int_equal(map_refine(&m, X, 2, 2, &ok, 1, 10, 0, NULL, &err), -1);
    assert_non_null(strstr(err, "n >= 3"));
    free(err);
    assert_int_equal(map_refine(&m, X, 4, 2, &ok, 1, 0, 0, NULL, &err), -1);
    free(err);
    assert_int_equal(map_refine(&m, X, 4, 2, &out, 1, 10, 0, NULL, &err), -1);
    assert_non_null(strstr(err, "outside"));
    free(err);
    assert_int_equal(map_refine(&m, X, 4, 2, &none, 1, 10, 0, NULL, &err), -1);
    assert_non_null(strstr(err, "no responses"));
    free(err);
    double flat[4 * 2] = {0, 0, 1, 0, 2, 0, 3, 0}; /* column 2 all zero */
    assert_int_equal(map_refine(&m, flat, 4, 2, &ok, 1, 10, 0, NULL, &err), -1);
    assert_non_null(strstr(err, "component 2"));
    free(err);
    assert_memory_equal(X, keep, sizeof X);
    MapRefineInfo info;
    assert_int_equal(map_refine(&m, X, 4, 2, &ok, 1, 10, 0, &info, &err), 0);
    assert_true(info.logpost >= info.logpost_start);
    assert_int_equal(info.limited, 0);
    /* A CPU budget already spent stops it after the first evaluation. */
    assert_int_equal(map_refine(&m, X, 4, 2, &ok, 1, 10, 1e-12, &info, &err), 0);
    assert_int_equal(info.limited, 1);
    assert_int_equal(info.iterations, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(closer_to_the_truth),
        cmocka_unit_test(principal_axes),
        cmocka_unit_test(bad_input_is_an_error),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
