/* selector_random.h: the "random" selector, also batch 1's. */
#ifndef TRIAD_SELECTOR_RANDOM_H
#define TRIAD_SELECTOR_RANDOM_H

#include "selector.h"

/* The random selector: n distinct triplets not in asked[], uniform over the
 * unseen ones; when fewer than n are unseen, all unseen ones plus a uniform
 * draw of already-asked ones, so a batch is always min(n, C(N,3)) triplets. Used for batch 1 and as the "random" selector. */
int selector_random_create(const Config *cfg, Selector *sel, char **errmsg);

#endif
