/* store_embedding.c: the `embeddings` table (sql/002_adaptive.sql) and the
 * admin views of batches and embeddings (see store_embedding.h).  Statements
 * are prepared per call: these are rare (once per batch, admin requests). */
#include "store_embedding.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"

/* rows x cols row-major matrix as a JSON array of rows. */
static json_t *matrix_json(const double *a, int rows, int cols)
{
    json_t *m = json_array();
    for (int i = 0; i < rows; i++) {
        json_t *row = json_array();
        for (int j = 0; j < cols; j++)
            json_array_append_new(row, json_real(a[(size_t)i * cols + j]));
        json_array_append_new(m, row);
    }
    return m;
}

static json_t *vector_json(const double *a, int n)
{
    json_t *v = json_array();
    for (int i = 0; i < n; i++)
        json_array_append_new(v, json_real(a[i]));
    return v;
}

static int prep(Store *s, const char *sql, sqlite3_stmt **q, char **errmsg)
{
    if (sqlite3_prepare_v2(s->db, sql, -1, q, NULL) != SQLITE_OK) {
        set_err(errmsg, "embeddings: %s", sqlite3_errmsg(s->db));
        return -1;
    }
    return 0;
}

static int bind_json(sqlite3_stmt *q, int i, json_t *j)
{
    char *txt = json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17));
    if (!txt)
        return -1;
    sqlite3_bind_text(q, i, txt, -1, free);
    return 0;
}

int store_embedding_put(Store *s, const char *kind, int batch, int responses,
                        const AdaptiveResult *r, const char *noise_model, json_t *metrics,
                        int64_t now, char **errmsg)
{
    int rc = -1;
    sqlite3_stmt *q = NULL;
    json_t *K = matrix_json(r->K, r->n, r->n), *X = matrix_json(r->X, r->n, r->d),
           *ev = vector_json(r->evals, r->n), *none = metrics ? NULL : json_object();
    pthread_mutex_lock(&s->mu);
    if (prep(s,
             "INSERT OR REPLACE INTO embeddings (kind, batch, created_at, responses, n, dims, lambda,"
             " objective, noise_model, noise, mean_ig, K, X, eigenvalues, metrics)"
             " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
             &q, errmsg) < 0)
        goto cleanup;
    sqlite3_bind_text(q, 1, kind, -1, SQLITE_STATIC);
    sqlite3_bind_int(q, 2, batch);
    sqlite3_bind_int64(q, 3, now);
    sqlite3_bind_int(q, 4, responses);
    sqlite3_bind_int(q, 5, r->n);
    sqlite3_bind_int(q, 6, r->d);
    sqlite3_bind_double(q, 7, r->lambda);
    sqlite3_bind_double(q, 8, r->fit.objective);
    sqlite3_bind_text(q, 9, noise_model, -1, SQLITE_STATIC);
    sqlite3_bind_double(q, 10, r->noise.theta);
    if (r->count > 0)
        sqlite3_bind_double(q, 11, r->mean_ig);
    if (bind_json(q, 12, K) < 0 || bind_json(q, 13, X) < 0 || bind_json(q, 14, ev) < 0 ||
        bind_json(q, 15, metrics ? metrics : none) < 0) {
        set_err(errmsg, "embeddings: out of memory");
        goto cleanup;
    }
    /* One statement, so one implicit transaction: committed when it returns. */
    if (sqlite3_step(q) != SQLITE_DONE) {
        set_err(errmsg, "embeddings: insert: %s", sqlite3_errmsg(s->db));
        goto cleanup;
    }
    rc = 0;
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    json_decref(K);
    json_decref(X);
    json_decref(ev);
    json_decref(none);
    return rc;
}

int store_fit_latest_id_locked(Store *s, int n, int64_t *id, char **errmsg)
{
    sqlite3_stmt *q = store_stmt(s, ST_FIT_LATEST_ID);
    sqlite3_bind_int(q, 1, n);
    int st = sqlite3_step(q);
    *id = st == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    sqlite3_reset(q);
    if (st != SQLITE_ROW && st != SQLITE_DONE)
        return store_db_err(s, "newest fit", errmsg);
    return st == SQLITE_ROW;
}

