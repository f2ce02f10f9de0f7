/* test_match_stats.c: the matching study's statistics (analysis/match_stats.c)
 * against reference values (scipy's exact Wilcoxon p for Darwin's data,
 * brute-force enumeration with ties, numerically integrated Student t), the
 * error metrics, curves and summaries, and the balanced Latin square
 * (server/study/match_protocol.c). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "match_protocol.h"
#include "match_stats.h"
#include "xrng.h"

static void t_cdf_reference(void **state)
{
    (void)state;
    assert_float_equal(match_t_cdf(0, 5), 0.5, 1e-12);
    assert_float_equal(match_t_cdf(1, 1), 0.75, 1e-12); /* Cauchy */
    /* numerical integration of the t density (Python, 2e5 trapezoids, ~1e-8) */
    assert_float_equal(match_t_cdf(-2.5, 7), 0.0204961129715, 1e-7);
    /* the two-sided 5% critical value of t with 10 df is 2.228138852 */
    assert_float_equal(2 * match_t_cdf(-2.228138852, 10), 0.05, 1e-8);
    assert_float_equal(match_t_cdf(3, 1e6), 0.5 * erfc(-3 / sqrt(2.0)), 1e-5);
}

static void wilcoxon_exact_darwin(void **state)
{
    (void)state;
    /* Darwin's Zea mays differences; scipy.stats.wilcoxon gives W = 24,
     * p = 0.041259765625 (exact). */
    double d[] = {6, 8, 14, 16, 23, 24, 28, 29, 41, -48, 49, 56, 60, -67, 75};
    double wp;
    int exact;
    double p = match_wilcoxon_p(d, 15, &wp, &exact);
    assert_int_equal(exact, 1);
    assert_float_equal(wp, 120 - 24, 1e-12);
    assert_float_equal(p, 0.041259765625, 1e-15);
}

static void wilcoxon_exact_ties(void **state)
{
    (void)state;
    /* Tied |d| get average ranks; the exact p is over the 2^10 sign flips
     * (brute force in Python: W+ = 44.5, p = 0.087890625). */
    double d[] = {1, -1, 2, 2, 3, -4, 5, 5, 6, -0.5};
    double wp;
    int exact;
    double p = match_wilcoxon_p(d, 10, &wp, &exact);
    assert_int_equal(exact, 1);
    assert_float_equal(wp, 44.5, 1e-12);
    assert_float_equal(p, 0.087890625, 1e-15);
}

static void wilcoxon_normal_large(void **state)
{
    (void)state;
    /* n = 60 > the exact limit: normal approximation, which for a large
     * n without ties agrees with the exact value to ~1e-3. */
    double d[60];
    for (int i = 0; i < 60; i++)
        d[i] = (i % 3 == 0 ? -1 : 1) * (i + 1);
    double wp;
    int exact;
    double p = match_wilcoxon_p(d, 60, &wp, &exact);
    assert_int_equal(exact, 0);
    double p50 = match_wilcoxon_p(d, 50, &wp, &exact); /* exact */
    assert_int_equal(exact, 1);
    assert_true(p > 0 && p < 1 && p50 > 0 && p50 < 1);
    /* compare the approximation against exact at the same n = 50 */
    double mean = 50 * 51 / 4.0, var = 50 * 51 * 101 / 24.0;
    double z = (fabs(wp - mean) - 0.5) / sqrt(var);
    assert_float_equal(p50, erfc(z / sqrt(2.0)), 2e-3);
}

static void paired_test_basic(void **state)
{
    (void)state;
    double a[] = {5, 6, 7, 8, 9, NAN}, b[] = {4, 4.5, 6.8, 6, 8.1, 1};
    MatchPairedTest t;
    match_paired_test(a, b, 6, &t);
    assert_int_equal(t.n, 5); /* the NAN pair is skipped */
    assert_float_equal(t.mean_diff, (1 + 1.5 + 0.2 + 2 + 0.9) / 5, 1e-12);
    assert_float_equal(t.df, 4, 0);
    /* sd of d = {1, 1.5, .2, 2, .9}: mean 1.12 */
    double ss = 0, dd[] = {1, 1.5, 0.2, 2, 0.9};
    for (int i = 0; i < 5; i++)
        ss += (dd[i] - 1.12) * (dd[i] - 1.12);
    double tv = 1.12 / (sqrt(ss / 4) / sqrt(5.0));
    assert_float_equal(t.t, tv, 1e-12);
    assert_float_equal(t.p_t, 2 * match_t_cdf(-tv, 4), 1e-12);
    assert_int_equal(t.n_nonzero, 5);
    assert_float_equal(t.w_plus, 15, 0);
    assert_float_equal(t.p_w, 2.0 / 32, 1e-15); /* all five positive */
    /* all equal: no evidence either way */
    match_paired_test(a, a, 5, &t);
    assert_float_equal(t.p_w, 1, 0);
    assert_float_equal(t.p_t, 1, 0);
}

