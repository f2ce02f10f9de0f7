/* store_stmt.c: the store's prepared statements (one table, index = StmtId)
 * and the helpers every store file uses to run them. */
#include "store_internal.h"

#include <stdlib.h>
#include <string.h>

/* Every statement of the store, prepared once in store_open (index = StmtId). */
static const struct {
    StmtId id;
    const char *sql;
} sql_table[] = {
    {ST_BEGIN, "BEGIN IMMEDIATE"},
    {ST_COMMIT, "COMMIT"},
    {ST_ROLLBACK, "ROLLBACK"},
    {ST_EXP_GET, "SELECT state, seed, name FROM experiment WHERE id = 1"},
    {ST_EXP_INSERT,
     "INSERT INTO experiment (id, name, state, seed, created_at) VALUES (1, ?1, 'running', ?2, ?3)"},
    {ST_EXP_CONVERGE,
     "UPDATE experiment SET state = 'converged', finished_at = ?1 WHERE id = 1 AND state = 'running'"},
    {ST_STIM_INSERT, "INSERT OR REPLACE INTO stimuli (idx, id, image) VALUES (?1, ?2, ?3)"},
    {ST_STIM_LIST, "SELECT idx, id, image FROM stimuli ORDER BY idx"},
    {ST_WORKER_EXISTS, "SELECT 1 FROM sessions WHERE worker_id = ?1 LIMIT 1"},
    {ST_SESSION_OF_ASSIGNMENT,
     "SELECT token, state FROM sessions WHERE worker_id = ?1 AND assignment_id = ?2"
     " ORDER BY id DESC LIMIT 1"},
    {ST_SESSION_INSERT,
     "INSERT INTO sessions (token, worker_id, assignment_id, hit_id, turk_submit_to, user_agent,"
     " state, n_trials, n_training, completion_code, salt, created_at, last_active_at, platform)"
     " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?12, ?13)"},
    {ST_TRIAL_INSERT,
     "INSERT INTO trials (session, idx, public_id, kind, training_item, s0, s1, s2, correct_a,"
     " correct_b) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"},
    {ST_SESSION_GET,
     "SELECT id, state, outcome, current_idx, n_trials, n_training, training_errors,"
     " completion_code, assignment_id, turk_submit_to, salt, validation_consistency, hit_id,"
     " worker_id, platform FROM sessions WHERE token = ?1"},
    {ST_TRIAL_AT,
     "SELECT id, idx, public_id, kind, training_item, triplet, s0, s1, s2, correct_a, correct_b,"
     " served_at, answered_at, pos_a, pos_b, reply, repeat_of FROM trials"
     " WHERE session = ?1 AND idx = ?2"},
    {ST_TRIAL_BY_PUBLIC,
     "SELECT id, idx, public_id, kind, training_item, triplet, s0, s1, s2, correct_a, correct_b,"
     " served_at, answered_at, pos_a, pos_b, reply, repeat_of FROM trials"
     " WHERE session = ?1 AND public_id = ?2"},
    {ST_TRIAL_SHOWN, "SELECT s0, s1, s2, pos_a, pos_b FROM trials WHERE id = ?1"},
    {ST_WIRE_TRIAL, /* a served trial's images and truth, read-only */
     "SELECT s.salt, t.id, t.kind, t.s0, t.s1, t.s2, t.served_at, t.answered_at,"
     " o.id, o.s0, o.s1, o.s2, o.public_id"
     " FROM sessions s LEFT JOIN trials t ON t.session = s.id AND t.public_id = ?2"
     " LEFT JOIN trials o ON o.id = t.repeat_of WHERE s.token = ?1"},
    /* Fewest accepted-or-pending responses first, never a triplet this session
     * has seen; ties broken by a per-session permutation (key XOR salt). */
    /* The batch is sorted first (a co-routine, never flattened: LIMIT -1) and
     * the "not seen" probe runs only until the first fit, not on every row. */
    {ST_PICK_TRIPLET,
     "SELECT c.id, c.a, c.b, c.c, c.served FROM (SELECT bt.id, bt.a, bt.b, bt.c,"
     " bt.n_accepted + bt.n_pending AS served FROM batch_triplets bt"
     " WHERE bt.batch = ?1 ORDER BY bt.n_accepted + bt.n_pending,"
     " (bt.shuffle_key | ?3) - (bt.shuffle_key & ?3) LIMIT -1) c"
     " WHERE NOT EXISTS (SELECT 1 FROM trials t WHERE t.session = ?2 AND t.ta = c.a"
     " AND t.tb = c.b AND t.tc = c.c) LIMIT 1"},
    /* Validation trials of the session, its test trials from random batches
     * so far, and its test trials from batch ?2 so far. */
    {ST_ANCHOR_NEED,
     "SELECT (SELECT count(*) FROM trials WHERE session = ?1 AND kind = 'validation'),"
     " (SELECT count(*) FROM trials t JOIN batch_triplets bt ON bt.id = t.triplet"
     " JOIN batches b ON b.idx = bt.batch WHERE t.session = ?1 AND t.kind = 'test'"
     " AND b.selector = 'random'),"
     " (SELECT count(*) FROM trials t JOIN batch_triplets bt ON bt.id = t.triplet"
     " WHERE t.session = ?1 AND t.kind = 'test' AND bt.batch = ?2)"},
    /* Whether batch ?1 still has a triplet nobody has been served. */
    {ST_BATCH_YOUNG,
     "SELECT EXISTS (SELECT 1 FROM batch_triplets WHERE batch = ?1 AND n_accepted + n_pending = 0)"},
    /* The newest fit for n stimuli (fit_latest_id_locked, store_embedding.c). */
    {ST_FIT_LATEST_ID,
     "SELECT id FROM embeddings WHERE n = ?1 ORDER BY batch DESC, kind = 'final' DESC LIMIT 1"},
    {ST_RANDOM_TRIPLETS,
     "SELECT bt.id, bt.a, bt.b, bt.c FROM batch_triplets bt JOIN batches b ON b.idx = bt.batch"
     " WHERE b.selector = 'random' ORDER BY bt.id"},
    /* Whether the session has seen a triplet (index trials_seen). */
    {ST_SEEN, "SELECT 1 FROM trials WHERE session = ?1 AND ta = ?2 AND tb = ?3 AND tc = ?4"},
    /* When the current batch has nothing this session has not seen: the
     * least-answered unseen triplet of any batch (a full scan, rare). */
    {ST_PICK_TRIPLET_ANY,
     "SELECT bt.id, bt.a, bt.b, bt.c, bt.n_accepted + bt.n_pending FROM batch_triplets bt WHERE"
     " NOT EXISTS (SELECT 1 FROM trials t WHERE t.session = ?1 AND t.ta = bt.a"
     " AND t.tb = bt.b AND t.tc = bt.c)"
     " ORDER BY bt.n_accepted + bt.n_pending,"
     " (bt.shuffle_key | ?2) - (bt.shuffle_key & ?2) LIMIT 1"},
    /* A hole: a triplet of a batch before ?1 that a rejected or abandoned
     * session left short of ?3 answers, oldest batch first. */
    {ST_PICK_HOLE,
     "SELECT bt.id, bt.a, bt.b, bt.c, bt.n_accepted + bt.n_pending FROM batch_triplets bt"
     " WHERE bt.batch < ?1 AND bt.n_accepted + bt.n_pending < ?3"
     " AND NOT EXISTS (SELECT 1 FROM trials t WHERE t.session = ?2 AND t.ta = bt.a"
     " AND t.tb = bt.b AND t.tc = bt.c)"
     " ORDER BY bt.batch, bt.n_accepted + bt.n_pending LIMIT 1"},
    {ST_HOLES_ANY,
     "SELECT EXISTS (SELECT 1 FROM batch_triplets WHERE batch < ?1 AND n_accepted + n_pending < ?2)"},
    {ST_TRIAL_SERVE_TEST,
     "UPDATE trials SET triplet = ?1, ta = ?2, tb = ?3, tc = ?4, s0 = ?5, s1 = ?6, s2 = ?7,"
     " served_at = ?8, expect = ?10 WHERE id = ?9"},
    {ST_PENDING_INC, "UPDATE batch_triplets SET n_pending = n_pending + 1 WHERE id = ?1"},
    {ST_TRIAL_SERVE, "UPDATE trials SET served_at = ?1 WHERE id = ?2"},
    /* Column 9: whether the trial's triplet is from a random batch (an anchor). */
    {ST_VAL_CANDIDATES,
     "SELECT t.id, t.idx, t.triplet, t.ta, t.tb, t.tc, t.s0, t.s1, t.s2,"
     " EXISTS (SELECT 1 FROM batch_triplets bt JOIN batches b ON b.idx = bt.batch"
     " WHERE bt.id = t.triplet AND b.selector = 'random'), t.expect FROM trials t"
     " WHERE t.session = ?1 AND t.kind = 'test' AND t.answered_at IS NOT NULL"
     " AND NOT EXISTS (SELECT 1 FROM trials v WHERE v.session = ?1 AND v.repeat_of = t.id)"
     " ORDER BY t.idx"},
    {ST_TRIAL_SERVE_VAL,
     "UPDATE trials SET triplet = ?1, repeat_of = ?2, ta = ?3, tb = ?4, tc = ?5, s0 = ?6,"
     " s1 = ?7, s2 = ?8, served_at = ?9, expect = ?11 WHERE id = ?10"},
    {ST_SESSION_TOUCH, "UPDATE sessions SET last_active_at = ?1 WHERE id = ?2"},
    {ST_TRIAL_ANSWER,
     "UPDATE trials SET answered_at = ?1, pos_a = ?2, pos_b = ?3, rt_ms = ?4, correct = ?5,"
     " reply = ?6 WHERE id = ?7 AND answered_at IS NULL"},
    {ST_TRIAL_REPLY, "UPDATE trials SET reply = ?1 WHERE id = ?2"},
    {ST_SESSION_UPDATE,
     "UPDATE sessions SET state = ?1, outcome = ?2, current_idx = ?3, training_errors = ?4,"
     " validation_consistency = ?5, finished_at = ?6, last_active_at = ?7 WHERE id = ?8"},
    {ST_VAL_COUNT,
     "SELECT count(*), coalesce(sum(correct), 0) FROM trials WHERE session = ?1"
     " AND kind = 'validation'"},
    {ST_ACCEPT_COUNTERS,
     "UPDATE batch_triplets SET n_pending = n_pending - 1, n_accepted = n_accepted + 1"
     " WHERE id IN (SELECT triplet FROM trials WHERE session = ?1 AND kind = 'test'"
     " AND triplet IS NOT NULL)"},
    {ST_RELEASE_COUNTERS,
     "UPDATE batch_triplets SET n_pending = n_pending - 1"
     " WHERE id IN (SELECT triplet FROM trials WHERE session = ?1 AND kind = 'test'"
     " AND triplet IS NOT NULL)"},
    {ST_FLAG_REJECTED,
     "UPDATE trials SET rejected = 1 WHERE session = ?1 AND kind IN ('test', 'validation')"},
    {ST_BATCH_LAST, "SELECT idx, state FROM batches ORDER BY idx DESC LIMIT 1"},
    {ST_BATCH_CURRENT, "SELECT idx, selector FROM batches ORDER BY idx DESC LIMIT 1"},
    {ST_BATCH_COUNTS, "SELECT count(*), coalesce(sum(state = 'complete'), 0) FROM batches"},
    /* Triplets not yet served ?2 times (answered or being answered), the
     * accepted answers towards the ?2 each, and the triplets. */
    {ST_BATCH_UNMET,
     "SELECT coalesce(sum(n_accepted + n_pending < ?2), 0), coalesce(sum(min(n_accepted, ?2)), 0),"
     " count(*) FROM batch_triplets WHERE batch = ?1"},
    /* serves the scheduler's early start (scheduler.h): a batch's share of responses in */
    {ST_BATCH_PROGRESS,
     "SELECT count(bt.id), coalesce(sum(min(bt.n_accepted, ?2)), 0), b.completed_at"
     " FROM batches b LEFT JOIN batch_triplets bt ON bt.batch = b.idx WHERE b.idx = ?1"
     " GROUP BY b.idx"},
    {ST_BATCH_COMPLETE,
     "UPDATE batches SET state = 'complete', completed_at = ?1 WHERE idx = ?2 AND state = 'active'"},
    {ST_BATCH_INSERT,
     "INSERT INTO batches (idx, state, selector, created_at, metrics, fallback)"
     " VALUES (?1, 'active', ?2, ?3, ?4, ?5)"},
    {ST_BT_INSERT,
     "INSERT INTO batch_triplets (batch, a, b, c, score, shuffle_key) VALUES (?1, ?2, ?3, ?4, ?5, ?6)"},
    {ST_STALE,
     "SELECT id FROM sessions WHERE state IN ('training', 'experiment') AND last_active_at < ?1"},
    {ST_IN_FLIGHT, "SELECT count(*) FROM sessions WHERE state IN ('training', 'experiment')"
                   " AND last_active_at >= ?1"},
    /* Test trials served after the final fit, which no fit uses. */
    {ST_SERVED_UNUSED,
     "SELECT count(*) FROM trials t, experiment e WHERE e.id = 1 AND e.state = 'converged'"
     " AND t.kind = 'test' AND t.served_at IS NOT NULL AND t.served_at > e.finished_at"},
    {ST_ABANDON,
     "UPDATE sessions SET state = 'done', outcome = 'abandoned', finished_at = ?1 WHERE id = ?2"},
    {ST_ASKED, "SELECT DISTINCT a, b, c FROM batch_triplets ORDER BY a, b, c"},
    {ST_ACCEPTED_RESPONSES,
     "SELECT t.s0, t.s1, t.s2, t.pos_a, t.pos_b FROM trials t JOIN sessions s ON s.id = t.session"
     " WHERE s.outcome = 'accepted' AND t.kind = 'test' AND t.answered_at IS NOT NULL"
     " ORDER BY t.answered_at, t.id"},
    {ST_SESSION_COUNTS, "SELECT state, outcome, count(*) FROM sessions GROUP BY state, outcome"},
    {ST_BATCH_LIST,
     "SELECT b.idx, b.state, b.selector, b.created_at, b.completed_at, b.metrics, count(bt.id),"
     " coalesce(sum(min(bt.n_accepted, ?1)), 0), coalesce(sum(bt.n_pending), 0),"
     " coalesce(sum(bt.n_accepted), 0), b.fallback FROM batches b LEFT JOIN batch_triplets bt"
     " ON bt.batch = b.idx GROUP BY b.idx ORDER BY b.idx"},
    {ST_PARTICIPANTS,
     "SELECT id, worker_id, assignment_id, hit_id, state, outcome, training_errors,"
     " validation_consistency, current_idx, n_trials, n_training, created_at, last_active_at,"
     " finished_at, completion_code, platform, screening FROM sessions ORDER BY id"},
    {ST_EXPORT,
     "SELECT s.id, s.worker_id, s.assignment_id, s.hit_id, bt.batch, t.idx, t.kind, t.s0, t.s1,"
     " t.s2, t.pos_a, t.pos_b, t.rt_ms, t.served_at, t.answered_at, s.state, s.outcome,"
     " t.rejected, t.public_id, o.idx, t.correct, t.server_rt_ms"
     " FROM trials t JOIN sessions s ON s.id = t.session"
     " LEFT JOIN batch_triplets bt ON bt.id = t.triplet"
     " LEFT JOIN trials o ON o.id = t.repeat_of"
     " WHERE t.answered_at IS NOT NULL"
     " AND (?1 = 0 OR (t.kind = 'test' AND s.outcome = 'accepted'))"
     " AND (?2 = 0 OR EXISTS (SELECT 1 FROM reconciliation rc"
     "                        WHERE rc.session = s.id AND rc.state = 'confirmed'))"
     " ORDER BY t.session, t.idx"},
    {ST_TRIAL_COUNT, "SELECT count(*) FROM trials"},
    /* store_study.c: the questions step, saved once per session. */
    {ST_QUESTIONS_SAVE,
     "INSERT INTO session_questions (session, answers, created_at) VALUES (?1, ?2, ?3)"
     " ON CONFLICT (session) DO NOTHING"},
    {ST_QUESTIONS_LIST,
     "SELECT s.id, s.worker_id, s.platform, s.outcome, q.created_at, q.answers"
     " FROM session_questions q JOIN sessions s ON s.id = q.session ORDER BY s.id"},
    {ST_QUESTIONS_EXISTS, "SELECT 1 FROM session_questions WHERE session = ?1"},
    /* Screening (store_screen.c): a session's repeats, its test answers,
     * the other sessions' answers to those test trials' batch triplets,
     * and the positions it picked. */
    {ST_SCREEN_REPEATS,
     "SELECT correct, expect FROM trials WHERE session = ?1 AND kind = 'validation'"
     " AND answered_at IS NOT NULL"},
    {ST_SCREEN_TESTS,
     "SELECT triplet, ta, tb, tc, s0, s1, s2, pos_a, pos_b FROM trials WHERE session = ?1"
     " AND kind = 'test' AND answered_at IS NOT NULL"},
    {ST_SCREEN_CROWD,
     "SELECT o.triplet, o.s0, o.s1, o.s2, o.pos_a, o.pos_b FROM trials o"
     " WHERE o.triplet IN (SELECT triplet FROM trials WHERE session = ?1 AND kind = 'test'"
     " AND answered_at IS NOT NULL) AND o.session <> ?1 AND o.kind = 'test'"
     " AND o.answered_at IS NOT NULL"},
    {ST_SCREEN_POSITIONS,
     "SELECT pos_a, pos_b FROM trials WHERE session = ?1"
     " AND kind IN ('test', 'validation') AND answered_at IS NOT NULL"},
    {ST_SESSION_SCREENING, "UPDATE sessions SET screening = ?1 WHERE id = ?2"},
};