int store_fit_latest_locked(Store *s, int n, LatestFit *f, char **errmsg)
{
    int rc = -1;
    sqlite3_stmt *q = NULL;
    int64_t id;
    memset(f, 0, sizeof *f);
    int have = store_fit_latest_id_locked(s, n, &id, errmsg);
    if (have <= 0)
        return have;
    if (prep(s, "SELECT K, noise_model, noise FROM embeddings WHERE id = ?1", &q, errmsg) < 0)
        goto cleanup;
    sqlite3_bind_int64(q, 1, id);
    int st = sqlite3_step(q);
    if (st == SQLITE_DONE) {
        rc = 0;
        goto cleanup;
    }
    if (st != SQLITE_ROW) {
        set_err(errmsg, "embeddings: %s", sqlite3_errmsg(s->db));
        goto cleanup;
    }
    json_t *m = json_loads(store_col_text(q, 0), 0, NULL);
    double *k = malloc((size_t)n * n * sizeof *k);
    int ok = m && k && json_array_size(m) == (size_t)n &&
             resp_model_parse(store_col_text(q, 1), &f->model.kind) == 0;
    for (int i = 0; ok && i < n; i++) {
        json_t *row = json_array_get(m, (size_t)i);
        ok = json_array_size(row) == (size_t)n;
        for (int j = 0; ok && j < n; j++)
            k[(size_t)j * n + i] = json_number_value(json_array_get(row, (size_t)j));
    }
    json_decref(m);
    f->model.theta = sqlite3_column_double(q, 2);
    if (!ok || !(f->model.theta > 0)) {
        free(k);
        rc = 0; /* unreadable: as if there were none */
        goto cleanup;
    }
    f->id = id;
    f->K = k;
    rc = 1;
cleanup:
    sqlite3_finalize(q);
    return rc;
}

void store_fit_cache_free(Store *s)
{
    if (s->fit_cache)
        free(s->fit_cache->K);
    free(s->fit_cache);
    s->fit_cache = NULL;
}

int store_fit_cached_locked(Store *s, const LatestFit **f, char **errmsg)
{
    int n = s->cfg->n_stimuli;
    int64_t id;
    *f = NULL;
    int have = store_fit_latest_id_locked(s, n, &id, errmsg);
    if (have <= 0)
        return have;
    if (!s->fit_cache || s->fit_cache->id != id) {
        store_fit_cache_free(s);
        LatestFit *c = calloc(1, sizeof *c);
        if (!c) {
            set_err(errmsg, "out of memory");
            return -1;
        }
        if (store_fit_latest_locked(s, n, c, errmsg) < 0) {
            free(c);
            return -1;
        }
        c->id = id; /* K NULL: unreadable, kept so that it is not read again */
        s->fit_cache = c;
    }
    *f = s->fit_cache->K ? s->fit_cache : NULL;
    return 0;
}

int store_embedding_latest_K(Store *s, int n, double **K, char **errmsg)
{
    LatestFit f;
    pthread_mutex_lock(&s->mu);
    int rc = store_fit_latest_locked(s, n, &f, errmsg);
    pthread_mutex_unlock(&s->mu);
    *K = f.K;
    return rc;
}

static json_t *iso_col(sqlite3_stmt *q, int i)
{
    if (sqlite3_column_type(q, i) == SQLITE_NULL)
        return json_null();
    char buf[32];
    format_iso_ms(sqlite3_column_int64(q, i), buf);
    return json_string(buf);
}

static json_t *text_json(sqlite3_stmt *q, int i)
{
    const char *t = store_col_text(q, i);
    json_t *j = t ? json_loads(t, 0, NULL) : NULL;
    return j ? j : json_null();
}

/* One embeddings row (columns as in EMB_COLS) as JSON; coordinates keyed by
 * stimulus id when ids is non-NULL. */
#define EMB_COLS "kind, batch, created_at, responses, n, dims, lambda, objective, noise_model, noise," \
                 " mean_ig, X, eigenvalues, metrics, K"
