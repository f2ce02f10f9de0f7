/* responses_io.c: the response formats (CSV by header, MERL and NEXT JSON) -> aggregated Triplet records. */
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
    size_t rows;
    size_t skip[RESP_SKIP_N];
    /* names the file gives to integer indices (Salmon *_filename, NEXT
     * primary_description): iname[v] for index v, NULL where unnamed */
    char **iname;
    int iname_n;
    int iname_bad; /* two names for one index: ignore them all */
    /* NEXT's alg_label: the responses used per label, and the labels to keep
     * (responses_read_labels' list, NULL = all) */
    char *label[RESP_MAX_LABELS];
    double label_w[RESP_MAX_LABELS];
    int n_label;
    const char *only;
} RawList;

int responses_format_parse(const char *name)
{
    static const char *names[] = {"auto", "export", "odd", "classic", "merl", "salmon", "next"};
    for (int q = 0; q < 7; q++)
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
    case RESP_SALMON: return "salmon";
    case RESP_NEXT: return "next";
    }
    return "?";
}

static void raw_free(RawList *l)
{
    for (size_t q = 0; q < l->len; q++)
        for (int c = 0; c < 3; c++)
            free(l->r[q].name[c]);
    free(l->r);
    for (int q = 0; q < l->iname_n; q++)
        free(l->iname[q]);
    free(l->iname);
    for (int q = 0; q < l->n_label; q++)
        free(l->label[q]);
    memset(l, 0, sizeof *l);
}

/* Whether label is in the comma-separated list (a leading '!': not in it). */
static int label_wanted(const char *list, const char *label)
{
    int negate = list[0] == '!', in = 0;
    const char *p = list + negate;
    size_t n = label ? strlen(label) : 0;
    while (label && *p && !in) {
        size_t k = strcspn(p, ",");
        in = k == n && !strncmp(p, label, n);
        p += k + (p[k] == ',');
    }
    return negate ? !in : in;
}

