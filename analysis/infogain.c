/* infogain.c: the mean-field sampled posterior and the information gain of
 * triplets (formulas in infogain.h). */
#include "infogain.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lapack.h"
#include "xrng.h"
#include "xstr.h"

#define MAX_DIM IG_MAX_DIM
#define LN2 0.69314718055994530942
#define PROPOSAL_WIDEN 1.2 /* proposal variance / target variance */

struct IgPosterior {
    RespModel m;
    int n, d, S;
    double *mean; /* n x d Gaussian means, or NULL (from samples) */
    /* Per pair and sample, the unnormalised answer weight e and its log l:
     * softmax e = exp(-D/τ), l = -D/τ; crowd kernel e = 1/(δ+D), l = ln e.
     * Layout [pair][s], so a triplet reads three contiguous rows. */
    double *tab;
    double *ltab;
};

void ig_default_settings(IgSettings *s)
{
    s->samples = 0;
    s->proposals = 64;
    s->threads = 2;
    s->max_rounds = 6;
    s->prior_scale = 0.5;
    s->seed = 1;
    s->balanced = 1;
}

/* m draws of N(0, I_d) into e[m*d] from r.  balanced: antithetic pairs
 * (e, -e), so the sample mean is 0, in random order, then whitened by the
 * Cholesky factor of their sample second moment, so it is I exactly (when m
 * is even and m > 2d; otherwise the pairs alone).  Each draw is still marginally close to N(0, I), and a
 * Gaussian target's moments come out exact rather than to O(1/sqrt m). */
static void normal_draws(Xrng *r, int m, int d, int balanced, double *e)
{
    if (!balanced) {
        for (size_t q = 0; q < (size_t)m * d; q++)
            e[q] = xrng_normal(r);
        return;
    }
    for (int q = 0; q < m; q += 2)
        for (int k = 0; k < d; k++) {
            double v = xrng_normal(r);
            e[(size_t)q * d + k] = v;
            if (q + 1 < m)
                e[(size_t)(q + 1) * d + k] = -v;
        }
    /* Shuffled, so that sample s of one stimulus is not the reflection of
     * sample s of every other (the joint samples stay independent across
     * stimuli; the shuffle measured better than joint antithetic pairs). */
    for (int q = m - 1; q > 0; q--) {
        int j = (int)(xrng_uniform(r) * (q + 1));
        if (j > q)
            j = q;
        for (int k = 0; k < d; k++) {
            double t = e[(size_t)q * d + k];
            e[(size_t)q * d + k] = e[(size_t)j * d + k];
            e[(size_t)j * d + k] = t;
        }
    }
    if (m <= 2 * d || (m & 1))
        return;
    double c[MAX_DIM * MAX_DIM] = {0}, l[MAX_DIM * MAX_DIM];
    for (int q = 0; q < m; q++) {
        const double *x = e + (size_t)q * d;
        for (int a = 0; a < d; a++)
            for (int b = 0; b <= a; b++)
                c[a * d + b] += x[a] * x[b] / m;
    }
    for (int a = 0; a < d; a++)
        for (int b = 0; b < a; b++)
            c[b * d + a] = c[a * d + b];
    /* plain Cholesky; skip the whitening if it is not positive */
    for (int i = 0; i < d; i++)
        for (int j = 0; j <= i; j++) {
            double s = c[i * d + j];
            for (int k = 0; k < j; k++)
                s -= l[i * d + k] * l[j * d + k];
            if (i == j) {
                if (!(s > 0))
                    return;
                l[i * d + i] = sqrt(s);
            } else {
                l[i * d + j] = s / l[j * d + j];
            }
        }
    /* e <- L^-1 e (forward substitution) */
    for (int q = 0; q < m; q++) {
        double *x = e + (size_t)q * d;
        for (int i = 0; i < d; i++) {
            double s = x[i];
            for (int k = 0; k < i; k++)
                s -= l[i * d + k] * x[k];
            x[i] = s / l[i * d + i];
        }
    }
}

/* Index of the unordered pair a < b among the n(n-1)/2 pairs. */
static size_t pair_index(int n, int a, int b)
{
    return (size_t)a * (size_t)(2 * n - a - 1) / 2 + (size_t)(b - a - 1);
}

void ig_posterior_free(IgPosterior *p)
{
    if (!p)
        return;
    free(p->mean);
    free(p->tab);
    free(p->ltab);
    free(p);
}

int ig_posterior_n(const IgPosterior *p)
{
    return p->n;
}

int ig_posterior_samples(const IgPosterior *p)
{
    return p->S;
}

const double *ig_posterior_mean(const IgPosterior *p, int i)
{
    if (!p->mean || i < 0 || i >= p->n)
        return NULL;
    return p->mean + (size_t)i * p->d;
}

/* Fills the pair tables from joint samples[S][n][d]. */
static int fill_tables(IgPosterior *p, const double *samples)
{
    int n = p->n, d = p->d, S = p->S;
    size_t np = (size_t)n * (n - 1) / 2;
    p->tab = malloc(np * S * sizeof(double));
    p->ltab = malloc(np * S * sizeof(double));
    if (!p->tab || !p->ltab)
        return -1;
    for (int a = 0; a < n; a++)
        for (int b = a + 1; b < n; b++) {
            size_t row = pair_index(n, a, b) * S;
            for (int s = 0; s < S; s++) {
                const double *xa = samples + ((size_t)s * n + a) * d;
                const double *xb = samples + ((size_t)s * n + b) * d;
                double D = 0;
                for (int k = 0; k < d; k++) {
                    double v = xa[k] - xb[k];
                    D += v * v;
                }
                double l = p->m.kind == RESP_CROWD_KERNEL ? -log(p->m.theta + D) : -D / p->m.theta;
                p->ltab[row + s] = l;
                p->tab[row + s] = exp(l);
            }
        }
    return 0;
}

