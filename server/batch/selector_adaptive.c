/* selector_adaptive.c: the information-gain selector (see selector_adaptive.h). */
#include "selector_adaptive.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adaptive.h"
#include "cv.h"
#include "embedding.h"
#include "log.h"
#include "store.h"
#include "store_embedding.h"
#include "triplet_draw.h"
#include "util.h"

static int tri_cmp(const void *pa, const void *pb)
{
    const int *x = pa, *y = pb;
    for (int k = 0; k < 3; k++)
        if (x[k] != y[k])
            return (x[k] > y[k]) - (x[k] < y[k]);
    return 0;
}

typedef struct {
    const Config *cfg;
    SelectorPick pick;
    AdaptiveSettings st;
    int n;
    double *K; /* the last fit's K (warm start), or NULL */
    double *X_prev; /* the last refit's embedding (n x d_prev), or NULL */
    int d_prev;
} Adaptive;

#define PROBE_TRIPLETS 2000

static int closest_pair(const double *X, int d, int a, int b, int c)
{
    double dab = 0, dac = 0, dbc = 0;
    for (int k = 0; k < d; k++) {
        double xa = X[a * d + k], xb = X[b * d + k], xc = X[c * d + k];
        dab += (xa - xb) * (xa - xb);
        dac += (xa - xc) * (xa - xc);
        dbc += (xb - xc) * (xb - xc);
    }
    return dab < dac && dab < dbc ? 0 : (dac < dbc ? 1 : 2);
}

/* The fraction of PROBE_TRIPLETS fixed random triplets whose predicted
 * closest pair differs between the last kept refit and X (n x d): how much
 * the embedding still moves (converged = settled, not "the untried
 * triplets ran out").  -1 when there is no previous refit. */
static double prediction_change(const Adaptive *a, const double *X, int d)
{
    if (!a->X_prev)
        return -1;
    Xrng r;
    xrng_seed(&r, 0x5eed1e55ULL);
    int changed = 0;
    for (int q = 0; q < PROBE_TRIPLETS; q++) {
        int x = (int)xrng_below(&r, (uint64_t)a->n), y, z;
        do
            y = (int)xrng_below(&r, (uint64_t)a->n);
        while (y == x);
        do
            z = (int)xrng_below(&r, (uint64_t)a->n);
        while (z == x || z == y);
        changed += closest_pair(a->X_prev, a->d_prev, x, y, z) != closest_pair(X, d, x, y, z);
    }
    return (double)changed / PROBE_TRIPLETS;
}

/* Keeps a copy of X (n x d) as the refit the next prediction_change compares
 * with (unchanged if out of memory). */
static void keep_X(Adaptive *a, const double *X, int d)
{
    double *copy = malloc((size_t)a->n * (size_t)d * sizeof *copy);
    if (!copy)
        return;
    memcpy(copy, X, (size_t)a->n * (size_t)d * sizeof *copy);
    free(a->X_prev);
    a->X_prev = copy;
    a->d_prev = d;
}

static void destroy(void *ctx)
{
    Adaptive *a = ctx;
    if (!a)
        return;
    free(a->K);
    free(a->X_prev);
    free(a);
}

