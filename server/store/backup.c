/* backup.c: online backup to a file and restore, through sqlite3_backup. */
#include "backup.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "xstr.h"

/* Copy every page of `src` into `dst` in one step: one read transaction on
 * the source, so the copy is a consistent snapshot even while a WAL writer
 * commits. (Stepping in chunks would restart on every foreign write.) */
static int copy_pages(sqlite3 *dst, sqlite3 *src, const char *what, char **errmsg)
{
    sqlite3_backup *b = sqlite3_backup_init(dst, "main", src, "main");
    if (!b) {
        *errmsg = xasprintf("%s: %s", what, sqlite3_errmsg(dst));
        return -1;
    }
    int rc = sqlite3_backup_step(b, -1);
    int frc = sqlite3_backup_finish(b);
    if (rc != SQLITE_DONE || frc != SQLITE_OK) {
        const char *msg = rc == SQLITE_BUSY || rc == SQLITE_LOCKED
                              ? "the database is locked by another connection"
                              : sqlite3_errmsg(dst);
        *errmsg = xasprintf("%s: %s", what, msg);
        return -1;
    }
    return 0;
}

int backup_to_file(const char *db_path, const char *dest_path, char **errmsg)
{
    sqlite3 *src = NULL, *dst = NULL;
    char *err = NULL;
    int ret = -1;
    *errmsg = NULL;
    if (sqlite3_open_v2(db_path, &src, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        *errmsg = xasprintf("cannot open database %s: %s", db_path,
                          src ? sqlite3_errmsg(src) : "out of memory");
        goto cleanup;
    }
    sqlite3_busy_timeout(src, 5000);
    remove(dest_path); /* a stale file of the same name must not mix in */
    if (sqlite3_open_v2(dest_path, &dst, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, NULL) !=
        SQLITE_OK) {
        *errmsg = xasprintf("cannot create backup file %s: %s", dest_path,
                          dst ? sqlite3_errmsg(dst) : "out of memory");
        goto cleanup;
    }
    if (copy_pages(dst, src, "backup", errmsg) < 0)
        goto cleanup;
    /* The copied header says WAL when the source is; a download must be one
     * file, so switch the copy back to a rollback journal. */
    if (sqlite3_exec(dst, "PRAGMA journal_mode=DELETE", NULL, NULL, &err) != SQLITE_OK) {
        *errmsg = xasprintf("backup file %s: %s", dest_path, err ? err : sqlite3_errmsg(dst));
        goto cleanup;
    }
    ret = 0;
cleanup:
    sqlite3_free(err);
    sqlite3_close(dst);
    sqlite3_close(src);
    return ret;
}

static int int_pragma(sqlite3 *db, const char *sql, int *out)
{
    sqlite3_stmt *st = NULL;
    int rc = sqlite3_prepare_v2(db, sql, -1, &st, NULL);
    if (rc == SQLITE_OK && (rc = sqlite3_step(st)) == SQLITE_ROW) {
        *out = sqlite3_column_int(st, 0);
        rc = SQLITE_OK;
    }
    sqlite3_finalize(st);
    return rc == SQLITE_OK ? 0 : -1;
}

/* Checks an open connection; `path` is only for messages. */
static int check_open(sqlite3 *db, const char *path, int max_version, int *version,
                      char **errmsg)
{
    sqlite3_stmt *st = NULL;
    int v = 0, ret = -1;
    /* integrity_check returns one row "ok", or up to N rows of problems. */
    if (sqlite3_prepare_v2(db, "PRAGMA integrity_check(5)", -1, &st, NULL) != SQLITE_OK) {
        *errmsg = xasprintf("%s is not a readable SQLite database: %s", path, sqlite3_errmsg(db));
        goto cleanup;
    }
    int rc = sqlite3_step(st);
    if (rc != SQLITE_ROW) {
        *errmsg = xasprintf("%s is not a readable SQLite database: %s", path, sqlite3_errmsg(db));
        goto cleanup;
    }
    const char *first = (const char *)sqlite3_column_text(st, 0);
    if (!first || strcmp(first, "ok")) {
        *errmsg = xasprintf("%s fails its integrity check: %s", path, first ? first : "?");
        goto cleanup;
    }
    if (int_pragma(db, "PRAGMA user_version", &v) < 0) {
        *errmsg = xasprintf("%s: cannot read the schema version: %s", path, sqlite3_errmsg(db));
        goto cleanup;
    }
    if (v < 1) {
        *errmsg = xasprintf("%s has schema version %d: it is not a triad database", path, v);
        goto cleanup;
    }
    if (max_version > 0 && v > max_version) {
        *errmsg = xasprintf("%s has schema version %d, newer than this triad knows (%d): "
                          "restore it with a newer triad",
                          path, v, max_version);
        goto cleanup;
    }
    if (version)
        *version = v;
    ret = 0;
cleanup:
    sqlite3_finalize(st);
    return ret;
}

int backup_check(const char *path, int max_version, int *version, char **errmsg)
{
    sqlite3 *db = NULL;
    struct stat sb;
    *errmsg = NULL;
    if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        *errmsg = xasprintf("backup %s: no such file", path);
        return -1;
    }
    if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        *errmsg = xasprintf("cannot open backup %s: %s", path,
                          db ? sqlite3_errmsg(db) : "out of memory");
        sqlite3_close(db);
        return -1;
    }
    int ret = check_open(db, path, max_version, version, errmsg);
    sqlite3_close(db);
    return ret;
}

