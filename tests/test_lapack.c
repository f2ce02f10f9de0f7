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

/* The staged projection (psd_reduce, psd_part, psd_assemble) equals the
 * dsyevr one, and its parts give the same bits in either order. */
static void assemble_full(EigWork *w, double *a, int n)
{
    psd_assemble(w, a);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < j; i++)
            a[j * n + i] = a[i * n + j];
}

static void staged_projection_equals_dsyevr(void **state)
{
    (void)state;
    enum { N = 60 };
    double a[N * N], b[N * N], c[N * N];
    unsigned x = 7;
    for (int j = 0; j < N; j++)
        for (int i = 0; i <= j; i++) {
            x = x * 1103515245u + 12345u;
            a[j * N + i] = a[i * N + j] = (double)((x >> 8) & 0xffff) / 65536.0 - 0.5;
        }
    EigWork *w = eig_work_new(N);
    assert_non_null(w);
    for (int q = 0; q < N * N; q++)
        b[q] = c[q] = a[q];
    assert_int_equal(psd_project(w, a), 0);
    int m = psd_reduce(w, b);
    assert_true(m > 0 && m < N);
    for (int p = 0; p < PSD_PARTS; p++)
        assert_int_equal(psd_part(w, b, p, PSD_PARTS), 0);
    assemble_full(w, b, N);
    double err = 0, top = 0;
    for (int q = 0; q < N * N; q++) {
        err = fmax(err, fabs(a[q] - b[q]));
        top = fmax(top, fabs(a[q]));
    }
    assert_true(err <= 1e-12 * fmax(1, top));
    assert_int_equal(psd_reduce(w, c), m);
    for (int p = PSD_PARTS - 1; p >= 0; p--)
        assert_int_equal(psd_part(w, c, p, PSD_PARTS), 0);
    assemble_full(w, c, N);
    assert_memory_equal(b, c, sizeof b);
    /* negative definite: nothing positive, zero */
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++)
            c[j * N + i] = i == j ? -1.0 - i : 0;
    assert_int_equal(psd_reduce(w, c), 0);
    assert_int_equal(psd_part(w, c, 0, 1), 0);
    assemble_full(w, c, N);
    for (int q = 0; q < N * N; q++)
        assert_true(c[q] == 0);
    eig_work_free(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(eigenvalues_of_known_matrix),
        cmocka_unit_test(projection_clips_negative_part),
        cmocka_unit_test(staged_projection_equals_dsyevr),
    };
    return cmocka_run_group_tests_name("lapack", tests, NULL, NULL);
}
