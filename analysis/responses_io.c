/* responses_io.c: the four response formats -> aggregated Triplet records. */
#define _GNU_SOURCE 1 /* memmem */
#include "responses_io.h"

#include <ctype.h>
#include <errno.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "xstr.h"

/* A response before its names are mapped to indices. */
typedef struct {
    char *name[3]; /* owned */
    TripletKind kind;
    double w;
} RawResp;

typedef struct {
    RawResp *r;
    size_t len, cap;
    size_t skipped;
} RawList;

int responses_format_parse(const char *name)
{
    static const char *names[] = {"auto", "export", "odd", "classic", "merl"};
    for (int q = 0; q < 5; q++)
        if (!strcmp(name, names[q]))
            return q;
    return -1;
}

const char *responses_format_name(ResponseFormat f)
{
    switch (f) {
    case RESP_AUTO: return "auto";
    case RESP_EXPORT: return "export";
    case RESP_ODD: return "odd";
    case RESP_CLASSIC: return "classic";
    case RESP_MERL: return "merl";
    }
    return "?";
}

static void raw_free(RawList *l)
{
    for (size_t q = 0; q < l->len; q++)
        for (int c = 0; c < 3; c++)
            free(l->r[q].name[c]);
    free(l->r);
    memset(l, 0, sizeof *l);
}

static int raw_push(RawList *l, const char *a, const char *b, const char *c, TripletKind kind,
                    double w)
{
    if (l->len == l->cap) {
        size_t cap = l->cap ? 2 * l->cap : 256;
        RawResp *r = realloc(l->r, cap * sizeof *r);
        if (!r)
            return -1;
        l->r = r;
        l->cap = cap;
    }
    RawResp *x = &l->r[l->len];
    x->name[0] = xstrdup(a);
    x->name[1] = xstrdup(b);
    x->name[2] = xstrdup(c);
    x->kind = kind;
    x->w = w;
    if (!x->name[0] || !x->name[1] || !x->name[2]) {
        for (int q = 0; q < 3; q++)
            free(x->name[q]);
        return -1;
    }
    l->len++;
    return 0;
}

static char *slurp(const char *path, size_t *len, char **errmsg)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        put_err(errmsg, "%s: %s", path, strerror(errno));
        return NULL;
    }
    size_t cap = 1 << 16, n = 0;
    char *buf = malloc(cap + 1);
    while (buf) {
        size_t got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (n < cap)
            break;
        cap *= 2;
        char *nb = realloc(buf, cap + 1);
        if (!nb) {
            free(buf);
            buf = NULL;
        } else {
            buf = nb;
        }
    }
    int bad = ferror(f);
    fclose(f);
    if (!buf || bad) {
        free(buf);
        put_err(errmsg, "%s: read failed", path);
        return NULL;
    }
    buf[n] = 0;
    *len = n;
    return buf;
}

/* Splits one CSV record starting at *pos (RFC 4180 quoting) into fields,
 * NUL-terminating them in place.  Returns the field count (≤ max), and
 * advances *pos past the record's line end; -1 at end of input. */
static int csv_record(char *buf, size_t len, size_t *pos, char **fields, int max)
{
    size_t p = *pos;
    if (p >= len)
        return -1;
    int nf = 0;
    for (;;) {
        char *out = buf + p, *start = out;
        if (p < len && buf[p] == '"') {
            p++;
            while (p < len) {
                if (buf[p] == '"') {
                    if (p + 1 < len && buf[p + 1] == '"') {
                        *out++ = '"';
                        p += 2;
                        continue;
                    }
                    p++;
                    break;
                }
                *out++ = buf[p++];
            }
            while (p < len && buf[p] != ',' && buf[p] != '\n' && buf[p] != '\r')
                p++;
        } else {
            while (p < len && buf[p] != ',' && buf[p] != '\n' && buf[p] != '\r')
                out++, p++;
        }
        char sep = p < len ? buf[p] : '\n';
        *out = 0; /* may overwrite buf[p]: decide on the saved sep */
        if (nf < max)
            fields[nf++] = start;
        if (p < len)
            p++;
        if (sep == ',')
            continue;
        if (sep == '\r' && p < len && buf[p] == '\n')
            p++;
        break;
    }
    *pos = p;
    return nf;
}

static char *trim(char *s)
{
    while (isspace((unsigned char)*s))
        s++;
    size_t l = strlen(s);
    while (l > 0 && isspace((unsigned char)s[l - 1]))
        s[--l] = 0;
    return s;
}

static int is_uint(const char *s)
{
    if (!*s || strlen(s) > 9)
        return 0;
    for (; *s; s++)
        if (!isdigit((unsigned char)*s))
            return 0;
    return 1;
}

