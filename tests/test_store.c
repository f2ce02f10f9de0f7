/* test_store.c: the store with a controlled clock: migrations, the session
 * life cycle, the delay rule, idempotent and out-of-turn answers, assignment
 * (fewest responses first, never twice), the abandoned-session sweep, batch
 * completion and the exactly-once next batch, and persistence across reopen. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>
#include <jansson.h>
#include <sqlite3.h>

#include "batch.h"
#include "selector_random.h"
#include "selector_table.h"
#include "triplet_draw.h"
#include "config.h"
#include "scheduler.h"
#include "migrations.h"
#include "response_model.h"
#include "store.h"
#include "store_embedding.h"
#include "store_wire.h"

#define T0 1800000000000LL /* a fixed "now" (2027) */
#define DELAY 100

typedef struct {
    char dir[64];
    char cfg_path[128];
    Config *cfg;
    Store *store;
} Fx;

static void write_file(const char *p, const char *text)
{
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

/* 6 stimuli, 2 training, 3 test + 1 validation, batches of 4, 1 response each.
 * The paper's screening rule: one repeat is too few for the fair rule to
 * reject anyone (its own tests: tests/test_screen.c, validation.test.mjs). */
static int setup(void **state)
{
    Fx *fx = calloc(1, sizeof *fx);
    snprintf(fx->dir, sizeof fx->dir, "/tmp/triad_store_XXXXXX");
    if (!mkdtemp(fx->dir))
        return -1;
    char p[160];
    snprintf(p, sizeof p, "%s/static", fx->dir);
    mkdir(p, 0700);
    for (int i = 0; i < 6; i++) {
        snprintf(p, sizeof p, "%s/static/s%d.png", fx->dir, i);
        write_file(p, "png");
    }
    snprintf(fx->cfg_path, sizeof fx->cfg_path, "%s/exp.json", fx->dir);
    write_file(fx->cfg_path,
               "{\"database\": \"exp.db\", \"static_dir\": \"static\",\n"
               " \"stimuli\": [{\"id\": \"s0\", \"image\": \"s0.png\"}, {\"id\": \"s1\", \"image\": \"s1.png\"},"
               " {\"id\": \"s2\", \"image\": \"s2.png\"}, {\"id\": \"s3\", \"image\": \"s3.png\"},"
               " {\"id\": \"s4\", \"image\": \"s4.png\"}, {\"id\": \"s5\", \"image\": \"s5.png\"}],\n"
               " \"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [0, 1]},"
               " {\"stimuli\": [\"s2\", \"s3\", \"s3\"], \"pair\": [1, 2]}],\n"
               " \"protocol\": {\"delay_ms\": 100, \"training_trials\": 2, \"training_max_errors\": 0,"
               " \"test_trials\": 3, \"validation_trials\": 1, \"assignment_timeout_s\": 60,"
               " \"screening\": \"paper\"},\n"
               " \"sampling\": {\"selector\": \"random\", \"batch_size\": 4, \"responses_per_triplet\": 1,"
               " \"max_iterations\": 2, \"seed\": 5}}\n");
    char *err = NULL;
    fx->cfg = config_load(fx->cfg_path, &err);
    if (!fx->cfg) {
        fprintf(stderr, "%s\n", err);
        return -1;
    }
    fx->store = store_open(fx->cfg->database, &err);
    if (!fx->store || store_bind_config(fx->store, fx->cfg, &err) < 0 ||
        batch_ensure_first(fx->store, fx->cfg, &err) < 0) {
        fprintf(stderr, "%s\n", err);
        return -1;
    }
    *state = fx;
    return 0;
}

static int teardown(void **state)
{
    Fx *fx = *state;
    store_close(fx->store);
    config_free(fx->cfg);
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", fx->dir);
    int rc = system(cmd);
    free(fx);
    return rc == 0 ? 0 : -1;
}

/* A second connection for checks the API does not expose. */
static long long sql_int(Fx *fx, const char *sql)
{
    sqlite3 *db;
    assert_int_equal(sqlite3_open_v2(fx->cfg->database, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    long long v = sqlite3_step(q) == SQLITE_ROW ? sqlite3_column_int64(q, 0) : -1;
    sqlite3_finalize(q);
    sqlite3_close(db);
    return v;
}

static char *start(Fx *fx, const char *worker, int64_t now)
{
    SessionStart in = {.worker_id = worker};
    json_t *r = NULL;
    char *err = NULL;
    assert_int_equal(store_session_start(fx->store, &in, now, &r, &err), ERR_NONE);
    char *token = strdup(json_string_value(json_object_get(r, "session")));
    assert_int_equal(strlen(token), 48);
    json_decref(r);
    return token;
}

/* Set when serving a trial completed the batch (its last needed answer
 * served); play() reports it with the answers' completions. */
static int served_completed;

/* The current trial: its id into id[32] and the shown stimulus indices. */
static const char *get_trial(Fx *fx, const char *token, int64_t now, char id[32], int shown[3],
                             char phase[16])
{
    json_t *r = NULL;
    char *err = NULL;
    int done = 0;
    assert_int_equal(store_session_trial(fx->store, token, now, &r, &done, &err), ERR_NONE);
    served_completed |= done;
    static char state[16];
    snprintf(state, sizeof state, "%s", json_string_value(json_object_get(r, "state")));
    json_t *t = json_object_get(r, "trial");
    if (t) {
        snprintf(id, 32, "%s", json_string_value(json_object_get(t, "id")));
        snprintf(phase, 16, "%s", json_string_value(json_object_get(t, "phase")));
        /* The image URLs are opaque: what is shown comes from the
         * admin-side lookup, and the URLs name the trial, not a stimulus. */
        WireTrial wt;
        char *werr = NULL;
        assert_int_equal(store_wire_trial(fx->store, token, id, &wt, &werr), ERR_NONE);
        for (int k = 0; k < 3; k++) {
            const char *url = json_string_value(json_array_get(json_object_get(t, "images"), (size_t)k));
            char want[160];
            snprintf(want, sizeof want, "api/v1/sessions/%s/trials/%s/images/%d", token, id, k);
            assert_string_equal(url, want);
            shown[k] = wt.shown[k];
        }
    }
    json_decref(r);
    return state;
}

static ErrCode answer(Fx *fx, const char *token, const char *id, int p, int q, int64_t now,
                      int *completed, json_t **reply)
{
    char *err = NULL;
    json_t *r = NULL;
    int done = 0;
    ErrCode c = store_session_answer(fx->store, token, id, p, q, 1234, now, &r, &done, &err);
    if (c == ERR_INTERNAL)
        fail_msg("%s", err);
    free(err);
    if (completed)
        *completed = done;
    if (reply)
        *reply = r;
    else
        json_decref(r);
    return c;
}

/* Plays a whole session: training right, experiment by the two smallest ids
 * (consistent) or positions 0,1 (inconsistent). Returns the final outcome. */
static char *play(Fx *fx, const char *worker, int consistent, int64_t *now, int *completed)
{
    char *token = start(fx, worker, *now);
    char id[32], phase[16];
    int shown[3];
    for (int step = 0; step < 20; step++) {
        const char *state = get_trial(fx, token, *now, id, shown, phase);
        if (!strcmp(state, "done"))
            break;
        int p = 0, q = 1;
        if (!strcmp(phase, "training")) {
            if (shown[0] == shown[1]) p = 0, q = 1;
            else if (shown[0] == shown[2]) p = 0, q = 2;
            else p = 1, q = 2;
        } else if (consistent) {
            int big = shown[0] > shown[1] ? (shown[0] > shown[2] ? 0 : 2) : (shown[1] > shown[2] ? 1 : 2);
            p = big == 0 ? 1 : 0;
            q = big == 2 ? 1 : 2;
        }
        *now += DELAY;
        int c = 0;
        assert_int_equal(answer(fx, token, id, p, q, *now, &c, NULL), ERR_NONE);
        if (completed && (c || served_completed))
            *completed = 1;
        served_completed = 0;
    }
    json_t *r = NULL;
    char *err = NULL;
    int done = 0;
    store_session_trial(fx->store, token, *now, &r, &done, &err);
    char *outcome = strdup(json_string_value(json_object_get(r, "outcome")));
    json_decref(r);
    free(token);
    return outcome;
}

/* Two consistent sessions, P1 and P2, which complete batch 1. */
static void complete_batch1(Fx *fx, int64_t *now)
{
    int completed = 0;
    free(play(fx, "P1", 1, now, &completed));
    free(play(fx, "P2", 1, now, &completed));
    assert_true(completed);
}

static void migrations_and_schema(void **state)
{
    Fx *fx = *state;
    int newest = 0; /* the last numbered migration in sql/ */
    for (const Migration *m = migrations; m->name; m++)
        newest = m->version;
    assert_true(newest >= 1);
    assert_int_equal(store_schema_version(fx->store), newest);
    sqlite3 *db;
    sqlite3_open_v2(fx->cfg->database, &db, SQLITE_OPEN_READONLY, NULL);
    sqlite3_stmt *q;
    sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &q, NULL);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    assert_string_equal((const char *)sqlite3_column_text(q, 0), "wal");
    sqlite3_finalize(q);
    sqlite3_close(db);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM stimuli"), 6);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batches"), 1);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batch_triplets WHERE batch = 1"), 4);
    /* Reopening migrates nothing and keeps the data; batch 1 is not redrawn. */
    char *err = NULL;
    Store *again = store_open(fx->cfg->database, &err);
    assert_non_null(again);
    assert_int_equal(store_bind_config(again, fx->cfg, &err), 0);
    assert_int_equal(batch_ensure_first(again, fx->cfg, &err), 0);
    store_close(again);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batches"), 1);
    /* A config whose stimuli differ from the database's is refused. */
    char *saved = fx->cfg->stimuli[2].id;
    fx->cfg->stimuli[2].id = (char *)"other";
    again = store_open(fx->cfg->database, &err);
    assert_int_equal(store_bind_config(again, fx->cfg, &err), -1);
    assert_non_null(strstr(err, "stimuli[2]"));
    free(err);
    store_close(again);
    fx->cfg->stimuli[2].id = saved;
}

