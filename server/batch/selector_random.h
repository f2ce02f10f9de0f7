/* selector_random.h: the "random" selector, also batch 1's. */
#ifndef TRIAD_SELECTOR_RANDOM_H
#define TRIAD_SELECTOR_RANDOM_H

#include "selector.h"

/* The random selector: each batch is in->batch_size distinct triplets not
 * asked yet, uniform over the unseen ones; when fewer are unseen, all unseen
 * ones plus a uniform draw of already-asked ones, so a batch is always
 * min(batch_size, C(N,3)) triplets (triplet_draw.h).  Between
 * batches and at the end it fits and stores the embedding exactly as the
 * adaptive selector does (selector_adaptive.h: the same refit, the same
 * `embeddings` rows, the final embedding with final_cv's λ curve), so a
 * random study has a result, a dashboard and a space; it only never scores
 * or converges early: it ends at max_iterations. */
int selector_random_create(const Config *cfg, Selector *sel, char **errmsg);

#endif