static int in_ids(const char *s, const char *const *ids, int nids)
{
    for (int q = 0; q < nids; q++)
        if (!strcmp(ids[q], s))
            return 1;
    return 0;
}

static int read_export(const char *path, char *buf, size_t len, RawList *l, char **errmsg)
{
    char *f[64];
    size_t pos = 0;
    int nf = csv_record(buf, len, &pos, f, 64);
    int ckind = -1, ca = -1, cb = -1, codd = -1, crej = -1, cout = -1;
    for (int q = 0; q < nf; q++) {
        char *h = trim(f[q]);
        if (!strcmp(h, "kind")) ckind = q;
        else if (!strcmp(h, "chosen_a")) ca = q;
        else if (!strcmp(h, "chosen_b")) cb = q;
        else if (!strcmp(h, "odd")) codd = q;
        else if (!strcmp(h, "rejected")) crej = q;
        else if (!strcmp(h, "outcome")) cout = q;
    }
    if (ca < 0 || cb < 0 || codd < 0) {
        put_err(errmsg, "%s: export CSV needs columns chosen_a, chosen_b, odd", path);
        return -1;
    }
    int need = ca > cb ? ca : cb;
    if (codd > need) need = codd;
    int line = 1;
    while ((nf = csv_record(buf, len, &pos, f, 64)) >= 0) {
        line++;
        if (nf == 1 && !*trim(f[0]))
            continue; /* blank line */
        if (nf <= need) {
            put_err(errmsg, "%s:%d: %d fields, expected at least %d", path, line, nf,
                                    need + 1);
            return -1;
        }
        const char *kind = ckind >= 0 && ckind < nf ? trim(f[ckind]) : "test";
        const char *rej = crej >= 0 && crej < nf ? trim(f[crej]) : "0";
        const char *out = cout >= 0 && cout < nf ? trim(f[cout]) : "accepted";
        if (strcmp(kind, "test") || strcmp(rej, "0") || strcmp(out, "accepted")) {
            l->skipped++;
            continue;
        }
        if (raw_push(l, trim(f[ca]), trim(f[cb]), trim(f[codd]), TRIPLET_ODD, 1) != 0)
            goto nomem;
    }
    return 0;
nomem:
    put_err(errmsg, "%s: out of memory", path);
    return -1;
}

/* A first line is a header when its fields are header words, or, with an id
 * list, when one of them is not an id. */
static int is_header(const char *a, const char *b, const char *c, const char *const *ids,
                     int nids)
{
    static const char *words[] = {"i", "j", "k", "head", "near", "far", "odd", "a", "b", "c"};
    const char *f[3] = {a, b, c};
    int wordy = 1, unknown = 0;
    for (int q = 0; q < 3; q++) {
        int w = 0;
        for (size_t z = 0; z < sizeof words / sizeof words[0]; z++)
            if (!strcasecmp(f[q], words[z]))
                w = 1;
        wordy &= w;
        if (ids && !in_ids(f[q], ids, nids))
            unknown = 1;
    }
    return wordy || unknown;
}

static int read_plain(const char *path, char *buf, size_t len, TripletKind kind,
                      const char *const *ids, int nids, RawList *l, char **errmsg)
{
    char *f[8];
    size_t pos = 0;
    int nf, line = 0;
    while ((nf = csv_record(buf, len, &pos, f, 8)) >= 0) {
        line++;
        if (nf == 1 && !*trim(f[0]))
            continue;
        if (nf > 0 && trim(f[0])[0] == '#')
            continue;
        if (nf != 3) {
            put_err(errmsg, "%s:%d: %d fields, expected 3", path, line, nf);
            return -1;
        }
        char *a = trim(f[0]), *b = trim(f[1]), *c = trim(f[2]);
        if (l->len == 0 && is_header(a, b, c, ids, nids))
            continue;
        if (raw_push(l, a, b, c, kind, 1) != 0) {
            put_err(errmsg, "%s: out of memory", path);
            return -1;
        }
    }
    return 0;
}

static int json_name(json_t *v, char *out, size_t cap)
{
    if (json_is_integer(v)) {
        if (json_integer_value(v) < 0)
            return -1;
        snprintf(out, cap, "%lld", (long long)json_integer_value(v));
        return 0;
    }
    if (json_is_string(v)) {
        snprintf(out, cap, "%s", json_string_value(v));
        return 0;
    }
    return -1;
}

