/* store_session.c: the participant protocol's persistent side: session start,
 * serving the current trial, recording answers, and the abandoned-session sweep.
 * The decisions come from protocol.c; this file makes them durable, each call
 * in one transaction. */
#include <stdlib.h>
#include <string.h>

#include "log.h"
#include "anchor_rank.h"
#include "protocol.h"
#include "store_internal.h"
#include "wire_images.h"

typedef struct {
    int64_t id;
    Phase phase;
    Outcome outcome;
    int current_idx, n_trials, n_training, training_errors;
    int64_t salt;
    char *completion_code, *assignment_id, *turk_submit_to, *hit_id, *worker_id;
    char *platform; /* NULL for sessions from before migration 007 */
} SessionRow;

typedef struct {
    int64_t id;
    int idx;
    char public_id[40];
    SlotKind kind;
    int training_item;
    int64_t triplet;   /* 0 if none */
    int s[3];          /* shown stimuli, -1 if not yet served */
    int correct[2];    /* training: correct positions */
    int64_t served_at; /* -1 if not yet */
    int64_t answered_at;
    int pos[2];
    char *reply;       /* malloc'ed or NULL */
    int64_t repeat_of;
} TrialRow;

static void session_row_clear(SessionRow *r)
{
    free(r->completion_code);
    free(r->assignment_id);
    free(r->turk_submit_to);
    free(r->hit_id);
    free(r->worker_id);
    free(r->platform);
    memset(r, 0, sizeof *r);
}

static int64_t col_i64_or(sqlite3_stmt *q, int i, int64_t dflt)
{
    return sqlite3_column_type(q, i) == SQLITE_NULL ? dflt : sqlite3_column_int64(q, i);
}

/* 0 found, 1 no such token, -1 error. */
static int load_session(Store *s, const char *token, SessionRow *r, char **errmsg)
{
    memset(r, 0, sizeof *r);
    sqlite3_stmt *q = store_stmt(s, ST_SESSION_GET);
    store_bind_text(q, 1, token);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_DONE) {
        sqlite3_reset(q);
        return 1;
    }
    if (rc != SQLITE_ROW) {
        store_db_err(s, "loading session", errmsg);
        sqlite3_reset(q);
        return -1;
    }
    r->id = sqlite3_column_int64(q, 0);
    int ph = phase_from_name(store_col_text(q, 1));
    int oc = outcome_from_name(store_col_text(q, 2));
    r->phase = ph < 0 ? PHASE_DONE : (Phase)ph;
    r->outcome = oc < 0 ? OUTCOME_NONE : (Outcome)oc;
    r->current_idx = sqlite3_column_int(q, 3);
    r->n_trials = sqlite3_column_int(q, 4);
    r->n_training = sqlite3_column_int(q, 5);
    r->training_errors = sqlite3_column_int(q, 6);
    r->completion_code = xstrdup(store_col_text(q, 7));
    r->assignment_id = xstrdup(store_col_text(q, 8));
    r->turk_submit_to = xstrdup(store_col_text(q, 9));
    r->salt = sqlite3_column_int64(q, 10);
    r->hit_id = xstrdup(store_col_text(q, 12));
    r->worker_id = xstrdup(store_col_text(q, 13));
    r->platform = xstrdup(store_col_text(q, 14));
    sqlite3_reset(q);
    return 0;
}

static void read_trial(sqlite3_stmt *q, TrialRow *t)
{
    memset(t, 0, sizeof *t);
    t->id = sqlite3_column_int64(q, 0);
    t->idx = sqlite3_column_int(q, 1);
    snprintf(t->public_id, sizeof t->public_id, "%s", store_col_text(q, 2) ? store_col_text(q, 2) : "");
    int k = slot_from_name(store_col_text(q, 3));
    t->kind = k < 0 ? SLOT_TEST : (SlotKind)k;
    t->training_item = (int)col_i64_or(q, 4, -1);
    t->triplet = col_i64_or(q, 5, 0);
    for (int i = 0; i < 3; i++)
        t->s[i] = (int)col_i64_or(q, 6 + i, -1);
    t->correct[0] = (int)col_i64_or(q, 9, -1);
    t->correct[1] = (int)col_i64_or(q, 10, -1);
    t->served_at = col_i64_or(q, 11, -1);
    t->answered_at = col_i64_or(q, 12, -1);
    t->pos[0] = (int)col_i64_or(q, 13, -1);
    t->pos[1] = (int)col_i64_or(q, 14, -1);
    t->reply = xstrdup(store_col_text(q, 15));
    t->repeat_of = col_i64_or(q, 16, 0);
}

/* 0 found, 1 none, -1 error. by_public: look up public_id, else idx. */
static int load_trial(Store *s, int64_t session, int idx, const char *public_id, TrialRow *t,
                      char **errmsg)
{
    sqlite3_stmt *q = store_stmt(s, public_id ? ST_TRIAL_BY_PUBLIC : ST_TRIAL_AT);
    sqlite3_bind_int64(q, 1, session);
    if (public_id)
        store_bind_text(q, 2, public_id);
    else
        sqlite3_bind_int(q, 2, idx);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_ROW)
        read_trial(q, t);
    else if (rc != SQLITE_DONE)
        store_db_err(s, "loading trial", errmsg);
    sqlite3_reset(q);
    return rc == SQLITE_ROW ? 0 : rc == SQLITE_DONE ? 1 : -1;
}

/* ---- session start ---- */

static int insert_trial(Store *s, int64_t session, int idx, SlotKind kind, int item,
                        const int shown[3], const int correct[2], char **errmsg)
{
    char pub[24];
    snprintf(pub, sizeof pub, "%016llx", (unsigned long long)xrng_next(&s->rng));
    sqlite3_stmt *q = store_stmt(s, ST_TRIAL_INSERT);
    sqlite3_bind_int64(q, 1, session);
    sqlite3_bind_int(q, 2, idx);
    store_bind_text(q, 3, pub);
    store_bind_text(q, 4, slot_name(kind));
    if (kind == SLOT_TRAINING) {
        sqlite3_bind_int(q, 5, item);
        for (int i = 0; i < 3; i++)
            sqlite3_bind_int(q, 6 + i, shown[i]);
        sqlite3_bind_int(q, 9, correct[0]);
        sqlite3_bind_int(q, 10, correct[1]);
    }
    return store_step_done(s, q, errmsg);
}

