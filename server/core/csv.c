/* csv.c: CSV writing into a growable buffer and a small CSV reader. */
#include "csv.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void buf_add(Buf *b, const char *s, size_t n)
{
    if (b->oom)
        return;
    if (b->len + n + 1 > b->cap) {
        size_t c = b->cap ? b->cap : 4096;
        while (c < b->len + n + 1)
            c *= 2;
        char *p = realloc(b->data, c);
        if (!p) {
            b->oom = 1;
            return;
        }
        b->data = p;
        b->cap = c;
    }
    memcpy(b->data + b->len, s, n);
    b->len += n;
    b->data[b->len] = '\0';
}

void buf_puts(Buf *b, const char *s)
{
    buf_add(b, s, strlen(s));
}

void buf_printf(Buf *b, const char *fmt, ...)
{
    char small[256];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0) {
        b->oom = 1;
        return;
    }
    if ((size_t)n < sizeof small) {
        buf_add(b, small, (size_t)n);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big) {
        b->oom = 1;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    buf_add(b, big, (size_t)n);
    free(big);
}

char *buf_take(Buf *b, size_t *len)
{
    if (b->oom) {
        buf_free(b);
        return NULL;
    }
    if (!b->data)
        buf_add(b, "", 0);
    if (b->oom) {
        buf_free(b);
        return NULL;
    }
    char *d = b->data;
    if (len)
        *len = b->len;
    memset(b, 0, sizeof *b);
    return d;
}

void buf_free(Buf *b)
{
    free(b->data);
    memset(b, 0, sizeof *b);
}

void csv_field(Buf *b, const char *s, int first)
{
    if (!first)
        buf_add(b, ",", 1);
    if (!s)
        return;
    /* A leading byte order mark is quoted: the reader drops an unquoted one. */
    if (!strpbrk(s, ",\"\r\n") && strncmp(s, "\xEF\xBB\xBF", 3)) {
        buf_puts(b, s);
        return;
    }
    buf_add(b, "\"", 1);
    for (const char *q = s; *q; q++) {
        if (*q == '"')
            buf_add(b, "\"", 1);
        buf_add(b, q, 1);
    }
    buf_add(b, "\"", 1);
}

void csv_int(Buf *b, int64_t v, int first)
{
    buf_printf(b, first ? "%lld" : ",%lld", (long long)v);
}

void csv_num(Buf *b, double v, int first)
{
    if (!first)
        buf_add(b, ",", 1);
    if (isfinite(v))
        buf_printf(b, "%.10g", v);
}

void csv_end(Buf *b)
{
    buf_add(b, "\r\n", 2);
}

/* ---- reader ---- */

void csv_reader_init(CsvReader *r, const char *text)
{
    memset(r, 0, sizeof *r);
    r->p = text;
    r->next_line = 1;
    /* A UTF-8 byte order mark (spreadsheet exports) is not part of the header. */
    if (!strncmp(r->p, "\xEF\xBB\xBF", 3))
        r->p += 3;
}

static void clear_fields(CsvReader *r)
{
    for (int i = 0; i < r->n_fields; i++)
        free(r->fields[i]);
    r->n_fields = 0;
}

static int push_field(CsvReader *r, Buf *f)
{
    if (r->n_fields == r->cap_fields) {
        int c = r->cap_fields ? 2 * r->cap_fields : 16;
        char **p = realloc(r->fields, (size_t)c * sizeof *p);
        if (!p)
            return -1;
        r->fields = p;
        r->cap_fields = c;
    }
    char *s = buf_take(f, NULL);
    if (!s)
        return -1;
    r->fields[r->n_fields++] = s;
    return 0;
}

int csv_next(CsvReader *r, char **errmsg)
{
    for (;;) {
        clear_fields(r);
        if (!*r->p)
            return 0;
        r->line = r->next_line;
        Buf f = {0};
        int in_record = 1;
        while (in_record) {
            /* one field */
            if (*r->p == '"') {
                r->p++;
                for (;;) {
                    if (!*r->p) {
                        buf_free(&f);
                        if (errmsg) {
                            char m[96];
                            snprintf(m, sizeof m, "line %d: unterminated quoted field", r->line);
                            *errmsg = strdup(m);
                        }
                        return -1;
                    }
                    if (*r->p == '"' && r->p[1] == '"') {
                        buf_add(&f, "\"", 1);
                        r->p += 2;
                    } else if (*r->p == '"') {
                        r->p++;
                        break;
                    } else {
                        if (*r->p == '\n' || (*r->p == '\r' && r->p[1] != '\n'))
                            r->next_line++; /* LF, CRLF or a lone CR (old Mac files) */
                        buf_add(&f, r->p++, 1);
                    }
                }
                if (*r->p && *r->p != ',' && *r->p != '\n' && *r->p != '\r') {
                    buf_free(&f);
                    if (errmsg) {
                        char m[96];
                        snprintf(m, sizeof m, "line %d: text after a closing quote", r->line);
                        *errmsg = strdup(m);
                    }
                    return -1;
                }
            } else {
                while (*r->p && *r->p != ',' && *r->p != '\n' && *r->p != '\r')
                    buf_add(&f, r->p++, 1);
            }
            if (push_field(r, &f) < 0) {
                buf_free(&f);
                if (errmsg)
                    *errmsg = strdup("out of memory");
                return -1;
            }
            if (*r->p == ',') {
                r->p++;
                continue;
            }
            if (*r->p == '\r' || *r->p == '\n') { /* CRLF, LF or a lone CR: one line */
                if (*r->p == '\r' && r->p[1] == '\n')
                    r->p++;
                r->p++;
                r->next_line++;
            }
            in_record = 0;
        }
        /* Skip blank lines (a single empty field). */
        if (r->n_fields == 1 && !r->fields[0][0])
            continue;
        return 1;
    }
}

void csv_reader_free(CsvReader *r)
{
    clear_fields(r);
    free(r->fields);
    r->fields = NULL;
    r->cap_fields = 0;
}
