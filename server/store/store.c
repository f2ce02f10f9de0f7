/* store.c: opening, migrating and closing the database. */
#include "store_internal.h"

#include <stdlib.h>
#include <string.h>

#include "log.h"
#include "migrations.h"

static int pragma_int(sqlite3 *db, const char *sql, int *out)
{
    sqlite3_stmt *q;
    if (sqlite3_prepare_v2(db, sql, -1, &q, NULL) != SQLITE_OK)
        return -1;
    int rc = sqlite3_step(q);
    *out = rc == SQLITE_ROW ? sqlite3_column_int(q, 0) : 0;
    sqlite3_finalize(q);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : -1;
}

/* Applies the migrations newer than PRAGMA user_version, one transaction each. */
static int migrate(Store *s, const char *path, char **errmsg)
{
    int version = 0, latest = 0;
    if (pragma_int(s->db, "PRAGMA user_version", &version) < 0)
        return store_db_err(s, path, errmsg);
    for (const Migration *m = migrations; m->name; m++)
        latest = m->version;
    if (version > latest) {
        set_err(errmsg, "%s: schema version %d is newer than this triad (%d)", path, version,
                latest);
        return -1;
    }
    for (const Migration *m = migrations; m->name; m++) {
        if (m->version <= version)
            continue;
        size_t len = 0;
        for (const char *const *l = m->lines; *l; l++)
            len += strlen(*l);
        char *body = malloc(len + 1), *sql = NULL;
        if (body) {
            body[0] = '\0';
            for (const char *const *l = m->lines; *l; l++)
                strcat(body, *l);
            sql = xasprintf("BEGIN IMMEDIATE;\n%s\nPRAGMA user_version = %d;\nCOMMIT;", body,
                            m->version);
            free(body);
        }
        char *err = NULL;
        int rc = sql ? sqlite3_exec(s->db, sql, NULL, NULL, &err) : SQLITE_NOMEM;
        free(sql);
        if (rc != SQLITE_OK) {
            set_err(errmsg, "%s: migration %s: %s", path, m->name, err ? err : "out of memory");
            sqlite3_free(err);
            sqlite3_exec(s->db, "ROLLBACK", NULL, NULL, NULL);
            return -1;
        }
        LOG(LOG_INFO, "%s: applied migration %s", path, m->name);
    }
    return 0;
}

Store *store_open(const char *path, char **errmsg)
{
    Store *s = calloc(1, sizeof *s);
    if (!s) {
        set_err(errmsg, "%s: out of memory", path);
        return NULL;
    }
    pthread_mutex_init(&s->mu, NULL);
    xrng_seed(&s->rng, 1);
    s->holes = 1; /* a restart looks once */
    if (sqlite3_open_v2(path, &s->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                        NULL) != SQLITE_OK) {
        set_err(errmsg, "%s: cannot open database: %s", path,
                s->db ? sqlite3_errmsg(s->db) : "out of memory");
        goto fail;
    }
    sqlite3_busy_timeout(s->db, 5000);
    /* WAL with synchronous=FULL: each COMMIT is fsync'ed before it returns, so an
     * acknowledged answer survives a crash of the process and of the machine. */
    char *err = NULL;
    if (sqlite3_exec(s->db, "PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL;"
                            " PRAGMA foreign_keys = ON;", NULL, NULL, &err) != SQLITE_OK) {
        set_err(errmsg, "%s: %s", path, err ? err : "cannot set pragmas");
        sqlite3_free(err);
        goto fail;
    }
    sqlite3_stmt *q;
    if (sqlite3_prepare_v2(s->db, "PRAGMA journal_mode", -1, &q, NULL) == SQLITE_OK) {
        int wal = sqlite3_step(q) == SQLITE_ROW && !strcmp(store_col_text(q, 0), "wal");
        sqlite3_finalize(q);
        if (!wal) {
            set_err(errmsg, "%s: cannot switch the database to WAL mode", path);
            goto fail;
        }
    }
    if (migrate(s, path, errmsg) < 0)
        goto fail;
    if (store_stmt_prepare_all(s, path, errmsg) < 0)
        goto fail;
    return s;
fail:
    store_close(s);
    return NULL;
}