static json_t *embedding_row(sqlite3_stmt *q, const Config *cfg, int with_K)
{
    json_t *e = json_pack("{s:s, s:i, s:o, s:i, s:i, s:f, s:f, s:s, s:f}", "kind", store_col_text(q, 0),
                          "batch", sqlite3_column_int(q, 1), "created_at", iso_col(q, 2),
                          "responses", sqlite3_column_int(q, 3), "dims", sqlite3_column_int(q, 5),
                          "lambda", sqlite3_column_double(q, 6), "objective",
                          sqlite3_column_double(q, 7), "noise_model", store_col_text(q, 8), "noise",
                          sqlite3_column_double(q, 9));
    if (!e)
        return NULL;
    json_object_set_new(e, "mean_ig", sqlite3_column_type(q, 10) == SQLITE_NULL
                                          ? json_null()
                                          : json_real(sqlite3_column_double(q, 10)));
    int n = sqlite3_column_int(q, 4);
    json_t *X = text_json(q, 11), *ev = text_json(q, 12);
    /* Variance explained: each eigenvalue over the trace. */
    double tr = 0;
    for (size_t k = 0; k < json_array_size(ev); k++)
        tr += json_number_value(json_array_get(ev, k));
    json_t *var = json_array();
    for (size_t k = 0; k < json_array_size(ev); k++)
        json_array_append_new(var, json_real(tr > 0 ? json_number_value(json_array_get(ev, k)) / tr : 0));
    json_t *coords = json_object();
    for (int i = 0; i < n && cfg && i < cfg->n_stimuli; i++)
        json_object_set(coords, cfg->stimuli[i].id, json_array_get(X, (size_t)i));
    json_object_set_new(e, "coordinates", coords);
    json_object_set_new(e, "eigenvalues", ev);
    json_object_set_new(e, "variance_explained", var);
    json_object_set_new(e, "metrics", text_json(q, 13));
    if (with_K)
        json_object_set_new(e, "K", text_json(q, 14));
    json_decref(X);
    return e;
}

int store_batches_json(Store *s, int with_K, json_t **out, char **errmsg)
{
    int rc = -1;
    sqlite3_stmt *qb = NULL, *qt = NULL, *qe = NULL;
    json_t *list = json_array();
    const Config *cfg = s->cfg;
    pthread_mutex_lock(&s->mu);
    sqlite3_exec(s->db, "BEGIN", NULL, NULL, NULL); /* one snapshot */
    if (prep(s, "SELECT idx, state, selector, created_at, completed_at, metrics, fallback"
                " FROM batches ORDER BY idx",
             &qb, errmsg) < 0 ||
        /* served by UNIQUE (batch, a, b, c) */
        prep(s, "SELECT a, b, c, score, n_accepted FROM batch_triplets WHERE batch = ?1"
                " ORDER BY score DESC, a, b, c", &qt, errmsg) < 0 ||
        prep(s, "SELECT " EMB_COLS " FROM embeddings WHERE kind = 'batch' AND batch = ?1", &qe,
             errmsg) < 0)
        goto cleanup;
    while (sqlite3_step(qb) == SQLITE_ROW) {
        int idx = sqlite3_column_int(qb, 0);
        json_t *b = json_pack("{s:i, s:s, s:s, s:o, s:o, s:o}", "index", idx, "state",
                              store_col_text(qb, 1), "selector", store_col_text(qb, 2), "created_at",
                              iso_col(qb, 3), "completed_at", iso_col(qb, 4), "metrics",
                              text_json(qb, 5));
        if (!b)
            goto oom;
        json_object_set_new(b, "fallback", sqlite3_column_type(qb, 6) == SQLITE_NULL
                                               ? json_null()
                                               : json_string(store_col_text(qb, 6)));
        json_t *tri = json_array();
        double sum = 0;
        int cnt = 0, nscored = 0;
        sqlite3_reset(qt);
        sqlite3_bind_int(qt, 1, idx);
        while (sqlite3_step(qt) == SQLITE_ROW) {
            json_t *ids = json_array();
            for (int k = 0; k < 3; k++) {
                int si = sqlite3_column_int(qt, k);
                json_array_append_new(ids, json_string(si < cfg->n_stimuli ? cfg->stimuli[si].id : "?"));
            }
            json_t *t = json_pack("{s:o, s:i}", "stimuli", ids, "accepted", sqlite3_column_int(qt, 4));
            if (sqlite3_column_type(qt, 3) != SQLITE_NULL) {
                double ig = sqlite3_column_double(qt, 3);
                json_object_set_new(t, "info_gain", json_real(ig));
                sum += ig;
                nscored++;
            }
            json_array_append_new(tri, t);
            cnt++;
        }
        json_object_set_new(b, "n_triplets", json_integer(cnt));
        json_object_set_new(b, "mean_info_gain", nscored ? json_real(sum / nscored) : json_null());
        json_object_set_new(b, "triplets", tri);
        sqlite3_reset(qe);
        sqlite3_bind_int(qe, 1, idx);
        json_object_set_new(b, "embedding", sqlite3_step(qe) == SQLITE_ROW
                                                ? embedding_row(qe, cfg, with_K)
                                                : json_null());
        json_array_append_new(list, b);
    }
    *out = json_pack("{s:o}", "batches", list);
    list = NULL;
    rc = *out ? 0 : -1;
    if (rc < 0)
        set_err(errmsg, "batches: out of memory");
    goto cleanup;
oom:
    set_err(errmsg, "batches: out of memory");
cleanup:
    sqlite3_finalize(qb);
    sqlite3_finalize(qt);
    sqlite3_finalize(qe);
    sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL);
    pthread_mutex_unlock(&s->mu);
    json_decref(list);
    return rc;
}