static void a_session_from_start_to_acceptance(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *token = start(fx, "W1", now);
    char id[32], phase[16], id2[32], phase2[16];
    int shown[3], shown2[3];
    /* A start writes the session's row only; each trial's row comes when it
     * is first served (the peak of arrivals costs one insert each). */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials"), 0);
    assert_string_equal(get_trial(fx, token, now, id, shown, phase), "training");
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials"), 1);
    /* A reload returns the same trial; the served time is not reset. */
    assert_string_equal(get_trial(fx, token, now + 50, id2, shown2, phase2), "training");
    assert_string_equal(id, id2);
    assert_memory_equal(shown, shown2, sizeof shown);
    /* Too early by 1 ms: refused, nothing stored. */
    int p = shown[0] == shown[1] ? 0 : shown[0] == shown[2] ? 0 : 1;
    int q = shown[0] == shown[1] ? 1 : 2;
    assert_int_equal(answer(fx, token, id, p, q, now + DELAY - 1, NULL, NULL), ERR_TOO_EARLY);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials WHERE answered_at IS NOT NULL"), 0);
    json_t *r1 = NULL, *r2 = NULL;
    assert_int_equal(answer(fx, token, id, p, q, now + DELAY, NULL, &r1), ERR_NONE);
    assert_true(json_is_true(json_object_get(r1, "correct")));
    /* The same answer again: the same reply, one row. */
    assert_int_equal(answer(fx, token, id, q, p, now + 5000, NULL, &r2), ERR_NONE);
    assert_true(json_equal(r1, r2));
    json_decref(r1);
    json_decref(r2);
    assert_int_equal(answer(fx, token, id, 0, p == 0 && q == 1 ? 2 : 1, now + 5000, NULL, NULL),
                     ERR_ALREADY_ANSWERED);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials WHERE answered_at IS NOT NULL"), 1);
    assert_int_equal(sql_int(fx, "SELECT answered_at - served_at FROM trials WHERE answered_at IS NOT NULL"),
                     DELAY);
    /* A planned but not current trial (its id is not public) is refused: the
     * rows a session started by an earlier version wrote for all its trials. */
    sqlite3 *db;
    sqlite3_open(fx->cfg->database, &db);
    assert_int_equal(sqlite3_exec(db, "INSERT INTO trials (session, idx, public_id, kind)"
                                      " VALUES (1, 5, 'feedfacefeedface', 'test')", NULL, NULL, NULL),
                     SQLITE_OK);
    sqlite3_close(db);
    assert_int_equal(answer(fx, token, "feedfacefeedface", 0, 1, now + 9000, NULL, NULL), ERR_NOT_CURRENT);
    assert_int_equal(answer(fx, token, "0000000000000000", 0, 1, now + 9000, NULL, NULL),
                     ERR_UNKNOWN_TRIAL);
    assert_int_equal(answer(fx, "00000000", id, 0, 1, now + 9000, NULL, NULL), ERR_UNKNOWN_SESSION);
    free(token);
    /* A repeat worker is refused. */
    SessionStart again = {.worker_id = "W1"};
    json_t *r = NULL;
    char *err = NULL;
    assert_int_equal(store_session_start(fx->store, &again, now, &r, &err), ERR_REPEAT_WORKER);
}