static IgPosterior *posterior_new(const RespModel *m, int S, int n, int d, char **errmsg)
{
    if (!m || !(m->theta > 0) || S < 1 || n < 3 || d < 1 || d > MAX_DIM) {
        put_err(errmsg, "info gain: need theta > 0, S >= 1, n >= 3, 1 <= d <= %d", MAX_DIM);
        return NULL;
    }
    IgPosterior *p = calloc(1, sizeof *p);
    if (!p) {
        put_err(errmsg, "info gain: out of memory");
        return NULL;
    }
    p->m = *m;
    p->n = n;
    p->d = d;
    p->S = S;
    return p;
}

int ig_posterior_from_samples(const RespModel *m, const double *samples, int S,
                              int n, int d, IgPosterior **out, char **errmsg)
{
    *out = NULL;
    IgPosterior *p = posterior_new(m, S, n, d, errmsg);
    if (!p)
        return -1;
    if (fill_tables(p, samples) < 0) {
        ig_posterior_free(p);
        put_err(errmsg, "info gain: out of memory");
        return -1;
    }
    *out = p;
    return 0;
}

/* ---- mean-field posterior by adaptive importance sampling ---- */

/* One response as seen from stimulus i: the squared distances of the chosen
 * pair (slot 0) and of the other pair(s), each either |z - x_obj|² (obj >= 0)
 * or a constant cst not involving i. */
typedef struct {
    int obj[3], nd;
    double cst[3], w;
} Entry;

static double sq(const double *a, const double *b, int d)
{
    double s = 0;
    for (int k = 0; k < d; k++) {
        double v = a[k] - b[k];
        s += v * v;
    }
    return s;
}

static void entry_dists(const Entry *e, const double *X, int d, const double *z, double *dk)
{
    for (int k = 0; k < e->nd; k++)
        dk[k] = e->obj[k] >= 0 ? sq(z, X + (size_t)e->obj[k] * d, d) : e->cst[k];
}

/* ln Π p(answer | x_i = z, others at X)^{w} over stimulus i's entries. */
static double entries_loglik(const RespModel *m, const double *X, int d, const Entry *e,
                             int ne, const double *z)
{
    double ll = 0;
    for (int q = 0; q < ne; q++) {
        double dk[3];
        entry_dists(&e[q], X, d, z, dk);
        ll += e[q].w * resp_logp(m, dk[0], dk[1], e[q].nd == 3 ? dk[2] : -1.0);
    }
    return ll;
}

/* Gradient grad[d] and Hessian hess[d*d] (row-major) of the log-likelihood
 * of stimulus i's entries at z (chain rule through d_k = |z - x_k|²:
 * ∇d_k = 2(z - x_k), ∇²d_k = 2I). */
static void entries_derivs(const RespModel *m, const double *X, int d, const Entry *e,
                           int ne, const double *z, double *grad, double *hess)
{
    memset(grad, 0, (size_t)d * sizeof *grad);
    memset(hess, 0, (size_t)d * d * sizeof *hess);
    double dv[3][MAX_DIM];
    for (int q = 0; q < ne; q++) {
        double dk[3], lp, g[3], h[9];
        entry_dists(&e[q], X, d, z, dk);
        resp_logp_derivs(m, dk, e[q].nd, &lp, g, h);
        double w = e[q].w;
        for (int k = 0; k < e[q].nd; k++) {
            if (e[q].obj[k] < 0)
                continue;
            const double *xk = X + (size_t)e[q].obj[k] * d;
            for (int j = 0; j < d; j++) {
                dv[k][j] = 2.0 * (z[j] - xk[j]);
                grad[j] += w * g[k] * dv[k][j];
            }
            for (int j = 0; j < d; j++)
                hess[j * d + j] += w * g[k] * 2.0;
        }
        for (int k = 0; k < e[q].nd; k++) {
            if (e[q].obj[k] < 0)
                continue;
            for (int l = 0; l < e[q].nd; l++) {
                if (e[q].obj[l] < 0 || h[k * 3 + l] == 0)
                    continue;
                double c = w * h[k * 3 + l];
                for (int a = 0; a < d; a++)
                    for (int b = 0; b < d; b++)
                        hess[a * d + b] += c * dv[k][a] * dv[l][b];
            }
        }
    }
}

/* Lower Cholesky factor of the d x d SPD matrix c (row-major) into l; adds
 * jitter if needed.  Returns 0, -1 if it is hopeless. */