static json_t *metrics_json(const AdaptiveResult *r, const char *model, int responses,
                            const Triplet *t, size_t nt)
{
    json_t *m = json_pack(
        "{s:f, s:f, s:f, s:f, s:I, s:f, s:f, s:f, s:s, s:i, s:i, s:i, s:s, s:f, s:f, s:i, s:I}",
        "mean_info_gain", r->mean_ig, "max_info_gain", r->max_ig, "min_info_gain", r->min_ig,
        "mean_info_gain_candidates", r->mean_ig_candidates, "candidates", (json_int_t)r->n_candidates,
        "lambda", r->lambda, "objective", r->fit.objective, "gap", r->fit.gap, "solver_status",
        gnmds_status_name(r->fit.status), "solver_iterations", r->fit.iterations, "dims", r->d,
        "dims_info_gain", r->d_ig, "noise_model", model, "noise", r->noise.theta,
        "noise_mean_loglik", r->noise.mean_loglik, "responses", responses, "records",
        (json_int_t)r->n_records);
    if (!m)
        return NULL;
    json_object_set_new(m, "agreement", json_real(r->agreement));
    /* training_error: triad's one error (cv.h), the fraction of training
     * triplets whose majority answer the embedding contradicts */
    MajorityResult mr;
    if (r->X && r->d > 0 && majority_agreement(r->n, r->d, r->X, t, nt, &mr, NULL) == 0)
        json_object_set_new(m, "training_error", json_real(1 - mr.agreement));
    json_object_set_new(m, "posterior", json_pack("{s:f, s:f, s:f, s:f, s:f}", "sigma_prior",
                                                  r->posterior.sigma_prior, "mean_sd",
                                                  r->posterior.mean_sd, "mean_ess",
                                                  r->posterior.mean_ess, "min_ess",
                                                  r->posterior.min_ess, "mean_rounds",
                                                  r->posterior.mean_rounds));
    json_object_set_new(m, "durations_ms",
                        json_pack("{s:f, s:f, s:f, s:f, s:f, s:f, s:f}", "fit", r->t_fit * 1e3, "noise",
                                  r->t_noise * 1e3, "refine", r->t_refine * 1e3, "posterior",
                                  r->t_posterior * 1e3, "score",
                                  r->t_score * 1e3, "select", r->t_select * 1e3, "total",
                                  r->t_total * 1e3));
    return m;
}

/* One adaptive step on in; *r the caller's.  Warm start from the last K. */
static int step(Adaptive *a, const SelectorInput *in, AdaptiveResult *r, char **errmsg)
{
    if (!a->K && in->store) {
        char *err = NULL;
        if (store_embedding_latest_K(in->store, a->n, &a->K, &err) < 0) {
            LOG(LOG_WARN, "adaptive: no warm start: %s", err ? err : "error");
            free(err);
        }
    }
    return adaptive_step(a->n, in->responses, (size_t)in->n_responses, (const int *)in->asked,
                         (size_t)in->n_asked, in->batch_size, a->K, &a->st, in->seed, r, errmsg);
}

/* Keeps r's K for the next warm start (no-op if r's K was already taken). */
static void keep_K(Adaptive *a, AdaptiveResult *r)
{
    if (!r->K)
        return;
    free(a->K);
    a->K = r->K;
    r->K = NULL;
}

static int store_final(Adaptive *a, const SelectorInput *in, char **errmsg);

/* out->triplets, out->n: the random selector's draw (selector_random.h). */
static int draw_random(const SelectorInput *in, SelectorOutput *out, char **errmsg)
{
    out->triplets = malloc(((size_t)in->batch_size + 1) * sizeof *out->triplets);
    int n = out->triplets ? triplets_draw(in->seed, in->n_stimuli, in->batch_size, in->asked,
                                          in->n_asked, out->triplets)
                          : -1;
    if (n <= 0) {
        free(out->triplets);
        out->triplets = NULL;
        set_err(errmsg, "random selector: cannot draw triplets");
        return -1;
    }
    out->n = n;
    return 0;
}

/* Appends to tri[*n] (the first *n chosen, capacity in->batch_size) random
 * triplets not yet in it, preferring ones never asked, until the batch is
 * full or C(N,3) is exhausted.  Returns how many it added, or -1 (no memory). */
static int top_up(const SelectorInput *in, int (*tri)[3], int *n)
{
    int want = in->batch_size, have = *n, added = 0;
    if (have >= want)
        return 0;
    /* Avoid the asked ones and those already chosen (triplets_draw wants sorted). */
    size_t na = (size_t)in->n_asked + (size_t)have;
    int(*avoid)[3] = malloc((na + 1) * sizeof *avoid);
    int(*draw)[3] = malloc(((size_t)want + 1) * sizeof *draw);
    if (!avoid || !draw) {
        free(avoid);
        free(draw);
        return -1;
    }
    if (in->n_asked)
        memcpy(avoid, in->asked, (size_t)in->n_asked * sizeof *avoid);
    memcpy(avoid + in->n_asked, tri, (size_t)have * sizeof *avoid);
    qsort(avoid, na, sizeof *avoid, tri_cmp);
    /* Unseen ones first, then a uniform draw of the avoided ones; min(want, C(N,3)) distinct. */
    int m = triplets_draw(in->seed ^ 0x9e3779b97f4a7c15ULL, in->n_stimuli, want,
                          (const int(*)[3])avoid, (int)na, draw);
    for (int q = 0; q < m && have < want; q++) {
        int dup = 0;
        for (int p = 0; p < *n && !dup; p++)
            dup = !tri_cmp(tri[p], draw[q]);
        if (!dup) {
            memcpy(tri[have++], draw[q], sizeof *tri);
            added++;
        }
    }
    *n = have;
    free(avoid);
    free(draw);
    return m < 0 ? -1 : added;
}

