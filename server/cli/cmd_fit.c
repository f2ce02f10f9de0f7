/* cmd_fit.c: `triad fit`, `triad cv` and `triad eval` (CLI).
 *
 *   triad fit  [options] RESPONSES            embedding at one λ -> PREFIX.csv, PREFIX.json
 *   triad cv   [options] RESPONSES            λ cross-validation -> PREFIX.json, PREFIX.png,
 *                                             then the embedding at the best λ
 *   triad eval --embedding EMB.csv HELDOUT    majority agreement of an embedding
 *   triad eval [options] TRAIN HELDOUT        fit TRAIN at --lambda, then the same
 */
#define _GNU_SOURCE 1
#include <errno.h>
#include <getopt.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>


#include "commands.h"
#include "config.h"
#include "cv.h"
#include "embedding.h"
#include "gnmds.h"
#include "map_refine.h"
#include "paths.h"
#include "responses_io.h"
#include "store_embedding.h"
#include "util.h"

typedef struct {
    ResponseFormat format;
    double lambda;
    int dims;
    double min_variance;
    const char *config;
    const char *names; /* --names FILE */
    const char *alg_labels; /* --alg-label L[,L] or !L[,L]: NEXT queries to keep */
    const char *out;
    const char *embedding;
    const char *lambdas;
    int repeats;
    double holdout;
    unsigned long long seed;
    int threads;
    double tol;
    int max_iter;
    int refine;         /* --refine N: map_refine.h steps at most; 0 = the GNMDS X */
    int verbose;
    CvRule rule;        /* --rule */
    int lambda_given;
    char **ids; /* from --config, owned */
    int nids;
} Opts;

static void opts_free(Opts *o)
{
    for (int q = 0; q < o->nids; q++)
        free(o->ids[q]);
    free(o->ids);
}

static void usage(const char *cmd, FILE *f)
{
    fprintf(f,
            "usage: triad %s [options] %s\n"
            "  --format F        auto | export | odd | classic | salmon | merl | next (default\n"
            "                    auto: decided by the CSV header or the JSON's keys; a\n"
            "                    headerless 3-column CSV needs --format odd or classic)\n"
            "  --config FILE     experiment config: stimulus ids (index = position), and\n"
            "                    sampling.lambda / dimensions / refine_iterations as defaults\n"
            "  --names FILE      stimulus names, one a line (index = position)\n"
            "  --alg-label L     NEXT files: only queries of these alg_labels (L1,L2), or with\n"
            "                    a leading ! all but these (!Test); for every file read\n"
            "  --lambda L        trace weight (default: the lambda of the study's final fit\n"
            "                    when --config names a database that has one, else the\n"
            "                    config's sampling.lambda, else 26)\n"
            "  --dims D          embedding dimension; 0 = smallest holding 99%% (default)\n"
            "  --tol T           relative duality gap to stop at (default 1e-4)\n"
            "  --max-iter N      solver iteration limit (default 20000)\n"
            "  --refine N        the embedding refined to the softmax model's most probable\n"
            "                    one given the answers, in at most N steps (default %d, as\n"
            "                    the server's fits; 0 = the GNMDS fit's U S^1/2 as it is)\n"
            "  --out PREFIX      output prefix (default: embedding, cv)\n"
            "  cv:   --lambdas A:B:S or a,b,c (default 0:100:1)  --repeats R (10)\n"
            "        --holdout F (0.2)  --seed S (1)  --threads T (1): splits at once\n"
            "  --threads T       fit, eval: 2 = a two-thread solve (default 1; pays from\n"
            "                    about 800 stimuli on a machine with a free core)\n"
            "        --rule one_se | min: the largest lambda within one standard error of\n"
            "        the lowest validation error (default), or the lowest itself\n"
            "  eval: --embedding FILE (embedding.csv: id,index,dim_1..; or the JSON of triad fit)\n"
            "  -v                solver progress on stderr\n",
            cmd, !strcmp(cmd, "eval") ? "(--embedding EMB HELDOUT | TRAIN HELDOUT)" : "RESPONSES",
            MAP_REFINE_ITERATIONS);
}

