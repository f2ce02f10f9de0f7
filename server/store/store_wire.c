/* store_wire.c: read-only lookups for the image and trial-truth endpoints.
 * One autocommit SELECT (no transaction, no write), prepared once with the
 * store's statements (ST_WIRE_TRIAL), under the store's mutex. */
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"
#include "store_wire.h"

ErrCode store_wire_trial(Store *s, const char *token, const char *public_id, WireTrial *out,
                         char **errmsg)
{
    memset(out, 0, sizeof *out);
    ErrCode code = ERR_INTERNAL;
    sqlite3_stmt *q = NULL;
    pthread_mutex_lock(&s->mu);
    q = store_stmt(s, ST_WIRE_TRIAL);
    store_bind_text(q, 1, token);
    store_bind_text(q, 2, public_id);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_DONE) {
        code = ERR_UNKNOWN_SESSION;
        goto cleanup;
    }
    if (rc != SQLITE_ROW) {
        store_db_err(s, "looking up a trial", errmsg);
        goto cleanup;
    }
    if (sqlite3_column_type(q, 1) == SQLITE_NULL || sqlite3_column_type(q, 6) == SQLITE_NULL ||
        sqlite3_column_type(q, 3) == SQLITE_NULL) {
        code = ERR_UNKNOWN_TRIAL;
        goto cleanup;
    }
    out->salt = sqlite3_column_int64(q, 0);
    out->trial = sqlite3_column_int64(q, 1);
    snprintf(out->kind, sizeof out->kind, "%s", store_col_text(q, 2) ? store_col_text(q, 2) : "");
    for (int k = 0; k < 3; k++)
        out->shown[k] = sqlite3_column_int(q, 3 + k);
    out->served_at = sqlite3_column_int64(q, 6);
    out->answered_at = sqlite3_column_type(q, 7) == SQLITE_NULL ? -1 : sqlite3_column_int64(q, 7);
    if (sqlite3_column_type(q, 8) != SQLITE_NULL) {
        out->orig_trial = sqlite3_column_int64(q, 8);
        for (int k = 0; k < 3; k++)
            out->orig_shown[k] = sqlite3_column_int(q, 9 + k);
        snprintf(out->orig_public, sizeof out->orig_public, "%s",
                 store_col_text(q, 12) ? store_col_text(q, 12) : "");
    }
    code = ERR_NONE;
cleanup:
    if (q)
        sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    return code;
}
