/* selector.h: the next-batch selector seam.
 *
 * The scheduler (batch.h) asks a Selector for batch b >= 2 once batch b - 1
 * completes. To add a selector, write a constructor with the SelectorFactory
 * signature and add one row to the table in selector_table.c; nothing in the
 * HTTP handlers or the store changes.
 */
#ifndef TRIAD_SELECTOR_H
#define TRIAD_SELECTOR_H

#include <stdint.h>

#include "config.h"
#include "triplets.h"

/* What a selector sees when it picks batch number `batch_index` (>= 2). */
typedef struct {
    const Config *cfg;        /* borrowed: stimuli, sampling settings */
    int n_stimuli;
    int batch_index;          /* the batch to produce */
    int batch_size;           /* how many triplets to return (at most) */
    const Triplet *responses; /* borrowed: every accepted test response so far, TRIPLET_ODD,
                                 (i, j) the chosen pair, k the odd one, w = 1, in answer order */
    int n_responses;
    const int (*asked)[3];    /* borrowed: triplets already in some batch, a < b < c, sorted */
    int n_asked;
    uint64_t seed;            /* for the selector's own randomness; differs per batch */
    struct Store *store;      /* borrowed: for selectors that keep their own rows */
    int early;                /* nonzero: the previous batch is not complete yet (the scheduler
                                 prepares this one ahead, scheduler.h); a selector that would
                                 report convergence then only says so (out->converged) and
                                 stores nothing final: the scheduler asks again at completion */
} SelectorInput;

/* What a selector returns; every pointer is malloc'ed and becomes the caller's. */
typedef struct {
    int (*triplets)[3]; /* n distinct unordered triplets, a < b < c, 1 <= n <= batch_size */
    int n;
    double *score;      /* per-triplet score (e.g. information gain in bits), or NULL */
    char *metrics_json; /* a JSON object stored with the batch, or NULL */
    int converged;      /* nonzero: no next batch, the experiment is finished (e.g. mean
                           info gain below min_mean_info_gain); triplets are then ignored */
    const char *selector; /* static string or NULL: the batch is recorded as this
                             selector's (e.g. "random" for a fallback), NULL = the selector's */
    char *fallback;     /* NULL, or why the batch is not the selector's own choice (recorded
                           with the batch, shown in the API and the dashboard) */
} SelectorOutput;

typedef struct Selector {
    const char *name; /* stored with each batch it makes */
    void *ctx;        /* the selector's own state */
    /* Fills *out. Runs on the scheduler thread without any store lock held,
     * so it may take long. Returns 0, or -1 with *errmsg set (caller frees). */
    int (*next_batch)(void *ctx, const SelectorInput *in, SelectorOutput *out, char **errmsg);
    void (*destroy)(void *ctx); /* frees ctx; may be NULL */
    /* Optional (NULL for none): called once when the experiment ends because
     * max_iterations batches are complete, with the final input (batch_index
     * is then the last complete batch + 1), e.g. to store a final fit. Runs
     * like next_batch. Returns 0, or -1 with *errmsg (logged; the experiment
     * still ends). */
    int (*finish)(void *ctx, const SelectorInput *in, char **errmsg);
} Selector;

/* A constructor: fills *sel for cfg (borrowed, outlives the selector). 0 or -1 + *errmsg. */
typedef int (*SelectorFactory)(const Config *cfg, Selector *sel, char **errmsg);

/* Calls sel->destroy; a zeroed Selector is fine. */
void selector_destroy(Selector *sel);

/* Frees what a SelectorOutput holds and zeroes it. */
void selector_output_clear(SelectorOutput *out);

#endif