/* One more response of label (NULL: none) counted. 0, or -1 out of memory. */
static int label_count(RawList *l, const char *label)
{
    if (!label)
        return 0;
    for (int q = 0; q < l->n_label; q++)
        if (!strcmp(l->label[q], label)) {
            l->label_w[q] += 1;
            return 0;
        }
    if (l->n_label == RESP_MAX_LABELS)
        return 0; /* the summary names the first ones */
    if (!(l->label[l->n_label] = xstrdup(label)))
        return -1;
    l->label_w[l->n_label++] = 1;
    return 0;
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

/* Records that the file names integer index s (a whole number) `name`. */
static int iname_set(RawList *l, const char *s, const char *name)
{
    if (!name || !*name || strlen(s) > 7)
        return 0;
    for (const char *p = s; *p; p++)
        if (!isdigit((unsigned char)*p))
            return 0;
    int v = atoi(s);
    if (v >= l->iname_n) {
        int cap = v + 1 > 2 * l->iname_n ? v + 1 : 2 * l->iname_n;
        char **nn = realloc(l->iname, (size_t)cap * sizeof *nn);
        if (!nn)
            return -1;
        for (int q = l->iname_n; q < cap; q++)
            nn[q] = NULL;
        l->iname = nn;
        l->iname_n = cap;
    }
    if (l->iname[v]) {
        if (strcmp(l->iname[v], name))
            l->iname_bad = 1;
        return 0;
    }
    return (l->iname[v] = xstrdup(name)) ? 0 : -1;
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

/* A CSV layout: which columns hold the three roles, and the filters. */
typedef struct {
    ResponseFormat fmt; /* RESP_EXPORT, RESP_SALMON, RESP_CLASSIC or RESP_ODD */
    int col[3];         /* export: chosen_a, chosen_b, odd; Salmon: head, winner,
                           loser; classic: head, near, far; odd: i, j, k */
    int ckind, crej, cout;  /* export filters, -1 if absent */
    int cleft, cright;      /* Salmon: the two choices, -1 if absent */
    int cname[3];           /* Salmon: *_filename of the three roles, -1 if absent */
} Layout;

static int col_named(char **f, int nf, const char *const *names)
{
    for (const char *const *n = names; *n; n++)
        for (int q = 0; q < nf; q++)
            if (!strcasecmp(f[q], *n))
                return q;
    return -1;
}

/* Decides the layout from a header row (fields trimmed).  0 if recognised. */
static int classify_header(char **f, int nf, Layout *L)
{
    static const char *const chosen_a[] = {"chosen_a", NULL}, *const chosen_b[] = {"chosen_b", NULL},
                             *const odd[] = {"odd", NULL}, *const head[] = {"head", "anchor", NULL},
                             *const near[] = {"near", "close", "positive", NULL},
                             *const far[] = {"far", "negative", NULL},
                             *const winner[] = {"winner", NULL}, *const loser[] = {"loser", NULL},
                             *const ci[] = {"i", NULL}, *const cj[] = {"j", NULL},
                             *const ck[] = {"k", NULL};
    memset(L, -1, sizeof *L);
    int a, b, c;
    if ((a = col_named(f, nf, chosen_a)) >= 0 && (b = col_named(f, nf, chosen_b)) >= 0 &&
        (c = col_named(f, nf, odd)) >= 0) {
        static const char *const kind[] = {"kind", NULL}, *const rej[] = {"rejected", NULL},
                                 *const out[] = {"outcome", NULL};
        L->fmt = RESP_EXPORT;
        L->ckind = col_named(f, nf, kind);
        L->crej = col_named(f, nf, rej);
        L->cout = col_named(f, nf, out);
    } else if ((a = col_named(f, nf, head)) >= 0 && (b = col_named(f, nf, winner)) >= 0 &&
               (c = col_named(f, nf, loser)) >= 0) {
        static const char *const left[] = {"left", NULL}, *const right[] = {"right", NULL},
                                 *const hn[] = {"head_filename", NULL},
                                 *const wn[] = {"winner_filename", NULL},
                                 *const ln[] = {"loser_filename", NULL};
        L->fmt = RESP_SALMON;
        L->cleft = col_named(f, nf, left);
        L->cright = col_named(f, nf, right);
        L->cname[0] = col_named(f, nf, hn);
        L->cname[1] = col_named(f, nf, wn);
        L->cname[2] = col_named(f, nf, ln);
    } else if ((a = col_named(f, nf, head)) >= 0 && (b = col_named(f, nf, near)) >= 0 &&
               (c = col_named(f, nf, far)) >= 0) {
        L->fmt = RESP_CLASSIC;
    } else if ((a = col_named(f, nf, ci)) >= 0 && (b = col_named(f, nf, cj)) >= 0 &&
               (c = col_named(f, nf, ck)) >= 0) {
        L->fmt = RESP_ODD;
    } else {
        return -1;
    }
    L->col[0] = a;
    L->col[1] = b;
    L->col[2] = c;
    return 0;
}

/* Salmon may write indices as floats: "3.0" -> "3" (in place). */
static char *strip_dot0(char *v)
{
    size_t vl = strlen(v);
    if (vl > 2 && !strcmp(v + vl - 2, ".0") && isdigit((unsigned char)v[vl - 3]))
        v[vl - 2] = 0;
    return v;
}

/* The first row as text for an error message (at most ~80 characters). */
static char *first_row_text(char **f, int nf)
{
    char buf[96];
    size_t p = 0;
    buf[0] = 0;
    for (int q = 0; q < nf && p < 80; q++)
        p += (size_t)snprintf(buf + p, sizeof buf - p, "%s%s", q ? "," : "", f[q]);
    if (p >= 80)
        snprintf(buf + 77, sizeof buf - 77, "...");
    return xstrdup(buf);
}

/* Does an explicit format accept a header of kind `got`?  Salmon's file is
 * CLASSIC triplets, so --format classic reads it too. */
static int format_agrees(ResponseFormat want, ResponseFormat got)
{
    return want == RESP_AUTO || want == got || (want == RESP_CLASSIC && got == RESP_SALMON);
}

static int read_csv(const char *path, char *buf, size_t len, ResponseFormat want, RawList *l,
                    ResponseSet *out, char **errmsg)
{
    char *f[64];
    size_t pos = 0;
    if (len >= 3 && !memcmp(buf, "\xEF\xBB\xBF", 3))
        pos = 3; /* UTF-8 byte-order mark */
    int nf, line = 0;
    /* the first record that is not blank or a comment */
    for (;;) {
        nf = csv_record(buf, len, &pos, f, 64);
        line++;
        if (nf < 0) {
            put_err(errmsg, "%s: no responses (the file is empty)", path);
            return -1;
        }
        if (nf == 1 && !*trim(f[0]))
            continue;
        if (trim(f[0])[0] == '#')
            continue;
        break;
    }
    for (int q = 0; q < nf; q++)
        f[q] = trim(f[q]);
    Layout L;
    int pending = -1; /* field count of a first record that is data, not header */
    int header = classify_header(f, nf, &L) == 0;
    if (header) {
        if (!format_agrees(want, L.fmt)) {
            put_err(errmsg, "%s:%d: the header names %s columns, but the format given is %s",
                    path, line, responses_format_name(L.fmt), responses_format_name(want));
            return -1;
        }
        char *row = first_row_text(f, nf);
        out->evidence = xasprintf("header %s", row ? row : "?");
        free(row);
    } else {
        if (want != RESP_ODD && want != RESP_CLASSIC) {
            char *row = first_row_text(f, nf);
            if (want == RESP_AUTO && nf == 3)
                put_err(errmsg, "%s:%d: a CSV without a header naming its columns is ambiguous "
                        "(first row: %s): say --format odd (pair i, j chosen, k odd) or "
                        "--format classic (head, near, far), or add a header such as i,j,k or "
                        "head,near,far", path, line, row ? row : "?");
            else if (want == RESP_AUTO)
                put_err(errmsg, "%s:%d: unrecognised CSV header or first row (%s): expected "
                        "columns chosen_a,chosen_b,odd (the server's export), head,winner,loser "
                        "(Salmon), head,near,far / head,close,far / anchor,positive,negative, "
                        "or i,j,k", path, line, row ? row : "?");
            else
                put_err(errmsg, "%s:%d: format %s needs a header naming its columns "
                        "(first row: %s)", path, line, responses_format_name(want),
                        row ? row : "?");
            free(row);
            return -1;
        }
        memset(&L, -1, sizeof L);
        L.fmt = want;
        for (int c = 0; c < 3; c++)
            L.col[c] = c;
        out->evidence = xasprintf("no header, --format %s", responses_format_name(want));
        pending = nf; /* the first record is data */
        line--;
    }
    if (!out->evidence)
        goto nomem;
    out->format = L.fmt;
    int need = 0;
    for (int c = 0; c < 3; c++)
        if (L.col[c] > need)
            need = L.col[c];
    TripletKind kind = L.fmt == RESP_EXPORT || L.fmt == RESP_ODD ? TRIPLET_ODD : TRIPLET_CLASSIC;
    for (;;) {
        if (pending >= 0) {
            nf = pending; /* f[] still holds it */
            pending = -1;
        } else if ((nf = csv_record(buf, len, &pos, f, 64)) < 0) {
            break;
        }
        line++;
        if (nf == 1 && !*trim(f[0]))
            continue; /* blank line */
        if ((L.fmt == RESP_ODD || L.fmt == RESP_CLASSIC) && trim(f[0])[0] == '#')
            continue; /* a comment */
        if (!header && nf != 3) {
            put_err(errmsg, "%s:%d: %d fields, expected 3", path, line, nf);
            return -1;
        }
        if (nf <= need) {
            put_err(errmsg, "%s:%d: %d fields, expected at least %d", path, line, nf, need + 1);
            return -1;
        }
        l->rows++;
        char *v[3];
        for (int c = 0; c < 3; c++) {
            v[c] = trim(f[L.col[c]]);
            if (L.fmt == RESP_SALMON)
                strip_dot0(v[c]);
        }
        if (L.fmt == RESP_EXPORT) {
            const char *k = L.ckind >= 0 && L.ckind < nf ? trim(f[L.ckind]) : "test";
            const char *rej = L.crej >= 0 && L.crej < nf ? trim(f[L.crej]) : "0";
            const char *oc = L.cout >= 0 && L.cout < nf ? trim(f[L.cout]) : "accepted";
            int why = strcmp(k, "test") ? RESP_SKIP_NOT_TEST
                      : strcmp(rej, "0") ? RESP_SKIP_REJECTED
                      : strcmp(oc, "accepted") ? RESP_SKIP_UNACCEPTED : -1;
            if (why >= 0) {
                l->skip[why]++;
                continue;
            }
        }
        if (L.fmt == RESP_SALMON) {
            if (!*v[1] || !*v[2]) {
                l->skip[RESP_SKIP_UNANSWERED]++;
                continue;
            }
            if (L.cleft >= 0 && L.cright >= 0 && L.cleft < nf && L.cright < nf) {
                char *lf = strip_dot0(trim(f[L.cleft])), *rt = strip_dot0(trim(f[L.cright]));
                /* the winner and loser are the two choices, in either order */
                if (!((!strcmp(v[1], lf) && !strcmp(v[2], rt)) ||
                      (!strcmp(v[1], rt) && !strcmp(v[2], lf)))) {
                    l->skip[RESP_SKIP_BAD_WINNER]++;
                    continue;
                }
            }
            for (int c = 0; c < 3; c++)
                if (L.cname[c] >= 0 && L.cname[c] < nf &&
                    iname_set(l, v[c], trim(f[L.cname[c]])) != 0)
                    goto nomem;
        }
        if (raw_push(l, v[0], v[1], v[2], kind, 1) != 0)
            goto nomem;
    }
    return 0;
nomem:
    put_err(errmsg, "%s: out of memory", path);
    return -1;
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

static int read_merl(const char *path, json_t *root, RawList *l, char **errmsg)
{
    int rc = -1;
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
        l->rows++;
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
    return rc;
}

/* A NEXT target: an id (integer or string), or an object with "target_id"
 * (also "id" or "index") and maybe "primary_description"; *desc may be NULL. */
static int next_target(json_t *t, char *out, size_t cap, const char **desc)
{
    *desc = NULL;
    if (json_is_object(t)) {
        json_t *pd = json_object_get(t, "primary_description");
        if (json_is_string(pd))
            *desc = json_string_value(pd);
        json_t *id = json_object_get(t, "target_id");
        if (!id)
            id = json_object_get(t, "id");
        if (!id)
            id = json_object_get(t, "index");
        t = id;
    }
    return t ? json_name(t, out, cap) : -1;
}

/* One NEXT query: 0 used, 1 skipped (counted), -1 malformed. */
static int next_query(json_t *q, RawList *l)
{
    if (!json_is_object(q))
        return -1;
    json_t *ti = json_object_get(q, "target_indices");
    if (!ti)
        ti = json_object_get(q, "targets");
    char center[256] = "", side[2][256], w[256];
    const char *cdesc = NULL, *sdesc[2] = {NULL, NULL};
    int nside = 0;
    json_t *c = json_object_get(q, "center");
    if (c && next_target(c, center, sizeof center, &cdesc) != 0)
        return -1;
    if (!json_is_array(ti))
        return -1;
    for (size_t k = 0; k < json_array_size(ti); k++) {
        json_t *t = json_array_get(ti, k);
        const char *lab = json_string_value(json_object_get(t, "label"));
        char nm[256];
        const char *d;
        if (next_target(t, nm, sizeof nm, &d) != 0)
            return -1;
        if (lab && !strcmp(lab, "center")) {
            if (*center)
                return -1;
            snprintf(center, sizeof center, "%s", nm);
            cdesc = d;
        } else {
            if (nside == 2)
                return -1;
            snprintf(side[nside], sizeof side[nside], "%s", nm);
            sdesc[nside++] = d;
        }
    }
    if (!*center || nside != 2)
        return -1;
    json_t *jl = json_object_get(q, "alg_label");
    const char *label = json_is_string(jl) ? json_string_value(jl) : NULL;
    if (l->only && !label_wanted(l->only, label)) {
        l->skip[RESP_SKIP_LABEL]++;
        return 1;
    }
    /* NEXT's exports name the winner by its index (index_winner) or its id */
    json_t *jw = json_object_get(q, "index_winner");
    if (!jw)
        jw = json_object_get(q, "target_winner");
    if (!jw)
        jw = json_object_get(q, "winner");
    const char *wd;
    if (!jw || json_is_null(jw) || (json_is_string(jw) && !*json_string_value(jw))) {
        l->skip[RESP_SKIP_UNANSWERED]++;
        return 1;
    }
    if (next_target(jw, w, sizeof w, &wd) != 0)
        return -1;
    int win = !strcmp(w, side[0]) ? 0 : !strcmp(w, side[1]) ? 1 : -1;
    if (win < 0) {
        l->skip[RESP_SKIP_BAD_WINNER]++;
        return 1;
    }
    if (iname_set(l, center, cdesc) != 0 || iname_set(l, side[0], sdesc[0]) != 0 ||
        iname_set(l, side[1], sdesc[1]) != 0 ||
        raw_push(l, center, side[win], side[1 - win], TRIPLET_CLASSIC, 1) != 0 ||
        label_count(l, label) != 0)
        return -2;
    return 0;
}

/* NEXT's participant responses: a list of queries, bare, under
 * "participant_responses" (itself a list, or an object of lists by
 * participant), or under "queries" / "responses". */
static int read_next(const char *path, json_t *root, RawList *l, char **errmsg)
{
    json_t *pr = root;
    if (json_is_object(root)) {
        static const char *const keys[] = {"participant_responses", "queries", "responses"};
        pr = NULL;
        for (int k = 0; k < 3 && !pr; k++)
            pr = json_object_get(root, keys[k]);
    }
    json_t *lists[1] = {pr};
    const char *key;
    json_t *val;
    int rc;
    if (json_is_array(pr)) {
        for (size_t q = 0; q < json_array_size(lists[0]); q++) {
            l->rows++;
            if ((rc = next_query(json_array_get(lists[0], q), l)) < 0)
                goto bad;
        }
        return 0;
    }
    if (json_is_object(pr)) {
        json_object_foreach(pr, key, val) {
            if (!json_is_array(val)) {
                put_err(errmsg, "%s: participant_responses[\"%s\"] is not a list of queries",
                        path, key);
                return -1;
            }
            for (size_t q = 0; q < json_array_size(val); q++) {
                l->rows++;
                if ((rc = next_query(json_array_get(val, q), l)) < 0)
                    goto bad;
            }
        }
        return 0;
    }
    put_err(errmsg, "%s: NEXT JSON needs a list of queries (bare or under "
            "\"participant_responses\")", path);
    return -1;
bad:
    if (rc == -2)
        put_err(errmsg, "%s: out of memory", path);
    else
        put_err(errmsg, "%s: query %zu: a NEXT query needs \"target_indices\" with one target "
                "labelled center and two others (each an id or {\"index\": ...}) and "
                "\"index_winner\" (or \"target_winner\")", path, l->rows);
    return -1;
}

/* Is this JSON NEXT's (a list of queries with target_indices)? */
static int looks_next(json_t *root)
{
    json_t *pr = root;
    if (json_is_object(root)) {
        pr = json_object_get(root, "participant_responses");
        if (!pr)
            pr = json_object_get(root, "queries");
    }
    if (json_is_object(pr)) {
        const char *key;
        json_t *val;
        json_object_foreach(pr, key, val) {
            pr = val;
            break;
        }
    }
    json_t *q0 = json_is_array(pr) ? json_array_get(pr, 0) : NULL;
    return q0 && (json_object_get(q0, "target_indices") || json_object_get(q0, "targets"));
}

static int read_json(const char *path, const char *buf, size_t len, ResponseFormat want,
                     RawList *l, ResponseSet *out, char **errmsg)
{
    json_error_t je;
    json_t *root = json_loadb(buf, len, 0, &je);
    int rc = -1;
    if (!root) {
        put_err(errmsg, "%s:%d: JSON: %s", path, je.line, je.text);
        return -1;
    }
    ResponseFormat got = RESP_AUTO;
    if (json_is_object(root) && json_object_get(root, "answers") &&
        json_object_get(root, "agreement"))
        got = RESP_MERL;
    else if (looks_next(root))
        got = RESP_NEXT;
    if (got == RESP_AUTO && (want == RESP_MERL || want == RESP_NEXT))
        got = want; /* let the reader say what is missing */
    if (got == RESP_AUTO) {
        put_err(errmsg, "%s: unrecognised JSON: expected MERL's {\"answers\", \"agreement\"} or "
                "NEXT's participant responses (queries with \"target_indices\")", path);
    } else if (!format_agrees(want, got)) {
        put_err(errmsg, "%s: the JSON is %s's, but the format given is %s", path,
                responses_format_name(got), responses_format_name(want));
    } else {
        out->format = got;
        out->evidence = xstrdup(got == RESP_MERL ? "JSON with answers and agreement"
                                                 : "JSON queries with target_indices");
        rc = got == RESP_MERL ? read_merl(path, root, l, errmsg) : read_next(path, root, l, errmsg);
    }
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
        for (int z = 0; z < nids && allow_int; z++)
            if (is_uint(ids[z]))
                allow_int = 0; /* whole numbers are names here, never positions */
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
            if (idx[q] < 0 && allow_int && is_uint(s) && atol(s) < nids)
                idx[q] = atoi(s); /* a target index into the list */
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
        /* the file's own names for its indices, if it names every one used, uniquely */
        int named = l->iname_n > 0 && !l->iname_bad;
        for (size_t q = 0; q < total && named; q++) {
            int v = atoi(l->r[q / 3].name[q % 3]);
            named = v < l->iname_n && l->iname[v];
        }
        for (int a = 0; a < l->iname_n && named; a++)
            for (int b = 0; b < a && named; b++)
                if (l->iname[a] && l->iname[b] && !strcmp(l->iname[a], l->iname[b]))
                    named = 0;
        for (int q = 0; q < out->n; q++) {
            const char *nm = named && q < l->iname_n ? l->iname[q] : NULL;
            if (!(out->ids[q] = nm ? xstrdup(nm) : xasprintf("%d", q))) {
                out->ids[q] = NULL;
                goto nomem;
            }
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

int responses_drop_unseen(ResponseSet *rs)
{
    int *map = calloc((size_t)(rs->n ? rs->n : 1), sizeof *map), n = 0, u = 0;
    char **ids = calloc((size_t)(rs->n ? rs->n : 1), sizeof *ids),
         **unseen = calloc((size_t)(rs->n ? rs->n : 1), sizeof *unseen);
    if (!map || !ids || !unseen) {
        free(map);
        free(ids);
        free(unseen);
        return -1;
    }
    for (size_t q = 0; q < rs->count; q++)
        map[rs->t[q].i] = map[rs->t[q].j] = map[rs->t[q].k] = 1;
    for (int z = 0; z < rs->n; z++) {
        if (map[z]) {
            map[z] = n;
            ids[n++] = rs->ids[z];
        } else {
            unseen[u++] = rs->ids[z];
        }
    }
    for (size_t q = 0; q < rs->count; q++) {
        rs->t[q].i = map[rs->t[q].i];
        rs->t[q].j = map[rs->t[q].j];
        rs->t[q].k = map[rs->t[q].k];
    }
    for (int z = 0; z < rs->n_unseen; z++)
        free(rs->unseen[z]);
    free(rs->unseen);
    free(rs->ids);
    free(map);
    rs->ids = ids;
    rs->n = n;
    rs->unseen = unseen;
    rs->n_unseen = u;
    return 0;
}

void responses_free(ResponseSet *rs)
{
    if (!rs)
        return;
    for (int q = 0; q < rs->n && rs->ids; q++)
        free(rs->ids[q]);
    free(rs->ids);
    for (int q = 0; q < rs->n_unseen; q++)
        free(rs->unseen[q]);
    free(rs->unseen);
    for (int q = 0; q < rs->n_labels; q++)
        free(rs->labels[q]);
    free(rs->t);
    free(rs->evidence);
    memset(rs, 0, sizeof *rs);
}

int responses_read(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                   ResponseSet *out, char **errmsg)
{
    return responses_read_labels(path, fmt, ids, nids, NULL, out, errmsg);
}

int responses_read_labels(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                          const char *alg_labels, ResponseSet *out, char **errmsg)
{
    memset(out, 0, sizeof *out);
    RawList l = {0};
    l.only = alg_labels && alg_labels[0] ? alg_labels : NULL;
    int *idx = NULL, rc = -1;
    size_t len = 0;
    char *buf = slurp(path, &len, errmsg);
    if (!buf)
        return -1;
    const char *p = buf;
    if (len >= 3 && !memcmp(p, "\xEF\xBB\xBF", 3))
        p += 3;
    while (isspace((unsigned char)*p))
        p++;
    int r;
    if (fmt != RESP_AUTO && responses_format_name(fmt)[0] == '?') {
        put_err(errmsg, "%s: unknown format %d", path, (int)fmt);
        r = -1;
    } else if (*p == '{' || *p == '[') {
        r = read_json(path, buf, len, fmt, &l, out, errmsg);
    } else if (fmt == RESP_MERL || fmt == RESP_NEXT) {
        put_err(errmsg, "%s: format %s is JSON, but the file does not start with '{' or '['",
                path, responses_format_name(fmt));
        r = -1;
    } else {
        r = read_csv(path, buf, len, fmt, &l, out, errmsg);
    }
    if (r != 0)
        goto cleanup;
    if (l.only && out->format != RESP_NEXT) {
        put_err(errmsg, "%s: an alg_label filter is for NEXT's files, this one is %s", path,
                responses_format_name(out->format));
        goto cleanup;
    }
    idx = malloc((3 * l.len + 1) * sizeof(int));
    out->t = malloc((l.len + 1) * sizeof(Triplet));
    if (!idx || !out->t) {
        put_err(errmsg, "%s: out of memory", path);
        goto cleanup;
    }
    /* the export contract: ids in alphabetical order, even when they look numeric */
    if (map_names(path, &l, ids, nids, out->format != RESP_EXPORT, out, idx, errmsg) != 0)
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
    out->rows = l.rows;
    for (int q = 0; q < RESP_SKIP_N; q++) {
        out->skip[q] = l.skip[q];
        out->skipped += l.skip[q];
    }
    for (int q = 0; q < l.n_label; q++) {
        out->labels[q] = l.label[q]; /* moved */
        out->label_responses[q] = l.label_w[q];
        l.label[q] = NULL;
    }
    out->n_labels = l.n_label;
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

char *responses_summary(const char *path, const ResponseSet *rs)
{
    static const char *const why[RESP_SKIP_N] = {"not test trials", "rejected",
                                                 "not accepted", "unanswered",
                                                 "winner not one of the two choices",
                                                 "alg_label not chosen"};
    char skip[256] = "";
    size_t p = 0;
    for (int q = 0; q < RESP_SKIP_N; q++)
        if (rs->skip[q])
            p += (size_t)snprintf(skip + p, sizeof skip - p, "%s%zu %s", p ? ", " : "",
                                  rs->skip[q], why[q]);
    char unseen[400] = "";
    size_t u = 0;
    int q = 0;
    for (; q < rs->n_unseen && u < sizeof unseen - 80; q++)
        u += (size_t)snprintf(unseen + u, sizeof unseen - u, "%s%s",
                              q ? ", " : "; unseen, not placed: ", rs->unseen[q]);
    if (q < rs->n_unseen)
        snprintf(unseen + u, sizeof unseen - u, ", ... (%d in all)", rs->n_unseen);
    char labels[400] = "";
    size_t b = 0;
    for (int k = 0; k < rs->n_labels && b < sizeof labels - 80; k++)
        b += (size_t)snprintf(labels + b, sizeof labels - b, "%s%s %.0f",
                              k ? ", " : "; responses by alg_label: ", rs->labels[k],
                              rs->label_responses[k]);
    return xasprintf("%s: %s (%s): %zu rows, %.0f responses, %d stimuli, %zu distinct records; "
                     "%zu rows skipped%s%s%s%s%s", path, responses_format_name(rs->format),
                     rs->evidence ? rs->evidence : "", rs->rows, rs->responses, rs->n, rs->count,
                     rs->skipped, rs->skipped ? " (" : "", skip, rs->skipped ? ")" : "", labels,
                     unseen);
}

int responses_read_names(const char *path, char ***names, int *n, char **errmsg)
{
    *names = NULL;
    *n = 0;
    size_t len = 0;
    char *buf = slurp(path, &len, errmsg);
    if (!buf)
        return -1;
    char *f[64];
    size_t pos = len >= 3 && !memcmp(buf, "\xEF\xBB\xBF", 3) ? 3 : 0;
    int nf, line = 0, cap = 0, rc = -1;
    char **v = NULL;
    while ((nf = csv_record(buf, len, &pos, f, 64)) >= 0) {
        line++;
        char *s = trim(f[0]);
        if (!*s || *s == '#')
            continue;
        if (*n == 0 && (!strcasecmp(s, "id") || !strcasecmp(s, "name") ||
                        !strcasecmp(s, "filename")))
            continue;
        for (int q = 0; q < *n; q++)
            if (!strcmp(v[q], s)) {
                put_err(errmsg, "%s:%d: name '%s' is listed twice", path, line, s);
                goto cleanup;
            }
        if (*n == cap) {
            cap = cap ? 2 * cap : 64;
            char **nv = realloc(v, (size_t)cap * sizeof *nv);
            if (!nv)
                goto nomem;
            v = nv;
        }
        if (!(v[*n] = xstrdup(s)))
            goto nomem;
        (*n)++;
    }
    if (*n < 3) {
        put_err(errmsg, "%s: needs at least 3 stimulus names, one a line", path);
        goto cleanup;
    }
    *names = v;
    v = NULL;
    rc = 0;
    goto cleanup;
nomem:
    put_err(errmsg, "%s: out of memory", path);
cleanup:
    if (v)
        for (int q = 0; q < *n; q++)
            free(v[q]);
    free(v);
    if (rc)
        *n = 0;
    free(buf);
    return rc;
}
