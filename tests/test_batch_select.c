/* test_batch_select.c: candidate enumeration, the selection rule's floor and
 * cap, random batches, and the adaptive step's batch options (random share,
 * draws in proportion to IG, λ per response). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "adaptive.h"
#include "batch_select.h"
#include "xrng.h"

static void ranks_are_a_bijection(void **state)
{
    (void)state;
    assert_int_equal(select_num_triplets(39), 9139);
    assert_int_equal(select_num_triplets(2), 0);
    enum { N = 10 };
    unsigned char seen[120] = {0};
    for (int a = 0; a < N; a++)
        for (int b = a + 1; b < N; b++)
            for (int c = b + 1; c < N; c++) {
                uint64_t r = select_rank(c, a, b);
                assert_true(r < 120);
                assert_int_equal(seen[r], 0);
                seen[r] = 1;
                assert_int_equal(select_rank(a, b, c), r);
            }
}

static void candidates_skip_asked(void **state)
{
    (void)state;
    int asked[] = {0, 1, 2, 9, 8, 7, 2, 1, 0, 3, 5, 4};
    int *abc = NULL;
    size_t nc = 0;
    assert_int_equal(select_candidates(10, asked, 4, NULL, 1, &abc, &nc, NULL), 0);
    assert_int_equal(nc, 117);
    for (size_t q = 0; q < nc; q++) {
        assert_true(abc[3 * q] < abc[3 * q + 1] && abc[3 * q + 1] < abc[3 * q + 2]);
        uint64_t r = select_rank(abc[3 * q], abc[3 * q + 1], abc[3 * q + 2]);
        assert_true(r != select_rank(0, 1, 2) && r != select_rank(7, 8, 9) && r != select_rank(3, 4, 5));
    }
    free(abc);
    /* Random candidate mode when C(n,3) is above the limit. */
    SelectSettings st;
    select_default_settings(&st);
    st.full_limit = 100;
    st.random_candidates = 60;
    assert_int_equal(select_candidates(10, asked, 4, &st, 5, &abc, &nc, NULL), 0);
    assert_int_equal(nc, 60);
    unsigned char seen[120] = {0};
    for (size_t q = 0; q < nc; q++) {
        uint64_t r = select_rank(abc[3 * q], abc[3 * q + 1], abc[3 * q + 2]);
        assert_int_equal(seen[r], 0);
        seen[r] = 1;
        assert_true(r != select_rank(0, 1, 2) && r != select_rank(7, 8, 9) && r != select_rank(3, 4, 5));
    }
    free(abc);
    /* More wanted than exist: all the unasked ones. */
    st.random_candidates = 1000;
    assert_int_equal(select_candidates(10, asked, 4, &st, 5, &abc, &nc, NULL), 0);
    assert_int_equal(nc, 117);
    free(abc);
    char *err = NULL;
    int bad[] = {0, 0, 1};
    assert_int_equal(select_candidates(10, bad, 1, NULL, 1, &abc, &nc, &err), -1);
    assert_non_null(err);
    free(err);
}