static int cholesky(const double *c, int d, double *l)
{
    double jitter = 0;
    double scale = 0;
    for (int k = 0; k < d; k++)
        scale += c[k * d + k];
    scale = scale > 0 ? scale / d : 1.0;
    for (int attempt = 0; attempt < 8; attempt++) {
        int ok = 1;
        memset(l, 0, (size_t)d * d * sizeof *l);
        for (int i = 0; i < d && ok; i++)
            for (int j = 0; j <= i; j++) {
                double s = c[i * d + j] + (i == j ? jitter : 0);
                for (int k = 0; k < j; k++)
                    s -= l[i * d + k] * l[j * d + k];
                if (i == j) {
                    if (!(s > 0)) {
                        ok = 0;
                        break;
                    }
                    l[i * d + i] = sqrt(s);
                } else {
                    l[i * d + j] = s / l[j * d + j];
                }
            }
        if (ok)
            return 0;
        jitter = jitter > 0 ? jitter * 100 : 1e-12 * scale;
    }
    return -1;
}

/* Posterior of stimulus i: Gaussian (mu, c), d x d row-major, the caller's.
 * Round 0 proposes from a Laplace approximation at the mode (damped Newton
 * from X_i; precision -H + prior precision with eigenvalues floored at the
 * weakest prior precision; variance widened by PROPOSAL_WIDEN); later rounds
 * from the moment-matched Gaussian, widened likewise.  Scratch: z[M*d], eps[M*d], lw[M].  Returns the
 * rounds used and the final ESS. */
static int object_posterior(const RespModel *m, const double *X, int d, int i,
                            const Entry *e, int ne, const double *sig, const IgSettings *st,
                            EigWork *ew, double *z, double *eps, double *lw, double *mu,
                            double *c, double *ess_out)
{
    int M = st->proposals;
    double l[MAX_DIM * MAX_DIM], qmu[MAX_DIM], qc[MAX_DIM * MAX_DIM];
    double grad[MAX_DIM], hess[MAX_DIM * MAX_DIM], ev[MAX_DIM], u[MAX_DIM * MAX_DIM];
    const double *xi = X + (size_t)i * d;
    double prec[MAX_DIM], prec0 = INFINITY; /* prior precisions; the weakest */
    for (int k = 0; k < d; k++) {
        prec[k] = 1.0 / (sig[k] * sig[k]);
        prec0 = fmin(prec0, prec[k]);
    }
    Xrng r;
    xrng_seed(&r, st->seed * 0x9E3779B97F4A7C15ULL + (uint64_t)i * 0xD1B54A32D192ED03ULL + 1);

    memcpy(qmu, xi, (size_t)d * sizeof *qmu);
    memset(qc, 0, (size_t)d * d * sizeof *qc);
    for (int k = 0; k < d; k++)
        qc[k * d + k] = sig[k] * sig[k];
    if (ne == 0) {
        /* No data: the posterior is the prior. */
        memcpy(mu, qmu, (size_t)d * sizeof *mu);
        memcpy(c, qc, (size_t)d * d * sizeof *c);
        *ess_out = M;
        return 0;
    }
    /* Laplace proposal at the posterior mode: damped Newton from X_i on
     * ln prior + ln likelihood, the precision's eigenvalues floored at the
     * weakest prior precision (the likelihood need not be concave), steps
     * clipped to one prior sd and halved until the objective improves. */
    double zc[MAX_DIM], zt[MAX_DIM], smax = 0;
    for (int k = 0; k < d; k++)
        smax = fmax(smax, sig[k]);
    memcpy(zc, xi, (size_t)d * sizeof *zc);
    double fc = entries_loglik(m, X, d, e, ne, zc);
    for (int it = 0; it < 12; it++) {
        entries_derivs(m, X, d, e, ne, zc, grad, hess);
        for (int a = 0; a < d * d; a++)
            hess[a] = -hess[a];
        for (int k = 0; k < d; k++) {
            hess[k * d + k] += prec[k];
            grad[k] -= prec[k] * (zc[k] - xi[k]);
        }
        if (eig_sym(ew, hess, ev, u) < 0)
            break;
        double step[MAX_DIM] = {0};
        memset(qc, 0, (size_t)d * d * sizeof *qc);
        for (int k = 0; k < d; k++) {
            double lam = ev[k] > prec0 ? ev[k] : prec0;
            const double *uk = u + (size_t)k * d; /* column k (column-major) */
            double ug = 0;
            for (int j = 0; j < d; j++)
                ug += uk[j] * grad[j];
            for (int a = 0; a < d; a++) {
                step[a] += uk[a] * ug / lam;
                for (int b = 0; b < d; b++)
                    qc[a * d + b] += uk[a] * uk[b] / lam;
            }
        }
        if (it == 11)
            break; /* the curvature at the final point is the proposal's */
        double sn = 0;
        for (int a = 0; a < d; a++)
            sn += step[a] * step[a];
        double t = sn > smax * smax ? smax / sqrt(sn) : 1.0, ft = -INFINITY;
        for (int half = 0; half < 12; half++, t *= 0.5) {
            double pq = 0, pc = 0;
            for (int a = 0; a < d; a++) {
                zt[a] = zc[a] + t * step[a];
                pq += (zt[a] - xi[a]) * (zt[a] - xi[a]) * prec[a];
                pc += (zc[a] - xi[a]) * (zc[a] - xi[a]) * prec[a];
            }
            ft = entries_loglik(m, X, d, e, ne, zt) - 0.5 * pq;
            if (ft >= fc - 0.5 * pc)
                break;
        }
        double pc = 0, moved = 0;
        for (int a = 0; a < d; a++)
            pc += (zc[a] - xi[a]) * (zc[a] - xi[a]) * prec[a];
        if (!(ft >= fc - 0.5 * pc))
            break; /* no improvement: keep zc and its curvature */
        for (int a = 0; a < d; a++) {
            moved += (zt[a] - zc[a]) * (zt[a] - zc[a]);
            zc[a] = zt[a];
        }
        fc = entries_loglik(m, X, d, e, ne, zc);
        if (moved < 1e-6 * smax * smax)
            break; /* moved less than 1e-3 prior sd */
    }
    /* Widened a little: in d dimensions a proposal r times the target's
     * variance keeps an ESS fraction of about (sqrt(2r-1)/r)^d, so r stays
     * near 1 (r = 1.2: 0.98^d). */
    memcpy(qmu, zc, (size_t)d * sizeof *qmu);
    for (int a = 0; a < d * d; a++)
        qc[a] *= PROPOSAL_WIDEN;
    int round;
    double ess = 0;
    for (round = 0; round < st->max_rounds; round++) {
        if (cholesky(qc, d, l) < 0)
            break;
        normal_draws(&r, M, d, st->balanced, eps);
        for (int q = 0; q < M; q++) {
            double *zq = z + (size_t)q * d, *eq = eps + (size_t)q * d;
            double e2 = 0;
            for (int k = 0; k < d; k++)
                e2 += eq[k] * eq[k];
            for (int k = 0; k < d; k++) {
                double v = qmu[k];
                for (int j = 0; j <= k; j++)
                    v += l[k * d + j] * eq[j];
                zq[k] = v;
            }
            /* ln prior + ln likelihood - ln proposal; the normalising
             * constants are shared by the whole round and cancel. */
            double pq = 0;
            for (int k = 0; k < d; k++)
                pq += (zq[k] - xi[k]) * (zq[k] - xi[k]) * prec[k];
            lw[q] = entries_loglik(m, X, d, e, ne, zq) - 0.5 * pq + 0.5 * e2;
        }
        double mx = -INFINITY;
        for (int q = 0; q < M; q++)
            if (lw[q] > mx)
                mx = lw[q];
        double sw = 0, sw2 = 0;
        for (int q = 0; q < M; q++) {
            lw[q] = exp(lw[q] - mx);
            sw += lw[q];
        }
        for (int q = 0; q < M; q++) {
            lw[q] /= sw;
            sw2 += lw[q] * lw[q];
        }
        ess = 1.0 / sw2;
        memset(mu, 0, (size_t)d * sizeof *mu);
        for (int q = 0; q < M; q++)
            for (int k = 0; k < d; k++)
                mu[k] += lw[q] * z[(size_t)q * d + k];
        memset(c, 0, (size_t)d * d * sizeof *c);
        for (int q = 0; q < M; q++) {
            const double *zq = z + (size_t)q * d;
            for (int a = 0; a < d; a++)
                for (int b = 0; b <= a; b++)
                    c[a * d + b] += lw[q] * (zq[a] - mu[a]) * (zq[b] - mu[b]);
        }
        for (int a = 0; a < d; a++)
            for (int b = 0; b < a; b++)
                c[b * d + a] = c[a * d + b];
        if (ess >= 0.25 * M || round == st->max_rounds - 1)
            break;
        /* Next proposal: the moment-matched Gaussian, widened, never more
         * than 4x narrower (in sd) than this round's. */
        double tr = 0;
        for (int k = 0; k < d; k++)
            tr += qc[k * d + k];
        double floorv = tr / d / 16.0;
        for (int a = 0; a < d * d; a++)
            qc[a] = PROPOSAL_WIDEN * c[a];
        for (int k = 0; k < d; k++)
            qc[k * d + k] += floorv;
        memcpy(qmu, mu, (size_t)d * sizeof *qmu);
    }
    *ess_out = ess;
    return round + 1;
}

