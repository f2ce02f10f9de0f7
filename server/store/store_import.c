/* store_import.c: the rows of `triad import` into imported_triplets. */
#include "store_import.h"

#include "store_internal.h"

int store_import_rows(Store *s, const char *source, const char *format, const ImportRow *rows,
                       int n, int *added, char **errmsg)
{
    sqlite3_stmt *q = NULL;
    int rc = -1;
    *added = 0;
    pthread_mutex_lock(&s->mu);
    if (sqlite3_exec(s->db, "BEGIN IMMEDIATE", NULL, NULL, NULL) != SQLITE_OK) {
        store_db_err(s, "import", errmsg);
        goto unlock;
    }
    if (sqlite3_prepare_v2(s->db,
                           "INSERT OR IGNORE INTO imported_triplets (source, format, line, head,"
                           " near, far, worker_id, imported_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6,"
                           " ?7, ?8)",
                           -1, &q, NULL) != SQLITE_OK) {
        store_db_err(s, "import", errmsg);
        goto rollback;
    }
    int64_t now = now_ms();
    for (int i = 0; i < n; i++) {
        sqlite3_reset(q);
        sqlite3_bind_text(q, 1, source, -1, SQLITE_STATIC);
        sqlite3_bind_text(q, 2, format, -1, SQLITE_STATIC);
        sqlite3_bind_int(q, 3, rows[i].line);
        sqlite3_bind_int(q, 4, rows[i].head);
        sqlite3_bind_int(q, 5, rows[i].near);
        sqlite3_bind_int(q, 6, rows[i].far);
        store_bind_text(q, 7, rows[i].worker);
        sqlite3_bind_int64(q, 8, now);
        if (sqlite3_step(q) != SQLITE_DONE) {
            store_db_err(s, "import", errmsg);
            goto rollback;
        }
        *added += sqlite3_changes(s->db);
    }
    if (sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL) != SQLITE_OK) {
        store_db_err(s, "import", errmsg);
        goto rollback;
    }
    rc = 0;
    goto unlock;
rollback:
    sqlite3_exec(s->db, "ROLLBACK", NULL, NULL, NULL);
unlock:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    return rc;
}