static void floor_and_cap_keep_stimuli_represented(void **state)
{
    (void)state;
    enum { N = 12, B = 40 };
    int *abc = NULL;
    size_t nc = 0;
    assert_int_equal(select_candidates(N, NULL, 0, NULL, 1, &abc, &nc, NULL), 0);
    assert_int_equal(nc, 220);
    /* IG is huge for anything with stimulus 0, then decreasing with the
     * smallest index: unconstrained top-B would be all about 0 and 1. */
    double *ig = malloc(nc * sizeof *ig);
    for (size_t q = 0; q < nc; q++)
        ig[q] = (abc[3 * q] == 0 ? 10.0 : 1.0) / (1 + abc[3 * q] + abc[3 * q + 1]);
    size_t chosen[B], k = 0;
    SelectSettings st;
    select_default_settings(&st);
    assert_int_equal(select_batch(N, abc, ig, nc, B, &st, chosen, &k, NULL), 0);
    assert_int_equal(k, B);
    int cnt[N] = {0};
    for (size_t q = 0; q < k; q++)
        for (int j = 0; j < 3; j++)
            cnt[abc[3 * chosen[q] + j]]++;
    double fair = 3.0 * B / N;
    int floor_q = (int)ceil(st.min_share * fair), cap_q = (int)ceil(st.max_share * fair);
    for (int i = 0; i < N; i++) {
        assert_true(cnt[i] >= floor_q);
        assert_true(cnt[i] <= cap_q);
    }
    assert_int_equal(cnt[0], cap_q); /* the favourite is used up to the cap */
    /* Distinct, and in decreasing IG. */
    for (size_t q = 0; q < k; q++)
        for (size_t r = q + 1; r < k; r++) {
            assert_true(chosen[q] != chosen[r]);
            assert_true(ig[chosen[q]] >= ig[chosen[r]]);
        }
    /* Without floor and cap it is plain top-B. */
    st.min_share = 0;
    st.max_share = 1e9;
    assert_int_equal(select_batch(N, abc, ig, nc, B, &st, chosen, &k, NULL), 0);
    double worst = INFINITY;
    for (size_t q = 0; q < k; q++)
        worst = fmin(worst, ig[chosen[q]]);
    size_t better = 0;
    for (size_t q = 0; q < nc; q++)
        better += ig[q] > worst;
    assert_true(better < B);
    /* Fewer candidates than the batch: all of them. */
    size_t all[220];
    assert_int_equal(select_batch(N, abc, ig, 30, 100, NULL, all, &k, NULL), 0);
    assert_int_equal(k, 30);
    free(ig);
    free(abc);
}

static void random_batches(void **state)
{
    (void)state;
    int asked[] = {0, 1, 2};
    int *a = NULL, *b = NULL;
    size_t na = 0, nb = 0;
    assert_int_equal(select_random(39, asked, 1, 400, 11, &a, &na, NULL), 0);
    assert_int_equal(select_random(39, asked, 1, 400, 11, &b, &nb, NULL), 0);
    assert_int_equal(na, 400);
    assert_memory_equal(a, b, 400 * 3 * sizeof(int)); /* same seed, same batch */
    unsigned char *seen = calloc(9139, 1);
    for (size_t q = 0; q < na; q++) {
        uint64_t r = select_rank(a[3 * q], a[3 * q + 1], a[3 * q + 2]);
        assert_int_equal(seen[r], 0);
        seen[r] = 1;
    }
    assert_int_equal(seen[select_rank(0, 1, 2)], 0);
    free(seen);
    free(a);
    free(b);
    assert_int_equal(select_random(4, asked, 1, 10, 1, &a, &na, NULL), 0);
    assert_int_equal(na, 3);
    free(a);
}

/* One adaptive step on a planted 2-D truth for n = 12 (220 triplets), the
 * first 40 asked with 3 noise-free answers each. */
static void step(const AdaptiveSettings *st, AdaptiveResult *r, int *asked, size_t *na)
{
    enum { N = 12 };
    double X[N * 2];
    Xrng g;
    xrng_seed(&g, 3);
    for (int q = 0; q < N * 2; q++)
        X[q] = xrng_normal(&g);
    Triplet t[120];
    size_t nt = 0;
    int *abc = NULL;
    size_t nb = 0;
    assert_int_equal(select_random(N, NULL, 0, 40, 5, &abc, &nb, NULL), 0);
    for (size_t q = 0; q < nb; q++) {
        int a = abc[3 * q], b = abc[3 * q + 1], c = abc[3 * q + 2];
        double d[3] = {hypot(X[2 * a] - X[2 * b], X[2 * a + 1] - X[2 * b + 1]),
                       hypot(X[2 * a] - X[2 * c], X[2 * a + 1] - X[2 * c + 1]),
                       hypot(X[2 * b] - X[2 * c], X[2 * b + 1] - X[2 * c + 1])};
        Triplet x = d[0] < d[1] && d[0] < d[2] ? (Triplet){a, b, c, TRIPLET_ODD, 3}
                    : d[1] < d[2]              ? (Triplet){a, c, b, TRIPLET_ODD, 3}
                                               : (Triplet){b, c, a, TRIPLET_ODD, 3};
        t[nt++] = x;
    }
    memcpy(asked, abc, nb * 3 * sizeof *asked);
    *na = nb;
    free(abc);
    char *err = NULL;
    int rc = adaptive_step(N, t, nt, asked, nb, 30, NULL, st, 7, r, &err);
    if (rc < 0)
        fail_msg("adaptive step: %s", err);
}

