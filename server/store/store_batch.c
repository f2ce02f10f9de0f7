/* store_batch.c: batch rows: state, completion, the selector's snapshot, and
 * the atomic commit of the next batch. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "log.h"
#include "store_internal.h"

/* A batch completes once every triplet has been served responses_per_triplet
 * times and at least this share of those answers is accepted: the next batch
 * then opens while the sessions still answering finish (their answers feed
 * the following step), instead of those sessions answering the batch again;
 * the share keeps a step from choosing on almost none of its batch (a single
 * session serving a whole small batch).  The last batch (max_iterations)
 * completes only with every answer accepted: no later batch's sessions would
 * replace what a rejected or abandoned one leaves missing. */
#define BATCH_CLOSE_ACCEPTED 0.5

int store_batch_check_complete(Store *s, int64_t now, int *completed, char **errmsg)
{
    *completed = 0;
    sqlite3_stmt *q = store_stmt(s, ST_BATCH_LAST);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return 0;
    }
    int idx = sqlite3_column_int(q, 0);
    int active = !strcmp(store_col_text(q, 1), "active");
    sqlite3_reset(q);
    if (!active)
        return 0;
    int need = s->cfg->sampling.responses_per_triplet;
    q = store_stmt(s, ST_BATCH_UNMET);
    sqlite3_bind_int(q, 1, idx);
    sqlite3_bind_int(q, 2, need);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return store_db_err(s, "counting batch responses", errmsg);
    }
    int64_t unmet = sqlite3_column_int64(q, 0), accepted = sqlite3_column_int64(q, 1),
            n = sqlite3_column_int64(q, 2);
    sqlite3_reset(q);
    double share = idx >= s->cfg->sampling.max_iterations ? 1.0 : BATCH_CLOSE_ACCEPTED;
    if (unmet > 0 || (double)accepted < share * (double)(n * need))
        return 0;
    q = store_stmt(s, ST_BATCH_COMPLETE);
    sqlite3_bind_int64(q, 1, now);
    sqlite3_bind_int(q, 2, idx);
    if (store_step_done(s, q, errmsg) < 0)
        return -1;
    *completed = 1;
    LOG(LOG_INFO, "batch %d complete", idx);
    return 0;
}

static int batch_state_locked(Store *s, BatchState *out, char **errmsg)
{
    memset(out, 0, sizeof *out);
    sqlite3_stmt *q = store_stmt(s, ST_EXP_GET);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        set_err(errmsg, "the database has no experiment (store_bind_config first)");
        return -1;
    }
    out->converged = !strcmp(store_col_text(q, 0), "converged");
    out->seed = (uint64_t)sqlite3_column_int64(q, 1);
    sqlite3_reset(q);
    q = store_stmt(s, ST_BATCH_COUNTS);
    if (sqlite3_step(q) == SQLITE_ROW) {
        out->n_batches = sqlite3_column_int(q, 0);
        out->n_complete = sqlite3_column_int(q, 1);
    }
    sqlite3_reset(q);
    q = store_stmt(s, ST_BATCH_LAST);
    if (sqlite3_step(q) == SQLITE_ROW) {
        out->last_index = sqlite3_column_int(q, 0);
        out->last_complete = !strcmp(store_col_text(q, 1), "complete");
    }
    sqlite3_reset(q);
    return 0;
}

