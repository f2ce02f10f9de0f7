/* store_admin.c: the admin views of the store: status, participants, and the
 * responses CSV (columns fixed in the shared contract, read by `triad fit`). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csv.h"
#include "protocol.h"
#include "store_internal.h"

static json_t *iso_or_null(sqlite3_stmt *q, int i)
{
    if (sqlite3_column_type(q, i) == SQLITE_NULL)
        return json_null();
    char buf[32];
    format_iso_ms(sqlite3_column_int64(q, i), buf);
    return json_string(buf);
}

static json_t *text_or_null(sqlite3_stmt *q, int i)
{
    const char *t = store_col_text(q, i);
    return t ? json_string(t) : json_null();
}

int store_status_json(Store *s, int64_t now, json_t **out, char **errmsg)
{
    (void)now;
    const Config *cfg = s->cfg;
    int R = cfg->sampling.responses_per_triplet;
    json_t *root = json_object(), *batches = json_array();
    json_t *people = json_pack("{s:i, s:i, s:i, s:i, s:i, s:i, s:i}", "started", 0, "training", 0,
                               "experiment", 0, "accepted", 0, "rejected_training", 0,
                               "rejected_validation", 0, "abandoned", 0);
    json_t *current = NULL;
    int rc = -1;
    pthread_mutex_lock(&s->mu);
    if (!root || !batches || !people) {
        set_err(errmsg, "out of memory");
        goto cleanup;
    }
    if (sqlite3_exec(s->db, "BEGIN", NULL, NULL, NULL) != SQLITE_OK) {
        store_db_err(s, "status", errmsg);
        goto cleanup;
    }
    sqlite3_stmt *q = store_stmt(s, ST_EXP_GET);
    char state[16] = "running";
    if (sqlite3_step(q) == SQLITE_ROW)
        snprintf(state, sizeof state, "%s", store_col_text(q, 0));
    sqlite3_reset(q);
    q = store_stmt(s, ST_SESSION_COUNTS);
    int started = 0;
    while (sqlite3_step(q) == SQLITE_ROW) {
        const char *st = store_col_text(q, 0), *oc = store_col_text(q, 1);
        int n = sqlite3_column_int(q, 2);
        const char *key = oc ? oc : st;
        json_object_set_new(people, key, json_integer(json_integer_value(json_object_get(people, key)) + n));
        started += n;
    }
    sqlite3_reset(q);
    json_object_set_new(people, "started", json_integer(started));
    q = store_stmt(s, ST_SERVED_UNUSED);
    json_int_t unused = sqlite3_step(q) == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    sqlite3_reset(q);
    q = store_stmt(s, ST_BATCH_LIST);
    sqlite3_bind_int(q, 1, R);
    int64_t accepted_total = 0;
    while (sqlite3_step(q) == SQLITE_ROW) {
        int n = sqlite3_column_int(q, 6);
        json_t *b = json_pack("{s:i, s:s, s:s, s:o, s:o, s:i, s:I, s:I, s:I, s:I}", "index",
                              sqlite3_column_int(q, 0), "state", store_col_text(q, 1), "selector",
                              store_col_text(q, 2), "created_at", iso_or_null(q, 3), "completed_at",
                              iso_or_null(q, 4), "triplets", n, "responses_counted",
                              (json_int_t)sqlite3_column_int64(q, 7), "responses_needed",
                              (json_int_t)n * R, "responses_accepted",
                              (json_int_t)sqlite3_column_int64(q, 9), "responses_pending",
                              (json_int_t)sqlite3_column_int64(q, 8));
        accepted_total += sqlite3_column_int64(q, 9);
        if (b) /* why the batch is a fallback, or null */
            json_object_set_new(b, "fallback", sqlite3_column_type(q, 10) == SQLITE_NULL
                                                   ? json_null()
                                                   : json_string(store_col_text(q, 10)));
        if (b && sqlite3_column_type(q, 5) != SQLITE_NULL) {
            json_t *m = json_loads(store_col_text(q, 5), 0, NULL);
            json_object_set_new(b, "metrics", m ? m : json_null());
        }
        if (b) {
            json_decref(current);
            current = json_incref(b);
            json_array_append_new(batches, b);
        }
    }
    sqlite3_reset(q);
    sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL);
    json_object_set_new(root, "experiment",
                        json_pack("{s:s, s:s, s:i}", "name", cfg->name, "state", state,
                                  "stimuli", cfg->n_stimuli));
    json_object_set_new(root, "batch",
                        current ? json_pack("{s:O, s:i, s:O, s:O, s:O, s:O}", "current",
                                            json_object_get(current, "index"), "max_iterations",
                                            cfg->sampling.max_iterations, "state",
                                            json_object_get(current, "state"), "responses_counted",
                                            json_object_get(current, "responses_counted"),
                                            "responses_needed",
                                            json_object_get(current, "responses_needed"),
                                            "responses_pending",
                                            json_object_get(current, "responses_pending"))
                                : json_null());
    json_object_set_new(root, "responses_accepted", json_integer(accepted_total));
    /* Paid test trials that no fit uses: served after the final fit (the
     * final step waits for the sessions in flight, batch.h, so 0 unless a
     * session outlived the wait). */
    json_object_set_new(root, "test_trials_served_unused", json_integer(unused));
    json_object_set_new(root, "participants", people);
    json_object_set_new(root, "batches", batches);
    people = batches = NULL;
    *out = root;
    root = NULL;
    rc = 0;
