/* test_protocol.c: the participant state machine (protocol.c) and triplet
 * sampling (batch.c), without HTTP or SQL. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "batch.h"
#include "selector_random.h"
#include "selector_table.h"
#include "triplet_draw.h"
#include "protocol.h"

static ProtocolConfig paper(void)
{
    ProtocolConfig p = {.delay_ms = 3000, .training_trials = 10, .training_max_errors = 2,
                        .test_trials = 100, .validation_trials = 10,
                        .validation_min_consistency = 0.8, .assignment_timeout_s = 3600};
    return p;
}

static void plan_is_valid_for_many_seeds(void **state)
{
    (void)state;
    SlotKind k[110];
    int first_val_pos_seen[110] = {0};
    for (uint64_t seed = 1; seed <= 500; seed++) {
        Xrng rng;
        xrng_seed(&rng, seed);
        assert_int_equal(protocol_plan_experiment(&rng, 100, 10, k), 0);
        int tests = 0, vals = 0;
        for (int i = 0; i < 110; i++) {
            if (k[i] == SLOT_VALIDATION) {
                vals++;
                /* each validation has a distinct earlier test to repeat */
                assert_true(tests >= vals);
                first_val_pos_seen[i] = 1;
            } else {
                assert_int_equal(k[i], SLOT_TEST);
                tests++;
            }
        }
        assert_int_equal(tests, 100);
        assert_int_equal(vals, 10);
        assert_int_not_equal(k[0], SLOT_VALIDATION);
    }
    /* Validation slots are spread out, not bunched at one end. */
    int early = 0, late = 0;
    for (int i = 0; i < 55; i++)
        early += first_val_pos_seen[i];
    for (int i = 55; i < 110; i++)
        late += first_val_pos_seen[i];
    assert_true(early > 20 && late > 20);
}

static void plan_edge_cases(void **state)
{
    (void)state;
    Xrng rng;
    xrng_seed(&rng, 3);
    SlotKind k[8];
    assert_int_equal(protocol_plan_experiment(&rng, 4, 4, k), 0); /* must alternate t v t v */
    for (int i = 0; i < 8; i++)
        assert_int_equal(k[i], i % 2 ? SLOT_VALIDATION : SLOT_TEST);
    assert_int_equal(protocol_plan_experiment(&rng, 3, 4, k), -1);
    assert_int_equal(protocol_plan_experiment(&rng, 5, 0, k), 0);
    for (int i = 0; i < 5; i++)
        assert_int_equal(k[i], SLOT_TEST);
}

static void validation_order_moves_every_image(void **state)
{
    (void)state;
    Xrng rng;
    xrng_seed(&rng, 11);
    const int shown[3] = {7, 2, 5};
    int shifts[3] = {0};
    for (int n = 0; n < 200; n++) {
        int out[3];
        protocol_validation_order(&rng, shown, out);
        for (int p = 0; p < 3; p++)
            assert_int_not_equal(out[p], shown[p]);
        int sorted_in[3] = {2, 5, 7}, s[3] = {out[0], out[1], out[2]};
        for (int a = 0; a < 3; a++) /* same stimuli */
            assert_true(s[a] == sorted_in[0] || s[a] == sorted_in[1] || s[a] == sorted_in[2]);
        shifts[out[0] == shown[1] ? 1 : 2]++;
    }
    assert_true(shifts[1] > 50 && shifts[2] > 50); /* both shifts happen */
}

static void pairs_compare_by_stimulus(void **state)
{
    (void)state;
    const int a[3] = {4, 8, 9}, b[3] = {9, 4, 8};
    assert_true(protocol_same_pair(a, 0, 1, b, 1, 2));  /* {4,8} and {4,8} */
    assert_true(protocol_same_pair(a, 1, 0, b, 2, 1));
    assert_false(protocol_same_pair(a, 0, 1, b, 0, 1)); /* {4,8} vs {9,4}: same positions, other stimuli */
    assert_true(protocol_training_correct(2, 0, 0, 2));
    assert_false(protocol_training_correct(0, 1, 0, 2));
    assert_int_equal(protocol_check_pair(0, 2), 0);
    assert_int_equal(protocol_check_pair(1, 1), -1);
    assert_int_equal(protocol_check_pair(-1, 2), -1);
    assert_int_equal(protocol_check_pair(0, 3), -1);
}