static void outcomes_flags_and_counters(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *o = play(fx, "GOOD", 1, &now, NULL);
    assert_string_equal(o, "accepted");
    free(o);
    assert_int_equal(sql_int(fx, "SELECT sum(n_accepted) FROM batch_triplets"), 3);
    assert_int_equal(sql_int(fx, "SELECT sum(n_pending) FROM batch_triplets"), 0);
    o = play(fx, "CLICKER", 0, &now, NULL);
    assert_string_equal(o, "rejected_validation");
    free(o);
    /* Rejected: its rows are flagged and kept, its triplets released. */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                                 " WHERE s.worker_id = 'CLICKER' AND t.kind = 'test' AND t.rejected = 1"
                                 " AND t.answered_at IS NOT NULL"), 3);
    assert_int_equal(sql_int(fx, "SELECT sum(n_accepted) FROM batch_triplets"), 3);
    assert_int_equal(sql_int(fx, "SELECT sum(n_pending) FROM batch_triplets"), 0);
    /* The cleaned export has only the accepted session's test trials. */
    char *csv = NULL, *err = NULL;
    size_t len = 0;
    assert_int_equal(store_export_csv(fx->store, 1, &csv, &len, &err), 0);
    int lines = 0;
    for (size_t i = 0; i < len; i++)
        lines += csv[i] == '\n';
    assert_int_equal(lines, 1 + 3);
    assert_null(strstr(csv, "CLICKER"));
    free(csv);
    assert_int_equal(store_export_csv(fx->store, 0, &csv, &len, &err), 0);
    assert_non_null(strstr(csv, "CLICKER"));
    assert_non_null(strstr(csv, ",rejected_validation,1,"));
    free(csv);
}

