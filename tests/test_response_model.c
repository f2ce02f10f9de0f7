/* test_response_model.c: answer probabilities and the maximum-likelihood fit
 * of the noise parameter (planted values recovered). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "response_model.h"
#include "xrng.h"

static void probabilities_by_hand(void **state)
{
    (void)state;
    double p[3];
    RespModel sm = {RESP_SOFTMAX, 1.0};
    resp_probs3(&sm, 0, 1, 1, p);
    double z = 1 + 2 * exp(-1.0);
    assert_true(fabs(p[0] - 1 / z) < 1e-12 && fabs(p[1] - exp(-1.0) / z) < 1e-12);
    assert_true(fabs(p[0] + p[1] + p[2] - 1) < 1e-12);
    /* Huge distances must not underflow into NaN. */
    resp_probs3(&sm, 1e6, 1e6 + 1, 1e6 + 2, p);
    assert_true(fabs(p[0] - 1 / (1 + exp(-1.0) + exp(-2.0))) < 1e-12);
    RespModel ck = {RESP_CROWD_KERNEL, 1.0};
    resp_probs3(&ck, 0, 1, 1, p);
    assert_true(fabs(p[0] - 0.5) < 1e-12 && fabs(p[1] - 0.25) < 1e-12 && fabs(p[2] - 0.25) < 1e-12);
    /* ln p of a classic triplet: two answers only. */
    assert_true(fabs(resp_logp(&ck, 0, 1, -1) - log(2.0 / 3.0)) < 1e-12);
    RespModelKind k;
    assert_int_equal(resp_model_parse("crowd_kernel", &k), 0);
    assert_int_equal(k, RESP_CROWD_KERNEL);
    assert_int_equal(resp_model_parse("nope", &k), -1);
}

/* n random points in d dims, and nt responses drawn from model m. */
static void plant(const RespModel *m, int n, int d, size_t nt, int classic, uint64_t seed,
                  double *X, Triplet *t)
{
    Xrng r;
    xrng_seed(&r, seed);
    for (int i = 0; i < n * d; i++)
        X[i] = xrng_normal(&r);
    for (size_t q = 0; q < nt; q++) {
        int a, b, c;
        do {
            a = (int)xrng_below(&r, n);
            b = (int)xrng_below(&r, n);
            c = (int)xrng_below(&r, n);
        } while (a == b || a == c || b == c);
        double dab = 0, dac = 0, dbc = 0;
        for (int k = 0; k < d; k++) {
            double u = X[a * d + k] - X[b * d + k], v = X[a * d + k] - X[c * d + k],
                   w = X[b * d + k] - X[c * d + k];
            dab += u * u;
            dac += v * v;
            dbc += w * w;
        }
        double u = xrng_uniform(&r);
        if (classic) {
            /* head a: near b or c */
            double p[3];
            resp_probs3(m, dab, dac, 1e300, p); /* third pair impossible */
            double pb = p[0] / (p[0] + p[1]);
            t[q] = u < pb ? (Triplet){a, b, c, TRIPLET_CLASSIC, 1} : (Triplet){a, c, b, TRIPLET_CLASSIC, 1};
        } else {
            double p[3];
            resp_probs3(m, dab, dac, dbc, p);
            if (u < p[0])
                t[q] = (Triplet){a, b, c, TRIPLET_ODD, 1};
            else if (u < p[0] + p[1])
                t[q] = (Triplet){a, c, b, TRIPLET_ODD, 1};
            else
                t[q] = (Triplet){b, c, a, TRIPLET_ODD, 1};
        }
    }
}

static void recover(RespModelKind kind, double theta, int classic)
{
    enum { N = 20, D = 2, NT = 20000 };
    double X[N * D];
    Triplet *t = malloc(NT * sizeof *t);
    assert_non_null(t);
    RespModel m = {kind, theta};
    plant(&m, N, D, NT, classic, 42 + (uint64_t)kind * 7 + (uint64_t)classic, X, t);
    RespFitInfo info;
    char *err = NULL;
    assert_int_equal(resp_fit(kind, X, N, D, t, NT, &info, &err), 0);
    assert_null(err);
    assert_false(info.at_bound);
    assert_true(fabs(info.theta / theta - 1) < 0.1);
    assert_true(fabs(info.weight - NT) < 1e-9);
    /* It is a maximum: nearby values are worse. */
    RespModel lo = {kind, info.theta / 1.3}, hi = {kind, info.theta * 1.3};
    double ll = resp_loglik(&(RespModel){kind, info.theta}, X, N, D, t, NT);
    assert_true(fabs(ll - info.loglik) < 1e-6 * fabs(ll));
    assert_true(resp_loglik(&lo, X, N, D, t, NT) < ll);
    assert_true(resp_loglik(&hi, X, N, D, t, NT) < ll);
    free(t);
}

static void softmax_noise_recovered(void **state)
{
    (void)state;
    recover(RESP_SOFTMAX, 0.5, 0);
    recover(RESP_SOFTMAX, 2.0, 0);
    recover(RESP_SOFTMAX, 1.0, 1);
}

