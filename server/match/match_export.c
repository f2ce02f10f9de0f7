/* match_export.c: from the store's dump of a matching study to the analysis
 * JSON and the trials and operations CSVs. */
#include "match_export.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "csv.h"
#include "xstr.h"

static const char *kind_of(json_t *t)
{
    const char *k = json_string_value(json_object_get(t, "kind"));
    return k ? k : "";
}

static json_t *num_or_null(double v) { return isfinite(v) ? json_real(v) : json_null(); }

/* Copies a JSON array of d numbers into x; 0 or -1. */
static int read_point(json_t *a, int d, double *x)
{
    if (!json_is_array(a) || (int)json_array_size(a) != d)
        return -1;
    for (int i = 0; i < d; i++) {
        json_t *v = json_array_get(a, (size_t)i);
        if (!json_is_number(v))
            return -1;
        x[i] = json_number_value(v);
    }
    return 0;
}

typedef struct {
    int n;
    MatchTrialRec *rec;
    MatchTrialStats *st;
    json_t **src;    /* the dump's trial objects (borrowed) */
    double *points;  /* all coordinates */
    MatchOpRec *ops;
} Records;

static void records_free(Records *r)
{
    free(r->rec);
    free(r->st);
    free(r->src);
    free(r->points);
    free(r->ops);
    memset(r, 0, sizeof *r);
}

/* The task trials of dump as records (their final point NULL if unfinished). */
static int records_build(json_t *dump, int d, Records *r, char **errmsg)
{
    memset(r, 0, sizeof *r);
    json_t *trials = json_object_get(dump, "trials");
    size_t nt = json_array_size(trials), n_ops = 0, i;
    json_t *t;
    json_array_foreach(trials, i, t) n_ops += json_array_size(json_object_get(t, "ops"));
    r->rec = calloc(nt + 1, sizeof *r->rec);
    r->st = calloc(nt + 1, sizeof *r->st);
    r->src = calloc(nt + 1, sizeof *r->src);
    r->points = calloc((3 * nt + n_ops + 1) * (size_t)d, sizeof *r->points);
    r->ops = calloc(n_ops + 1, sizeof *r->ops);
    if (!r->rec || !r->st || !r->src || !r->points || !r->ops) {
        set_err(errmsg, "out of memory");
        records_free(r);
        return -1;
    }
    double *p = r->points;
    MatchOpRec *o = r->ops;
    json_array_foreach(trials, i, t) {
        if (strcmp(kind_of(t), "task"))
            continue;
        MatchTrialRec *tr = &r->rec[r->n];
        tr->participant = (int)json_integer_value(json_object_get(t, "participant"));
        tr->task = (int)json_integer_value(json_object_get(t, "task_idx"));
        tr->condition = (int)json_integer_value(json_object_get(t, "condition"));
        json_t *tm = json_object_get(t, "time_ms");
        tr->time_ms = json_is_integer(tm) ? (double)json_integer_value(tm) : -1;
        tr->rating = (int)json_integer_value(json_object_get(t, "rating"));
        if (read_point(json_object_get(t, "start"), d, p) < 0 ||
            read_point(json_object_get(t, "target"), d, p + d) < 0) {
            set_err(errmsg, "trial %s: start or target is not a point of %d coordinates",
                    json_string_value(json_object_get(t, "id")), d);
            records_free(r);
            return -1;
        }
        tr->start = p;
        tr->target = p + d;
        p += 2 * d;
        if (read_point(json_object_get(t, "final"), d, p) == 0) {
            tr->final = p;
            p += d;
        }
        json_t *ops = json_object_get(t, "ops"), *op;
        size_t k;
        tr->ops = o;
        int64_t started = json_integer_value(json_object_get(t, "started_at"));
        json_array_foreach(ops, k, op) {
            int type = match_op_from_name(json_string_value(json_object_get(op, "type")));
            if (type < 0 || read_point(json_object_get(op, "point"), d, p) < 0) {
                set_err(errmsg, "trial %s: operation %zu is malformed",
                        json_string_value(json_object_get(t, "id")), k);
                records_free(r);
                return -1;
            }
            o->type = (MatchOpType)type;
            o->point = p;
            o->t_ms = (double)(json_integer_value(json_object_get(op, "server_ms")) - started);
            p += d;
            o++;
            tr->n_ops++;
        }
        r->src[r->n++] = t;
    }
    return 0;
}

