/* adaptive.c: one adaptive-sampling step: GNMDS refit, embedding, noise fit,
 * information gain of the candidates, batch choice (see adaptive.h). */
#include "adaptive.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "embedding.h"
#include "xrng.h"
#include "xstr.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void adaptive_default_settings(AdaptiveSettings *s)
{
    s->lambda = 26;
    s->lambda_responses = 0;
    s->lambda_power = 0.5;
    s->dimensions = 0;
    s->variance_target = 0.99;
    s->ig_variance_target = 1.0;
    s->model = RESP_SOFTMAX;
    s->refine_iterations = MAP_REFINE_ITERATIONS;
    s->rescore_asked = 0;
    s->random_share = 0;
    s->sample_power = 1;
    s->epig_targets = 0;
    s->fit_only = 0;
    s->min_agreement = 0;
    s->exclude = NULL;
    s->nexclude = 0;
    s->gnmds = gnmds_default_settings();
    /* A refit between batches only has to be good enough to choose the next
     * batch, and it holds up the next batch: a looser gap and a
     * time limit (the solver then returns its best iterate, warm-started
     * from the last fit).  The final embedding is fitted at the solver's
     * defaults (server/batch/selector_adaptive.c). */
    s->gnmds.tol = ADAPTIVE_STEP_TOL;
    s->gnmds.max_cpu_seconds = ADAPTIVE_STEP_MAX_CPU_SECONDS;
    ig_default_settings(&s->ig);
    select_default_settings(&s->select);
}

double adaptive_lambda(const AdaptiveSettings *s, const Triplet *resp, size_t nresp)
{
    if (!(s->lambda_responses > 0) || s->lambda_power == 0)
        return s->lambda;
    double w = 0;
    for (size_t q = 0; q < nresp; q++)
        w += resp[q].w > 0 ? resp[q].w : 0;
    return s->lambda * pow(w / s->lambda_responses, s->lambda_power);
}

void adaptive_result_clear(AdaptiveResult *r)
{
    if (!r)
        return;
    free(r->K);
    free(r->X);
    free(r->evals);
    free(r->variance);
    free(r->abc);
    free(r->ig);
    memset(r, 0, sizeof *r);
}

#define AGREEMENT_PROBES 2000

/* AdaptiveResult.agreement for X (n x d) at model m. */
static double model_agreement(const RespModel *m, const double *X, int n, int d)
{
    Xrng r;
    xrng_seed(&r, 0xa9ee3e47ULL);
    double sum = 0;
    for (int q = 0; q < AGREEMENT_PROBES; q++) {
        int a = (int)xrng_below(&r, (uint64_t)n), b, c;
        do
            b = (int)xrng_below(&r, (uint64_t)n);
        while (b == a);
        do
            c = (int)xrng_below(&r, (uint64_t)n);
        while (c == a || c == b);
        double dd[3] = {0, 0, 0}, p[3];
        for (int k = 0; k < d; k++) {
            double xa = X[a * d + k], xb = X[b * d + k], xc = X[c * d + k];
            dd[0] += (xa - xb) * (xa - xb);
            dd[1] += (xa - xc) * (xa - xc);
            dd[2] += (xb - xc) * (xb - xc);
        }
        resp_probs3(m, dd[0], dd[1], dd[2], p);
        int best = dd[0] <= dd[1] && dd[0] <= dd[2] ? 0 : dd[1] <= dd[2] ? 1 : 2;
        sum += p[best];
    }
    return sum / AGREEMENT_PROBES;
}

static int rec_cmp(const void *pa, const void *pb)
{
    const Triplet *a = pa, *b = pb;
    if (a->kind != b->kind)
        return (int)a->kind - (int)b->kind;
    if (a->i != b->i)
        return a->i - b->i;
    if (a->j != b->j)
        return a->j - b->j;
    return a->k - b->k;
}

