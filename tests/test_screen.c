/* test_screen.c: the fair screening rule's statistics (server/study/screen.c):
 * the honest minimum of consistent repeats, the agreement Z and its
 * calibration-free null (a random clicker passes ~1%), the power condition,
 * and the outcome of a display. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "screen.h"
#include "xrng.h"

static void honest_consistency_is_shrunk_and_floored(void **state)
{
    (void)state;
    assert_true(fabs(screen_honest_consistency(-1) - SCREEN_PRIOR_CONSISTENCY) < 1e-12);
    assert_true(fabs(screen_honest_consistency(1.0) - (1.0 / 3 + 0.5)) < 1e-12);
    assert_true(fabs(screen_honest_consistency(0.8) - (1.0 / 3 + 0.75 * (0.8 - 1.0 / 3))) < 1e-12);
    assert_true(fabs(screen_honest_consistency(0.34) - SCREEN_PRIOR_CONSISTENCY) < 1e-12);
}

/* Pr(Bin(n, h) < k) by brute force. */
static double below(int n, double h, int k)
{
    double p = 0;
    for (int j = 0; j < k; j++) {
        double c = 1;
        for (int i = 0; i < j; i++)
            c = c * (n - i) / (i + 1);
        p += c * pow(h, j) * pow(1 - h, n - j);
    }
    return p;
}

static void repeats_min_is_the_honest_one_percent_point(void **state)
{
    (void)state;
    double h[10];
    for (double v = 0.55; v <= 0.9 + 1e-9; v += 0.05) {
        for (int i = 0; i < 10; i++)
            h[i] = v;
        int k = screen_repeats_min(h, 10);
        assert_true(below(10, v, k) <= SCREEN_ALPHA_HONEST);
        assert_true(below(10, v, k + 1) > SCREEN_ALPHA_HONEST);
    }
    for (int i = 0; i < 10; i++)
        h[i] = 0.9;
    assert_int_equal(screen_repeats_min(h, 10), 6); /* 5 of 10 is Pr 0.16% at 0.9 */
    for (int i = 0; i < 10; i++)
        h[i] = 0.55;
    assert_int_equal(screen_repeats_min(h, 10), 2); /* the no-fit prior: only 0 or 1 of 10 fail */
    assert_int_equal(screen_repeats_min(h, 1), 0);  /* one repeat never rejects */
    assert_int_equal(screen_repeats_min(h, 0), 0);
}

static void reference_weighs_the_crowd_against_the_fit(void **state)
{
    (void)state;
    double none[3] = {0, 0, 0}, crowd[3] = {4, 0, 0}, fit[3] = {0.7, 0.2, 0.1}, p[3];
    screen_reference(none, NULL, p); /* nothing known: uniform */
    for (int k = 0; k < 3; k++)
        assert_true(fabs(p[k] - 1.0 / 3) < 1e-12);
    screen_reference(none, fit, p); /* the fit alone, half of it uniform */
    for (int k = 0; k < 3; k++)
        assert_true(fabs(p[k] - (0.5 * fit[k] + 0.5 / 3)) < 1e-12);
    screen_reference(crowd, fit, p); /* 4 answers outweigh the fit's 2 */
    assert_true(fabs(p[0] - (4 + 2 * (0.35 + 0.5 / 3)) / 6) < 1e-12);
    assert_true(fabs(p[0] + p[1] + p[2] - 1) < 1e-12);
}

static void outcome_of_a_display(void **state)
{
    (void)state;
    int t[3] = {2, 5, 9};
    int shown[3] = {9, 2, 5};
    assert_int_equal(screen_outcome(t, shown, 1, 2), 0); /* pair 2,5: odd 9 */
    assert_int_equal(screen_outcome(t, shown, 0, 1), 1); /* pair 9,2: odd 5 */
    assert_int_equal(screen_outcome(t, shown, 0, 2), 2); /* pair 9,5: odd 2 */
    assert_int_equal(screen_outcome(t, shown, 1, 1), -1);
    int other[3] = {9, 2, 7};
    assert_int_equal(screen_outcome(t, other, 0, 1), -1);
}

/* 100 trials with reference probabilities like a fit's; answers drawn from
 * the reference (honest) or uniformly (random clicker), 4,000 sessions each. */
static void agreement_separates_honest_from_random(void **state)
{
    (void)state;
    Xrng r;
    xrng_seed(&r, 11);
    int honest_rejected = 0, random_passed = 0, sessions = 20000;
    for (int s = 0; s < sessions; s++) {
        ScreenAgree h = {0}, c = {0};
        for (int i = 0; i < 100; i++) {
            double p[3], top = 0.45 + 0.5 * xrng_uniform(&r);
            int k = (int)xrng_below_exact(&r, 3);
            for (int j = 0; j < 3; j++)
                p[j] = j == k ? top : (1 - top) / 2;
            double u = xrng_uniform(&r);
            int ans = u < p[0] ? 0 : u < p[0] + p[1] ? 1 : 2;
            screen_agree_add(&h, p, ans);
            screen_agree_add(&c, p, (int)xrng_below_exact(&r, 3));
        }
        assert_true(screen_agree_tested(&h));
        assert_true(screen_agree_min(&h) == SCREEN_Z_AGREE); /* 100 such trials have the power */
        honest_rejected += screen_agree_z(&h) < screen_agree_min(&h);
        random_passed += screen_agree_z(&c) >= screen_agree_min(&c);
    }
    /* The null is exact up to the normal approximation: ~0.1% of clickers pass. */
    assert_true(random_passed < 0.005 * sessions);
    assert_true(honest_rejected < 0.002 * sessions);
}