static const int summary_metrics[] = {MATCH_METRIC_TIME, MATCH_METRIC_SPACE, MATCH_METRIC_PARAM,
                                      MATCH_METRIC_MSE, MATCH_METRIC_CUBEROOT, MATCH_METRIC_RATING,
                                      MATCH_METRIC_GRID_SHARE};
#define N_SUMMARY (int)(sizeof summary_metrics / sizeof summary_metrics[0])

static json_t *test_json(int task, const char *metric, int a, int b, const MatchPairedTest *pt)
{
    json_t *j = json_pack("{s:o, s:s, s:i, s:i, s:i, s:i, s:b}", "task",
                          task < 0 ? json_null() : json_integer(task), "metric", metric, "a", a,
                          "b", b, "n", pt->n, "n_nonzero", pt->n_nonzero, "exact", pt->exact);
    if (!j)
        return NULL;
    json_object_set_new(j, "mean_a", num_or_null(pt->mean_a));
    json_object_set_new(j, "mean_b", num_or_null(pt->mean_b));
    json_object_set_new(j, "mean_diff", num_or_null(pt->mean_diff));
    json_object_set_new(j, "t", num_or_null(pt->t));
    json_object_set_new(j, "df", num_or_null(pt->df));
    json_object_set_new(j, "p_t", num_or_null(pt->p_t));
    json_object_set_new(j, "w_plus", num_or_null(pt->w_plus));
    json_object_set_new(j, "p_w", num_or_null(pt->p_w));
    return j;
}

