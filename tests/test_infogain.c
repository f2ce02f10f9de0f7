/* test_infogain.c: information gain on toy posteriors with known answers,
 * the pair-table shortcut against the plain formula, and the sampled
 * mean-field posterior's behaviour as data accumulates. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "infogain.h"
#include "xrng.h"

static void known_answers_from_probabilities(void **state)
{
    (void)state;
    double same[6] = {0.2, 0.3, 0.5, 0.2, 0.3, 0.5};
    assert_true(fabs(ig_from_probs(same, 2)) < 1e-12);
    double two[6] = {1, 0, 0, 0, 1, 0};
    assert_true(fabs(ig_from_probs(two, 2) - 1.0) < 1e-12);
    double three[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    assert_true(fabs(ig_from_probs(three, 3) - log2(3.0)) < 1e-12);
    /* Two equally likely models, (1/2,1/2,0) and (0,1/2,1/2):
     * H(mean) = H(1/4,1/2,1/4) = 1.5 bits, mean H = 1 bit. */
    double half[6] = {0.5, 0.5, 0, 0, 0.5, 0.5};
    assert_true(fabs(ig_from_probs(half, 2) - 0.5) < 1e-12);
}

static void identical_samples_give_zero(void **state)
{
    (void)state;
    enum { S = 8, N = 5, D = 2 };
    double x[N * D] = {0, 0, 1, 0, 0, 2, 3, 1, -1, -1}, samples[S * N * D];
    for (int s = 0; s < S; s++)
        for (int q = 0; q < N * D; q++)
            samples[s * N * D + q] = x[q];
    RespModelKind kinds[2] = {RESP_SOFTMAX, RESP_CROWD_KERNEL};
    for (int k = 0; k < 2; k++) {
        RespModel m = {kinds[k], 0.8};
        IgPosterior *p = NULL;
        assert_int_equal(ig_posterior_from_samples(&m, samples, S, N, D, &p, NULL), 0);
        for (int a = 0; a < N; a++)
            for (int b = a + 1; b < N; b++)
                for (int c = b + 1; c < N; c++)
                    assert_true(fabs(ig_triplet(p, a, b, c)) < 1e-12);
        assert_true(ig_triplet(p, 0, 0, 1) < 0);
        assert_true(ig_triplet(p, 0, 1, 9) < 0);
        ig_posterior_free(p);
    }
}

static void two_certain_disjoint_outcomes_give_one_bit(void **state)
{
    (void)state;
    /* 1-D, 3 stimuli.  Sample 0: 0 and 1 together, 2 far.  Sample 1: 1 and
     * 2 together, 0 far.  With τ tiny each sample is certain. */
    double samples[2 * 3] = {0, 0.1, 10, -10, 0, 0.1};
    RespModel m = {RESP_SOFTMAX, 1e-4};
    IgPosterior *p = NULL;
    assert_int_equal(ig_posterior_from_samples(&m, samples, 2, 3, 1, &p, NULL), 0);
    assert_true(fabs(ig_triplet(p, 0, 1, 2) - 1.0) < 1e-9);
    assert_true(fabs(ig_triplet(p, 2, 0, 1) - 1.0) < 1e-9); /* any argument order */
    ig_posterior_free(p);
}

static void far_apart_samples_do_not_underflow(void **state)
{
    (void)state;
    /* D/τ around 1e4: exp(-D/τ) underflows for all three pairs. */
    double samples[2 * 3] = {0, 100, 201, 0, 101, 200};
    RespModel m = {RESP_SOFTMAX, 1.0};
    IgPosterior *p = NULL;
    assert_int_equal(ig_posterior_from_samples(&m, samples, 2, 3, 1, &p, NULL), 0);
    double probs[6];
    resp_probs3(&m, 100.0 * 100, 201.0 * 201, 101.0 * 101, probs);
    resp_probs3(&m, 101.0 * 101, 200.0 * 200, 99.0 * 99, probs + 3);
    double ig = ig_triplet(p, 0, 1, 2);
    assert_true(isfinite(ig));
    assert_true(fabs(ig - ig_from_probs(probs, 2)) < 1e-9);
    assert_true(fabs(ig - 1.0) < 1e-6); /* certain of (0,1), then of (1,2) */
    ig_posterior_free(p);
}