static void training_failure_blocks_the_experiment(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *token = start(fx, "BAD", now);
    char id[32], phase[16];
    int shown[3];
    get_trial(fx, token, now, id, shown, phase);
    int p = shown[0] == shown[1] ? 0 : 1, q = 2; /* wrong: includes the odd one */
    if (shown[0] == shown[2]) p = 0, q = 1;
    json_t *r = NULL;
    assert_int_equal(answer(fx, token, id, p, q, now + DELAY, NULL, &r), ERR_NONE);
    assert_string_equal(json_string_value(json_object_get(r, "state")), "done");
    assert_string_equal(json_string_value(json_object_get(r, "outcome")), "rejected_training");
    assert_true(json_is_false(json_object_get(r, "correct")));
    json_decref(r);
    assert_string_equal(get_trial(fx, token, now + 200, id, shown, phase), "done");
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials WHERE served_at IS NOT NULL AND kind <> 'training'"), 0);
    int right_p = shown[0] == shown[1] ? 0 : shown[0] == shown[2] ? 0 : 1;
    int right_q = shown[0] == shown[1] ? 1 : 2;
    assert_int_equal(answer(fx, token, id, right_p, right_q, now + 300, NULL, NULL),
                     ERR_ALREADY_ANSWERED);
    free(token);
}

static void assignment_is_fewest_first_and_never_twice(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    /* No training for this test: make the first trials experiment ones. */
    char *a = start(fx, "A", now), *b = start(fx, "B", now);
    char id[32], phase[16];
    int shown[3];
    /* Both through training. */
    for (int s = 0; s < 2; s++) {
        char *tok = s ? b : a;
        for (int i = 0; i < 2; i++) {
            get_trial(fx, tok, now, id, shown, phase);
            int p = shown[0] == shown[1] ? 0 : shown[0] == shown[2] ? 0 : 1;
            int q = shown[0] == shown[1] ? 1 : 2;
            now += DELAY;
            assert_int_equal(answer(fx, tok, id, p, q, now, NULL, NULL), ERR_NONE);
        }
    }
    /* A takes three test triplets (one at a time; a validation trial may come
     * between), B then gets the fourth, the only one nobody holds, first. */
    const char *a_tests = "SELECT count(*) FROM trials WHERE session = 1 AND kind = 'test'"
                          " AND served_at IS NOT NULL";
    for (int i = 0; i < 4 && sql_int(fx, a_tests) < 3; i++) {
        if (i)
            assert_int_equal(answer(fx, a, id, 0, 1, now, NULL, NULL), ERR_NONE);
        get_trial(fx, a, now, id, shown, phase);
        assert_string_equal(phase, "experiment");
        assert_int_equal(sql_int(fx, "SELECT max(n_pending) FROM batch_triplets"), 1);
        now += DELAY;
    }
    assert_int_equal(sql_int(fx, a_tests), 3);
    get_trial(fx, b, now, id, shown, phase);
    assert_int_equal(sql_int(fx, "SELECT min(n_pending) FROM batch_triplets WHERE batch = 1"), 1);
    /* B's next trials are all new to B. */
    for (int i = 0; i < 3; i++) {
        now += DELAY;
        get_trial(fx, b, now, id, shown, phase);
        if (strcmp(phase, "experiment"))
            break;
        assert_int_equal(answer(fx, b, id, 0, 1, now + DELAY, NULL, NULL), ERR_NONE);
        now += DELAY;
    }
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM (SELECT session, ta, tb, tc FROM trials"
                                 " WHERE kind = 'test' AND ta IS NOT NULL GROUP BY 1, 2, 3, 4"
                                 " HAVING count(*) > 1)"), 0);
    /* The sweep: A idle past the timeout is abandoned and releases its three. */
    long long pending = sql_int(fx, "SELECT sum(n_pending) FROM batch_triplets");
    int released = -1;
    char *err = NULL;
    assert_int_equal(store_sweep(fx->store, now + 59000, &released, &err), 0);
    assert_int_equal(released, 0); /* not yet */
    assert_int_equal(store_sweep(fx->store, now + 60001 + 10 * DELAY, &released, &err), 0);
    assert_int_equal(released, 2); /* both idle */
    assert_int_equal(sql_int(fx, "SELECT sum(n_pending) FROM batch_triplets"), 0);
    assert_true(pending >= 4); /* A holds 3, B at least 1 */
    assert_string_equal(get_trial(fx, a, now + 70000, id, shown, phase), "done");
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM sessions WHERE outcome = 'abandoned'"), 2);
    free(a);
    free(b);
}

/* a batch with fewer triplets than test_trials never gives a 500;
 * the session is served the least-answered unseen triplets of other batches,
 * and the batch records a fallback reason. */
