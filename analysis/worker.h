/* worker.h: one persistent helper thread that runs a job beside its caller.
 *
 * For a computation split in two halves that are independent (the two halves
 * of a vector, or two steps that read the same input and write disjoint
 * outputs): the caller starts one half on the worker, does the other itself,
 * then waits.  The thread lives as long as the Worker, so a job costs a
 * wake-up and a hand-back (tens of microseconds), not a thread creation.
 *
 * A Worker belongs to one caller thread: worker_start and worker_wait are not
 * to be called from several threads at once.
 */
#ifndef TRIAD_WORKER_H
#define TRIAD_WORKER_H

typedef struct Worker Worker;

/* A job: fn(arg) on the worker thread. */
typedef void (*WorkerFn)(void *arg);

/* Starts the thread.  NULL on failure (no memory, no thread). */
Worker *worker_new(void);

/* Hands fn(arg) to the worker and returns at once (arg is borrowed until
 * worker_wait returns).  The previous job must have been waited for. */
void worker_start(Worker *w, WorkerFn fn, void *arg);

/* Returns when the job of the last worker_start has finished (at once if
 * there is none). */
void worker_wait(Worker *w);

/* Stops and joins the thread (after its current job) and frees it; NULL is fine. */
void worker_free(Worker *w);

#endif