int store_embedding_json(Store *s, json_t **out, char **errmsg)
{
    int rc = -1;
    sqlite3_stmt *qc = NULL, *qf = NULL, *qx = NULL;
    const Config *cfg = s->cfg;
    pthread_mutex_lock(&s->mu);
    sqlite3_exec(s->db, "BEGIN", NULL, NULL, NULL);
    if (prep(s, "SELECT " EMB_COLS " FROM embeddings ORDER BY batch DESC, kind = 'final' DESC LIMIT 1",
             &qc, errmsg) < 0 ||
        prep(s, "SELECT " EMB_COLS " FROM embeddings WHERE kind = 'final' ORDER BY batch DESC LIMIT 1",
             &qf, errmsg) < 0 ||
        prep(s, "SELECT state FROM experiment WHERE id = 1", &qx, errmsg) < 0)
        goto cleanup;
    json_t *cur = sqlite3_step(qc) == SQLITE_ROW ? embedding_row(qc, cfg, 0) : json_null();
    json_t *fin = sqlite3_step(qf) == SQLITE_ROW ? embedding_row(qf, cfg, 0) : json_null();
    const char *state = sqlite3_step(qx) == SQLITE_ROW ? store_col_text(qx, 0) : NULL;
    *out = json_pack("{s:s?, s:o, s:o}", "experiment_state", state, "current", cur ? cur : json_null(),
                     "final", fin ? fin : json_null());
    if (!*out) {
        set_err(errmsg, "embedding: out of memory");
        goto cleanup;
    }
    rc = 0;
cleanup:
    sqlite3_finalize(qc);
    sqlite3_finalize(qf);
    sqlite3_finalize(qx);
    sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL);
    pthread_mutex_unlock(&s->mu);
    return rc;
}

int store_fits_json(Store *s, json_t **out, char **errmsg)
{
    int rc = -1, st;
    sqlite3_stmt *q = NULL;
    json_t *list = json_array();
    *out = NULL;
    pthread_mutex_lock(&s->mu);
    /* served by UNIQUE (kind, batch) */
    if (!list || prep(s,
                      "SELECT kind, batch, responses, dims, lambda, objective, noise, metrics"
                      " FROM embeddings ORDER BY batch, kind = 'final'",
                      &q, errmsg) < 0)
        goto cleanup;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        json_t *f = json_pack("{s:s, s:i, s:i, s:i, s:f, s:f, s:f, s:o}", "kind", store_col_text(q, 0),
                              "batch", sqlite3_column_int(q, 1), "responses",
                              sqlite3_column_int(q, 2), "dims", sqlite3_column_int(q, 3),
                              "lambda", sqlite3_column_double(q, 4), "objective",
                              sqlite3_column_double(q, 5), "noise", sqlite3_column_double(q, 6),
                              "metrics", text_json(q, 7));
        if (!f || json_array_append_new(list, f) < 0) {
            set_err(errmsg, "fits: out of memory");
            goto cleanup;
        }
    }
    if (st != SQLITE_DONE) {
        set_err(errmsg, "fits: %s", sqlite3_errmsg(s->db));
        goto cleanup;
    }
    *out = json_pack("{s:o}", "fits", list);
    list = NULL;
    if (!*out) {
        set_err(errmsg, "fits: out of memory");
        goto cleanup;
    }
    rc = 0;
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    json_decref(list);
    return rc;
}

int store_final_lambda_at(const char *path, double *lambda)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *q = NULL;
    int found = 0;
    if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK &&
        sqlite3_prepare_v2(db, "SELECT lambda, batch FROM embeddings WHERE kind = 'final' "
                           "ORDER BY batch DESC LIMIT 1", -1, &q, NULL) == SQLITE_OK &&
        sqlite3_step(q) == SQLITE_ROW) {
        *lambda = sqlite3_column_double(q, 0);
        found = 1;
    }
    sqlite3_finalize(q);
    sqlite3_close(db);
    return found;
}
