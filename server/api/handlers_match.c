/* handlers_match.c: the matching study's endpoints (paper §7.2):
 * participant sessions under /api/v1/match/sessions, and the admin analysis
 * and exports. Input is checked here; the protocol is in match_store.c. The
 * protocol and the shapes are in server/README.md ("Matching study"). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "access.h"
#include "handlers.h"
#include "log.h"
#include "match_app.h"
#include "match_export.h"
#include "util.h"

#define MAX_OPS_PER_REQUEST 200

static MatchApp *app_of(Request *r) { return r->app->match; }

static enum MHD_Result not_matching(Request *r)
{
    return http_reply_error(r, ERR_NOT_FOUND, "this server does not run a matching study");
}

/* The study behind a participant's request, or NULL after replying (no
 * matching study here, or a session token that cannot be one). */
static MatchApp *session_app(Request *r, enum MHD_Result *ret)
{
    MatchApp *m = app_of(r);
    if (!m)
        *ret = not_matching(r);
    else if (!plausible_token(r->param))
        *ret = http_reply_error(r, ERR_UNKNOWN_SESSION, NULL);
    else
        return m;
    return NULL;
}

static enum MHD_Result reply(Request *r, ErrCode code, json_t *j, char *err, unsigned ok_status)
{
    enum MHD_Result ret = code == ERR_NONE ? http_reply_json(r, ok_status, j)
                                           : http_reply_error(r, code, err);
    free(err);
    return ret;
}

enum MHD_Result handle_match_start(Request *r)
{
    MatchApp *m = app_of(r);
    if (!m)
        return not_matching(r);
    enum MHD_Result ret;
    json_t *body = http_json_body(r, &ret), *out = NULL;
    if (!body)
        return ret;
    SessionStart in;
    SessionStartBuf buf;
    if (session_start_parse(r, body, &in, &buf, &ret) == 0) {
        char *err = NULL;
        ErrCode code = match_session_start(m->store, &in, now_ms(), &out, &err);
        int resumed = code == ERR_NONE && json_is_true(json_object_get(out, "resumed"));
        if (code != ERR_NONE || resumed)
            access_session_release(r->app->access, buf.addr_key); /* only new sessions count */
        if (code == ERR_NONE)
            LOG(LOG_INFO, "matching session %s for worker %s", resumed ? "resumed" : "started",
                in.worker_id);
        ret = reply(r, code, out, err, resumed ? MHD_HTTP_OK : MHD_HTTP_CREATED);
    }
    json_decref(body);
    return ret;
}

enum MHD_Result handle_match_state(Request *r)
{
    enum MHD_Result ret;
    MatchApp *m = session_app(r, &ret);
    if (!m)
        return ret;
    json_t *out = NULL;
    char *err = NULL;
    ErrCode code = match_session_state(m->store, r->param, now_ms(), &out, &err);
    return reply(r, code, out, err, MHD_HTTP_OK);
}

enum MHD_Result handle_match_intro(Request *r)
{
    enum MHD_Result ret;
    MatchApp *m = session_app(r, &ret);
    if (!m)
        return ret;
    json_t *body = http_json_body(r, &ret), *out = NULL; /* {}: the rule of every POST */
    if (!body)
        return ret;
    json_decref(body);
    char *err = NULL;
    ErrCode code = match_session_intro(m->store, r->param, now_ms(), &out, &err);
    return reply(r, code, out, err, MHD_HTTP_OK);
}

/* GET /api/v1/study on a matching study: what the page shows before the
 * consent (study.consent_file, study.contact) and whether this worker would
 * be turned away as a repeat worker. worker and assignment are checked ids or
 * NULL. */
enum MHD_Result handle_match_study_info(Request *r, const char *worker, const char *assignment)
{
    MatchApp *m = app_of(r);
    const StudyConfig *st = &r->app->cfg->study;
    int taken = 0;
    char *err = NULL;
    if (match_store_taken_part(m->store, worker, assignment, &taken, &err) < 0)
        return http_reply_internal(r, err);
    const MatchConfig *mc = m->plan->mc;
    json_t *o = json_pack("{s:s, s:s, s:o, s:i, s:b, s:b}", "kind", "matching", "contact",
                          st->contact, "consent_html",
                          st->consent_html ? json_string(st->consent_html) : json_null(), "trials",
                          mc->n_tasks * mc->n_conditions, "accepting", 1, "taken_part", taken);
    return o ? http_reply_json(r, MHD_HTTP_OK, o) : http_reply_error(r, ERR_INTERNAL, "out of memory");
}

/* A point: an array of exactly dims finite numbers into x. */
static int get_point(json_t *v, int dims, double *x)
{
    if (!json_is_array(v) || (int)json_array_size(v) != dims)
        return -1;
    for (int i = 0; i < dims; i++) {
        json_t *c = json_array_get(v, (size_t)i);
        if (!json_is_number(c) || !isfinite(json_number_value(c)) ||
            fabs(json_number_value(c)) > 1e9)
            return -1;
        x[i] = json_number_value(c);
    }
    return 0;
}

