/* store_reconcile.c: upserting platform records and marking each session
 * confirmed or unmatched. Rare (a command run by hand): statements are
 * prepared per call. */
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "store_internal.h"
#include "store_reconcile.h"

typedef struct {
    int64_t id;
    char platform[16], status[64], code[64];
    int has_code;
} Match;

static int prep(Store *s, const char *sql, sqlite3_stmt **q, char **errmsg)
{
    *q = NULL;
    if (sqlite3_prepare_v2(s->db, sql, -1, q, NULL) != SQLITE_OK)
        return store_db_err(s, "reconcile", errmsg);
    return 0;
}

/* The record of (worker, assignment), or without an assignment the worker's
 * only one. 1 found, 0 none, -1 error. */
static int find_record(Store *s, sqlite3_stmt *by_asg, sqlite3_stmt *by_worker, const char *worker,
                       const char *assignment, Match *m, int *ambiguous, char **errmsg)
{
    sqlite3_stmt *q = assignment && assignment[0] ? by_asg : by_worker;
    sqlite3_reset(q);
    sqlite3_clear_bindings(q);
    store_bind_text(q, 1, worker);
    if (q == by_asg)
        store_bind_text(q, 2, assignment);
    int found = 0, rc;
    *ambiguous = 0;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        if (found++) {
            *ambiguous = 1;
            break;
        }
        m->id = sqlite3_column_int64(q, 0);
        snprintf(m->platform, sizeof m->platform, "%s", store_col_text(q, 1) ? store_col_text(q, 1) : "");
        snprintf(m->status, sizeof m->status, "%s", store_col_text(q, 2) ? store_col_text(q, 2) : "");
        m->has_code = store_col_text(q, 3) != NULL;
        snprintf(m->code, sizeof m->code, "%s", m->has_code ? store_col_text(q, 3) : "");
    }
    if (rc != SQLITE_ROW && rc != SQLITE_DONE)
        return store_db_err(s, "reconcile: finding a record", errmsg);
    sqlite3_reset(q);
    if (*ambiguous)
        return 0;
    return found ? 1 : 0;
}

static void count_reason(json_t *reasons, const char *why)
{
    json_t *c = json_object_get(reasons, why);
    json_object_set_new(reasons, why, json_integer(c ? json_integer_value(c) + 1 : 1));
}