static int next_batch(void *ctx, const SelectorInput *in, SelectorOutput *out, char **errmsg)
{
    Adaptive *a = ctx;
    AdaptiveResult r;
    char *err = NULL;
    int rc = -1;
    memset(out, 0, sizeof *out);
    const char *model = resp_model_name(a->st.model);
    int failed = step(a, in, &r, &err) < 0;
    if (failed && in->early && a->pick == SELECTOR_PICK_INFO_GAIN) {
        /* Ahead of time: no fallback (and no warning); the scheduler asks
         * again at completion, with every response. */
        set_err(errmsg, "adaptive: %s", err ? err : "error");
        free(err);
        return -1;
    }
    if (failed) {
        /* Keep the experiment going: a random batch, recorded as a fallback
         * with its reason (the batch's selector is then "random"). */
        LOG(LOG_WARN, "%s: batch %d: %s; drawing it at random",
            a->pick == SELECTOR_PICK_RANDOM ? "random (fit)" : "adaptive", in->batch_index,
            err ? err : "error");
        if (draw_random(in, out, errmsg) < 0) {
            free(err);
            return -1;
        }
        json_t *m;
        if (a->pick == SELECTOR_PICK_RANDOM) {
            m = json_pack("{s:s}", "fit_error", err ? err : "error");
        } else {
            out->selector = "random";
            out->fallback = xasprintf("adaptive step failed: %s", err ? err : "error");
            m = json_pack("{s:s, s:s}", "fallback", "random", "error", err ? err : "error");
        }
        out->metrics_json = m ? json_dumps(m, JSON_COMPACT) : NULL;
        json_decref(m);
        free(err);
        return 0;
    }
    json_t *m = metrics_json(&r, model, in->n_responses, in->responses,
                             (size_t)in->n_responses);
    if (!m) {
        set_err(errmsg, "adaptive: out of memory");
        goto cleanup;
    }
    /* Converged when the chosen batch would carry too little information,
     * or (min_prediction_change) when the embedding has settled; never
     * because the candidates ran out (then the batch is topped up). */
    double change = prediction_change(a, r.X, r.d);
    json_object_set_new(m, "prediction_change", change >= 0 ? json_real(change) : json_null());
    int settled = a->pick == SELECTOR_PICK_INFO_GAIN && change >= 0 &&
                  change < a->cfg->sampling.min_prediction_change;
    int converged = a->pick == SELECTOR_PICK_INFO_GAIN &&
                    ((r.count > 0 && r.mean_ig < a->cfg->sampling.min_mean_info_gain) || settled);
    if (converged && in->early) {
        /* Prepared ahead of the previous batch's completion: say so and
         * store nothing; the scheduler asks again with every response, and
         * that step compares with the last kept refit, not with this one. */
        LOG(LOG_INFO, "adaptive: batch %d prepared early would converge; deciding at completion",
            in->batch_index);
        out->converged = 1;
        keep_K(a, &r);
        rc = 0;
        goto cleanup;
    }
    keep_X(a, r.X, r.d);
    if (settled)
        LOG(LOG_INFO, "adaptive: %.2f%% of probe triplets changed answer since the last refit "
            "(< min_prediction_change %.2f%%): the embedding has settled", 100 * change,
            100 * a->cfg->sampling.min_prediction_change);
    /* The fit row first: if we die before the batch commits, the redo
     * replaces it (same kind and batch).  At convergence this fit is the
     * final one, unless final_cv asks for a cross-validated λ. */
    if (converged && a->cfg->sampling.final_cv) {
        keep_K(a, &r);
        if (store_final(a, in, errmsg) < 0)
            goto cleanup;
    } else if (store_embedding_put(in->store, converged ? "final" : "batch",
                                   converged ? in->batch_index - 1 : in->batch_index,
                                   in->n_responses, &r, model, m, now_ms(), errmsg) < 0) {
        goto cleanup;
    }
    if (a->pick == SELECTOR_PICK_INFO_GAIN)
        LOG(LOG_INFO,
            "adaptive: batch %d: mean IG %.3g bits over %zu triplets (of %zu candidates); fit "
            "%.0f ms, noise %s %.3g, %d-D, lambda %g; total %.0f ms",
            in->batch_index, r.mean_ig, r.count, r.n_candidates, r.t_fit * 1e3, model,
            r.noise.theta, r.d, r.lambda, r.t_total * 1e3);
    if (a->pick == SELECTOR_PICK_RANDOM) {
        LOG(LOG_INFO, "random: batch %d: fit %.0f ms, noise %s %.3g, %d-D, lambda %g; batch drawn at random",
            in->batch_index, r.t_fit * 1e3, model, r.noise.theta, r.d, r.lambda);
        if (draw_random(in, out, errmsg) < 0)
            goto cleanup;
        out->metrics_json = json_dumps(m, JSON_COMPACT);
        if (!out->metrics_json) {
            selector_output_clear(out);
            set_err(errmsg, "random: out of memory");
            goto cleanup;
        }
    } else if (converged) {
        if (!settled)
            LOG(LOG_INFO, "adaptive: mean IG %.3g < min_mean_info_gain %.3g: converged", r.mean_ig,
                a->cfg->sampling.min_mean_info_gain);
        out->converged = 1;
    } else {
        /* Every batch is batch_size triplets: when the scored
         * candidates run short, random ones fill it, stored without a score. */
        size_t cap = (size_t)in->batch_size > r.count ? (size_t)in->batch_size : r.count;
        out->n = (int)r.count;
        out->triplets = malloc((cap + 1) * sizeof *out->triplets);
        out->score = malloc((cap + 1) * sizeof *out->score);
        if (!out->triplets || !out->score) {
            selector_output_clear(out);
            set_err(errmsg, "adaptive: out of memory");
            goto cleanup;
        }
        memcpy(out->triplets, r.abc, r.count * 3 * sizeof(int));
        memcpy(out->score, r.ig, r.count * sizeof(double));
        int added = top_up(in, out->triplets, &out->n);
        if (added < 0) {
            selector_output_clear(out);
            set_err(errmsg, "adaptive: out of memory");
            goto cleanup;
        }
        for (int q = (int)r.count; q < out->n; q++)
            out->score[q] = NAN;
        if (!r.hedged) /* what ranked the candidates of this batch */
            json_object_set_new(m, "ranked_by", json_string(a->st.epig_targets > 0 ? "epig" : "info_gain"));
        if (r.hedged) {
            /* The study's own data say information gain would not help. */
            out->selector = "random";
            out->fallback = xasprintf(
                "adaptive selection is not helping: the fit agrees with the crowd on %.1f%% of "
                "random triplets (below sampling.min_agreement %.1f%%), so this batch is drawn "
                "at random",
                100 * r.agreement, 100 * a->cfg->sampling.min_agreement);
            json_object_set_new(m, "hedged", json_true());
            LOG(LOG_WARN, "adaptive: batch %d: %s", in->batch_index, out->fallback);
        }
        if (added > 0) {
            LOG(LOG_WARN,
                "adaptive: batch %d: only %zu scored candidates for batch_size %d; %d random "
                "triplets top it up",
                in->batch_index, r.count, in->batch_size, added);
            json_object_set_new(m, "topped_up", json_integer(added));
        }
        out->metrics_json = json_dumps(m, JSON_COMPACT);
        if (!out->metrics_json) {
            selector_output_clear(out);
            set_err(errmsg, "adaptive: out of memory");
            goto cleanup;
        }
    }
    keep_K(a, &r);
    rc = 0;
cleanup:
    json_decref(m);
    adaptive_result_clear(&r);
    return rc;
}

