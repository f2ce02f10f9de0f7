/* response_model.c: answer probabilities of a triplet given an embedding
 * (softmax or crowd kernel) and the 1-D maximum-likelihood fit of the noise
 * parameter.  Formulas in response_model.h. */
#include "response_model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

#define SCAN_POINTS 49
#define GOLDEN_ITERS 60

int resp_model_parse(const char *name, RespModelKind *kind)
{
    if (!name)
        return -1;
    if (!strcmp(name, "softmax")) {
        *kind = RESP_SOFTMAX;
        return 0;
    }
    if (!strcmp(name, "crowd_kernel")) {
        *kind = RESP_CROWD_KERNEL;
        return 0;
    }
    return -1;
}

const char *resp_model_name(RespModelKind kind)
{
    return kind == RESP_CROWD_KERNEL ? "crowd_kernel" : "softmax";
}

void resp_probs3(const RespModel *m, double dab, double dac, double dbc, double p[3])
{
    double e0, e1, e2;
    if (m->kind == RESP_CROWD_KERNEL) {
        e0 = 1.0 / (m->theta + dab);
        e1 = 1.0 / (m->theta + dac);
        e2 = 1.0 / (m->theta + dbc);
    } else {
        /* Shift by the smallest distance so that one term is exp(0) = 1. */
        double lo = fmin(dab, fmin(dac, dbc));
        double inv = 1.0 / m->theta;
        e0 = exp(-(dab - lo) * inv);
        e1 = exp(-(dac - lo) * inv);
        e2 = exp(-(dbc - lo) * inv);
    }
    double z = e0 + e1 + e2;
    p[0] = e0 / z;
    p[1] = e1 / z;
    p[2] = e2 / z;
}

static double sqdist(const double *X, int d, int a, int b)
{
    const double *xa = X + (size_t)a * d, *xb = X + (size_t)b * d;
    double s = 0;
    for (int k = 0; k < d; k++) {
        double v = xa[k] - xb[k];
        s += v * v;
    }
    return s;
}

/* One response reduced to what the likelihood needs: the squared distance of
 * the chosen pair and of the other pair(s); d2 < 0 for a classic triplet. */
typedef struct {
    double dc, d1, d2, w;
} Obs;

/* ln p(chosen) for one observation. */
static double obs_logp(RespModelKind kind, double theta, const Obs *o)
{
    if (kind == RESP_CROWD_KERNEL) {
        double ec = 1.0 / (theta + o->dc), z = ec + 1.0 / (theta + o->d1);
        if (o->d2 >= 0)
            z += 1.0 / (theta + o->d2);
        return log(ec / z);
    }
    double lo = fmin(o->dc, o->d1);
    if (o->d2 >= 0)
        lo = fmin(lo, o->d2);
    double inv = 1.0 / theta;
    double z = exp(-(o->dc - lo) * inv) + exp(-(o->d1 - lo) * inv);
    if (o->d2 >= 0)
        z += exp(-(o->d2 - lo) * inv);
    return -(o->dc - lo) * inv - log(z);
}

double resp_logp(const RespModel *m, double dc, double d1, double d2)
{
    Obs o = {dc, d1, d2, 1.0};
    return obs_logp(m->kind, m->theta, &o);
}

void resp_logp_derivs(const RespModel *m, const double *d, int nd, double *logp,
                      double g[3], double h[9])
{
    double e[3] = {0, 0, 0}, p[3] = {0, 0, 0}, z = 0;
    for (int k = 0; k < 9; k++)
        h[k] = 0;
    g[0] = g[1] = g[2] = 0;
    if (m->kind == RESP_CROWD_KERNEL) {
        /* e_k = 1/(δ+d_k), ∂e_k/∂d_k = -e_k²; ln p = ln e_0 - ln Σ e. */
        for (int k = 0; k < nd; k++) {
            e[k] = 1.0 / (m->theta + d[k]);
            z += e[k];
        }
        *logp = log(e[0] / z);
        for (int k = 0; k < nd; k++) {
            g[k] = e[k] * e[k] / z - (k == 0 ? e[0] : 0);
            for (int l = 0; l < nd; l++)
                h[k * 3 + l] = e[k] * e[k] * e[l] * e[l] / (z * z) +
                               (k == l ? -2 * e[k] * e[k] * e[k] / z : 0) +
                               (k == 0 && l == 0 ? e[0] * e[0] : 0);
        }
        return;
    }
    /* softmax: ln p = -β d_0 - ln Σ exp(-β d_k), β = 1/τ. */
    double beta = 1.0 / m->theta, lo = d[0];
    for (int k = 1; k < nd; k++)
        lo = fmin(lo, d[k]);
    for (int k = 0; k < nd; k++) {
        e[k] = exp(-beta * (d[k] - lo));
        z += e[k];
    }
    for (int k = 0; k < nd; k++)
        p[k] = e[k] / z;
    *logp = -beta * (d[0] - lo) - log(z);
    for (int k = 0; k < nd; k++) {
        g[k] = beta * p[k] - (k == 0 ? beta : 0);
        for (int l = 0; l < nd; l++)
            h[k * 3 + l] = -beta * beta * ((k == l ? p[k] : 0) - p[k] * p[l]);
    }
}

