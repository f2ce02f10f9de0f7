/* import.h: reading standard triplet data sets for `triad import`.
 *
 * Both formats are "classic" triplets: head h was judged closer to `near`
 * than to `far` (TRIPLET_CLASSIC in analysis/triplets.h).
 *   classic  a CSV with a header naming head,near,far (or head,close,far, or
 *            anchor,positive,negative; any order; an optional worker_id
 *            column), or no header and the first three columns in that order
 *            (the format names the order: there is no other kind to import).
 *   salmon   Salmon's responses.csv (the dashboard's "responses" download):
 *            columns head, winner, loser (winner is the one closer to head);
 *            puid becomes the worker id; other columns are ignored.
 * A stimulus is named by its id, or by its 0-based position in the
 * experiment's stimulus list (Salmon's target index) when the value is a
 * whole number that is not itself an id.
 */
#ifndef TRIAD_IMPORT_H
#define TRIAD_IMPORT_H

typedef enum { IMPORT_CLASSIC = 0, IMPORT_SALMON = 1 } ImportFormat;

typedef struct {
    int head, near, far; /* stimulus indices, pairwise distinct */
    char *worker;        /* worker id from the file, or NULL; owned by the array */
    int line;            /* line of the record in the file */
} ImportRow;

/* Parses `text` (borrowed) in format `fmt` against the stimulus ids `ids`
 * (borrowed, n_ids of them). On success *rows (caller frees with
 * import_rows_free) holds *n_rows records and 0 is returned; on the first bad
 * record -1 with *errmsg (caller frees) naming its line and column. */
int import_parse(const char *text, ImportFormat fmt, const char *const *ids, int n_ids, ImportRow **rows,
                 int *n_rows, char **errmsg);

void import_rows_free(ImportRow *rows, int n_rows);

/* "classic" / "salmon" -> format; -1 if unknown. */
int import_format_from_name(const char *name);

#endif