static void a_short_batch_is_served_from_earlier_batches(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *err = NULL;
    complete_batch1(fx, &now);
    char *o;
    int tri[1][3] = {{0, 1, 2}};
    assert_int_equal(store_batch_commit(fx->store, 2, "random", (const int(*)[3])tri, NULL, 1, NULL,
                                        "adaptive step failed: test", now, &err), 0);
    assert_int_equal(sql_int(fx, "SELECT fallback = 'adaptive step failed: test' FROM batches WHERE idx = 2"), 1);
    o = play(fx, "P3", 1, &now, NULL);
    assert_string_equal(o, "accepted");
    free(o);
    const char *q = "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                    " JOIN batch_triplets bt ON bt.id = t.triplet"
                    " WHERE s.worker_id = 'P3' AND t.kind = 'test' AND bt.batch = %d";
    char sql[512];
    snprintf(sql, sizeof sql, q, 2);
    assert_int_equal(sql_int(fx, sql), 1);
    snprintf(sql, sizeof sql, q, 1);
    assert_int_equal(sql_int(fx, sql), 2);
    json_t *st = NULL;
    assert_int_equal(store_status_json(fx->store, now, &st, &err), 0);
    json_t *b2 = json_array_get(json_object_get(st, "batches"), 1);
    assert_string_equal(json_string_value(json_object_get(b2, "fallback")), "adaptive step failed: test");
    assert_true(json_is_null(json_object_get(json_array_get(json_object_get(st, "batches"), 0), "fallback")));
    json_decref(st);
}

/* while the current batch is adaptive, a session's first test
 * trials come from a random batch (one per validation trial), and every
 * validation trial repeats one of those, so an honest worker is not judged
 * on the ambiguous triplets adaptive selection seeks.  No fit is stored
 * here: every random-batch triplet may be an anchor. */
static void validation_repeats_triplets_of_a_random_batch(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *err = NULL;
    complete_batch1(fx, &now);
    char *o;
    int tri[4][3] = {{0, 1, 5}, {1, 2, 5}, {2, 3, 5}, {3, 4, 5}};
    assert_int_equal(store_batch_commit(fx->store, 2, "adaptive", (const int(*)[3])tri, NULL, 4,
                                        NULL, NULL, now, &err), 0);
    for (int w = 0; w < 2; w++) { /* two complete batch 2 (= max_iterations) */
        char name[8];
        snprintf(name, sizeof name, "V%d", w);
        o = play(fx, name, 1, &now, NULL);
        free(o);
    }
    /* One anchor per session (validation_trials 1), from batch 1; the rest from batch 2. */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                                 " JOIN batch_triplets bt ON bt.id = t.triplet WHERE s.worker_id LIKE 'V%'"
                                 " AND t.kind = 'test' AND bt.batch = 1"), 2);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                                 " JOIN batch_triplets bt ON bt.id = t.triplet WHERE s.worker_id LIKE 'V%'"
                                 " AND t.kind = 'test' AND bt.batch = 2"), 4);
    /* Every validation trial repeats a batch-1 trial. */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials v JOIN sessions s ON s.id = v.session"
                                 " JOIN trials o ON o.id = v.repeat_of JOIN batch_triplets bt"
                                 " ON bt.id = o.triplet WHERE s.worker_id LIKE 'V%' AND bt.batch = 1"), 2);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials v JOIN sessions s ON s.id = v.session"
                                 " WHERE s.worker_id LIKE 'V%' AND v.kind = 'validation'"), 2);
}

/* with a stored fit, the anchors are the random-batch triplets
 * that the fit predicts most consistently answered (the better half, at
 * least validation_trials of them), drawn uniformly; never the others.  A
 * 1-D fit whose four batch-1 triplets have distinct predicted consistency:
 * eight sessions draw one anchor each, and all of them are among the best
 * two (with anchors uniform over all four, 1 chance in 256). */