static void tables_match_plain_formula(void **state)
{
    (void)state;
    enum { S = 16, N = 7, D = 3 };
    double samples[S * N * D];
    Xrng r;
    xrng_seed(&r, 7);
    for (int q = 0; q < S * N * D; q++)
        samples[q] = xrng_normal(&r);
    RespModelKind kinds[2] = {RESP_SOFTMAX, RESP_CROWD_KERNEL};
    for (int k = 0; k < 2; k++) {
        RespModel m = {kinds[k], 0.6};
        IgPosterior *p = NULL;
        assert_int_equal(ig_posterior_from_samples(&m, samples, S, N, D, &p, NULL), 0);
        int abc[3 * 35], nc = 0;
        for (int a = 0; a < N; a++)
            for (int b = a + 1; b < N; b++)
                for (int c = b + 1; c < N; c++) {
                    double probs[S * 3];
                    for (int s = 0; s < S; s++) {
                        const double *X = samples + s * N * D;
                        double d3[3] = {0, 0, 0};
                        for (int j = 0; j < D; j++) {
                            double u = X[a * D + j] - X[b * D + j], v = X[a * D + j] - X[c * D + j],
                                   w = X[b * D + j] - X[c * D + j];
                            d3[0] += u * u;
                            d3[1] += v * v;
                            d3[2] += w * w;
                        }
                        resp_probs3(&m, d3[0], d3[1], d3[2], probs + 3 * s);
                    }
                    double want = ig_from_probs(probs, S);
                    assert_true(fabs(ig_triplet(p, c, a, b) - want) < 1e-10);
                    assert_true(want > 0);
                    abc[3 * nc] = a;
                    abc[3 * nc + 1] = b;
                    abc[3 * nc + 2] = c;
                    nc++;
                }
        double ig[35];
        ig_score(p, abc, (size_t)nc, ig);
        for (int q = 0; q < nc; q++)
            assert_true(fabs(ig[q] - ig_triplet(p, abc[3 * q], abc[3 * q + 1], abc[3 * q + 2])) < 1e-15);
        ig_posterior_free(p);
    }
}

/* Responses drawn from a planted embedding for every triplet not containing
 * stimulus `skip`, `reps` times each. */
static size_t planted_responses(const double *X, int n, int d, int reps, int skip, double tau,
                                Triplet *t)
{
    Xrng r;
    xrng_seed(&r, 99);
    RespModel m = {RESP_SOFTMAX, tau};
    size_t q = 0;
    for (int a = 0; a < n; a++)
        for (int b = a + 1; b < n; b++)
            for (int c = b + 1; c < n; c++) {
                if (a == skip || b == skip || c == skip)
                    continue;
                double d3[3] = {0, 0, 0};
                for (int j = 0; j < d; j++) {
                    double u = X[a * d + j] - X[b * d + j], v = X[a * d + j] - X[c * d + j],
                           w = X[b * d + j] - X[c * d + j];
                    d3[0] += u * u;
                    d3[1] += v * v;
                    d3[2] += w * w;
                }
                double p[3];
                resp_probs3(&m, d3[0], d3[1], d3[2], p);
                for (int k = 0; k < reps; k++) {
                    double u = xrng_uniform(&r);
                    t[q++] = u < p[0]          ? (Triplet){a, b, c, TRIPLET_ODD, 1}
                             : u < p[0] + p[1] ? (Triplet){a, c, b, TRIPLET_ODD, 1}
                                               : (Triplet){b, c, a, TRIPLET_ODD, 1};
                }
            }
    return q;
}

static double mean_ig_without(const IgPosterior *p, int n, int skip)
{
    double s = 0;
    int c0 = 0;
    for (int a = 0; a < n; a++)
        for (int b = a + 1; b < n; b++)
            for (int c = b + 1; c < n; c++)
                if (a != skip && b != skip && c != skip) {
                    s += ig_triplet(p, a, b, c);
                    c0++;
                }
    return s / c0;
}

