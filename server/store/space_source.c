/* space_source.c: embeddings for the perceptual space, from `triad fit`
 * files and from the store's final fit.  See space_source.h. */
#define _GNU_SOURCE 1 /* getline */
#include "space_source.h"

#include <errno.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"
#include "xstr.h"

#define MAX_COLS 1000

void space_source_free(SpaceSource *src)
{
    if (!src)
        return;
    for (int i = 0; src->ids && i < src->n; i++)
        free(src->ids[i]);
    free(src->ids);
    free(src->X);
    free(src->explained);
    memset(src, 0, sizeof *src);
}

/* explained from eigenvalues (each over their sum), n of them. */
static double *explained_from(json_t *ev, int n)
{
    if (!json_is_array(ev) || (int)json_array_size(ev) < 1)
        return NULL;
    double *e = calloc((size_t)n, sizeof(double)), tr = 0;
    if (!e)
        return NULL;
    for (size_t k = 0; k < json_array_size(ev) && (int)k < n; k++) {
        double v = json_number_value(json_array_get(ev, k));
        e[k] = v > 0 ? v : 0;
        tr += e[k];
    }
    for (int k = 0; k < n; k++)
        e[k] = tr > 0 ? e[k] / tr : 0;
    return e;
}

/* coordinates (n rows of cols numbers) into out->X. */
static int rows_from(json_t *rows, SpaceSource *out, const char *what, char **errmsg)
{
    out->cols = (int)json_array_size(json_array_get(rows, 0));
    if (out->cols < 1 || out->cols > MAX_COLS) {
        set_err(errmsg, "%s: coordinates need 1-%d columns", what, MAX_COLS);
        return -1;
    }
    out->X = malloc((size_t)out->n * out->cols * sizeof(double));
    if (!out->X) {
        set_err(errmsg, "%s: out of memory", what);
        return -1;
    }
    for (int i = 0; i < out->n; i++) {
        json_t *row = json_array_get(rows, (size_t)i);
        if (!json_is_array(row) || (int)json_array_size(row) != out->cols) {
            set_err(errmsg, "%s: coordinates[%d] must be %d numbers", what, i, out->cols);
            return -1;
        }
        for (int c = 0; c < out->cols; c++) {
            json_t *v = json_array_get(row, (size_t)c);
            if (!json_is_number(v) || !isfinite(json_number_value(v))) {
                set_err(errmsg, "%s: coordinates[%d][%d] is not a finite number", what, i, c);
                return -1;
            }
            out->X[(size_t)i * out->cols + c] = json_number_value(v);
        }
    }
    return 0;
}

static int read_json(const char *path, SpaceSource *out, char **errmsg)
{
    json_error_t je;
    json_t *root = json_load_file(path, 0, &je);
    int rc = -1;
    if (!root) {
        set_err(errmsg, "%s:%d: %s", path, je.line, je.text);
        return -1;
    }
    json_t *ji = json_object_get(root, "ids"), *jc = json_object_get(root, "coordinates");
    if (!json_is_array(ji) || !json_is_array(jc) || json_array_size(ji) != json_array_size(jc) ||
        json_array_size(ji) < 1 || json_array_size(ji) > 100000) {
        set_err(errmsg, "%s: need arrays \"ids\" and \"coordinates\" of equal, non-zero length "
                        "(the JSON of triad fit)", path);
        goto cleanup;
    }
    out->n = (int)json_array_size(ji);
    out->ids = calloc((size_t)out->n, sizeof(char *));
    if (!out->ids)
        goto nomem;
    for (int i = 0; i < out->n; i++) {
        const char *id = json_string_value(json_array_get(ji, (size_t)i));
        if (!id || !id[0]) {
            set_err(errmsg, "%s: ids[%d] is not a non-empty string", path, i);
            goto cleanup;
        }
        if (!(out->ids[i] = xstrdup(id)))
            goto nomem;
    }
    if (rows_from(jc, out, path, errmsg) < 0)
        goto cleanup;
    json_t *ve = json_object_get(root, "variance_explained");
    if (json_is_array(ve) && (int)json_array_size(ve) >= 1) {
        out->explained = calloc((size_t)out->n, sizeof(double));
        if (!out->explained)
            goto nomem;
        for (size_t k = 0; k < json_array_size(ve) && (int)k < out->n; k++)
            out->explained[k] = json_number_value(json_array_get(ve, k));
    } else {
        out->explained = explained_from(json_object_get(root, "eigenvalues"), out->n);
    }
    json_t *jl = json_object_get(root, "lambda");
    out->lambda = json_is_number(jl) ? json_number_value(jl) : -1;
    rc = 0;
    goto cleanup;
nomem:
    set_err(errmsg, "%s: out of memory", path);
cleanup:
    json_decref(root);
    return rc;
}