/* λ by cross-validation on all accepted responses (§5.2, Fig. 3); the
 * curves as JSON into *cvj (new reference; errors as fractions, as cv.h), and
 * the validation error at the chosen λ with its sd across the splits in
 * err_sd[0..1]. */
static int final_cv(const Adaptive *a, const SelectorInput *in, double *best, double err_sd[2],
                    json_t **cvj, char **errmsg)
{
    double rule = adaptive_lambda(&a->st, in->responses, (size_t)in->n_responses);
    CvSettings cs = cv_default_settings();
    cs.solver = a->st.gnmds;
    cs.threads = 2;
    CvResult cr;
    if (cv_run(a->n, in->responses, (size_t)in->n_responses, &cs, &cr, errmsg) < 0)
        return -1;
    json_t *lam = json_array(), *vm = json_array(), *vs = json_array(), *tm = json_array(),
           *ts = json_array(), *rk = json_array();
    for (int k = 0; k < cr.nlambda; k++) {
        json_array_append_new(lam, json_real(cr.lambda[k]));
        json_array_append_new(vm, json_real(cr.val_mean[k]));
        json_array_append_new(vs, json_real(cr.val_sd[k]));
        json_array_append_new(tm, json_real(cr.train_mean[k]));
        json_array_append_new(ts, json_real(cr.train_sd[k]));
        json_array_append_new(rk, json_real(cr.rank_mean[k]));
    }
    *best = cr.best_lambda;
    err_sd[0] = cr.val_mean[cr.best];
    err_sd[1] = cr.val_sd[cr.best];
    json_t *unc = json_array();
    for (int k = 0; k < cr.nlambda; k++)
        json_array_append_new(unc, json_integer(cr.uncertified[k]));
    *cvj = json_pack("{s:f, s:f, s:i, s:i, s:f, s:o, s:o, s:o, s:o, s:o, s:o, s:s}",
                     "best_lambda", cr.best_lambda, "lambda_configured", rule, "repeats",
                     cr.repeats, "unsolved", cr.unsolved, "seconds", cr.seconds, "lambda", lam,
                     "validation_error_mean", vm, "validation_error_sd", vs, "training_error_mean",
                     tm, "training_error_sd", ts, "rank_mean", rk, "error_unit", CV_ERROR_UNIT);
    if (*cvj) {
        json_object_set_new(*cvj, "uncertified", unc);
        json_object_set_new(*cvj, "rule", json_string(cv_rule_name(cr.rule)));
        json_object_set_new(*cvj, "argmin_lambda", json_real(cr.lambda[cr.argmin]));
        json_object_set_new(*cvj, "at_grid_edge", json_string(cr.at_edge < 0 ? "low" :
                                                               cr.at_edge > 0 ? "high" : "no"));
    } else {
        json_decref(unc);
    }
    LOG(LOG_INFO, "%s: final cross-validation: best lambda %g (the refits' rule: %g), %.1f s",
        a->pick == SELECTOR_PICK_RANDOM ? "random" : "adaptive", cr.best_lambda, rule, cr.seconds);
    cv_result_free(&cr);
    return 0;
}