/* Which experiment trials of a session are test and which validation: the
 * protocol's plan, drawn from the session's own salt so that it can be drawn
 * again whenever a trial row is created. kinds has n_test + n_val slots. */
static int plan_experiment(int64_t salt, int n_test, int n_val, SlotKind *kinds)
{
    Xrng r;
    xrng_seed(&r, (uint64_t)salt ^ 0x9e3779b97f4a7c15ULL);
    return protocol_plan_experiment(&r, n_test, n_val, kinds);
}

/* Training trial idx of a session, drawn from its salt like the experiment's
 * plan: a random choice of the listed training triplets in random order, each
 * with its images in a random order (the correct positions follow them). */
static int plan_training(const Config *cfg, int64_t salt, int idx, int *item, int shown[3],
                         int correct[2], char **errmsg)
{
    int n = cfg->n_training;
    int *items = n > 0 ? malloc((size_t)n * sizeof *items) : NULL;
    if (!items) {
        set_err(errmsg, n > 0 ? "out of memory" : "training trial %d, but no training triplets are listed", idx);
        return -1;
    }
    Xrng r;
    xrng_seed(&r, (uint64_t)salt ^ 0x6a09e667f3bcc909ULL);
    for (int i = 0; i < n; i++)
        items[i] = i;
    xrng_shuffle_int(&r, items, n);
    *item = items[idx % n]; /* % n: fewer listed now than when the session started */
    free(items);
    int perm[3];
    for (int i = 0; i <= idx; i++)
        protocol_random_order(&r, perm);
    const ConfigTraining *tr = &cfg->training[*item];
    int nc = 0;
    for (int k = 0; k < 3; k++) {
        shown[k] = tr->stim[perm[k]];
        if (perm[k] == tr->pair[0] || perm[k] == tr->pair[1])
            correct[nc++] = k;
    }
    return 0;
}

/* Creates the row of trial idx (not yet served) from the session's plan, when
 * it is first served: a session start writes one row, not 10 or 110.
 * Sessions started before rows were created lazily already have every row. */
static int materialize(Store *s, const SessionRow *sess, int idx, char **errmsg)
{
    const ProtocolConfig *p = &s->cfg->protocol;
    if (idx < sess->n_training) {
        int item, shown[3], correct[2];
        if (plan_training(s->cfg, sess->salt, idx, &item, shown, correct, errmsg) < 0)
            return -1;
        return insert_trial(s, sess->id, idx, SLOT_TRAINING, item, shown, correct, errmsg);
    }
    int n_exp = sess->n_trials - sess->n_training;
    int n_val = p->validation_trials, n_test = n_exp - n_val;
    SlotKind *kinds = malloc(((size_t)n_exp + 1) * sizeof *kinds);
    if (!kinds) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    /* The plan of the config the session started with; if the protocol's
     * counts changed since, the rest of the session is test trials. */
    if (n_test < 1 || plan_experiment(sess->salt, n_test, n_val, kinds) < 0)
        for (int i = 0; i < n_exp; i++)
            kinds[i] = SLOT_TEST;
    int rc = insert_trial(s, sess->id, idx, kinds[idx - sess->n_training], -1, NULL, NULL, errmsg);
    free(kinds);
    return rc;
}

ErrCode store_session_start_tx(Store *s, const SessionStart *in, int64_t now, json_t **reply,
                         char **errmsg)
{
    const Config *cfg = s->cfg;
    const ProtocolConfig *p = &cfg->protocol;
    ErrCode code = ERR_INTERNAL;
    SlotKind *kinds = NULL;
    *reply = NULL;
    /* The same worker on the same assignment (a lost reply, another browser)
     * gets their session back instead of a repeat_worker refusal. */
    sqlite3_stmt *q;
    if (in->assignment_id && in->assignment_id[0]) {
        q = store_stmt(s, ST_SESSION_OF_ASSIGNMENT);
        store_bind_text(q, 1, in->worker_id);
        store_bind_text(q, 2, in->assignment_id);
        if (sqlite3_step(q) == SQLITE_ROW)
            *reply = json_pack("{s:s, s:s, s:b}", "session", store_col_text(q, 0), "state",
                               store_col_text(q, 1), "resumed", 1);
        sqlite3_reset(q);
        if (*reply) {
            code = ERR_NONE;
            goto cleanup;
        }
    }
    q = store_stmt(s, ST_EXP_GET);
    int converged = sqlite3_step(q) == SQLITE_ROW && !strcmp(store_col_text(q, 0), "converged");
    sqlite3_reset(q);
    if (converged) {
        code = ERR_FINISHED;
        goto cleanup;
    }
    q = store_stmt(s, ST_BATCH_LAST);
    int have_batch = sqlite3_step(q) == SQLITE_ROW;
    /* The last of max_iterations batches is complete: data collection is
     * over even while the final fit (maybe a λ cross-validation of minutes)
     * still runs, so nobody starts work that no fit would use. */
    int collected = have_batch && sqlite3_column_int(q, 0) >= cfg->sampling.max_iterations &&
                    !strcmp(store_col_text(q, 1), "complete");
    sqlite3_reset(q);
    if (!have_batch) {
        code = ERR_UNAVAILABLE;
        goto cleanup;
    }
    if (collected) {
        code = ERR_FINISHED;
        goto cleanup;
    }
    if (!p->allow_repeat_workers) {
        q = store_stmt(s, ST_WORKER_EXISTS);
        store_bind_text(q, 1, in->worker_id);
        int seen = sqlite3_step(q) == SQLITE_ROW;
        sqlite3_reset(q);
        if (seen) {
            code = ERR_REPEAT_WORKER;
            goto cleanup;
        }
    }
    char token[64], ccode[32];
    if (random_hex(token, 24) < 0) { /* 192 bits from /dev/urandom */
        set_err(errmsg, "cannot read /dev/urandom");
        goto cleanup;
    }
    if (p->completion_code[0]) {
        snprintf(ccode, sizeof ccode, "%s", p->completion_code);
    } else {
        if (random_hex(ccode, 5) < 0) {
            set_err(errmsg, "cannot read /dev/urandom");
            goto cleanup;
        }
        for (char *c = ccode; *c; c++)
            if (*c >= 'a' && *c <= 'f')
                *c = (char)(*c - 'a' + 'A');
    }
    int n_training = p->training_trials;
    int n_exp = p->test_trials + p->validation_trials;
    int n_total = n_training + n_exp;
    Phase start = n_training > 0 ? PHASE_TRAINING : PHASE_EXPERIMENT;
    q = store_stmt(s, ST_SESSION_INSERT);
    store_bind_text(q, 1, token);
    store_bind_text(q, 2, in->worker_id);
    store_bind_text(q, 3, in->assignment_id);
    store_bind_text(q, 4, in->hit_id);
    store_bind_text(q, 5, in->turk_submit_to);
    store_bind_text(q, 6, in->user_agent);
    store_bind_text(q, 7, phase_name(start));
    sqlite3_bind_int(q, 8, n_total);
    sqlite3_bind_int(q, 9, n_training);
    store_bind_text(q, 10, ccode);
    int64_t salt = (int64_t)(xrng_next(&s->rng) >> 2);
    sqlite3_bind_int64(q, 11, salt);
    sqlite3_bind_int64(q, 12, now);
    store_bind_text(q, 13, in->platform);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    /* Every trial's row is created as it is first served (materialize): the
     * plan is a function of the salt, so a session start writes its own row
     * only. The plan is checked now, so that a start never promises a
     * session it cannot serve. */
    kinds = malloc(((size_t)n_exp + 1) * sizeof *kinds);
    if (!kinds) {
        set_err(errmsg, "out of memory");
        goto cleanup;
    }
    if (plan_experiment(salt, p->test_trials, p->validation_trials, kinds) < 0) {
        set_err(errmsg, "cannot plan %d validation trials among %d test trials",
                p->validation_trials, p->test_trials);
        goto cleanup;
    }
    *reply = json_pack("{s:s, s:s}", "session", token, "state", phase_name(start));
    code = *reply ? ERR_NONE : ERR_INTERNAL;
    if (!*reply)
        set_err(errmsg, "out of memory");
cleanup:
    free(kinds);
    return code;
}