static void posterior_shrinks_with_data(void **state)
{
    (void)state;
    enum { N = 12, D = 2 };
    double X[N * D];
    Xrng r;
    xrng_seed(&r, 3);
    for (int q = 0; q < N * D; q++)
        X[q] = 2.0 * xrng_normal(&r);
    Triplet *t = malloc(220 * 8 * sizeof *t);
    assert_non_null(t);
    RespModel m = {RESP_SOFTMAX, 0.5};
    IgSettings st;
    ig_default_settings(&st);
    double prev_sd = INFINITY, prev_ig = INFINITY;
    int reps[3] = {1, 3, 8};
    for (int k = 0; k < 3; k++) {
        /* Stimulus 11 never appears. */
        size_t nt = planted_responses(X, N, D, reps[k], 11, 0.5, t);
        IgPosterior *p = NULL;
        IgPosteriorInfo info;
        char *err = NULL;
        assert_int_equal(ig_posterior_build(&m, X, N, D, t, nt, &st, &p, &info, &err), 0);
        assert_null(err);
        /* More data: narrower posterior, lower mean IG among seen stimuli. */
        assert_true(info.mean_sd < prev_sd);
        double ig_seen = mean_ig_without(p, N, 11);
        assert_true(ig_seen < prev_ig);
        prev_sd = info.mean_sd;
        prev_ig = ig_seen;
        /* The unseen stimulus keeps the prior: its triplets score higher. */
        double ig_new = 0;
        for (int b = 0; b < N - 1; b++)
            for (int c = b + 1; c < N - 1; c++)
                ig_new += ig_triplet(p, b, c, 11);
        ig_new /= (N - 1) * (N - 2) / 2;
        assert_true(ig_new > 2 * ig_seen);
        /* Well-determined stimuli stay near their fitted position. */
        const double *mu = ig_posterior_mean(p, 0);
        assert_true(hypot(mu[0] - X[0], mu[1] - X[1]) < info.sigma_prior);
        assert_true(info.min_ess >= 1);
        ig_posterior_free(p);
    }
    /* Same seed, same posterior: deterministic. */
    size_t nt = planted_responses(X, N, D, 3, 11, 0.5, t);
    IgPosterior *p1 = NULL, *p2 = NULL;
    assert_int_equal(ig_posterior_build(&m, X, N, D, t, nt, &st, &p1, NULL, NULL), 0);
    assert_int_equal(ig_posterior_build(&m, X, N, D, t, nt, &st, &p2, NULL, NULL), 0);
    assert_true(ig_triplet(p1, 1, 2, 3) == ig_triplet(p2, 1, 2, 3));
    ig_posterior_free(p1);
    ig_posterior_free(p2);
    free(t);
}

/* Spread over seeds of the mean |IG(seed) - IG(other seed)| over all
 * triplets, for the draws given by `balanced`. */
static double seed_spread(const RespModel *m, const double *X, int n, int d, const Triplet *t,
                          size_t nt, int balanced)
{
    enum { SEEDS = 6 };
    IgSettings st;
    ig_default_settings(&st);
    st.balanced = balanced;
    int nc = n * (n - 1) * (n - 2) / 6;
    double *ig = malloc((size_t)SEEDS * nc * sizeof *ig);
    assert_non_null(ig);
    for (int sd = 0; sd < SEEDS; sd++) {
        st.seed = 100 + (uint64_t)sd;
        IgPosterior *p = NULL;
        assert_int_equal(ig_posterior_build(m, X, n, d, t, nt, &st, &p, NULL, NULL), 0);
        int q = 0;
        for (int a = 0; a < n; a++)
            for (int b = a + 1; b < n; b++)
                for (int c = b + 1; c < n; c++)
                    ig[(size_t)sd * nc + q++] = ig_triplet(p, a, b, c);
        ig_posterior_free(p);
    }
    double s = 0;
    for (int x = 0; x < SEEDS; x++)
        for (int y = 0; y < x; y++)
            for (int q = 0; q < nc; q++)
                s += fabs(ig[(size_t)x * nc + q] - ig[(size_t)y * nc + q]);
    free(ig);
    return s / (SEEDS * (SEEDS - 1) / 2) / nc;
}