static int valid(const Triplet *t, int n)
{
    return t->i >= 0 && t->i < n && t->j >= 0 && t->j < n && t->k >= 0 && t->k < n &&
           t->i != t->j && t->i != t->k && t->j != t->k && t->w > 0;
}

static void to_obs(const double *X, int d, const Triplet *t, Obs *o)
{
    o->dc = sqdist(X, d, t->i, t->j);
    o->d1 = sqdist(X, d, t->i, t->k);
    o->d2 = t->kind == TRIPLET_ODD ? sqdist(X, d, t->j, t->k) : -1.0;
    o->w = t->w;
}

double resp_loglik(const RespModel *m, const double *X, int n, int d,
                   const Triplet *t, size_t nt)
{
    double ll = 0;
    for (size_t q = 0; q < nt; q++) {
        if (!valid(&t[q], n))
            continue;
        Obs o;
        to_obs(X, d, &t[q], &o);
        ll += o.w * obs_logp(m->kind, m->theta, &o);
    }
    return ll;
}

static double total_ll(RespModelKind kind, double theta, const Obs *o, size_t no)
{
    double ll = 0;
    for (size_t q = 0; q < no; q++)
        ll += o[q].w * obs_logp(kind, theta, &o[q]);
    return ll;
}

int resp_fit(RespModelKind kind, const double *X, int n, int d, const Triplet *t,
             size_t nt, RespFitInfo *info, char **errmsg)
{
    int rc = -1;
    Obs *obs = NULL;
    memset(info, 0, sizeof *info);
    if (n < 3 || d < 1 || !X) {
        put_err(errmsg, "response model fit: need n >= 3 points and d >= 1 (n=%d, d=%d)", n, d);
        goto cleanup;
    }
    double s = 0;
    for (int a = 0; a < n; a++)
        for (int b = a + 1; b < n; b++)
            s += sqdist(X, d, a, b);
    s /= 0.5 * n * (n - 1);
    if (!(s > 0) || !isfinite(s)) {
        put_err(errmsg, "response model fit: the embedding has no spread (mean squared distance %g)", s);
        goto cleanup;
    }
    obs = malloc((nt ? nt : 1) * sizeof *obs);
    if (!obs) {
        put_err(errmsg, "response model fit: out of memory");
        goto cleanup;
    }
    size_t no = 0;
    double wsum = 0;
    for (size_t q = 0; q < nt; q++) {
        if (t[q].i < 0 || t[q].i >= n || t[q].j < 0 || t[q].j >= n || t[q].k < 0 || t[q].k >= n) {
            put_err(errmsg, "response model fit: response %zu has a stimulus index outside [0, %d)", q, n);
            goto cleanup;
        }
        if (!valid(&t[q], n))
            continue;
        to_obs(X, d, &t[q], &obs[no]);
        wsum += obs[no].w;
        no++;
    }
    if (no == 0) {
        put_err(errmsg, "response model fit: no usable responses");
        goto cleanup;
    }
    double llo = log(1e-4 * s), lhi = log(1e2 * s);
    double step = (lhi - llo) / (SCAN_POINTS - 1);
    int best = 0;
    double bestll = -INFINITY;
    for (int g = 0; g < SCAN_POINTS; g++) {
        double ll = total_ll(kind, exp(llo + g * step), obs, no);
        if (ll > bestll) {
            bestll = ll;
            best = g;
        }
    }
    /* Golden section on ln θ in [best-1, best+1] (clamped to the range). */
    double a = llo + (best > 0 ? best - 1 : 0) * step;
    double b = llo + (best < SCAN_POINTS - 1 ? best + 1 : SCAN_POINTS - 1) * step;
    const double gr = 0.6180339887498949;
    double x1 = b - gr * (b - a), x2 = a + gr * (b - a);
    double f1 = total_ll(kind, exp(x1), obs, no), f2 = total_ll(kind, exp(x2), obs, no);
    for (int it = 0; it < GOLDEN_ITERS; it++) {
        if (f1 >= f2) {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - gr * (b - a);
            f1 = total_ll(kind, exp(x1), obs, no);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + gr * (b - a);
            f2 = total_ll(kind, exp(x2), obs, no);
        }
    }
    double lt = 0.5 * (a + b);
    double ll = total_ll(kind, exp(lt), obs, no);
    /* The scan point itself may beat the refined interior (flat ends). */
    if (bestll > ll) {
        lt = llo + best * step;
        ll = bestll;
    }
    info->theta = exp(lt);
    info->loglik = ll;
    info->weight = wsum;
    info->mean_loglik = ll / wsum;
    info->lo = exp(llo);
    info->hi = exp(lhi);
    info->at_bound = (lt - llo < 0.5 * step) || (lhi - lt < 0.5 * step);
    rc = 0;
cleanup:
    free(obs);
    return rc;
}
