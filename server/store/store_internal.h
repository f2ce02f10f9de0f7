/* store_internal.h: what the store_*.c files share: the Store struct, the
 * prepared-statement table and small binding helpers. Not for other modules. */
#ifndef TRIAD_STORE_INTERNAL_H
#define TRIAD_STORE_INTERNAL_H

#include <pthread.h>
#include <sqlite3.h>

#include "protocol.h"
#include "response_model.h"
#include "store.h"
#include "util.h"

typedef enum {
    ST_BEGIN,
    ST_COMMIT,
    ST_ROLLBACK,
    ST_EXP_GET,
    ST_EXP_INSERT,
    ST_EXP_CONVERGE,
    ST_STIM_INSERT,
    ST_STIM_LIST,
    ST_WORKER_EXISTS,
    ST_SESSION_OF_ASSIGNMENT,
    ST_SESSION_INSERT,
    ST_TRIAL_INSERT,
    ST_SESSION_GET,
    ST_TRIAL_AT,
    ST_TRIAL_BY_PUBLIC,
    ST_TRIAL_SHOWN,
    ST_WIRE_TRIAL, /* store_wire.c */
    ST_PICK_TRIPLET,
    ST_ANCHOR_NEED,
    ST_BATCH_YOUNG,
    ST_FIT_LATEST_ID, /* store_embedding.c */
    ST_RANDOM_TRIPLETS,
    ST_SEEN,
    ST_PICK_TRIPLET_ANY,
    ST_PICK_HOLE,
    ST_HOLES_ANY,
    ST_TRIAL_SERVE_TEST,
    ST_PENDING_INC,
    ST_TRIAL_SERVE,
    ST_VAL_CANDIDATES,
    ST_TRIAL_SERVE_VAL,
    ST_SESSION_TOUCH,
    ST_TRIAL_ANSWER,
    ST_TRIAL_REPLY,
    ST_SESSION_UPDATE,
    ST_VAL_COUNT,
    ST_ACCEPT_COUNTERS,
    ST_RELEASE_COUNTERS,
    ST_FLAG_REJECTED,
    ST_BATCH_LAST,
    ST_BATCH_CURRENT,
    ST_BATCH_COUNTS,
    ST_BATCH_UNMET,
    ST_BATCH_PROGRESS,
    ST_BATCH_COMPLETE,
    ST_BATCH_INSERT,
    ST_BT_INSERT,
    ST_STALE,
    ST_IN_FLIGHT,
    ST_SERVED_UNUSED,
    ST_ABANDON,
    ST_ASKED,
    ST_ACCEPTED_RESPONSES,
    ST_SESSION_COUNTS,
    ST_BATCH_LIST,
    ST_PARTICIPANTS,
    ST_EXPORT,
    ST_TRIAL_COUNT,
    ST_QUESTIONS_SAVE, /* store_study.c */
    ST_QUESTIONS_LIST,
    ST_QUESTIONS_EXISTS, /* store_session.c */
    ST_SCREEN_REPEATS, /* store_screen.c */
    ST_SCREEN_TESTS,
    ST_SCREEN_CROWD,
    ST_SCREEN_POSITIONS,
    ST_SESSION_SCREENING,
    ST_COUNT_
} StmtId;

struct Store {
    sqlite3 *db;
    sqlite3_stmt *st[ST_COUNT_];
    pthread_mutex_t mu;  /* serializes every call */
    const Config *cfg;   /* borrowed, set by store_bind_config */
    Xrng rng;             /* trial orders, ids, tie-break salts; under mu */
    int short_batch_warned; /* last batch whose running short was logged (store_session.c) */
    int holes;              /* a batch before the current one may have a triplet short of
                               answers (a session ended without acceptance): look for them
                               first (store_session.c); 1 at open */
    /* Validation anchors (store_anchor.c): candidate triplets of random
     * batches, built for anchor_batch from the fit row anchor_fit (0: none). */
    struct Anchor *anchors;
    int n_anchors, anchor_batch;
    int64_t anchor_fit;
    struct LatestFit *fit_cache; /* the newest fit, parsed once (store_fit_cached_locked) */
};

/* Prepares every statement of the table (store_stmt.c): 0, or -1 + *errmsg
 * naming path. */
int store_stmt_prepare_all(Store *s, const char *path, char **errmsg);
/* Finalizes them; unprepared ones are NULL, which is fine. */
void store_stmt_finalize_all(Store *s);

/* The statement, reset and with its bindings cleared. */
sqlite3_stmt *store_stmt(Store *s, StmtId id);