static void few_or_uninformative_trials_lower_the_threshold(void **state)
{
    (void)state;
    ScreenAgree a = {0};
    double flat[3] = {1.0 / 3, 1.0 / 3, 1.0 / 3}, clear[3] = {0.9, 0.05, 0.05};
    for (int i = 0; i < 100; i++)
        screen_agree_add(&a, flat, 0);
    assert_false(screen_agree_tested(&a)); /* a uniform reference says nothing */
    assert_true(screen_agree_min(&a) < -1e300);
    ScreenAgree b = {0};
    for (int i = 0; i < 3; i++)
        screen_agree_add(&b, clear, 0);
    /* Three trials cannot tell honest from random at both error rates: the
     * threshold drops below what an honest worker reaches 99% of the time. */
    assert_true(screen_agree_min(&b) < SCREEN_Z_AGREE);
    for (int i = 0; i < 30; i++)
        screen_agree_add(&b, clear, 0);
    assert_true(screen_agree_min(&b) == SCREEN_Z_AGREE);
    assert_true(screen_agree_z(&b) > SCREEN_Z_AGREE);
}

/* 30 trials against references from weak (a crowd of one answer) to
 * clear: the honest worker, answering like the reference, is rejected about
 * 1% of the time at every strength (the old rule, a fixed 3.09 once the
 * reference-like mean reached it, rejected half of them near that point),
 * and random clickers pass less often as the reference grows clearer. */
static void weak_reference_protects_honest_workers(void **state)
{
    (void)state;
    Xrng r;
    xrng_seed(&r, 5);
    const double tops[] = {0.5, 0.55, 0.6, 0.65, 0.7, 0.8};
    double last_passed = 1;
    for (size_t t = 0; t < sizeof tops / sizeof *tops; t++) {
        int honest_rejected = 0, random_passed = 0, sessions = 10000;
        double p[3] = {tops[t], (1 - tops[t]) / 2, (1 - tops[t]) / 2};
        for (int s = 0; s < sessions; s++) {
            ScreenAgree h = {0}, c = {0};
            for (int i = 0; i < 30; i++) {
                double u = xrng_uniform(&r);
                screen_agree_add(&h, p, u < p[0] ? 0 : u < p[0] + p[1] ? 1 : 2);
                screen_agree_add(&c, p, (int)xrng_below_exact(&r, 3));
            }
            honest_rejected += screen_agree_z(&h) < screen_agree_min(&h);
            random_passed += screen_agree_z(&c) >= screen_agree_min(&c);
        }
        assert_true(honest_rejected < 0.02 * sessions);
        assert_true(random_passed <= last_passed * sessions);
        last_passed = (double)random_passed / sessions;
    }
    assert_true(last_passed < 0.01); /* a clear reference: the full 0.1% test */
}

/* The position test: a position-blind worker (each of the three pairs with
 * probability 1/3) is rejected at most SCREEN_ALPHA_POSITION of the time;
 * a script that clicks the first two images 80% of the time almost never
 * passes. */
static void positions_catch_a_script_not_a_worker(void **state)
{
    (void)state;
    assert_int_equal(screen_position_pair(0, 1), 0);
    assert_int_equal(screen_position_pair(2, 0), 1);
    assert_int_equal(screen_position_pair(1, 2), 2);
    assert_int_equal(screen_position_pair(1, 1), -1);
    assert_int_equal(screen_position_pair(0, 3), -1);
    assert_int_equal(screen_position_max(1000), 600); /* the share floor */
    assert_true(screen_position_max(40) > 24 && screen_position_max(40) <= 30);
    assert_true(screen_position_max(0) >= 1);
    Xrng r;
    xrng_seed(&r, 9);
    int honest_rejected = 0, script_passed = 0, sessions = 20000;
    for (int s = 0; s < sessions; s++) {
        int n = s % 2 ? 40 : 110, h[3] = {0}, b[3] = {0};
        for (int i = 0; i < n; i++) {
            h[xrng_below_exact(&r, 3)]++;
            b[xrng_uniform(&r) < 0.8 ? 0 : (int)xrng_below_exact(&r, 3)]++;
        }
        int th = h[0] > h[1] ? h[0] : h[1], tb = b[0] > b[1] ? b[0] : b[1];
        th = th > h[2] ? th : h[2];
        tb = tb > b[2] ? tb : b[2];
        honest_rejected += th >= screen_position_max(n);
        script_passed += tb < screen_position_max(n);
    }
    assert_true(honest_rejected <= 3); /* 1e-4 of 20,000 is 2 */
    assert_true(script_passed < 0.002 * sessions); /* 40 trials: 3.6 sd */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(honest_consistency_is_shrunk_and_floored),
        cmocka_unit_test(repeats_min_is_the_honest_one_percent_point),
        cmocka_unit_test(reference_weighs_the_crowd_against_the_fit),
        cmocka_unit_test(outcome_of_a_display),
        cmocka_unit_test(agreement_separates_honest_from_random),
        cmocka_unit_test(few_or_uninformative_trials_lower_the_threshold),
        cmocka_unit_test(weak_reference_protects_honest_workers),
        cmocka_unit_test(positions_catch_a_script_not_a_worker),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
