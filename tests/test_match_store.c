/* test_match_store.c: the matching study's config section, store and
 * exports without HTTP: a temporary database and a config with explicit
 * points (the space is not involved: its points are given), the whole
 * participant protocol, idempotent and conflicting operations, durability
 * across reopening, the Latin-square order, and the dump/CSV/analysis. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "config.h"
#include "match_config.h"
#include "match_export.h"
#include "match_protocol.h"
#include "match_store.h"
#include "store.h"

static char dir[64], path[128];

static void write_file(const char *p, const char *text)
{
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

#define STIMULI                                                                                  \
    "\"stimuli\": [{\"id\": \"s0\", \"image\": \"img/s0.png\"}, {\"id\": \"s1\", \"image\": "     \
    "\"img/s1.png\"}, {\"id\": \"s2\", \"image\": \"img/s2.png\"}]"
#define BASE "\"database\": \"exp.db\", \"static_dir\": \"static\", " STIMULI
#define MATCHING                                                                                 \
    "\"kind\": \"matching\", \"matching\": {\"intro_min_ms\": 1000, "                             \
    "\"training\": {\"start\": [0, 0], \"target\": [0.5, 0.5]}, "                                 \
    "\"tasks\": [{\"id\": \"shape\", \"prompt\": \"Match the highlight.\", \"start\": [0, 0], "   \
    "\"target\": [1, -1]}, {\"id\": \"glass\", \"target\": \"s2\"}]}"

typedef struct {
    Config *cfg;
    Store *store;
    MatchPlan *plan;
    MatchStore *m;
} Fx;

static int stim_point(void *ctx, int stimulus, double *out)
{
    (void)ctx;
    out[0] = stimulus;
    out[1] = -stimulus;
    return 0;
}

static const double centre[2] = {0.25, -0.25};

static int open_all(Fx *fx)
{
    char *err = NULL;
    if (!fx->cfg && !(fx->cfg = config_load(path, &err)))
        fail_msg("%s", err);
    fx->store = store_open(fx->cfg->database, &err);
    if (!fx->store || store_bind_config(fx->store, fx->cfg, &err) < 0)
        fail_msg("%s", err);
    if (!fx->plan &&
        !(fx->plan = match_plan_new(fx->cfg->matching, 2, centre, stim_point, NULL, &err)))
        fail_msg("%s", err);
    if (!(fx->m = match_store_open(fx->store, fx->cfg, fx->plan, &err)))
        fail_msg("%s", err);
    return 0;
}

static void close_store(Fx *fx)
{
    match_store_close(fx->m);
    store_close(fx->store);
    fx->m = NULL;
    fx->store = NULL;
}

static int setup(void **state)
{
    snprintf(dir, sizeof dir, "/tmp/triad_match_XXXXXX");
    if (!mkdtemp(dir))
        return -1;
    char p[160];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    snprintf(p, sizeof p, "%s/static/img", dir);
    mkdir(p, 0700);
    for (int i = 0; i < 3; i++) {
        snprintf(p, sizeof p, "%s/static/img/s%d.png", dir, i);
        write_file(p, "png");
    }
    snprintf(path, sizeof path, "%s/exp.json", dir);
    write_file(path, "{" BASE ", " MATCHING "}");
    Fx *fx = calloc(1, sizeof *fx);
    *state = fx;
    return open_all(fx);
}

static int teardown(void **state)
{
    Fx *fx = *state;
    close_store(fx);
    match_plan_free(fx->plan);
    config_free(fx->cfg);
    free(fx);
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* ---- config ---- */

static char *cfg_error(const char *text)
{
    char p[160];
    snprintf(p, sizeof p, "%s/bad.json", dir);
    write_file(p, text);
    char *err = NULL;
    Config *cfg = config_load(p, &err);
    config_free(cfg);
    return cfg ? NULL : err;
}

static void expect_cfg_error(const char *text, const char *words)
{
    char *err = cfg_error(text);
    if (!err)
        fail_msg("config loaded but should fail: %s", text);
    if (!strstr(err, "bad.json") || !strstr(err, words))
        fail_msg("error lacks the file or '%s': %s", words, err);
    free(err);
}