int match_analysis_json(const MatchMetricSpace *sp, json_t *dump, int curves, json_t **out,
                        char **errmsg)
{
    *out = NULL;
    int d = (int)json_integer_value(json_object_get(dump, "dims"));
    if (d < 1 || d != sp->dims) {
        set_err(errmsg, "the study has %d dimensions but the space %d", d, sp->dims);
        return -1;
    }
    Records r;
    if (records_build(dump, d, &r, errmsg) < 0)
        return -1;
    int rc = -1;
    json_t *root = NULL;
    if (match_trial_stats(sp, r.rec, r.n, r.st, errmsg) < 0)
        goto cleanup;
    root = json_pack("{s:i, s:O, s:O, s:[], s:[], s:[], s:[]}", "dims", d, "conditions",
                     json_object_get(dump, "conditions"), "tasks", json_object_get(dump, "tasks"),
                     "trials", "summary", "tests", "grid_use");
    if (!root)
        goto oom;
    json_t *jt = json_object_get(root, "trials");
    for (int i = 0; i < r.n; i++) {
        json_t *t = json_deep_copy(r.src[i]);
        if (!t)
            goto oom;
        json_object_del(t, "ops");
        for (int m = 0; m < MATCH_METRICS; m++)
            if (m != MATCH_METRIC_RATING) /* the dump's integer rating stays */
                json_object_set_new(t, match_metric_name(m),
                                num_or_null(match_metric_value(&r.rec[i], &r.st[i], m)));
        for (int k = 0; k < MATCH_OP_TYPES; k++) {
            char key[16];
            snprintf(key, sizeof key, "n_%s", match_op_name((MatchOpType)k));
            json_object_set_new(t, key, json_integer(r.st[i].n_ops[k]));
        }
        json_array_append_new(jt, t);
    }
    json_t *conds = json_object_get(dump, "conditions");
    int nc = (int)json_array_size(conds), ntask = (int)json_array_size(json_object_get(dump, "tasks"));
    int cond_ids[2] = {0, 0};
    for (int c = 0; c < nc && c < 2; c++)
        cond_ids[c] = (int)json_integer_value(json_object_get(json_array_get(conds, (size_t)c), "condition"));
    json_t *js = json_object_get(root, "summary"), *jtests = json_object_get(root, "tests");
    for (int task = -1; task < ntask; task++) {
        for (int c = 0; c < nc && c < 2; c++)
            for (int m = 0; m < N_SUMMARY; m++) {
                MatchSummary s = match_summary(r.rec, r.st, r.n, task, cond_ids[c], summary_metrics[m]);
                json_t *e = json_pack("{s:o, s:i, s:s, s:i}", "task",
                                      task < 0 ? json_null() : json_integer(task), "condition",
                                      cond_ids[c], "metric", match_metric_name(summary_metrics[m]),
                                      "n", s.n);
                if (!e)
                    goto oom;
                json_object_set_new(e, "mean", num_or_null(s.mean));
                json_object_set_new(e, "sd", num_or_null(s.sd));
                json_object_set_new(e, "se", num_or_null(s.se));
                json_array_append_new(js, e);
            }
        if (nc == 2)
            for (int m = 0; m < N_SUMMARY; m++) {
                if (summary_metrics[m] == MATCH_METRIC_GRID_SHARE)
                    continue; /* the sliders-only condition has no grid */
                MatchPairedTest pt;
                match_compare(r.rec, r.st, r.n, task, cond_ids[0], cond_ids[1], summary_metrics[m], &pt);
                json_t *e = test_json(task, match_metric_name(summary_metrics[m]), cond_ids[0],
                                      cond_ids[1], &pt);
                if (!e)
                    goto oom;
                json_array_append_new(jtests, e);
            }
        /* Fig. 12: grid vs slider operations of each participant in condition 1. */
        double *g = malloc(((size_t)r.n + 1) * sizeof *g), *sl = malloc(((size_t)r.n + 1) * sizeof *sl);
        int k = 0;
        if (!g || !sl) {
            free(g);
            free(sl);
            goto oom;
        }
        double share = 0;
        int n_share = 0;
        for (int i = 0; i < r.n; i++) {
            if (r.rec[i].condition != 1 /* grid + sliders */ || (task >= 0 && r.rec[i].task != task) ||
                !r.rec[i].final)
                continue;
            g[k] = r.st[i].n_ops[MATCH_OP_GRID];
            sl[k] = r.st[i].n_ops[MATCH_OP_SLIDER];
            k++;
            if (isfinite(r.st[i].grid_share)) {
                share += r.st[i].grid_share;
                n_share++;
            }
        }
        MatchPairedTest pt;
        match_paired_test(g, sl, k, &pt);
        free(g);
        free(sl);
        json_t *e = test_json(task, "grid_vs_slider_ops", 0, 0, &pt);
        if (!e)
            goto oom;
        json_object_del(e, "a");
        json_object_del(e, "b");
        json_object_set_new(e, "mean_share", n_share ? json_real(share / n_share) : json_null());
        json_array_append_new(json_object_get(root, "grid_use"), e);
    }
    if (curves) {
        json_t *jc = json_array();
        if (!jc || json_object_set_new(root, "curves", jc) < 0)
            goto oom;
        MatchMetricSpace cheap = *sp; /* curves == 1: distances in the space only */
        if (curves == 1)
            cheap.render = NULL;
        for (int i = 0; i < r.n; i++) {
            MatchCurvePoint *c;
            int nc2;
            if (match_error_curve(&cheap, &r.rec[i], &c, &nc2, errmsg) < 0)
                goto cleanup;
            json_t *ts = json_array(), *ds = json_array(), *cs = json_array();
            for (int k2 = 0; k2 < nc2; k2++) {
                json_array_append_new(ts, json_real(c[k2].t_s));
                json_array_append_new(ds, num_or_null(c[k2].space_dist));
                json_array_append_new(cs, num_or_null(c[k2].cuberoot));
            }
            free(c);
            json_t *e = json_pack("{s:i, s:i, s:i, s:O, s:o, s:o, s:o}", "participant",
                                  r.rec[i].participant, "task", r.rec[i].task, "condition",
                                  r.rec[i].condition, "id", json_object_get(r.src[i], "id"), "t_s",
                                  ts, "space_dist", ds, "cuberoot", cs);
            if (!e)
                goto oom;
            json_array_append_new(jc, e);
        }
    }
    rc = 0;
    goto cleanup;
oom:
    set_err(errmsg, "out of memory");
cleanup:
    records_free(&r);
    if (rc < 0)
        json_decref(root);
    else
        *out = root;
    return rc;
}

/* Numbers at full precision (%.17g round-trips a double), so that the
 * exported points and client times are exactly those recorded. */
static void csv_real(Buf *b, double v, int first)
{
    if (!first)
        buf_puts(b, ",");
    if (isfinite(v))
        buf_printf(b, "%.17g", v);
}