static void crowd_kernel_noise_recovered(void **state)
{
    (void)state;
    recover(RESP_CROWD_KERNEL, 0.3, 0);
    recover(RESP_CROWD_KERNEL, 1.5, 0);
}

static void weights_count_as_repeats(void **state)
{
    (void)state;
    double X[8] = {0, 0, 1, 0, 0, 2, 3, 3};
    Triplet one[2] = {{0, 1, 2, TRIPLET_ODD, 3}, {2, 3, 0, TRIPLET_ODD, 1}};
    Triplet many[4] = {{0, 1, 2, TRIPLET_ODD, 1}, {0, 1, 2, TRIPLET_ODD, 1},
                       {0, 1, 2, TRIPLET_ODD, 1}, {2, 3, 0, TRIPLET_ODD, 1}};
    RespModel m = {RESP_SOFTMAX, 0.7};
    assert_true(fabs(resp_loglik(&m, X, 4, 2, one, 2) - resp_loglik(&m, X, 4, 2, many, 4)) < 1e-12);
}

static void consistent_answers_hit_the_bound(void **state)
{
    (void)state;
    /* Points on a line, every answer picks the closest pair: τ -> 0. */
    double X[5] = {0, 1, 3, 7, 15};
    Triplet t[10];
    int q = 0;
    for (int a = 0; a < 5; a++)
        for (int b = a + 1; b < 5; b++)
            for (int c = b + 1; c < 5; c++) {
                double dab = (X[a] - X[b]) * (X[a] - X[b]), dbc = (X[b] - X[c]) * (X[b] - X[c]);
                t[q++] = dab < dbc ? (Triplet){a, b, c, TRIPLET_ODD, 1} : (Triplet){b, c, a, TRIPLET_ODD, 1};
            }
    RespFitInfo info;
    assert_int_equal(resp_fit(RESP_SOFTMAX, X, 5, 1, t, 10, &info, NULL), 0);
    assert_true(info.at_bound);
    assert_true(info.theta < 1e-3 * 50);
    assert_true(info.mean_loglik > -0.01);
}

static void derivatives_match_finite_differences(void **state)
{
    (void)state;
    RespModel ms[3] = {{RESP_SOFTMAX, 0.7}, {RESP_CROWD_KERNEL, 0.4}, {RESP_SOFTMAX, 2.0}};
    double base[3] = {1.3, 0.6, 2.1};
    for (int mi = 0; mi < 3; mi++)
        for (int nd = 2; nd <= 3; nd++) {
            double lp, g[3], h[9];
            resp_logp_derivs(&ms[mi], base, nd, &lp, g, h);
            assert_true(fabs(lp - resp_logp(&ms[mi], base[0], base[1], nd == 3 ? base[2] : -1)) < 1e-12);
            const double eps = 1e-5;
            for (int k = 0; k < nd; k++) {
                double up[3] = {base[0], base[1], base[2]}, dn[3] = {base[0], base[1], base[2]};
                up[k] += eps;
                dn[k] -= eps;
                double lu, ld, gu[3], gd[3], hu[9], hd[9];
                resp_logp_derivs(&ms[mi], up, nd, &lu, gu, hu);
                resp_logp_derivs(&ms[mi], dn, nd, &ld, gd, hd);
                assert_true(fabs((lu - ld) / (2 * eps) - g[k]) < 1e-7);
                for (int l = 0; l < nd; l++)
                    assert_true(fabs((gu[l] - gd[l]) / (2 * eps) - h[l * 3 + k]) < 1e-6);
            }
        }
}

static void bad_input_is_an_error(void **state)
{
    (void)state;
    double X[6] = {0, 1, 2, 3, 4, 5};
    Triplet bad = {0, 1, 7, TRIPLET_ODD, 1};
    RespFitInfo info;
    char *err = NULL;
    assert_int_equal(resp_fit(RESP_SOFTMAX, X, 3, 2, &bad, 1, &info, &err), -1);
    assert_non_null(err);
    free(err);
    err = NULL;
    assert_int_equal(resp_fit(RESP_SOFTMAX, X, 3, 2, NULL, 0, &info, &err), -1);
    assert_non_null(err);
    free(err);
    err = NULL;
    double same[6] = {1, 1, 1, 1, 1, 1};
    Triplet ok = {0, 1, 2, TRIPLET_ODD, 1};
    assert_int_equal(resp_fit(RESP_SOFTMAX, same, 3, 2, &ok, 1, &info, &err), -1);
    assert_non_null(err);
    free(err);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(probabilities_by_hand),
        cmocka_unit_test(softmax_noise_recovered),
        cmocka_unit_test(crowd_kernel_noise_recovered),
        cmocka_unit_test(weights_count_as_repeats),
        cmocka_unit_test(consistent_answers_hit_the_bound),
        cmocka_unit_test(derivatives_match_finite_differences),
        cmocka_unit_test(bad_input_is_an_error),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