/* ---- serving a trial ---- */

/* Whether this test trial should be a validation anchor: while
 * the current batch is not random and the session has served fewer test
 * trials from random batches than it has validation trials.  Validation
 * repeats are drawn from those anchors (store_anchor.c), so an honest
 * worker is judged on triplets the model expects to be answered
 * consistently, not on the ambiguous ones that adaptive selection seeks.
 * Under the fair rule a session takes anchors only if it starts its test
 * trials in the batch while the batch is young (a triplet of it not yet
 * served to anyone), and keeps to that: such a session's own triplets would
 * have no other answer to judge its agreement by (only the fit, which finds
 * them ambiguous), and the anchors' crowd is thick.  A later session's
 * triplets have the earlier sessions' answers, and its repeats are its own
 * test trials the fit ranks clear, as under a random batch: the anchors' 10
 * of 100 test trials are then selected ones.  A session still without
 * anchors when a new batch opens takes them there as it would have at its
 * start.  1 yes, 0 no, -1 error. */
static int wants_anchor(Store *s, const SessionRow *sess, int batch, const char *batch_selector,
                        char **errmsg)
{
    if (!batch_selector || !strcmp(batch_selector, "random"))
        return 0; /* every trial of a random batch is one */
    sqlite3_stmt *q = store_stmt(s, ST_ANCHOR_NEED);
    sqlite3_bind_int64(q, 1, sess->id);
    sqlite3_bind_int(q, 2, batch);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return store_db_err(s, "validation anchors", errmsg);
    }
    /* The session's planned validation trials: their rows exist only once
     * served (materialize), so count the plan, as long as the protocol's
     * counts are still those the session started with. */
    const ProtocolConfig *p = &s->cfg->protocol;
    int planned = sess->n_trials - sess->n_training == p->test_trials + p->validation_trials
                      ? p->validation_trials
                      : sqlite3_column_int(q, 0);
    int anchors = sqlite3_column_int(q, 1), in_batch = sqlite3_column_int(q, 2);
    sqlite3_reset(q);
    if (planned - anchors <= 0)
        return 0;
    if (anchors > 0 || strcmp(p->screening, "fair"))
        return 1;
    if (in_batch > 0)
        return 0;
    /* Its first test trial in this batch: asked once per session and batch. */
    q = store_stmt(s, ST_BATCH_YOUNG);
    sqlite3_bind_int(q, 1, batch);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return store_db_err(s, "validation anchors", errmsg);
    }
    int young = sqlite3_column_int(q, 0);
    sqlite3_reset(q);
    return young;
}

/* The picked row of q (id, a, b, c, answers in or being given) into *bt,
 * tri[3] and *served. */
static void take_pick(sqlite3_stmt *q, int64_t *bt, int tri[3], int *served)
{
    *bt = sqlite3_column_int64(q, 0);
    for (int k = 0; k < 3; k++)
        tri[k] = sqlite3_column_int(q, 1 + k);
    *served = sqlite3_column_int(q, 4);
}

/* A hole of an earlier batch the session has not seen: 1 with *bt, tri[3]
 * and *served, 0 for none, -1 + *errmsg.  A batch completes once served out
 * (store_batch.c), so the answers a rejected or abandoned session leaves
 * missing there are served again before the current batch's. */