int backup_restore(const char *backup_path, const char *db_path, int max_version, int force,
                   char **errmsg)
{
    sqlite3 *src = NULL, *dst = NULL;
    char *err = NULL;
    struct stat sb;
    int ret = -1;
    *errmsg = NULL;
    if (backup_check(backup_path, max_version, NULL, errmsg) < 0)
        return -1;
    int exists = stat(db_path, &sb) == 0;
    if (exists && !force) {
        *errmsg = xasprintf("%s exists; pass --force to overwrite it with %s", db_path,
                          backup_path);
        return -1;
    }
    if (sqlite3_open_v2(backup_path, &src, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK ||
        sqlite3_open_v2(db_path, &dst, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, NULL) !=
            SQLITE_OK) {
        *errmsg = xasprintf("cannot open %s: %s", dst ? db_path : backup_path,
                          sqlite3_errmsg(dst ? dst : src));
        goto cleanup;
    }
    /* Every WAL connection holds a SHARED lock on the database file while it
     * is open, so an exclusive lock that cannot be had at once means another
     * process (a running server) has the database. With locking_mode
     * EXCLUSIVE the lock then stays ours until we close. */
    sqlite3_busy_timeout(dst, 0);
    if (sqlite3_exec(dst, "PRAGMA locking_mode=EXCLUSIVE; BEGIN EXCLUSIVE; COMMIT;", NULL, NULL,
                     &err) != SQLITE_OK) {
        int busy = sqlite3_errcode(dst) == SQLITE_BUSY || sqlite3_errcode(dst) == SQLITE_LOCKED;
        *errmsg = busy ? xasprintf("%s is in use by another process (a running triad serve?): "
                                 "stop it first, then restore",
                                 db_path)
                       : xasprintf("%s: %s", db_path, err ? err : sqlite3_errmsg(dst));
        goto cleanup;
    }
    if (copy_pages(dst, src, "restore", errmsg) < 0)
        goto cleanup;
    /* Re-check what we wrote, through the connection that holds the lock. */
    if (check_open(dst, db_path, max_version, NULL, errmsg) < 0)
        goto cleanup;
    ret = 0;
cleanup:
    sqlite3_free(err);
    sqlite3_close(src);
    if (dst && sqlite3_close(dst) != SQLITE_OK && ret == 0) {
        *errmsg = xasprintf("closing %s: %s", db_path, sqlite3_errmsg(dst));
        ret = -1;
    }
    return ret;
}
