/* test_xrng.c: the one PRNG of the tree (analysis/xrng.h).  Known answers
 * pin every stream: the server's trial orders, ids and batches (next,
 * below_exact, shuffle_int) and the analysis code's draws (below, uniform,
 * normal), so a change to any of them shows here first.  The server's
 * former Rng (server/core/util.c) gave exactly these values. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "xrng.h"

static void known_answers(void **state)
{
    (void)state;
    Xrng r;
    xrng_seed(&r, 12345);
    static const uint64_t next[4] = {13720838825685603483ULL, 2398916695208396998ULL,
                                     17770384849984869256ULL, 891717726879801395ULL};
    for (int i = 0; i < 4; i++)
        assert_true(xrng_next(&r) == next[i]);
    static const uint64_t below[8] = {4, 607315, 797881, 2092216, 1573194, 634956, 2681802, 4191378};
    for (int i = 0; i < 8; i++)
        assert_true(xrng_below_exact(&r, 10 + (uint64_t)i * 1000003ULL) == below[i]);
    /* n = 2/3 of 2^64: a third of the draws are rejected */
    assert_true(xrng_below_exact(&r, (UINT64_MAX / 3) * 2) == 2507895171912971169ULL);
    int a[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    static const int shuffled[10] = {6, 0, 2, 3, 5, 1, 9, 4, 8, 7};
    xrng_shuffle_int(&r, a, 10);
    assert_memory_equal(a, shuffled, sizeof a);

    xrng_seed(&r, 0); /* seed 0 is fine */
    assert_true(xrng_next(&r) == 11091344671253066420ULL);
    assert_true(xrng_next(&r) == 13793997310169335082ULL);
    xrng_seed(&r, 7);
    assert_true(xrng_below(&r, 1000) == 700);
    assert_true(xrng_below(&r, 1000) == 278);
    assert_true(xrng_below(&r, 1000) == 839);
    assert_true(xrng_uniform(&r) == 0.98109772501493508);
    assert_true(fabs(xrng_normal(&r) - 0.094471861064938017) < 1e-12); /* libm log, cos */
}

static void ranges_and_permutations(void **state)
{
    (void)state;
    Xrng r;
    xrng_seed(&r, 99);
    int hits[7] = {0};
    for (int i = 0; i < 7000; i++) {
        uint64_t v = xrng_below_exact(&r, 7);
        assert_true(v < 7);
        hits[v]++;
        double u = xrng_uniform(&r);
        assert_true(u >= 0 && u < 1);
    }
    for (int k = 0; k < 7; k++) /* 1000 expected, sd about 30 */
        assert_in_range(hits[k], 850, 1150);
    assert_true(xrng_below_exact(&r, 1) == 0);
    int a[50], seen[50] = {0};
    for (int i = 0; i < 50; i++)
        a[i] = i;
    xrng_shuffle_int(&r, a, 50);
    for (int i = 0; i < 50; i++)
        seen[a[i]]++;
    for (int i = 0; i < 50; i++)
        assert_int_equal(seen[i], 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(known_answers),
        cmocka_unit_test(ranges_and_permutations),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