static int pick_hole(Store *s, const SessionRow *sess, int batch, int64_t *bt, int tri[3],
                     int *served, char **errmsg)
{
    int need = s->cfg->sampling.responses_per_triplet;
    sqlite3_stmt *q = store_stmt(s, ST_PICK_HOLE);
    sqlite3_bind_int(q, 1, batch);
    sqlite3_bind_int64(q, 2, sess->id);
    sqlite3_bind_int(q, 3, need);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_ROW) {
        take_pick(q, bt, tri, served);
        sqlite3_reset(q);
        return 1;
    }
    sqlite3_reset(q);
    if (rc != SQLITE_DONE)
        return store_db_err(s, "looking for missing answers", errmsg);
    /* None for this session; none at all ends the search until the next loss. */
    q = store_stmt(s, ST_HOLES_ANY);
    sqlite3_bind_int(q, 1, batch);
    sqlite3_bind_int(q, 2, need);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return store_db_err(s, "looking for missing answers", errmsg);
    }
    s->holes = sqlite3_column_int(q, 0);
    sqlite3_reset(q);
    return 0;
}

/* A hole of an earlier batch (pick_hole), else the current batch's
 * least-answered triplet that the session has not seen, or if it has none,
 * any batch's.  0 with *bt, tri[3] and *served (its answers in or being
 * given before this one), or -1 + *errmsg. */
static int pick_triplet(Store *s, const SessionRow *sess, int batch, int64_t *bt, int tri[3],
                        int *served, char **errmsg)
{
    if (s->holes) {
        int h = pick_hole(s, sess, batch, bt, tri, served, errmsg);
        if (h != 0)
            return h < 0 ? -1 : 0;
    }
    sqlite3_stmt *q = store_stmt(s, ST_PICK_TRIPLET);
    sqlite3_bind_int(q, 1, batch);
    sqlite3_bind_int64(q, 2, sess->id);
    sqlite3_bind_int64(q, 3, sess->salt);
    int rc = sqlite3_step(q);
    if (rc == SQLITE_DONE) {
        /* The batch ran short (fewer triplets than test_trials): never a 500,
         * the least-answered unseen triplet of any batch instead. */
        sqlite3_reset(q);
        if (s->short_batch_warned != batch) {
            s->short_batch_warned = batch;
            LOG(LOG_WARN, "batch %d has no triplet session %lld has not seen: serving the "
                "least-answered unseen triplets of earlier batches", batch, (long long)sess->id);
        }
        q = store_stmt(s, ST_PICK_TRIPLET_ANY);
        sqlite3_bind_int64(q, 1, sess->id);
        sqlite3_bind_int64(q, 2, sess->salt);
        rc = sqlite3_step(q);
    }
    if (rc != SQLITE_ROW) {
        /* Unreachable while test_trials <= batch_size (config.c checks it). */
        if (rc == SQLITE_DONE)
            set_err(errmsg, "no batch has a triplet session %lld has not seen", (long long)sess->id);
        else
            store_db_err(s, "picking a triplet", errmsg);
        sqlite3_reset(q);
        return -1;
    }
    take_pick(q, bt, tri, served);
    sqlite3_reset(q);
    return 0;
}

typedef struct {
    int64_t id, triplet;
    int idx, t[3], s[3];
    int anchor;    /* its triplet is from a random batch */
    double expect; /* the newest fit's predicted repeat consistency; -1: no fit */
} Candidate;

/* Most consistent first; ties by position, so the draw is reproducible. */
static int by_expect(const void *x, const void *y)
{
    const Candidate *a = x, *b = y;
    if (a->expect != b->expect)
        return a->expect > b->expect ? -1 : 1;
    return (a->idx > b->idx) - (a->idx < b->idx);
}

/* The session's answered, not yet repeated test trials in *c (the caller
 * frees), *n of them: 0 or -1 + *errmsg. */
static int list_candidates(Store *s, const SessionRow *sess, Candidate **c, int *n, char **errmsg)
{
    int cap = 0, step;
    *c = NULL;
    *n = 0;
    sqlite3_stmt *q = store_stmt(s, ST_VAL_CANDIDATES);
    sqlite3_bind_int64(q, 1, sess->id);
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        if (*n == cap) {
            cap = cap ? 2 * cap : 64;
            Candidate *nc = realloc(*c, (size_t)cap * sizeof **c);
            if (!nc) {
                sqlite3_reset(q);
                set_err(errmsg, "out of memory");
                return -1;
            }
            *c = nc;
        }
        Candidate *x = &(*c)[(*n)++];
        x->id = sqlite3_column_int64(q, 0);
        x->idx = sqlite3_column_int(q, 1);
        x->triplet = sqlite3_column_int64(q, 2);
        for (int k = 0; k < 3; k++) {
            x->t[k] = sqlite3_column_int(q, 3 + k);
            x->s[k] = sqlite3_column_int(q, 6 + k);
        }
        x->anchor = sqlite3_column_int(q, 9);
        x->expect = sqlite3_column_type(q, 10) == SQLITE_NULL ? -1 : sqlite3_column_double(q, 10);
    }
    sqlite3_reset(q);
    return step == SQLITE_DONE ? 0 : store_db_err(s, "validation candidates", errmsg);
}

/* The test triplet the session would be served now (an anchor, a hole, or
 * the current batch's least answered), its predicted repeat consistency (-1
 * without a fit) and, unless an anchor, its answers in or being given
 * (*served, else -1): 0 or -1 + *errmsg. */
static int choose_test(Store *s, const SessionRow *sess, int64_t *bt, int tri[3], double *expect,
                       int *served, char **errmsg)
{
    *served = -1;
    sqlite3_stmt *q = store_stmt(s, ST_BATCH_CURRENT);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        set_err(errmsg, "no batch to serve from");
        return -1;
    }
    int batch = sqlite3_column_int(q, 0);
    char *selector = xstrdup(store_col_text(q, 1));
    sqlite3_reset(q);
    int anchor = wants_anchor(s, sess, batch, selector, errmsg);
    free(selector);
    if (anchor > 0) /* 0: none left, the current batch's */
        anchor = store_anchor_pick(s, sess->id, batch, bt, tri, errmsg);
    if (anchor < 0 || (anchor == 0 && pick_triplet(s, sess, batch, bt, tri, served, errmsg) < 0))
        return -1;
    /* Predicted now rather than when a validation trial picks among the
     * session's trials, which then only sorts what is stored. */
    return store_screen_expect(s, tri, expect, errmsg);
}

