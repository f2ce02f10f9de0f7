/* exports.c: responses JSON, participants CSV, MTurk assignments CSV and
 * embedding CSV, built from the store's admin views. */
#include "exports.h"

#include <stdlib.h>
#include <string.h>

#include "csv.h"
#include "monitor.h"
#include "mturk.h"
#include "store_internal.h"

/* Columns of the responses export holding integers. */
static int numeric_column(const char *name)
{
    static const char *const cols[] = {"session", "batch", "trial_index", "rt_ms", "rejected",
                                       "repeat_of", "correct", "server_rt_ms", NULL};
    for (const char *const *c = cols; *c; c++)
        if (!strcmp(*c, name))
            return 1;
    return 0;
}

static json_t *typed(const char *v, int numeric)
{
    if (!v || !*v)
        return json_null();
    if (numeric) {
        char *end = NULL;
        long long n = strtoll(v, &end, 10);
        if (end && !*end)
            return json_integer((json_int_t)n);
    }
    return json_string(v);
}

static int finish(Buf *b, char **body, size_t *len, char **errmsg)
{
    *body = buf_take(b, len);
    if (!*body) {
        set_err(errmsg, "export: out of memory");
        return -1;
    }
    return 0;
}

int exports_responses_json(Store *s, int cleaned, char **body, size_t *len, char **errmsg)
{
    char *csv = NULL, *err = NULL;
    size_t csv_len = 0;
    CsvReader r;
    json_t *columns = json_array(), *rows = json_array(), *root = NULL;
    int ret = -1, rc, ncol = 0;
    *body = NULL;
    csv_reader_init(&r, "");
    if (!columns || !rows)
        goto oom;
    if (store_export_csv(s, cleaned, &csv, &csv_len, errmsg) < 0)
        goto cleanup;
    csv_reader_init(&r, csv);
    if ((rc = csv_next(&r, &err)) <= 0) {
        set_err(errmsg, "export: %s", rc < 0 ? err : "no header");
        goto cleanup;
    }
    ncol = r.n_fields;
    for (int i = 0; i < ncol; i++)
        json_array_append_new(columns, json_string(r.fields[i]));
    while ((rc = csv_next(&r, &err)) == 1) {
        json_t *o = json_object();
        if (!o)
            goto oom;
        for (int i = 0; i < ncol; i++) {
            const char *name = json_string_value(json_array_get(columns, (size_t)i));
            json_object_set_new(o, name, typed(i < r.n_fields ? r.fields[i] : NULL,
                                               numeric_column(name)));
        }
        json_array_append_new(rows, o);
    }
    if (rc < 0) {
        set_err(errmsg, "export: %s", err);
        goto cleanup;
    }
    root = json_pack("{s:s, s:b, s:I, s:O, s:O}", "experiment", s->cfg->name, "cleaned", cleaned,
                     "count", (json_int_t)json_array_size(rows), "columns", columns, "responses",
                     rows);
    if (!root)
        goto oom;
    *body = json_dumps(root, JSON_COMPACT | JSON_ENSURE_ASCII);
    if (!*body)
        goto oom;
    *len = strlen(*body);
    ret = 0;
    goto cleanup;
oom:
    set_err(errmsg, "export: out of memory");
cleanup:
    json_decref(root);
    json_decref(columns);
    json_decref(rows);
    csv_reader_free(&r);
    free(csv);
    free(err);
    return ret;
}

static const char *str_at(json_t *o, const char *key)
{
    return json_string_value(json_object_get(o, key));
}

static void csv_json(Buf *b, json_t *v, int first)
{
    if (json_is_string(v))
        csv_field(b, json_string_value(v), first);
    else if (json_is_integer(v))
        csv_int(b, json_integer_value(v), first);
    else if (json_is_real(v))
        csv_num(b, json_real_value(v), first);
    else if (json_is_boolean(v))
        csv_field(b, json_is_true(v) ? "true" : "false", first);
    else
        csv_field(b, NULL, first);
}

/* The worker-facing reason of a rejection under the fair rule (what the
 * platform shows the worker), replacing mturk_decide's consistency text. */
static void fair_reason(json_t *p, char **reason)
{
    const char *rule = str_at(p, "screening_rule"), *by = str_at(p, "decided_by");
    if (!*reason || !rule || strcmp(rule, "fair") || !by)
        return;
    const char *text = !strcmp(by, "agreement")
                           ? "Your answers did not agree with how other people see these pictures "
                             "any better than random clicking would."
                       : !strcmp(by, "repeats")
                           ? "Your answers to repeated comparisons changed more often than an "
                             "attentive worker's do on those comparisons."
                       : !strcmp(by, "positions")
                           ? "Your answers picked the same places on the screen far more often "
                             "than the pictures, shown in a random order each time, explain."
                           : NULL;
    if (text) {
        free(*reason);
        *reason = strdup(text);
    }
}

