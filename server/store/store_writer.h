/* store_writer.h: durable group commit for the participant calls.
 *
 * One writer thread owns every participant write. HTTP threads submit an
 * operation (session start, trial, answer) and go on serving other
 * connections; the writer takes everything queued, runs it in ONE transaction
 * (each operation inside its own savepoint, so a failing one is undone alone),
 * commits with one fsync (WAL, synchronous=FULL), and only then reports every
 * operation of the batch as done. A reply therefore never leaves before its
 * commit, and N concurrent requests cost one fsync instead of N.
 *
 * While the writer commits batch k, new operations queue up for batch k+1,
 * so the batch size follows the load by itself: no timer, no added delay
 * when the server is quiet.
 */
#ifndef TRIAD_STORE_WRITER_H
#define TRIAD_STORE_WRITER_H

#include <jansson.h>
#include <stdint.h>

#include "errors.h"
#include "store.h"

typedef enum { WOP_SESSION_START, WOP_TRIAL, WOP_ANSWER } WriterOpKind;

typedef struct WriterOp WriterOp;

/* Called on the writer thread once op's outcome is durable (or failed). It
 * must not block for long; typically it resumes an HTTP connection. */
typedef void (*WriterDone)(WriterOp *op, void *cls);

struct WriterOp {
    WriterOpKind kind;
    /* Inputs, all borrowed: they must stay valid until done is called. */
    SessionStart start;   /* WOP_SESSION_START */
    const char *token;    /* WOP_TRIAL, WOP_ANSWER */
    const char *trial_id; /* WOP_ANSWER */
    int pa, pb;           /* WOP_ANSWER */
    int64_t rt_ms;        /* WOP_ANSWER */
    /* Outputs, set before done is called. reply (a new object) and err
     * (malloc'ed) become the submitter's. */
    ErrCode code;
    json_t *reply;
    int batch_completed; /* this operation completed the batch (a trial served its last
                            needed answer, or an answer's session was accepted) */
    char *err;
    WriterDone done;
    void *done_cls;
    WriterOp *next; /* the writer's queue link */
};

typedef struct StoreWriter StoreWriter;

/* Operations per transaction at most: bounds the time one commit holds the
 * replies of a large burst. */
#define STORE_WRITER_MAX_BATCH 1024

/* Starts the writer thread for s (borrowed; it must outlive the writer).
 * max_batch caps the operations per transaction (>= 1). NULL + *errmsg on failure. */
StoreWriter *store_writer_start(Store *s, int max_batch, char **errmsg);

/* Queues op; op->done(op, op->done_cls) follows on the writer thread, possibly
 * before this returns. After store_writer_stop began, the operation runs here,
 * synchronously, and done is called before this returns. Times are the
 * writer's clock (now_ms) when the operation runs. */
void store_writer_submit(StoreWriter *w, WriterOp *op);

/* Runs op at once on the calling thread, in a transaction of its own (no
 * writer: one call, one commit); sets code, reply, err, batch_completed.
 * op->done is not called. */
void store_writer_run_alone(Store *s, WriterOp *op);

/* Runs what is queued, stops and joins the thread; later submissions run
 * synchronously in store_writer_submit. NULL is fine; idempotent. */
void store_writer_stop(StoreWriter *w);

/* Stops (if needed) and frees the writer; nothing may submit any more. NULL is fine. */
void store_writer_free(StoreWriter *w);

/* Counters since start, for logs and benchmarks. */
typedef struct {
    uint64_t ops;     /* operations run */
    uint64_t commits; /* transactions committed (= fsyncs of the WAL) */
    uint64_t max_batch_seen;
    double run_ms;    /* time spent running operations (wall, under the store lock) */
    double commit_ms; /* time spent in COMMIT (the fsync) */
} StoreWriterStats;

void store_writer_stats(StoreWriter *w, StoreWriterStats *out);

#endif