/* Results per stimulus of the parallel posterior step. */
typedef struct {
    double sd, ess;
    int rounds;
    int status; /* 0 ok, -1 covariance not positive, -2 out of memory, 1 not done */
} PerStim;

typedef struct {
    const RespModel *m;
    const double *X;
    int d, n;
    const Entry *ent;
    const int *start;
    const double *sig;
    const IgSettings *st;
    double *mus, *chol; /* n*d, n*d*d outputs */
    PerStim *per;
    int next;           /* next stimulus to take, under mu */
    pthread_mutex_t mu;
} PostJob;

static void *post_worker(void *arg)
{
    PostJob *J = arg;
    int d = J->d, M = J->st->proposals;
    double *z = malloc((size_t)M * d * sizeof *z), *eps = malloc((size_t)M * d * sizeof *eps),
           *lw = malloc((size_t)M * sizeof *lw), *c = malloc((size_t)d * d * sizeof *c);
    EigWork *ew = eig_work_new(d);
    for (;;) {
        pthread_mutex_lock(&J->mu);
        int i = J->next < J->n ? J->next++ : -1;
        pthread_mutex_unlock(&J->mu);
        if (i < 0)
            break;
        PerStim *ps = &J->per[i];
        if (!z || !eps || !lw || !c || !ew) {
            ps->status = -2;
            continue;
        }
        ps->rounds = object_posterior(J->m, J->X, d, i, J->ent + J->start[i],
                                      J->start[i + 1] - J->start[i], J->sig, J->st, ew, z, eps, lw,
                                      J->mus + (size_t)i * d, c, &ps->ess);
        double tr = 0;
        for (int k = 0; k < d; k++)
            tr += c[k * d + k];
        ps->sd = sqrt(tr / d);
        ps->status = cholesky(c, d, J->chol + (size_t)i * d * d) < 0 ? -1 : 0;
    }
    free(z);
    free(eps);
    free(lw);
    free(c);
    eig_work_free(ew);
    return NULL;
}

