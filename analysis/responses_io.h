/* responses_io.h: reading response files into Triplet arrays (issue 3, CLI).
 *
 * Four formats:
 *   RESP_EXPORT   the core server's responses.csv (contract.md): rows with
 *                 kind "test", rejected 0 and outcome "accepted" become ODD
 *                 triplets (chosen_a, chosen_b | odd); others are counted in
 *                 `skipped`.  Columns are found by header name.
 *   RESP_ODD      plain CSV "i,j,k": pair (i, j) chosen, k the odd one.
 *   RESP_CLASSIC  plain CSV "head,near,far".
 *   RESP_MERL     JSON {"answers": [[ref, a, b], ...], "agreement": [[va, vb], ...]}:
 *                 va votes for CLASSIC (ref, a, b), vb for (ref, b, a).
 * Stimulus names -> indices: with a given id list (e.g. the config's stimuli),
 * the position in that list; otherwise, except for RESP_EXPORT, if every name
 * is a non-negative integer, the integer itself (n = max + 1); otherwise the
 * alphabetical order of the names seen (always so for RESP_EXPORT, as the
 * export contract says).  In plain CSV, a first line made of the words i, j, k,
 * head, near, far, odd, a, b, c (any case), or, with an id list, naming a
 * stimulus outside it, is a header and skipped; '#' lines are comments.
 * Identical responses are aggregated into weights (responses_aggregate).
 */
#ifndef TRIAD_RESPONSES_IO_H
#define TRIAD_RESPONSES_IO_H

#include <stddef.h>

#include "triplets.h"

typedef enum { RESP_AUTO = 0, RESP_EXPORT, RESP_ODD, RESP_CLASSIC, RESP_MERL } ResponseFormat;

typedef struct {
    int n;            /* number of stimuli */
    char **ids;       /* n stimulus names, owned */
    Triplet *t;       /* count aggregated records, owned */
    size_t count;
    double responses; /* responses read (Σ w) */
    size_t skipped;   /* export rows not used (training, rejected, unaccepted) */
} ResponseSet;

/* Parses "auto", "export", "odd", "classic", "merl"; -1 if unknown. */
int responses_format_parse(const char *name);
const char *responses_format_name(ResponseFormat f);

/* Reads path into *out (zeroed first; free with responses_free).  fmt
 * RESP_AUTO guesses from the content: '{' -> MERL, a header with
 * "chosen_a" -> export, otherwise ODD.  ids (nids names, borrowed, may be
 * NULL) fixes the index of each stimulus; a name outside the list is then an
 * error.  Returns 0, or -1 with *errmsg set (caller frees) naming the file
 * and line. */
int responses_read(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                   ResponseSet *out, char **errmsg);

/* Frees what *rs owns and zeroes it; NULL is fine. */
void responses_free(ResponseSet *rs);

/* Merges identical records of t[0..*count) (ODD pairs are unordered) by
 * adding weights, drops zero weights, sorts; updates *count.  In place. */
void responses_aggregate(Triplet *t, size_t *count);

#endif