/* An analytic "space" for the image metrics: a 1-D highlight whose width and
 * height follow x (a stand-in renderer for the unit test only). */
static int toy_render(void *ctx, const double *x, float *out)
{
    int n = *(int *)ctx;
    for (int i = 0; i < n; i++) {
        double u = (i - n / 2.0) / n;
        out[i] = (float)(0.2 + 0.5 / (1 + exp(-x[1])) * exp(-u * u / (0.01 + x[0] * x[0])));
    }
    return 0;
}

static void errors_and_curve(void **state)
{
    (void)state;
    int npix = 64;
    double lo[2] = {-1, -2}, hi[2] = {1, 2};
    MatchMetricSpace sp = {2, lo, hi, toy_render, &npix, npix};
    double t[2] = {0.5, 0}, x[2] = {0.1, 1};
    MatchError e;
    char *err = NULL;
    assert_int_equal(match_error(&sp, x, t, NULL, &e, &err), 0);
    assert_float_equal(e.space_dist, sqrt(0.16 + 1), 1e-12);
    assert_float_equal(e.param_mse, (0.04 + 1.0 / 16) / 2, 1e-12);
    assert_true(e.image_mse > 0 && e.cuberoot > 0);
    assert_int_equal(match_error(&sp, t, t, NULL, &e, &err), 0);
    assert_float_equal(e.space_dist, 0, 0);
    assert_float_equal(e.image_mse, 0, 0);
    assert_float_equal(e.cuberoot, 0, 0);
    /* a trial walking to the target: the curve starts at the start point */
    double start[2] = {-0.5, -1}, p1[2] = {0, -0.5}, p2[2] = {0.5, 0};
    MatchOpRec ops[2] = {{MATCH_OP_GRID, 1500, p1}, {MATCH_OP_SLIDER, 4000, p2}};
    MatchTrialRec tr = {0, 0, 1, 5000, start, t, p2, ops, 2, 4};
    MatchCurvePoint *c;
    int n;
    assert_int_equal(match_error_curve(&sp, &tr, &c, &n, &err), 0);
    assert_int_equal(n, 3);
    assert_float_equal(c[0].t_s, 0, 0);
    assert_float_equal(c[1].t_s, 1.5, 1e-12);
    assert_float_equal(c[2].space_dist, 0, 0);
    assert_true(c[0].space_dist > c[1].space_dist);
    assert_true(c[0].cuberoot > 0 && c[2].cuberoot == 0);
    free(c);
    MatchTrialStats st;
    assert_int_equal(match_trial_stats(&sp, &tr, 1, &st, &err), 0);
    assert_int_equal(st.n_ops[MATCH_OP_GRID], 1);
    assert_float_equal(st.grid_share, 0.5, 0);
    assert_float_equal(match_metric_value(&tr, &st, MATCH_METRIC_TIME), 5, 0);
    assert_float_equal(match_metric_value(&tr, &st, MATCH_METRIC_RATING), 4, 0);
    assert_null(err);
}

/* Two conditions, 12 participants: condition 3 is slower and less accurate
 * by construction; the comparison must find it, and not find a difference
 * between two draws of the same condition. */