int ig_posterior_build(const RespModel *m, const double *X, int n, int d,
                       const Triplet *t, size_t nt, const IgSettings *s,
                       IgPosterior **out, IgPosteriorInfo *info, char **errmsg)
{
    int rc = -1;
    IgSettings st;
    IgPosterior *p = NULL;
    Entry *ent = NULL;
    int *start = NULL, *fillp = NULL;
    PerStim *per = NULL;
    double *samples = NULL, *mus = NULL, *chol = NULL, *eps = NULL;
    *out = NULL;
    if (s)
        st = *s;
    else
        ig_default_settings(&st);
    if (st.proposals < 8 || st.max_rounds < 1 || !(st.prior_scale > 0)) {
        put_err(errmsg, "info gain: need proposals >= 8, max_rounds >= 1, prior_scale > 0");
        goto cleanup;
    }
    if (st.samples == 0) {
        /* As many samples as the scoring budget allows for all C(n,3)
         * triplets, in [IG_SAMPLES_MIN, IG_SAMPLES_MAX], even. */
        double nc = (double)n * (n - 1) * (n - 2) / 6;
        double sv = n >= 3 ? IG_SCORE_BUDGET / nc : IG_SAMPLES_MAX;
        int S = sv >= IG_SAMPLES_MAX ? IG_SAMPLES_MAX : sv <= IG_SAMPLES_MIN ? IG_SAMPLES_MIN : (int)sv;
        st.samples = S & ~1;
    }
    p = posterior_new(m, st.samples, n, d, errmsg);
    if (!p)
        goto cleanup;

    /* Prior widths from the spread of X along each coordinate (for an
     * embedding from embedding_from_gram, along each principal component). */
    double cen[MAX_DIM] = {0}, sig[MAX_DIM], r2 = 0, smax = 0;
    for (int i = 0; i < n; i++)
        for (int k = 0; k < d; k++)
            cen[k] += X[(size_t)i * d + k] / n;
    for (int k = 0; k < d; k++) {
        double v = 0;
        for (int i = 0; i < n; i++)
            v += (X[(size_t)i * d + k] - cen[k]) * (X[(size_t)i * d + k] - cen[k]) / n;
        sig[k] = st.prior_scale * sqrt(v);
        smax = fmax(smax, sig[k]);
        r2 += v;
    }
    double sigma = st.prior_scale * sqrt(r2 / d);
    if (!(smax > 0) || !isfinite(smax)) {
        put_err(errmsg, "info gain: the embedding has no spread");
        goto cleanup;
    }
    for (int k = 0; k < d; k++)
        sig[k] = fmax(sig[k], 1e-3 * smax);

    /* Each response as seen from each of its stimuli (CSR by stimulus). */
    start = calloc((size_t)n + 1, sizeof *start);
    fillp = calloc((size_t)n, sizeof *fillp);
    if (!start || !fillp)
        goto oom;
    for (size_t q = 0; q < nt; q++) {
        const Triplet *tq = &t[q];
        if (tq->i < 0 || tq->i >= n || tq->j < 0 || tq->j >= n || tq->k < 0 || tq->k >= n) {
            put_err(errmsg, "info gain: response %zu has a stimulus index outside [0, %d)", q, n);
            goto cleanup;
        }
        if (tq->i == tq->j || tq->i == tq->k || tq->j == tq->k || !(tq->w > 0))
            continue;
        start[tq->i + 1]++;
        start[tq->j + 1]++;
        start[tq->k + 1]++;
    }
    for (int i = 0; i < n; i++)
        start[i + 1] += start[i];
    ent = malloc(((size_t)start[n] + 1) * sizeof *ent);
    if (!ent)
        goto oom;
    for (size_t q = 0; q < nt; q++) {
        const Triplet *tq = &t[q];
        if (tq->i == tq->j || tq->i == tq->k || tq->j == tq->k || !(tq->w > 0))
            continue;
        const double *xi = X + (size_t)tq->i * d, *xj = X + (size_t)tq->j * d,
                     *xk = X + (size_t)tq->k * d;
        Entry a, b, c;
        if (tq->kind == TRIPLET_ODD) {
            /* pair (i,j) chosen, k odd: slots D_ij, D_ik, D_jk */
            a = (Entry){{tq->j, tq->k, -1}, 3, {0, 0, sq(xj, xk, d)}, tq->w};
            b = (Entry){{tq->i, -1, tq->k}, 3, {0, sq(xi, xk, d), 0}, tq->w};
            c = (Entry){{-1, tq->i, tq->j}, 3, {sq(xi, xj, d), 0, 0}, tq->w};
        } else {
            /* head i nearer j than k: slots D_ij, D_ik */
            a = (Entry){{tq->j, tq->k, -1}, 2, {0, 0, 0}, tq->w};
            b = (Entry){{tq->i, -1, -1}, 2, {0, sq(xi, xk, d), 0}, tq->w};
            c = (Entry){{-1, tq->i, -1}, 2, {sq(xi, xj, d), 0, 0}, tq->w};
        }
        ent[start[tq->i] + fillp[tq->i]++] = a;
        ent[start[tq->j] + fillp[tq->j]++] = b;
        ent[start[tq->k] + fillp[tq->k]++] = c;
    }

    int S = st.samples;
    mus = malloc((size_t)n * d * sizeof *mus);
    chol = malloc((size_t)n * d * d * sizeof *chol);
    samples = malloc((size_t)S * n * d * sizeof *samples);
    per = calloc((size_t)n, sizeof *per);
    if (!mus || !chol || !samples || !per)
        goto oom;
    /* The stimuli's posteriors are independent: spread them over threads;
     * each stimulus has its own seed, so the result does not depend on it. */
    PostJob job = {m, X, d, n, ent, start, sig, &st, mus, chol, per, 0, PTHREAD_MUTEX_INITIALIZER};
    int nth = st.threads > 1 ? (st.threads < n ? st.threads : n) : 1;
    pthread_t th[16];
    if (nth > 16)
        nth = 16;
    int started = 0;
    for (int k = 1; k < nth; k++)
        if (pthread_create(&th[k], NULL, post_worker, &job) == 0)
            started = k;
        else
            break;
    post_worker(&job);
    for (int k = 1; k <= started; k++)
        pthread_join(th[k], NULL);
    pthread_mutex_destroy(&job.mu);
    double sum_sd = 0, sum_ess = 0, min_ess = INFINITY, sum_rounds = 0;
    for (int i = 0; i < n; i++) {
        if (per[i].status < 0) {
            put_err(errmsg, per[i].status == -2 ? "info gain: out of memory"
                                                : "info gain: posterior covariance of stimulus %d is not positive", i);
            goto cleanup;
        }
        sum_sd += per[i].sd;
        sum_ess += per[i].ess;
        if (per[i].ess < min_ess)
            min_ess = per[i].ess;
        sum_rounds += per[i].rounds;
    }
    /* S joint samples, each stimulus independently from its Gaussian. */
    /* Per stimulus, S draws (balanced as the proposals), then the samples. */
    Xrng r;
    xrng_seed(&r, st.seed ^ 0x5851F42D4C957F2DULL);
    eps = malloc((size_t)S * d * sizeof *eps);
    if (!eps)
        goto oom;
    for (int i = 0; i < n; i++) {
        normal_draws(&r, S, d, st.balanced, eps);
        for (int sidx = 0; sidx < S; sidx++) {
            const double *e = eps + (size_t)sidx * d;
            const double *l = chol + (size_t)i * d * d;
            double *x = samples + ((size_t)sidx * n + i) * d;
            for (int k = 0; k < d; k++) {
                double v = mus[(size_t)i * d + k];
                for (int j = 0; j <= k; j++)
                    v += l[k * d + j] * e[j];
                x[k] = v;
            }
        }
    }
    if (fill_tables(p, samples) < 0)
        goto oom;
    p->mean = mus;
    mus = NULL;
    if (info) {
        info->sigma_prior = sigma;
        info->mean_sd = sum_sd / n;
        info->mean_ess = sum_ess / n;
        info->min_ess = min_ess;
        info->mean_rounds = sum_rounds / n;
    }
    *out = p;
    p = NULL;
    rc = 0;
    goto cleanup;
oom:
    put_err(errmsg, "info gain: out of memory");
cleanup:
    ig_posterior_free(p);
    free(ent);
    free(start);
    free(fillp);
    free(samples);
    free(eps);
    free(per);
    free(mus);
    free(chol);
    return rc;
}