static void config_section(void **state)
{
    Fx *fx = *state;
    const MatchConfig *mc = fx->cfg->matching;
    assert_string_equal(fx->cfg->kind, "matching");
    assert_non_null(mc);
    assert_int_equal(mc->n_conditions, 2);
    assert_int_equal(mc->conditions[0], MATCH_GRID_SLIDERS);
    assert_int_equal(mc->conditions[1], MATCH_SLIDERS);
    assert_int_equal(mc->n_tasks, 2);
    assert_int_equal(mc->tasks[1].target.stimulus, 2);
    assert_int_equal(mc->intro_min_ms, 1000);
    assert_int_equal(match_config_point_dims(mc), 2);
    /* a matching study needs no triplet sampling: 3 stimuli are fine */
    expect_cfg_error("{" BASE ", \"kind\": \"matching\"}", "needs a matching section");
    expect_cfg_error("{" BASE ", \"matching\": {}}", "only with");
    expect_cfg_error("{" BASE ", \"kind\": \"pairs\"}", "kind");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"conditions\": [\"ggx\"], "
                     "\"training\": {\"target\": \"s0\"}, \"tasks\": [{\"id\": \"a\", \"target\": \"s1\"}]}}",
                     "GGX");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"training\": {\"target\": "
                     "\"s0\"}, \"tasks\": [{\"id\": \"a\", \"target\": \"nope\"}]}}",
                     "matching.tasks[0].target");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"training\": {\"target\": "
                     "[1, 2]}, \"tasks\": [{\"id\": \"a\", \"target\": [1, 2, 3]}]}}",
                     "same 2 coordinates");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"training\": {\"target\": "
                     "\"s0\"}, \"tasks\": [{\"id\": \"a\", \"target\": \"s1\"}, {\"id\": \"a\", "
                     "\"target\": \"s2\"}]}}",
                     "duplicate task id");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"tasks\": [{\"id\": "
                     "\"a\", \"target\": \"s1\"}]}}",
                     "training");
    expect_cfg_error("{" BASE ", \"kind\": \"matching\", \"matching\": {\"training\": {\"target\": "
                     "\"s0\"}, \"tasks\": [{\"id\": \"a\", \"target\": \"s1\", \"colour\": 1}]}}",
                     "unknown key");
    /* the plan resolves stimuli through the space and no start to the centre */
    assert_float_equal(fx->plan->task_target[1][0], 2, 0);
    assert_float_equal(fx->plan->task_target[1][1], -2, 0);
    assert_float_equal(fx->plan->task_start[1][0], 0.25, 0);
    char *err = NULL;
    assert_null(match_plan_new(mc, 3, centre, stim_point, NULL, &err)); /* points have 2 */
    assert_non_null(strstr(err, "3 dimensions"));
    free(err);
}

/* ---- the protocol ---- */

static json_t *start(Fx *fx, const char *worker, const char *assignment)
{
    SessionStart in = {worker, assignment, "HIT", NULL, "test", NULL};
    json_t *reply = NULL;
    char *err = NULL;
    ErrCode code = match_session_start(fx->m, &in, 1000000, &reply, &err);
    if (code != ERR_NONE)
        fail_msg("start: %d %s", code, err ? err : "");
    return reply;
}

static json_t *state_of(Fx *fx, const char *tok, int64_t now)
{
    json_t *j = NULL;
    char *err = NULL;
    if (match_session_state(fx->m, tok, now, &j, &err) != ERR_NONE)
        fail_msg("state: %s", err ? err : "");
    return j;
}

static ErrCode op(Fx *fx, const char *tok, const char *trial, int seq, const char *type, double x0,
                  double x1, int64_t now, char **err)
{
    double pt[2] = {x0, x1};
    MatchOpIn o = {seq, match_op_from_name(type), pt, 2, strcmp(type, "grid") && strcmp(type, "slider") ? -1 : 0,
                   !strcmp(type, "grid") ? 3 : -1, !strcmp(type, "grid") ? 0.125 : NAN,
                   (double)now + 0.5};
    json_t *j = NULL;
    ErrCode c = match_session_ops(fx->m, tok, trial, &o, 1, now, &j, err);
    json_decref(j);
    return c;
}