static int get_trial_id(json_t *body, const char **out)
{
    json_t *t = json_object_get(body, "trial_id");
    if (!json_is_string(t) || json_string_length(t) < 1 || json_string_length(t) > 64 ||
        strlen(json_string_value(t)) != json_string_length(t))
        return -1;
    *out = json_string_value(t);
    return 0;
}

/* An optional integer in [lo, hi]: -1 when absent or null; -2 when invalid. */
static int opt_int(json_t *o, const char *key, int lo, int hi)
{
    json_t *v = json_object_get(o, key);
    if (!v || json_is_null(v))
        return -1;
    if (!json_is_integer(v) || json_integer_value(v) < lo || json_integer_value(v) > hi)
        return -2;
    return (int)json_integer_value(v);
}

enum MHD_Result handle_match_ops(Request *r)
{
    enum MHD_Result ret;
    MatchApp *m = session_app(r, &ret);
    if (!m)
        return ret;
    json_t *body = http_json_body(r, &ret), *out = NULL;
    if (!body)
        return ret;
    int dims = m->plan->dims;
    MatchOpIn *ops = NULL;
    double *pts = NULL;
    char msg[200];
    const char *trial;
    json_t *arr = json_object_get(body, "ops");
    size_t n = json_array_size(arr);
    if (get_trial_id(body, &trial) < 0) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, "trial_id must be the trial's id (a string)");
        goto cleanup;
    }
    if (!json_is_array(arr) || n < 1 || n > MAX_OPS_PER_REQUEST) {
        snprintf(msg, sizeof msg, "ops must be an array of 1-%d operations", MAX_OPS_PER_REQUEST);
        ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
        goto cleanup;
    }
    ops = calloc(n, sizeof *ops);
    pts = calloc(n * (size_t)dims, sizeof *pts);
    if (!ops || !pts) {
        ret = http_reply_error(r, ERR_INTERNAL, "out of memory");
        goto cleanup;
    }
    for (size_t i = 0; i < n; i++) {
        json_t *o = json_array_get(arr, i);
        MatchOpIn *op = &ops[i];
        const char *bad = NULL;
        json_t *seq = json_object_get(o, "seq"), *cm = json_object_get(o, "client_ms");
        json_t *st = json_object_get(o, "step");
        if (!json_is_object(o))
            bad = "must be an object {seq, type, point, client_ms, axis?, col?, step?}";
        else if (!json_is_integer(seq) || json_integer_value(seq) < 0 ||
                 json_integer_value(seq) > 1000000)
            bad = "seq must be an integer 0-1000000";
        else if ((op->type = match_op_from_name(json_string_value(json_object_get(o, "type")))) < 0)
            bad = "type must be one of grid, slider, undo, redo";
        else if (get_point(json_object_get(o, "point"), dims, pts + i * (size_t)dims) < 0)
            bad = "point must be the current point after the operation (an array of the space's "
                  "dimensions, finite numbers)";
        else if (!json_is_number(cm) || !(json_number_value(cm) >= 0) ||
                 !(json_number_value(cm) < 1e15))
            bad = "client_ms must be the client's time in ms (a number >= 0)";
        else if ((op->axis = opt_int(o, "axis", 0, dims - 1)) == -2)
            bad = "axis must be an axis 0..dims-1";
        else if ((op->col = opt_int(o, "col", 0, 1000)) == -2)
            bad = "col must be a grid column 0-1000";
        else if (st && !json_is_null(st) &&
                 (!json_is_number(st) || !isfinite(json_number_value(st))))
            bad = "step must be a number";
        else if ((op->type == MATCH_OP_GRID || op->type == MATCH_OP_SLIDER) && op->axis < 0)
            bad = "grid and slider operations need their axis";
        if (bad) {
            snprintf(msg, sizeof msg, "ops[%zu]: %s", i, bad);
            ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            goto cleanup;
        }
        op->seq = (int)json_integer_value(seq);
        op->point = pts + i * (size_t)dims;
        op->n_point = dims;
        op->client_ms = json_number_value(cm);
        op->step = st && json_is_number(st) ? json_number_value(st) : NAN;
        if (i > 0 && op->seq != ops[i - 1].seq + 1) {
            snprintf(msg, sizeof msg, "ops[%zu]: seq must follow ops[%zu].seq", i, i - 1);
            ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            goto cleanup;
        }
    }
    char *err = NULL;
    ErrCode code = match_session_ops(m->store, r->param, trial, ops, (int)n, now_ms(), &out, &err);
    ret = reply(r, code, out, err, MHD_HTTP_OK);
cleanup:
    free(ops);
    free(pts);
    json_decref(body);
    return ret;
}

