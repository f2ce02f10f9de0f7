/* test_selector_adaptive.c: the adaptive selector inside the real batch
 * lifecycle (store + batch_advance), played through the store's participant
 * API with a controlled clock:
 *   - two schedulers racing on one completed batch commit exactly one next
 *     batch (and one fit row);
 *   - a "crash" after the selector computed but before the batch committed
 *     is redone after reopening the store: no duplicate, no lost batch;
 *   - max_iterations ends the experiment with a final embedding stored, at
 *     the cross-validated λ with sampling.final_cv;
 *   - the admin JSON views show the batches and embeddings;
 *   - a step asked ahead of completion stores nothing final and never
 *     falls back. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <pthread.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "batch.h"
#include "selector_random.h"
#include "selector_table.h"
#include "triplet_draw.h"
#include "config.h"
#include "log.h"
#include "png_io.h"
#include "scheduler.h"
#include "selector_adaptive.h"
#include "store.h"
#include "store_embedding.h"
#include "store_wire.h"

#define NSTIM 10

static char dir[256], dbpath[300];
static double truth[NSTIM][2];
static int64_t clock_ms = 1700000000000LL;

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static Config *make_config(void)
{
    char p[400], *err = NULL;
    snprintf(dir, sizeof dir, "/tmp/triad-sel-XXXXXX");
    assert_non_null(mkdtemp(dir));
    snprintf(p, sizeof p, "%s/static", dir);
    assert_int_equal(mkdir(p, 0700), 0);
    Image *im = image_new(1, 1, 1);
    char cfgtxt[8192];
    int k = snprintf(cfgtxt, sizeof cfgtxt,
                     "{\"name\":\"t\",\"listen\":{\"port\":0},\"database\":\"exp.db\",\"static_dir\":\"static\","
                     "\"stimuli\":[");
    for (int i = 0; i < NSTIM; i++) {
        snprintf(p, sizeof p, "%s/static/s%d.png", dir, i);
        assert_int_equal(png_write(p, im, &err), 0);
        k += snprintf(cfgtxt + k, sizeof cfgtxt - (size_t)k, "%s{\"id\":\"s%d\",\"image\":\"s%d.png\"}",
                      i ? "," : "", i, i);
        truth[i][0] = cos(2.4 * i) * (1 + 0.3 * i);
        truth[i][1] = sin(2.4 * i) * (1 + 0.3 * i);
    }
    image_free(im);
    snprintf(cfgtxt + k, sizeof cfgtxt - (size_t)k,
             "],\"training\":[{\"stimuli\":[\"s0\",\"s0\",\"s1\"],\"pair\":[0,1]},"
             "{\"stimuli\":[\"s2\",\"s3\",\"s3\"],\"pair\":[1,2]}],"
             "\"protocol\":{\"delay_ms\":0,\"training_trials\":2,\"training_max_errors\":0,"
             "\"test_trials\":6,\"validation_trials\":1,\"validation_min_consistency\":0.5},"
             "\"sampling\":{\"selector\":\"adaptive\",\"batch_size\":12,\"responses_per_triplet\":1,"
             "\"max_iterations\":4,\"min_mean_info_gain\":0,\"lambda\":2,\"lambda_power\":0,\"seed\":9,\"final_cv\":true}}");
    snprintf(p, sizeof p, "%s/config.json", dir);
    write_file(p, cfgtxt);
    snprintf(dbpath, sizeof dbpath, "%s/exp.db", dir);
    Config *cfg = config_load(p, &err);
    if (!cfg)
        fail_msg("config: %s", err);
    return cfg;
}

static Store *open_store(const Config *cfg)
{
    char *err = NULL;
    Store *s = store_open(dbpath, &err);
    if (!s)
        fail_msg("store: %s", err);
    assert_int_equal(store_bind_config(s, cfg, &err), 0);
    return s;
}

static double d2(int a, int b)
{
    return (truth[a][0] - truth[b][0]) * (truth[a][0] - truth[b][0]) +
           (truth[a][1] - truth[b][1]) * (truth[a][1] - truth[b][1]);
}

/* Plays one session through the store with answers from the planted truth. */
static void play(Store *s, int worker)
{
    char wid[32], *err = NULL;
    snprintf(wid, sizeof wid, "w%d", worker);
    SessionStart in = {.worker_id = wid};
    json_t *rep = NULL;
    assert_int_equal(store_session_start(s, &in, clock_ms, &rep, &err), ERR_NONE);
    char token[128];
    snprintf(token, sizeof token, "%s", json_string_value(json_object_get(rep, "session")));
    json_decref(rep);
    for (int step = 0; step < 100; step++) {
        clock_ms += 10;
        assert_int_equal(store_session_trial(s, token, clock_ms, &rep, &(int){0}, &err), ERR_NONE);
        if (!strcmp(json_string_value(json_object_get(rep, "state")), "done")) {
            assert_string_equal(json_string_value(json_object_get(rep, "outcome")), "accepted");
            json_decref(rep);
            return;
        }
        json_t *t = json_object_get(rep, "trial");
        /* What the trial shows: the admin-side lookup (image URLs are opaque). */
        WireTrial wt;
        assert_int_equal(store_wire_trial(s, token, json_string_value(json_object_get(t, "id")), &wt,
                                          &err), ERR_NONE);
        int ids[3] = {wt.shown[0], wt.shown[1], wt.shown[2]};
        static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
        int best = 0;
        for (int q = 1; q < 3; q++)
            if (d2(ids[pairs[q][0]], ids[pairs[q][1]]) < d2(ids[pairs[best][0]], ids[pairs[best][1]]))
                best = q;
        char tid[128];
        snprintf(tid, sizeof tid, "%s", json_string_value(json_object_get(t, "id")));
        json_decref(rep);
        clock_ms += 10;
        int done = 0;
        assert_int_equal(store_session_answer(s, token, tid, pairs[best][0], pairs[best][1], 10,
                                              clock_ms, &rep, &done, &err),
                         ERR_NONE);
        json_decref(rep);
    }
    fail_msg("session did not end");
}

