/* eig_partial.c: top eigenpairs by Lanczos, and the Cholesky proof of an
 * upper bound on the largest eigenvalue (see eig_partial.h). */
#include "eig_partial.h"

#include <cblas.h>
#include <float.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lapack.h"

struct EigPartial {
    int n, mmax;
    double *Q;      /* Krylov basis, n x (mmax + 1) */
    double *alpha;  /* tridiagonal T: diagonal (mmax) */
    double *beta;   /* and off-diagonal (mmax) */
    double *d, *e;  /* copies dstev destroys */
    double *S;      /* eigenvectors of T, mmax x mmax */
    double *h;      /* reorthogonalisation coefficients (mmax + 1) */
    double *chol;   /* n x n, the matrix factorised by eigp_max_bound */
};

EigPartial *eigp_new(int n, int mmax)
{
    if (n < 1 || mmax < 2)
        return NULL;
    if (mmax > n)
        mmax = n;
    EigPartial *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    w->n = n;
    w->mmax = mmax;
    size_t m = (size_t)mmax;
    w->Q = malloc((size_t)n * (m + 1) * sizeof(double));
    w->alpha = malloc(m * sizeof(double));
    w->beta = malloc(m * sizeof(double));
    w->d = malloc(m * sizeof(double));
    w->e = malloc(m * sizeof(double));
    w->S = malloc(m * m * sizeof(double));
    w->h = malloc((m + 1) * sizeof(double));
    w->chol = malloc((size_t)n * n * sizeof(double));
    if (!w->Q || !w->alpha || !w->beta || !w->d || !w->e || !w->S || !w->h || !w->chol) {
        eigp_free(w);
        return NULL;
    }
    return w;
}

void eigp_free(EigPartial *w)
{
    if (!w)
        return;
    free(w->Q);
    free(w->alpha);
    free(w->beta);
    free(w->d);
    free(w->e);
    free(w->S);
    free(w->h);
    free(w->chol);
    free(w);
}

/* ‖a‖∞ (the largest absolute row sum; ≥ the spectral norm), NAN if a has a
 * non-finite entry. */
static double norm_inf(int n, const double *a)
{
    double best = 0;
    for (int j = 0; j < n; j++) {
        const double *col = a + (size_t)j * n; /* symmetric: column sums = row sums */
        double s = 0;
        for (int i = 0; i < n; i++)
            s += fabs(col[i]);
        if (!isfinite(s))
            return NAN;
        if (s > best)
            best = s;
    }
    return best;
}

static void remove_mean(int n, double *v);

/* v <- uniform pseudo-random entries in (-1/2, 1/2) (xorshift32), centred on request. */
static void fill_random(double *v, int n, unsigned *state, int centred)
{
    for (int i = 0; i < n; i++) {
        *state ^= *state << 13;
        *state ^= *state >> 17;
        *state ^= *state << 5;
        v[i] = (double)(*state >> 8) / 16777216.0 - 0.5;
    }
    if (centred)
        remove_mean(n, v);
}

static void remove_mean(int n, double *v)
{
    double m = 0;
    for (int i = 0; i < n; i++)
        m += v[i];
    m /= n;
    for (int i = 0; i < n; i++)
        v[i] -= m;
}

/* Eigen-decomposition of the leading m x m block of T into w->d (ascending)
 * and w->S.  Returns 0 or -1. */
static int tri_eig(EigPartial *w, int m)
{
    memcpy(w->d, w->alpha, (size_t)m * sizeof(double));
    if (m > 1)
        memcpy(w->e, w->beta, (size_t)(m - 1) * sizeof(double));
    return LAPACKE_dstev(LAPACK_COL_MAJOR, 'V', m, w->d, w->e, w->S, m) == 0 ? 0 : -1;
}

