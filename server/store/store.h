/* store.h: the experiment database (SQLite): schema migrations, the
 * participant protocol's persistent state, batches, and admin queries.
 *
 * One Store is shared by all HTTP threads and the scheduler: a mutex
 * serializes its calls, and every call that changes state runs in one
 * BEGIN IMMEDIATE transaction that is committed (WAL, synchronous=FULL)
 * before the call returns, so every acknowledged answer survives kill -9 and
 * power loss. Statements are prepared once in store_open.
 *
 * Participant calls return an ErrCode: ERR_NONE on success; a client error
 * (e.g. ERR_TOO_EARLY) with nothing changed; or ERR_INTERNAL with *errmsg set
 * (the caller frees). Replies are new jansson objects that become the caller's.
 * Times are ms since the epoch, passed in so tests control the clock.
 */
#ifndef TRIAD_STORE_H
#define TRIAD_STORE_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "config.h"
#include "errors.h"
#include "triplets.h"

typedef struct Store Store;

/* Opens (creating if needed) the database at path and migrates it to the
 * newest schema. Returns the store, or NULL with *errmsg set. */
Store *store_open(const char *path, char **errmsg);

/* Closes the database; NULL is fine. */
void store_close(Store *s);

/* PRAGMA user_version of the open database. */
int store_schema_version(Store *s);

/* Binds the store to cfg (borrowed; it must outlive the store). The first time,
 * records the experiment and its stimuli; later, checks that cfg lists the same
 * stimuli in the same order (so stored indices keep their meaning). Seeds the
 * store's PRNG from sampling.seed (0: from the OS). Returns 0 or -1 + *errmsg. */
int store_bind_config(Store *s, const Config *cfg, char **errmsg);

/* ---- participants ---- */

typedef struct {
    const char *worker_id;      /* required */
    const char *assignment_id;  /* these may be NULL */
    const char *hit_id;
    const char *turk_submit_to;
    const char *user_agent;
    const char *platform;       /* "mturk", "prolific", "kiosk", "none" or NULL */
} SessionStart;

/* Starts a session: plans its training and experiment trials.
 * Reply {session, state}. The same worker_id with the same non-empty
 * assignment_id gets the existing session back, {session, state, resumed: true},
 * whatever allow_repeat_workers says. ERR_REPEAT_WORKER, ERR_FINISHED, ERR_UNAVAILABLE. */
ErrCode store_session_start(Store *s, const SessionStart *in, int64_t now, json_t **reply,
                            char **errmsg);

/* The session's current trial, served (served_at set, triplet assigned) on the
 * first request and returned unchanged on later ones. Reply
 * {state, trial: {id, phase, index, total, images, enable_after_ms, ...}} or, when
 * over, {state: "done", outcome, completion_code, ...}. ERR_UNKNOWN_SESSION.
 * *batch_completed is set to 1 when serving it completed the current batch
 * (its last needed answer served; server/README.md, Batches). */
ErrCode store_session_trial(Store *s, const char *token, int64_t now, json_t **reply,
                            int *batch_completed, char **errmsg);

/* A client's rt_ms may exceed the server's own served-to-answered time by at
 * most this (clock rates, timer granularity); beyond it the answer is refused. */
#define RT_TOLERANCE_MS 2000

/* Records the answer (positions pa != pb in 0..2, already checked) to trial_id.
 * Reply {state, ...}; a repeat of the same answer gets the stored first reply.
 * *batch_completed is set to 1 when this answer completed the current batch.
 * ERR_UNKNOWN_SESSION, ERR_UNKNOWN_TRIAL, ERR_NOT_CURRENT, ERR_ALREADY_ANSWERED,
 * ERR_TOO_EARLY, ERR_SESSION_DONE, ERR_BAD_REQUEST (rt_ms longer than the
 * server measured, + RT_TOLERANCE_MS; *errmsg says so). */
ErrCode store_session_answer(Store *s, const char *token, const char *trial_id, int pa, int pb,
                             int64_t rt_ms, int64_t now, json_t **reply, int *batch_completed,
                             char **errmsg);

/* Ends every unfinished session idle since before now - assignment_timeout_s as
 * "abandoned" and gives its pending triplets back. *released (may be NULL) gets
 * the number of sessions ended. Returns 0 or -1 + *errmsg. */
int store_sweep(Store *s, int64_t now, int *released, char **errmsg);

/* ---- batches ---- */

typedef struct {
    int converged;      /* experiment state is 'converged' */
    int n_batches;      /* batches created */
    int last_index;     /* index of the last (current) batch, 0 if none */
    int last_complete;  /* whether it is complete */
    int n_complete;     /* batches completed */
    uint64_t seed;      /* the experiment's seed (sampling.seed, or drawn at creation) */
} BatchState;

int store_batch_state(Store *s, BatchState *out, char **errmsg);

/* Batch idx's progress: *share, the fraction of its needed accepted responses
 * in (each triplet counts at most responses_per_triplet), and *completed_at
 * (ms since the epoch, 0 while active). 0, or -1 + *errmsg (no such batch). */
int store_batch_progress(Store *s, int idx, double *share, int64_t *completed_at, char **errmsg);

/* *n: sessions in training or in the experiment that were active at or
 * after since_ms (ms since the epoch). 0, or -1 + *errmsg. */
int store_sessions_in_flight(Store *s, int64_t since_ms, int *n, char **errmsg);

/* Snapshot for a selector: every accepted test response as TRIPLET_ODD records
 * (*responses, *n_responses) and every triplet already in a batch (*asked,
 * sorted, *n_asked). Both arrays are malloc'ed, the caller's. 0 or -1. */
int store_selector_input(Store *s, Triplet **responses, int *n_responses, int (**asked)[3],
                         int *n_asked, char **errmsg);

/* Commits batch `index` with its triplets (a < b < c, distinct), optional
 * scores and metrics JSON, and fallback (NULL, or why the batch is not its
 * selector's own choice: then `selector` names the fallback, e.g. "random"),
 * atomically, only if the last batch is index - 1 and
 * complete (or there is none and index is 1) and the experiment is running.
 * Returns 0 when inserted, 1 when the condition fails (nothing done), -1 on error. */
int store_batch_commit(Store *s, int index, const char *selector, const int (*triplets)[3],
                       const double *score, int n, const char *metrics_json,
                       const char *fallback, int64_t now, char **errmsg);

/* Marks the experiment converged (idempotent). 0 or -1. */
int store_set_converged(Store *s, int64_t now, char **errmsg);

/* ---- admin ---- */

/* {experiment, batch, responses, participants, batches: [...]}. 0 or -1. */
int store_status_json(Store *s, int64_t now, json_t **out, char **errmsg);

/* {participants: [...]} one entry per session. 0 or -1. */
int store_participants_json(Store *s, json_t **out, char **errmsg);

/* The responses CSV of the shared contract; cleaned = test trials of accepted
 * sessions only, else every answered trial; cleaned = 2: of accepted sessions
 * that `triad reconcile` confirmed. The last column, server_rt_ms,
 * is the server's served-to-answered time beside the client's rt_ms. *csv (malloc'ed, *len bytes) is
 * the caller's. 0 or -1. */
int store_export_csv(Store *s, int cleaned, char **csv, size_t *len, char **errmsg);

/* Whether the database answers a trivial query (for /health). */
int store_ping(Store *s);

#endif