/* Copies resp, normalises ODD pairs to i < j, merges identical records. */
static Triplet *aggregate(const Triplet *resp, size_t nresp, size_t *nout)
{
    Triplet *t = malloc((nresp ? nresp : 1) * sizeof *t);
    if (!t)
        return NULL;
    size_t m = 0;
    for (size_t q = 0; q < nresp; q++) {
        if (!(resp[q].w > 0))
            continue;
        t[m] = resp[q];
        if (t[m].kind == TRIPLET_ODD && t[m].i > t[m].j) {
            int x = t[m].i;
            t[m].i = t[m].j;
            t[m].j = x;
        }
        m++;
    }
    qsort(t, m, sizeof *t, rec_cmp);
    size_t k = 0;
    for (size_t q = 0; q < m; q++) {
        if (k > 0 && rec_cmp(&t[k - 1], &t[q]) == 0)
            t[k - 1].w += t[q].w;
        else
            t[k++] = t[q];
    }
    *nout = k;
    return t;
}

/* The first k of X's d columns (n x d, row-major) into Y (n x k). */
static void leading_components(const double *X, int n, int d, int k, double *Y)
{
    for (int i = 0; i < n; i++)
        memcpy(Y + (size_t)i * k, X + (size_t)i * d, (size_t)k * sizeof *Y);
}