static void anchors_are_triplets_the_fit_predicts_consistent(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *err = NULL;
    complete_batch1(fx, &now);
    char *o;
    /* The fit: points on a line, softmax with τ = 1 (squared distances). */
    enum { N = 6 };
    double x[N] = {0, 0.4, 1.3, 1.5, 2.9, 3.8}, K[N * N], ev[N] = {1, 0, 0, 0, 0, 0};
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++)
            K[j * N + i] = x[i] * x[j];
    AdaptiveResult r = {.n = N, .d = 1, .K = K, .X = x, .evals = ev, .lambda = 1};
    r.noise.theta = 1;
    assert_int_equal(store_embedding_put(fx->store, "batch", 2, 4, &r, "softmax", NULL, now, &err), 0);
    /* Batch 1's triplets, by predicted consistency Σ p_k². */
    sqlite3 *db;
    assert_int_equal(sqlite3_open_v2(fx->cfg->database, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT id, a, b, c FROM batch_triplets WHERE batch = 1",
                                        -1, &q, NULL), SQLITE_OK);
    int64_t id[4];
    double cons[4];
    int nb = 0;
    RespModel m = {RESP_SOFTMAX, 1};
    while (sqlite3_step(q) == SQLITE_ROW && nb < 4) {
        int t[3];
        for (int k = 0; k < 3; k++)
            t[k] = sqlite3_column_int(q, 1 + k);
        double d[3] = {(x[t[0]] - x[t[1]]) * (x[t[0]] - x[t[1]]), (x[t[0]] - x[t[2]]) * (x[t[0]] - x[t[2]]),
                       (x[t[1]] - x[t[2]]) * (x[t[1]] - x[t[2]])}, p[3];
        resp_probs3(&m, d[0], d[1], d[2], p);
        id[nb] = sqlite3_column_int64(q, 0);
        cons[nb++] = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    }
    sqlite3_finalize(q);
    sqlite3_close(db);
    assert_int_equal(nb, 4);
    /* The two best: cons above the median, which the fixture keeps distinct. */
    double sorted[4];
    memcpy(sorted, cons, sizeof cons);
    for (int i = 0; i < 4; i++)
        for (int j = i + 1; j < 4; j++)
            if (sorted[j] > sorted[i]) {
                double t = sorted[i];
                sorted[i] = sorted[j];
                sorted[j] = t;
            }
    assert_true(sorted[1] - sorted[2] > 1e-3);
    /* Batch 2 (adaptive): the 16 triplets batch 1 does not have. */
    int tri[16][3], nt = 0;
    for (int a = 0; a < N; a++)
        for (int b = a + 1; b < N; b++)
            for (int c = b + 1; c < N; c++) {
                char sql[160];
                snprintf(sql, sizeof sql, "SELECT count(*) FROM batch_triplets WHERE batch = 1 AND a = %d"
                         " AND b = %d AND c = %d", a, b, c);
                if (sql_int(fx, sql) == 0) {
                    tri[nt][0] = a, tri[nt][1] = b, tri[nt][2] = c;
                    nt++;
                }
            }
    assert_int_equal(nt, 16);
    assert_int_equal(store_batch_commit(fx->store, 2, "adaptive", (const int(*)[3])tri, NULL, 16,
                                        NULL, NULL, now, &err), 0);
    for (int w = 0; w < 8; w++) {
        char name[8];
        snprintf(name, sizeof name, "V%d", w);
        o = play(fx, name, 1, &now, NULL);
        assert_string_equal(o, "accepted");
        free(o);
    }
    char sql[512];
    int used = 0;
    for (int i = 0; i < 4; i++) {
        snprintf(sql, sizeof sql, "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                 " WHERE s.worker_id LIKE 'V%%' AND t.kind = 'test' AND t.triplet = %lld", (long long)id[i]);
        long long n = sql_int(fx, sql);
        if (cons[i] < sorted[1])
            assert_int_equal(n, 0);
        used += (int)n;
    }
    assert_int_equal(used, 8);
    /* Every validation trial repeats one of them. */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials v JOIN sessions s ON s.id = v.session"
                                 " JOIN trials o ON o.id = v.repeat_of JOIN batch_triplets bt"
                                 " ON bt.id = o.triplet WHERE s.worker_id LIKE 'V%' AND bt.batch = 1"), 8);
}

/* A selector around the random one that records what the scheduler asked,
 * and (converge_early) would converge when asked ahead. */
typedef struct {
    Selector inner;
    int calls, early_calls, last_responses, converge_early;
} Spy;

static int spy_next(void *ctx, const SelectorInput *in, SelectorOutput *out, char **errmsg)
{
    Spy *spy = ctx;
    spy->calls++;
    spy->early_calls += in->early != 0;
    spy->last_responses = in->n_responses;
    if (in->early && spy->converge_early) {
        memset(out, 0, sizeof *out);
        out->converged = 1;
        return 0;
    }
    return spy->inner.next_batch(spy->inner.ctx, in, out, errmsg);
}

