/* batch.h: the batch lifecycle (issue 2 §6) and the next-batch selector seam.
 *
 * Batch 1 is batch_size distinct triplets drawn uniformly from all C(N,3)
 * unordered triplets. A batch completes when each of its triplets has
 * responses_per_triplet accepted responses (the store marks it, inside the
 * transaction that accepts the last needed session). The scheduler then asks
 * a Selector for the next batch and commits it; while it works, participants
 * keep getting the completed batch's least-answered triplets.
 *
 * To add a selector (issue 4: adaptive info gain), write a constructor with the
 * SelectorFactory signature and add one row to the table in batch.c; nothing in
 * the HTTP handlers or the store changes.
 */
#ifndef TRIAD_BATCH_H
#define TRIAD_BATCH_H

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
    struct Store *store;      /* borrowed: for selectors that keep their own rows (issue 4) */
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

/* Finds the selector called name in the table and constructs it. "adaptive"
 * falls back to "random" (with a warning) while no adaptive selector is in the
 * table, as issue 2 §6 asks. Returns 0, or -1 with *errmsg listing the
 * available ones. */
int selector_create(const char *name, const Config *cfg, Selector *sel, char **errmsg);

/* Calls sel->destroy; a zeroed Selector is fine. */
void selector_destroy(Selector *sel);

/* Frees what a SelectorOutput holds and zeroes it. */
void selector_output_clear(SelectorOutput *out);

/* The random selector: n distinct triplets not in asked[], uniform over the
 * unseen ones; when fewer than n are unseen, all unseen ones plus a uniform
 * draw of already-asked ones, so a batch is always min(n, C(N,3)) triplets. Used for batch 1 and as the "random" selector. */
int selector_random_create(const Config *cfg, Selector *sel, char **errmsg);

/* Draws n distinct unordered triplets of N stimuli uniformly, avoiding the
 * sorted list asked[n_asked] while possible (see above). Writes them sorted
 * (a < b < c, lexicographic) to out[n] (the caller's). Returns the number
 * written (n unless C(N,3) < n), or -1 on no memory. */
int triplets_draw(uint64_t seed, int N, int n, const int (*asked)[3], int n_asked, int (*out)[3]);

/* Rank of {a < b < c} among all C(N,3) triplets in lexicographic order, and back. */
int64_t triplet_rank(int N, int a, int b, int c);
void triplet_unrank(int N, int64_t r, int *a, int *b, int *c);

#endif