/* Reads stimulus ids and sampling defaults from an experiment config. */
static int load_config(Opts *o, int lambda_given, int dims_given, int refine_given)
{
    json_error_t je;
    json_t *root = json_load_file(o->config, 0, &je);
    if (!root) {
        fprintf(stderr, "triad: %s:%d: %s\n", o->config, je.line, je.text);
        return -1;
    }
    json_t *st = json_object_get(root, "stimuli");
    if (!json_is_array(st) || json_array_size(st) < 3) {
        fprintf(stderr, "triad: %s: \"stimuli\" must list at least 3 stimuli\n", o->config);
        json_decref(root);
        return -1;
    }
    o->nids = (int)json_array_size(st);
    o->ids = calloc((size_t)o->nids, sizeof(char *));
    for (int q = 0; q < o->nids; q++) {
        const char *id = json_string_value(json_object_get(json_array_get(st, (size_t)q), "id"));
        if (!id) {
            fprintf(stderr, "triad: %s: stimuli[%d] has no string \"id\"\n", o->config, q);
            json_decref(root);
            return -1;
        }
        o->ids[q] = strdup(id);
    }
    json_t *sa = json_object_get(root, "sampling");
    if (!lambda_given && json_is_number(json_object_get(sa, "lambda")))
        o->lambda = json_number_value(json_object_get(sa, "lambda"));
    if (!dims_given && json_is_integer(json_object_get(sa, "dimensions")))
        o->dims = (int)json_integer_value(json_object_get(sa, "dimensions"));
    if (!refine_given && json_is_integer(json_object_get(sa, "refine_iterations")))
        o->refine = (int)json_integer_value(json_object_get(sa, "refine_iterations"));
    json_decref(root);
    return 0;
}

/* The λ of the study's final fit (the cross-validated one when final_cv is
 * on), read from the database the config names, if it exists and has one. */
static void study_lambda(Opts *o)
{
    char *err = NULL;
    Config *cfg = config_load(o->config, &err);
    free(err);
    if (!cfg || !cfg->database) {
        config_free(cfg);
        return;
    }
    if (store_final_lambda_at(cfg->database, &o->lambda) == 1)
        fprintf(stderr, "triad: lambda %g from the study's final fit (%s)\n", o->lambda,
                cfg->database);
    config_free(cfg);
}

