/* cv.c: λ cross-validation (§5.2, Fig. 3) with warm-started λ paths. */
#include "cv.h"

#include <jansson.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "embedding.h"
#include "plot.h"
#include "xstr.h"

CvSettings cv_default_settings(void)
{
    CvSettings s;
    memset(&s, 0, sizeof s);
    s.lambdas = NULL;
    s.nlambda = 0;
    s.repeats = 10;
    s.holdout = 0.2;
    s.seed = 1;
    s.min_variance = 0.99;
    s.threads = 1;
    s.solver = gnmds_default_settings();
    return s;
}

void cv_result_free(CvResult *r)
{
    if (!r)
        return;
    free(r->lambda);
    free(r->train_mean);
    free(r->train_sd);
    free(r->val_mean);
    free(r->val_sd);
    free(r->rank_mean);
    free(r->uncertified);
    free(r->local);
    memset(r, 0, sizeof *r);
}

/* Triplet key of a record: ODD sorted stimuli, CLASSIC head + sorted pair. */
typedef struct {
    int key[4];
    size_t rec;
} Keyed;

static int keyed_cmp(const void *pa, const void *pb)
{
    const Keyed *a = pa, *b = pb;
    for (int q = 0; q < 4; q++)
        if (a->key[q] != b->key[q])
            return a->key[q] < b->key[q] ? -1 : 1;
    return 0;
}

