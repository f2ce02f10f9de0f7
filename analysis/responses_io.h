/* responses_io.h: reading response files into Triplet arrays.
 *
 * The format is decided by evidence, never guessed (analysis/README.md):
 *   JSON          MERL {"answers": [[ref, a, b], ...], "agreement": [[va, vb], ...]}
 *                 (va votes for CLASSIC (ref, a, b), vb for (ref, b, a)), or NEXT's
 *                 participant responses (a list of queries, bare or under
 *                 "participant_responses", each with "target_indices" labelled
 *                 center / left / right, each {"index": i, ...} or an id, and
 *                 "index_winner" (or "target_winner"); the centre is the head;
 *                 a query without a winner is unanswered and skipped; each
 *                 query's "alg_label" is counted and can select queries).
 *   CSV header    the column names decide; other columns are ignored:
 *     chosen_a, chosen_b, odd           the core server's responses.csv (export):
 *                                       rows with kind "test", rejected 0 and outcome
 *                                       "accepted" become ODD records, others skipped
 *     head, winner, loser               Salmon's responses.csv: CLASSIC (winner is the
 *                                       nearer); head/winner/loser_filename name them
 *     head|anchor, near|close|positive, far|negative   CLASSIC
 *     i, j, k                           ODD: pair (i, j) chosen, k the odd one
 *   no header     a 3-column CSV without a recognised header is ambiguous (ODD or
 *                 CLASSIC?): it needs an explicit RESP_ODD or RESP_CLASSIC, and
 *                 RESP_AUTO fails with an error showing the first row.
 * An explicit format must agree with the evidence (a header of another kind is
 * an error).  '#' lines are comments in headerless CSV.
 * Stimulus names -> indices: with a given id list (the config's stimuli or a
 * --names file), the position of the name in that list, or, for a whole number
 * that is not itself a listed name, that position (Salmon's and NEXT's target
 * indices; not for the export); otherwise, except for the export, if every
 * name is a non-negative integer, the integer itself (n = max + 1, named by
 * the file's own names where it has them: Salmon's *_filename columns, NEXT's
 * primary_description); otherwise the alphabetical order of the names seen
 * (always so for the export, as its contract says).
 * A whole number is a position only when no listed name is itself a whole
 * number (then it is a name, never a position).
 * Identical responses are aggregated into weights (responses_aggregate).
 */
#ifndef TRIAD_RESPONSES_IO_H
#define TRIAD_RESPONSES_IO_H

#include <stddef.h>

#include "triplets.h"

typedef enum {
    RESP_AUTO = 0,
    RESP_EXPORT,
    RESP_ODD,
    RESP_CLASSIC,
    RESP_MERL,
    RESP_SALMON,
    RESP_NEXT
} ResponseFormat;

/* Why a row was read but not used. */
typedef enum {
    RESP_SKIP_NOT_TEST = 0, /* export: a training or validation trial */
    RESP_SKIP_REJECTED,     /* export: rejected 1 */
    RESP_SKIP_UNACCEPTED,   /* export: outcome other than accepted */
    RESP_SKIP_UNANSWERED,   /* NEXT / Salmon: no winner */
    RESP_SKIP_BAD_WINNER,   /* NEXT / Salmon: the winner is not one of the two choices */
    RESP_SKIP_LABEL,        /* NEXT: an alg_label not among those asked for */
    RESP_SKIP_N
} ResponseSkip;

#define RESP_MAX_LABELS 16

typedef struct {
    int n;                    /* number of stimuli */
    char **ids;               /* n stimulus names, owned */
    Triplet *t;               /* count aggregated records, owned */
    size_t count;
    double responses;         /* responses read (Σ w) */
    size_t rows;              /* rows (CSV records, JSON entries) read */
    size_t skipped;           /* rows not used, Σ skip */
    size_t skip[RESP_SKIP_N]; /* ... by reason */
    ResponseFormat format;    /* the format read (never RESP_AUTO) */
    char *evidence;           /* what decided it, e.g. "header head,close,far"; owned */
    char **unseen;            /* responses_drop_unseen: the names no record uses; owned */
    int n_unseen;
    /* NEXT: responses used per alg_label (RandomSampling, Test, ...), in order
     * of first appearance; the first RESP_MAX_LABELS labels */
    char *labels[RESP_MAX_LABELS]; /* owned */
    double label_responses[RESP_MAX_LABELS];
    int n_labels;
} ResponseSet;

/* Parses "auto", "export", "odd", "classic", "merl", "salmon", "next"; -1 if unknown. */
int responses_format_parse(const char *name);
const char *responses_format_name(ResponseFormat f);

/* Reads path into *out (zeroed first; free with responses_free).  fmt
 * RESP_AUTO takes the format from the evidence (above); an explicit fmt must
 * agree with it.  ids (nids names, borrowed, may be NULL) fixes the index of
 * each stimulus; a name outside the list is then an error.  Returns 0, or -1
 * with *errmsg set (caller frees) naming the file and line. */
int responses_read(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                   ResponseSet *out, char **errmsg);

/* responses_read keeping, of a NEXT file, only the queries whose alg_label is
 * in alg_labels, a comma-separated list ("RandomSampling,STE"), or with a
 * leading '!' only those whose label is not ("!Test"); the others are skipped
 * (RESP_SKIP_LABEL). NULL or "" keeps all; a list for another format is an
 * error. */
int responses_read_labels(const char *path, ResponseFormat fmt, const char *const *ids, int nids,
                          const char *alg_labels, ResponseSet *out, char **errmsg);

/* One line saying what was read from path: format and evidence, rows,
 * responses, stimuli, records, and the rows skipped by reason.  The caller
 * frees it; NULL when out of memory. */
char *responses_summary(const char *path, const ResponseSet *rs);

/* Reads stimulus names, one per line (a CSV's first column; blank and '#'
 * lines skipped; a first line "id", "name" or "filename" is a header), into
 * *names (n of them, the caller frees each and the array).  Duplicate names
 * are an error.  Returns 0 or -1 with *errmsg set. */
int responses_read_names(const char *path, char ***names, int *n, char **errmsg);

/* Keeps only the stimuli some record names, in their order, renumbering the
 * records; the others' names move to rs->unseen (an integer-indexed file
 * holding items {0, 50, 84} has 3 stimuli, not 85; a subset of a study's
 * responses places no stimulus it never shows). For what is fitted: an
 * embedding holds no point that no response placed. Returns 0, or -1 when out
 * of memory (*rs unchanged). */
int responses_drop_unseen(ResponseSet *rs);

/* Frees what *rs owns and zeroes it; NULL is fine. */
void responses_free(ResponseSet *rs);

/* Merges identical records of t[0..*count) (ODD pairs are unordered) by
 * adding weights, drops zero weights, sorts; updates *count.  In place. */
void responses_aggregate(Triplet *t, size_t *count);

#endif
