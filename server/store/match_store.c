/* match_store.c: sessions, trials and operations of the matching study, each
 * call one transaction on the Store's connection under its mutex. */
#include "match_store.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "match_protocol.h"
#include "match_stats.h"
#include "store_internal.h"

enum {
    M_SESSION_OF_ASSIGNMENT,
    M_WORKER_EXISTS,
    M_SESSION_INSERT,
    M_NEXT_PARTICIPANT,
    M_MSESSION_INSERT,
    M_TRIAL_INSERT,
    M_LOAD,
    M_TRIALS,
    M_TRIAL_START,
    M_OP_GET,
    M_OP_INSERT,
    M_TRIAL_NOPS,
    M_LAST_OP,
    M_TRIAL_FINISH,
    M_PHASE,
    M_SESSION_STATE,
    M_TOUCH,
    M_RATE,
    M_DUMP_TRIALS,
    M_DUMP_OPS,
    M_COUNT_
};

static const char *const msql[M_COUNT_] = {
    [M_SESSION_OF_ASSIGNMENT] =
        "SELECT s.token, ms.phase FROM sessions s JOIN match_sessions ms ON ms.session = s.id"
        " WHERE s.worker_id = ?1 AND s.assignment_id = ?2 ORDER BY s.id DESC LIMIT 1",
    [M_WORKER_EXISTS] = "SELECT 1 FROM sessions WHERE worker_id = ?1 LIMIT 1",
    [M_SESSION_INSERT] =
        "INSERT INTO sessions (token, worker_id, assignment_id, hit_id, turk_submit_to, user_agent,"
        " state, n_trials, n_training, completion_code, salt, created_at, last_active_at)"
        " VALUES (?1, ?2, ?3, ?4, ?5, ?6, 'training', ?7, 1, ?8, ?9, ?10, ?10)",
    [M_NEXT_PARTICIPANT] = "SELECT COALESCE(MAX(participant) + 1, 0) FROM match_sessions",
    [M_MSESSION_INSERT] =
        "INSERT INTO match_sessions (session, phase, participant, dims) VALUES (?1, 'intro', ?2, ?3)",
    [M_TRIAL_INSERT] =
        "INSERT INTO match_trials (session, idx, public_id, kind, task, task_idx, condition,"
        " start_point, target_point, target_stimulus) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
    [M_LOAD] =
        "SELECT s.id, s.state, s.outcome, s.completion_code, s.assignment_id, s.turk_submit_to,"
        " s.created_at, ms.phase, ms.participant, ms.dims, ms.intro_done_at, s.n_trials"
        " FROM sessions s JOIN match_sessions ms ON ms.session = s.id WHERE s.token = ?1",
    [M_TRIALS] =
        "SELECT id, idx, public_id, kind, task, task_idx, condition, start_point, target_point,"
        " started_at, finished_at, final_point, n_ops, rating FROM match_trials"
        " WHERE session = ?1 ORDER BY idx",
    [M_TRIAL_START] = "UPDATE match_trials SET started_at = ?2 WHERE id = ?1 AND started_at IS NULL",
    [M_OP_GET] = "SELECT type, point, axis, col, step, client_ms FROM match_ops"
                 " WHERE trial = ?1 AND seq = ?2",
    [M_OP_INSERT] = "INSERT INTO match_ops (trial, seq, type, point, axis, col, step, client_ms,"
                    " server_ms) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
    [M_TRIAL_NOPS] = "UPDATE match_trials SET n_ops = ?2 WHERE id = ?1",
    [M_LAST_OP] = "SELECT point FROM match_ops WHERE trial = ?1 ORDER BY seq DESC LIMIT 1",
    [M_TRIAL_FINISH] = "UPDATE match_trials SET finished_at = ?2, final_point = ?3, client_ms = ?4"
                       " WHERE id = ?1 AND finished_at IS NULL",
    [M_PHASE] = "UPDATE match_sessions SET phase = ?2, intro_done_at = COALESCE(intro_done_at, ?3)"
                " WHERE session = ?1",
    [M_SESSION_STATE] =
        "UPDATE sessions SET state = ?2, outcome = ?3, current_idx = ?4, last_active_at = ?5,"
        " finished_at = ?6 WHERE id = ?1",
    [M_TOUCH] = "UPDATE sessions SET last_active_at = ?2 WHERE id = ?1",
    [M_RATE] = "UPDATE match_trials SET rating = ?2, rated_at = ?3 WHERE id = ?1",
    [M_DUMP_TRIALS] =
        "SELECT t.id, t.session, s.worker_id, ms.participant, COALESCE(s.outcome, s.state), t.idx,"
        " t.public_id, t.kind, t.task, t.task_idx, t.condition, t.start_point, t.target_point,"
        " t.final_point, t.started_at, t.finished_at, t.client_ms, t.rating, t.n_ops,"
        " t.target_stimulus FROM match_trials t JOIN sessions s ON s.id = t.session"
        " JOIN match_sessions ms ON ms.session = t.session ORDER BY ms.participant, t.idx",
    [M_DUMP_OPS] = "SELECT seq, type, point, axis, col, step, client_ms, server_ms FROM match_ops"
                   " WHERE trial = ?1 ORDER BY seq",
};

struct MatchStore {
    Store *s;
    const Config *cfg;
    const MatchPlan *plan;
    sqlite3_stmt *st[M_COUNT_];
};

/* ---- the plan ---- */

void match_plan_free(MatchPlan *p)
{
    if (!p)
        return;
    free(p->train_start);
    free(p->train_target);
    for (int i = 0; p->mc && i < p->mc->n_tasks; i++) {
        if (p->task_start)
            free(p->task_start[i]);
        if (p->task_target)
            free(p->task_target[i]);
    }
    free(p->task_start);
    free(p->task_target);
    free(p);
}