int adaptive_step(int n, const Triplet *resp, size_t nresp, const int *asked, size_t nasked,
                  int batch_size, const double *warm_K, const AdaptiveSettings *s, uint64_t seed,
                  AdaptiveResult *out, char **errmsg)
{
    int rc = -1;
    AdaptiveSettings st;
    GnmdsSolver *solver = NULL;
    IgPosterior *post = NULL;
    Triplet *rec = NULL;
    int *cand = NULL, *skip_buf = NULL;
    double *cig = NULL, *Xig = NULL, *skey = NULL, *epig = NULL;
    int *tgt = NULL;
    size_t *chosen = NULL, *left = NULL;
    double t0 = now_s(), t;
    memset(out, 0, sizeof *out);
    if (s)
        st = *s;
    else
        adaptive_default_settings(&st);
    if (n < 3 || batch_size < 1) {
        set_err(errmsg, "adaptive step: need n >= 3 and batch_size >= 1");
        return -1;
    }
    size_t nrec = 0;
    rec = aggregate(resp, nresp, &nrec);
    if (!rec) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    if (nrec == 0) {
        set_err(errmsg, "adaptive step: no responses to fit");
        goto cleanup;
    }
    out->n = n;
    out->n_records = nrec;
    st.lambda = adaptive_lambda(&st, rec, nrec);
    out->lambda = st.lambda;

    /* 1. GNMDS refit, warm start. */
    t = now_s();
    st.gnmds.lambda = st.lambda;
    solver = gnmds_init(n, rec, nrec, &st.gnmds, errmsg);
    if (!solver)
        goto cleanup;
    out->K = malloc((size_t)n * n * sizeof *out->K);
    if (!out->K) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    if (gnmds_solve(solver, warm_K, out->K, &out->fit, errmsg) < 0)
        goto cleanup;
    if (out->fit.status == GNMDS_TIME_LIMIT && !(out->fit.trace > 0)) {
        /* A cold start can hit the CPU budget before
         * leaving K = 0; that K chooses nothing, so this one fit goes on
         * without the limit. */
        st.gnmds.max_cpu_seconds = 0;
        if (gnmds_update_settings(solver, &st.gnmds, errmsg) < 0 ||
            gnmds_solve(solver, warm_K, out->K, &out->fit, errmsg) < 0)
            goto cleanup;
    }
    out->t_fit = now_s() - t;

    /* 2. Embedding (Eq. 9), analysis/embedding.h. */
    Embedding emb;
    if (embedding_from_gram(n, out->K, st.dimensions, st.variance_target, &emb, errmsg) < 0)
        goto cleanup;
    out->d = emb.d;
    out->X = emb.X;
    out->evals = emb.eigenvalues;
    out->variance = emb.explained;
    if (!(out->evals[0] > 0)) {
        set_err(errmsg, "adaptive step: the fitted K is zero (is lambda = %g too large?)", st.lambda);
        goto cleanup;
    }
    /* The components the response model sees. */
    out->d_ig = out->d;
    if (st.ig_variance_target < 1.0) {
        double pos = 0, acc = 0;
        for (int k = 0; k < n; k++)
            pos += out->evals[k] > 0 ? out->evals[k] : 0;
        for (int k = 0; k < out->d; k++) {
            acc += out->evals[k] > 0 ? out->evals[k] : 0;
            if (acc >= st.ig_variance_target * pos) {
                out->d_ig = k + 1;
                break;
            }
        }
    }
    if (out->d_ig > IG_MAX_DIM)
        out->d_ig = IG_MAX_DIM; /* the leading components */
    Xig = malloc((size_t)n * out->d_ig * sizeof *Xig);
    if (!Xig) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    leading_components(out->X, n, out->d, out->d_ig, Xig);

    /* 3. Noise parameter by maximum likelihood, and X refined at it.  θ stays
     * the one fitted at the solver's K, which the screening's predictions
     * read with it (store_anchor.c); X is the most probable embedding at θ. */
    t = now_s();
    if (resp_fit(st.model, Xig, n, out->d_ig, rec, nrec, &out->noise, errmsg) < 0)
        goto cleanup;
    out->t_noise = now_s() - t;
    if (st.refine_iterations > 0) {
        t = now_s();
        RespModel at = {st.model, out->noise.theta};
        /* Within the refit's own CPU budget (none for a final fit).  A
         * refinement that fails (out of memory) leaves the solver's X. */
        char *rerr = NULL;
        if (map_refine(&at, out->X, n, out->d, rec, nrec, st.refine_iterations, st.gnmds.max_cpu_seconds,
                       &out->refine, &rerr) == 0) {
            leading_components(out->X, n, out->d, out->d_ig, Xig);
            out->noise.mean_loglik = out->refine.mean_loglik;
            out->noise.loglik = out->refine.mean_loglik * out->noise.weight;
        } else {
            memset(&out->refine, 0, sizeof out->refine);
        }
        free(rerr);
        out->t_refine = now_s() - t;
    }
    RespModel fitted = {st.model, out->noise.theta};
    out->agreement = model_agreement(&fitted, Xig, n, out->d_ig);
    if (st.fit_only) {
        out->t_total = now_s() - t0;
        rc = 0;
        goto cleanup;
    }

    /* 4. Posterior and the IG of every candidate. */
    t = now_s();
    RespModel m = {st.model, out->noise.theta};
    st.ig.seed = st.ig.seed * 31 + seed;
    if (ig_posterior_build(&m, Xig, n, out->d_ig, rec, nrec, &st.ig, &post, &out->posterior,
                           errmsg) < 0)
        goto cleanup;
    out->t_posterior = now_s() - t;
    t = now_s();
    size_t nc = 0;
    /* With rescore_asked the asked triplets stay candidates: the posterior
     * already holds their answers, so their IG is that of one more response. */
    size_t nskip = (st.rescore_asked ? 0 : nasked) + (st.exclude ? st.nexclude : 0);
    const int *skip = st.rescore_asked ? NULL : asked;
    if (st.exclude && st.nexclude) {
        skip_buf = malloc((nskip + 1) * 3 * sizeof *skip_buf);
        if (!skip_buf) {
            set_err(errmsg, "adaptive step: out of memory");
            goto cleanup;
        }
        size_t na = st.rescore_asked ? 0 : nasked;
        if (na)
            memcpy(skip_buf, asked, na * 3 * sizeof *skip_buf);
        memcpy(skip_buf + 3 * na, st.exclude, st.nexclude * 3 * sizeof *skip_buf);
        skip = skip_buf;
    }
    if (select_candidates(n, skip, nskip, &st.select, seed, &cand, &nc, errmsg) < 0)
        goto cleanup;
    out->n_candidates = nc;
    cig = malloc((nc ? nc : 1) * sizeof *cig);
    if (!cig) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    ig_score(post, cand, nc, cig);
    double sum = 0;
    for (size_t q = 0; q < nc; q++)
        sum += cig[q];
    out->mean_ig_candidates = nc ? sum / nc : 0;
    /* What ranks the candidates: their IG, or their EPIG about uniformly
     * random target triplets (the IG stays what is reported and stopped on). */
    const double *score = cig;
    if (st.epig_targets > 0) {
        tgt = malloc((size_t)st.epig_targets * 3 * sizeof *tgt);
        epig = malloc((nc ? nc : 1) * sizeof *epig);
        if (!tgt || !epig) {
            set_err(errmsg, "adaptive step: out of memory");
            goto cleanup;
        }
        Xrng r;
        xrng_seed(&r, seed * 0x9e3779b97f4a7c15ULL + 41);
        for (int q = 0; q < st.epig_targets; q++) {
            int *x = tgt + 3 * (size_t)q;
            do {
                x[0] = (int)xrng_below(&r, (uint64_t)n);
                x[1] = (int)xrng_below(&r, (uint64_t)n);
                x[2] = (int)xrng_below(&r, (uint64_t)n);
            } while (x[0] == x[1] || x[0] == x[2] || x[1] == x[2]);
        }
        IgTargets *T = NULL;
        if (ig_targets_new(post, tgt, st.epig_targets, &T, errmsg) < 0)
            goto cleanup;
        ig_epig_score(post, T, cand, nc, st.ig.threads, epig);
        ig_targets_free(T);
        score = epig;
    }
    out->t_score = now_s() - t;

    /* 5. The batch. */
    t = now_s();
    chosen = malloc((size_t)batch_size * sizeof *chosen);
    size_t k = 0;
    if (!chosen) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    /* A share of the batch at random among the candidates the IG rule left. */
    double share = st.random_share;
    if (st.min_agreement > 0 && out->agreement < st.min_agreement) {
        share = 1; /* too noisy a crowd for IG: a uniform batch */
        out->hedged = 1;
    }
    size_t nrand = share > 0 ? (size_t)llround(fmin(share, 1.0) * batch_size) : 0;
    const double *key = score;
    if (st.sample_power > 0) {
        /* Efraimidis-Spirakis: the top of w / E is a weighted draw without replacement. */
        skey = malloc((nc ? nc : 1) * sizeof *skey);
        if (!skey) {
            set_err(errmsg, "adaptive step: out of memory");
            goto cleanup;
        }
        Xrng r;
        xrng_seed(&r, seed * 0x9e3779b97f4a7c15ULL + 29);
        for (size_t q = 0; q < nc; q++)
            skey[q] = pow(fmax(score[q], 0), st.sample_power) / -log1p(-xrng_uniform(&r));
        key = skey;
    }
    if (select_batch(n, cand, key, nc, batch_size - (int)nrand, &st.select, chosen, &k, errmsg) < 0)
        goto cleanup;
    if (nrand > 0 && k < nc) {
        left = malloc(nc * sizeof *left);
        if (!left) {
            set_err(errmsg, "adaptive step: out of memory");
            goto cleanup;
        }
        for (size_t q = 0; q < nc; q++)
            left[q] = q;
        for (size_t q = 0; q < k; q++)
            left[chosen[q]] = SIZE_MAX;
        size_t m = 0;
        for (size_t q = 0; q < nc; q++)
            if (left[q] != SIZE_MAX)
                left[m++] = q;
        Xrng r;
        xrng_seed(&r, seed * 0x9e3779b97f4a7c15ULL + 17);
        for (size_t q = 0; q < nrand && q < m; q++) {
            size_t j = q + (size_t)xrng_below(&r, (uint64_t)(m - q));
            size_t x = left[q];
            left[q] = left[j];
            left[j] = x;
            chosen[k++] = left[q];
        }
    }
    out->abc = malloc((k ? k : 1) * 3 * sizeof *out->abc);
    out->ig = malloc((k ? k : 1) * sizeof *out->ig);
    if (!out->abc || !out->ig) {
        set_err(errmsg, "adaptive step: out of memory");
        goto cleanup;
    }
    double s_ig = 0, mx = 0, mn = k ? INFINITY : 0;
    for (size_t q = 0; q < k; q++) {
        memcpy(out->abc + 3 * q, cand + 3 * chosen[q], 3 * sizeof(int));
        out->ig[q] = cig[chosen[q]];
        s_ig += out->ig[q];
        mx = fmax(mx, out->ig[q]);
        mn = fmin(mn, out->ig[q]);
    }
    out->count = k;
    out->mean_ig = k ? s_ig / k : 0;
    out->max_ig = mx;
    out->min_ig = mn;
    out->t_select = now_s() - t;
    out->t_total = now_s() - t0;
    rc = 0;
cleanup:
    if (rc < 0)
        adaptive_result_clear(out);
    gnmds_finish(solver);
    ig_posterior_free(post);
    free(rec);
    free(cand);
    free(skip_buf);
    free(cig);
    free(Xig);
    free(chosen);
    free(left);
    free(skey);
    free(tgt);
    free(epig);
    return rc;
}