static int serve_test(Store *s, const SessionRow *sess, TrialRow *t, int64_t now, int *closed,
                      char **errmsg)
{
    int64_t bt;
    int tri[3], served;
    double expect;
    if (choose_test(s, sess, &bt, tri, &expect, &served, errmsg) < 0)
        return -1;
    /* The repeat candidates too, unused, as a validation trial makes a test
     * trial's choice (serve_validation): one cost for both kinds. */
    Candidate *unused = NULL;
    int n_unused;
    int listed = list_candidates(s, sess, &unused, &n_unused, errmsg);
    free(unused);
    if (listed < 0)
        return -1;
    int perm[3];
    protocol_random_order(&s->rng, perm); /* image positions are random and stored */
    for (int k = 0; k < 3; k++)
        t->s[k] = tri[perm[k]];
    sqlite3_stmt *q = store_stmt(s, ST_TRIAL_SERVE_TEST);
    sqlite3_bind_int64(q, 1, bt);
    for (int k = 0; k < 3; k++) {
        sqlite3_bind_int(q, 2 + k, tri[k]);
        sqlite3_bind_int(q, 5 + k, t->s[k]);
    }
    sqlite3_bind_int64(q, 8, now);
    sqlite3_bind_int64(q, 9, t->id);
    if (expect >= 0)
        sqlite3_bind_double(q, 10, expect);
    if (store_step_done(s, q, errmsg) < 0)
        return -1;
    q = store_stmt(s, ST_PENDING_INC);
    sqlite3_bind_int64(q, 1, bt);
    if (store_step_done(s, q, errmsg) < 0)
        return -1;
    /* The least-answered triplet reaching the target may have served the
     * batch out: it completes now, and the next one opens while this
     * session and the others in flight answer (server/README.md, Batches). */
    if (served + 1 == s->cfg->sampling.responses_per_triplet &&
        store_batch_check_complete(s, now, closed, errmsg) < 0)
        return -1;
    t->triplet = bt;
    t->served_at = now;
    return 0;
}

static int serve_validation(Store *s, const SessionRow *sess, TrialRow *t, int64_t now,
                            char **errmsg)
{
    Candidate *c = NULL;
    int n = 0, rc = -1;
    /* A test trial's choice too, unused, as a test trial lists the repeat
     * candidates (serve_test): serving costs the same whatever the trial's
     * kind, so its timing does not betray a repeat (bench_serve_kind).  A
     * session that has seen every triplet (test_trials equal to the batch's
     * size in a one-batch study) has none left to choose, which is no reason
     * to refuse its repeat. */
    int64_t unused_bt;
    int unused_tri[3], unused_served;
    double unused_expect;
    char *unused_err = NULL;
    if (choose_test(s, sess, &unused_bt, unused_tri, &unused_expect, &unused_served, &unused_err) < 0)
        free(unused_err);
    if (list_candidates(s, sess, &c, &n, errmsg) < 0)
        goto cleanup;
    if (n == 0) { /* the plan guarantees an earlier unrepeated test trial */
        set_err(errmsg, "no earlier test trial to repeat at trial %d", t->idx);
        goto cleanup;
    }
    /* Only anchors (trials from random batches) when there are any: a repeat
     * measures the worker, not how ambiguous the model's choice was. */
    int na = 0;
    for (int i = 0; i < n; i++)
        if (c[i].anchor)
            c[na++] = c[i];
    if (na > 0)
        n = na;
    /* Not the one just before, if there is another, so the repeat is not
     * obvious. */
    if (n > 1 && c[n - 1].idx == t->idx - 1)
        n--;
    /* The fair rule, with a fit: only the share it predicted (when each was
     * served) an honest worker answers the same way twice
     * (analysis/anchor_rank.h), whatever the selector; the prediction goes
     * with the repeat to judge it (store_screen.c).  The paper's: any. */
    int m = n;
    int fair = !strcmp(s->cfg->protocol.screening, "fair");
    if (fair)
        qsort(c, (size_t)n, sizeof *c, by_expect);
    if (fair && n > 1 && c[0].expect >= 0) {
        m = (int)(ANCHOR_SHARE * n + 0.5);
        m = m < 1 ? 1 : m;
    }
    const Candidate *o = &c[xrng_below_exact(&s->rng, (uint64_t)m)];
    protocol_validation_order(&s->rng, o->s, t->s);
    sqlite3_stmt *q = store_stmt(s, ST_TRIAL_SERVE_VAL);
    sqlite3_bind_int64(q, 1, o->triplet);
    sqlite3_bind_int64(q, 2, o->id);
    for (int k = 0; k < 3; k++) {
        sqlite3_bind_int(q, 3 + k, o->t[k]);
        sqlite3_bind_int(q, 6 + k, t->s[k]);
    }
    sqlite3_bind_int64(q, 9, now);
    sqlite3_bind_int64(q, 10, t->id);
    if (o->expect >= 0)
        sqlite3_bind_double(q, 11, o->expect);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    t->triplet = o->triplet;
    t->repeat_of = o->id;
    t->served_at = now;
    rc = 0;
cleanup:
    free(c);
    return rc;
}

static int serve(Store *s, const SessionRow *sess, TrialRow *t, int64_t now, int *closed,
                 char **errmsg)
{
    if (t->kind == SLOT_TEST)
        return serve_test(s, sess, t, now, closed, errmsg);
    if (t->kind == SLOT_VALIDATION)
        return serve_validation(s, sess, t, now, errmsg);
    sqlite3_stmt *q = store_stmt(s, ST_TRIAL_SERVE);
    sqlite3_bind_int64(q, 1, now);
    sqlite3_bind_int64(q, 2, t->id);
    t->served_at = now;
    return store_step_done(s, q, errmsg);
}

const char *store_shown_code(const Config *cfg, const char *platform, Outcome outcome,
                             const char *own)
{
    own = own ? own : "";
    if (!platform || strcmp(platform, "prolific"))
        return own;
    const char *fixed = outcome == OUTCOME_REJECTED_TRAINING ? cfg->prolific.screened_out_code
                        : outcome == OUTCOME_ABANDONED       ? ""
                                                              : cfg->prolific.completed_code;
    return fixed[0] ? fixed : own;
}

/* Whether the session's end-of-study questions are answered: the page asks
 * them once, in whatever browser the participant comes back with. */