static uint64_t splitmix(uint64_t *s)
{
    uint64_t z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

typedef struct {
    /* shared, read-only */
    int n;
    const Triplet *t;
    size_t count;
    const size_t *group;  /* record -> group */
    size_t ngroups;
    const CvSettings *s;
    const double *grid;   /* nlambda, in the order solved (descending) */
    int nlambda;
    /* results [repeat * nlambda + l] */
    double *train, *val, *rank;
    unsigned char *status; /* GnmdsStatus of each solve */
    /* work distribution */
    pthread_mutex_t mu;
    int next, done, total, solves, unsolved, failed;
    char *err;
} Job;

static int run_split(Job *j, int rep, char **errmsg)
{
    int rc = -1, n = j->n;
    size_t G = j->ngroups, count = j->count;
    unsigned char *is_val = calloc(G ? G : 1, 1);
    size_t *perm = malloc((G ? G : 1) * sizeof(size_t));
    Triplet *tr = malloc((count ? count : 1) * sizeof(Triplet));
    Triplet *va = malloc((count ? count : 1) * sizeof(Triplet));
    double *K = malloc((size_t)n * n * sizeof(double));
    GnmdsSolver *g = NULL;
    if (!is_val || !perm || !tr || !va || !K) {
        put_err(errmsg, "cv: out of memory");
        goto cleanup;
    }
    uint64_t st = j->s->seed * 0x100000001b3ULL + (uint64_t)rep + 1;
    for (size_t q = 0; q < G; q++)
        perm[q] = q;
    for (size_t q = G; q > 1; q--) {
        size_t r = (size_t)(splitmix(&st) % q);
        size_t x = perm[q - 1];
        perm[q - 1] = perm[r];
        perm[r] = x;
    }
    size_t nval = (size_t)floor(j->s->holdout * (double)G + 0.5);
    for (size_t q = 0; q < nval; q++)
        is_val[perm[q]] = 1;
    size_t ntr = 0, nva = 0;
    for (size_t q = 0; q < count; q++) {
        if (is_val[j->group[q]])
            va[nva++] = j->t[q];
        else
            tr[ntr++] = j->t[q];
    }
    GnmdsSettings gs = j->s->solver;
    gs.lambda = j->grid[0];
    g = gnmds_init(n, tr, ntr, &gs, errmsg);
    if (!g)
        goto cleanup;
    for (int l = 0; l < j->nlambda; l++) {
        gs.lambda = j->grid[l];
        GnmdsInfo info;
        if (gnmds_update_settings(g, &gs, errmsg) != 0 || gnmds_solve(g, NULL, K, &info, errmsg) != 0)
            goto cleanup;
        Embedding e;
        MajorityResult mt, mv;
        if (embedding_from_gram(n, K, n, j->s->min_variance, &e, errmsg) != 0)
            goto cleanup;
        int d99 = embedding_choose_dimension(e.explained, n, j->s->min_variance);
        int r1 = majority_agreement(n, e.d, e.X, tr, ntr, &mt, errmsg);
        int r2 = r1 == 0 ? majority_agreement(n, e.d, e.X, va, nva, &mv, errmsg) : -1;
        embedding_free(&e);
        if (r1 != 0 || r2 != 0)
            goto cleanup;
        size_t at = (size_t)rep * j->nlambda + l;
        j->train[at] = 1 - mt.agreement;
        j->val[at] = 1 - mv.agreement;
        j->rank[at] = d99;
        j->status[at] = (unsigned char)info.status;
        pthread_mutex_lock(&j->mu);
        j->done++;
        j->solves++;
        if (info.status != GNMDS_SOLVED && info.status != GNMDS_LOCAL)
            j->unsolved++;
        if (j->s->progress)
            j->s->progress(j->s->progress_ctx, j->done, j->total, gs.lambda, &info);
        pthread_mutex_unlock(&j->mu);
    }
    rc = 0;
cleanup:
    gnmds_finish(g);
    free(is_val);
    free(perm);
    free(tr);
    free(va);
    free(K);
    return rc;
}

static void *worker(void *arg)
{
    Job *j = arg;
    for (;;) {
        pthread_mutex_lock(&j->mu);
        int rep = j->failed ? j->s->repeats : j->next++;
        pthread_mutex_unlock(&j->mu);
        if (rep >= j->s->repeats)
            break;
        char *err = NULL;
        if (run_split(j, rep, &err) != 0) {
            pthread_mutex_lock(&j->mu);
            j->failed = 1;
            if (!j->err)
                j->err = err;
            else
                free(err);
            pthread_mutex_unlock(&j->mu);
        }
    }
    return NULL;
}

static int dbl_desc(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? 1 : (x > y ? -1 : 0);
}

int cv_run(int n, const Triplet *t, size_t count, const CvSettings *s, CvResult *out,
           char **errmsg)
{
    memset(out, 0, sizeof *out);
    int rc = -1;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    int nl = s->lambdas ? s->nlambda : 101;
    if (nl < 1 || s->repeats < 1 || !(s->holdout > 0 && s->holdout < 1) || s->threads < 1) {
        put_err(errmsg, "cv: need >= 1 lambda, >= 1 repeat, holdout in (0, 1), "
                                "threads >= 1");
        return -1;
    }
    Keyed *k = malloc((count ? count : 1) * sizeof(Keyed));
    size_t *group = malloc((count ? count : 1) * sizeof(size_t));
    double *grid = malloc((size_t)nl * sizeof(double));
    Job j;
    memset(&j, 0, sizeof j);
    pthread_mutex_init(&j.mu, NULL);
    pthread_t *th = NULL;
    if (!k || !group || !grid) {
        put_err(errmsg, "cv: out of memory");
        goto cleanup;
    }
    for (int l = 0; l < nl; l++) {
        grid[l] = s->lambdas ? s->lambdas[l] : (double)l;
        if (!(grid[l] >= 0) || !isfinite(grid[l])) {
            put_err(errmsg, "cv: lambda %g is not finite and >= 0", grid[l]);
            goto cleanup;
        }
    }
    /* Warm starts run from large λ (low rank, fast) down to small. */
    qsort(grid, (size_t)nl, sizeof(double), dbl_desc);
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &t[q];
        if (x->i < 0 || x->j < 0 || x->k < 0 || x->i >= n || x->j >= n || x->k >= n) {
            put_err(errmsg, "cv: response %zu has an index outside [0, %d)", q, n);
            goto cleanup;
        }
        int a = x->i, b = x->j, c = x->k, sw;
        if (x->kind == TRIPLET_ODD) {
            if (a > b) { sw = a; a = b; b = sw; }
            if (b > c) { sw = b; b = c; c = sw; }
            if (a > b) { sw = a; a = b; b = sw; }
        } else if (b > c) {
            sw = b; b = c; c = sw;
        }
        k[q] = (Keyed){{(int)x->kind, a, b, c}, q};
    }
    qsort(k, count, sizeof(Keyed), keyed_cmp);
    size_t G = 0;
    for (size_t q = 0; q < count; q++) {
        if (q > 0 && keyed_cmp(&k[q - 1], &k[q]) != 0)
            G++;
        group[k[q].rec] = G;
    }
    if (count > 0)
        G++;
    if ((size_t)floor(s->holdout * (double)G + 0.5) < 2 ||
        G - (size_t)floor(s->holdout * (double)G + 0.5) < 2) {
        put_err(errmsg, "cv: %zu distinct triplets are too few to split", G);
        goto cleanup;
    }
    j.n = n;
    j.t = t;
    j.count = count;
    j.group = group;
    j.ngroups = G;
    j.s = s;
    j.grid = grid;
    j.nlambda = nl;
    j.total = nl * s->repeats;
    size_t cells = (size_t)nl * s->repeats;
    j.train = calloc(cells, sizeof(double));
    j.val = calloc(cells, sizeof(double));
    j.rank = calloc(cells, sizeof(double));
    j.status = calloc(cells, 1);
    int nth = s->threads < s->repeats ? s->threads : s->repeats;
    th = calloc((size_t)nth, sizeof(pthread_t));
    if (!j.train || !j.val || !j.rank || !j.status || !th) {
        put_err(errmsg, "cv: out of memory");
        goto cleanup;
    }
    int started = 0;
    for (int q = 1; q < nth; q++)
        if (pthread_create(&th[q], NULL, worker, &j) == 0)
            started = q;
        else
            break;
    worker(&j);
    for (int q = 1; q <= started; q++)
        pthread_join(th[q], NULL);
    if (j.failed) {
        if (j.err && errmsg)
            *errmsg = j.err; /* the failed split's own message, handed over */
        else
            put_err(errmsg, "cv: a split failed");
        if (!errmsg)
            free(j.err);
        j.err = NULL;
        goto cleanup;
    }
    /* Means and sds per λ, reported in ascending λ order. */
    out->nlambda = nl;
    out->repeats = s->repeats;
    out->lambda = malloc((size_t)nl * sizeof(double));
    out->train_mean = malloc((size_t)nl * sizeof(double));
    out->train_sd = malloc((size_t)nl * sizeof(double));
    out->val_mean = malloc((size_t)nl * sizeof(double));
    out->val_sd = malloc((size_t)nl * sizeof(double));
    out->rank_mean = malloc((size_t)nl * sizeof(double));
    out->uncertified = calloc((size_t)nl, sizeof(int));
    out->local = calloc((size_t)nl, sizeof(int));
    if (!out->lambda || !out->train_mean || !out->train_sd || !out->val_mean || !out->val_sd ||
        !out->rank_mean || !out->uncertified || !out->local) {
        put_err(errmsg, "cv: out of memory");
        goto cleanup;
    }
    int R = s->repeats;
    for (int o = 0; o < nl; o++) {
        int l = nl - 1 - o; /* grid is descending */
        double st = 0, sv = 0, sr = 0, qt = 0, qv = 0;
        for (int r = 0; r < R; r++) {
            size_t at = (size_t)r * nl + l;
            st += j.train[at];
            sv += j.val[at];
            sr += j.rank[at];
            if (j.status[at] == GNMDS_LOCAL)
                out->local[o]++;
            else if (j.status[at] != GNMDS_SOLVED)
                out->uncertified[o]++;
        }
        st /= R;
        sv /= R;
        for (int r = 0; r < R; r++) {
            size_t at = (size_t)r * nl + l;
            qt += (j.train[at] - st) * (j.train[at] - st);
            qv += (j.val[at] - sv) * (j.val[at] - sv);
        }
        out->lambda[o] = grid[l];
        out->train_mean[o] = st;
        out->val_mean[o] = sv;
        out->train_sd[o] = R > 1 ? sqrt(qt / (R - 1)) : 0;
        out->val_sd[o] = R > 1 ? sqrt(qv / (R - 1)) : 0;
        out->rank_mean[o] = sr / R;
    }
    out->argmin = 0;
    for (int o = 1; o < nl; o++)
        if (out->val_mean[o] < out->val_mean[out->argmin] - 1e-12)
            out->argmin = o;
    out->rule = s->rule;
    out->threshold = out->val_mean[out->argmin] + out->val_sd[out->argmin] / sqrt((double)R);
    out->best = out->argmin;
    if (s->rule == CV_RULE_ONE_SE) /* the largest λ within one standard error */
        for (int o = nl - 1; o > out->argmin; o--)
            if (out->val_mean[o] <= out->threshold + 1e-12) {
                out->best = o;
                break;
            }
    out->best_lambda = out->lambda[out->best];
    out->at_edge = 0;
    if (nl > 1) {
        if (out->best == 0 || out->argmin == 0)
            out->at_edge = -1;
        else if (out->best == nl - 1 || out->argmin == nl - 1)
            out->at_edge = 1;
    }
    out->solves = j.solves;
    out->unsolved = j.unsolved;
    clock_gettime(CLOCK_MONOTONIC, &t1);
    out->seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    rc = 0;
cleanup:
    if (rc != 0)
        cv_result_free(out);
    pthread_mutex_destroy(&j.mu);
    free(j.err);
    free(j.train);
    free(j.val);
    free(j.rank);
    free(j.status);
    free(th);
    free(k);
    free(group);
    free(grid);
    return rc;
}