static double *resolve(const MatchPoint *mp, int dims, const double *centre,
                       int (*stim_point)(void *, int, double *), void *ctx, const char *what,
                       char **errmsg)
{
    double *x = calloc((size_t)dims, sizeof *x);
    if (!x) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    if (mp->point) {
        if (mp->dims != dims) {
            set_err(errmsg, "matching.%s has %d coordinates but the space has %d dimensions", what,
                    mp->dims, dims);
            free(x);
            return NULL;
        }
        memcpy(x, mp->point, (size_t)dims * sizeof *x);
    } else if (mp->stimulus >= 0) {
        if (stim_point(ctx, mp->stimulus, x) < 0) {
            set_err(errmsg, "matching.%s: the stimulus has no coordinates in the space", what);
            free(x);
            return NULL;
        }
    } else {
        memcpy(x, centre, (size_t)dims * sizeof *x);
    }
    return x;
}

MatchPlan *match_plan_new(const MatchConfig *mc, int dims, const double *centre,
                          int (*stim_point)(void *ctx, int stimulus, double *out), void *ctx,
                          char **errmsg)
{
    MatchPlan *p = calloc(1, sizeof *p);
    if (!p || dims < 1 || dims > MATCH_MAX_DIMS) {
        set_err(errmsg, p ? "the space has %d dimensions (1-64 supported)" : "out of memory", dims);
        free(p);
        return NULL;
    }
    p->dims = dims;
    p->mc = mc;
    char what[64];
    p->task_start = calloc((size_t)mc->n_tasks, sizeof *p->task_start);
    p->task_target = calloc((size_t)mc->n_tasks, sizeof *p->task_target);
    if (!p->task_start || !p->task_target) {
        set_err(errmsg, "out of memory");
        goto fail;
    }
    if (!(p->train_start = resolve(&mc->training.start, dims, centre, stim_point, ctx,
                                   "training.start", errmsg)) ||
        !(p->train_target = resolve(&mc->training.target, dims, centre, stim_point, ctx,
                                    "training.target", errmsg)))
        goto fail;
    for (int i = 0; i < mc->n_tasks; i++) {
        snprintf(what, sizeof what, "tasks[%d].start", i);
        if (!(p->task_start[i] = resolve(&mc->tasks[i].start, dims, centre, stim_point, ctx, what,
                                         errmsg)))
            goto fail;
        snprintf(what, sizeof what, "tasks[%d].target", i);
        if (!(p->task_target[i] = resolve(&mc->tasks[i].target, dims, centre, stim_point, ctx,
                                          what, errmsg)))
            goto fail;
    }
    return p;
fail:
    match_plan_free(p);
    return NULL;
}

/* ---- statements ---- */

MatchStore *match_store_open(Store *s, const Config *cfg, const MatchPlan *plan, char **errmsg)
{
    MatchStore *m = calloc(1, sizeof *m);
    if (!m) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    m->s = s;
    m->cfg = cfg;
    m->plan = plan;
    for (int i = 0; i < M_COUNT_; i++)
        if (sqlite3_prepare_v3(s->db, msql[i], -1, SQLITE_PREPARE_PERSISTENT, &m->st[i], NULL) !=
            SQLITE_OK) {
            set_err(errmsg, "preparing %s: %s", msql[i], sqlite3_errmsg(s->db));
            match_store_close(m);
            return NULL;
        }
    return m;
}

void match_store_close(MatchStore *m)
{
    if (!m)
        return;
    for (int i = 0; i < M_COUNT_; i++)
        sqlite3_finalize(m->st[i]);
    free(m);
}

static sqlite3_stmt *mst(MatchStore *m, int id)
{
    sqlite3_reset(m->st[id]);
    sqlite3_clear_bindings(m->st[id]);
    return m->st[id];
}

/* ---- points as JSON text ---- */

static char *point_text(const double *x, int n)
{
    size_t cap = (size_t)n * 26 + 3, len = 0;
    char *out = malloc(cap);
    if (!out)
        return NULL;
    out[len++] = '[';
    for (int i = 0; i < n; i++)
        len += (size_t)snprintf(out + len, cap - len, "%s%.17g", i ? "," : "", x[i]);
    out[len++] = ']';
    out[len] = '\0';
    return out;
}

/* Parses a stored point into x[dims]; 0 or -1. */
static int point_parse(const char *text, double *x, int dims)
{
    json_t *j = text ? json_loads(text, 0, NULL) : NULL;
    int ok = json_is_array(j) && (int)json_array_size(j) == dims;
    for (int i = 0; ok && i < dims; i++) {
        json_t *v = json_array_get(j, (size_t)i);
        ok = json_is_number(v);
        if (ok)
            x[i] = json_number_value(v);
    }
    json_decref(j);
    return ok ? 0 : -1;
}

static json_t *point_json(const char *text)
{
    json_t *j = text ? json_loads(text, 0, NULL) : NULL;
    return j ? j : json_null();
}

/* ---- session start ---- */

static int insert_trial(MatchStore *m, int64_t session, int idx, int task_idx, int condition,
                        char **errmsg)
{
    const MatchPlan *p = m->plan;
    const MatchConfig *mc = p->mc;
    const MatchTask *t = task_idx < 0 ? &mc->training : &mc->tasks[task_idx];
    const double *start = task_idx < 0 ? p->train_start : p->task_start[task_idx];
    const double *target = task_idx < 0 ? p->train_target : p->task_target[task_idx];
    char pub[24];
    snprintf(pub, sizeof pub, "%016llx", (unsigned long long)xrng_next(&m->s->rng));
    char *sp = point_text(start, p->dims), *tp = point_text(target, p->dims);
    if (!sp || !tp) {
        free(sp);
        free(tp);
        set_err(errmsg, "out of memory");
        return -1;
    }
    sqlite3_stmt *q = mst(m, M_TRIAL_INSERT);
    sqlite3_bind_int64(q, 1, session);
    sqlite3_bind_int(q, 2, idx);
    store_bind_text(q, 3, pub);
    store_bind_text(q, 4, task_idx < 0 ? "training" : "task");
    store_bind_text(q, 5, t->id);
    sqlite3_bind_int(q, 6, task_idx);
    sqlite3_bind_int(q, 7, condition);
    store_bind_text(q, 8, sp);
    store_bind_text(q, 9, tp);
    if (t->target.stimulus >= 0)
        sqlite3_bind_int(q, 10, t->target.stimulus);
    int rc = store_step_done(m->s, q, errmsg);
    free(sp);
    free(tp);
    return rc;
}

