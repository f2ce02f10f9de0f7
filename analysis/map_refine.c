/* map_refine.c: the fit refined to the response model's most probable
 * embedding (map_refine.h). */
#include "map_refine.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lapack.h"
#include "xstr.h"

static double thread_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The objective of map_refine.h at X and its gradient G (n x d); *ll gets
 * the log-likelihood part. */
static double objective(const RespModel *m, const double *X, int n, int d, const Triplet *t,
                        size_t nt, const double *inv_var, double *G, double *ll)
{
    double f = 0;
    memset(G, 0, (size_t)n * (size_t)d * sizeof *G);
    for (size_t q = 0; q < nt; q++) {
        const double *xa = X + (size_t)t[q].i * d, *xb = X + (size_t)t[q].j * d,
                     *xc = X + (size_t)t[q].k * d;
        /* Squared distances of the chosen pair (i,j) first, then (i,k), (j,k). */
        double dd[3] = {0, 0, 0};
        for (int e = 0; e < d; e++) {
            double u = xa[e] - xb[e], v = xa[e] - xc[e], z = xb[e] - xc[e];
            dd[0] += u * u;
            dd[1] += v * v;
            dd[2] += z * z;
        }
        int nd = t[q].kind == TRIPLET_CLASSIC ? 2 : 3;
        double lp, g[3], h[9];
        resp_logp_derivs(m, dd, nd, &lp, g, h);
        f += t[q].w * lp;
        double *ga = G + (size_t)t[q].i * d, *gb = G + (size_t)t[q].j * d, *gc = G + (size_t)t[q].k * d;
        double wab = 2 * t[q].w * g[0], wac = 2 * t[q].w * g[1], wbc = nd == 3 ? 2 * t[q].w * g[2] : 0;
        for (int e = 0; e < d; e++) {
            double u = wab * (xa[e] - xb[e]), v = wac * (xa[e] - xc[e]), z = wbc * (xb[e] - xc[e]);
            ga[e] += u + v;
            gb[e] += z - u;
            gc[e] -= v + z;
        }
    }
    *ll = f;
    for (int a = 0; a < n; a++)
        for (int e = 0; e < d; e++) {
            double x = X[(size_t)a * d + e];
            f -= 0.5 * inv_var[e] * x * x;
            G[(size_t)a * d + e] -= inv_var[e] * x;
        }
    return f;
}

/* Centres X and rotates it to its principal axes, column k signed to agree
 * with column k of X0 (the starting embedding). */
static int principal_axes(double *X, int n, int d, const double *X0)
{
    double *C = calloc((size_t)d * d, sizeof *C), *ev = malloc((size_t)d * sizeof *ev),
           *V = malloc((size_t)d * d * sizeof *V), *row = malloc((size_t)d * sizeof *row);
    EigWork *w = eig_work_new(d);
    int rc = -1;
    if (!C || !ev || !V || !row || !w)
        goto done;
    for (int e = 0; e < d; e++) {
        double mean = 0;
        for (int a = 0; a < n; a++)
            mean += X[(size_t)a * d + e];
        mean /= n;
        for (int a = 0; a < n; a++)
            X[(size_t)a * d + e] -= mean;
    }
    for (int a = 0; a < n; a++)
        for (int e = 0; e < d; e++)
            for (int f = 0; f < d; f++)
                C[(size_t)f * d + e] += X[(size_t)a * d + e] * X[(size_t)a * d + f];
    if (eig_sym(w, C, ev, V) < 0)
        goto done;
    /* eig_sym's order is ascending: component k is eigenvector d-1-k. */
    for (int k = 0; k < d; k++) {
        const double *v = V + (size_t)(d - 1 - k) * d;
        double agree = 0;
        for (int a = 0; a < n; a++) {
            double p = 0;
            for (int e = 0; e < d; e++)
                p += X[(size_t)a * d + e] * v[e];
            agree += p * X0[(size_t)a * d + k];
        }
        if (agree < 0)
            for (int e = 0; e < d; e++)
                C[(size_t)k * d + e] = -v[e];
        else
            for (int e = 0; e < d; e++)
                C[(size_t)k * d + e] = v[e];
    }
    for (int a = 0; a < n; a++) {
        double *x = X + (size_t)a * d;
        for (int k = 0; k < d; k++) {
            double p = 0;
            for (int e = 0; e < d; e++)
                p += x[e] * C[(size_t)k * d + e];
            row[k] = p;
        }
        memcpy(x, row, (size_t)d * sizeof *x);
    }
    rc = 0;
done:
    eig_work_free(w);
    free(C);
    free(ev);
    free(V);
    free(row);
    return rc;
}

