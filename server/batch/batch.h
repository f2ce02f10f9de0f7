/* batch.h: the batch lifecycle (§5, §6 of the paper).
 *
 * Batch 1 is batch_size distinct triplets drawn uniformly from all C(N,3)
 * unordered triplets. A batch completes when each of its triplets has
 * responses_per_triplet accepted responses (the store marks it, inside the
 * transaction that accepts the last needed session). The lifecycle then asks
 * a Selector (selector.h) for the next batch and commits it; while it works,
 * participants keep getting the completed batch's least-answered triplets.
 * scheduler.h runs these steps on a thread.
 */
#ifndef TRIAD_BATCH_H
#define TRIAD_BATCH_H

#include "config.h"
#include "selector.h"
#include "store.h"

/* Creates batch 1 (random, as the issue asks) if the store has no batch yet.
 * Returns 0 or -1 with *errmsg set (the caller frees). */
int batch_ensure_first(Store *store, const Config *cfg, char **errmsg);

/* One step of the lifecycle, synchronously: if the last batch is complete,
 * converge or commit the next one from sel.  After the last of
 * max_iterations batches no session starts, and the final step (the
 * selector's finish, the final fit) waits until no session active in the
 * last two minutes is under way, so that the paid answers of the sessions in
 * flight are fitted (status: test_trials_served_unused counts the rest). Returns 1 if it changed something,
 * 0 if there was nothing to do, -1 with *errmsg on error. */
int batch_advance(Store *store, const Config *cfg, Selector *sel, char **errmsg);

/* The early start's state between calls (opaque). */
typedef struct BatchAhead BatchAhead;

/* A new empty one, or NULL (no memory); batch_ahead_free accepts NULL. */
BatchAhead *batch_ahead_new(void);
void batch_ahead_free(BatchAhead *p);

/* batch_advance with the early start above: while the last batch is active,
 * prepares the next one into *ahead (the caller's, may be NULL: no early
 * start) once the share is reached; at completion, commits what *ahead holds
 * for it, or chooses as batch_advance does.  Returns like batch_advance (1
 * also when it prepared). */
int batch_advance_ahead(Store *store, const Config *cfg, Selector *sel, BatchAhead *ahead,
                        char **errmsg);

#endif