/* Plays sessions until the current batch is complete. */
static void complete_batch(Store *s, int *worker)
{
    BatchState st;
    for (int k = 0; k < 20; k++) {
        assert_int_equal(store_batch_state(s, &st, NULL), 0);
        if (st.last_complete)
            return;
        play(s, (*worker)++);
    }
    fail_msg("batch did not complete");
}

static int count(const char *sql)
{
    sqlite3 *db;
    assert_int_equal(sqlite3_open(dbpath, &db), SQLITE_OK);
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    int v = sqlite3_column_int(q, 0);
    sqlite3_finalize(q);
    sqlite3_close(db);
    return v;
}

typedef struct {
    Store *s;
    const Config *cfg;
    Selector sel;
    int result;
} Racer;

static void *race(void *arg)
{
    Racer *r = arg;
    char *err = NULL;
    r->result = batch_advance(r->s, r->cfg, &r->sel, &err);
    free(err);
    return NULL;
}

static void lifecycle(void **state)
{
    (void)state;
    char *err = NULL;
    Config *cfg = make_config();
    Store *s = open_store(cfg);
    assert_int_equal(batch_ensure_first(s, cfg, &err), 0);
    int worker = 0;
    complete_batch(s, &worker);

    /* Two schedulers race on the completed batch 1. */
    Racer r[2] = {{s, cfg, {0}, 0}, {s, cfg, {0}, 0}};
    pthread_t th[2];
    for (int k = 0; k < 2; k++) {
        assert_int_equal(selector_create("adaptive", cfg, &r[k].sel, &err), 0);
        pthread_create(&th[k], NULL, race, &r[k]);
    }
    for (int k = 0; k < 2; k++)
        pthread_join(th[k], NULL);
    assert_int_equal(r[0].result + r[1].result, 1); /* one committed, one found nothing to do */
    assert_int_equal(count("SELECT count(*) FROM batches"), 2);
    assert_int_equal(count("SELECT count(*) FROM batches WHERE idx = 2 AND selector = 'adaptive'"), 1);
    assert_int_equal(count("SELECT count(*) FROM embeddings WHERE kind = 'batch' AND batch = 2"), 1);
    assert_int_equal(count("SELECT count(*) FROM batch_triplets WHERE batch = 2 AND score > 0"), 12);
    /* No triplet of batch 2 was in batch 1. */
    assert_int_equal(count("SELECT count(*) FROM batch_triplets x JOIN batch_triplets y"
                           " ON x.a = y.a AND x.b = y.b AND x.c = y.c AND x.batch < y.batch"), 0);
    selector_destroy(&r[1].sel);

    /* Batch 2 completes; the selector computes batch 3, then the process
     * "dies" before the commit: the output is dropped, the store closed. */
    complete_batch(s, &worker);
    Triplet *resp = NULL;
    int(*asked)[3] = NULL;
    int nr = 0, na = 0;
    assert_int_equal(store_selector_input(s, &resp, &nr, &asked, &na, &err), 0);
    SelectorInput in = {.cfg = cfg, .n_stimuli = NSTIM, .batch_index = 3, .batch_size = 12,
                        .responses = resp, .n_responses = nr, .asked = (const int(*)[3])asked,
                        .n_asked = na, .seed = 77, .store = s};
    SelectorOutput out = {0};
    assert_int_equal(r[0].sel.next_batch(r[0].sel.ctx, &in, &out, &err), 0);
    assert_int_equal(out.n, 12);
    selector_output_clear(&out);
    free(resp);
    free(asked);
    selector_destroy(&r[0].sel);
    store_close(s);
    assert_int_equal(count("SELECT count(*) FROM batches"), 2);
    assert_int_equal(count("SELECT count(*) FROM embeddings WHERE batch = 3"), 1);

    /* Restart: the step is redone, batch 3 committed once, its fit row replaced. */
    s = open_store(cfg);
    Selector sel;
    assert_int_equal(selector_create("adaptive", cfg, &sel, &err), 0);
    assert_int_equal(batch_advance(s, cfg, &sel, &err), 1);
    assert_int_equal(batch_advance(s, cfg, &sel, &err), 0); /* nothing more to do */
    assert_int_equal(count("SELECT count(*) FROM batches"), 3);
    assert_int_equal(count("SELECT count(*) FROM embeddings WHERE batch = 3"), 1);
    assert_int_equal(count("SELECT count(DISTINCT a || ',' || b || ',' || c) FROM batch_triplets"),
                     count("SELECT count(*) FROM batch_triplets"));

    /* Batches 3 and 4; max_iterations = 4 ends it with a final embedding. */
    complete_batch(s, &worker);
    assert_int_equal(batch_advance(s, cfg, &sel, &err), 1);
    complete_batch(s, &worker);
    assert_int_equal(batch_advance(s, cfg, &sel, &err), 1);
    assert_int_equal(batch_advance(s, cfg, &sel, &err), 0);
    assert_int_equal(count("SELECT count(*) FROM batches"), 4);
    assert_int_equal(count("SELECT count(*) FROM experiment WHERE state = 'converged'"), 1);
    assert_int_equal(count("SELECT count(*) FROM embeddings WHERE kind = 'final' AND batch = 4"), 1);
    assert_int_equal(count("SELECT responses FROM embeddings WHERE kind = 'final'"),
                     count("SELECT sum(n_accepted) FROM batch_triplets"));

    /* The admin views. */
    json_t *bj = NULL, *ej = NULL;
    assert_int_equal(store_batches_json(s, 1, &bj, &err), 0);
    json_t *list = json_object_get(bj, "batches");
    assert_int_equal(json_array_size(list), 4);
    json_t *b2 = json_array_get(list, 1);
    assert_string_equal(json_string_value(json_object_get(b2, "selector")), "adaptive");
    assert_true(json_number_value(json_object_get(b2, "mean_info_gain")) > 0);
    json_t *emb = json_object_get(b2, "embedding");
    assert_non_null(json_object_get(emb, "K"));
    assert_int_equal(json_object_size(json_object_get(emb, "coordinates")), NSTIM);
    assert_non_null(json_object_get(json_object_get(emb, "metrics"), "durations_ms"));
    assert_true(json_is_null(json_object_get(json_array_get(list, 0), "embedding"))); /* random */
    assert_int_equal(store_embedding_json(s, &ej, &err), 0);
    assert_string_equal(json_string_value(json_object_get(ej, "experiment_state")), "converged");
    json_t *fin = json_object_get(ej, "final");
    assert_string_equal(json_string_value(json_object_get(fin, "kind")), "final");
    /* final_cv: the λ curves are stored with the final fit, made at the best λ. */
    json_t *cv = json_object_get(json_object_get(fin, "metrics"), "cv");
    assert_non_null(cv);
    assert_int_equal(json_array_size(json_object_get(cv, "lambda")), 101);
    double best = json_number_value(json_object_get(cv, "best_lambda"));
    assert_true(fabs(json_number_value(json_object_get(fin, "lambda")) - best) < 1e-12);
    assert_true(fabs(json_number_value(json_object_get(cv, "lambda_configured")) - 2) < 1e-12);
    double var = 0;
    json_t *ve = json_object_get(fin, "variance_explained");
    for (size_t k = 0; k < json_array_size(ve); k++)
        var += json_number_value(json_array_get(ve, k));
    assert_true(fabs(var - 1) < 1e-9);
    json_decref(bj);
    json_decref(ej);

    selector_destroy(&sel);
    store_close(s);
    config_free(cfg);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

/* a step asked ahead (SelectorInput.early, the scheduler's
 * early start): one that would converge only says so and stores nothing
 * final; one that fails returns the error instead of a random fallback. */
static void asked_ahead(void **state)
{
    (void)state;
    char *err = NULL;
    Config *cfg = make_config();
    cfg->sampling.final_cv = 0;
    Store *s = open_store(cfg);
    assert_int_equal(batch_ensure_first(s, cfg, &err), 0);
    int worker = 0;
    complete_batch(s, &worker);
    Triplet *resp = NULL;
    int(*asked)[3] = NULL;
    int nr = 0, na = 0;
    assert_int_equal(store_selector_input(s, &resp, &nr, &asked, &na, &err), 0);
    SelectorInput in = {.cfg = cfg, .n_stimuli = NSTIM, .batch_index = 2, .batch_size = 12,
                        .responses = resp, .n_responses = nr, .asked = (const int(*)[3])asked,
                        .n_asked = na, .seed = 77, .store = s, .early = 1};
    Selector sel;
    SelectorOutput out = {0};
    /* A λ so large that K = 0 (no fit stored yet to start from): ahead, an
     * error; at completion, a random fallback. */
    cfg->sampling.lambda = 1e9;
    assert_int_equal(selector_create("adaptive", cfg, &sel, &err), 0);
    assert_int_equal(sel.next_batch(sel.ctx, &in, &out, &err), -1);
    assert_non_null(strstr(err, "K is zero"));
    free(err);
    err = NULL;
    assert_null(out.fallback);
    in.early = 0;
    assert_int_equal(sel.next_batch(sel.ctx, &in, &out, &err), 0);
    assert_non_null(out.fallback);
    assert_string_equal(out.selector, "random");
    selector_output_clear(&out);
    selector_destroy(&sel);
    /* Every step would converge: ahead it only says so, at completion it
     * stores the final fit. */
    cfg->sampling.lambda = 2;
    cfg->sampling.min_mean_info_gain = 1e9;
    assert_int_equal(selector_create("adaptive", cfg, &sel, &err), 0);
    in.early = 1;
    assert_int_equal(sel.next_batch(sel.ctx, &in, &out, &err), 0);
    assert_true(out.converged);
    selector_output_clear(&out);
    assert_int_equal(count("SELECT count(*) FROM embeddings"), 0);
    in.early = 0;
    assert_int_equal(sel.next_batch(sel.ctx, &in, &out, &err), 0);
    assert_true(out.converged);
    selector_output_clear(&out);
    assert_int_equal(count("SELECT count(*) FROM embeddings WHERE kind = 'final' AND batch = 1"), 1);
    selector_destroy(&sel);
    free(resp);
    free(asked);
    store_close(s);
    config_free(cfg);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

int main(void)
{
    log_level = LOG_WARN;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(lifecycle),
        cmocka_unit_test(asked_ahead),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