static void full_protocol(void **state)
{
    Fx *fx = *state;
    json_t *s = start(fx, "W1", "A1");
    char tok[64];
    snprintf(tok, sizeof tok, "%s", json_string_value(json_object_get(s, "session")));
    assert_string_equal(json_string_value(json_object_get(s, "phase")), "intro");
    json_decref(s);
    /* the same worker and assignment resume; another assignment is a repeat */
    s = start(fx, "W1", "A1");
    assert_true(json_is_true(json_object_get(s, "resumed")));
    json_decref(s);
    SessionStart again = {"W1", "A2", NULL, NULL, NULL, NULL};
    json_t *j = NULL;
    char *err = NULL;
    assert_int_equal(match_session_start(fx->m, &again, 1000001, &j, &err), ERR_REPEAT_WORKER);
    /* the introduction cannot be skipped */
    assert_int_equal(match_session_intro(fx->m, tok, 1000500, &j, &err), ERR_TOO_EARLY);
    assert_non_null(strstr(err, "500 ms left"));
    free(err), err = NULL;
    assert_int_equal(op(fx, tok, "0000", 0, "grid", 0, 0, 1000600, &err), ERR_UNKNOWN_TRIAL);
    assert_int_equal(match_session_intro(fx->m, tok, 1001000, &j, &err), ERR_NONE);
    assert_string_equal(json_string_value(json_object_get(j, "phase")), "training");
    json_t *tr = json_object_get(j, "trial");
    assert_string_equal(json_string_value(json_object_get(tr, "kind")), "training");
    assert_int_equal(json_integer_value(json_object_get(tr, "condition")), 1);
    char trial[32];
    snprintf(trial, sizeof trial, "%s", json_string_value(json_object_get(tr, "id")));
    json_decref(j);
    /* operations: in order, retried ones acknowledged, conflicting ones refused */
    assert_int_equal(op(fx, tok, trial, 0, "grid", 0.1, 0, 1002000, &err), ERR_NONE);
    assert_int_equal(op(fx, tok, trial, 0, "grid", 0.1, 0, 1002000, &err), ERR_NONE); /* retry */
    assert_int_equal(op(fx, tok, trial, 0, "slider", 0.1, 0, 1002000, &err), ERR_ALREADY_ANSWERED);
    free(err), err = NULL;
    assert_int_equal(op(fx, tok, trial, 2, "undo", 0, 0, 1002100, &err), ERR_BAD_REQUEST); /* gap */
    assert_non_null(strstr(err, "gap"));
    free(err), err = NULL;
    assert_int_equal(op(fx, tok, trial, 1, "slider", 0.4, 0.5, 1003000, &err), ERR_NONE);
    /* the final point must be the acknowledged one */
    double wrong[2] = {9, 9}, right[2] = {0.4, 0.5};
    assert_int_equal(match_session_finish(fx->m, tok, trial, wrong, 2, 5, 1004000, &j, &err),
                     ERR_BAD_REQUEST);
    free(err), err = NULL;
    assert_int_equal(match_session_finish(fx->m, tok, trial, right, 2, 5, 1004000, &j, &err), ERR_NONE);
    assert_string_equal(json_string_value(json_object_get(j, "phase")), "tasks");
    json_decref(j);
    /* a repeated finish returns the state and changes nothing */
    assert_int_equal(match_session_finish(fx->m, tok, trial, NULL, 0, NAN, 1004500, &j, &err), ERR_NONE);
    json_decref(j);
    assert_int_equal(op(fx, tok, trial, 2, "undo", 0.1, 0, 1004600, &err), ERR_NOT_CURRENT);
    free(err), err = NULL;
    /* the four task trials: 2 tasks x 2 conditions, each once */
    int seen[2][4] = {{0}};
    for (int k = 0; k < 4; k++) {
        j = state_of(fx, tok, 1005000 + k * 1000);
        tr = json_object_get(j, "trial");
        assert_non_null(tr);
        int ti = strcmp(json_string_value(json_object_get(tr, "task")), "shape") ? 1 : 0;
        int c = (int)json_integer_value(json_object_get(tr, "condition"));
        seen[ti][c]++;
        snprintf(trial, sizeof trial, "%s", json_string_value(json_object_get(tr, "id")));
        /* rating before the review is refused */
        json_t *j2 = NULL;
        assert_int_equal(match_session_rate(fx->m, tok, trial, 3, 1005100, &j2, &err), ERR_NOT_CURRENT);
        free(err), err = NULL;
        double tx = ti ? 2 : 1, ty = ti ? -2 : -1;
        assert_int_equal(op(fx, tok, trial, 0, "grid", tx * 0.5, ty * 0.5, 1005200 + k * 1000, &err), ERR_NONE);
        assert_int_equal(op(fx, tok, trial, 1, "slider", tx + (c == 3 ? 0.3 : 0.1), ty, 1005400 + k * 1000, &err), ERR_NONE);
        assert_int_equal(op(fx, tok, trial, 2, "undo", tx * 0.5, ty * 0.5, 1005500 + k * 1000, &err), ERR_NONE);
        assert_int_equal(op(fx, tok, trial, 3, "redo", tx + (c == 3 ? 0.3 : 0.1), ty, 1005600 + k * 1000, &err), ERR_NONE);
        assert_int_equal(match_session_finish(fx->m, tok, trial, NULL, 0, NAN, 1005900 + k * 1000, &j2, &err), ERR_NONE);
        json_decref(j2);
        json_decref(j);
    }
    assert_int_equal(seen[0][1] + seen[0][3] + seen[1][1] + seen[1][3], 4);
    assert_true(seen[0][1] == 1 && seen[0][3] == 1 && seen[1][1] == 1 && seen[1][3] == 1);
    /* every acknowledged operation survives closing and reopening */
    close_store(fx);
    open_all(fx);
    j = state_of(fx, tok, 1010000);
    assert_string_equal(json_string_value(json_object_get(j, "phase")), "review");
    json_t *items = json_object_get(j, "review");
    assert_int_equal(json_array_size(items), 4); /* the training trial is not rated */
    char ids[4][32];
    for (int k = 0; k < 4; k++)
        snprintf(ids[k], sizeof ids[k], "%s", json_string_value(json_object_get(json_array_get(items, (size_t)k), "id")));
    json_decref(j);
    json_t *j2 = NULL;
    assert_int_equal(match_session_rate(fx->m, tok, ids[0], 4, 1010100, &j2, &err), ERR_NONE);
    json_decref(j2);
    assert_int_equal(match_session_rate(fx->m, tok, ids[0], 4, 1010150, &j2, &err), ERR_NONE);
    json_decref(j2);
    assert_int_equal(match_session_rate(fx->m, tok, ids[0], 2, 1010200, &j2, &err), ERR_ALREADY_ANSWERED);
    free(err), err = NULL;
    for (int k = 1; k < 4; k++) {
        assert_int_equal(match_session_rate(fx->m, tok, ids[k], k + 1, 1010300, &j2, &err), ERR_NONE);
        if (k < 3)
            json_decref(j2);
    }
    assert_string_equal(json_string_value(json_object_get(j2, "phase")), "done");
    assert_string_equal(json_string_value(json_object_get(j2, "outcome")), "accepted");
    assert_true(json_is_string(json_object_get(j2, "completion_code")));
    json_decref(j2);
    /* the dump holds every operation; the exports reproduce them */
    json_t *dump = NULL;
    assert_int_equal(match_store_dump(fx->m, &dump, &err), 0);
    json_t *trials = json_object_get(dump, "trials");
    assert_int_equal(json_array_size(trials), 5);
    json_t *t0 = json_array_get(trials, 0);
    assert_string_equal(json_string_value(json_object_get(t0, "kind")), "training");
    assert_int_equal(json_array_size(json_object_get(t0, "ops")), 2);
    assert_int_equal(json_integer_value(json_object_get(t0, "time_ms")), 3000);
    json_t *o1 = json_array_get(json_object_get(t0, "ops"), 1);
    assert_string_equal(json_string_value(json_object_get(o1, "type")), "slider");
    assert_float_equal(json_real_value(json_object_get(o1, "client_ms")), 1003000.5, 0);
    assert_int_equal(json_integer_value(json_object_get(o1, "server_ms")), 1003000);
    char *csv = NULL;
    size_t len = 0;
    assert_int_equal(match_ops_csv(dump, &csv, &len, &err), 0);
    assert_non_null(strstr(csv, "participant,worker_id,trial,idx,kind,task,condition,seq,type,"));
    int lines = 0;
    for (char *p = csv; *p; p++)
        lines += *p == '\n';
    assert_int_equal(lines, 1 + 2 + 4 * 4);
    assert_non_null(strstr(csv, ",1,slider,0,,,1003000.5,1003000,"));
    free(csv);
    MatchMetricSpace sp = {2, NULL, NULL, NULL, NULL, 0};
    json_t *an = NULL;
    assert_int_equal(match_analysis_json(&sp, dump, 1, &an, &err), 0);
    json_t *at = json_object_get(an, "trials");
    assert_int_equal(json_array_size(at), 4);
    size_t i;
    json_t *t;
    json_array_foreach(at, i, t) {
        int c = (int)json_integer_value(json_object_get(t, "condition"));
        assert_float_equal(json_real_value(json_object_get(t, "space_dist")), c == 3 ? 0.3 : 0.1, 1e-12);
        assert_int_equal(json_integer_value(json_object_get(t, "n_grid")), 1);
        assert_int_equal(json_integer_value(json_object_get(t, "n_undo")), 1);
        /* a trial starts when the server first sends it (here in the reply
         * that finished the previous one) and ends when it is finished */
        double want = (double)(json_integer_value(json_object_get(t, "finished_at")) -
                               json_integer_value(json_object_get(t, "started_at"))) / 1000;
        assert_float_equal(json_real_value(json_object_get(t, "time_s")), want, 1e-12);
        assert_true(want >= 0.9);
        assert_true(json_is_null(json_object_get(t, "image_mse")));
    }
    json_t *curves = json_object_get(an, "curves");
    assert_int_equal(json_array_size(curves), 4);
    assert_int_equal(json_array_size(json_object_get(json_array_get(curves, 0), "t_s")), 5);
    assert_int_equal(match_trials_csv(an, &csv, &len, &err), 0);
    assert_non_null(strstr(csv, "participant,worker_id,session,outcome,id,"));
    free(csv);
    json_decref(an);
    json_decref(dump);
    assert_null(err);
}