int match_store_taken_part(MatchStore *m, const char *worker_id, const char *assignment_id,
                           int *taken_part, char **errmsg)
{
    *taken_part = 0;
    if (!worker_id || !worker_id[0] || m->cfg->protocol.allow_repeat_workers)
        return 0;
    Store *s = m->s;
    int rc = -1, resumes = 0, seen = 0, step;
    pthread_mutex_lock(&s->mu);
    /* The same decisions as match_session_start, without starting anything. */
    if (assignment_id && assignment_id[0]) {
        sqlite3_stmt *q = mst(m, M_SESSION_OF_ASSIGNMENT);
        store_bind_text(q, 1, worker_id);
        store_bind_text(q, 2, assignment_id);
        step = sqlite3_step(q);
        resumes = step == SQLITE_ROW;
        sqlite3_reset(q);
        if (step != SQLITE_ROW && step != SQLITE_DONE) {
            store_db_err(s, "matching study status", errmsg);
            goto cleanup;
        }
    }
    if (!resumes) {
        sqlite3_stmt *q = mst(m, M_WORKER_EXISTS);
        store_bind_text(q, 1, worker_id);
        step = sqlite3_step(q);
        seen = step == SQLITE_ROW;
        sqlite3_reset(q);
        if (step != SQLITE_ROW && step != SQLITE_DONE) {
            store_db_err(s, "matching study status", errmsg);
            goto cleanup;
        }
    }
    *taken_part = seen;
    rc = 0;
cleanup:
    pthread_mutex_unlock(&s->mu);
    return rc;
}