/* Parses the common options; returns the index of the first operand or -1/-2. */
static int parse_opts(int argc, char **argv, Opts *o)
{
    static const struct option lo[] = {
        {"format", required_argument, 0, 'f'},   {"lambda", required_argument, 0, 'l'},
        {"dims", required_argument, 0, 'd'},     {"config", required_argument, 0, 'c'},
        {"out", required_argument, 0, 'o'},      {"embedding", required_argument, 0, 'e'},
        {"lambdas", required_argument, 0, 'L'},  {"repeats", required_argument, 0, 'r'},
        {"holdout", required_argument, 0, 'H'},  {"seed", required_argument, 0, 's'},
        {"threads", required_argument, 0, 't'},  {"tol", required_argument, 0, 'T'},
        {"max-iter", required_argument, 0, 'm'}, {"help", no_argument, 0, 'h'},
        {"names", required_argument, 0, 'N'},    {"rule", required_argument, 0, 'R'},
        {"alg-label", required_argument, 0, 'A'}, {"refine", required_argument, 0, 'F'},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->lambda = 26;
    o->min_variance = 0.99;
    o->repeats = 10;
    o->holdout = 0.2;
    o->seed = 1;
    o->threads = 1;
    o->tol = 1e-4;
    o->max_iter = 20000;
    o->refine = MAP_REFINE_ITERATIONS;
    int c, lambda_given = 0, dims_given = 0, refine_given = 0;
    optind = 1;
    while ((c = getopt_long(argc, argv, "vh", lo, NULL)) != -1) {
        char *end = NULL;
        switch (c) {
        case 'f': {
            int f = responses_format_parse(optarg);
            if (f < 0) {
                fprintf(stderr, "triad: unknown format '%s'\n", optarg);
                return -2;
            }
            o->format = (ResponseFormat)f;
            break;
        }
        case 'l': o->lambda = strtod(optarg, &end); lambda_given = 1; break;
        case 'd': o->dims = (int)strtol(optarg, &end, 10); dims_given = 1; break;
        case 'c': o->config = optarg; break;
        case 'N': o->names = optarg; break;
        case 'A': o->alg_labels = optarg; break;
        case 'R': {
            int r = cv_rule_parse(optarg);
            if (r < 0) {
                fprintf(stderr, "triad: unknown --rule '%s' (one_se or min)\n", optarg);
                return -2;
            }
            o->rule = (CvRule)r;
            break;
        }
        case 'o': o->out = optarg; break;
        case 'e': o->embedding = optarg; break;
        case 'L': o->lambdas = optarg; break;
        case 'r': o->repeats = (int)strtol(optarg, &end, 10); break;
        case 'H': o->holdout = strtod(optarg, &end); break;
        case 's': o->seed = strtoull(optarg, &end, 10); break;
        case 't': o->threads = (int)strtol(optarg, &end, 10); break;
        case 'T': o->tol = strtod(optarg, &end); break;
        case 'm': o->max_iter = (int)strtol(optarg, &end, 10); break;
        case 'F': o->refine = (int)strtol(optarg, &end, 10); refine_given = 1; break;
        case 'v': o->verbose++; break;
        case 'h': return -1;
        default: return -2;
        }
        if (end && *end) {
            fprintf(stderr, "triad: bad number '%s'\n", optarg);
            return -2;
        }
    }
    if (o->dims < 0 || o->repeats < 1 || o->threads < 1 || !(o->lambda >= 0) || o->refine < 0) {
        fprintf(stderr, "triad: --dims >= 0, --repeats >= 1, --threads >= 1, --lambda >= 0, --refine >= 0\n");
        return -2;
    }
    if (o->config && o->names) {
        fprintf(stderr, "triad: --config and --names both name the stimuli: give one\n");
        return -2;
    }
    o->lambda_given = lambda_given;
    if (o->config && load_config(o, lambda_given, dims_given, refine_given) != 0)
        return -3;
    if (o->config && !lambda_given)
        study_lambda(o);
    if (o->names) {
        char *err = NULL;
        if (responses_read_names(o->names, &o->ids, &o->nids, &err) != 0) {
            fprintf(stderr, "triad: %s\n", err);
            free(err);
            return -3;
        }
    }
    return optind;
}

/* Refuses, before any work, outputs PREFIX + suffixes[] that would overwrite
 * the responses, the config, its database or the names file. 0 or -1. */
static int check_outputs(const Opts *o, const char *responses, const char *prefix,
                         const char *const *suffixes, int n)
{
    char *out[4] = {0}, *err = NULL;
    Config *cfg = o->config ? config_load(o->config, &err) : NULL;
    free(err);
    err = NULL;
    const char *in[] = {responses, o->config, o->names, cfg ? cfg->database : NULL};
    for (int q = 0; q < n && q < 4; q++)
        out[q] = xasprintf("%s%s", prefix, suffixes[q]);
    int rc = paths_check_outputs(in, 4, (const char *const *)out, n, "--out", &err);
    if (rc)
        fprintf(stderr, "triad: %s\n", err);
    free(err);
    for (int q = 0; q < 4; q++)
        free(out[q]);
    config_free(cfg);
    return rc;
}

static int read_responses(const Opts *o, const char *path, ResponseSet *rs)
{
    char *err = NULL;
    if (responses_read_labels(path, o->format, (const char *const *)o->ids, o->nids,
                              o->alg_labels, rs, &err) != 0) {
        fprintf(stderr, "triad: %s\n", err ? err : path);
        free(err);
        return -1;
    }
    if (responses_drop_unseen(rs) != 0) { /* an embedding places only what was seen */
        fprintf(stderr, "triad: out of memory\n");
        responses_free(rs);
        return -1;
    }
    char *sum = responses_summary(path, rs);
    fprintf(stderr, "triad: %s\n", sum ? sum : path);
    free(sum);
    return 0;
}

static GnmdsSettings solver_settings(const Opts *o, double lambda)
{
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = lambda;
    s.tol = o->tol;
    s.max_iterations = o->max_iter;
    s.verbose = o->verbose ? 2 : 0;
    s.threads = o->threads; /* fit and eval: the solve's threads (cv resets it below) */
    return s;
}

static int write_embedding(const char *prefix, const ResponseSet *rs, const Embedding *e,
                           double lambda, const GnmdsInfo *info, const MapRefineInfo *ri,
                           double train_err)
{
    char *csv = NULL, *js = NULL;
    int rc = -1;
    if (asprintf(&csv, "%s.csv", prefix) < 0 || asprintf(&js, "%s.json", prefix) < 0)
        return -1;
    FILE *f = fopen(csv, "w");
    if (!f) {
        fprintf(stderr, "triad: %s: %s\n", csv, strerror(errno));
        goto cleanup;
    }
    /* the server's embedding.csv layout (server/store/exports.c): id,index,dim_1..dim_d */
    fprintf(f, "id,index");
    for (int c = 0; c < e->d; c++)
        fprintf(f, ",dim_%d", c + 1);
    fprintf(f, "\n");
    for (int i = 0; i < e->n; i++) {
        fprintf(f, "%s,%d", rs->ids[i], i);
        for (int c = 0; c < e->d; c++)
            fprintf(f, ",%.10g", e->X[(size_t)i * e->d + c]);
        fprintf(f, "\n");
    }
    if (fclose(f) != 0) {
        fprintf(stderr, "triad: %s: write failed\n", csv);
        goto cleanup;
    }
    json_t *o = json_object(), *ids = json_array(), *co = json_array(), *ev = json_array(),
           *ex = json_array();
    for (int i = 0; i < e->n; i++) {
        json_array_append_new(ids, json_string(rs->ids[i]));
        json_t *row = json_array();
        for (int c = 0; c < e->d; c++)
            json_array_append_new(row, json_real(e->X[(size_t)i * e->d + c]));
        json_array_append_new(co, row);
        json_array_append_new(ev, json_real(e->eigenvalues[i]));
        json_array_append_new(ex, json_real(e->explained[i]));
    }
    json_object_set_new(o, "ids", ids);
    json_t *unseen = json_array(); /* named by the id list or the indices, in no response */
    for (int i = 0; i < rs->n_unseen; i++)
        json_array_append_new(unseen, json_string(rs->unseen[i]));
    json_object_set_new(o, "unseen", unseen);
    json_object_set_new(o, "dimensions", json_integer(e->d));
    json_object_set_new(o, "coordinates", co);
    json_object_set_new(o, "eigenvalues", ev);
    json_object_set_new(o, "variance_explained", ex);
    json_object_set_new(o, "lambda", json_real(lambda));
    json_object_set_new(o, "objective", json_real(info->objective));
    json_object_set_new(o, "dual_bound", json_real(info->dual_bound));
    json_object_set_new(o, "gap", json_real(info->gap));
    json_object_set_new(o, "status", json_string(gnmds_status_name(info->status)));
    json_object_set_new(o, "training_error", json_real(train_err));
    json_object_set_new(o, "error_unit", json_string(CV_ERROR_UNIT));
    json_object_set_new(o, "iterations", json_integer(info->iterations));
    json_object_set_new(o, "refine_iterations", json_integer(ri->iterations));
    json_object_set_new(o, "seconds", json_real(info->seconds));
    json_object_set_new(o, "responses", json_real(rs->responses));
    json_object_set_new(o, "records", json_integer((json_int_t)rs->count));
    int jr = json_dump_file(o, js, JSON_INDENT(1) | JSON_REAL_PRECISION(10));
    json_decref(o);
    if (jr != 0) {
        fprintf(stderr, "triad: %s: write failed\n", js);
        goto cleanup;
    }
    fprintf(stderr, "triad: wrote %s and %s\n", csv, js);
    rc = 0;
cleanup:
    free(csv);
    free(js);
    return rc;
}

/* Fits rs at λ; fills e (caller frees), info and *train_err (triad's error,
 * cv.h: the fraction of training triplets whose majority answer e contradicts). */
static int fit(const Opts *o, const ResponseSet *rs, double lambda, Embedding *e, GnmdsInfo *info,
               MapRefineInfo *ri, double *train_err)
{
    char *err = NULL;
    int rc = -1;
    GnmdsSettings s = solver_settings(o, lambda);
    GnmdsSolver *g = gnmds_init(rs->n, rs->t, rs->count, &s, &err);
    double *K = malloc((size_t)rs->n * rs->n * sizeof(double));
    if (!g || !K || gnmds_solve(g, NULL, K, info, &err) != 0 ||
        embedding_from_gram(rs->n, K, o->dims, o->min_variance, e, &err) != 0) {
        fprintf(stderr, "triad: %s\n", err ? err : "out of memory");
        goto cleanup;
    }
    memset(ri, 0, sizeof *ri);
    if (o->refine > 0) {
        RespFitInfo noise;
        if (resp_fit(RESP_SOFTMAX, e->X, e->n, e->d, rs->t, rs->count, &noise, &err) != 0) {
            fprintf(stderr, "triad: %s\n", err);
            goto cleanup;
        }
        RespModel m = {RESP_SOFTMAX, noise.theta};
        if (map_refine(&m, e->X, e->n, e->d, rs->t, rs->count, o->refine, 0, ri, &err) != 0) {
            fprintf(stderr, "triad: %s\n", err);
            goto cleanup;
        }
        fprintf(stderr, "triad: refined in %d steps: mean log-likelihood %.4f -> %.4f (softmax, tau %.4g)\n",
                ri->iterations, ri->mean_loglik_start, ri->mean_loglik, noise.theta);
    }
    MajorityResult mr;
    if (majority_agreement(e->n, e->d, e->X, rs->t, rs->count, &mr, &err) != 0) {
        fprintf(stderr, "triad: %s\n", err);
        goto cleanup;
    }
    *train_err = 1 - mr.agreement;
    double top = 0;
    for (int c = 0; c < e->d; c++)
        top += e->explained[c];
    fprintf(stderr, "triad: lambda %g: %s, objective %.6g, gap %.2e, %d iterations, %.3f s; "
            "training_error %.4f; %d dimensions hold %.1f%% of the variance\n",
            lambda, gnmds_status_name(info->status), info->objective, info->gap,
            info->iterations, info->seconds, *train_err, e->d, 100 * top);
    if (info->status == GNMDS_LOCAL)
        fprintf(stderr, "triad: note: lambda 0 has no global certificate (gap %.2e is a KKT "
                "residual over embeddings of no larger trace)\n", info->gap);
    else if (info->status != GNMDS_SOLVED)
        fprintf(stderr, "triad: warning: not certified (gap %.2e > tol %.2e)\n", info->gap,
                o->tol);
    rc = 0;
cleanup:
    free(err);
    free(K);
    gnmds_finish(g);
    return rc;
}

int cmd_fit(int argc, char **argv)
{
    Opts o;
    int first = parse_opts(argc, argv, &o), rc = 1;
    if (first < 0 || first != argc - 1) {
        usage("fit", first == -1 ? stdout : stderr);
        opts_free(&o);
        return first == -1 ? 0 : 2;
    }
    ResponseSet rs;
    Embedding e = {0};
    GnmdsInfo info;
    MapRefineInfo ri;
    static const char *const fit_out[] = {".csv", ".json"};
    if (check_outputs(&o, argv[first], o.out ? o.out : "embedding", fit_out, 2) != 0 ||
        read_responses(&o, argv[first], &rs) != 0)
        goto done;
    double te = NAN;
    if (fit(&o, &rs, o.lambda, &e, &info, &ri, &te) == 0 &&
        write_embedding(o.out ? o.out : "embedding", &rs, &e, o.lambda, &info, &ri, te) == 0)
        rc = 0;
    embedding_free(&e);
    responses_free(&rs);
done:
    opts_free(&o);
    return rc;
}

/* --lambdas A:B:S or a,b,c -> a new array. */
static double *parse_grid(const char *spec, int *n)
{
    double a, b, st;
    char tail;
    if (sscanf(spec, "%lf:%lf:%lf%c", &a, &b, &st, &tail) == 3) {
        if (!(st > 0) || b < a || (b - a) / st > 1e6)
            return NULL;
        int m = (int)floor((b - a) / st + 1e-9) + 1;
        double *g = malloc((size_t)m * sizeof(double));
        for (int q = 0; g && q < m; q++)
            g[q] = a + q * st;
        *n = m;
        return g;
    }
    int m = 1;
    for (const char *p = spec; *p; p++)
        m += *p == ',';
    double *g = malloc((size_t)m * sizeof(double));
    const char *p = spec;
    for (int q = 0; g && q < m; q++) {
        char *end;
        g[q] = strtod(p, &end);
        if (end == p || (*end && *end != ',')) {
            free(g);
            return NULL;
        }
        p = *end ? end + 1 : end;
    }
    *n = m;
    return g;
}

typedef struct {
    double t0;
    int last_pct;
} Progress;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void cv_progress(void *ctx, int done, int total, double lambda, const GnmdsInfo *info)
{
    Progress *p = ctx;
    int pct = (int)(100.0 * done / total);
    if (pct == p->last_pct && done != total)
        return;
    p->last_pct = pct;
    double el = now_s() - p->t0;
    fprintf(stderr, "\rtriad cv: %d/%d solves (%d%%), lambda %g %s, %.0f s elapsed, ~%.0f s left ",
            done, total, pct, lambda, gnmds_status_name(info->status), el,
            done ? el * (total - done) / done : 0.0);
    if (done == total)
        fprintf(stderr, "\n");
}

int cmd_cv(int argc, char **argv)
{
    Opts o;
    int first = parse_opts(argc, argv, &o), rc = 1;
    if (first < 0 || first != argc - 1) {
        usage("cv", first == -1 ? stdout : stderr);
        opts_free(&o);
        return first == -1 ? 0 : 2;
    }
    ResponseSet rs = {0};
    CvResult r = {0};
    Embedding e = {0};
    double *grid = NULL;
    char *err = NULL, *js = NULL, *png = NULL, *emb = NULL;
    const char *prefix = o.out ? o.out : "cv";
    CvSettings cs = cv_default_settings();
    if (o.lambdas) {
        grid = parse_grid(o.lambdas, &cs.nlambda);
        if (!grid) {
            fprintf(stderr, "triad: bad --lambdas '%s' (A:B:S or a,b,c)\n", o.lambdas);
            rc = 2;
            goto done;
        }
        cs.lambdas = grid;
    }
    static const char *const cv_out[] = {".json", ".png", "-embedding.csv", "-embedding.json"};
    if (check_outputs(&o, argv[first], prefix, cv_out, 4) != 0 ||
        read_responses(&o, argv[first], &rs) != 0)
        goto done;
    cs.repeats = o.repeats;
    cs.holdout = o.holdout;
    cs.seed = o.seed;
    cs.threads = o.threads;
    cs.rule = o.rule;
    cs.min_variance = o.min_variance;
    cs.solver = solver_settings(&o, 0);
    cs.solver.threads = 1; /* cv's --threads are concurrent splits, each solve on one */
    cs.solver.verbose = 0;
    Progress pr = {now_s(), -1};
    cs.progress = cv_progress;
    cs.progress_ctx = &pr;
    if (cv_run(rs.n, rs.t, rs.count, &cs, &r, &err) != 0) {
        fprintf(stderr, "\ntriad: %s\n", err);
        goto done;
    }
    if (asprintf(&js, "%s.json", prefix) < 0 || asprintf(&png, "%s.png", prefix) < 0 ||
        asprintf(&emb, "%s-embedding", prefix) < 0)
        goto done;
    if (cv_write_json(&r, js, &err) != 0 || cv_write_png(&r, png, &err) != 0) {
        fprintf(stderr, "triad: %s\n", err);
        goto done;
    }
    fprintf(stderr, "triad: %d solves in %.1f s (%d not certified); lambda %g by the %s rule "
            "(lowest validation_error at lambda %g, %.4f; threshold %.4f): validation_error "
            "%.4f +- %.4f, training_error %.4f, rank %.1f; wrote %s and %s\n",
            r.solves, r.seconds, r.unsolved, r.best_lambda, cv_rule_name(r.rule),
            r.lambda[r.argmin], r.val_mean[r.argmin], r.threshold, r.val_mean[r.best],
            r.val_sd[r.best], r.train_mean[r.best], r.rank_mean[r.best], js, png);
    if (r.at_edge)
        fprintf(stderr, "triad: warning: the %s is at the %s end of the grid (lambda %g): the "
                "best lambda may lie outside it; widen --lambdas\n",
                r.best == 0 || r.best == r.nlambda - 1 ? "chosen lambda" : "lowest error",
                r.at_edge < 0 ? "low" : "high", r.at_edge < 0 ? r.lambda[0]
                                                              : r.lambda[r.nlambda - 1]);
    for (int l = 0; l < r.nlambda; l++)
        if (r.uncertified[l])
            fprintf(stderr, "triad: warning: lambda %g: %d of %d solves not certified (limit "
                    "hit)\n", r.lambda[l], r.uncertified[l], r.repeats);
    printf("%g\n", r.best_lambda);
    GnmdsInfo info;
    MapRefineInfo ri;
    double te = NAN;
    if (fit(&o, &rs, r.best_lambda, &e, &info, &ri, &te) == 0 &&
        write_embedding(emb, &rs, &e, r.best_lambda, &info, &ri, te) == 0)
        rc = 0;
done:
    free(err);
    free(js);
    free(png);
    free(emb);
    free(grid);
    embedding_free(&e);
    cv_result_free(&r);
    responses_free(&rs);
    opts_free(&o);
    return rc;
}

/* Reads an embedding CSV (id,index,dim_1..dim_d, as triad fit and the server
 * write it; also the older id,x1..xd) or the JSON of `triad fit`. */
static int read_embedding(const char *path, char ***ids, int *n, int *d, double **X)
{
    size_t len = strlen(path);
    if (len > 5 && !strcmp(path + len - 5, ".json")) {
        json_error_t je;
        json_t *root = json_load_file(path, 0, &je);
        json_t *ji = json_object_get(root, "ids"), *jc = json_object_get(root, "coordinates");
        if (!root || !json_is_array(ji) || !json_is_array(jc) ||
            json_array_size(ji) != json_array_size(jc) || json_array_size(ji) < 1) {
            fprintf(stderr, "triad: %s: need \"ids\" and \"coordinates\" of equal length\n", path);
            json_decref(root);
            return -1;
        }
        *n = (int)json_array_size(ji);
        *d = (int)json_array_size(json_array_get(jc, 0));
        *ids = calloc((size_t)*n, sizeof(char *));
        *X = calloc((size_t)*n * (*d ? *d : 1), sizeof(double));
        for (int i = 0; i < *n; i++) {
            json_t *row = json_array_get(jc, (size_t)i);
            const char *id = json_string_value(json_array_get(ji, (size_t)i));
            (*ids)[i] = strdup(id ? id : "");
            if ((int)json_array_size(row) != *d) {
                fprintf(stderr, "triad: %s: coordinates[%d] has the wrong length\n", path, i);
                json_decref(root);
                return -1;
            }
            for (int c = 0; c < *d; c++)
                (*X)[(size_t)i * *d + c] = json_number_value(json_array_get(row, (size_t)c));
        }
        json_decref(root);
        return 0;
    }
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "triad: %s: %s\n", path, strerror(errno));
        return -1;
    }
    char *line = NULL;
    size_t cap = 0;
    int cap_n = 0;
    *n = 0;
    *d = -1;
    *ids = NULL;
    *X = NULL;
    int lineno = 0, rc = -1;
    int skip = -1; /* a column named "index" (the server's embedding.csv): not a coordinate */
    while (getline(&line, &cap, f) > 0) {
        lineno++;
        line[strcspn(line, "\r\n")] = 0;
        if (!*line)
            continue;
        if (lineno == 1 && !strncmp(line, "id,", 3)) {
            *d = 0;
            int col = 0;
            for (char *p = line; *p; p++)
                if (*p == ',') {
                    col++;
                    if (!strncmp(p + 1, "index", 5) && (p[6] == ',' || !p[6]))
                        skip = col;
                    else
                        (*d)++;
                }
            continue;
        }
        char *save = NULL, *tok = strtok_r(line, ",", &save);
        if (*n == cap_n) {
            cap_n = cap_n ? 2 * cap_n : 64;
            *ids = realloc(*ids, (size_t)cap_n * sizeof(char *));
        }
        int dd = 0, col = 0;
        double vals[1024];
        char *id = strdup(tok);
        while ((tok = strtok_r(NULL, ",", &save)) && dd < 1024)
            if (++col != skip)
                vals[dd++] = strtod(tok, NULL);
        if (*d < 0)
            *d = dd;
        if (dd != *d) {
            fprintf(stderr, "triad: %s:%d: %d coordinates, expected %d\n", path, lineno, dd, *d);
            free(id);
            goto cleanup;
        }
        (*ids)[*n] = id;
        *X = realloc(*X, (size_t)cap_n * (*d ? *d : 1) * sizeof(double));
        memcpy(*X + (size_t)*n * *d, vals, (size_t)*d * sizeof(double));
        (*n)++;
    }
    rc = *n > 0 ? 0 : -1;
    if (rc)
        fprintf(stderr, "triad: %s: no points\n", path);
