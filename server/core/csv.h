/* csv.h: a growable text buffer with RFC 4180 CSV writing (exports), and a
 * small CSV reader for imports (quoted fields, "" escapes, CRLF or LF). */
#ifndef TRIAD_CSV_H
#define TRIAD_CSV_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    char *data; /* NUL-terminated; the owner frees (or takes it with buf_take) */
    size_t len;
    size_t cap;
    int oom;    /* set once an append failed; later appends are no-ops */
} Buf;

/* Appends n bytes / a string / printf text. Errors only set b->oom. */
void buf_add(Buf *b, const char *s, size_t n);
void buf_puts(Buf *b, const char *s);
void buf_printf(Buf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Returns the data (caller frees; "" for an empty buffer) and its length, and
 * resets b; NULL if an append ran out of memory (b is freed either way). */
char *buf_take(Buf *b, size_t *len);
void buf_free(Buf *b);

/* One CSV field: s (NULL = empty) quoted when it holds , " CR or LF, with a
 * leading comma unless `first`. */
void csv_field(Buf *b, const char *s, int first);
/* An integer / a number (%.10g; NaN and NULL-ish values are written empty). */
void csv_int(Buf *b, int64_t v, int first);
void csv_num(Buf *b, double v, int first);
/* Ends the record with CRLF, as RFC 4180 and spreadsheet tools expect. */
void csv_end(Buf *b);

/* Reader: splits `text` (borrowed, NUL-terminated) into records. */
typedef struct {
    const char *p;   /* read position in the caller's text */
    int line;        /* 1-based line of the record last returned */
    int next_line;
    char **fields;   /* the current record's fields, owned by the reader */
    int n_fields;
    int cap_fields;
} CsvReader;

void csv_reader_init(CsvReader *r, const char *text);
/* Reads the next non-empty record into r->fields / r->n_fields. Returns 1 for a
 * record, 0 at the end, -1 for a malformed record (unterminated quote, text
 * after a closing quote) with *errmsg set (caller frees), or out of memory. */
int csv_next(CsvReader *r, char **errmsg);
void csv_reader_free(CsvReader *r);

#endif
