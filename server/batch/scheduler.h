/* scheduler.h: the background thread of the batch lifecycle.
 *
 * When a batch completes (scheduler_notify, or found on a periodic check, e.g.
 * after a restart), it either ends the experiment (max_iterations batches
 * complete, or the selector reports convergence) or asks the selector for the
 * next batch and commits it atomically. HTTP threads never wait for it: they
 * keep serving the completed batch's least-answered triplets meanwhile. The
 * same thread sweeps abandoned sessions periodically.
 *
 * Early start (sampling.early_start, early_margin; server/README.md): while
 * a batch collects, the thread checks its progress every 100 ms; once the
 * share early_start of its needed accepted responses is in and it is
 * expected to complete within early_margin times the last steps' wall time,
 * it asks the selector for the next batch (SelectorInput.early set) on the
 * responses so far and keeps the result in memory, committing it the moment
 * the batch completes.  One try per batch; a try that fails, falls back or
 * would converge is dropped and the batch chosen at completion.  Each
 * committed batch's metrics carry "schedule" {early, batch_share,
 * step_wall_ms, step_cpu_ms, ready_before_complete_ms}.  Nothing of a
 * prepared batch but its fit row is on disk before the commit, so a crash
 * loses nothing: the step is redone.
 */
#ifndef TRIAD_SCHEDULER_H
#define TRIAD_SCHEDULER_H

#include "batch.h"

typedef struct Scheduler Scheduler;

/* Starts the thread. store, cfg and sel are borrowed and must outlive
 * scheduler_stop. Returns NULL with *errmsg on failure. */
Scheduler *scheduler_start(Store *store, const Config *cfg, Selector *sel, char **errmsg);

/* Wakes the thread: a batch may have completed. Never blocks on its work. */
void scheduler_notify(Scheduler *sch);

/* Stops and joins the thread (waits for a running selector call); NULL is fine. */
void scheduler_stop(Scheduler *sch);

#endif