int store_batch_state(Store *s, BatchState *out, char **errmsg)
{
    pthread_mutex_lock(&s->mu);
    int rc = batch_state_locked(s, out, errmsg);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

int store_batch_progress(Store *s, int idx, double *share, int64_t *completed_at, char **errmsg)
{
    int rpt = s->cfg->sampling.responses_per_triplet, rc = 0;
    *share = 0;
    *completed_at = 0;
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_BATCH_PROGRESS);
    sqlite3_bind_int(q, 1, idx);
    sqlite3_bind_int(q, 2, rpt);
    int r = sqlite3_step(q);
    if (r == SQLITE_ROW) {
        int64_t n = sqlite3_column_int64(q, 0), in = sqlite3_column_int64(q, 1);
        *share = n > 0 ? (double)in / ((double)n * rpt) : 1;
        *completed_at = sqlite3_column_int64(q, 2); /* NULL reads as 0 */
    } else if (r == SQLITE_DONE) {
        set_err(errmsg, "no batch %d", idx);
        rc = -1;
    } else {
        rc = store_db_err(s, "batch progress", errmsg);
    }
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

int store_sessions_in_flight(Store *s, int64_t since_ms, int *n, char **errmsg)
{
    int rc = 0;
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_IN_FLIGHT);
    sqlite3_bind_int64(q, 1, since_ms);
    if (sqlite3_step(q) == SQLITE_ROW)
        *n = sqlite3_column_int(q, 0);
    else
        rc = store_db_err(s, "sessions in flight", errmsg);
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

int store_selector_input(Store *s, Triplet **responses, int *n_responses, int (**asked)[3],
                         int *n_asked, char **errmsg)
{
    int rc = -1, cap = 0, n = 0;
    Triplet *r = NULL;
    int(*a)[3] = NULL;
    *responses = NULL;
    *asked = NULL;
    *n_responses = *n_asked = 0;
    pthread_mutex_lock(&s->mu);
    /* One read transaction, so both lists are from the same snapshot. */
    if (sqlite3_exec(s->db, "BEGIN", NULL, NULL, NULL) != SQLITE_OK) {
        store_db_err(s, "snapshot", errmsg);
        goto cleanup;
    }
    sqlite3_stmt *q = store_stmt(s, ST_ACCEPTED_RESPONSES);
    while (sqlite3_step(q) == SQLITE_ROW) {
        if (n == cap) {
            cap = cap ? 2 * cap : 1024;
            Triplet *nr = realloc(r, (size_t)cap * sizeof *r);
            if (!nr) {
                sqlite3_reset(q);
                set_err(errmsg, "out of memory");
                goto cleanup;
            }
            r = nr;
        }
        int shown[3] = {sqlite3_column_int(q, 0), sqlite3_column_int(q, 1), sqlite3_column_int(q, 2)};
        int pa = sqlite3_column_int(q, 3), pb = sqlite3_column_int(q, 4);
        r[n].i = shown[pa];
        r[n].j = shown[pb];
        r[n].k = shown[3 - pa - pb];
        r[n].kind = TRIPLET_ODD;
        r[n].w = 1;
        n++;
    }
    sqlite3_reset(q);
    *n_responses = n;
    n = cap = 0;
    q = store_stmt(s, ST_ASKED);
    while (sqlite3_step(q) == SQLITE_ROW) {
        if (n == cap) {
            cap = cap ? 2 * cap : 1024;
            int(*na)[3] = realloc(a, (size_t)cap * sizeof *a);
            if (!na) {
                sqlite3_reset(q);
                set_err(errmsg, "out of memory");
                goto cleanup;
            }
            a = na;
        }
        for (int k = 0; k < 3; k++)
            a[n][k] = sqlite3_column_int(q, k);
        n++;
    }
    sqlite3_reset(q);
    *n_asked = n;
    rc = 0;
cleanup:
    sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL);
    pthread_mutex_unlock(&s->mu);
    if (rc < 0) {
        free(r);
        free(a);
        *n_responses = *n_asked = 0;
    } else {
        *responses = r;
        *asked = a;
    }
    return rc;
}

int store_batch_commit(Store *s, int index, const char *selector, const int (*triplets)[3],
                       const double *score, int n, const char *metrics_json,
                       const char *fallback, int64_t now, char **errmsg)
{
    int rc = -1;
    BatchState st;
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0 || batch_state_locked(s, &st, errmsg) < 0)
        goto cleanup;
    /* Exactly one batch per index, whoever calls and however often. */
    int ok = !st.converged && st.last_index == index - 1 && (index == 1 || st.last_complete);
    if (!ok) {
        rc = 1;
        goto cleanup;
    }
    sqlite3_stmt *q = store_stmt(s, ST_BATCH_INSERT);
    sqlite3_bind_int(q, 1, index);
    store_bind_text(q, 2, selector);
    sqlite3_bind_int64(q, 3, now);
    store_bind_text(q, 4, metrics_json);
    store_bind_text(q, 5, fallback);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    for (int i = 0; i < n; i++) {
        const int *t = triplets[i];
        if (!(0 <= t[0] && t[0] < t[1] && t[1] < t[2] && t[2] < s->cfg->n_stimuli)) {
            set_err(errmsg, "batch %d: triplet %d (%d, %d, %d) is not a < b < c < N", index, i,
                    t[0], t[1], t[2]);
            goto cleanup;
        }
        q = store_stmt(s, ST_BT_INSERT);
        sqlite3_bind_int(q, 1, index);
        for (int k = 0; k < 3; k++)
            sqlite3_bind_int(q, 2 + k, t[k]);
        if (score && isfinite(score[i])) /* NAN: no score (e.g. a top-up) */
            sqlite3_bind_double(q, 5, score[i]);
        sqlite3_bind_int64(q, 6, (sqlite3_int64)(xrng_next(&s->rng) >> 2));
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
    }
    if (store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    if (fallback)
        LOG(LOG_WARN, "batch %d committed: %d triplets from the %s selector, a fallback (%s)",
            index, n, selector, fallback);
    else
        LOG(LOG_INFO, "batch %d committed: %d triplets from the %s selector", index, n, selector);
    rc = 0;
cleanup:
    if (rc != 0)
        store_tx_rollback(s);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

int store_set_converged(Store *s, int64_t now, char **errmsg)
{
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_EXP_CONVERGE);
    sqlite3_bind_int64(q, 1, now);
    int rc = store_step_done(s, q, errmsg);
    pthread_mutex_unlock(&s->mu);
    if (rc == 0)
        LOG(LOG_INFO, "experiment converged");
    return rc;
}