ErrCode match_session_start(MatchStore *m, const SessionStart *in, int64_t now, json_t **reply,
                            char **errmsg)
{
    Store *s = m->s;
    const MatchConfig *mc = m->plan->mc;
    ErrCode code = ERR_INTERNAL;
    *reply = NULL;
    pthread_mutex_lock(&s->mu);
    if (store_tx_begin(s, errmsg) < 0)
        goto cleanup;
    sqlite3_stmt *q;
    if (in->assignment_id && in->assignment_id[0]) {
        q = mst(m, M_SESSION_OF_ASSIGNMENT);
        store_bind_text(q, 1, in->worker_id);
        store_bind_text(q, 2, in->assignment_id);
        if (sqlite3_step(q) == SQLITE_ROW)
            *reply = json_pack("{s:s, s:s, s:b}", "session", store_col_text(q, 0), "phase",
                               store_col_text(q, 1), "resumed", 1);
        sqlite3_reset(q);
        if (*reply) {
            code = store_tx_commit(s, errmsg) < 0 ? ERR_INTERNAL : ERR_NONE;
            goto cleanup;
        }
    }
    if (!m->cfg->protocol.allow_repeat_workers) {
        q = mst(m, M_WORKER_EXISTS);
        store_bind_text(q, 1, in->worker_id);
        int seen = sqlite3_step(q) == SQLITE_ROW;
        sqlite3_reset(q);
        if (seen) {
            code = ERR_REPEAT_WORKER;
            goto cleanup;
        }
    }
    char token[64], ccode[32];
    if (random_hex(token, 24) < 0) {
        set_err(errmsg, "cannot read /dev/urandom");
        goto cleanup;
    }
    if (m->cfg->protocol.completion_code[0]) {
        snprintf(ccode, sizeof ccode, "%s", m->cfg->protocol.completion_code);
    } else {
        if (random_hex(ccode, 5) < 0) {
            set_err(errmsg, "cannot read /dev/urandom");
            goto cleanup;
        }
        for (char *c = ccode; *c; c++)
            if (*c >= 'a' && *c <= 'f')
                *c = (char)(*c - 'a' + 'A');
    }
    int cells = mc->n_tasks * mc->n_conditions;
    q = mst(m, M_NEXT_PARTICIPANT);
    int participant = sqlite3_step(q) == SQLITE_ROW ? sqlite3_column_int(q, 0) : 0;
    sqlite3_reset(q);
    q = mst(m, M_SESSION_INSERT);
    store_bind_text(q, 1, token);
    store_bind_text(q, 2, in->worker_id);
    store_bind_text(q, 3, in->assignment_id);
    store_bind_text(q, 4, in->hit_id);
    store_bind_text(q, 5, in->turk_submit_to);
    store_bind_text(q, 6, in->user_agent);
    sqlite3_bind_int(q, 7, cells + 1);
    store_bind_text(q, 8, ccode);
    sqlite3_bind_int64(q, 9, (sqlite3_int64)(xrng_next(&s->rng) >> 2));
    sqlite3_bind_int64(q, 10, now);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    int64_t session = sqlite3_last_insert_rowid(s->db);
    q = mst(m, M_MSESSION_INSERT);
    sqlite3_bind_int64(q, 1, session);
    sqlite3_bind_int(q, 2, participant);
    sqlite3_bind_int(q, 3, m->plan->dims);
    if (store_step_done(s, q, errmsg) < 0)
        goto cleanup;
    /* The training trial uses the full interface: the participant learns both tools. */
    if (insert_trial(m, session, 0, -1, MATCH_GRID_SLIDERS, errmsg) < 0)
        goto cleanup;
    int order[MATCH_MAX_TASKS * 2];
    match_latin_order(cells, participant, order);
    for (int i = 0; i < cells; i++) {
        int task = order[i] / mc->n_conditions, cond = order[i] % mc->n_conditions;
        if (insert_trial(m, session, i + 1, task, (int)mc->conditions[cond], errmsg) < 0)
            goto cleanup;
    }
    if (store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    *reply = json_pack("{s:s, s:s}", "session", token, "phase", "intro");
    code = *reply ? ERR_NONE : ERR_INTERNAL;
    if (!*reply)
        set_err(errmsg, "out of memory");
cleanup:
    if (code != ERR_NONE)
        store_tx_rollback(s);
    pthread_mutex_unlock(&s->mu);
    return code;
}

/* ---- loading ---- */

typedef struct {
    int64_t id;
    char *state, *outcome, *ccode, *assignment, *submit;
    int64_t created_at, intro_done_at;
    MatchPhase phase;
    int participant, dims, n_trials;
} MSession;

typedef struct {
    int64_t id;
    int idx, task_idx, condition, n_ops, rating;
    char public_id[24], kind[12], task[72];
    char *start, *target, *final;
    int64_t started_at, finished_at;
} MTrial;

static void msession_clear(MSession *x)
{
    free(x->state);
    free(x->outcome);
    free(x->ccode);
    free(x->assignment);
    free(x->submit);
    memset(x, 0, sizeof *x);
}

static void mtrials_free(MTrial *t, int n)
{
    for (int i = 0; t && i < n; i++) {
        free(t[i].start);
        free(t[i].target);
        free(t[i].final);
    }
    free(t);
}

static int64_t col_i64_or(sqlite3_stmt *q, int i, int64_t d)
{
    return sqlite3_column_type(q, i) == SQLITE_NULL ? d : sqlite3_column_int64(q, i);
}

/* 0 found, 1 unknown token, -1 error. */
static int load(MatchStore *m, const char *token, MSession *x, MTrial **trials, int *n,
                char **errmsg)
{
    memset(x, 0, sizeof *x);
    *trials = NULL;
    *n = 0;
    sqlite3_stmt *q = mst(m, M_LOAD);
    store_bind_text(q, 1, token);
    int rc = sqlite3_step(q);
    if (rc != SQLITE_ROW) {
        sqlite3_reset(q);
        if (rc == SQLITE_DONE)
            return 1;
        return store_db_err(m->s, "loading a matching session", errmsg);
    }
    x->id = sqlite3_column_int64(q, 0);
    x->state = xstrdup(store_col_text(q, 1));
    x->outcome = xstrdup(store_col_text(q, 2));
    x->ccode = xstrdup(store_col_text(q, 3));
    x->assignment = xstrdup(store_col_text(q, 4));
    x->submit = xstrdup(store_col_text(q, 5));
    x->created_at = sqlite3_column_int64(q, 6);
    int ph = match_phase_from_name(store_col_text(q, 7));
    x->phase = ph < 0 ? MPHASE_DONE : (MatchPhase)ph;
    x->participant = sqlite3_column_int(q, 8);
    x->dims = sqlite3_column_int(q, 9);
    x->intro_done_at = col_i64_or(q, 10, -1);
    x->n_trials = sqlite3_column_int(q, 11);
    sqlite3_reset(q);
    MTrial *t = calloc((size_t)x->n_trials + 1, sizeof *t);
    if (!t) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    q = mst(m, M_TRIALS);
    sqlite3_bind_int64(q, 1, x->id);
    int k = 0;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW && k < x->n_trials) {
        MTrial *r = &t[k++];
        r->id = sqlite3_column_int64(q, 0);
        r->idx = sqlite3_column_int(q, 1);
        snprintf(r->public_id, sizeof r->public_id, "%s", store_col_text(q, 2));
        snprintf(r->kind, sizeof r->kind, "%s", store_col_text(q, 3));
        snprintf(r->task, sizeof r->task, "%s", store_col_text(q, 4));
        r->task_idx = sqlite3_column_int(q, 5);
        r->condition = sqlite3_column_int(q, 6);
        r->start = xstrdup(store_col_text(q, 7));
        r->target = xstrdup(store_col_text(q, 8));
        r->started_at = col_i64_or(q, 9, -1);
        r->finished_at = col_i64_or(q, 10, -1);
        r->final = xstrdup(store_col_text(q, 11));
        r->n_ops = sqlite3_column_int(q, 12);
        r->rating = (int)col_i64_or(q, 13, 0);
    }
    sqlite3_reset(q);
    if (rc != SQLITE_DONE && rc != SQLITE_ROW) {
        mtrials_free(t, k);
        return store_db_err(m->s, "loading matching trials", errmsg);
    }
    *trials = t;
    *n = k;
    return 0;
}

static int current_trial(const MTrial *t, int n)
{
    for (int i = 0; i < n; i++)
        if (t[i].finished_at < 0)
            return i;
    return -1;
}