static void latin_order_by_participant(void **state)
{
    Fx *fx = *state;
    /* participants 1.. get successive rows of the 4-cell square: the first
     * cells of four participants are all different */
    int first[4];
    for (int p = 0; p < 4; p++) {
        char w[16];
        snprintf(w, sizeof w, "L%d", p);
        json_t *s = start(fx, w, NULL);
        char tok[64];
        snprintf(tok, sizeof tok, "%s", json_string_value(json_object_get(s, "session")));
        json_decref(s);
        json_t *j = NULL;
        char *err = NULL;
        assert_int_equal(match_session_intro(fx->m, tok, 1000000 + 1000, &j, &err), ERR_NONE);
        const char *trial = json_string_value(json_object_get(json_object_get(j, "trial"), "id"));
        json_t *j2 = NULL;
        assert_int_equal(match_session_finish(fx->m, tok, trial, NULL, 0, NAN, 1002000, &j2, &err), ERR_NONE);
        json_t *tr = json_object_get(j2, "trial");
        int ti = strcmp(json_string_value(json_object_get(tr, "task")), "shape") ? 1 : 0;
        first[p] = ti * 2 + (json_integer_value(json_object_get(tr, "condition")) == 3);
        json_decref(j);
        json_decref(j2);
    }
    for (int a = 0; a < 4; a++)
        for (int b = a + 1; b < 4; b++)
            assert_int_not_equal(first[a], first[b]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(config_section, setup, teardown),
        cmocka_unit_test_setup_teardown(full_protocol, setup, teardown),
        cmocka_unit_test_setup_teardown(latin_order_by_participant, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