/* The final embedding: at sampling.lambda, or with final_cv at the
 * cross-validated λ (the curves stored in its metrics). */
static int store_final(Adaptive *a, const SelectorInput *in, char **errmsg)
{
    AdaptiveResult r;
    json_t *cvj = NULL;
    double lambda = a->st.lambda, cv_err[2] = {NAN, NAN}; /* the rule's, in adaptive_step */
    if (in->n_responses == 0) {
        set_err(errmsg, "no accepted responses to fit");
        return -1;
    }
    if (a->cfg->sampling.final_cv) {
        char *err = NULL;
        if (final_cv(a, in, &lambda, cv_err, &cvj, &err) < 0) {
            LOG(LOG_ERROR, "%s: final cross-validation failed (%s); lambda by the refits' rule",
                a->pick == SELECTOR_PICK_RANDOM ? "random" : "adaptive", err ? err : "error");
            free(err);
            lambda = a->st.lambda;
        }
    }
    AdaptiveSettings st = a->st;
    st.lambda = lambda;
    if (cvj)
        st.lambda_responses = 0; /* the cross-validated λ as it is */
    /* The final embedding is certified at the solver's own tolerance, with
     * no time limit (the steps between batches are looser, adaptive.h). */
    GnmdsSettings gd = gnmds_default_settings();
    st.gnmds.tol = gd.tol;
    st.gnmds.max_cpu_seconds = 0;
    if (adaptive_step(a->n, in->responses, (size_t)in->n_responses, (const int *)in->asked,
                      (size_t)in->n_asked, in->batch_size, a->K, &st, in->seed, &r, errmsg) < 0) {
        json_decref(cvj);
        return -1;
    }
    const char *model = resp_model_name(a->st.model);
    json_t *m = metrics_json(&r, model, in->n_responses, in->responses,
                             (size_t)in->n_responses);
    if (m && cvj) {
        json_object_set_new(m, "cv", cvj);
        /* The convergence view's cv_error: held-out error at the chosen λ. */
        json_object_set_new(m, "cv_error", json_real(cv_err[0]));
        json_object_set_new(m, "cv_error_sd", json_real(cv_err[1]));
    } else {
        json_decref(cvj);
    }
    int rc = store_embedding_put(in->store, "final", in->batch_index - 1, in->n_responses, &r, model,
                                 m, now_ms(), errmsg);
    if (rc == 0)
        LOG(LOG_INFO, "%s: final embedding from %d responses: %d-D, lambda %g, objective %.6g, noise %.3g",
            a->pick == SELECTOR_PICK_RANDOM ? "random" : "adaptive", in->n_responses, r.d, r.lambda, r.fit.objective, r.noise.theta);
    json_decref(m);
    keep_K(a, &r);
    adaptive_result_clear(&r);
    return rc;
}