void store_close(Store *s)
{
    if (!s)
        return;
    store_stmt_finalize_all(s);
    store_anchor_pool_free(s);
    store_fit_cache_free(s);
    sqlite3_close(s->db);
    pthread_mutex_destroy(&s->mu);
    free(s);
}

int store_schema_version(Store *s)
{
    int v = -1;
    pthread_mutex_lock(&s->mu);
    pragma_int(s->db, "PRAGMA user_version", &v);
    pthread_mutex_unlock(&s->mu);
    return v;
}

int store_ping(Store *s)
{
    pthread_mutex_lock(&s->mu);
    sqlite3_stmt *q = store_stmt(s, ST_EXP_GET);
    int rc = sqlite3_step(q);
    sqlite3_reset(q);
    pthread_mutex_unlock(&s->mu);
    return rc == SQLITE_ROW ? 0 : -1;
}

int store_bind_config(Store *s, const Config *cfg, char **errmsg)
{
    int rc = -1;
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0)
        goto cleanup;
    sqlite3_stmt *q = store_stmt(s, ST_EXP_GET);
    int have = sqlite3_step(q) == SQLITE_ROW;
    uint64_t seed = have ? (uint64_t)sqlite3_column_int64(q, 1) : (uint64_t)cfg->sampling.seed;
    sqlite3_reset(q);
    if (!have) {
        if (seed == 0 && os_random(&seed, sizeof seed) < 0) {
            set_err(errmsg, "cannot read /dev/urandom");
            goto cleanup;
        }
        seed &= 0x7fffffffffffffffULL; /* SQLite integers are signed */
        q = store_stmt(s, ST_EXP_INSERT);
        store_bind_text(q, 1, cfg->name);
        sqlite3_bind_int64(q, 2, (sqlite3_int64)seed);
        sqlite3_bind_int64(q, 3, now_ms());
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
        for (int i = 0; i < cfg->n_stimuli; i++) {
            q = store_stmt(s, ST_STIM_INSERT);
            sqlite3_bind_int(q, 1, i);
            store_bind_text(q, 2, cfg->stimuli[i].id);
            store_bind_text(q, 3, cfg->stimuli[i].image);
            if (store_step_done(s, q, errmsg) < 0)
                goto cleanup;
        }
    } else {
        /* Stored triplets are stimulus indices: the list must not change. */
        q = store_stmt(s, ST_STIM_LIST);
        int n = 0, bad = 0;
        while (sqlite3_step(q) == SQLITE_ROW) {
            const char *id = store_col_text(q, 1);
            if (n >= cfg->n_stimuli || strcmp(id, cfg->stimuli[n].id)) {
                set_err(errmsg, "%s: stimuli[%d]: the database has '%s' here; the stimulus list of"
                        " an existing experiment cannot change (use a new database)",
                        cfg->path, n, id);
                bad = 1;
                break;
            }
            n++;
        }
        sqlite3_reset(q);
        if (!bad && n != cfg->n_stimuli)
            set_err(errmsg, "%s: stimuli: the database has %d stimuli, the config %d; the stimulus"
                    " list of an existing experiment cannot change (use a new database)",
                    cfg->path, n, cfg->n_stimuli);
        if (bad || n != cfg->n_stimuli)
            goto cleanup;
        for (int i = 0; i < cfg->n_stimuli; i++) { /* images may be re-rendered or moved */
            q = store_stmt(s, ST_STIM_INSERT);
            sqlite3_bind_int(q, 1, i);
            store_bind_text(q, 2, cfg->stimuli[i].id);
            store_bind_text(q, 3, cfg->stimuli[i].image);
            if (store_step_done(s, q, errmsg) < 0)
                goto cleanup;
        }
    }
    /* Mix in the amount of data so a restart does not replay the same draws. */
    q = store_stmt(s, ST_TRIAL_COUNT);
    int64_t n_trials = sqlite3_step(q) == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    sqlite3_reset(q);
    xrng_seed(&s->rng, seed ^ ((uint64_t)n_trials * 0x9e3779b97f4a7c15ULL));
    if (store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    s->cfg = cfg;
    rc = 0;
cleanup:
    if (rc < 0)
        store_tx_rollback(s);
    pthread_mutex_unlock(&s->mu);
    return rc;
}
