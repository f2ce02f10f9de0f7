/* test_plot.c: axis ticks of analysis/plot.c. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>

#include "plot.h"

/* A convergence figure of 4 batches spans 3: 0.5 steps would put ticks at
 * batch 1.5, 2.5 and 3.5; an axis of counts ticks whole numbers only. */
static void batch_axis_ticks_whole_numbers(void **state)
{
    (void)state;
    assert_true(plot_tick_step(3, 6, 0) == 0.5);
    assert_true(plot_tick_step(3, 6, 1) == 1);
    assert_true(plot_tick_step(1, 6, 1) == 1);
    assert_true(plot_tick_step(30, 6, 1) == 5);
    assert_true(fabs(plot_tick_step(0.3, 5, 0) - 0.05) < 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(batch_axis_ticks_whole_numbers)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