static int read_csv(const char *path, SpaceSource *out, char **errmsg)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        set_err(errmsg, "%s: %s", path, strerror(errno));
        return -1;
    }
    char *line = NULL;
    size_t cap = 0;
    int lineno = 0, rc = -1, skip = -1, cap_n = 0;
    out->cols = -1;
    while (getline(&line, &cap, f) > 0) {
        lineno++;
        line[strcspn(line, "\r\n")] = 0;
        if (!line[0] || line[0] == '#')
            continue;
        if (lineno == 1 && !strncmp(line, "id,", 3)) { /* header: find an "index" column */
            int col = 0;
            for (char *p = line; *p; p++)
                if (*p == ',' && (++col, !strncmp(p + 1, "index", 5)) && (p[6] == ',' || !p[6]))
                    skip = col;
            continue;
        }
        if (out->n == cap_n) {
            cap_n = cap_n ? 2 * cap_n : 64;
            char **ni = realloc(out->ids, (size_t)cap_n * sizeof(char *));
            if (!ni)
                goto nomem;
            out->ids = ni;
        }
        char *save = NULL, *tok = strtok_r(line, ",", &save);
        double vals[MAX_COLS];
        int dd = 0, col = 0;
        if (!tok) {
            set_err(errmsg, "%s:%d: no id", path, lineno);
            goto cleanup;
        }
        char *id = xstrdup(tok);
        if (!id)
            goto nomem;
        out->ids[out->n] = id;
        out->n++;
        while ((tok = strtok_r(NULL, ",", &save))) {
            if (++col == skip)
                continue;
            char *end;
            double v = strtod(tok, &end);
            if (end == tok || *end || !isfinite(v) || dd == MAX_COLS) {
                set_err(errmsg, "%s:%d: '%s' is not a finite number (or more than %d columns)",
                        path, lineno, tok, MAX_COLS);
                goto cleanup;
            }
            vals[dd++] = v;
        }
        if (out->cols < 0)
            out->cols = dd;
        if (dd != out->cols || dd < 1) {
            set_err(errmsg, "%s:%d: %d coordinates, expected %d", path, lineno, dd,
                    out->cols < 1 ? 1 : out->cols);
            goto cleanup;
        }
        double *nx = realloc(out->X, (size_t)cap_n * dd * sizeof(double));
        if (!nx)
            goto nomem;
        out->X = nx;
        memcpy(out->X + (size_t)(out->n - 1) * dd, vals, (size_t)dd * sizeof(double));
    }
    if (out->n < 1) {
        set_err(errmsg, "%s: no points", path);
        goto cleanup;
    }
    out->lambda = -1;
    rc = 0;
    goto cleanup;
nomem:
    set_err(errmsg, "%s: out of memory", path);
cleanup:
    free(line);
    fclose(f);
    return rc;
}

int space_source_read(const char *path, SpaceSource *out, char **errmsg)
{
    memset(out, 0, sizeof *out);
    size_t len = strlen(path);
    int rc = len > 5 && !strcmp(path + len - 5, ".json") ? read_json(path, out, errmsg)
                                                         : read_csv(path, out, errmsg);
    if (rc < 0)
        space_source_free(out);
    return rc;
}

int space_source_final(Store *s, const char *const *ids, int n, int64_t known_created_at,
                       SpaceSource *out, char **errmsg)
{
    sqlite3_stmt *q = NULL;
    int rc = -1;
    json_t *X = NULL, *ev = NULL;
    pthread_mutex_lock(&s->mu);
    /* served by UNIQUE (kind, batch) */
    if (sqlite3_prepare_v2(s->db,
                           "SELECT batch, created_at, n, lambda, X, eigenvalues FROM embeddings"
                           " WHERE kind = 'final' ORDER BY batch DESC LIMIT 1",
                           -1, &q, NULL) != SQLITE_OK) {
        set_err(errmsg, "space: %s", sqlite3_errmsg(s->db));
        goto cleanup;
    }
    int st = sqlite3_step(q);
    if (st == SQLITE_DONE || (st == SQLITE_ROW && sqlite3_column_int64(q, 1) == known_created_at)) {
        rc = 0;
        goto cleanup;
    }
    if (st != SQLITE_ROW) {
        set_err(errmsg, "space: %s", sqlite3_errmsg(s->db));
        goto cleanup;
    }
    SpaceSource src = {0};
    src.batch = sqlite3_column_int(q, 0);
    src.created_at = sqlite3_column_int64(q, 1);
    src.n = sqlite3_column_int(q, 2);
    src.lambda = sqlite3_column_double(q, 3);
    const char *xt = (const char *)sqlite3_column_text(q, 4),
               *et = (const char *)sqlite3_column_text(q, 5);
    X = xt ? json_loads(xt, 0, NULL) : NULL;
    ev = et ? json_loads(et, 0, NULL) : NULL;
    if (src.n != n || !json_is_array(X) || (int)json_array_size(X) != n) {
        set_err(errmsg, "space: the final fit has %d points, the experiment %d stimuli", src.n, n);
        goto cleanup;
    }
    src.ids = calloc((size_t)n, sizeof(char *));
    if (!src.ids)
        goto nomem;
    for (int i = 0; i < n; i++)
        if (!(src.ids[i] = xstrdup(ids[i])))
            goto nomem_src;
    if (rows_from(X, &src, "space: final fit", errmsg) < 0) {
        space_source_free(&src);
        goto cleanup;
    }
    src.explained = explained_from(ev, n);
    *out = src;
    rc = 1;
    goto cleanup;
nomem_src:
    space_source_free(&src);
nomem:
    set_err(errmsg, "space: out of memory");
cleanup:
    sqlite3_finalize(q);
    pthread_mutex_unlock(&s->mu);
    json_decref(X);
    json_decref(ev);
    return rc;
}