static json_t *batch_metrics(Fx *fx, int index)
{
    sqlite3 *db;
    assert_int_equal(sqlite3_open_v2(fx->cfg->database, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT metrics FROM batches WHERE idx = ?1", -1, &q, NULL),
                     SQLITE_OK);
    sqlite3_bind_int(q, 1, index);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    json_t *m = json_loads((const char *)sqlite3_column_text(q, 0), 0, NULL);
    sqlite3_finalize(q);
    sqlite3_close(db);
    assert_non_null(m);
    return m;
}

/* early start: with 3 of batch 1's 4 responses in (75% >= 0.5)
 * the next batch is chosen ahead, from those responses, and committed when
 * batch 1 completes without asking the selector again; its metrics say so.
 * A batch that would converge ahead is chosen again at completion. */
static void early_start_chooses_ahead_and_commits_at_completion(void **state)
{
    Fx *fx = *state;
    fx->cfg->sampling.early_start = 0.5;
    fx->cfg->sampling.early_margin = 0; /* at the share, whatever the clock says */
    fx->cfg->sampling.max_iterations = 3;
    int64_t now = T0;
    char *err = NULL;
    Spy spy = {0};
    assert_int_equal(selector_create("random", fx->cfg, &spy.inner, &err), 0);
    Selector sel = {.name = "spy", .ctx = &spy, .next_batch = spy_next};
    BatchAhead *ahead = batch_ahead_new();
    assert_non_null(ahead);
    /* Nothing in yet: nothing to prepare. */
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 0);
    assert_int_equal(spy.calls, 0);
    char *o = play(fx, "P1", 1, &now, NULL);
    free(o);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 1); /* prepared */
    assert_int_equal(spy.early_calls, 1);
    assert_int_equal(spy.last_responses, 3);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 0); /* once */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batches"), 1); /* not served before */
    int completed = 0;
    o = play(fx, "P2", 1, &now, &completed);
    free(o);
    assert_true(completed);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 1);
    assert_int_equal(spy.calls, 1); /* the prepared one, not a new step */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batch_triplets WHERE batch = 2"), 4);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batch_triplets x JOIN batch_triplets y"
                                 " ON x.a = y.a AND x.b = y.b AND x.c = y.c AND x.batch = 1 AND y.batch = 2"), 0);
    json_t *m = batch_metrics(fx, 2), *sc = json_object_get(m, "schedule");
    assert_true(json_is_true(json_object_get(sc, "early")));
    assert_true(fabs(json_real_value(json_object_get(sc, "batch_share")) - 0.75) < 1e-12);
    assert_true(json_integer_value(json_object_get(sc, "ready_before_complete_ms")) >= 0);
    assert_non_null(json_object_get(sc, "step_cpu_ms"));
    json_decref(m);
    /* Batch 2: the selector would converge ahead; at completion it is asked
     * again (not ahead) and batch 3 is its ordinary choice. */
    spy.converge_early = 1;
    o = play(fx, "Q1", 1, &now, NULL);
    free(o);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 1); /* tried */
    assert_int_equal(spy.early_calls, 2);
    BatchState st;
    assert_int_equal(store_batch_state(fx->store, &st, &err), 0);
    assert_false(st.converged);
    o = play(fx, "Q2", 1, &now, &completed);
    free(o);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 1);
    assert_int_equal(spy.calls, 3);
    assert_int_equal(spy.early_calls, 2);
    assert_int_equal(spy.last_responses, 12);
    m = batch_metrics(fx, 3);
    sc = json_object_get(m, "schedule");
    assert_true(json_is_false(json_object_get(sc, "early")));
    assert_true(fabs(json_real_value(json_object_get(sc, "batch_share")) - 1) < 1e-12);
    assert_null(json_object_get(sc, "ready_before_complete_ms"));
    json_decref(m);
    /* Batch 3 is the last (max_iterations): after it comes the end, never prepared. */
    o = play(fx, "R1", 1, &now, NULL);
    free(o);
    assert_int_equal(batch_advance_ahead(fx->store, fx->cfg, &sel, ahead, &err), 0);
    assert_int_equal(spy.calls, 3);
    batch_ahead_free(ahead);
    selector_destroy(&spy.inner);
}

static void batches_complete_and_advance_exactly_once(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    Selector sel;
    char *err = NULL;
    assert_int_equal(selector_create("random", fx->cfg, &sel, &err), 0);
    int completed = 0;
    /* 4 triplets, 3 test trials per session: two accepted sessions finish batch 1. */
    char *o = play(fx, "P1", 1, &now, &completed);
    assert_string_equal(o, "accepted");
    free(o);
    assert_false(completed);
    assert_int_equal(batch_advance(fx->store, fx->cfg, &sel, &err), 0); /* nothing to do */
    o = play(fx, "P2", 1, &now, &completed);
    free(o);
    assert_true(completed);
    BatchState st;
    assert_int_equal(store_batch_state(fx->store, &st, &err), 0);
    assert_int_equal(st.last_index, 1);
    assert_true(st.last_complete);
    /* Before the next batch exists, a new participant still gets work: the
     * completed batch's least answered triplets. */
    o = play(fx, "P3", 1, &now, NULL);
    assert_string_equal(o, "accepted");
    free(o);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM trials t JOIN sessions s ON s.id = t.session"
                                 " JOIN batch_triplets bt ON bt.id = t.triplet"
                                 " WHERE s.worker_id = 'P3' AND t.kind = 'test' AND bt.batch = 1"), 3);
    /* The scheduler step commits batch 2 once; a second commit of index 2 is a no-op. */
    assert_int_equal(batch_advance(fx->store, fx->cfg, &sel, &err), 1);
    assert_int_equal(batch_advance(fx->store, fx->cfg, &sel, &err), 0);
    int tri[1][3] = {{0, 1, 2}};
    assert_int_equal(store_batch_commit(fx->store, 2, "random", (const int(*)[3])tri, NULL, 1, NULL, NULL, now, &err), 1);
    assert_int_equal(store_batch_commit(fx->store, 4, "random", (const int(*)[3])tri, NULL, 1, NULL, NULL, now, &err), 1);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batches"), 2);
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batch_triplets WHERE batch = 2"), 4);
    /* Batch 2 has only triplets not in batch 1. */
    assert_int_equal(sql_int(fx, "SELECT count(*) FROM batch_triplets x JOIN batch_triplets y"
                                 " ON x.a = y.a AND x.b = y.b AND x.c = y.c AND x.batch = 1 AND y.batch = 2"), 0);
    assert_int_equal(sql_int(fx, "SELECT selector = 'random' FROM batches WHERE idx = 2"), 1);
    /* Two more sessions complete batch 2 = max_iterations: converged, no more sessions. */
    for (int i = 0; i < 2; i++) {
        char w[8];
        snprintf(w, sizeof w, "Q%d", i);
        o = play(fx, w, 1, &now, NULL);
        free(o);
    }
    /* The last batch is complete: no new session even before the scheduler
     * has run the final step (a final fit may take minutes). */
    assert_int_equal(store_batch_state(fx->store, &st, &err), 0);
    assert_true(st.last_complete);
    assert_false(st.converged);
    SessionStart early = {.worker_id = "EARLY"};
    json_t *r = NULL;
    assert_int_equal(store_session_start(fx->store, &early, now, &r, &err), ERR_FINISHED);
    assert_null(r);
    assert_int_equal(batch_advance(fx->store, fx->cfg, &sel, &err), 1);
    assert_int_equal(store_batch_state(fx->store, &st, &err), 0);
    assert_true(st.converged);
    assert_int_equal(st.n_complete, 2);
    SessionStart late = {.worker_id = "LATE"};
    assert_int_equal(store_session_start(fx->store, &late, now, &r, &err), ERR_FINISHED);
    /* The selector saw every accepted test response as (pair, odd) records. */
    Triplet *resp;
    int n_resp, n_asked;
    int(*asked)[3];
    assert_int_equal(store_selector_input(fx->store, &resp, &n_resp, &asked, &n_asked, &err), 0);
    assert_int_equal(n_resp, 5 * 3);
    assert_int_equal(n_asked, 8);
    for (int i = 0; i < n_resp; i++) {
        assert_int_equal(resp[i].kind, TRIPLET_ODD);
        /* consistent players choose the two smallest: the odd one is the largest */
        assert_true(resp[i].k > resp[i].i && resp[i].k > resp[i].j);
    }
    free(resp);
    free(asked);
    selector_destroy(&sel);
}