static void csv_point(Buf *b, json_t *a)
{
    Buf p = {0};
    size_t i;
    json_t *v;
    json_array_foreach(a, i, v) buf_printf(&p, "%s%.17g", i ? " " : "", json_number_value(v));
    size_t len;
    char *s = buf_take(&p, &len);
    csv_field(b, s ? s : "", 0);
    free(s);
}

static void csv_json(Buf *b, json_t *v, int first)
{
    if (json_is_integer(v))
        csv_int(b, json_integer_value(v), first);
    else if (json_is_number(v))
        csv_real(b, json_number_value(v), first);
    else if (json_is_string(v))
        csv_field(b, json_string_value(v), first);
    else
        csv_field(b, NULL, first);
}

static int finish_csv(Buf *b, char **csv, size_t *len, char **errmsg)
{
    *csv = buf_take(b, len);
    if (!*csv) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    return 0;
}

int match_trials_csv(json_t *analysis, char **csv, size_t *len, char **errmsg)
{
    static const char *const cols[] = {
        "participant", "worker_id", "session", "outcome", "id", "idx", "task", "task_idx",
        "condition", "started_at", "finished_at", "time_s", "space_dist", "param_mse",
        "image_mse", "cuberoot", "n_grid", "n_slider", "n_undo", "n_redo", "grid_share",
        "rating", "target_stimulus"};
    const int n_cols = (int)(sizeof cols / sizeof cols[0]);
    Buf b = {0};
    for (int c = 0; c < n_cols; c++)
        csv_field(&b, cols[c], c == 0);
    csv_field(&b, "start", 0);
    csv_field(&b, "target", 0);
    csv_field(&b, "final", 0);
    csv_end(&b);
    size_t i;
    json_t *t;
    json_array_foreach(json_object_get(analysis, "trials"), i, t) {
        for (int c = 0; c < n_cols; c++)
            csv_json(&b, json_object_get(t, cols[c]), c == 0);
        csv_point(&b, json_object_get(t, "start"));
        csv_point(&b, json_object_get(t, "target"));
        csv_point(&b, json_object_get(t, "final"));
        csv_end(&b);
    }
    return finish_csv(&b, csv, len, errmsg);
}

int match_ops_csv(json_t *dump, char **csv, size_t *len, char **errmsg)
{
    int d = (int)json_integer_value(json_object_get(dump, "dims"));
    Buf b = {0};
    static const char *const head[] = {"participant", "worker_id", "trial", "idx", "kind",
                                       "task", "condition", "seq", "type", "axis", "col",
                                       "step", "client_ms", "server_ms", "t_ms"};
    for (int c = 0; c < 15; c++)
        csv_field(&b, head[c], c == 0);
    for (int k = 0; k < d; k++) {
        char name[16];
        snprintf(name, sizeof name, "x%d", k);
        csv_field(&b, name, 0);
    }
    csv_end(&b);
    size_t i, k;
    json_t *t, *op;
    json_array_foreach(json_object_get(dump, "trials"), i, t) {
        int64_t started = json_integer_value(json_object_get(t, "started_at"));
        json_array_foreach(json_object_get(t, "ops"), k, op) {
            csv_json(&b, json_object_get(t, "participant"), 1);
            csv_json(&b, json_object_get(t, "worker_id"), 0);
            csv_json(&b, json_object_get(t, "id"), 0);
            csv_json(&b, json_object_get(t, "idx"), 0);
            csv_json(&b, json_object_get(t, "kind"), 0);
            csv_json(&b, json_object_get(t, "task"), 0);
            csv_json(&b, json_object_get(t, "condition"), 0);
            static const char *const ok[] = {"seq", "type", "axis", "col", "step", "client_ms",
                                             "server_ms"};
            for (int c = 0; c < 7; c++)
                csv_json(&b, json_object_get(op, ok[c]), 0);
            csv_int(&b, json_integer_value(json_object_get(op, "server_ms")) - started, 0);
            json_t *pt = json_object_get(op, "point");
            for (int x = 0; x < d; x++)
                csv_real(&b, json_number_value(json_array_get(pt, (size_t)x)), 0);
            csv_end(&b);
        }
    }
    return finish_csv(&b, csv, len, errmsg);
}