static int read_merl(const char *path, const char *buf, size_t len, RawList *l, char **errmsg)
{
    json_error_t je;
    json_t *root = json_loadb(buf, len, 0, &je);
    int rc = -1;
    if (!root) {
        put_err(errmsg, "%s:%d: JSON: %s", path, je.line, je.text);
        return -1;
    }
    json_t *ans = json_object_get(root, "answers"), *agr = json_object_get(root, "agreement");
    if (!json_is_array(ans) || !json_is_array(agr) || json_array_size(ans) != json_array_size(agr)) {
        put_err(errmsg, "%s: need arrays \"answers\" and \"agreement\" of equal length",
                                path);
        goto cleanup;
    }
    for (size_t q = 0; q < json_array_size(ans); q++) {
        json_t *a = json_array_get(ans, q), *g = json_array_get(agr, q);
        char nm[3][256];
        if (!json_is_array(a) || json_array_size(a) != 3 || !json_is_array(g) ||
            json_array_size(g) != 2) {
            put_err(errmsg, "%s: answers[%zu] must be [ref, a, b] and agreement[%zu] "
                                    "[va, vb]", path, q, q);
            goto cleanup;
        }
        for (int c = 0; c < 3; c++)
            if (json_name(json_array_get(a, c), nm[c], sizeof nm[c]) != 0) {
                put_err(errmsg, "%s: answers[%zu][%d] is not a name or index >= 0",
                                        path, q, c);
                goto cleanup;
            }
        json_t *va = json_array_get(g, 0), *vb = json_array_get(g, 1);
        if (!json_is_number(va) || !json_is_number(vb) || json_number_value(va) < 0 ||
            json_number_value(vb) < 0) {
            put_err(errmsg, "%s: agreement[%zu] must be two counts >= 0", path, q);
            goto cleanup;
        }
        /* agreement[0] votes "ref nearer a than b", agreement[1] the converse */
        if (json_number_value(va) > 0 &&
            raw_push(l, nm[0], nm[1], nm[2], TRIPLET_CLASSIC, json_number_value(va)) != 0)
            goto nomem;
        if (json_number_value(vb) > 0 &&
            raw_push(l, nm[0], nm[2], nm[1], TRIPLET_CLASSIC, json_number_value(vb)) != 0)
            goto nomem;
    }
    rc = 0;
    goto cleanup;
nomem:
    put_err(errmsg, "%s: out of memory", path);
cleanup:
    json_decref(root);
    return rc;
}

static int str_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Maps names to indices (see the header) and fills out->ids, out->n. */
static int map_names(const char *path, RawList *l, const char *const *ids, int nids,
                     int allow_int, ResponseSet *out, int *idx, char **errmsg)
{
    size_t total = 3 * l->len;
    if (ids) {
        out->n = nids;
        out->ids = calloc((size_t)(nids ? nids : 1), sizeof(char *));
        if (!out->ids)
            goto nomem;
        for (int q = 0; q < nids; q++)
            if (!(out->ids[q] = xstrdup(ids[q])))
                goto nomem;
        for (size_t q = 0; q < total; q++) {
            const char *s = l->r[q / 3].name[q % 3];
            idx[q] = -1;
            for (int z = 0; z < nids; z++)
                if (!strcmp(ids[z], s)) {
                    idx[q] = z;
                    break;
                }
            if (idx[q] < 0) {
                put_err(errmsg, "%s: stimulus '%s' is not in the id list", path, s);
                return -1;
            }
        }
        return 0;
    }
    int all_int = allow_int;
    long maxv = -1;
    for (size_t q = 0; q < total && all_int; q++) {
        const char *s = l->r[q / 3].name[q % 3];
        if (!is_uint(s))
            all_int = 0;
        else if (atol(s) > maxv)
            maxv = atol(s);
    }
    if (all_int) {
        if (maxv > 1000000) {
            put_err(errmsg, "%s: stimulus index %ld is too large", path, maxv);
            return -1;
        }
        out->n = (int)(maxv + 1);
        out->ids = calloc((size_t)(out->n ? out->n : 1), sizeof(char *));
        if (!out->ids)
            goto nomem;
        for (int q = 0; q < out->n; q++)
            if (!(out->ids[q] = xasprintf("%d", q))) {
                out->ids[q] = NULL;
                goto nomem;
            }
        for (size_t q = 0; q < total; q++)
            idx[q] = atoi(l->r[q / 3].name[q % 3]);
        return 0;
    }
    /* alphabetical order of the names seen */
    char **names = malloc((total ? total : 1) * sizeof(char *));
    if (!names)
        goto nomem;
    for (size_t q = 0; q < total; q++)
        names[q] = l->r[q / 3].name[q % 3];
    qsort(names, total, sizeof(char *), str_cmp);
    size_t u = 0;
    for (size_t q = 0; q < total; q++)
        if (u == 0 || strcmp(names[u - 1], names[q]))
            names[u++] = names[q];
    out->n = (int)u;
    out->ids = calloc(u ? u : 1, sizeof(char *));
    if (!out->ids) {
        free(names);
        goto nomem;
    }
    for (size_t q = 0; q < u; q++)
        if (!(out->ids[q] = xstrdup(names[q]))) {
            free(names);
            goto nomem;
        }
    for (size_t q = 0; q < total; q++) {
        const char *key = l->r[q / 3].name[q % 3];
        char **hit = bsearch(&key, names, u, sizeof(char *), str_cmp);
        idx[q] = (int)(hit - names);
    }
    free(names);
    return 0;
nomem:
    put_err(errmsg, "%s: out of memory", path);
    return -1;
}