static void adaptive_batch_options(void **state)
{
    (void)state;
    int asked[120];
    size_t na = 0;
    AdaptiveSettings st;
    adaptive_default_settings(&st);
    st.lambda = 1; /* 120 answers: λ = 26 would fit K = 0 */
    st.gnmds.max_cpu_seconds = 0;
    assert_true(st.sample_power == 1); /* the default: draws in proportion to IG */
    st.sample_power = 0;               /* the top-IG rule first */
    AdaptiveResult top, mix, pw;
    step(&st, &top, asked, &na);
    assert_int_equal(top.count, 30);
    assert_true(top.lambda == st.lambda);
    /* A share at random: the IG part is the top rule's 20 best, the rest
     * are other unasked triplets; the batch is full and has no repeat. */
    st.random_share = 1.0 / 3;
    step(&st, &mix, asked, &na);
    assert_int_equal(mix.count, 30);
    unsigned char seen[220] = {0};
    for (size_t q = 0; q < 30; q++) {
        uint64_t r = select_rank(mix.abc[3 * q], mix.abc[3 * q + 1], mix.abc[3 * q + 2]);
        assert_int_equal(seen[r], 0);
        seen[r] = 1;
    }
    for (size_t q = 0; q < na; q++)
        assert_int_equal(seen[select_rank(asked[3 * q], asked[3 * q + 1], asked[3 * q + 2])], 0);
    int in_top = 0;
    for (size_t q = 0; q < 30; q++)
        for (size_t u = 0; u < 30; u++)
            in_top += memcmp(mix.abc + 3 * q, top.abc + 3 * u, 3 * sizeof(int)) == 0;
    assert_true(in_top >= 20 && in_top < 30);
    /* Draws in proportion to IG: a full batch of distinct triplets, not the top one. */
    st.random_share = 0;
    st.sample_power = 1;
    step(&st, &pw, asked, &na);
    assert_int_equal(pw.count, 30);
    int same = 0;
    for (size_t q = 0; q < 30; q++)
        for (size_t u = 0; u < 30; u++)
            same += memcmp(pw.abc + 3 * q, top.abc + 3 * u, 3 * sizeof(int)) == 0;
    assert_true(same < 30);
    adaptive_result_clear(&pw);
    /* λ follows the data: 120 responses of the 480 at which λ holds fit at
     * half of λ with the default power 0.5, a quarter with power 1. */
    st.sample_power = 0;
    st.lambda_responses = 480;
    step(&st, &pw, asked, &na);
    assert_true(fabs(pw.lambda - st.lambda / 2) < 1e-12);
    adaptive_result_clear(&pw);
    st.lambda_power = 1;
    step(&st, &pw, asked, &na);
    assert_true(fabs(pw.lambda - st.lambda / 4) < 1e-12);
    adaptive_result_clear(&pw);
    adaptive_result_clear(&top);
    adaptive_result_clear(&mix);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ranks_are_a_bijection),
        cmocka_unit_test(candidates_skip_asked),
        cmocka_unit_test(floor_and_cap_keep_stimuli_represented),
        cmocka_unit_test(random_batches),
        cmocka_unit_test(adaptive_batch_options),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
