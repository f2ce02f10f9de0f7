/* lapack.c: symmetric eigensolver (dsyevr) and the PSD projection, via LAPACKE. */
#include "lapack.h"

#include <cblas.h>
#include <lapacke.h>
#include <stdlib.h>
#include <math.h>
#include <string.h>

struct EigWork {
    int n;
    double *copy;    /* dsyevr destroys its input */
    double *evals;   /* scratch for psd_project */
    double *evecs;   /* scratch for psd_project */
    double *scaled;  /* U·max(Λ,0)^½, scratch for psd_project */
    double *work;
    lapack_int *iwork, *isuppz;
    lapack_int lwork, liwork;
};

EigWork *eig_work_new(int n)
{
    if (n <= 0)
        return NULL;
    EigWork *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    w->n = n;
    size_t nn = (size_t)n * (size_t)n;
    w->copy = malloc(nn * sizeof(double));
    w->evals = malloc((size_t)n * sizeof(double));
    w->evecs = malloc(nn * sizeof(double));
    w->scaled = malloc(nn * sizeof(double));
    w->isuppz = malloc(2 * (size_t)n * sizeof(lapack_int));
    if (!w->copy || !w->evals || !w->evecs || !w->scaled || !w->isuppz)
        goto fail;
    /* Workspace query, once. */
    double wq;
    lapack_int iwq, m;
    lapack_int info = LAPACKE_dsyevr_work(LAPACK_COL_MAJOR, 'V', 'A', 'L', n, w->copy, n,
                                          0, 0, 0, 0, 0, &m, w->evals, w->evecs, n,
                                          w->isuppz, &wq, -1, &iwq, -1);
    if (info != 0)
        goto fail;
    w->lwork = (lapack_int)wq;
    w->liwork = iwq;
    w->work = malloc((size_t)w->lwork * sizeof(double));
    w->iwork = malloc((size_t)w->liwork * sizeof(lapack_int));
    if (!w->work || !w->iwork)
        goto fail;
    return w;
fail:
    eig_work_free(w);
    return NULL;
}

void eig_work_free(EigWork *w)
{
    if (!w)
        return;
    free(w->copy);
    free(w->evals);
    free(w->evecs);
    free(w->scaled);
    free(w->work);
    free(w->iwork);
    free(w->isuppz);
    free(w);
}

int eig_sym(EigWork *w, const double *a, double *evals, double *evecs)
{
    int n = w->n;
    memcpy(w->copy, a, (size_t)n * (size_t)n * sizeof(double));
    lapack_int m;
    lapack_int info = LAPACKE_dsyevr_work(LAPACK_COL_MAJOR, 'V', 'A', 'L', n, w->copy, n,
                                          0, 0, 0, 0, 0, &m, evals, evecs, n, w->isuppz,
                                          w->work, w->lwork, w->iwork, w->liwork);
    return (info == 0 && m == n) ? 0 : -1;
}

int psd_project(EigWork *w, double *a)
{
    int n = w->n;
    if (eig_sym(w, a, w->evals, w->evecs) != 0)
        return -1;
    /* Keep only the positive part: a = Σ_{λ>0} λ u uᵀ = S Sᵀ with S = U_+ Λ_+^½. */
    int first = 0;
    while (first < n && w->evals[first] <= 0)
        first++;
    int r = n - first;
    if (r == 0) {
        memset(a, 0, (size_t)n * (size_t)n * sizeof(double));
        return 0;
    }
    for (int c = 0; c < r; c++) {
        double s = sqrt(w->evals[first + c]);
        const double *u = w->evecs + (size_t)(first + c) * n;
        double *dst = w->scaled + (size_t)c * n;
        for (int i = 0; i < n; i++)
            dst[i] = s * u[i];
    }
    cblas_dsyrk(CblasColMajor, CblasLower, CblasNoTrans, n, r, 1.0, w->scaled, n, 0.0, a, n);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < j; i++)
            a[(size_t)j * n + i] = a[(size_t)i * n + j];
    return 0;
}

int chol_factor(int n, double *a)
{
    if (n < 1)
        return -1;
    return LAPACKE_dpotrf(LAPACK_COL_MAJOR, 'L', n, a, n) == 0 ? 0 : -1;
}

int chol_solve(int n, const double *L, double *b, int nrhs)
{
    if (n < 1 || nrhs < 1)
        return -1;
    return LAPACKE_dpotrs(LAPACK_COL_MAJOR, 'L', n, nrhs, L, n, b, n) == 0 ? 0 : -1;
}