int store_reconcile(Store *s, Platform platform, const char *source, const PlatformRecord *recs,
                    int n, int64_t now, json_t **summary, char **errmsg)
{
    sqlite3_stmt *up = NULL, *sess = NULL, *by_asg = NULL, *by_worker = NULL, *mark = NULL,
                 *orph = NULL;
    int rc = -1, confirmed = 0, unmatched = 0, orphans = 0;
    json_t *reasons = json_object(), *examples = json_array();
    *summary = NULL;
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0)
        goto cleanup;
    if (prep(s, "INSERT INTO platform_records (platform, source, line, worker_id, assignment_id,"
                " status, completion_code, imported_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"
                " ON CONFLICT (platform, worker_id, assignment_id) DO UPDATE SET"
                " source = excluded.source, line = excluded.line, status = excluded.status,"
                /* a file without the code column never erases a code imported before */
                " completion_code = COALESCE(excluded.completion_code, completion_code),"
                " imported_at = excluded.imported_at",
             &up, errmsg) < 0 ||
        prep(s, "SELECT id, worker_id, assignment_id, completion_code, outcome, platform"
                " FROM sessions ORDER BY id",
             &sess, errmsg) < 0 ||
        prep(s, "SELECT id, platform, status, completion_code FROM platform_records"
                " WHERE worker_id = ?1 AND assignment_id = ?2 ORDER BY id", &by_asg, errmsg) < 0 ||
        prep(s, "SELECT id, platform, status, completion_code FROM platform_records"
                " WHERE worker_id = ?1 ORDER BY id", &by_worker, errmsg) < 0 ||
        prep(s, "INSERT OR REPLACE INTO reconciliation (session, state, record, reason,"
                " reconciled_at) VALUES (?1, ?2, ?3, ?4, ?5)", &mark, errmsg) < 0 ||
        prep(s, "SELECT r.worker_id FROM platform_records r WHERE NOT EXISTS (SELECT 1 FROM"
                " sessions s WHERE s.worker_id = r.worker_id AND (r.assignment_id = '' OR"
                " s.assignment_id IS NULL OR s.assignment_id = r.assignment_id)) ORDER BY r.id",
             &orph, errmsg) < 0)
        goto cleanup;
    for (int i = 0; i < n; i++) {
        sqlite3_reset(up);
        sqlite3_clear_bindings(up);
        store_bind_text(up, 1, platform_name(platform));
        store_bind_text(up, 2, source);
        sqlite3_bind_int(up, 3, recs[i].line);
        store_bind_text(up, 4, recs[i].worker_id);
        store_bind_text(up, 5, recs[i].assignment_id);
        store_bind_text(up, 6, recs[i].status);
        store_bind_text(up, 7, recs[i].completion_code);
        sqlite3_bind_int64(up, 8, now);
        if (store_step_done(s, up, errmsg) < 0)
            goto cleanup;
    }
    int step;
    while ((step = sqlite3_step(sess)) == SQLITE_ROW) {
        int64_t id = sqlite3_column_int64(sess, 0);
        const char *worker = store_col_text(sess, 1), *asg = store_col_text(sess, 2);
        int outcome = outcome_from_name(store_col_text(sess, 4));
        /* what the participant was shown: nothing before the end */
        const char *code = outcome > OUTCOME_NONE
                               ? store_shown_code(s->cfg, store_col_text(sess, 5), (Outcome)outcome,
                                                  store_col_text(sess, 3))
                               : "";
        Match m = {0};
        int ambiguous = 0;
        int f = find_record(s, by_asg, by_worker, worker, asg, &m, &ambiguous, errmsg);
        if (f < 0)
            goto cleanup;
        const char *why;
        int ok = 0;
        char buf[128];
        if (!f)
            why = ambiguous ? "several platform records for this worker" : "no platform record";
        else if (!reconcile_status_submitted(platform_from_name(m.platform), m.status)) {
            snprintf(buf, sizeof buf, "platform status %s", m.status);
            why = buf;
        } else if (!code[0])
            why = outcome > OUTCOME_NONE ? "session showed no completion code" : "session not finished";
        else if (!m.has_code)
            why = "platform record shows no completion code";
        else if (strcasecmp(m.code, code)) /* codes are read aloud and retyped */
            why = "completion code differs";
        else {
            why = "submitted on the platform";
            ok = 1;
        }
        sqlite3_reset(mark);
        sqlite3_clear_bindings(mark);
        sqlite3_bind_int64(mark, 1, id);
        store_bind_text(mark, 2, ok ? "confirmed" : "unmatched");
        if (ok)
            sqlite3_bind_int64(mark, 3, m.id);
        store_bind_text(mark, 4, why);
        sqlite3_bind_int64(mark, 5, now);
        if (store_step_done(s, mark, errmsg) < 0)
            goto cleanup;
        ok ? confirmed++ : unmatched++;
        count_reason(reasons, why);
    }
    if (step != SQLITE_DONE) {
        store_db_err(s, "reconcile: sessions", errmsg);
        goto cleanup;
    }
    while ((step = sqlite3_step(orph)) == SQLITE_ROW) {
        if (orphans++ < 20)
            json_array_append_new(examples, json_string(store_col_text(orph, 0)));
    }
    if (step != SQLITE_DONE) {
        store_db_err(s, "reconcile: records", errmsg);
        goto cleanup;
    }
    if (store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    *summary = json_pack("{s:s, s:s, s:i, s:i, s:i, s:O, s:i, s:O}", "platform",
                         platform_name(platform), "source", source, "records", n, "confirmed",
                         confirmed, "unmatched", unmatched, "reasons", reasons,
                         "records_without_session", orphans, "examples", examples);
    rc = *summary ? 0 : -1;
    if (rc < 0)
        set_err(errmsg, "out of memory");
cleanup:
    if (rc < 0)
        store_tx_rollback(s);
    sqlite3_finalize(up);
    sqlite3_finalize(sess);
    sqlite3_finalize(by_asg);
    sqlite3_finalize(by_worker);
    sqlite3_finalize(mark);
    sqlite3_finalize(orph);
    pthread_mutex_unlock(&s->mu);
    json_decref(reasons);
    json_decref(examples);
    return rc;
}