const char *cv_rule_name(CvRule r)
{
    return r == CV_RULE_MIN ? "min" : "one_se";
}

int cv_rule_parse(const char *name)
{
    if (!strcmp(name, "one_se") || !strcmp(name, "1se"))
        return CV_RULE_ONE_SE;
    if (!strcmp(name, "min") || !strcmp(name, "argmin"))
        return CV_RULE_MIN;
    return -1;
}

static json_t *iarr(const int *v, int n)
{
    json_t *a = json_array();
    for (int q = 0; q < n; q++)
        json_array_append_new(a, json_integer(v[q]));
    return a;
}

static json_t *arr(const double *v, int n)
{
    json_t *a = json_array();
    for (int q = 0; q < n; q++)
        json_array_append_new(a, json_real(v[q]));
    return a;
}

int cv_write_json(const CvResult *r, const char *path, char **errmsg)
{
    json_t *o = json_object();
    json_object_set_new(o, "lambda", arr(r->lambda, r->nlambda));
    json_object_set_new(o, "training_error_mean", arr(r->train_mean, r->nlambda));
    json_object_set_new(o, "training_error_sd", arr(r->train_sd, r->nlambda));
    json_object_set_new(o, "validation_error_mean", arr(r->val_mean, r->nlambda));
    json_object_set_new(o, "validation_error_sd", arr(r->val_sd, r->nlambda));
    json_object_set_new(o, "rank_mean", arr(r->rank_mean, r->nlambda));
    json_object_set_new(o, "uncertified", iarr(r->uncertified, r->nlambda));
    json_object_set_new(o, "local_lambda0", iarr(r->local, r->nlambda));
    json_object_set_new(o, "best_lambda", json_real(r->best_lambda));
    json_object_set_new(o, "rule", json_string(cv_rule_name(r->rule)));
    json_object_set_new(o, "argmin_lambda", json_real(r->lambda[r->argmin]));
    json_object_set_new(o, "one_se_threshold", json_real(r->threshold));
    json_object_set_new(o, "at_grid_edge", json_string(r->at_edge < 0 ? "low" :
                                                       r->at_edge > 0 ? "high" : "no"));
    json_object_set_new(o, "repeats", json_integer(r->repeats));
    json_object_set_new(o, "solves", json_integer(r->solves));
    json_object_set_new(o, "uncertified_solves", json_integer(r->unsolved));
    json_object_set_new(o, "seconds", json_real(r->seconds));
    json_object_set_new(o, "error_unit", json_string(CV_ERROR_UNIT));
    int rc = json_dump_file(o, path, JSON_INDENT(1) | JSON_REAL_PRECISION(8));
    json_decref(o);
    if (rc != 0) {
        put_err(errmsg, "%s: cannot write JSON", path);
        return -1;
    }
    return 0;
}

