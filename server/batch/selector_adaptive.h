/* selector_adaptive.h: the "adaptive" next-batch selector behind
 * the Selector seam of batch.h.
 *
 * For batch b >= 2 it runs one adaptive step (analysis/adaptive.h) on every
 * accepted response: GNMDS refit at sampling.lambda warm-started from the
 * previous K (kept in memory, or read back from the store after a restart),
 * the embedding in sampling.dimensions (0 = 99% of the variance), the
 * maximum-likelihood noise of sampling.response_model, the information gain
 * of every unasked triplet, and the batch by the floor/cap rule.  It stores
 * the fit (K, X, eigenvalues, λ, objective, noise, durations) in the
 * `embeddings` table and returns the triplets with their IG (batch_triplets
 * .score) and light metrics (batches.metrics).
 *
 * When the chosen batch's mean IG is below sampling.min_mean_info_gain it
 * stores that fit as the final embedding and reports convergence; when the
 * experiment ends by max_iterations, its finish step fits all responses and
 * stores the final embedding.  If a step fails (e.g. a λ so large that K =
 * 0), the batch is drawn at random instead, with the error in its metrics,
 * so the experiment keeps collecting data.
 *
 * A restart in the middle of a step simply redoes it: the store commits a
 * batch only if it is the next one, and a fit row for the same batch is
 * replaced, never duplicated.
 */
#ifndef TRIAD_SELECTOR_ADAPTIVE_H
#define TRIAD_SELECTOR_ADAPTIVE_H

#include "selector.h"

/* Fills *sel for cfg (borrowed; it must outlive the selector). 0 or -1 + *errmsg. */
int selector_adaptive_create(const Config *cfg, Selector *sel, char **errmsg);

/* How a fitting selector picks each batch after its refit. */
typedef enum {
    SELECTOR_PICK_INFO_GAIN, /* "adaptive": the batch rule above, convergence by IG */
    SELECTOR_PICK_RANDOM     /* "random": a uniform draw (selector_random.h); the same refit and
                                stored fits, ends only at max_iterations */
} SelectorPick;

/* The selector that refits between batches and picks by pick (the
 * constructor of both "adaptive" and "random"). 0 or -1 + *errmsg. */
int selector_adaptive_setup(const Config *cfg, SelectorPick pick, Selector *sel, char **errmsg);

#endif