static void balanced_draws_vary_less_across_seeds(void **state)
{
    (void)state;
    enum { N = 12, D = 3 };
    double X[N * D];
    Xrng r;
    xrng_seed(&r, 5);
    for (int q = 0; q < N * D; q++)
        X[q] = 1.5 * xrng_normal(&r);
    Triplet *t = malloc(220 * 2 * sizeof *t);
    assert_non_null(t);
    size_t nt = planted_responses(X, N, D, 2, 11, 0.5, t);
    RespModel m = {RESP_SOFTMAX, 0.5};
    double plain = seed_spread(&m, X, N, D, t, nt, 0);
    double balanced = seed_spread(&m, X, N, D, t, nt, 1);
    assert_true(plain > 0);
    assert_true(balanced < 0.9 * plain);
    free(t);
}

/* EPIG: a candidate's answer is only informative about targets sharing a
 * stimulus with it, and about its own next answer at most what it is about
 * the embedding (y - X - y* is a Markov chain, so I(y; y*) <= I(y; X) holds
 * for the samples' mixture exactly). */
static void epig_bounds(void **state)
{
    (void)state;
    enum { N = 10, D = 2 };
    double X[N * D];
    Xrng r;
    xrng_seed(&r, 11);
    for (int q = 0; q < N * D; q++)
        X[q] = 1.5 * xrng_normal(&r);
    Triplet *t = malloc(120 * sizeof *t);
    assert_non_null(t);
    size_t nt = planted_responses(X, N, D, 1, 9, 0.5, t);
    RespModel m = {RESP_SOFTMAX, 0.5};
    IgPosterior *p = NULL;
    assert_int_equal(ig_posterior_build(&m, X, N, D, t, nt, NULL, &p, NULL, NULL), 0);
    /* The most informative triplet with the unseen stimulus 9. */
    int self[3] = {0, 1, 9};
    for (int a = 0; a < 9; a++)
        for (int b = a + 1; b < 9; b++)
            if (ig_triplet(p, a, b, 9) > ig_triplet(p, self[0], self[1], 9)) {
                self[0] = a;
                self[1] = b;
            }
    IgTargets *T = NULL;
    assert_int_equal(ig_targets_new(p, self, 1, &T, NULL), 0);
    double ig = ig_triplet(p, self[0], self[1], 9), e = ig_epig(p, T, 9, self[1], self[0]);
    assert_true(ig > 0.3);
    assert_true(e > 0.1 * ig);
    assert_true(e <= ig + 1e-12);
    /* Disjoint from the target: nothing. */
    int far[3], nf = 0;
    for (int a = 0; a < 9 && nf < 3; a++)
        if (a != self[0] && a != self[1])
            far[nf++] = a;
    assert_true(ig_epig(p, T, far[0], far[1], far[2]) == 0);
    assert_true(ig_epig(p, T, far[0], far[1], self[0]) > 0);
    ig_targets_free(T);
    /* Two targets: the mean of the two; a target sharing two stimuli with
     * the candidate counts once. */
    int two[6] = {0, 1, 2, 3, 4, 6};
    assert_int_equal(ig_targets_new(p, two, 2, &T, NULL), 0);
    IgTargets *T1 = NULL;
    assert_int_equal(ig_targets_new(p, two, 1, &T1, NULL), 0);
    double e2 = ig_epig(p, T, 0, 1, 7), e1 = ig_epig(p, T1, 0, 1, 7);
    assert_true(e1 > 0);
    assert_true(fabs(e2 - e1 / 2) < 1e-12);
    assert_true(ig_epig(p, T, 0, 1, 99) < 0);
    assert_true(ig_epig(p, T, 0, 1, 1) < 0);
    ig_targets_free(T);
    ig_targets_free(T1);
    /* Against the formula computed by hand from explicit samples. */
    enum { S = 6 };
    double smp[S * N * D];
    for (int q = 0; q < S * N * D; q++)
        smp[q] = xrng_normal(&r);
    IgPosterior *ps = NULL;
    assert_int_equal(ig_posterior_from_samples(&m, smp, S, N, D, &ps, NULL), 0);
    int tg[3] = {3, 4, 8};
    assert_int_equal(ig_targets_new(ps, tg, 1, &T, NULL), 0);
    double J[3][3] = {{0}}, my[3] = {0}, mz[3] = {0};
    for (int sm = 0; sm < S; sm++) {
        const double *x = smp + (size_t)sm * N * D;
#define SQD(i, j) ((x[(i)*D] - x[(j)*D]) * (x[(i)*D] - x[(j)*D]) + (x[(i)*D + 1] - x[(j)*D + 1]) * (x[(i)*D + 1] - x[(j)*D + 1]))
        double py[3], pz[3];
        resp_probs3(&m, SQD(1, 3), SQD(1, 5), SQD(3, 5), py);
        resp_probs3(&m, SQD(3, 4), SQD(3, 8), SQD(4, 8), pz);
#undef SQD
        for (int y = 0; y < 3; y++) {
            my[y] += py[y] / S;
            mz[y] += pz[y] / S;
            for (int z = 0; z < 3; z++)
                J[y][z] += py[y] * pz[z] / S;
        }
    }
    double mi = 0;
    for (int y = 0; y < 3; y++)
        for (int z = 0; z < 3; z++)
            mi += J[y][z] * log(J[y][z] / (my[y] * mz[z]));
    assert_true(mi > 1e-4);
    assert_true(fabs(ig_epig(ps, T, 5, 3, 1) - mi / log(2)) < 1e-12);
    ig_targets_free(T);
    ig_posterior_free(ps);
    int bad[3] = {0, 0, 1};
    char *err = NULL;
    assert_int_equal(ig_targets_new(p, bad, 1, &T, &err), -1);
    assert_non_null(err);
    free(err);
    ig_posterior_free(p);
    free(t);
}