static int trip_cmp(const void *pa, const void *pb)
{
    const Triplet *a = pa, *b = pb;
    if (a->kind != b->kind) return a->kind < b->kind ? -1 : 1;
    if (a->i != b->i) return a->i < b->i ? -1 : 1;
    if (a->j != b->j) return a->j < b->j ? -1 : 1;
    if (a->k != b->k) return a->k < b->k ? -1 : 1;
    return 0;
}

void responses_aggregate(Triplet *t, size_t *count)
{
    size_t m = 0;
    for (size_t q = 0; q < *count; q++) {
        if (!(t[q].w > 0))
            continue;
        Triplet x = t[q];
        if (x.kind == TRIPLET_ODD && x.i > x.j) {
            int s = x.i;
            x.i = x.j;
            x.j = s;
        }
        t[m++] = x;
    }
    qsort(t, m, sizeof(Triplet), trip_cmp);
    size_t u = 0;
    for (size_t q = 0; q < m; q++) {
        if (u > 0 && trip_cmp(&t[u - 1], &t[q]) == 0)
            t[u - 1].w += t[q].w;
        else
            t[u++] = t[q];
    }
    *count = u;
}

void responses_free(ResponseSet *rs)
{
    if (!rs)
        return;
    for (int q = 0; q < rs->n && rs->ids; q++)
        free(rs->ids[q]);
    free(rs->ids);
    free(rs->t);
    memset(rs, 0, sizeof *rs);
}

int responses_read(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                   ResponseSet *out, char **errmsg)
{
    memset(out, 0, sizeof *out);
    RawList l = {0};
    int *idx = NULL, rc = -1;
    size_t len = 0;
    char *buf = slurp(path, &len, errmsg);
    if (!buf)
        return -1;
    if (fmt == RESP_AUTO) {
        const char *p = buf;
        while (isspace((unsigned char)*p))
            p++;
        const char *eol = strchr(p, '\n');
        size_t first = eol ? (size_t)(eol - p) : strlen(p);
        if (*p == '{')
            fmt = RESP_MERL;
        else if (memmem(p, first, "chosen_a", 8))
            fmt = RESP_EXPORT;
        else
            fmt = RESP_ODD;
    }
    int r;
    switch (fmt) {
    case RESP_EXPORT: r = read_export(path, buf, len, &l, errmsg); break;
    case RESP_ODD: r = read_plain(path, buf, len, TRIPLET_ODD, ids, nids, &l, errmsg); break;
    case RESP_CLASSIC: r = read_plain(path, buf, len, TRIPLET_CLASSIC, ids, nids, &l, errmsg); break;
    case RESP_MERL: r = read_merl(path, buf, len, &l, errmsg); break;
    default:
        put_err(errmsg, "%s: unknown format %d", path, (int)fmt);
        r = -1;
    }
    if (r != 0)
        goto cleanup;
    idx = malloc((3 * l.len + 1) * sizeof(int));
    out->t = malloc((l.len + 1) * sizeof(Triplet));
    if (!idx || !out->t) {
        put_err(errmsg, "%s: out of memory", path);
        goto cleanup;
    }
    /* the export contract: ids in alphabetical order, even when they look numeric */
    if (map_names(path, &l, ids, nids, fmt != RESP_EXPORT, out, idx, errmsg) != 0)
        goto cleanup;
    size_t m = 0;
    for (size_t q = 0; q < l.len; q++) {
        int a = idx[3 * q], b = idx[3 * q + 1], c = idx[3 * q + 2];
        if (a == b || a == c || b == c) {
            put_err(errmsg, "%s: response %zu names a stimulus twice (%s, %s, %s)",
                                    path, q + 1, l.r[q].name[0], l.r[q].name[1],
                                    l.r[q].name[2]);
            goto cleanup;
        }
        out->t[m++] = (Triplet){a, b, c, l.r[q].kind, l.r[q].w};
        out->responses += l.r[q].w;
    }
    out->count = m;
    out->skipped = l.skipped;
    responses_aggregate(out->t, &out->count);
    rc = 0;
cleanup:
    if (rc != 0)
        responses_free(out);
    free(idx);
    raw_free(&l);
    free(buf);
    return rc;
}