/* ---- expected predictive information gain ---- */

struct IgTargets {
    int n, S, nt;
    int *abc;       /* nt x 3, sorted */
    double *q;      /* per target [y][s]: p(y | X^(s)), y in pair order (ab, ac, bc) */
    double *marg;   /* per target, the 3 marginals mean_s q */
    int *start;     /* CSR by stimulus: the targets containing it */
    int *list;
};

/* p(y | X^(s)) of triplet a < b < c for every sample, into pr[3][S]. */
static void triplet_probs(const IgPosterior *p, int a, int b, int c, double *pr)
{
    int n = p->n, S = p->S;
    const double *r[3] = {p->tab + pair_index(n, a, b) * (size_t)S,
                          p->tab + pair_index(n, a, c) * (size_t)S,
                          p->tab + pair_index(n, b, c) * (size_t)S};
    const double *l[3] = {p->ltab + pair_index(n, a, b) * (size_t)S,
                          p->ltab + pair_index(n, a, c) * (size_t)S,
                          p->ltab + pair_index(n, b, c) * (size_t)S};
    for (int s = 0; s < S; s++) {
        double e0 = r[0][s], e1 = r[1][s], e2 = r[2][s], z = e0 + e1 + e2;
        if (!(z > 1e-280)) { /* underflow: shift by the largest log-weight */
            double hi = fmax(l[0][s], fmax(l[1][s], l[2][s]));
            e0 = exp(l[0][s] - hi);
            e1 = exp(l[1][s] - hi);
            e2 = exp(l[2][s] - hi);
            z = e0 + e1 + e2;
        }
        pr[s] = e0 / z;
        pr[S + s] = e1 / z;
        pr[2 * S + s] = e2 / z;
    }
}

