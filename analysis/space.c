/* space.c: the Gaussian-process regression of the perceptual space (paper
 * §6.1, Eq. 10-11) and the per-axis box (§6.2).  See space.h. */
#include "space.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lapack.h"
#include "xstr.h"

struct Space {
    int n, d;        /* points; axes kept */
    int cols;        /* columns of the embedding given */
    double *X;       /* n*d row-major */
    char **ids;      /* n, or NULL */
    double variance; /* Σ explained over the kept axes; -1 if unknown */
    double l, mu;    /* Eq. 11 */
    double inv2l2;   /* 1 / (2 l²) */
    double *L;       /* Cholesky factor of V, n*n column-major (lower) */
    double *lo, *hi, *centre; /* d each */
};

SpaceSettings space_default_settings(void)
{
    SpaceSettings s = {SPACE_DEFAULT_DIMENSIONS, SPACE_DEFAULT_MU, 0};
    return s;
}

void space_free(Space *sp)
{
    if (!sp)
        return;
    if (sp->ids)
        for (int i = 0; i < sp->n; i++)
            free(sp->ids[i]);
    free(sp->ids);
    free(sp->X);
    free(sp->L);
    free(sp->lo);
    free(sp->hi);
    free(sp->centre);
    free(sp);
}

/* δ(x, x') of Eq. 11: exactly equal coordinates. */
static int same_point(const double *a, const double *b, int d)
{
    for (int c = 0; c < d; c++)
        if (a[c] != b[c])
            return 0;
    return 1;
}

static double sqdist(const double *a, const double *b, int d)
{
    double s = 0;
    for (int c = 0; c < d; c++) {
        double t = a[c] - b[c];
        s += t * t;
    }
    return s;
}

/* The RMS distance of the points from their mean: the scale that brings the
 * embedding to unit order (§6.1: "set l = 1 and scale the embedding"). */
static double rms_radius(const double *X, int n, int d)
{
    double s = 0;
    for (int c = 0; c < d; c++) {
        double m = 0;
        for (int i = 0; i < n; i++)
            m += X[(size_t)i * d + c];
        m /= n;
        for (int i = 0; i < n; i++) {
            double t = X[(size_t)i * d + c] - m;
            s += t * t;
        }
    }
    return sqrt(s / n);
}