/* The session's state as JSON (see server/README.md); serves the current trial. */
static json_t *state_json(MatchStore *m, MSession *x, MTrial *t, int n, int64_t now,
                          char **errmsg)
{
    const MatchConfig *mc = m->plan->mc;
    /* The sweep ends idle sessions in `sessions` only: that state wins. */
    MatchPhase phase = !strcmp(x->state ? x->state : "", "done") ? MPHASE_DONE : x->phase;
    json_t *j = json_pack("{s:s, s:i, s:i, s:i}", "phase", match_phase_name(phase), "participant",
                          x->participant, "dims", x->dims, "total_trials", n);
    if (!j)
        goto oom;
    if (phase == MPHASE_INTRO) {
        int64_t left = x->created_at + mc->intro_min_ms - now;
        json_object_set_new(j, "intro_min_ms", json_integer(mc->intro_min_ms));
        json_object_set_new(j, "intro_remaining_ms", json_integer(left > 0 ? left : 0));
    }
    if (phase == MPHASE_TRAINING || phase == MPHASE_TASKS) {
        int c = current_trial(t, n);
        if (c < 0) {
            set_err(errmsg, "session %lld in phase %s has no unfinished trial", (long long)x->id,
                    match_phase_name(phase));
            json_decref(j);
            return NULL;
        }
        MTrial *r = &t[c];
        if (r->started_at < 0) {
            sqlite3_stmt *q = mst(m, M_TRIAL_START);
            sqlite3_bind_int64(q, 1, r->id);
            sqlite3_bind_int64(q, 2, now);
            if (store_step_done(m->s, q, errmsg) < 0) {
                json_decref(j);
                return NULL;
            }
            r->started_at = now;
        }
        const MatchTask *task = r->task_idx < 0 ? &mc->training : &mc->tasks[r->task_idx];
        char *cur = NULL;
        if (r->n_ops > 0) {
            sqlite3_stmt *q = mst(m, M_LAST_OP);
            sqlite3_bind_int64(q, 1, r->id);
            if (sqlite3_step(q) == SQLITE_ROW)
                cur = xstrdup(store_col_text(q, 0));
            sqlite3_reset(q);
        }
        json_t *tr = json_pack(
            "{s:s, s:i, s:i, s:s, s:s, s:s, s:i, s:s, s:o, s:o, s:o, s:i, s:I}", "id", r->public_id,
            "index", r->idx, "tasks_total", n - 1, "kind", r->kind, "task", r->task, "prompt",
            task->prompt, "condition", r->condition, "condition_name",
            match_condition_name((MatchCondition)r->condition), "start", point_json(r->start),
            "target", point_json(r->target), "current", point_json(cur ? cur : r->start),
            "next_seq", r->n_ops, "started_at", (json_int_t)r->started_at);
        free(cur);
        if (!tr || json_object_set_new(j, "trial", tr) < 0)
            goto oom;
    }
    if (phase == MPHASE_REVIEW) {
        json_t *items = json_array();
        if (!items || json_object_set_new(j, "review", items) < 0)
            goto oom;
        for (int i = 0; i < n; i++) {
            if (strcmp(t[i].kind, "task"))
                continue;
            json_t *it = json_pack("{s:s, s:i, s:s, s:i, s:o, s:o}", "id", t[i].public_id, "index",
                                   t[i].idx, "task", t[i].task, "condition", t[i].condition,
                                   "final", point_json(t[i].final), "target",
                                   point_json(t[i].target));
            if (!it)
                goto oom;
            json_object_set_new(it, "rating", t[i].rating ? json_integer(t[i].rating) : json_null());
            json_array_append_new(items, it);
        }
    }
    if (phase == MPHASE_DONE) {
        json_object_set_new(j, "outcome", json_string(x->outcome ? x->outcome : "abandoned"));
        if (x->outcome && !strcmp(x->outcome, "accepted")) {
            json_object_set_new(j, "completion_code", json_string(x->ccode));
            json_object_set_new(j, "assignment_id",
                                x->assignment ? json_string(x->assignment) : json_null());
            json_object_set_new(j, "turk_submit_to",
                                x->submit ? json_string(x->submit) : json_null());
        }
    }
    return j;
oom:
    json_decref(j);
    set_err(errmsg, "out of memory");
    return NULL;
}

/* One call of a matching session: the store's lock, one transaction, and the
 * session of token with its trials (*x, *t, *n, always set: empty on failure).
 * Returns ERR_NONE, ERR_UNKNOWN_SESSION or ERR_INTERNAL; either way the lock is
 * held until call_close. */
static ErrCode call_open(MatchStore *m, const char *token, MSession *x, MTrial **t, int *n,
                         char **errmsg)
{
    memset(x, 0, sizeof *x);
    *t = NULL;
    *n = 0;
    pthread_mutex_lock(&m->s->mu);
    if (store_tx_begin(m->s, errmsg) < 0)
        return ERR_INTERNAL;
    int found = load(m, token, x, t, n, errmsg);
    return found == 0 ? ERR_NONE : found > 0 ? ERR_UNKNOWN_SESSION : ERR_INTERNAL;
}

/* Ends a call_open: on an error rolls back (if the transaction is still open)
 * and drops *reply; then unlocks and frees the session and trials. Returns code. */
static ErrCode call_close(MatchStore *m, MSession *x, MTrial *t, int n, ErrCode code,
                          json_t **reply)
{
    if (code != ERR_NONE) {
        store_tx_rollback(m->s);
        json_decref(*reply);
        *reply = NULL;
    }
    pthread_mutex_unlock(&m->s->mu);
    msession_clear(x);
    mtrials_free(t, n);
    return code;
}