/* The three answers' means over the samples of pr[3][S] (triplet_probs). */
static void row_means(const double *pr, int S, double m[3])
{
    for (int y = 0; y < 3; y++) {
        double v = 0;
        for (int s = 0; s < S; s++)
            v += pr[y * S + s];
        m[y] = v / S;
    }
}

static void sort3i(int *t)
{
    int x;
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
    if (t[1] > t[2]) { x = t[1]; t[1] = t[2]; t[2] = x; }
    if (t[0] > t[1]) { x = t[0]; t[0] = t[1]; t[1] = x; }
}

void ig_targets_free(IgTargets *T)
{
    if (!T)
        return;
    free(T->abc);
    free(T->q);
    free(T->marg);
    free(T->start);
    free(T->list);
    free(T);
}

int ig_targets_new(const IgPosterior *p, const int *abc, int nt, IgTargets **out, char **errmsg)
{
    int n = p->n, S = p->S;
    *out = NULL;
    IgTargets *T = calloc(1, sizeof *T);
    if (!T || nt < 0)
        goto oom;
    T->n = n;
    T->S = S;
    T->nt = nt;
    T->abc = malloc(((size_t)nt * 3 + 1) * sizeof *T->abc);
    T->q = malloc(((size_t)nt * 3 * S + 1) * sizeof *T->q);
    T->marg = malloc(((size_t)nt * 3 + 1) * sizeof *T->marg);
    T->start = calloc((size_t)n + 1, sizeof *T->start);
    T->list = malloc(((size_t)nt * 3 + 1) * sizeof *T->list);
    if (!T->abc || !T->q || !T->marg || !T->start || !T->list)
        goto oom;
    for (int t = 0; t < nt; t++) {
        int *x = T->abc + 3 * (size_t)t;
        memcpy(x, abc + 3 * (size_t)t, 3 * sizeof *x);
        sort3i(x);
        if (x[0] < 0 || x[2] >= n || x[0] == x[1] || x[1] == x[2]) {
            put_err(errmsg, "info gain: target %d is not 3 distinct stimuli of [0, %d)", t, n);
            ig_targets_free(T);
            return -1;
        }
        double *q = T->q + (size_t)t * 3 * S;
        triplet_probs(p, x[0], x[1], x[2], q);
        row_means(q, S, T->marg + 3 * (size_t)t);
        for (int k = 0; k < 3; k++)
            T->start[x[k] + 1]++;
    }
    for (int i = 0; i < n; i++)
        T->start[i + 1] += T->start[i];
    int *fill = calloc((size_t)n, sizeof *fill);
    if (!fill)
        goto oom;
    for (int t = 0; t < nt; t++)
        for (int k = 0; k < 3; k++) {
            int i = T->abc[3 * t + k];
            T->list[T->start[i] + fill[i]++] = t;
        }
    free(fill);
    *out = T;
    return 0;
oom:
    ig_targets_free(T);
    put_err(errmsg, "info gain: out of memory");
    return -1;
}

double ig_epig(const IgPosterior *p, const IgTargets *T, int a, int b, int c)
{
    int n = p->n, S = p->S;
    if (!T || T->n != n || T->S != S || a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n ||
        a == b || a == c || b == c)
        return -1;
    if (T->nt == 0)
        return 0;
    int x[3] = {a, b, c};
    sort3i(x);
    double pr[3 * 4096], *pc = S <= 4096 ? pr : malloc((size_t)3 * S * sizeof *pc);
    if (!pc)
        return -1;
    triplet_probs(p, x[0], x[1], x[2], pc);
    double m[3];
    row_means(pc, S, m);
    double sum = 0;
    for (int k = 0; k < 3; k++) {
        int i = x[k];
        for (int e = T->start[i]; e < T->start[i + 1]; e++) {
            int t = T->list[e];
            const int *tt = T->abc + 3 * (size_t)t;
            /* a target sharing two stimuli is counted once, at the first */
            int dup = 0;
            for (int j = 0; j < k; j++)
                dup |= tt[0] == x[j] || tt[1] == x[j] || tt[2] == x[j];
            if (dup)
                continue;
            /* The joint predictive of the two answers, mean_s p(y|s) q(y*|s):
             * independent across stimuli, so only shared ones make it differ
             * from the product of marginals. */
            const double *q = T->q + (size_t)t * 3 * S, *mq = T->marg + 3 * (size_t)t;
            /* Four sums; the rest follow from each sample's rows summing to 1. */
            double j00 = 0, j01 = 0, j10 = 0, j11 = 0;
            for (int s = 0; s < S; s++) {
                j00 += pc[s] * q[s];
                j01 += pc[s] * q[S + s];
                j10 += pc[S + s] * q[s];
                j11 += pc[S + s] * q[S + s];
            }
            double J[3][3];
            J[0][0] = j00 / S;
            J[0][1] = j01 / S;
            J[1][0] = j10 / S;
            J[1][1] = j11 / S;
            J[0][2] = m[0] - J[0][0] - J[0][1];
            J[1][2] = m[1] - J[1][0] - J[1][1];
            for (int z = 0; z < 3; z++)
                J[2][z] = mq[z] - J[0][z] - J[1][z];
            double mi = 0;
            for (int y = 0; y < 3; y++)
                for (int z = 0; z < 3; z++)
                    if (J[y][z] > 0 && m[y] > 0 && mq[z] > 0)
                        mi += J[y][z] * log(J[y][z] / (m[y] * mq[z]));
            sum += mi > 0 ? mi : 0;
        }
    }
    if (pc != pr)
        free(pc);
    return sum / T->nt / LN2;
}