enum MHD_Result handle_match_finish(Request *r)
{
    enum MHD_Result ret;
    MatchApp *m = session_app(r, &ret);
    if (!m)
        return ret;
    json_t *body = http_json_body(r, &ret), *out = NULL;
    if (!body)
        return ret;
    const char *trial;
    double x[MATCH_MAX_DIMS];
    json_t *p = json_object_get(body, "point"), *cm = json_object_get(body, "client_ms");
    if (get_trial_id(body, &trial) < 0)
        ret = http_reply_error(r, ERR_BAD_REQUEST, "trial_id must be the trial's id (a string)");
    else if (p && !json_is_null(p) && get_point(p, m->plan->dims, x) < 0)
        ret = http_reply_error(r, ERR_BAD_REQUEST,
                               "point must be the final point (an array of the space's dimensions)");
    else if (cm && !json_is_null(cm) && (!json_is_number(cm) || !(json_number_value(cm) >= 0)))
        ret = http_reply_error(r, ERR_BAD_REQUEST, "client_ms must be a number >= 0");
    else {
        char *err = NULL;
        int has_p = p && !json_is_null(p);
        ErrCode code = match_session_finish(m->store, r->param, trial, has_p ? x : NULL,
                                            has_p ? m->plan->dims : 0,
                                            json_is_number(cm) ? json_number_value(cm) : NAN,
                                            now_ms(), &out, &err);
        ret = reply(r, code, out, err, MHD_HTTP_OK);
    }
    json_decref(body);
    return ret;
}

enum MHD_Result handle_match_rating(Request *r)
{
    enum MHD_Result ret;
    MatchApp *m = session_app(r, &ret);
    if (!m)
        return ret;
    json_t *body = http_json_body(r, &ret), *out = NULL;
    if (!body)
        return ret;
    const char *trial;
    int rating = opt_int(body, "rating", 1, 5);
    if (get_trial_id(body, &trial) < 0)
        ret = http_reply_error(r, ERR_BAD_REQUEST, "trial_id must be the trial's id (a string)");
    else if (rating < 1)
        ret = http_reply_error(r, ERR_BAD_REQUEST, "rating must be an integer 1-5");
    else {
        char *err = NULL;
        ErrCode code = match_session_rate(m->store, r->param, trial, rating, now_ms(), &out, &err);
        ret = reply(r, code, out, err, MHD_HTTP_OK);
    }
    json_decref(body);
    return ret;
}

/* ---- admin ---- */

/* ?curves=0 none, =space distances only, otherwise (default) with the cube-root error. */
static int curves_mode(Request *r)
{
    const char *v = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "curves");
    return !v ? 2 : !strcmp(v, "0") ? 0 : !strcmp(v, "space") ? 1 : 2;
}

/* The dump and, if analysis is not NULL, the analysis; replies itself on failure. */
static int load(Request *r, json_t **dump, json_t **analysis, int curves, enum MHD_Result *ret)
{
    MatchApp *m = app_of(r);
    char *err = NULL;
    if (analysis)
        *analysis = NULL;
    if (match_store_dump(m->store, dump, &err) < 0 ||
        (analysis && match_analysis_json(&m->metric, *dump, curves, analysis, &err) < 0)) {
        *ret = http_reply_internal(r, err);
        json_decref(*dump);
        *dump = NULL;
        return -1;
    }
    return 0;
}

enum MHD_Result handle_match_analysis(Request *r)
{
    if (!app_of(r))
        return not_matching(r);
    json_t *dump, *an;
    enum MHD_Result ret;
    if (load(r, &dump, &an, curves_mode(r), &ret) < 0)
        return ret;
    json_decref(dump);
    return http_reply_json(r, MHD_HTTP_OK, an);
}

enum MHD_Result handle_match_export_json(Request *r)
{
    if (!app_of(r))
        return not_matching(r);
    json_t *dump, *an;
    enum MHD_Result ret;
    if (load(r, &dump, &an, 2, &ret) < 0)
        return ret;
    /* The raw record (every trial with its operations) and the analysis. */
    json_t *body = json_pack("{s:o, s:o}", "study", dump, "analysis", an);
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    json_decref(body);
    if (!text)
        return http_reply_error(r, ERR_INTERNAL, "out of memory");
    ret = http_reply_bytes(r, MHD_HTTP_OK, "application/json", text, strlen(text), "match.json");
    free(text);
    return ret;
}

static enum MHD_Result csv_reply(Request *r, int ops)
{
    if (!app_of(r))
        return not_matching(r);
    json_t *dump, *an = NULL;
    enum MHD_Result ret;
    if (load(r, &dump, ops ? NULL : &an, 0, &ret) < 0)
        return ret;
    char *csv = NULL, *err = NULL;
    size_t len = 0;
    int rc = ops ? match_ops_csv(dump, &csv, &len, &err) : match_trials_csv(an, &csv, &len, &err);
    json_decref(dump);
    json_decref(an);
    if (rc < 0) {
        return http_reply_internal(r, err);
    }
    ret = http_reply_bytes(r, MHD_HTTP_OK, "text/csv; charset=utf-8", csv, len,
                           ops ? "match_ops.csv" : "match_trials.csv");
    free(csv);
    return ret;
}

enum MHD_Result handle_match_export_trials(Request *r) { return csv_reply(r, 0); }
enum MHD_Result handle_match_export_ops(Request *r) { return csv_reply(r, 1); }