static int questions_answered(Store *s, int64_t session)
{
    sqlite3_stmt *q = store_stmt(s, ST_QUESTIONS_EXISTS);
    sqlite3_bind_int64(q, 1, session);
    int yes = sqlite3_step(q) == SQLITE_ROW;
    sqlite3_reset(q);
    return yes;
}

static json_t *done_reply(Store *s, const SessionRow *sess)
{
    const Config *cfg = s->cfg;
    json_t *r = json_pack("{s:s, s:s, s:s}", "state", "done", "outcome", outcome_name(sess->outcome),
                          "completion_code", store_shown_code(cfg, sess->platform, sess->outcome, sess->completion_code));
    if (r && cfg->study.n_questions)
        json_object_set_new(r, "questions_answered", json_boolean(questions_answered(s, sess->id)));
    if (r && sess->assignment_id)
        json_object_set_new(r, "assignment_id", json_string(sess->assignment_id));
    if (r && sess->turk_submit_to)
        json_object_set_new(r, "turk_submit_to", json_string(sess->turk_submit_to));
    return r;
}

static json_t *trial_reply(const Store *s, const char *token, const SessionRow *sess,
                           const TrialRow *t)
{
    int training = t->kind == SLOT_TRAINING;
    int index = training ? t->idx : t->idx - sess->n_training;
    int total = training ? sess->n_training : sess->n_trials - sess->n_training;
    char served[32];
    format_iso_ms(t->served_at, served);
    json_t *images = json_array();
    for (int k = 0; k < 3 && images; k++)
        json_array_append_new(images, wire_image_url(token, t->public_id, k)); /* opaque */
    json_t *r = json_pack("{s:s, s:{s:s, s:s, s:i, s:i, s:o, s:i, s:s}}", "state",
                          phase_name(sess->phase), "trial", "id", t->public_id, "phase",
                          training ? "training" : "experiment", "index", index, "total", total,
                          "images", images, "enable_after_ms", s->cfg->protocol.delay_ms,
                          "served_at", served);
    int any_2x = 0;
    for (int k = 0; k < 3; k++)
        any_2x |= s->cfg->stimuli[t->s[k]].image_2x != NULL;
    if (r && any_2x) { /* srcset: 298 CSS px, 596 device px on 2x screens */
        json_t *hi = json_array();
        for (int k = 0; k < 3 && hi; k++)
            json_array_append_new(hi, wire_image_url_2x(token, t->public_id, k)); /* opaque */
        json_object_set_new(json_object_get(r, "trial"), "images_2x", hi);
    }
    return r;
}

ErrCode store_session_trial_tx(Store *s, const char *token, int64_t now, json_t **reply,
                               int *batch_completed, char **errmsg)
{
    ErrCode code = ERR_INTERNAL;
    SessionRow sess = {0};
    TrialRow t = {0};
    *reply = NULL;
    *batch_completed = 0;
    int found = load_session(s, token, &sess, errmsg);
    if (found != 0) {
        code = found > 0 ? ERR_UNKNOWN_SESSION : ERR_INTERNAL;
        goto cleanup;
    }
    if (sess.phase == PHASE_DONE) {
        *reply = done_reply(s, &sess);
        code = *reply ? ERR_NONE : ERR_INTERNAL;
        goto cleanup;
    }
    found = load_trial(s, sess.id, sess.current_idx, NULL, &t, errmsg);
    if (found == 1 && sess.current_idx < sess.n_trials) {
        if (materialize(s, &sess, sess.current_idx, errmsg) < 0)
            goto cleanup;
        found = load_trial(s, sess.id, sess.current_idx, NULL, &t, errmsg);
    }
    if (found != 0) {
        if (found > 0)
            set_err(errmsg, "session %lld has no trial %d", (long long)sess.id, sess.current_idx);
        goto cleanup;
    }
    /* Only the first request serves the trial (and counts as activity); a
     * re-read writes nothing. */
    if (t.served_at < 0) {
        if (serve(s, &sess, &t, now, batch_completed, errmsg) < 0)
            goto cleanup;
        sqlite3_stmt *q = store_stmt(s, ST_SESSION_TOUCH);
        sqlite3_bind_int64(q, 1, now);
        sqlite3_bind_int64(q, 2, sess.id);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
    }
    *reply = trial_reply(s, token, &sess, &t);
    code = *reply ? ERR_NONE : ERR_INTERNAL;
cleanup:
    if (code == ERR_INTERNAL && errmsg && !*errmsg)
        set_err(errmsg, "out of memory");
    session_row_clear(&sess);
    free(t.reply);
    return code;
}

/* ---- answers ---- */

/* Session counters move when a session ends: accepted moves its test triplets
 * from pending to accepted; any other end just releases them. */
static int settle(Store *s, int64_t session, Outcome outcome, char **errmsg)
{
    sqlite3_stmt *q = store_stmt(s, outcome == OUTCOME_ACCEPTED ? ST_ACCEPT_COUNTERS : ST_RELEASE_COUNTERS);
    sqlite3_bind_int64(q, 1, session);
    if (store_step_done(s, q, errmsg) < 0)
        return -1;
    if (outcome != OUTCOME_ACCEPTED)
        s->holes = 1; /* its answers are missing, perhaps in a batch already served out */
    if (outcome == OUTCOME_REJECTED_VALIDATION) { /* flagged, never deleted */
        q = store_stmt(s, ST_FLAG_REJECTED);
        sqlite3_bind_int64(q, 1, session);
        return store_step_done(s, q, errmsg);
    }
    return 0;
}

/* The answer's row update, bound: its time, positions, rt, correctness
 * (< 0: not a training trial) and reply (NULL: stored later with
 * ST_TRIAL_REPLY, once the screen that needs this answer has run). */
static sqlite3_stmt *answer_stmt(Store *s, int64_t trial, int64_t now, int pa, int pb,
                                 int64_t rt_ms, int correct, const char *reply)
{
    sqlite3_stmt *q = store_stmt(s, ST_TRIAL_ANSWER);
    sqlite3_bind_int64(q, 1, now);
    sqlite3_bind_int(q, 2, pa);
    sqlite3_bind_int(q, 3, pb);
    sqlite3_bind_int64(q, 4, rt_ms);
    if (correct >= 0)
        sqlite3_bind_int(q, 5, correct);
    store_bind_text(q, 6, reply);
    sqlite3_bind_int64(q, 7, trial);
    return q;
}

