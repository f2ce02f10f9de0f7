/* test_lapack.c: eigendecomposition and PSD projection against hand results. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <cmocka.h>

#include "lapack.h"

static void eigenvalues_of_known_matrix(void **state)
{
    (void)state;
    /* [[2,1],[1,2]] has eigenvalues 1 and 3. */
    double a[4] = {2, 1, 1, 2}, ev[2], u[4];
    EigWork *w = eig_work_new(2);
    assert_non_null(w);
    assert_int_equal(eig_sym(w, a, ev, u), 0);
    assert_true(fabs(ev[0] - 1) < 1e-12 && fabs(ev[1] - 3) < 1e-12);
    eig_work_free(w);
}

static void projection_clips_negative_part(void **state)
{
    (void)state;
    /* [[1,2],[2,1]] = 3·vvᵀ - 1·uuᵀ with v = (1,1)/√2: projection is 1.5·ones. */
    double a[4] = {1, 2, 2, 1};
    EigWork *w = eig_work_new(2);
    assert_int_equal(psd_project(w, a), 0);
    for (int i = 0; i < 4; i++)
        assert_true(fabs(a[i] - 1.5) < 1e-12);
    /* A negative definite matrix projects to zero. */
    double b[4] = {-1, 0, 0, -2};
    assert_int_equal(psd_project(w, b), 0);
    for (int i = 0; i < 4; i++)
        assert_true(fabs(b[i]) < 1e-15);
    eig_work_free(w);
    assert_null(eig_work_new(0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(eigenvalues_of_known_matrix),
        cmocka_unit_test(projection_clips_negative_part),
    };
    return cmocka_run_group_tests_name("lapack", tests, NULL, NULL);
}