typedef struct {
    const IgPosterior *p;
    const IgTargets *T;
    const int *abc;
    double *out;
    size_t lo, hi;
} EpigJob;

static void *epig_worker(void *arg)
{
    EpigJob *J = arg;
    for (size_t q = J->lo; q < J->hi; q++)
        J->out[q] = ig_epig(J->p, J->T, J->abc[3 * q], J->abc[3 * q + 1], J->abc[3 * q + 2]);
    return NULL;
}

void ig_epig_score(const IgPosterior *p, const IgTargets *T, const int *abc, size_t nc,
                   int threads, double *out)
{
    enum { MAX_THREADS = 16 };
    int nth = threads < 1 ? 1 : threads > MAX_THREADS ? MAX_THREADS : threads;
    if ((size_t)nth > nc / 256 + 1)
        nth = (int)(nc / 256 + 1); /* not worth a thread for a few candidates */
    EpigJob job[MAX_THREADS];
    pthread_t th[MAX_THREADS];
    int started[MAX_THREADS] = {0};
    for (int k = 0; k < nth; k++)
        job[k] = (EpigJob){p, T, abc, out, nc * (size_t)k / nth, nc * (size_t)(k + 1) / nth};
    for (int k = 1; k < nth; k++)
        started[k] = pthread_create(&th[k], NULL, epig_worker, &job[k]) == 0;
    epig_worker(&job[0]);
    for (int k = 1; k < nth; k++)
        if (started[k])
            pthread_join(th[k], NULL);
        else
            epig_worker(&job[k]); /* no thread: do its share here */
}

/* ---- scoring ---- */

static double entropy3(double p0, double p1, double p2)
{
    double h = 0;
    if (p0 > 0)
        h -= p0 * log(p0);
    if (p1 > 0)
        h -= p1 * log(p1);
    if (p2 > 0)
        h -= p2 * log(p2);
    return h;
}

double ig_from_probs(const double *probs, int S)
{
    if (S < 1)
        return 0;
    double m0 = 0, m1 = 0, m2 = 0, eh = 0;
    for (int s = 0; s < S; s++) {
        const double *p = probs + 3 * (size_t)s;
        m0 += p[0];
        m1 += p[1];
        m2 += p[2];
        eh += entropy3(p[0], p[1], p[2]);
    }
    double ig = (entropy3(m0 / S, m1 / S, m2 / S) - eh / S) / LN2;
    return ig > 0 ? ig : 0;
}

double ig_triplet(const IgPosterior *p, int a, int b, int c)
{
    int n = p->n, S = p->S;
    if (a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n || a == b || a == c || b == c)
        return -1;
    /* Sort so that the rows are the pairs (a,b), (a,c), (b,c) with a<b<c. */
    int x[3] = {a, b, c};
    sort3i(x);
    a = x[0];
    b = x[1];
    c = x[2];
    size_t S_ = (size_t)S;
    const double *r0 = p->tab + pair_index(n, a, b) * S_;
    const double *r1 = p->tab + pair_index(n, a, c) * S_;
    const double *r2 = p->tab + pair_index(n, b, c) * S_;
    const double *l0 = p->ltab + pair_index(n, a, b) * S_;
    const double *l1 = p->ltab + pair_index(n, a, c) * S_;
    const double *l2 = p->ltab + pair_index(n, b, c) * S_;
    double m0 = 0, m1 = 0, m2 = 0, eh = 0;
    for (int s = 0; s < S; s++) {
        double e0 = r0[s], e1 = r1[s], e2 = r2[s];
        double z = e0 + e1 + e2;
        double lz;
        if (z > 1e-280) {
            lz = log(z);
        } else {
            /* All three weights underflowed (softmax, D/τ > ~640): redo
             * the sample shifted by the largest log-weight. */
            double hi = fmax(l0[s], fmax(l1[s], l2[s]));
            e0 = exp(l0[s] - hi);
            e1 = exp(l1[s] - hi);
            e2 = exp(l2[s] - hi);
            z = e0 + e1 + e2; /* the shifted sum; ln of the true one is lz */
            lz = log(z) + hi;
            double iz = 1.0 / z;
            double p0 = e0 * iz, p1 = e1 * iz, p2 = e2 * iz;
            m0 += p0;
            m1 += p1;
            m2 += p2;
            eh += lz - (p0 * l0[s] + p1 * l1[s] + p2 * l2[s]);
            continue;
        }
        double iz = 1.0 / z;
        double p0 = e0 * iz, p1 = e1 * iz, p2 = e2 * iz;
        m0 += p0;
        m1 += p1;
        m2 += p2;
        /* H = -Σ p_k ln p_k with ln p_k = l_k - ln z */
        eh += lz - (p0 * l0[s] + p1 * l1[s] + p2 * l2[s]);
    }
    double ig = (entropy3(m0 / S, m1 / S, m2 / S) - eh / S) / LN2;
    return ig > 0 ? ig : 0;
}

void ig_score(const IgPosterior *p, const int *abc, size_t nc, double *ig)
{
    for (size_t q = 0; q < nc; q++)
        ig[q] = ig_triplet(p, abc[3 * q], abc[3 * q + 1], abc[3 * q + 2]);
}