int exports_participants_csv(Store *s, int64_t now, char **body, size_t *len, char **errmsg)
{
    static const char *const cols[] = {
        "session", "worker_id", "assignment_id", "hit_id", "state", "outcome", "reason",
        "training_errors", "training_trials", "validation_consistency", "answered", "trials",
        "started_at", "last_active_at", "finished_at", "duration_s", "completion_code",
        "screening_rule", "decided_by", "statistic", "threshold", "flagged", NULL};
    json_t *reply = NULL, *p;
    size_t i;
    Buf b = {0};
    if (monitor_participants_json(s, now, &reply, errmsg) < 0)
        return -1;
    for (int c = 0; cols[c]; c++)
        csv_field(&b, cols[c], c == 0);
    csv_end(&b);
    json_array_foreach(json_object_get(reply, "participants"), i, p)
    {
        for (int c = 0; cols[c]; c++)
            csv_json(&b, json_object_get(p, cols[c]), c == 0);
        csv_end(&b);
    }
    json_decref(reply);
    return finish(&b, body, len, errmsg);
}

int exports_reject_mask(const char *spec)
{
    if (!spec || !*spec)
        return MTURK_REJECT_VALIDATION;
    if (!strcmp(spec, "none"))
        return 0;
    int mask = 0;
    const char *p = spec;
    while (*p) {
        size_t n = strcspn(p, ",");
        if (n == 10 && !strncmp(p, "validation", 10))
            mask |= MTURK_REJECT_VALIDATION;
        else if (n == 8 && !strncmp(p, "training", 8))
            mask |= MTURK_REJECT_TRAINING;
        else
            return -1;
        p += n;
        if (*p == ',')
            p++;
    }
    return mask;
}

int exports_assignments_csv(Store *s, int64_t now, int reject_mask, char **body, size_t *len,
                            char **errmsg)
{
    const ProtocolConfig *pc = &s->cfg->protocol;
    json_t *reply = NULL, *p;
    size_t i;
    Buf b = {0};
    if (monitor_participants_json(s, now, &reply, errmsg) < 0)
        return -1;
    /* The column names of MTurk's batch results file; the upload matches rows
     * by AssignmentId and reads Approve ("x") or Reject (the reason). */
    buf_puts(&b, "HITId,AssignmentId,WorkerId,Approve,Reject\r\n");
    json_array_foreach(json_object_get(reply, "participants"), i, p)
    {
        json_t *vc = json_object_get(p, "validation_consistency");
        char *reason = NULL;
        const char *state = str_at(p, "state"), *platform = str_at(p, "platform");
        if (platform && strcmp(platform, "mturk"))
            continue; /* MTurk rows only (Prolific has exports_prolific_csv) */
        MturkDecision d = mturk_decide(
            state && !strcmp(state, "done") ? str_at(p, "outcome") : state,
            str_at(p, "assignment_id"), reject_mask,
            (int)json_integer_value(json_object_get(p, "training_errors")),
            pc->training_max_errors, json_is_number(vc) ? json_number_value(vc) : -1,
            pc->validation_min_consistency, &reason);
        fair_reason(p, &reason);
        if (d != MTURK_SKIP) {
            csv_field(&b, str_at(p, "hit_id"), 1);
            csv_field(&b, str_at(p, "assignment_id"), 0);
            csv_field(&b, str_at(p, "worker_id"), 0);
            csv_field(&b, d == MTURK_APPROVE ? "x" : "", 0);
            csv_field(&b, d == MTURK_REJECT ? reason : "", 0);
            csv_end(&b);
        }
        free(reason);
    }
    json_decref(reply);
    return finish(&b, body, len, errmsg);
}

int exports_prolific_csv(Store *s, int64_t now, int reject_mask, char **body, size_t *len,
                         char **errmsg)
{
    const ProtocolConfig *pc = &s->cfg->protocol;
    json_t *reply = NULL, *p;
    size_t i;
    Buf b = {0};
    if (monitor_participants_json(s, now, &reply, errmsg) < 0)
        return -1;
    /* One row per finished Prolific submission. participant_id and
     * submission_id are Prolific's PROLIFIC_PID and SESSION_ID; action is
     * APPROVE, REJECT (with the reason to send) or SCREENED_OUT (failed the
     * practice: paid through the screened-out code, neither approved nor
     * rejected). The APPROVE ids, pasted into Prolific's bulk approve, approve
     * them all. */
    buf_puts(&b, "participant_id,submission_id,study_id,outcome,completion_code,action,reason\r\n");
    json_array_foreach(json_object_get(reply, "participants"), i, p)
    {
        const char *platform = str_at(p, "platform"), *state = str_at(p, "state");
        const char *outcome = str_at(p, "outcome");
        if (!platform || strcmp(platform, "prolific") || !state || strcmp(state, "done") || !outcome ||
            !strcmp(outcome, "abandoned"))
            continue;
        json_t *vc = json_object_get(p, "validation_consistency");
        char *reason = NULL;
        const char *action = "SCREENED_OUT";
        if (strcmp(outcome, "rejected_training")) {
            /* mturk_decide needs an id; a Prolific session always has its PID. */
            MturkDecision d = mturk_decide(
                outcome, str_at(p, "worker_id"), reject_mask,
                (int)json_integer_value(json_object_get(p, "training_errors")),
                pc->training_max_errors, json_is_number(vc) ? json_number_value(vc) : -1,
                pc->validation_min_consistency, &reason);
            fair_reason(p, &reason);
            action = d == MTURK_REJECT ? "REJECT" : "APPROVE";
        }
        const char *code = !strcmp(outcome, "rejected_training") && s->cfg->prolific.screened_out_code[0]
                               ? s->cfg->prolific.screened_out_code
                           : strcmp(outcome, "rejected_training") && s->cfg->prolific.completed_code[0]
                               ? s->cfg->prolific.completed_code
                               : str_at(p, "completion_code");
        csv_field(&b, str_at(p, "worker_id"), 1);
        csv_field(&b, str_at(p, "assignment_id"), 0);
        csv_field(&b, str_at(p, "hit_id"), 0);
        csv_field(&b, outcome, 0);
        csv_field(&b, code, 0);
        csv_field(&b, action, 0);
        csv_field(&b, reason ? reason : "", 0);
        csv_end(&b);
        free(reason);
    }
    json_decref(reply);
    return finish(&b, body, len, errmsg);
}