cleanup:
    pthread_mutex_unlock(&s->mu);
    json_decref(current);
    json_decref(root);
    json_decref(people);
    json_decref(batches);
    return rc;
}

int store_participants_json(Store *s, json_t **out, char **errmsg)
{
    json_t *list = json_array();
    if (!list) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_PARTICIPANTS);
    int step;
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        int cur = sqlite3_column_int(q, 8), n = sqlite3_column_int(q, 9),
            nt = sqlite3_column_int(q, 10);
        json_t *p = json_pack(
            "{s:I, s:o, s:o, s:o, s:s, s:o, s:i, s:o, s:i, s:i, s:i, s:o, s:o, s:o, s:o}",
            "session", (json_int_t)sqlite3_column_int64(q, 0), "worker_id", text_or_null(q, 1),
            "assignment_id", text_or_null(q, 2), "hit_id", text_or_null(q, 3), "state",
            store_col_text(q, 4), "outcome", text_or_null(q, 5), "training_errors",
            sqlite3_column_int(q, 6), "validation_consistency",
            sqlite3_column_type(q, 7) == SQLITE_NULL ? json_null()
                                                     : json_real(sqlite3_column_double(q, 7)),
            "answered", cur, "trials", n, "training_trials", nt, "started_at", iso_or_null(q, 11),
            "last_active_at", iso_or_null(q, 12), "finished_at", iso_or_null(q, 13),
            "completion_code", text_or_null(q, 14));
        if (p)
            json_object_set_new(p, "platform", text_or_null(q, 15));
        const char *scr = store_col_text(q, 16); /* what decided (store_screen.c) */
        json_t *sj = scr ? json_loads(scr, 0, NULL) : NULL;
        if (p)
            json_object_set_new(p, "screening", sj ? sj : json_null());
        else
            json_decref(sj);
        if (p)
            json_array_append_new(list, p);
    }
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    if (step != SQLITE_DONE) {
        json_decref(list);
        return store_db_err(s, "participants", errmsg);
    }
    *out = json_pack("{s:o}", "participants", list);
    return *out ? 0 : -1;
}

/* A column that may be NULL (written empty), via csv.h. */
static void col_int(Buf *b, sqlite3_stmt *q, int i)
{
    if (sqlite3_column_type(q, i) == SQLITE_NULL)
        csv_field(b, NULL, 0);
    else
        csv_int(b, sqlite3_column_int64(q, i), 0);
}

static void col_time(Buf *b, sqlite3_stmt *q, int i)
{
    char t[32];
    if (sqlite3_column_type(q, i) == SQLITE_NULL) {
        csv_field(b, NULL, 0);
    } else {
        format_iso_ms(sqlite3_column_int64(q, i), t);
        csv_field(b, t, 0);
    }
}

int store_export_csv(Store *s, int cleaned, char **csv, size_t *len, char **errmsg)
{
    const Config *cfg = s->cfg;
    Buf b = {0};
    const char *header = "session,worker_id,assignment_id,hit_id,batch,trial_index,kind,"
                         "stimulus_0,stimulus_1,stimulus_2,chosen_a,chosen_b,odd,rt_ms,"
                         "served_at,answered_at,outcome,rejected,trial_id,repeat_of,correct,"
                         "server_rt_ms\n";
    buf_puts(&b, header);
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_EXPORT);
    sqlite3_bind_int(q, 1, cleaned ? 1 : 0);
    sqlite3_bind_int(q, 2, cleaned == 2); /* confirmed sessions only */
    int step;
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        int sh[3];
        for (int k = 0; k < 3; k++) {
            sh[k] = sqlite3_column_int(q, 7 + k);
            if (sh[k] < 0 || sh[k] >= cfg->n_stimuli)
                sh[k] = 0;
        }
        int pa = sqlite3_column_int(q, 10), pb = sqlite3_column_int(q, 11);
        if (sqlite3_column_type(q, 0) == SQLITE_NULL)
            csv_field(&b, NULL, 1);
        else
            csv_int(&b, sqlite3_column_int64(q, 0), 1);
        csv_field(&b, store_col_text(q, 1), 0);
        csv_field(&b, store_col_text(q, 2), 0);
        csv_field(&b, store_col_text(q, 3), 0);
        col_int(&b, q, 4);
        col_int(&b, q, 5);
        csv_field(&b, store_col_text(q, 6), 0);
        for (int k = 0; k < 3; k++)
            csv_field(&b, cfg->stimuli[sh[k]].id, 0);
        csv_field(&b, cfg->stimuli[sh[pa]].id, 0);
        csv_field(&b, cfg->stimuli[sh[pb]].id, 0);
        csv_field(&b, cfg->stimuli[sh[3 - pa - pb]].id, 0);
        col_int(&b, q, 12);
        col_time(&b, q, 13);
        col_time(&b, q, 14);
        csv_field(&b, store_col_text(q, 16) ? store_col_text(q, 16) : store_col_text(q, 15), 0);
        col_int(&b, q, 17);
        csv_field(&b, store_col_text(q, 18), 0);
        col_int(&b, q, 19);
        col_int(&b, q, 20);
        col_int(&b, q, 21); /* server_rt_ms */
        buf_add(&b, "\n", 1); /* LF, as this export always had (csv_end writes CRLF) */
    }
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    if (step != SQLITE_DONE) {
        buf_free(&b);
        return store_db_err(s, "export", errmsg);
    }
    *csv = buf_take(&b, len);
    if (!*csv) {
        set_err(errmsg, "export: out of memory");
        return -1;
    }
    return 0;
}