int cv_write_png(const CvResult *r, const char *path, char **errmsg)
{
    /* uncertified λ (some split hit a limit) are drawn hollow */
    unsigned char *flag = calloc((size_t)r->nlambda, 1);
    if (!flag) {
        put_err(errmsg, "cv: out of memory");
        return -1;
    }
    int any = 0;
    for (int l = 0; l < r->nlambda; l++)
        any |= flag[l] = r->uncertified && r->uncertified[l] > 0;
    PlotSeries ser[2] = {
        {r->lambda, r->train_mean, r->train_sd, flag, r->nlambda, {37, 99, 235}, "training", 0, 0},
        {r->lambda, r->val_mean, r->val_sd, flag, r->nlambda, {220, 38, 38}, "validation", 0, 0},
    };
    char vl[96], note[160];
    snprintf(vl, sizeof vl, "λ = %g (%s)", r->best_lambda,
             r->rule == CV_RULE_MIN ? "lowest error" : "one-SE rule");
    snprintf(note, sizeof note, "mean ± sd over %d random splits%s%s", r->repeats, any ? "; hollow: not every solve certified" : "",
             r->at_edge ? "; the choice is at the edge of the grid" : "");
    PlotPanel p = plot_default_panel();
    p.title = "Cross-validation of λ";
    p.xlabel = "λ";
    p.ylabel = "error (majority triplets contradicted)";
    p.y_percent = 1;
    p.vline = r->best_lambda;
    p.vline_label = vl;
    p.note = note;
    p.series = ser;
    p.nseries = 2;
    int rc = plot_lines(path, &p, errmsg);
    free(flag);
    return rc;
}