static void phases_follow_the_protocol(void **state)
{
    (void)state;
    ProtocolConfig p = paper();
    Outcome o;
    int total = 10 + 110;
    assert_int_equal(protocol_next_phase(&p, 10, total, 1, 0, &o), PHASE_TRAINING);
    assert_int_equal(protocol_next_phase(&p, 10, total, 5, 2, &o), PHASE_TRAINING); /* 2 errors ok */
    assert_int_equal(o, OUTCOME_NONE);
    /* The third error ends the session at once, even mid-training. */
    assert_int_equal(protocol_next_phase(&p, 10, total, 5, 3, &o), PHASE_DONE);
    assert_int_equal(o, OUTCOME_REJECTED_TRAINING);
    assert_int_equal(protocol_next_phase(&p, 10, total, 10, 3, &o), PHASE_DONE);
    assert_int_equal(o, OUTCOME_REJECTED_TRAINING);
    assert_int_equal(protocol_next_phase(&p, 10, total, 10, 2, &o), PHASE_EXPERIMENT);
    assert_int_equal(protocol_next_phase(&p, 10, total, 119, 2, &o), PHASE_EXPERIMENT);
    assert_int_equal(protocol_next_phase(&p, 10, total, 120, 2, &o), PHASE_DONE);
    assert_int_equal(o, OUTCOME_NONE); /* the caller decides by validation */
    /* No training at all. */
    assert_int_equal(protocol_next_phase(&p, 0, 110, 1, 0, &o), PHASE_EXPERIMENT);
}

static void outcome_by_validation_consistency(void **state)
{
    (void)state;
    ProtocolConfig p = paper();
    double c;
    assert_int_equal(protocol_final_outcome(&p, 10, 8, &c), OUTCOME_ACCEPTED); /* 0.8 >= 0.8 */
    assert_true(c > 0.79 && c < 0.81);
    assert_int_equal(protocol_final_outcome(&p, 10, 7, &c), OUTCOME_REJECTED_VALIDATION);
    assert_int_equal(protocol_final_outcome(&p, 10, 10, NULL), OUTCOME_ACCEPTED);
    assert_int_equal(protocol_final_outcome(&p, 0, 0, &c), OUTCOME_ACCEPTED);
    assert_true(c == 1.0);
    assert_string_equal(outcome_name(OUTCOME_REJECTED_VALIDATION), "rejected_validation");
    assert_int_equal(outcome_from_name("abandoned"), OUTCOME_ABANDONED);
    assert_int_equal(phase_from_name("experiment"), PHASE_EXPERIMENT);
    assert_int_equal(slot_from_name("nope"), -1);
}

static void triplet_rank_is_a_bijection(void **state)
{
    (void)state;
    int N = 9;
    int64_t r = 0;
    for (int a = 0; a < N; a++)
        for (int b = a + 1; b < N; b++)
            for (int c = b + 1; c < N; c++, r++) {
                assert_int_equal(triplet_rank(N, a, b, c), r);
                int x, y, z;
                triplet_unrank(N, r, &x, &y, &z);
                assert_int_equal(x, a);
                assert_int_equal(y, b);
                assert_int_equal(z, c);
            }
    assert_int_equal(r, 84); /* C(9,3) */
}