ErrCode store_session_answer_tx(Store *s, const char *token, const char *trial_id, int pa, int pb,
                          int64_t rt_ms, int64_t now, json_t **reply, int *batch_completed,
                          char **errmsg)
{
    const ProtocolConfig *p = &s->cfg->protocol;
    ErrCode code = ERR_INTERNAL;
    SessionRow sess = {0};
    TrialRow t = {0};
    char *reply_text = NULL, *screening = NULL;
    *reply = NULL;
    *batch_completed = 0;
    if (pa > pb) {
        int x = pa;
        pa = pb;
        pb = x;
    }
    int found = load_session(s, token, &sess, errmsg);
    if (found != 0) {
        code = found > 0 ? ERR_UNKNOWN_SESSION : ERR_INTERNAL;
        goto cleanup;
    }
    found = load_trial(s, sess.id, 0, trial_id, &t, errmsg);
    if (found != 0) {
        code = found > 0 ? ERR_UNKNOWN_TRIAL : ERR_INTERNAL;
        goto cleanup;
    }
    if (t.answered_at >= 0) { /* a repeat: the same answer gets the same reply */
        if (t.pos[0] != pa || t.pos[1] != pb || !t.reply) {
            code = ERR_ALREADY_ANSWERED;
            goto cleanup;
        }
        json_error_t jerr;
        *reply = json_loads(t.reply, 0, &jerr);
        if (!*reply) {
            set_err(errmsg, "stored reply of trial %lld: %s", (long long)t.id, jerr.text);
            goto cleanup;
        }
        code = ERR_NONE; /* nothing written */
        goto cleanup;
    }
    if (sess.phase == PHASE_DONE) {
        code = ERR_SESSION_DONE;
        goto cleanup;
    }
    if (t.idx != sess.current_idx || t.served_at < 0) {
        code = ERR_NOT_CURRENT;
        goto cleanup;
    }
    if (now - t.served_at < p->delay_ms) { /* the 3-second rule; nothing stored */
        code = ERR_TOO_EARLY;
        goto cleanup;
    }
    if (rt_ms > now - t.served_at + RT_TOLERANCE_MS) { /* longer than it has been */
        set_err(errmsg, "rt_ms %lld is longer than the %lld ms since the trial was served",
                (long long)rt_ms, (long long)(now - t.served_at));
        code = ERR_BAD_REQUEST;
        goto cleanup;
    }
    int correct = -1; /* training: right answer; validation: consistent; test: none */
    if (t.kind == SLOT_TRAINING) {
        correct = protocol_training_correct(pa, pb, t.correct[0], t.correct[1]);
    } else if (t.kind == SLOT_VALIDATION) {
        sqlite3_stmt *q = store_stmt(s, ST_TRIAL_SHOWN);
        sqlite3_bind_int64(q, 1, t.repeat_of);
        if (sqlite3_step(q) != SQLITE_ROW) {
            sqlite3_reset(q);
            set_err(errmsg, "validation trial %lld: original %lld missing", (long long)t.id,
                    (long long)t.repeat_of);
            goto cleanup;
        }
        int os[3] = {sqlite3_column_int(q, 0), sqlite3_column_int(q, 1), sqlite3_column_int(q, 2)};
        int oa = sqlite3_column_int(q, 3), ob = sqlite3_column_int(q, 4);
        sqlite3_reset(q);
        correct = protocol_same_pair(t.s, pa, pb, os, oa, ob);
    }
    int errors = sess.training_errors + (correct == 0 && t.kind == SLOT_TRAINING);
    int answered = t.idx + 1;
    Outcome outcome;
    Phase next = protocol_next_phase(p, sess.n_training, sess.n_trials, answered, errors, &outcome);
    double consistency = -1;
    int stored_early = 0;
    if (next == PHASE_DONE && outcome == OUTCOME_NONE && !strcmp(p->screening, "fair")) {
        /* The fair rule reads every answer from the table, this one too:
         * stored now, and again with its reply below. */
        stored_early = 1;
        if (store_step_done(s, answer_stmt(s, t.id, now, pa, pb, rt_ms, correct, NULL), errmsg) < 0 ||
            store_screen_decide(s, sess.id, &outcome, &consistency, &screening, errmsg) < 0)
            goto cleanup;
    } else if (next == PHASE_DONE && outcome == OUTCOME_NONE) {
        sqlite3_stmt *q = store_stmt(s, ST_VAL_COUNT);
        sqlite3_bind_int64(q, 1, sess.id);
        int n_val = 0, n_ok = 0;
        if (sqlite3_step(q) == SQLITE_ROW) {
            n_val = sqlite3_column_int(q, 0);
            n_ok = sqlite3_column_int(q, 1) + (t.kind == SLOT_VALIDATION && correct == 1);
        }
        sqlite3_reset(q);
        outcome = protocol_final_outcome(p, n_val, n_ok, &consistency);
        screening = xasprintf("{\"rule\":\"paper\",\"decided_by\":\"consistency\",\"statistic\":%.6g,"
                              "\"threshold\":%.6g}", consistency, p->validation_min_consistency);
    } else if (outcome == OUTCOME_REJECTED_TRAINING) {
        screening = xasprintf("{\"rule\":\"%s\",\"decided_by\":\"training\",\"statistic\":%d,"
                              "\"threshold\":%d}", p->screening, errors, p->training_max_errors);
    }
    if (next == PHASE_DONE) {
        if (settle(s, sess.id, outcome, errmsg) < 0)
            goto cleanup;
        if (outcome == OUTCOME_ACCEPTED && store_batch_check_complete(s, now, batch_completed, errmsg) < 0)
            goto cleanup;
    }
    sess.phase = next;
    sess.outcome = outcome;
    json_t *r = next == PHASE_DONE ? done_reply(s, &sess)
                                   : json_pack("{s:s}", "state", phase_name(next));
    if (!r)
        goto cleanup;
    json_object_set_new(r, "trial_id", json_string(t.public_id));
    if (t.kind == SLOT_TRAINING) {
        json_object_set_new(r, "correct", json_boolean(correct));
        json_object_set_new(r, "correct_pair", json_pack("[i, i]", t.correct[0], t.correct[1]));
    }
    reply_text = json_dumps(r, JSON_COMPACT);
    *reply = r;
    sqlite3_stmt *q;
    if (stored_early) {
        q = store_stmt(s, ST_TRIAL_REPLY);
        store_bind_text(q, 1, reply_text);
        sqlite3_bind_int64(q, 2, t.id);
    } else {
        q = answer_stmt(s, t.id, now, pa, pb, rt_ms, correct, reply_text);
    }
    if (!reply_text || store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    q = store_stmt(s, ST_SESSION_UPDATE);
    store_bind_text(q, 1, phase_name(next));
    store_bind_text(q, 2, outcome_name(outcome));
    sqlite3_bind_int(q, 3, answered);
    sqlite3_bind_int(q, 4, errors);
    if (consistency >= 0)
        sqlite3_bind_double(q, 5, consistency);
    if (next == PHASE_DONE)
        sqlite3_bind_int64(q, 6, now);
    sqlite3_bind_int64(q, 7, now);
    sqlite3_bind_int64(q, 8, sess.id);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    if (screening) {
        q = store_stmt(s, ST_SESSION_SCREENING);
        store_bind_text(q, 1, screening);
        sqlite3_bind_int64(q, 2, sess.id);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
    }
    if (next == PHASE_DONE)
        LOG(LOG_INFO, "session %lld (worker %s) done: %s", (long long)sess.id, sess.worker_id,
            outcome_name(outcome));
    code = ERR_NONE;
cleanup:
    if (code != ERR_NONE) {
        json_decref(*reply);
        *reply = NULL;
        *batch_completed = 0;
        if (code == ERR_INTERNAL && errmsg && !*errmsg)
            set_err(errmsg, "out of memory");
    }
    session_row_clear(&sess);
    free(t.reply);
    free(reply_text);
    free(screening);
    return code;
}

/* ---- one call, one transaction (direct callers; the server batches them
 * through store_writer.c instead) ---- */

static int call_begin(Store *s, char **errmsg)
{
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0) {
        pthread_mutex_unlock(&s->mu);
        return -1;
    }
    return 0;
}