static int finish(void *ctx, const SelectorInput *in, char **errmsg)
{
    return store_final(ctx, in, errmsg);
}

int selector_adaptive_create(const Config *cfg, Selector *sel, char **errmsg)
{
    return selector_adaptive_setup(cfg, SELECTOR_PICK_INFO_GAIN, sel, errmsg);
}

int selector_adaptive_setup(const Config *cfg, SelectorPick pick, Selector *sel, char **errmsg)
{
    Adaptive *a = calloc(1, sizeof *a);
    if (!a) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    a->cfg = cfg;
    a->pick = pick;
    a->n = cfg->n_stimuli;
    adaptive_default_settings(&a->st);
    a->st.fit_only = pick == SELECTOR_PICK_RANDOM; /* no candidates to score */
    a->st.lambda = cfg->sampling.lambda;
    a->st.lambda_responses = cfg->sampling.lambda_responses;
    a->st.lambda_power = cfg->sampling.lambda_power;
    a->st.min_agreement = pick == SELECTOR_PICK_INFO_GAIN ? cfg->sampling.min_agreement : 0;
    a->st.sample_power = cfg->sampling.sample_power;
    a->st.epig_targets = cfg->sampling.epig_targets;
    a->st.dimensions = cfg->sampling.dimensions;
    a->st.refine_iterations = cfg->sampling.refine_iterations;
    a->st.rescore_asked = cfg->sampling.rescore_asked;
    if (resp_model_parse(cfg->sampling.response_model ? cfg->sampling.response_model : "softmax",
                         &a->st.model) < 0) {
        set_err(errmsg, "sampling.response_model: unknown '%s'", cfg->sampling.response_model);
        free(a);
        return -1;
    }
    /* The solver runs on the scheduler thread next to the HTTP threads. */
    a->st.gnmds.threads = 1;
    memset(sel, 0, sizeof *sel);
    sel->name = pick == SELECTOR_PICK_RANDOM ? "random" : "adaptive";
    sel->ctx = a;
    sel->next_batch = next_batch;
    sel->destroy = destroy;
    sel->finish = finish;
    return 0;
}