cleanup:
    free(line);
    fclose(f);
    return rc;
}

int cmd_eval(int argc, char **argv)
{
    Opts o;
    int first = parse_opts(argc, argv, &o), rc = 1;
    int nops = first >= 0 ? argc - first : 0;
    if (first < 0 || (o.embedding ? nops != 1 : nops != 2)) {
        usage("eval", first == -1 ? stdout : stderr);
        opts_free(&o);
        return first == -1 ? 0 : 2;
    }
    char **ids = NULL;
    int n = 0, d = 0;
    double *X = NULL;
    ResponseSet tr = {0}, te = {0};
    Embedding e = {0};
    char *err = NULL;
    if (o.embedding) {
        if (read_embedding(o.embedding, &ids, &n, &d, &X) != 0)
            goto done;
    } else {
        GnmdsInfo info;
        MapRefineInfo ri;
        double te;
        if (read_responses(&o, argv[first], &tr) != 0 ||
            fit(&o, &tr, o.lambda, &e, &info, &ri, &te) != 0)
            goto done;
        n = e.n;
        d = e.d;
        ids = calloc((size_t)n, sizeof(char *));
        X = malloc((size_t)n * d * sizeof(double));
        for (int i = 0; i < n; i++)
            ids[i] = strdup(tr.ids[i]);
        memcpy(X, e.X, (size_t)n * d * sizeof(double));
    }
    /* held-out names map through the embedding's ids */
    const char *path = argv[argc - 1];
    if (responses_read_labels(path, o.format, (const char *const *)ids, n, o.alg_labels, &te,
                              &err) != 0) {
        fprintf(stderr, "triad: %s\n", err);
        goto done;
    }
    MajorityResult mr;
    if (majority_agreement(n, d, X, te.t, te.count, &mr, &err) != 0) {
        fprintf(stderr, "triad: %s\n", err);
        goto done;
    }
    size_t scored = mr.triplets - mr.ties;
    printf("majority agreement %.2f%% (%zu of %zu triplets with a strict majority; %zu ties not "
           "scored; %.2f%% of all %zu); error %.4f\n",
           100 * mr.agreement, mr.agree, scored, mr.ties,
           mr.triplets ? 100.0 * mr.agree / mr.triplets : 0.0, mr.triplets, 1 - mr.agreement);
    rc = 0;
done:
    for (int i = 0; i < n && ids; i++)
        free(ids[i]);
    free(ids);
    free(X);
    free(err);
    embedding_free(&e);
    responses_free(&tr);
    responses_free(&te);
    opts_free(&o);
    return rc;
}
