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
    SpaceBlend blend;
    int choose_l, choose_mu; /* what space_fit_loo may change */
    SpaceLoo loo;
    double *L;       /* Cholesky factor of V, n*n column-major (lower) */
    double *lo, *hi, *centre; /* d each */
};

SpaceSettings space_default_settings(void)
{
    SpaceSettings s = {SPACE_DEFAULT_DIMENSIONS, SPACE_DEFAULT_MU, 0, SPACE_BLEND_CONVEX, 1};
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

/* V_ij = exp(−‖x_i − x_j‖² / 2l²) + μ δ_ij (Eq. 11: the nugget on V's
 * diagonal only, so that v* and the prediction are continuous in x), lower
 * triangle into L (n*n, column-major), factored.  0, or -1 if not PD. */
static int factor_V(const Space *sp, double l, double mu, double *L)
{
    int n = sp->n, d = sp->d;
    double k = 1.0 / (2 * l * l);
    for (int j = 0; j < n; j++)
        for (int i = j; i < n; i++)
            L[(size_t)j * n + i] =
                exp(-sqdist(sp->X + (size_t)i * d, sp->X + (size_t)j * d, d) * k) +
                (i == j ? mu : 0);
    return chol_factor(n, L);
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
    sp->blend = s->blend;
    sp->choose_l = !(s->length_scale > 0);
    sp->choose_mu = s->choose_mu;
    if (factor_V(sp, sp->l, sp->mu, sp->L) != 0) {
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
    for (int i = 0; i < sp->n; i++)
        v[i] = exp(-sqdist(sp->X + (size_t)i * sp->d, x, sp->d) * sp->inv2l2);
}

/* Affine weights from GP weights: the prior mean is the mean of Z, so
 * z* = m + Σ w_i (Z_i − m) = Σ (w_i + (1 − Σ w) / n) Z_i. */
static void add_mean(double *w, int n)
{
    double s = 0;
    for (int i = 0; i < n; i++)
        s += w[i];
    double add = (1 - s) / n;
    for (int i = 0; i < n; i++)
        w[i] += add;
}

/* SPACE_BLEND_CONVEX: negative weights to 0, the rest rescaled to sum 1 (the
 * positive part of affine weights sums to ≥ 1, so this is continuous in x). */
static void make_convex(double *w, int n)
{
    double s = 0;
    for (int i = 0; i < n; i++) {
        w[i] = w[i] > 0 ? w[i] : 0;
        s += w[i];
    }
    for (int i = 0; i < n; i++)
        w[i] /= s;
}

int space_weights(const Space *sp, const double *x, double *w)
{
    for (int c = 0; c < sp->d; c++)
        if (!isfinite(x[c]))
            return -1;
    space_kernel(sp, x, w);
    /* w = V⁻¹ v* (Eq. 10; V is symmetric) */
    if (chol_solve(sp->n, sp->L, w, 1) != 0)
        return -1;
    add_mean(w, sp->n);
    if (sp->blend == SPACE_BLEND_CONVEX)
        make_convex(w, sp->n);
    return 0;
}

const SpaceLoo *space_loo(const Space *sp) { return &sp->loo; }
SpaceBlend space_blend(const Space *sp) { return sp->blend; }

/* rᵀ G r for r = b − e_i (b n long, G n*n symmetric). */
static double quad_err(const double *G, const double *b, int i, int n)
{
    double s = 0;
    for (int p = 0; p < n; p++) {
        double rp = b[p] - (p == i);
        if (rp == 0)
            continue;
        double t = 0;
        for (int q = 0; q < n; q++)
            t += G[(size_t)p * n + q] * (b[q] - (q == i));
        s += rp * t;
    }
    return s > 0 ? s : 0;
}

/* The leave-one-out weights of every stimulus at (l, mu), row i in B (n*n,
 * row-major, B_ii = 0): the closed form of a GP's LOO mean (Rasmussen and
 * Williams 2006, Eq. 5.12), ŷ_i = −Σ_{j≠i} [V⁻¹]_ij / [V⁻¹]_ii y_j, with the
 * prior mean taken over the others and the blend applied as in
 * space_weights.  Vinv, work: n*n scratch.  0, or -1 if V is not PD. */
static int loo_weights(const Space *sp, double l, double mu, double *Vinv, double *B)
{
    int n = sp->n;
    if (factor_V(sp, l, mu, B) != 0)
        return -1;
    memset(Vinv, 0, (size_t)n * n * sizeof(double));
    for (int i = 0; i < n; i++)
        Vinv[(size_t)i * n + i] = 1;
    if (chol_solve(n, B, Vinv, n) != 0)
        return -1;
    for (int i = 0; i < n; i++) {
        double *b = B + (size_t)i * n, dii = Vinv[(size_t)i * n + i], s = 0;
        for (int j = 0; j < n; j++) {
            b[j] = j == i ? 0 : -Vinv[(size_t)i * n + j] / dii;
            s += b[j];
        }
        for (int j = 0; j < n; j++) /* the mean of the other n − 1 */
            if (j != i)
                b[j] += (1 - s) / (n - 1);
        if (sp->blend == SPACE_BLEND_CONVEX)
            make_convex(b, n);
    }
    return 0;
}

int space_loo_errors(const Space *sp, const double *gram, double values, double *loo,
                     double *nearest, char **errmsg)
{
    int n = sp->n, d = sp->d, rc = -1;
    if (n < 3) {
        put_err(errmsg, "space: leave-one-out needs at least 3 points");
        return -1;
    }
    double *Vinv = malloc((size_t)n * n * sizeof(double)), *B = malloc((size_t)n * n * sizeof(double));
    if (!Vinv || !B) {
        put_err(errmsg, "space: out of memory");
        goto cleanup;
    }
    if (loo_weights(sp, sp->l, sp->mu, Vinv, B) < 0) {
        put_err(errmsg, "space: V is not positive definite");
        goto cleanup;
    }
    for (int i = 0; i < n; i++) {
        if (loo)
            loo[i] = sqrt(quad_err(gram, B + (size_t)i * n, i, n) / values);
        if (nearest) {
            int best = -1;
            double bd = INFINITY;
            for (int j = 0; j < n; j++) {
                double dd = j == i ? INFINITY : sqdist(sp->X + (size_t)i * d, sp->X + (size_t)j * d, d);
                if (dd < bd)
                    bd = dd, best = j;
            }
            double e = gram[(size_t)i * n + i] - 2 * gram[(size_t)i * n + best] +
                       gram[(size_t)best * n + best];
            nearest[i] = sqrt((e > 0 ? e : 0) / values);
        }
    }
    rc = 0;
cleanup:
    free(Vinv);
    free(B);
    return rc;
}

/* Mean over stimuli of the LOO squared error per value at (l, mu); +inf if
 * V is not PD there. */
static double loo_mse(const Space *sp, const double *gram, double values, double l, double mu,
                      double *Vinv, double *B)
{
    int n = sp->n;
    if (loo_weights(sp, l, mu, Vinv, B) < 0)
        return INFINITY;
    double s = 0;
    for (int i = 0; i < n; i++)
        s += quad_err(gram, B + (size_t)i * n, i, n);
    return s / ((double)n * values);
}

int space_fit_loo(Space *sp, const double *gram, double values, char **errmsg)
{
    int n = sp->n;
    if (n < 3 || !(values > 0))
        return 0; /* nothing to leave out: l stays as built */
    if (n > SPACE_LOO_MAX_N && (sp->choose_l || sp->choose_mu))
        sp->choose_l = sp->choose_mu = 0; /* O(n³) per candidate: keep l, still report */
    double *Vinv = malloc((size_t)n * n * sizeof(double)), *B = malloc((size_t)n * n * sizeof(double));
    double *loo = malloc((size_t)n * sizeof(double)), *nn = malloc((size_t)n * sizeof(double));
    int rc = -1;
    if (!Vinv || !B || !loo || !nn) {
        put_err(errmsg, "space: out of memory");
        goto cleanup;
    }
    /* l on a log grid around the RMS radius r (r/8 ... 4r, 2^(1/4) apart),
     * μ over decades from the paper's 1e-4 when it may be chosen. */
    double r = rms_radius(sp->X, n, sp->d), best = INFINITY, bl = sp->l, bm = sp->mu;
    if (!(r > 0))
        r = 1;
    int nl = sp->choose_l ? 21 : 1, nm = sp->choose_mu ? 5 : 1, tried = 0;
    for (int a = 0; a < nl; a++)
        for (int b = 0; b < nm; b++) {
            double l = sp->choose_l ? r * pow(2, (a - 12) / 4.0) : sp->l;
            double mu = sp->choose_mu ? 1e-4 * pow(10, b) : sp->mu;
            double e = loo_mse(sp, gram, values, l, mu, Vinv, B);
            tried++;
            if (e < best)
                best = e, bl = l, bm = mu;
        }
    if (!isfinite(best)) {
        put_err(errmsg, "space: V is not positive definite at any length scale tried");
        goto cleanup;
    }
    if (factor_V(sp, bl, bm, sp->L) != 0) {
        put_err(errmsg, "space: V is not positive definite (mu %g, length scale %g)", bm, bl);
        goto cleanup;
    }
    sp->l = bl;
    sp->mu = bm;
    sp->inv2l2 = 1.0 / (2 * bl * bl);
    if (space_loo_errors(sp, gram, values, loo, nn, errmsg) < 0)
        goto cleanup;
    double sl = 0, sn = 0, ss = 0;
    int better = 0;
    for (int i = 0; i < n; i++) { /* the fit at the stimuli themselves */
        space_weights(sp, space_point(sp, i), B);
        ss += quad_err(gram, B, i, n) / values;
    }
    for (int i = 0; i < n; i++) {
        sl += loo[i] * loo[i];
        sn += nn[i] * nn[i];
        better += loo[i] < nn[i];
    }
    sp->loo.done = 1;
    sp->loo.rmse = sqrt(sl / n);
    sp->loo.nearest_rmse = sqrt(sn / n);
    sp->loo.better_share = (double)better / n;
    sp->loo.self_rmse = sqrt(ss / n);
    sp->loo.candidates = tried;
    sp->loo.chosen = sp->choose_l || sp->choose_mu;
    rc = 0;
cleanup:
    free(Vinv);
    free(B);
    free(loo);
    free(nn);
    return rc;
}