static void compare_conditions(void **state)
{
    (void)state;
    enum { P = 12, T = 2 };
    MatchTrialRec tr[P * T * 2];
    double pts[P * T * 2][3][2];
    Xrng rng;
    xrng_seed(&rng, 7);
    int n = 0;
    for (int p = 0; p < P; p++)
        for (int t = 0; t < T; t++)
            for (int c = 0; c < 2; c++) {
                double (*x)[2] = pts[n];
                x[0][0] = x[0][1] = 0;                            /* start */
                x[1][0] = 1, x[1][1] = -1;                        /* target */
                double e = (c ? 0.3 : 0.1) * (0.5 + xrng_uniform(&rng));
                x[2][0] = 1 + e, x[2][1] = -1;                    /* final */
                tr[n] = (MatchTrialRec){p, t, c ? 3 : 1, (c ? 60000 : 40000) * (0.7 + 0.6 * xrng_uniform(&rng)),
                                        x[0], x[1], x[2], NULL, 0, 3 + c};
                n++;
            }
    MatchMetricSpace sp = {2, NULL, NULL, NULL, NULL, 0};
    MatchTrialStats st[P * T * 2];
    char *err = NULL;
    assert_int_equal(match_trial_stats(&sp, tr, n, st, &err), 0);
    MatchPairedTest pt;
    match_compare(tr, st, n, -1, 1, 3, MATCH_METRIC_SPACE, &pt);
    assert_int_equal(pt.n, P);
    assert_true(pt.mean_diff < 0);
    assert_true(pt.p_w < 0.01 && pt.p_t < 0.01);
    match_compare(tr, st, n, 0, 1, 3, MATCH_METRIC_TIME, &pt);
    assert_true(pt.p_w < 0.05);
    /* ratings differ by exactly 1 for everyone: Wilcoxon p = 2 / 2^12 */
    match_compare(tr, st, n, 1, 1, 3, MATCH_METRIC_RATING, &pt);
    assert_float_equal(pt.p_w, 2.0 / 4096, 1e-15);
    MatchSummary s = match_summary(tr, st, n, -1, 3, MATCH_METRIC_RATING);
    assert_int_equal(s.n, P * T);
    assert_float_equal(s.mean, 4, 0);
    assert_float_equal(s.sd, 0, 0);
    s = match_summary(tr, st, n, 0, 1, MATCH_METRIC_GRID_SHARE); /* no ops: NAN share */
    assert_int_equal(s.n, 0);
}

static void latin_square_balanced(void **state)
{
    (void)state;
    for (int n = 1; n <= 9; n++) {
        int rows = match_latin_rows(n);
        assert_int_equal(rows, n % 2 ? 2 * n : n);
        int pos[9][9] = {{0}}, follow[9][9] = {{0}};
        for (int r = 0; r < rows; r++) {
            int o[9], seen[9] = {0};
            match_latin_order(n, r, o);
            for (int j = 0; j < n; j++) {
                assert_true(o[j] >= 0 && o[j] < n);
                assert_int_equal(seen[o[j]]++, 0); /* a permutation */
                pos[o[j]][j]++;
                if (j)
                    follow[o[j - 1]][o[j]]++;
            }
        }
        for (int a = 0; a < n; a++)
            for (int b = 0; b < n; b++) {
                /* every item in every position equally often */
                assert_int_equal(pos[a][b], rows / n);
                /* every ordered pair adjacent equally often (Williams) */
                if (a != b)
                    assert_int_equal(follow[a][b], rows / n);
            }
        int o1[9], o2[9];
        match_latin_order(n, 3, o1);
        match_latin_order(n, 3 + rows, o2); /* participant numbers wrap */
        assert_memory_equal(o1, o2, sizeof(int) * (size_t)n);
    }
}

static void op_and_phase_names(void **state)
{
    (void)state;
    for (int i = 0; i < MATCH_OP_TYPES; i++)
        assert_int_equal(match_op_from_name(match_op_name((MatchOpType)i)), i);
    assert_int_equal(match_op_from_name("drag"), -1);
    assert_int_equal(match_op_from_name(NULL), -1);
    for (int i = 0; i <= MPHASE_DONE; i++)
        assert_int_equal(match_phase_from_name(match_phase_name((MatchPhase)i)), i);
    assert_int_equal(match_phase_from_name("x"), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(t_cdf_reference),       cmocka_unit_test(wilcoxon_exact_darwin),
        cmocka_unit_test(wilcoxon_exact_ties),   cmocka_unit_test(wilcoxon_normal_large),
        cmocka_unit_test(paired_test_basic),     cmocka_unit_test(errors_and_curve),
        cmocka_unit_test(compare_conditions),    cmocka_unit_test(latin_square_balanced),
        cmocka_unit_test(op_and_phase_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
