/* test_anchor_rank.c: the validation anchors' ranking by a fit's predicted
 * repeat consistency (analysis/anchor_rank.h). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "anchor_rank.h"

/* Points on a line at x, K = x xᵀ (n = 5). */
static const double X1[5] = {0, 1, 3, 7, 15};

static void gram(double K[25])
{
    for (int i = 0; i < 5; i++)
        for (int j = 0; j < 5; j++)
            K[j * 5 + i] = X1[i] * X1[j];
}

static void consistency_by_hand(void **state)
{
    (void)state;
    double K[25];
    gram(K);
    RespModel m = {RESP_SOFTMAX, 4.0};
    int t[3] = {0, 1, 4}; /* squared distances 1, 225, 196 */
    double p[3];
    resp_probs3(&m, 1, 225, 196, p);
    double want = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    assert_true(fabs(anchor_consistency(&m, K, 5, t) - want) < 1e-12);
    assert_true(want > 0.99);
    /* An equilateral-ish triplet is near 1/3; the order of t does not matter. */
    int u[3] = {3, 2, 1}; /* 16, 36, 4 */
    resp_probs3(&m, 16, 36, 4, p);
    want = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    assert_true(fabs(anchor_consistency(&m, K, 5, u) - want) < 1e-12);
}

static void ranks_most_consistent_first_and_keeps_half(void **state)
{
    (void)state;
    double K[25];
    gram(K);
    RespModel m = {RESP_SOFTMAX, 4.0};
    /* Positions 1 and 4 are the same triplet: a tie, kept in position order. */
    int abc[] = {1, 2, 3, 0, 1, 4, 0, 2, 3, 2, 3, 4, 0, 1, 4, 1, 2, 4};
    size_t count = 6, order[6];
    long keep = anchor_rank(&m, K, 5, abc, count, 0, order, NULL);
    assert_int_equal(keep, 3);
    for (size_t q = 1; q < count; q++)
        assert_true(anchor_consistency(&m, K, 5, abc + 3 * order[q - 1]) >=
                    anchor_consistency(&m, K, 5, abc + 3 * order[q]));
    int seen[6] = {0};
    for (size_t q = 0; q < count; q++)
        seen[order[q]]++;
    for (size_t q = 0; q < count; q++)
        assert_int_equal(seen[q], 1); /* a permutation */
    size_t p1 = 0, p4 = 0;
    for (size_t q = 0; q < count; q++) {
        if (order[q] == 1)
            p1 = q;
        if (order[q] == 4)
            p4 = q;
    }
    assert_int_equal(p4, p1 + 1);
    /* Never fewer than one session's validation trials, never more than there are. */
    assert_int_equal(anchor_rank(&m, K, 5, abc, count, 5, order, NULL), 5);
    assert_int_equal(anchor_rank(&m, K, 5, abc, count, 10, order, NULL), 6);
    assert_int_equal(anchor_rank(&m, K, 5, abc, 0, 10, order, NULL), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(consistency_by_hand),
        cmocka_unit_test(ranks_most_consistent_first_and_keeps_half),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