/* Commits on success, else rolls back; a failed commit drops the reply. */
static ErrCode call_end(Store *s, ErrCode code, json_t **reply, char **errmsg)
{
    if (code == ERR_NONE && store_tx_commit(s, errmsg) < 0) {
        code = ERR_INTERNAL;
        json_decref(*reply);
        *reply = NULL;
    }
    if (code != ERR_NONE)
        store_tx_rollback(s);
    pthread_mutex_unlock(&s->mu);
    return code;
}

ErrCode store_session_start(Store *s, const SessionStart *in, int64_t now, json_t **reply,
                            char **errmsg)
{
    *reply = NULL;
    if (call_begin(s, errmsg) < 0)
        return ERR_INTERNAL;
    return call_end(s, store_session_start_tx(s, in, now, reply, errmsg), reply, errmsg);
}

ErrCode store_session_trial(Store *s, const char *token, int64_t now, json_t **reply,
                            int *batch_completed, char **errmsg)
{
    *reply = NULL;
    *batch_completed = 0;
    if (call_begin(s, errmsg) < 0)
        return ERR_INTERNAL;
    ErrCode code = store_session_trial_tx(s, token, now, reply, batch_completed, errmsg);
    code = call_end(s, code, reply, errmsg);
    if (code != ERR_NONE)
        *batch_completed = 0;
    return code;
}

ErrCode store_session_answer(Store *s, const char *token, const char *trial_id, int pa, int pb,
                             int64_t rt_ms, int64_t now, json_t **reply, int *batch_completed,
                             char **errmsg)
{
    *reply = NULL;
    *batch_completed = 0;
    if (call_begin(s, errmsg) < 0)
        return ERR_INTERNAL;
    ErrCode code = store_session_answer_tx(s, token, trial_id, pa, pb, rt_ms, now, reply,
                                     batch_completed, errmsg);
    code = call_end(s, code, reply, errmsg);
    if (code != ERR_NONE)
        *batch_completed = 0;
    return code;
}

/* ---- abandoned sessions ---- */

int store_sweep_locked(Store *s, int64_t now, int *released, char **errmsg)
{
    int64_t cutoff = now - (int64_t)s->cfg->protocol.assignment_timeout_s * 1000;
    int64_t ids[256];
    int n = 0, total = 0;
    do { /* in chunks of 256, so the select is finished before the updates */
        sqlite3_stmt *q = store_stmt(s, ST_STALE);
        sqlite3_bind_int64(q, 1, cutoff);
        n = 0;
        while (n < 256 && sqlite3_step(q) == SQLITE_ROW)
            ids[n++] = sqlite3_column_int64(q, 0);
        sqlite3_reset(q);
        for (int i = 0; i < n; i++) {
            if (settle(s, ids[i], OUTCOME_ABANDONED, errmsg) < 0)
                return -1;
            q = store_stmt(s, ST_ABANDON);
            sqlite3_bind_int64(q, 1, now);
            sqlite3_bind_int64(q, 2, ids[i]);
            if (store_step_done(s, q, errmsg) < 0)
                return -1;
            LOG(LOG_INFO, "session %lld abandoned: its triplets are released", (long long)ids[i]);
        }
        total += n;
    } while (n == 256);
    if (released)
        *released = total;
    return 0;
}

int store_sweep(Store *s, int64_t now, int *released, char **errmsg)
{
    pthread_mutex_lock(&s->mu);
    int rc = store_tx_begin(s, errmsg);
    if (rc == 0)
        rc = store_sweep_locked(s, now, released, errmsg);
    if (rc == 0)
        rc = store_tx_commit(s, errmsg);
    if (rc < 0)
        store_tx_rollback(s);
    pthread_mutex_unlock(&s->mu);
    return rc;
}
