/* import.c: classic head,near,far CSV and Salmon responses CSV -> triplets. */
#include "import.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "csv.h"
#include "xstr.h"

int import_format_from_name(const char *name)
{
    if (!strcmp(name, "classic"))
        return IMPORT_CLASSIC;
    if (!strcmp(name, "salmon"))
        return IMPORT_SALMON;
    return -1;
}

void import_rows_free(ImportRow *rows, int n_rows)
{
    for (int i = 0; rows && i < n_rows; i++)
        free(rows[i].worker);
    free(rows);
}

/* The stimulus named by s: an id, else a whole number < n_ids; -1 if neither. */
static int resolve(const char *s, const char *const *ids, int n_ids)
{
    while (isspace((unsigned char)*s))
        s++;
    size_t n = strlen(s);
    while (n && isspace((unsigned char)s[n - 1]))
        n--;
    for (int i = 0; i < n_ids; i++)
        if (strlen(ids[i]) == n && !strncmp(ids[i], s, n))
            return i;
    if (!n || n > 9)
        return -1;
    long v = 0;
    for (size_t k = 0; k < n; k++) {
        if (!isdigit((unsigned char)s[k]))
            return -1;
        v = 10 * v + (s[k] - '0');
    }
    return v < n_ids ? (int)v : -1;
}

static int col_of(const CsvReader *r, const char *name)
{
    for (int i = 0; i < r->n_fields; i++)
        if (!strcmp(r->fields[i], name))
            return i;
    return -1;
}

/* The column of a classic role by any of its published names (head,near,far;
 * head,close,far; anchor,positive,negative), or Salmon's. */
static int role_col(const CsvReader *r, ImportFormat fmt, int role)
{
    static const char *const classic[3][4] = {{"head", "anchor", NULL},
                                              {"near", "close", "positive", NULL},
                                              {"far", "negative", NULL}};
    static const char *const salmon[3] = {"head", "winner", "loser"};
    if (fmt == IMPORT_SALMON)
        return col_of(r, salmon[role]);
    for (int q = 0; classic[role][q]; q++) {
        int c = col_of(r, classic[role][q]);
        if (c >= 0)
            return c;
    }
    return -1;
}

int import_parse(const char *text, ImportFormat fmt, const char *const *ids, int n_ids, ImportRow **rows,
                 int *n_rows, char **errmsg)
{
    CsvReader r;
    ImportRow *out = NULL;
    int n = 0, cap = 0, ret = -1, rc;
    int c_head = 0, c_near = 1, c_far = 2, c_worker = -1, have_header = 0;
    static const char *const classic_names[] = {"head", "near", "far"};
    static const char *const salmon_names[] = {"head", "winner", "loser"};
    const char *const *names = fmt == IMPORT_SALMON ? salmon_names : classic_names;
    *rows = NULL;
    *n_rows = 0;
    *errmsg = NULL;
    csv_reader_init(&r, text);
    rc = csv_next(&r, errmsg);
    if (rc <= 0) {
        if (rc == 0)
            *errmsg = xasprintf("the file has no records");
        goto cleanup;
    }
    if (role_col(&r, fmt, 0) >= 0) {
        have_header = 1;
        int *cols[3] = {&c_head, &c_near, &c_far};
        for (int k = 0; k < 3; k++)
            if ((*cols[k] = role_col(&r, fmt, k)) < 0) {
                *errmsg = xasprintf("line 1: the header has no '%s' column", names[k]);
                goto cleanup;
            }
        c_worker = col_of(&r, fmt == IMPORT_SALMON ? "puid" : "worker_id");
        if (c_worker < 0 && fmt == IMPORT_CLASSIC)
            c_worker = col_of(&r, "worker");
    } else if (fmt == IMPORT_SALMON) {
        *errmsg = xasprintf("line 1: a Salmon responses CSV starts with a header naming "
                          "head, winner and loser");
        goto cleanup;
    }
    for (;;) {
        if (have_header && (rc = csv_next(&r, errmsg)) <= 0)
            break;
        have_header = 1; /* without a header the first record is data */
        int need = c_far > c_near ? c_far : c_near;
        need = need > c_head ? need : c_head;
        if (r.n_fields <= need) {
            *errmsg = xasprintf("line %d: %d fields, expected at least %d", r.line, r.n_fields,
                              need + 1);
            goto cleanup;
        }
        int cols[3] = {c_head, c_near, c_far}, v[3];
        for (int k = 0; k < 3; k++) {
            /* Salmon may write indices as floats ("3.0"). */
            char *f = r.fields[cols[k]];
            size_t fl = strlen(f);
            if (fmt == IMPORT_SALMON && fl > 2 && !strcmp(f + fl - 2, ".0"))
                f[fl - 2] = '\0';
            v[k] = resolve(f, ids, n_ids);
            if (v[k] < 0) {
                *errmsg = xasprintf("line %d, column '%s': '%s' is not a stimulus id or an index "
                                  "below %d",
                                  r.line, names[k], r.fields[cols[k]], n_ids);
                goto cleanup;
            }
        }
        if (v[0] == v[1] || v[0] == v[2] || v[1] == v[2]) {
            *errmsg = xasprintf("line %d: a triplet needs three different stimuli", r.line);
            goto cleanup;
        }
        if (n == cap) {
            cap = cap ? 2 * cap : 256;
            ImportRow *p = realloc(out, (size_t)cap * sizeof *p);
            if (!p) {
                *errmsg = xasprintf("out of memory");
                goto cleanup;
            }
            out = p;
        }
        const char *w = c_worker >= 0 && c_worker < r.n_fields ? r.fields[c_worker] : NULL;
        out[n] = (ImportRow){v[0], v[1], v[2], w && *w ? strdup(w) : NULL, r.line};
        n++;
    }
    if (rc < 0)
        goto cleanup;
    if (n == 0) {
        *errmsg = xasprintf("the file has a header but no triplets");
        goto cleanup;
    }
    *rows = out;
    *n_rows = n;
    out = NULL;
    ret = 0;
cleanup:
    import_rows_free(out, n);
    csv_reader_free(&r);
    return ret;
}
