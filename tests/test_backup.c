/* test_backup.c: online backup snapshot, backup checks (integrity, schema
 * version), and restore, including the refusal while a server holds the db. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>
#include <sqlite3.h>

#include "backup.h"

static char dir[] = "/tmp/triad_backup_XXXXXX";

static char *path_in(const char *name)
{
    static char buf[4][256];
    static int k;
    char *p = buf[k++ % 4];
    snprintf(p, 256, "%s/%s", dir, name);
    return p;
}

static void exec_ok(sqlite3 *db, const char *sql)
{
    char *err = NULL;
    int rc = sqlite3_exec(db, sql, NULL, NULL, &err);
    if (rc != SQLITE_OK)
        fail_msg("%s: %s", sql, err);
}

/* A WAL database like the server's: schema version `version`, `rows` rows. */
static sqlite3 *make_db(const char *path, int version, int rows)
{
    sqlite3 *db = NULL;
    char sql[128];
    unlink(path);
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    exec_ok(db, "PRAGMA journal_mode=WAL; CREATE TABLE r(id INTEGER PRIMARY KEY, v TEXT);"
                "CREATE INDEX r_v ON r(v);");
    snprintf(sql, sizeof sql, "PRAGMA user_version=%d", version);
    exec_ok(db, sql);
    exec_ok(db, "BEGIN");
    for (int i = 0; i < rows; i++) {
        snprintf(sql, sizeof sql, "INSERT INTO r(v) VALUES('row %06d padding padding')", i);
        exec_ok(db, sql);
    }
    exec_ok(db, "COMMIT");
    return db;
}

static int count_rows(const char *path)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *st = NULL;
    int n = -1;
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM r", -1, &st, NULL) == SQLITE_OK &&
        sqlite3_step(st) == SQLITE_ROW)
        n = sqlite3_column_int(st, 0);
    sqlite3_finalize(st);
    sqlite3_close(db);
    return n;
}

static void backup_is_a_committed_snapshot(void **state)
{
    (void)state;
    sqlite3 *live = make_db(path_in("live.db"), 3, 200);
    /* A writer in the middle of a transaction: its rows are not in the copy,
     * and the copy does not wait for it (WAL). */
    sqlite3 *writer = NULL;
    assert_int_equal(sqlite3_open(path_in("live.db"), &writer), SQLITE_OK);
    exec_ok(writer, "BEGIN IMMEDIATE; INSERT INTO r(v) VALUES('uncommitted');");
    char *err = NULL;
    assert_int_equal(backup_to_file(path_in("live.db"), path_in("copy.db"), &err), 0);
    assert_null(err);
    exec_ok(writer, "COMMIT");
    assert_int_equal(count_rows(path_in("copy.db")), 200);
    assert_int_equal(count_rows(path_in("live.db")), 201);
    /* The copy is one self-contained file, not a WAL database. */
    assert_int_equal(access(path_in("copy.db-wal"), F_OK), -1);
    int version = 0;
    assert_int_equal(backup_check(path_in("copy.db"), 0, &version, &err), 0);
    assert_int_equal(version, 3);
    sqlite3_close(writer);
    sqlite3_close(live);
}

static void check_refuses_bad_backups(void **state)
{
    (void)state;
    char *err = NULL;
    sqlite3_close(make_db(path_in("v3.db"), 3, 10));
    assert_int_equal(backup_check(path_in("v3.db"), 2, NULL, &err), -1);
    assert_non_null(strstr(err, "newer"));
    free(err);
    err = NULL;
    sqlite3_close(make_db(path_in("v0.db"), 0, 10));
    assert_int_equal(backup_check(path_in("v0.db"), 0, NULL, &err), -1);
    assert_non_null(strstr(err, "not a triad database"));
    free(err);
    err = NULL;
    assert_int_equal(backup_check(path_in("missing.db"), 0, NULL, &err), -1);
    assert_non_null(strstr(err, "no such file"));
    free(err);
    err = NULL;
    FILE *f = fopen(path_in("junk.db"), "w");
    assert_non_null(f);
    for (int i = 0; i < 4096; i++)
        fputc('J', f);
    fclose(f);
    assert_int_equal(backup_check(path_in("junk.db"), 0, NULL, &err), -1);
    assert_non_null(err);
    free(err);
}