static void build_rejects_bad_input(void **state)
{
    (void)state;
    double X[6] = {0, 0, 1, 0, 0, 1};
    Triplet bad = {0, 1, 5, TRIPLET_ODD, 1};
    RespModel m = {RESP_SOFTMAX, 1};
    IgPosterior *p = NULL;
    char *err = NULL;
    assert_int_equal(ig_posterior_build(&m, X, 3, 2, &bad, 1, NULL, &p, NULL, &err), -1);
    assert_null(p);
    assert_non_null(err);
    free(err);
    err = NULL;
    RespModel zero = {RESP_SOFTMAX, 0};
    Triplet ok = {0, 1, 2, TRIPLET_ODD, 1};
    assert_int_equal(ig_posterior_build(&zero, X, 3, 2, &ok, 1, NULL, &p, NULL, &err), -1);
    assert_non_null(err);
    free(err);
    /* Classic triplets are accepted. */
    Triplet cl = {0, 1, 2, TRIPLET_CLASSIC, 2};
    assert_int_equal(ig_posterior_build(&m, X, 3, 2, &cl, 1, NULL, &p, NULL, NULL), 0);
    assert_true(ig_triplet(p, 0, 1, 2) >= 0);
    ig_posterior_free(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(known_answers_from_probabilities),
        cmocka_unit_test(identical_samples_give_zero),
        cmocka_unit_test(two_certain_disjoint_outcomes_give_one_bit),
        cmocka_unit_test(far_apart_samples_do_not_underflow),
        cmocka_unit_test(tables_match_plain_formula),
        cmocka_unit_test(posterior_shrinks_with_data),
        cmocka_unit_test(balanced_draws_vary_less_across_seeds),
        cmocka_unit_test(epig_bounds),
        cmocka_unit_test(build_rejects_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