static void status_participants_and_reopen(void **state)
{
    Fx *fx = *state;
    int64_t now = T0;
    char *o = play(fx, "S1", 1, &now, NULL);
    free(o);
    char *token = start(fx, "S2", now);
    char id[32], phase[16];
    int shown[3];
    get_trial(fx, token, now, id, shown, phase);
    json_t *st = NULL, *ps = NULL;
    char *err = NULL;
    assert_int_equal(store_status_json(fx->store, now, &st, &err), 0);
    assert_int_equal(json_integer_value(json_object_get(json_object_get(st, "participants"), "accepted")), 1);
    assert_int_equal(json_integer_value(json_object_get(json_object_get(st, "participants"), "training")), 1);
    assert_int_equal(json_integer_value(json_object_get(json_object_get(st, "batch"), "responses_counted")), 3);
    assert_int_equal(store_participants_json(fx->store, &ps, &err), 0);
    assert_int_equal(json_array_size(json_object_get(ps, "participants")), 2);
    /* Close and reopen: the same status, the session resumes the same trial. */
    store_close(fx->store);
    fx->store = store_open(fx->cfg->database, &err);
    assert_non_null(fx->store);
    assert_int_equal(store_bind_config(fx->store, fx->cfg, &err), 0);
    json_t *st2 = NULL;
    assert_int_equal(store_status_json(fx->store, now, &st2, &err), 0);
    assert_true(json_equal(json_object_get(st, "batches"), json_object_get(st2, "batches")));
    assert_true(json_equal(json_object_get(st, "participants"), json_object_get(st2, "participants")));
    char id2[32];
    int shown2[3];
    get_trial(fx, token, now + 10, id2, shown2, phase);
    assert_string_equal(id, id2);
    assert_memory_equal(shown, shown2, sizeof shown);
    json_decref(st);
    json_decref(st2);
    json_decref(ps);
    free(token);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(migrations_and_schema, setup, teardown),
        cmocka_unit_test_setup_teardown(a_session_from_start_to_acceptance, setup, teardown),
        cmocka_unit_test_setup_teardown(outcomes_flags_and_counters, setup, teardown),
        cmocka_unit_test_setup_teardown(training_failure_blocks_the_experiment, setup, teardown),
        cmocka_unit_test_setup_teardown(assignment_is_fewest_first_and_never_twice, setup, teardown),
        cmocka_unit_test_setup_teardown(batches_complete_and_advance_exactly_once, setup, teardown),
        cmocka_unit_test_setup_teardown(early_start_chooses_ahead_and_commits_at_completion, setup, teardown),
        cmocka_unit_test_setup_teardown(a_short_batch_is_served_from_earlier_batches, setup, teardown),
        cmocka_unit_test_setup_teardown(validation_repeats_triplets_of_a_random_batch, setup, teardown),
        cmocka_unit_test_setup_teardown(anchors_are_triplets_the_fit_predicts_consistent, setup, teardown),
        cmocka_unit_test_setup_teardown(status_participants_and_reopen, setup, teardown),
    };
    return cmocka_run_group_tests_name("store", tests, NULL, NULL);
}
