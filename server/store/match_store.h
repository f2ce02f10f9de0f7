/* match_store.h: the matching study's persistent side: sessions,
 * trials and every editing operation, in the tables of sql/008_matching.sql.
 *
 * A matching participant is also a row of `sessions` (001), so platforms,
 * completion codes, the participants/assignments exports and the sweep are
 * those of triplet studies. A MatchStore borrows an open Store: it prepares
 * its own statements on the Store's connection and takes the Store's mutex
 * for each call; every call that changes state is one BEGIN IMMEDIATE
 * transaction committed (WAL, synchronous=FULL) before it returns, so an
 * acknowledged operation survives kill -9 as an acknowledged answer does.
 *
 * Calls return ERR_NONE; a client error with a message in *errmsg and nothing
 * changed; or ERR_INTERNAL with *errmsg. *errmsg and replies are the caller's. */
#ifndef TRIAD_MATCH_STORE_H
#define TRIAD_MATCH_STORE_H

#include <jansson.h>
#include <stdint.h>

#include "errors.h"
#include "match_config.h"
#include "store.h"

typedef struct MatchStore MatchStore;

/* The study with every point resolved in the space (stimuli -> coordinates,
 * no start -> the centre). All arrays are dims long; the plan is borrowed by
 * the MatchStore and must outlive it. */
typedef struct {
    int dims;
    const MatchConfig *mc;     /* tasks, conditions, intro_min_ms */
    double *train_start, *train_target;
    double **task_start, **task_target; /* [mc->n_tasks] */
} MatchPlan;

/* Resolves mc's points: stim_point(ctx, stimulus index, out[dims]) gives a
 * stimulus's coordinates, centre[dims] the space's centre. Returns a new
 * plan (free with match_plan_free) or NULL + *errmsg. */
MatchPlan *match_plan_new(const MatchConfig *mc, int dims, const double *centre,
                          int (*stim_point)(void *ctx, int stimulus, double *out), void *ctx,
                          char **errmsg);
void match_plan_free(MatchPlan *p);

/* Prepares the statements on s (borrowed, open and migrated). NULL + *errmsg. */
MatchStore *match_store_open(Store *s, const Config *cfg, const MatchPlan *plan, char **errmsg);
void match_store_close(MatchStore *m);

/* Starts a matching session (SessionStart as for triplet studies): the
 * training trial, then the tasks × conditions in the order of Latin square
 * row = participant number. Reply {session, phase}; the same worker and
 * assignment get it back with resumed: true. ERR_REPEAT_WORKER. */
ErrCode match_session_start(MatchStore *m, const SessionStart *in, int64_t now, json_t **reply,
                            char **errmsg);

/* Whether worker_id (with assignment_id, either may be NULL) would be turned
 * away as a repeat worker by match_session_start, asked before the consent:
 * *taken_part 1 if so (a resumable assignment is not). 0, or -1 + *errmsg. */
int match_store_taken_part(MatchStore *m, const char *worker_id, const char *assignment_id,
                           int *taken_part, char **errmsg);

/* The session's state (see server/README.md, "Matching study"): phase, the
 * current trial (served: started_at set on the first request), the review
 * items, or the completion. ERR_UNKNOWN_SESSION. */
ErrCode match_session_state(MatchStore *m, const char *token, int64_t now, json_t **reply,
                            char **errmsg);

/* Leaves the introduction (ERR_TOO_EARLY before intro_min_ms). Reply: the state. */
ErrCode match_session_intro(MatchStore *m, const char *token, int64_t now, json_t **reply,
                            char **errmsg);

/* One operation, checked by the caller except for the point's length. */
typedef struct {
    int seq;
    int type;          /* MatchOpType */
    double *point;     /* dims coordinates (borrowed) */
    int n_point;
    int axis, col;     /* -1 if absent */
    double step;       /* NAN if absent */
    double client_ms;
} MatchOpIn;

/* Appends ops (in seq order, starting at or before the trial's next seq) to
 * the current trial, all in one transaction. Operations already stored with
 * the same seq and content are acknowledged again (a retried request); with
 * other content they are ERR_ALREADY_ANSWERED; a gap in seq is ERR_BAD_REQUEST.
 * Reply {trial_id, next_seq}. */
ErrCode match_session_ops(MatchStore *m, const char *token, const char *trial_id,
                          const MatchOpIn *ops, int n, int64_t now, json_t **reply,
                          char **errmsg);

/* Ends the current trial at the point of its last operation (or its start).
 * point (may be NULL) is the client's final point: it must equal that one.
 * A repeat on a finished trial returns the state. Reply: the state. */
ErrCode match_session_finish(MatchStore *m, const char *token, const char *trial_id,
                             const double *point, int n_point, double client_ms, int64_t now,
                             json_t **reply, char **errmsg);

/* The review's 1-5 rating of a task trial; the last one ends the session
 * (accepted, completion code). Reply: the state. */
ErrCode match_session_rate(MatchStore *m, const char *token, const char *trial_id, int rating,
                           int64_t now, json_t **reply, char **errmsg);

/* ---- admin ---- */

/* Every trial and operation of the study, for the analysis and the exports:
 * {dims, conditions, tasks: [...], trials: [{session, worker_id, participant,
 * outcome, idx, id, kind, task, task_idx, condition, start, target, final,
 * started_at, finished_at, time_ms, client_ms, rating, ops: [{seq, type,
 * point, axis, col, step, client_ms, server_ms}]}]}. 0 or -1 + *errmsg. */
int match_store_dump(MatchStore *m, json_t **out, char **errmsg);

#endif