int map_refine(const RespModel *m, double *X, int n, int d, const Triplet *t, size_t nt,
               int max_iterations, double max_cpu_seconds, MapRefineInfo *info, char **errmsg)
{
    double cpu0 = thread_seconds();
    if (n < 3 || d < 1 || !X || !m || max_iterations < 1) {
        put_err(errmsg, "map refine: need n >= 3, d >= 1 and at least one iteration (n=%d, d=%d, %d)",
                n, d, max_iterations);
        return -1;
    }
    double wsum = 0;
    for (size_t q = 0; q < nt; q++) {
        if (t[q].i < 0 || t[q].i >= n || t[q].j < 0 || t[q].j >= n || t[q].k < 0 || t[q].k >= n) {
            put_err(errmsg, "map refine: response %zu names a stimulus outside 0..%d", q, n - 1);
            return -1;
        }
        wsum += t[q].w;
    }
    if (!(wsum > 0)) {
        put_err(errmsg, "map refine: no responses");
        return -1;
    }
    size_t sz = (size_t)n * d;
    double *inv_var = malloc((size_t)d * sizeof *inv_var), *G = malloc(sz * sizeof *G),
           *Xn = malloc(sz * sizeof *Xn), *Gn = malloc(sz * sizeof *Gn), *X0 = malloc(sz * sizeof *X0);
    int rc = -1;
    if (!inv_var || !G || !Xn || !Gn || !X0) {
        put_err(errmsg, "map refine: out of memory");
        goto done;
    }
    double spread = 0;
    for (int e = 0; e < d; e++) {
        double v = 0;
        for (int a = 0; a < n; a++)
            v += X[(size_t)a * d + e] * X[(size_t)a * d + e];
        v /= n;
        if (!(v > 0) || !isfinite(v)) {
            put_err(errmsg, "map refine: component %d of the embedding has no spread", e + 1);
            goto done;
        }
        inv_var[e] = 1 / v;
        spread += v;
    }
    memcpy(X0, X, sz * sizeof *X0);
    double ll, lln;
    double f = objective(m, X, n, d, t, nt, inv_var, G, &ll);
    MapRefineInfo in = {1, f, f, ll / wsum, ll / wsum, 0};
    double gg = 0;
    for (size_t e = 0; e < sz; e++)
        gg += G[e] * G[e];
    /* The first step moves the points by about 1e-3 of their spread. */
    double step = gg > 0 ? 1e-3 * sqrt(spread * n / gg) : 0;
    while (in.iterations < max_iterations && step > 0) {
        if (max_cpu_seconds > 0 && thread_seconds() - cpu0 >= max_cpu_seconds) {
            in.limited = 1;
            break;
        }
        for (size_t e = 0; e < sz; e++)
            Xn[e] = X[e] + step * G[e];
        double fn = objective(m, Xn, n, d, t, nt, inv_var, Gn, &lln);
        in.iterations++;
        if (!(fn >= f)) {
            step *= 0.5;
            continue;
        }
        /* Barzilai-Borwein: s·s / -(s·y), the curvature along the step. */
        double sy = 0, ss = 0;
        for (size_t e = 0; e < sz; e++) {
            double se = Xn[e] - X[e];
            sy += se * (Gn[e] - G[e]);
            ss += se * se;
        }
        memcpy(X, Xn, sz * sizeof *X);
        memcpy(G, Gn, sz * sizeof *G);
        double gain = fn - f;
        f = fn;
        ll = lln;
        if (gain <= 1e-10 * fabs(f))
            break;
        step = sy < 0 ? ss / -sy : 2 * step;
    }
    if (principal_axes(X, n, d, X0) < 0) {
        memcpy(X, X0, sz * sizeof *X);
        put_err(errmsg, "map refine: out of memory or eigensolver failure");
        goto done;
    }
    in.logpost = f;
    in.mean_loglik = ll / wsum;
    if (info)
        *info = in;
    rc = 0;
done:
    free(inv_var);
    free(G);
    free(Xn);
    free(Gn);
    free(X0);
    return rc;
}