int eigp_top(EigPartial *w, const double *a, int k, int centred, double tol, double *evals,
             double *evecs, double *resid)
{
    int n = w->n, mmax = w->mmax;
    double anorm = norm_inf(n, a);
    if (!isfinite(anorm))
        return -1;
    if (k < 1)
        return 0;
    int dim = centred ? n - 1 : n; /* dimension of the space searched */
    if (k > dim)
        k = dim;
    if (k < 1)
        return 0;
    if (mmax > dim)
        mmax = dim;
    if (anorm == 0) {
        /* a = 0: any orthonormal vectors are eigenvectors; take unit vectors
         * (centred: e_i - e_{i+1}, orthonormalised) */
        for (int c = 0; c < k; c++) {
            double *v = evecs + (size_t)c * n;
            memset(v, 0, (size_t)n * sizeof(double));
            v[c] = 1;
            if (centred)
                remove_mean(n, v);
            for (int p = 0; p < c; p++) {
                const double *u = evecs + (size_t)p * n;
                cblas_daxpy(n, -cblas_ddot(n, v, 1, u, 1), u, 1, v, 1);
            }
            cblas_dscal(n, 1 / cblas_dnrm2(n, v, 1), v, 1);
            evals[c] = 0;
            if (resid)
                resid[c] = 0;
        }
        return k;
    }
    /* start: a fixed pseudo-random vector (reproducible results) */
    unsigned state = 2463534242u;
    fill_random(w->Q, n, &state, centred);
    cblas_dscal(n, 1 / cblas_dnrm2(n, w->Q, 1), w->Q, 1);
    int m = 0;       /* basis size */
    int have = 0;    /* tri_eig done for the current m */
    double lim = tol * anorm;
    int minm = k + 8 < mmax ? k + 8 : mmax;
    for (;;) {
        double *qj = w->Q + (size_t)m * n, *z = qj + n;
        cblas_dsymv(CblasColMajor, CblasLower, n, 1.0, a, n, qj, 1, 0.0, z, 1);
        double al = cblas_ddot(n, qj, 1, z, 1);
        w->alpha[m] = al;
        /* full reorthogonalisation against Q[0..m], twice (classical Gram-Schmidt) */
        for (int pass = 0; pass < 2; pass++) {
            cblas_dgemv(CblasColMajor, CblasTrans, n, m + 1, 1.0, w->Q, n, z, 1, 0.0, w->h, 1);
            cblas_dgemv(CblasColMajor, CblasNoTrans, n, m + 1, -1.0, w->Q, n, w->h, 1, 1.0, z,
                        1);
        }
        if (centred)
            remove_mean(n, z);
        double b = cblas_dnrm2(n, z, 1);
        m++;
        if (b <= 1e-12 * anorm && m < mmax) {
            /* an invariant subspace (e.g. a multiple eigenvalue): go on from a
             * new random vector orthogonal to it, T splits into blocks */
            fill_random(z, n, &state, centred);
            for (int pass = 0; pass < 2; pass++) {
                cblas_dgemv(CblasColMajor, CblasTrans, n, m, 1.0, w->Q, n, z, 1, 0.0, w->h, 1);
                cblas_dgemv(CblasColMajor, CblasNoTrans, n, m, -1.0, w->Q, n, w->h, 1, 1.0, z, 1);
            }
            if (centred)
                remove_mean(n, z);
            double nz = cblas_dnrm2(n, z, 1);
            if (nz > 1e-8) {
                w->beta[m - 1] = 0;
                cblas_dscal(n, 1 / nz, z, 1);
                continue;
            }
        }
        w->beta[m - 1] = b;
        have = 0;
        int exhausted = b <= 1e-12 * anorm || m >= mmax;
        if (exhausted || (m >= minm && (m - minm) % 8 == 0)) {
            if (tri_eig(w, m) != 0)
                return -1;
            have = 1;
            int kk = k < m ? k : m;
            double worst = 0;
            for (int c = 0; c < kk; c++) {
                double r = fabs(b * w->S[(size_t)(m - 1 - c) * m + (m - 1)]);
                if (r > worst)
                    worst = r;
            }
            if (exhausted || worst <= lim)
                break;
        }
        cblas_dscal(n, 1 / b, z, 1);
    }
    if (!have && tri_eig(w, m) != 0)
        return -1;
    int kk = k < m ? k : m;
    if (resid)
        for (int c = 0; c < kk; c++)
            resid[c] = fabs(w->beta[m - 1] * w->S[(size_t)(m - kk + c) * m + (m - 1)]);
    /* Ritz vectors of the top kk, ascending: column c is T's eigenvector m - kk + c */
    cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, n, kk, m, 1.0, w->Q, n,
                w->S + (size_t)(m - kk) * m, m, 0.0, evecs, n);
    memcpy(evals, w->d + (m - kk), (size_t)kk * sizeof(double));
    return kk;
}

/* Does a Cholesky factorisation of (t I - a) succeed? */
static int chol_ok(EigPartial *w, const double *a, double t)
{
    int n = w->n;
    size_t nn = (size_t)n * n;
    for (size_t q = 0; q < nn; q++)
        w->chol[q] = -a[q];
    for (int i = 0; i < n; i++)
        w->chol[(size_t)i * n + i] += t;
    return chol_factor(n, w->chol) == 0;
}

int eigp_max_bound(EigPartial *w, const double *a, double est, double slack0, double floor,
                   double *theta)
{
    int n = w->n;
    double anorm = norm_inf(n, a);
    if (!isfinite(anorm) || !isfinite(est) || isnan(floor))
        return -1;
    double slack = fmax(slack0, 1e-10 * anorm);
    if (!(slack > 0))
        slack = DBL_MIN;
    /* rounding: the computed factor is exact for (tI - a) + E with
     * ‖E‖₂ ≤ (n+1)u·n·‖tI - a‖₂ (Higham, Accuracy and Stability, Thm 10.5
     * with ‖|L||Lᵀ|‖ ≤ n‖tI - a‖) */
    double gam = (double)(n + 1) * n * DBL_EPSILON;
    /* first try: floor itself when est + slack is below it; then above both */
    double base = est;
    for (int tr = 0; tr < 4; tr++, slack *= 100) {
        double t = base + slack;
        if (t <= floor) {
            t = floor;
            base = floor;
        }
        double delta = gam * (fabs(t) + anorm);
        if (chol_ok(w, a, t - delta)) {
            *theta = t;
            return 0;
        }
    }
    return 1;
}
