/* lapack.c: symmetric eigensolver (dsyevr) and the PSD projection, via LAPACKE. */
#include "lapack.h"

#include <cblas.h>
#include <float.h>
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
    /* staged projection (psd_reduce / psd_part / psd_assemble), allocated at
     * the first psd_reduce: the tridiagonal matrix (d, e) and reflectors
     * (tau), the positive count, and per part dstemr's and dormtr's
     * inputs, outputs and workspace (parts run concurrently) */
    double *td, *te, *tau, *trd_work;
    lapack_int trd_lwork;
    int npos;
    struct {
        double *d, *e, *ev, *work, *owork;
        lapack_int *iwork, *isuppz;
        lapack_int olwork;
    } part[PSD_PARTS];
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
    free(w->td);
    free(w->te);
    free(w->tau);
    free(w->trd_work);
    for (int p = 0; p < PSD_PARTS; p++) {
        free(w->part[p].d);
        free(w->part[p].e);
        free(w->part[p].ev);
        free(w->part[p].work);
        free(w->part[p].owork);
        free(w->part[p].iwork);
        free(w->part[p].isuppz);
    }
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

/* The staged projection's buffers (see EigWork); 0 or -1. */
static int staged_alloc(EigWork *w, double *a)
{
    if (w->td)
        return 0;
    int n = w->n;
    w->td = malloc((size_t)n * sizeof(double));
    w->te = malloc((size_t)n * sizeof(double));
    w->tau = malloc((size_t)n * sizeof(double));
    if (!w->td || !w->te || !w->tau)
        return -1;
    double q;
    if (LAPACKE_dsytrd_work(LAPACK_COL_MAJOR, 'L', n, a, n, w->td, w->te, w->tau, &q, -1) != 0)
        return -1;
    w->trd_lwork = (lapack_int)q;
    if (!(w->trd_work = malloc((size_t)(w->trd_lwork > 0 ? w->trd_lwork : 1) * sizeof(double))))
        return -1;
    for (int p = 0; p < PSD_PARTS; p++) {
        if (LAPACKE_dormtr_work(LAPACK_COL_MAJOR, 'L', 'L', 'N', n, n, a, n, w->tau,
                                w->scaled, n, &q, -1) != 0)
            return -1;
        w->part[p].olwork = (lapack_int)q;
        w->part[p].d = malloc((size_t)n * sizeof(double));
        w->part[p].e = malloc((size_t)n * sizeof(double));
        w->part[p].ev = malloc((size_t)n * sizeof(double));
        w->part[p].work = malloc(18 * (size_t)n * sizeof(double));
        w->part[p].iwork = malloc(10 * (size_t)n * sizeof(lapack_int));
        w->part[p].isuppz = malloc(2 * (size_t)n * sizeof(lapack_int));
        w->part[p].owork = malloc((size_t)(q > 1 ? q : 1) * sizeof(double));
        if (!w->part[p].d || !w->part[p].e || !w->part[p].ev || !w->part[p].work ||
            !w->part[p].iwork || !w->part[p].isuppz || !w->part[p].owork)
            return -1;
    }
    return 0;
}

int psd_reduce(EigWork *w, double *a)
{
    int n = w->n;
    if (staged_alloc(w, a) != 0)
        return -1;
    if (LAPACKE_dsytrd_work(LAPACK_COL_MAJOR, 'L', n, a, n, w->td, w->te, w->tau, w->trd_work,
                            w->trd_lwork) != 0)
        return -1;
    for (int i = 0; i < n; i++)
        if (!isfinite(w->td[i]) || (i + 1 < n && !isfinite(w->te[i])))
            return -1;
    /* Sturm count: the negative pivots of T = LDLᵀ are its negative
     * eigenvalues (a zero pivot is nudged, as LAPACK's dlaneg does) */
    double pivmin = DBL_MIN, q = w->td[0];
    int neg = 0;
    for (int i = 0;; i++) {
        if (fabs(q) < pivmin)
            q = -pivmin;
        if (q < 0)
            neg++;
        if (i + 1 == n)
            break;
        q = w->td[i + 1] - w->te[i] * w->te[i] / q;
    }
    w->npos = n - neg;
    return w->npos;
}

/* The columns [*c0, *c1) of the positive eigenpairs that a part computes. */
static void part_cols(const EigWork *w, int part, int nparts, int *c0, int *c1)
{
    *c0 = (int)((long)w->npos * part / nparts);
    *c1 = (int)((long)w->npos * (part + 1) / nparts);
}

int psd_part(EigWork *w, const double *a, int part, int nparts)
{
    int n = w->n, c0, c1;
    part_cols(w, part, nparts, &c0, &c1);
    if (c1 <= c0)
        return 0;
    /* eigenvalue indices (1-based, ascending) of columns c0..c1-1 */
    lapack_int il = n - w->npos + 1 + c0, iu = n - w->npos + c1, m = 0;
    lapack_logical tryrac = 1;
    memcpy(w->part[part].d, w->td, (size_t)n * sizeof(double));
    memcpy(w->part[part].e, w->te, (size_t)(n - 1) * sizeof(double));
    double *z = w->scaled + (size_t)c0 * n;
    lapack_int info = LAPACKE_dstemr_work(LAPACK_COL_MAJOR, 'V', 'I', n, w->part[part].d,
                                          w->part[part].e, 0, 0, il, iu, &m, w->part[part].ev,
                                          z, n, c1 - c0, w->part[part].isuppz, &tryrac,
                                          w->part[part].work, 18 * n, w->part[part].iwork,
                                          10 * n);
    if (info != 0 || m != c1 - c0)
        return -1;
    /* Q·z with the reflectors in a (dormtr reads a's strict lower part and tau) */
    info = LAPACKE_dormtr_work(LAPACK_COL_MAJOR, 'L', 'L', 'N', n, c1 - c0, (double *)a, n,
                               w->tau, z, n, w->part[part].owork, w->part[part].olwork);
    if (info != 0)
        return -1;
    for (int c = 0; c < c1 - c0; c++) {
        double ev = w->part[part].ev[c];
        cblas_dscal(n, ev > 0 ? sqrt(ev) : 0, z + (size_t)c * n, 1);
    }
    return 0;
}

void psd_assemble(EigWork *w, double *a)
{
    int n = w->n, r = w->npos;
    if (r == 0) {
        for (int j = 0; j < n; j++)
            memset(a + (size_t)j * n + j, 0, (size_t)(n - j) * sizeof(double));
        return;
    }
    cblas_dsyrk(CblasColMajor, CblasLower, CblasNoTrans, n, r, 1.0, w->scaled, n, 0.0, a, n);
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