Space *space_new(int n, int cols, const double *X, const double *explained,
                 const char *const *ids, const SpaceSettings *s, char **errmsg)
{
    SpaceSettings def = space_default_settings();
    if (!s)
        s = &def;
    if (n < 1 || cols < 1 || s->dimensions < 1) {
        put_err(errmsg, "space: need at least one point and one dimension (n %d, columns %d, "
                        "dimensions %d)", n, cols, s->dimensions);
        return NULL;
    }
    if (!(s->mu >= 0) || !(s->length_scale >= 0) || !isfinite(s->length_scale)) {
        put_err(errmsg, "space: mu and length_scale must be finite and >= 0");
        return NULL;
    }
    int d = s->dimensions < cols ? s->dimensions : cols;
    Space *sp = calloc(1, sizeof *sp);
    if (!sp)
        goto nomem;
    sp->n = n;
    sp->d = d;
    sp->cols = cols;
    sp->mu = s->mu;
    sp->X = malloc((size_t)n * d * sizeof(double));
    sp->L = malloc((size_t)n * n * sizeof(double));
    sp->lo = malloc((size_t)d * sizeof(double));
    sp->hi = malloc((size_t)d * sizeof(double));
    sp->centre = malloc((size_t)d * sizeof(double));
    if (!sp->X || !sp->L || !sp->lo || !sp->hi || !sp->centre)
        goto nomem;
    for (int i = 0; i < n; i++)
        for (int c = 0; c < d; c++) {
            double v = X[(size_t)i * cols + c];
            if (!isfinite(v)) {
                put_err(errmsg, "space: coordinate %d of point %d is not a finite number", c + 1,
                        i + 1);
                goto fail;
            }
            sp->X[(size_t)i * d + c] = v;
        }
    if (ids) {
        sp->ids = calloc((size_t)n, sizeof(char *));
        if (!sp->ids)
            goto nomem;
        for (int i = 0; i < n; i++)
            if (ids[i] && !(sp->ids[i] = xstrdup(ids[i])))
                goto nomem;
    }
    sp->variance = -1;
    if (explained) {
        sp->variance = 0;
        for (int c = 0; c < d && c < n; c++)
            sp->variance += explained[c];
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < i; j++)
            if (same_point(sp->X + (size_t)i * d, sp->X + (size_t)j * d, d)) {
                put_err(errmsg, "space: points %d and %d (%s, %s) have the same coordinates in "
                                "the %d kept dimensions", j + 1, i + 1,
                        ids && ids[j] ? ids[j] : "?", ids && ids[i] ? ids[i] : "?", d);
                goto fail;
            }
    sp->l = s->length_scale > 0 ? s->length_scale : rms_radius(sp->X, n, d);
    if (!(sp->l > 0))
        sp->l = 1; /* one point: any scale */
    sp->inv2l2 = 1.0 / (2 * sp->l * sp->l);
    /* V_ij = c(x_i, x_j) (Eq. 11), lower triangle, factored once. */
    for (int j = 0; j < n; j++)
        for (int i = j; i < n; i++)
            sp->L[(size_t)j * n + i] =
                exp(-sqdist(sp->X + (size_t)i * d, sp->X + (size_t)j * d, d) * sp->inv2l2) +
                (i == j ? sp->mu : 0);
    if (chol_factor(n, sp->L) != 0) {
        put_err(errmsg, "space: the covariance matrix V is not positive definite (mu %g, "
                        "length scale %g); raise mu or lower the length scale", sp->mu, sp->l);
        goto fail;
    }
    for (int c = 0; c < d; c++) {
        sp->lo[c] = sp->hi[c] = sp->X[c];
        for (int i = 1; i < n; i++) {
            double v = sp->X[(size_t)i * d + c];
            sp->lo[c] = v < sp->lo[c] ? v : sp->lo[c];
            sp->hi[c] = v > sp->hi[c] ? v : sp->hi[c];
        }
        sp->centre[c] = 0.5 * (sp->lo[c] + sp->hi[c]);
    }
    return sp;
nomem:
    put_err(errmsg, "space: out of memory");
fail:
    space_free(sp);
    return NULL;
}

int space_n(const Space *sp) { return sp->n; }
int space_dims(const Space *sp) { return sp->d; }
int space_embedding_dims(const Space *sp) { return sp->cols; }
double space_length_scale(const Space *sp) { return sp->l; }
double space_mu(const Space *sp) { return sp->mu; }
double space_variance_kept(const Space *sp) { return sp->variance; }
const char *space_id(const Space *sp, int i) { return sp->ids ? sp->ids[i] : NULL; }
const double *space_point(const Space *sp, int i) { return sp->X + (size_t)i * sp->d; }

void space_bounds(const Space *sp, double *lo, double *hi, double *centre)
{
    size_t bytes = (size_t)sp->d * sizeof(double);
    if (lo)
        memcpy(lo, sp->lo, bytes);
    if (hi)
        memcpy(hi, sp->hi, bytes);
    if (centre)
        memcpy(centre, sp->centre, bytes);
}

void space_kernel(const Space *sp, const double *x, double *v)
{
    for (int i = 0; i < sp->n; i++) {
        const double *xi = sp->X + (size_t)i * sp->d;
        v[i] = exp(-sqdist(xi, x, sp->d) * sp->inv2l2) + (same_point(xi, x, sp->d) ? sp->mu : 0);
    }
}

int space_weights(const Space *sp, const double *x, double *w)
{
    for (int c = 0; c < sp->d; c++)
        if (!isfinite(x[c]))
            return -1;
    space_kernel(sp, x, w);
    /* wᵀ = v*ᵀ V⁻¹ (Eq. 10), i.e. w = V⁻¹ v* as V is symmetric. */
    return chol_solve(sp->n, sp->L, w, 1);
}