static void draws_are_distinct_unseen_and_uniform(void **state)
{
    (void)state;
    int N = 7, out[35][3];
    int counts[35] = {0};
    /* Uniform: over many seeds each of the 35 triplets is drawn about equally. */
    for (uint64_t seed = 1; seed <= 700; seed++) {
        assert_int_equal(triplets_draw(seed, N, 5, NULL, 0, out), 5);
        for (int i = 0; i < 5; i++) {
            assert_true(out[i][0] < out[i][1] && out[i][1] < out[i][2] && out[i][2] < N);
            if (i)
                assert_true(triplet_rank(N, out[i - 1][0], out[i - 1][1], out[i - 1][2]) <
                            triplet_rank(N, out[i][0], out[i][1], out[i][2])); /* distinct, sorted */
            counts[triplet_rank(N, out[i][0], out[i][1], out[i][2])]++;
        }
    }
    for (int i = 0; i < 35; i++) /* expectation 100 each */
        assert_true(counts[i] > 55 && counts[i] < 150);
    /* Deterministic per seed. */
    int again[5][3];
    triplets_draw(99, N, 5, NULL, 0, out);
    triplets_draw(99, N, 5, NULL, 0, again);
    assert_memory_equal(out, again, sizeof again);
    /* Avoids asked triplets while it can, then tops up from them. */
    int asked[30][3], n_asked = 0;
    for (int r = 0; r < 30; r++, n_asked++)
        triplet_unrank(N, r, &asked[r][0], &asked[r][1], &asked[r][2]);
    assert_int_equal(triplets_draw(5, N, 5, (const int(*)[3])asked, n_asked, out), 5);
    for (int i = 0; i < 5; i++)
        assert_true(triplet_rank(N, out[i][0], out[i][1], out[i][2]) >= 30);
    assert_int_equal(triplets_draw(5, N, 8, (const int(*)[3])asked, n_asked, out), 8);
    int fresh = 0;
    for (int i = 0; i < 8; i++)
        fresh += triplet_rank(N, out[i][0], out[i][1], out[i][2]) >= 30;
    assert_int_equal(fresh, 5);
    /* A large N (C(400,3) > 4e6) takes the rejection-sampling path. */
    static int big[2000][3];
    int askb[2][3] = {{0, 1, 2}, {5, 6, 7}};
    assert_int_equal(triplets_draw(8, 400, 2000, (const int(*)[3])askb, 2, big), 2000);
    for (int i = 0; i < 2000; i++) {
        assert_true(0 <= big[i][0] && big[i][0] < big[i][1] && big[i][1] < big[i][2] && big[i][2] < 400);
        int64_t r = triplet_rank(400, big[i][0], big[i][1], big[i][2]);
        assert_true(r != triplet_rank(400, 0, 1, 2) && r != triplet_rank(400, 5, 6, 7));
        if (i)
            assert_true(triplet_rank(400, big[i - 1][0], big[i - 1][1], big[i - 1][2]) < r);
    }
    /* Never more than C(N,3). */
    assert_int_equal(triplets_draw(5, N, 40, NULL, 0, out), 35);
}

static void selector_table_and_random_selector(void **state)
{
    (void)state;
    Config cfg = {0};
    cfg.n_stimuli = 6;
    Selector sel;
    char *err = NULL;
    assert_int_equal(selector_create("random", &cfg, &sel, &err), 0);
    assert_string_equal(sel.name, "random");
    int asked[2][3] = {{0, 1, 2}, {3, 4, 5}};
    SelectorInput in = {.cfg = &cfg, .n_stimuli = 6, .batch_index = 2, .batch_size = 18,
                        .asked = (const int(*)[3])asked, .n_asked = 2, .seed = 1};
    SelectorOutput out;
    assert_int_equal(sel.next_batch(sel.ctx, &in, &out, &err), 0);
    assert_int_equal(out.n, 18); /* all 20 minus the 2 asked */
    for (int i = 0; i < out.n; i++) {
        int r = (int)triplet_rank(6, out.triplets[i][0], out.triplets[i][1], out.triplets[i][2]);
        assert_true(r != triplet_rank(6, 0, 1, 2) && r != triplet_rank(6, 3, 4, 5));
    }
    assert_false(out.converged);
    selector_output_clear(&out);
    selector_destroy(&sel);
    /* "adaptive" is in the table; an unknown name fails and is named. */
    assert_int_equal(selector_create("adaptive", &cfg, &sel, &err), 0);
    assert_non_null(sel.next_batch);
    selector_destroy(&sel);
    assert_int_equal(selector_create("bogus", &cfg, &sel, &err), -1);
    assert_non_null(strstr(err, "bogus"));
    free(err);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(plan_is_valid_for_many_seeds),
        cmocka_unit_test(plan_edge_cases),
        cmocka_unit_test(validation_order_moves_every_image),
        cmocka_unit_test(pairs_compare_by_stimulus),
        cmocka_unit_test(phases_follow_the_protocol),
        cmocka_unit_test(outcome_by_validation_consistency),
        cmocka_unit_test(triplet_rank_is_a_bijection),
        cmocka_unit_test(draws_are_distinct_unseen_and_uniform),
        cmocka_unit_test(selector_table_and_random_selector),
    };
    return cmocka_run_group_tests_name("protocol", tests, NULL, NULL);
}
