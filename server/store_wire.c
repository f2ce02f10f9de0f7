/* store_wire.c: read-only lookups for the image and trial-truth endpoints.
 * One autocommit SELECT each (no transaction, no write); the statements are
 * prepared per call like the admin queries (store_embedding.c), under the
 * store's mutex. */
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"
#include "store_wire.h"

static int prepare(Store *s, const char *sql, sqlite3_stmt **q, char **errmsg)
{
    if (sqlite3_prepare_v2(s->db, sql, -1, q, NULL) != SQLITE_OK)
        return db_err(s, "preparing a wire lookup", errmsg);
    return 0;
}

ErrCode store_wire_trial(Store *s, const char *token, const char *public_id, WireTrial *out,
                         char **errmsg)
{
    memset(out, 0, sizeof *out);
    ErrCode code = ERR_INTERNAL;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&s->mu);
    if (prepare(s,
                "SELECT s.salt, t.id, t.kind, t.s0, t.s1, t.s2, t.served_at, t.answered_at,"
                " o.id, o.s0, o.s1, o.s2, o.public_id"
                " FROM sessions s LEFT JOIN trials t ON t.session = s.id AND t.public_id = ?2"
                " LEFT JOIN trials o ON o.id = t.repeat_of WHERE s.token = ?1",
                &q, errmsg) < 0)
        goto cleanup;
    bind_text(q, 1, token);
    bind_text(q, 2, public_id);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_DONE) {
        code = ERR_UNKNOWN_SESSION;
        goto cleanup;
    }
    if (rc != SQLITE_ROW) {
        db_err(s, "looking up a trial", errmsg);
        goto cleanup;
    }
    if (sqlite3_column_type(q, 1) == SQLITE_NULL || sqlite3_column_type(q, 6) == SQLITE_NULL ||
        sqlite3_column_type(q, 3) == SQLITE_NULL) {
        code = ERR_UNKNOWN_TRIAL;
        goto cleanup;
    }
    out->salt = sqlite3_column_int64(q, 0);
    out->trial = sqlite3_column_int64(q, 1);
    snprintf(out->kind, sizeof out->kind, "%s", col_text(q, 2) ? col_text(q, 2) : "");
    for (int k = 0; k < 3; k++)
        out->shown[k] = sqlite3_column_int(q, 3 + k);
    out->served_at = sqlite3_column_int64(q, 6);
    out->answered_at = sqlite3_column_type(q, 7) == SQLITE_NULL ? -1 : sqlite3_column_int64(q, 7);
    if (sqlite3_column_type(q, 8) != SQLITE_NULL) {
        out->orig_trial = sqlite3_column_int64(q, 8);
        for (int k = 0; k < 3; k++)
            out->orig_shown[k] = sqlite3_column_int(q, 9 + k);
        snprintf(out->orig_public, sizeof out->orig_public, "%s",
                 col_text(q, 12) ? col_text(q, 12) : "");
    }
    code = ERR_NONE;
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    return code;
}