static ErrCode with_session(MatchStore *m, const char *token, int64_t now, int intro,
                            json_t **reply, char **errmsg)
{
    Store *s = m->s;
    MSession x;
    MTrial *t = NULL;
    int n = 0;
    ErrCode code = ERR_INTERNAL;
    *reply = NULL;
    if ((code = call_open(m, token, &x, &t, &n, errmsg)) != ERR_NONE)
        goto cleanup;
    code = ERR_INTERNAL;
    if (intro) {
        if (!strcmp(x.state, "done")) {
            code = ERR_SESSION_DONE;
            goto cleanup;
        }
        if (x.phase == MPHASE_INTRO) {
            int64_t left = x.created_at + m->plan->mc->intro_min_ms - now;
            if (left > 0) {
                set_err(errmsg, "the introduction lasts at least %d ms (%lld ms left)",
                        m->plan->mc->intro_min_ms, (long long)left);
                code = ERR_TOO_EARLY;
                goto cleanup;
            }
            sqlite3_stmt *q = mst(m, M_PHASE);
            sqlite3_bind_int64(q, 1, x.id);
            store_bind_text(q, 2, "training");
            sqlite3_bind_int64(q, 3, now);
            if (store_step_done(s, q, errmsg) < 0)
                goto cleanup;
            x.phase = MPHASE_TRAINING;
        }
    }
    *reply = state_json(m, &x, t, n, now, errmsg);
    if (!*reply || store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    code = ERR_NONE;
cleanup:
    return call_close(m, &x, t, n, code, reply);
}

ErrCode match_session_state(MatchStore *m, const char *token, int64_t now, json_t **reply,
                            char **errmsg)
{
    return with_session(m, token, now, 0, reply, errmsg);
}

ErrCode match_session_intro(MatchStore *m, const char *token, int64_t now, json_t **reply,
                            char **errmsg)
{
    return with_session(m, token, now, 1, reply, errmsg);
}

/* ---- operations ---- */

static int same_num(double a, double b)
{
    return (isnan(a) && isnan(b)) || a == b || fabs(a - b) <= 1e-9 * fmax(1, fmax(fabs(a), fabs(b)));
}

static int same_point(const double *a, const double *b, int n)
{
    for (int i = 0; i < n; i++)
        if (!same_num(a[i], b[i]))
            return 0;
    return 1;
}

/* Finds the trial by public id; index into t or -1. */
static int find_trial(const MTrial *t, int n, const char *pub)
{
    for (int i = 0; i < n; i++)
        if (!strcmp(t[i].public_id, pub))
            return i;
    return -1;
}

/* Whether the stored op (trial, seq) equals o: 1 same, 0 different, -1 error. */
static int stored_op_same(MatchStore *m, int64_t trial, const MatchOpIn *o, int dims,
                          char **errmsg)
{
    sqlite3_stmt *q = mst(m, M_OP_GET);
    sqlite3_bind_int64(q, 1, trial);
    sqlite3_bind_int(q, 2, o->seq);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_reset(q);
        return store_db_err(m->s, "reading an operation", errmsg);
    }
    double x[MATCH_MAX_DIMS];
    int same = match_op_from_name(store_col_text(q, 0)) == o->type &&
               point_parse(store_col_text(q, 1), x, dims) == 0 && o->n_point == dims &&
               same_point(x, o->point, dims) &&
               (int)col_i64_or(q, 2, -1) == o->axis && (int)col_i64_or(q, 3, -1) == o->col &&
               same_num(sqlite3_column_type(q, 4) == SQLITE_NULL ? NAN : sqlite3_column_double(q, 4),
                        o->step) &&
               same_num(sqlite3_column_double(q, 5), o->client_ms);
    sqlite3_reset(q);
    return same;
}