/* Runs a statement that returns no rows to completion. 0, or -1 + *errmsg. */
int store_step_done(Store *s, sqlite3_stmt *q, char **errmsg);

/* Binds a string or NULL. */
void store_bind_text(sqlite3_stmt *q, int i, const char *v);

/* Text column or NULL. */
const char *store_col_text(sqlite3_stmt *q, int i);

/* BEGIN IMMEDIATE / COMMIT / ROLLBACK. */
int store_tx_begin(Store *s, char **errmsg);
int store_tx_commit(Store *s, char **errmsg);
void store_tx_rollback(Store *s);

/* The completion code a finished session shows (store_session.c): Prolific's
 * fixed code for the outcome when the study sets one (prolific.*_code), else
 * the session's own (own, platform: borrowed, may be NULL). */
const char *store_shown_code(const Config *cfg, const char *platform, Outcome outcome,
                             const char *own);

/* Sets *errmsg from the connection's last error, prefixed with what. Returns -1. */
int store_db_err(Store *s, const char *what, char **errmsg);

/* store_session_start / _trial / _answer inside the caller's transaction
 * (the caller holds mu, began it, and commits or rolls back; on an error
 * return these may have written part of their work, so the caller rolls back
 * to a savepoint). store_writer.c runs many of them in one transaction. */
ErrCode store_session_start_tx(Store *s, const SessionStart *in, int64_t now, json_t **reply,
                         char **errmsg);
ErrCode store_session_trial_tx(Store *s, const char *token, int64_t now, json_t **reply,
                               int *batch_completed, char **errmsg);
ErrCode store_session_answer_tx(Store *s, const char *token, const char *trial_id, int pa, int pb,
                          int64_t rt_ms, int64_t now, json_t **reply, int *batch_completed,
                          char **errmsg);

/* The newest stored fit for n stimuli (store_embedding.c), for a caller
 * that holds mu.  On 1, *f has its row id, its K (n*n column-major, the
 * caller frees) and its response model; 0 if there is none or it cannot be
 * read (f->K NULL); -1 + *errmsg on a database error. */
typedef struct LatestFit {
    int64_t id;
    double *K;
    RespModel model;
} LatestFit;
int store_fit_latest_locked(Store *s, int n, LatestFit *f, char **errmsg);
/* Only its row id (0 if none): 1, 0 or -1 + *errmsg; the anchor pool's key. */
int store_fit_latest_id_locked(Store *s, int n, int64_t *id, char **errmsg);
/* The newest fit for the config's stimuli, parsed once per fit row and kept
 * in the store (a row is never rewritten in place: a replaced fit has a new
 * id): *f borrowed until the next call, NULL when there is none or it cannot
 * be read. 0 or -1 + *errmsg. */
int store_fit_cached_locked(Store *s, const LatestFit **f, char **errmsg);
/* Frees that cache (store_close). */
void store_fit_cache_free(Store *s);

/* A validation anchor for session (store_anchor.c): a triplet of a random
 * batch, that the session has not seen, drawn uniformly from those the
 * newest fit predicts most consistently answered (every random-batch
 * triplet if there is no fit); batch is the current batch.  1 with *bt and
 * tri[3] (canonical order), 0 if there is none, -1 + *errmsg. */
int store_anchor_pick(Store *s, int64_t session, int batch, int64_t *bt, int tri[3], char **errmsg);
/* Frees the anchor pool (store_close). */
void store_anchor_pool_free(Store *s);

/* Screening (store_screen.c).  The newest fit's predicted repeat consistency
 * of the canonical triplet t (Σ p_k², analysis/anchor_rank.h) in *c, -1 if
 * there is no fit: 0 or -1 + *errmsg. */
int store_screen_expect(Store *s, const int t[3], double *c, char **errmsg);
/* The fair rule's decision on a session whose every answer is stored:
 * *outcome accepted or rejected_validation, *consistency its repeats' share,
 * *json_text (the caller frees) what decided, for sessions.screening.
 * 0 or -1 + *errmsg. */
int store_screen_decide(Store *s, int64_t session, Outcome *outcome, double *consistency,
                        char **json_text, char **errmsg);

/* Abandons stale sessions inside the caller's transaction. */
int store_sweep_locked(Store *s, int64_t now, int *released, char **errmsg);

/* Marks the last batch complete if all its triplets have enough accepted
 * responses; inside the caller's transaction. *completed = 1 if it did. */
int store_batch_check_complete(Store *s, int64_t now, int *completed, char **errmsg);

#endif