int store_db_err(Store *s, const char *what, char **errmsg)
{
    set_err(errmsg, "%s: %s", what, sqlite3_errmsg(s->db));
    return -1;
}

sqlite3_stmt *store_stmt(Store *s, StmtId id)
{
    sqlite3_stmt *q = s->st[id];
    sqlite3_reset(q);
    sqlite3_clear_bindings(q);
    return q;
}

int store_step_done(Store *s, sqlite3_stmt *q, char **errmsg)
{
    int rc = sqlite3_step(q);
    if (rc != SQLITE_DONE && rc != SQLITE_ROW) {
        set_err(errmsg, "%s: %s", sqlite3_sql(q), sqlite3_errmsg(s->db));
        sqlite3_reset(q);
        return -1;
    }
    sqlite3_reset(q);
    return 0;
}

void store_bind_text(sqlite3_stmt *q, int i, const char *v)
{
    if (v)
        sqlite3_bind_text(q, i, v, -1, SQLITE_TRANSIENT);
    else
        sqlite3_bind_null(q, i);
}

const char *store_col_text(sqlite3_stmt *q, int i) { return (const char *)sqlite3_column_text(q, i); }

int store_tx_begin(Store *s, char **errmsg) { return store_step_done(s, store_stmt(s, ST_BEGIN), errmsg); }
int store_tx_commit(Store *s, char **errmsg) { return store_step_done(s, store_stmt(s, ST_COMMIT), errmsg); }

void store_tx_rollback(Store *s)
{
    if (!sqlite3_get_autocommit(s->db))
        store_step_done(s, store_stmt(s, ST_ROLLBACK), NULL);
}

int store_stmt_prepare_all(Store *s, const char *path, char **errmsg)
{
    _Static_assert(sizeof sql_table / sizeof sql_table[0] == ST_COUNT_, "one SQL per statement");
    for (int i = 0; i < ST_COUNT_; i++) {
        if (sql_table[i].id != (StmtId)i) {
            set_err(errmsg, "store: statement table out of order at %d", i);
            return -1;
        }
        if (sqlite3_prepare_v3(s->db, sql_table[i].sql, -1, SQLITE_PREPARE_PERSISTENT, &s->st[i],
                               NULL) != SQLITE_OK) {
            set_err(errmsg, "%s: preparing \"%s\": %s", path, sql_table[i].sql,
                    sqlite3_errmsg(s->db));
            return -1;
        }
    }
    return 0;
}

void store_stmt_finalize_all(Store *s)
{
    for (int i = 0; i < ST_COUNT_; i++)
        sqlite3_finalize(s->st[i]);
}