ErrCode match_session_ops(MatchStore *m, const char *token, const char *trial_id,
                          const MatchOpIn *ops, int n_ops, int64_t now, json_t **reply,
                          char **errmsg)
{
    Store *s = m->s;
    MSession x;
    MTrial *t = NULL;
    int n = 0;
    ErrCode code = ERR_INTERNAL;
    *reply = NULL;
    if ((code = call_open(m, token, &x, &t, &n, errmsg)) != ERR_NONE)
        goto cleanup;
    code = ERR_INTERNAL;
    int i = find_trial(t, n, trial_id);
    if (i < 0) {
        code = ERR_UNKNOWN_TRIAL;
        goto cleanup;
    }
    MTrial *r = &t[i];
    int next = r->n_ops;
    for (int k = 0; k < n_ops; k++) {
        const MatchOpIn *o = &ops[k];
        if (o->n_point != x.dims) {
            set_err(errmsg, "ops[%d].point must have %d coordinates", k, x.dims);
            code = ERR_BAD_REQUEST;
            goto cleanup;
        }
        if (o->seq < next) { /* a retry: must be what was stored */
            int same = stored_op_same(m, r->id, o, x.dims, errmsg);
            if (same < 0)
                goto cleanup;
            if (!same) {
                set_err(errmsg, "ops[%d]: operation %d of this trial was recorded differently", k,
                        o->seq);
                code = ERR_ALREADY_ANSWERED;
                goto cleanup;
            }
            continue;
        }
        if (o->seq > next) {
            set_err(errmsg, "ops[%d]: seq %d leaves a gap (the next operation is %d)", k, o->seq,
                    next);
            code = ERR_BAD_REQUEST;
            goto cleanup;
        }
        /* A new operation: only on the current, unfinished trial of a live session. */
        if (!strcmp(x.state, "done") || x.phase == MPHASE_REVIEW || x.phase == MPHASE_DONE) {
            code = ERR_SESSION_DONE;
            goto cleanup;
        }
        if (x.phase == MPHASE_INTRO || i != current_trial(t, n) || r->started_at < 0) {
            set_err(errmsg, "trial %s is not the current trial", trial_id);
            code = ERR_NOT_CURRENT;
            goto cleanup;
        }
        char *pt = point_text(o->point, x.dims);
        if (!pt) {
            set_err(errmsg, "out of memory");
            goto cleanup;
        }
        sqlite3_stmt *q = mst(m, M_OP_INSERT);
        sqlite3_bind_int64(q, 1, r->id);
        sqlite3_bind_int(q, 2, o->seq);
        store_bind_text(q, 3, match_op_name((MatchOpType)o->type));
        store_bind_text(q, 4, pt);
        if (o->axis >= 0)
            sqlite3_bind_int(q, 5, o->axis);
        if (o->col >= 0)
            sqlite3_bind_int(q, 6, o->col);
        if (!isnan(o->step))
            sqlite3_bind_double(q, 7, o->step);
        sqlite3_bind_double(q, 8, o->client_ms);
        sqlite3_bind_int64(q, 9, now);
        int rc = store_step_done(s, q, errmsg);
        free(pt);
        if (rc < 0)
            goto cleanup;
        next++;
    }
    if (next != r->n_ops) {
        sqlite3_stmt *q = mst(m, M_TRIAL_NOPS);
        sqlite3_bind_int64(q, 1, r->id);
        sqlite3_bind_int(q, 2, next);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
        q = mst(m, M_TOUCH);
        sqlite3_bind_int64(q, 1, x.id);
        sqlite3_bind_int64(q, 2, now);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
    }
    if (store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    *reply = json_pack("{s:s, s:i}", "trial_id", trial_id, "next_seq", next);
    code = *reply ? ERR_NONE : ERR_INTERNAL;
cleanup:
    return call_close(m, &x, t, n, code, reply);
}

/* ---- finishing a trial, rating ---- */

static int set_session(MatchStore *m, MSession *x, MatchPhase phase, int current_idx, int64_t now,
                       char **errmsg)
{
    sqlite3_stmt *q = mst(m, M_PHASE);
    sqlite3_bind_int64(q, 1, x->id);
    store_bind_text(q, 2, match_phase_name(phase));
    sqlite3_bind_int64(q, 3, now);
    if (store_step_done(m->s, q, errmsg) < 0)
        return -1;
    q = mst(m, M_SESSION_STATE);
    sqlite3_bind_int64(q, 1, x->id);
    store_bind_text(q, 2, phase == MPHASE_DONE ? "done" : phase >= MPHASE_TASKS ? "experiment" : "training");
    if (phase == MPHASE_DONE)
        store_bind_text(q, 3, "accepted");
    sqlite3_bind_int(q, 4, current_idx);
    sqlite3_bind_int64(q, 5, now);
    if (phase == MPHASE_DONE)
        sqlite3_bind_int64(q, 6, now);
    if (store_step_done(m->s, q, errmsg) < 0)
        return -1;
    x->phase = phase;
    if (phase == MPHASE_DONE) {
        free(x->state);
        free(x->outcome);
        x->state = xstrdup("done");
        x->outcome = xstrdup("accepted");
    }
    return 0;
}

ErrCode match_session_finish(MatchStore *m, const char *token, const char *trial_id,
                             const double *point, int n_point, double client_ms, int64_t now,
                             json_t **reply, char **errmsg)
{
    Store *s = m->s;
    MSession x;
    MTrial *t = NULL;
    int n = 0;
    ErrCode code = ERR_INTERNAL;
    char *final = NULL;
    *reply = NULL;
    if ((code = call_open(m, token, &x, &t, &n, errmsg)) != ERR_NONE)
        goto cleanup;
    code = ERR_INTERNAL;
    int i = find_trial(t, n, trial_id);
    if (i < 0) {
        code = ERR_UNKNOWN_TRIAL;
        goto cleanup;
    }
    MTrial *r = &t[i];
    if (r->finished_at < 0) { /* else a repeat: the state */
        if (!strcmp(x.state, "done")) {
            code = ERR_SESSION_DONE;
            goto cleanup;
        }
        if (i != current_trial(t, n) || r->started_at < 0 || x.phase == MPHASE_INTRO) {
            set_err(errmsg, "trial %s is not the current trial", trial_id);
            code = ERR_NOT_CURRENT;
            goto cleanup;
        }
        if (r->n_ops > 0) {
            sqlite3_stmt *q = mst(m, M_LAST_OP);
            sqlite3_bind_int64(q, 1, r->id);
            if (sqlite3_step(q) == SQLITE_ROW)
                final = xstrdup(store_col_text(q, 0));
            sqlite3_reset(q);
        } else {
            final = xstrdup(r->start);
        }
        double fx[MATCH_MAX_DIMS];
        if (!final || point_parse(final, fx, x.dims) < 0) {
            set_err(errmsg, "trial %lld: unreadable final point", (long long)r->id);
            goto cleanup;
        }
        if (point && (n_point != x.dims || !same_point(point, fx, x.dims))) {
            set_err(errmsg, "point differs from the current point of the %d acknowledged "
                            "operations: send the missing operations first", r->n_ops);
            code = ERR_BAD_REQUEST;
            goto cleanup;
        }
        sqlite3_stmt *q = mst(m, M_TRIAL_FINISH);
        sqlite3_bind_int64(q, 1, r->id);
        sqlite3_bind_int64(q, 2, now);
        store_bind_text(q, 3, final);
        if (isfinite(client_ms))
            sqlite3_bind_double(q, 4, client_ms);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
        r->finished_at = now;
        free(r->final);
        r->final = final;
        final = NULL;
        int next = current_trial(t, n);
        MatchPhase ph = next < 0 ? MPHASE_REVIEW : MPHASE_TASKS;
        if (set_session(m, &x, ph, next < 0 ? n : next, now, errmsg) < 0)
            goto cleanup;
    }
    *reply = state_json(m, &x, t, n, now, errmsg);
    if (!*reply || store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    code = ERR_NONE;
cleanup:
    free(final);
    return call_close(m, &x, t, n, code, reply);
}

ErrCode match_session_rate(MatchStore *m, const char *token, const char *trial_id, int rating,
                           int64_t now, json_t **reply, char **errmsg)
{
    Store *s = m->s;
    MSession x;
    MTrial *t = NULL;
    int n = 0;
    ErrCode code = ERR_INTERNAL;
    *reply = NULL;
    if ((code = call_open(m, token, &x, &t, &n, errmsg)) != ERR_NONE)
        goto cleanup;
    code = ERR_INTERNAL;
    int i = find_trial(t, n, trial_id);
    if (i < 0 || strcmp(t[i].kind, "task")) {
        code = ERR_UNKNOWN_TRIAL;
        if (i >= 0)
            set_err(errmsg, "the training trial is not rated");
        goto cleanup;
    }
    if (t[i].rating) {
        if (t[i].rating != rating) {
            set_err(errmsg, "this trial was already rated %d", t[i].rating);
            code = ERR_ALREADY_ANSWERED;
            goto cleanup;
        }
    } else {
        if (!strcmp(x.state, "done")) {
            code = ERR_SESSION_DONE;
            goto cleanup;
        }
        if (x.phase != MPHASE_REVIEW) {
            set_err(errmsg, "ratings come in the review, after the last trial (phase is %s)",
                    match_phase_name(x.phase));
            code = ERR_NOT_CURRENT;
            goto cleanup;
        }
        sqlite3_stmt *q = mst(m, M_RATE);
        sqlite3_bind_int64(q, 1, t[i].id);
        sqlite3_bind_int(q, 2, rating);
        sqlite3_bind_int64(q, 3, now);
        if (store_step_done(s, q, errmsg) < 0)
            goto cleanup;
        t[i].rating = rating;
        int all = 1;
        for (int k = 0; k < n; k++)
            if (!strcmp(t[k].kind, "task") && !t[k].rating)
                all = 0;
        if (set_session(m, &x, all ? MPHASE_DONE : MPHASE_REVIEW, n, now, errmsg) < 0)
            goto cleanup;
    }
    *reply = state_json(m, &x, t, n, now, errmsg);
    if (!*reply || store_tx_commit(s, errmsg) < 0)
        goto cleanup;
    code = ERR_NONE;
cleanup:
    return call_close(m, &x, t, n, code, reply);
}

/* ---- dump ---- */

static json_t *opt_int(sqlite3_stmt *q, int i)
{
    return sqlite3_column_type(q, i) == SQLITE_NULL ? json_null()
                                                    : json_integer(sqlite3_column_int64(q, i));
}

static json_t *opt_real(sqlite3_stmt *q, int i)
{
    return sqlite3_column_type(q, i) == SQLITE_NULL ? json_null()
                                                    : json_real(sqlite3_column_double(q, i));
}

int match_store_dump(MatchStore *m, json_t **out, char **errmsg)
{
    Store *s = m->s;
    const MatchConfig *mc = m->plan->mc;
    int rc = -1;
    *out = NULL;
    json_t *root = json_pack("{s:i, s:[], s:[], s:[]}", "dims", m->plan->dims, "conditions",
                             "tasks", "trials");
    if (!root) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    for (int c = 0; c < mc->n_conditions; c++)
        json_array_append_new(json_object_get(root, "conditions"),
                              json_pack("{s:i, s:s}", "condition", (int)mc->conditions[c], "name",
                                        match_condition_name(mc->conditions[c])));
    for (int k = 0; k < mc->n_tasks; k++)
        json_array_append_new(json_object_get(root, "tasks"),
                              json_pack("{s:i, s:s, s:s}", "task_idx", k, "id", mc->tasks[k].id,
                                        "prompt", mc->tasks[k].prompt));
    json_t *trials = json_object_get(root, "trials");
    pthread_mutex_lock(&s->mu);
    /* One read transaction: trials and their operations from one snapshot. */
    if (sqlite3_exec(s->db, "BEGIN", NULL, NULL, NULL) != SQLITE_OK) {
        store_db_err(s, "begin", errmsg);
        goto cleanup;
    }
    sqlite3_stmt *q = mst(m, M_DUMP_TRIALS);
    int step;
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        int64_t started = col_i64_or(q, 14, -1), finished = col_i64_or(q, 15, -1);
        json_t *tr = json_pack(
            "{s:I, s:s, s:i, s:s, s:i, s:s, s:s, s:s, s:i, s:i, s:o, s:o, s:o, s:o, s:o, s:o, s:o,"
            " s:o, s:i, s:o}",
            "session", (json_int_t)sqlite3_column_int64(q, 1), "worker_id", store_col_text(q, 2),
            "participant", sqlite3_column_int(q, 3), "outcome", store_col_text(q, 4), "idx",
            sqlite3_column_int(q, 5), "id", store_col_text(q, 6), "kind", store_col_text(q, 7), "task",
            store_col_text(q, 8), "task_idx", sqlite3_column_int(q, 9), "condition",
            sqlite3_column_int(q, 10), "start", point_json(store_col_text(q, 11)), "target",
            point_json(store_col_text(q, 12)), "final", point_json(store_col_text(q, 13)), "started_at",
            opt_int(q, 14), "finished_at", opt_int(q, 15), "time_ms",
            started >= 0 && finished >= 0 ? json_integer(finished - started) : json_null(),
            "client_ms", opt_real(q, 16), "rating", opt_int(q, 17), "n_ops",
            sqlite3_column_int(q, 18), "target_stimulus", opt_int(q, 19));
        if (!tr) {
            set_err(errmsg, "out of memory");
            sqlite3_reset(q);
            goto cleanup;
        }
        json_array_append_new(trials, tr);
        json_object_set_new(tr, "_rowid", json_integer(sqlite3_column_int64(q, 0)));
    }
    sqlite3_reset(q);
    if (step != SQLITE_DONE) {
        store_db_err(s, "dumping matching trials", errmsg);
        goto cleanup;
    }
    size_t ti;
    json_t *tr;
    json_array_foreach(trials, ti, tr) {
        json_t *ops = json_array();
        json_object_set_new(tr, "ops", ops);
        q = mst(m, M_DUMP_OPS);
        sqlite3_bind_int64(q, 1, json_integer_value(json_object_get(tr, "_rowid")));
        while ((step = sqlite3_step(q)) == SQLITE_ROW) {
            json_t *op = json_pack("{s:i, s:s, s:o, s:o, s:o, s:o, s:f, s:I}", "seq",
                                   sqlite3_column_int(q, 0), "type", store_col_text(q, 1), "point",
                                   point_json(store_col_text(q, 2)), "axis", opt_int(q, 3), "col",
                                   opt_int(q, 4), "step", opt_real(q, 5), "client_ms",
                                   sqlite3_column_double(q, 6), "server_ms",
                                   (json_int_t)sqlite3_column_int64(q, 7));
            if (!op) {
                set_err(errmsg, "out of memory");
                sqlite3_reset(q);
                goto cleanup;
            }
            json_array_append_new(ops, op);
        }
        sqlite3_reset(q);
        if (step != SQLITE_DONE) {
            store_db_err(s, "dumping matching operations", errmsg);
            goto cleanup;
        }
        json_object_del(tr, "_rowid");
    }
    rc = 0;
cleanup:
    if (!sqlite3_get_autocommit(s->db))
        sqlite3_exec(s->db, "COMMIT", NULL, NULL, NULL);
    pthread_mutex_unlock(&s->mu);
    if (rc < 0)
        json_decref(root);
    else
        *out = root;
    return rc;
}
