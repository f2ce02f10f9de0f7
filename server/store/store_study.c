/* store_study.c: study status before consent and the questions step. */
#include "store_study.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"

int store_study_status(Store *s, const char *worker_id, const char *assignment_id,
                       int *accepting, int *taken_part, int *resumes, char **errmsg)
{
    const Config *cfg = s->cfg;
    int rc = -1;
    *accepting = 0;
    *taken_part = 0;
    *resumes = 0;
    pthread_mutex_lock(&s->mu);
    /* The same decisions as store_session_start, without starting anything. */
    sqlite3_stmt *q = store_stmt(s, ST_EXP_GET);
    int step = sqlite3_step(q);
    int converged = step == SQLITE_ROW && !strcmp(store_col_text(q, 0), "converged");
    sqlite3_reset(q);
    if (step != SQLITE_ROW && step != SQLITE_DONE) {
        store_db_err(s, "study status", errmsg);
        goto cleanup;
    }
    q = store_stmt(s, ST_BATCH_LAST);
    int have_batch = sqlite3_step(q) == SQLITE_ROW;
    int collected = have_batch && sqlite3_column_int(q, 0) >= cfg->sampling.max_iterations &&
                    !strcmp(store_col_text(q, 1), "complete");
    sqlite3_reset(q);
    *accepting = !converged && have_batch && !collected;
    if (worker_id && worker_id[0] && assignment_id && assignment_id[0]) {
        q = store_stmt(s, ST_SESSION_OF_ASSIGNMENT); /* store_session_start resumes it */
        store_bind_text(q, 1, worker_id);
        store_bind_text(q, 2, assignment_id);
        *resumes = sqlite3_step(q) == SQLITE_ROW;
        sqlite3_reset(q);
    }
    if (worker_id && worker_id[0] && !cfg->protocol.allow_repeat_workers) {
        if (!*resumes) {
            q = store_stmt(s, ST_WORKER_EXISTS);
            store_bind_text(q, 1, worker_id);
            *taken_part = sqlite3_step(q) == SQLITE_ROW;
            sqlite3_reset(q);
        }
    }
    rc = 0;
cleanup:
    pthread_mutex_unlock(&s->mu);
    return rc;
}

ErrCode store_questions_save(Store *s, const char *token, const char *answers_json, int64_t now,
                             char **errmsg)
{
    ErrCode code = ERR_INTERNAL;
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0)
        goto cleanup;
    sqlite3_stmt *q = store_stmt(s, ST_SESSION_GET);
    store_bind_text(q, 1, token);
    int step = sqlite3_step(q);
    int64_t id = step == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    int done = step == SQLITE_ROW && !strcmp(store_col_text(q, 1), "done");
    sqlite3_reset(q);
    if (step != SQLITE_ROW) {
        if (step != SQLITE_DONE)
            store_db_err(s, "questions", errmsg);
        store_tx_rollback(s);
        code = step == SQLITE_DONE ? ERR_UNKNOWN_SESSION : ERR_INTERNAL;
        goto cleanup;
    }
    if (!done) {
        store_tx_rollback(s);
        set_err(errmsg, "the questions come after the last trial");
        code = ERR_NOT_CURRENT;
        goto cleanup;
    }
    q = store_stmt(s, ST_QUESTIONS_SAVE);
    sqlite3_bind_int64(q, 1, id);
    store_bind_text(q, 2, answers_json);
    sqlite3_bind_int64(q, 3, now);
    if (store_step_done(s, q, errmsg) < 0 || store_tx_commit(s, errmsg) < 0) {
        store_tx_rollback(s);
        goto cleanup;
    }
    code = ERR_NONE; /* on disk before the reply */
cleanup:
    pthread_mutex_unlock(&s->mu);
    return code;
}

int store_questions_csv(Store *s, char **body, size_t *len, char **errmsg)
{
    const StudyConfig *st = &s->cfg->study;
    Buf b = {0};
    static const char *const head[] = {"session", "worker_id", "platform", "outcome", "answered_at"};
    for (int c = 0; c < 5; c++)
        csv_field(&b, head[c], c == 0);
    for (int i = 0; i < st->n_questions; i++)
        csv_field(&b, st->questions[i].id, 0);
    csv_end(&b);
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_QUESTIONS_LIST);
    int step;
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        char t[32];
        csv_int(&b, sqlite3_column_int64(q, 0), 1);
        for (int c = 1; c <= 3; c++)
            csv_field(&b, store_col_text(q, c), 0);
        format_iso_ms(sqlite3_column_int64(q, 4), t);
        csv_field(&b, t, 0);
        json_t *a = json_loads(store_col_text(q, 5) ? store_col_text(q, 5) : "{}", 0, NULL);
        for (int i = 0; i < st->n_questions; i++) {
            json_t *v = json_object_get(a, st->questions[i].id);
            if (json_is_string(v))
                csv_field(&b, json_string_value(v), 0);
            else if (json_is_number(v))
                csv_num(&b, json_number_value(v), 0);
            else
                csv_field(&b, NULL, 0);
        }
        json_decref(a);
        csv_end(&b);
    }
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    if (step != SQLITE_DONE) {
        buf_free(&b);
        return store_db_err(s, "questions export", errmsg);
    }
    *body = buf_take(&b, len);
    if (!*body) {
        set_err(errmsg, "questions export: out of memory");
        return -1;
    }
    return 0;
}