static void check_detects_corruption(void **state)
{
    (void)state;
    sqlite3 *db = make_db(path_in("c.db"), 1, 2000);
    sqlite3_close(db); /* checkpoints the WAL into the file */
    char *err = NULL;
    assert_int_equal(backup_check(path_in("c.db"), 0, NULL, &err), 0);
    /* Scribble over the middle of the file (table and index pages). */
    FILE *f = fopen(path_in("c.db"), "r+b");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    assert_true(size > 16 * 4096);
    for (long off = 3 * 4096 + 100; off < size - 4096; off += 4 * 4096) {
        fseek(f, off, SEEK_SET);
        for (int i = 0; i < 64; i++)
            fputc(0xA5, f);
    }
    fclose(f);
    assert_int_equal(backup_check(path_in("c.db"), 0, NULL, &err), -1);
    assert_non_null(err);
    free(err);
}

static void restore_creates_and_overwrites_with_force(void **state)
{
    (void)state;
    char *err = NULL;
    sqlite3_close(make_db(path_in("b.db"), 2, 50));
    unlink(path_in("new.db"));
    assert_int_equal(backup_restore(path_in("b.db"), path_in("new.db"), 2, 0, &err), 0);
    assert_null(err);
    assert_int_equal(count_rows(path_in("new.db")), 50);

    /* An existing database (WAL, other content) needs --force. */
    sqlite3_close(make_db(path_in("old.db"), 2, 7));
    assert_int_equal(backup_restore(path_in("b.db"), path_in("old.db"), 2, 0, &err), -1);
    assert_non_null(strstr(err, "--force"));
    free(err);
    err = NULL;
    assert_int_equal(count_rows(path_in("old.db")), 7);
    assert_int_equal(backup_restore(path_in("b.db"), path_in("old.db"), 2, 1, &err), 0);
    assert_int_equal(count_rows(path_in("old.db")), 50);
    int version = 0;
    assert_int_equal(backup_check(path_in("old.db"), 0, &version, &err), 0);
    assert_int_equal(version, 2);
    /* A backup that fails its check writes nothing. */
    sqlite3_close(make_db(path_in("v9.db"), 9, 3));
    assert_int_equal(backup_restore(path_in("v9.db"), path_in("old.db"), 2, 1, &err), -1);
    free(err);
    assert_int_equal(count_rows(path_in("old.db")), 50);
}

static void restore_refuses_a_database_in_use(void **state)
{
    (void)state;
    char *err = NULL;
    sqlite3_close(make_db(path_in("bk.db"), 1, 30));
    /* The "server": a WAL connection that has read the database and idles. */
    sqlite3 *server = make_db(path_in("served.db"), 1, 5);
    assert_int_equal(count_rows(path_in("served.db")), 5);
    assert_int_equal(backup_restore(path_in("bk.db"), path_in("served.db"), 0, 1, &err), -1);
    assert_non_null(strstr(err, "in use"));
    free(err);
    err = NULL;
    assert_int_equal(count_rows(path_in("served.db")), 5);
    sqlite3_close(server); /* the server stops */
    assert_int_equal(backup_restore(path_in("bk.db"), path_in("served.db"), 0, 1, &err), 0);
    assert_int_equal(count_rows(path_in("served.db")), 30);
}

static int setup(void **state)
{
    (void)state;
    return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(backup_is_a_committed_snapshot),
        cmocka_unit_test(check_refuses_bad_backups),
        cmocka_unit_test(check_detects_corruption),
        cmocka_unit_test(restore_creates_and_overwrites_with_force),
        cmocka_unit_test(restore_refuses_a_database_in_use),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