static int index_of(const char *id, const char *const *ids, int n_ids)
{
    for (int i = 0; id && i < n_ids; i++)
        if (!strcmp(ids[i], id))
            return i;
    return -1;
}

int exports_embedding_csv(json_t *embedding, const char *const *ids, int n_ids, char **body,
                          size_t *len, char **errmsg)
{
    Buf b = {0};
    json_t *points = json_object_get(embedding, "points"), *coords = NULL, *p, *x;
    const char *key;
    size_t i, k, dims = 0;
    if (!json_is_array(points))
        points = NULL;
    coords = points ? NULL : json_object_get(embedding, "coordinates");
    if (!json_is_object(coords))
        coords = NULL;
    /* dims = the shortest coordinate vector, so every row is complete. */
    if (points)
        json_array_foreach(points, i, p)
        {
            x = json_object_get(p, "x");
            if (json_is_array(x) && (dims == 0 || json_array_size(x) < dims))
                dims = json_array_size(x);
        }
    else if (coords)
        json_object_foreach(coords, key, x)
        {
            if (json_is_array(x) && (dims == 0 || json_array_size(x) < dims))
                dims = json_array_size(x);
        }
    if (dims == 0) {
        set_err(errmsg, "the embedding holds no coordinates");
        return -1;
    }
    buf_puts(&b, "id,index");
    for (k = 0; k < dims; k++)
        buf_printf(&b, ",dim_%zu", k + 1);
    csv_end(&b);
    if (points) {
        json_array_foreach(points, i, p)
        {
            const char *id = str_at(p, "id");
            x = json_object_get(p, "x");
            if (!id || !json_is_array(x))
                continue;
            csv_field(&b, id, 1);
            csv_int(&b, index_of(id, ids, n_ids), 0);
            for (k = 0; k < dims; k++)
                csv_num(&b, json_number_value(json_array_get(x, k)), 0);
            csv_end(&b);
        }
    } else {
        json_object_foreach(coords, key, x)
        {
            if (!json_is_array(x))
                continue;
            csv_field(&b, key, 1);
            csv_int(&b, index_of(key, ids, n_ids), 0);
            for (k = 0; k < dims; k++)
                csv_num(&b, json_number_value(json_array_get(x, k)), 0);
            csv_end(&b);
        }
    }
    return finish(&b, body, len, errmsg);
}

int exports_imported_csv(Store *s, char **body, size_t *len, char **errmsg)
{
    const Config *cfg = s->cfg;
    sqlite3_stmt *q = NULL;
    Buf b = {0};
    int step = SQLITE_ERROR;
    buf_puts(&b, "head,near,far,worker_id,source,line\r\n");
    pthread_mutex_lock(&s->mu);
    if (sqlite3_prepare_v2(s->db,
                           "SELECT head, near, far, worker_id, source, line FROM imported_triplets"
                           " ORDER BY source, line",
                           -1, &q, NULL) == SQLITE_OK) {
        while ((step = sqlite3_step(q)) == SQLITE_ROW) {
            for (int k = 0; k < 3; k++) {
                int idx = sqlite3_column_int(q, k);
                csv_field(&b, idx >= 0 && idx < cfg->n_stimuli ? cfg->stimuli[idx].id : NULL,
                          k == 0);
            }
            csv_field(&b, store_col_text(q, 3), 0);
            csv_field(&b, store_col_text(q, 4), 0);
            csv_int(&b, sqlite3_column_int64(q, 5), 0);
            csv_end(&b);
        }
    }
    if (step != SQLITE_DONE)
        store_db_err(s, "imported export", errmsg);
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    if (step != SQLITE_DONE) {
        buf_free(&b);
        return -1;
    }
    return finish(&b, body, len, errmsg);
}
