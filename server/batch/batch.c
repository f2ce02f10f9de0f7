/* batch.c: the batch lifecycle (see batch.h). */
#include "batch.h"

#include <jansson.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "log.h"
#include "triplet_draw.h"
#include "util.h"

static uint64_t batch_seed(uint64_t seed, int index)
{
    return seed ^ ((uint64_t)index * 0xd1b54a32d192ed03ULL);
}

int batch_ensure_first(Store *store, const Config *cfg, char **errmsg)
{
    BatchState st;
    if (store_batch_state(store, &st, errmsg) < 0)
        return -1;
    if (st.n_batches > 0)
        return 0;
    int(*tri)[3] = malloc(((size_t)cfg->sampling.batch_size + 1) * sizeof *tri);
    if (!tri) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    int n = triplets_draw(batch_seed(st.seed, 1), cfg->n_stimuli, cfg->sampling.batch_size, NULL,
                          0, tri);
    int rc = n > 0 ? store_batch_commit(store, 1, "random", (const int(*)[3])tri, NULL, n, NULL,
                                        NULL, now_ms(), errmsg)
                   : -1;
    if (n <= 0)
        set_err(errmsg, "cannot draw batch 1");
    free(tri);
    return rc < 0 ? -1 : 0;
}

/* The next batch, chosen ahead while the current one was still collecting
 * (sampling.early_start), kept in memory until the current one completes. */
struct BatchAhead {
    int index;         /* the batch it is for; 0 = nothing tried yet */
    int ready;         /* out holds a batch to commit (else the early try gave none) */
    SelectorOutput out;
    double share;      /* the previous batch's share of responses in when it started */
    int64_t ready_ms;  /* when it was ready */
    /* Kept across batches, for the just-in-time start: */
    int seen_index;    /* the active batch when first seen, then at seen_ms with seen_share in */
    int64_t seen_ms;
    double seen_share;
    double step_s[2];  /* wall seconds of the last two selector steps (0: none yet) */
    int waiting;       /* sessions under way the final step waits for (last logged) */
};

/* Forgets the prepared batch (keeps what the timing rule learnt). */
static void prepared_clear(BatchAhead *p)
{
    selector_output_clear(&p->out);
    p->index = p->ready = 0;
    p->share = 0;
    p->ready_ms = 0;
}

/* A step took wall_s: remember it for the next start time. */
static void note_step(BatchAhead *p, double wall_s)
{
    if (!p)
        return;
    p->step_s[1] = p->step_s[0];
    p->step_s[0] = wall_s;
}

BatchAhead *batch_ahead_new(void)
{
    return calloc(1, sizeof(BatchAhead));
}

void batch_ahead_free(BatchAhead *p)
{
    if (!p)
        return;
    prepared_clear(p);
    free(p);
}

static double thread_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Adds the scheduler's record to out->metrics_json (a JSON object, or none):
 * "schedule": {early, batch_share, step_wall_ms, step_cpu_ms}; the commit
 * adds ready_before_complete_ms.  Leaves it unchanged if out of memory. */
static void note_schedule(SelectorOutput *out, int early, double share, double wall_s,
                          double cpu_s)
{
    json_t *m = out->metrics_json ? json_loads(out->metrics_json, 0, NULL) : json_object();
    if (!json_is_object(m)) {
        json_decref(m);
        return;
    }
    json_object_set_new(m, "schedule",
                        json_pack("{s:b, s:f, s:f, s:f}", "early", early, "batch_share", share,
                                  "step_wall_ms", wall_s * 1e3, "step_cpu_ms", cpu_s * 1e3));
    char *js = json_dumps(m, JSON_COMPACT);
    json_decref(m);
    if (js) {
        free(out->metrics_json);
        out->metrics_json = js;
    }
}

/* Sets schedule.ready_before_complete_ms (negative: ready after the previous
 * batch completed, i.e. the turnaround) in out->metrics_json. */
static void note_lead(SelectorOutput *out, int64_t lead_ms)
{
    json_t *m = out->metrics_json ? json_loads(out->metrics_json, 0, NULL) : NULL;
    json_t *sc = json_object_get(m, "schedule");
    if (json_is_object(sc)) {
        json_object_set_new(sc, "ready_before_complete_ms", json_integer(lead_ms));
        char *js = json_dumps(m, JSON_COMPACT);
        if (js) {
            free(out->metrics_json);
            out->metrics_json = js;
        }
    }
    json_decref(m);
}

/* What a selector sees for batch st->last_index + 1: a fresh snapshot of the
 * responses and asked triplets (owned here; snapshot_free releases them). */
typedef struct {
    Triplet *resp;
    int (*asked)[3];
    SelectorInput in;
} Snapshot;

static int snapshot(Store *store, const Config *cfg, const BatchState *st, int early, Snapshot *sn,
                    char **errmsg)
{
    int n_resp = 0, n_asked = 0;
    memset(sn, 0, sizeof *sn);
    if (store_selector_input(store, &sn->resp, &n_resp, &sn->asked, &n_asked, errmsg) < 0)
        return -1;
    sn->in = (SelectorInput){
        .cfg = cfg,
        .n_stimuli = cfg->n_stimuli,
        .batch_index = st->last_index + 1,
        .batch_size = cfg->sampling.batch_size,
        .responses = sn->resp,
        .n_responses = n_resp,
        .asked = (const int(*)[3])sn->asked,
        .n_asked = n_asked,
        .seed = batch_seed(st->seed, st->last_index + 1),
        .store = store,
        .early = early,
    };
    return 0;
}

static void snapshot_free(Snapshot *sn)
{
    free(sn->resp);
    free(sn->asked);
    memset(sn, 0, sizeof *sn);
}

/* Calls the selector for batch st->last_index + 1 on a fresh snapshot, timed
 * (into p, if any), and records the schedule in out's metrics. */
static int choose(Store *store, const Config *cfg, Selector *sel, const BatchState *st, int early,
                  double share, SelectorOutput *out, int *n_resp, BatchAhead *p, char **errmsg)
{
    Snapshot sn;
    if (snapshot(store, cfg, st, early, &sn, errmsg) < 0)
        return -1;
    *n_resp = sn.in.n_responses;
    double w0 = (double)now_ms() / 1e3, c0 = thread_cpu_s();
    int rc = sel->next_batch(sel->ctx, &sn.in, out, errmsg);
    double wall = (double)now_ms() / 1e3 - w0;
    note_step(p, wall);
    if (rc == 0 && !out->converged)
        note_schedule(out, early, share, wall, thread_cpu_s() - c0);
    snapshot_free(&sn);
    return rc;
}

/* What the early start assumes a step takes before it has timed one. */
#define EARLY_FIRST_STEP_S 1.0

/* The early start: once the active batch has sampling.early_start of its
 * responses and is expected to complete within sampling.early_margin times
 * the longer of the last two steps (at the rate its share has grown since the
 * scheduler first saw it), choose the next one now, once per batch.  So a
 * slow crowd's fit misses only the responses of the step's own duration.
 * A try that fails, falls back or would converge is dropped: the batch is
 * then chosen at completion on every response, as without early start. */
static int prepare(Store *store, const Config *cfg, Selector *sel, const BatchState *st,
                   BatchAhead *p, char **errmsg)
{
    double share;
    int64_t completed_at, now;
    if (!p || !(cfg->sampling.early_start > 0) || p->index == st->last_index + 1 ||
        st->n_complete + 1 >= cfg->sampling.max_iterations) /* the next step is the end */
        return 0;
    if (store_batch_progress(store, st->last_index, &share, &completed_at, errmsg) < 0)
        return -1;
    now = now_ms();
    if (p->seen_index != st->last_index) {
        p->seen_index = st->last_index;
        p->seen_ms = now;
        p->seen_share = share;
    }
    if (share < cfg->sampling.early_start)
        return 0;
    double step = p->step_s[0] > p->step_s[1] ? p->step_s[0] : p->step_s[1];
    if (!(step > 0))
        step = EARLY_FIRST_STEP_S; /* no step timed yet (the first, or after a restart) */
    if (cfg->sampling.early_margin > 0 && share < 1) {
        double rate = (share - p->seen_share) / (double)(now - p->seen_ms + 1); /* per ms */
        if (!(rate > 0) || (1 - share) / rate > cfg->sampling.early_margin * step * 1e3)
            return 0; /* not expected to complete soon: more responses for the fit */
    }
    prepared_clear(p);
    p->index = st->last_index + 1;
    p->share = share;
    int n_resp = 0;
    char *err = NULL;
    int64_t t0 = now_ms();
    if (choose(store, cfg, sel, st, 1, share, &p->out, &n_resp, p, &err) < 0 || p->out.converged ||
        p->out.fallback) {
        LOG(LOG_INFO, "batch %d: not prepared early (%s); it is chosen when batch %d completes",
            p->index, err ? err : p->out.converged ? "the selector would converge" : p->out.fallback,
            st->last_index);
        free(err);
        selector_output_clear(&p->out);
        return 1;
    }
    p->ready = 1;
    p->ready_ms = now_ms();
    LOG(LOG_INFO, "batch %d prepared early in %lld ms from %d accepted responses (%.0f%% of batch %d's)",
        p->index, (long long)(p->ready_ms - t0), n_resp, 100 * share, st->last_index);
    return 1;
}

/* How long a session may have been idle and still hold up the final step. */
#define FINAL_WAIT_IDLE_MS 120000

int batch_advance_ahead(Store *store, const Config *cfg, Selector *sel, BatchAhead *p, char **errmsg)
{
    BatchState st;
    SelectorOutput out = {0};
    int n_resp = 0, rc = -1;
    if (store_batch_state(store, &st, errmsg) < 0)
        return -1;
    if (st.converged || st.n_batches == 0)
        return 0;
    if (!st.last_complete)
        return prepare(store, cfg, sel, &st, p, errmsg);
    int finished = st.n_complete >= cfg->sampling.max_iterations;
    if (finished) {
        /* New sessions are refused once the last batch is complete; the
         * sessions still under way are paid, so the final fit waits for them
         * and uses their answers.  Only for those active in the last
         * FINAL_WAIT_IDLE_MS: one idle longer has probably been left (what a
         * late one is served then is counted in status as unused). */
        int flying = 0;
        int64_t idle = (int64_t)cfg->protocol.assignment_timeout_s * 1000;
        if (idle > FINAL_WAIT_IDLE_MS)
            idle = FINAL_WAIT_IDLE_MS;
        if (store_sessions_in_flight(store, now_ms() - idle, &flying, errmsg) < 0)
            return -1;
        if (flying > 0) {
            if (!p || p->waiting != flying)
                LOG(LOG_INFO, "the last batch is complete: the final step waits for %d session%s "
                    "under way, whose answers it will fit", flying, flying == 1 ? "" : "s");
            if (p)
                p->waiting = flying;
            return 0;
        }
    }
    if (finished && !sel->finish) {
        LOG(LOG_INFO, "%d batches complete (max_iterations): the experiment is finished",
            st.n_complete);
        return store_set_converged(store, now_ms(), errmsg) < 0 ? -1 : 1;
    }
    int64_t t0 = now_ms();
    if (finished) {
        /* The selector's final step (e.g. the final embedding), then the end. */
        Snapshot sn;
        if (snapshot(store, cfg, &st, 0, &sn, errmsg) < 0)
            return -1;
        char *ferr = NULL;
        if (sel->finish(sel->ctx, &sn.in, &ferr) < 0)
            LOG(LOG_ERROR, "selector %s: final step: %s", sel->name, ferr ? ferr : "error");
        free(ferr);
        snapshot_free(&sn);
        LOG(LOG_INFO, "%d batches complete (max_iterations): the experiment is finished",
            st.n_complete);
        return store_set_converged(store, now_ms(), errmsg) < 0 ? -1 : 1;
    }
    int early = p && p->ready && p->index == st.last_index + 1;
    /* The completed batch's share of accepted answers (at least half,
     * store_batch.c) and when it completed: the record's figures only. */
    double share = 1.0;
    int64_t completed_at = 0;
    char *err = NULL;
    int progress = store_batch_progress(store, st.last_index, &share, &completed_at, &err);
    free(err);
    if (progress < 0)
        share = 1.0;
    if (early) {
        out = p->out; /* taken */
        memset(&p->out, 0, sizeof p->out);
        if (progress == 0)
            note_lead(&out, completed_at - p->ready_ms);
    } else if (choose(store, cfg, sel, &st, 0, share, &out, &n_resp, p, errmsg) < 0) {
        goto cleanup;
    }
    if (p)
        prepared_clear(p);
    if (out.converged) {
        LOG(LOG_INFO, "selector %s reports convergence after batch %d", sel->name, st.last_index);
        rc = store_set_converged(store, now_ms(), errmsg) < 0 ? -1 : 1;
        goto cleanup;
    }
    if (out.n < 1 || out.n > cfg->sampling.batch_size) {
        set_err(errmsg, "selector %s returned %d triplets (want 1..%d)", sel->name, out.n,
                cfg->sampling.batch_size);
        goto cleanup;
    }
    int c = store_batch_commit(store, st.last_index + 1, out.selector ? out.selector : sel->name,
                               (const int(*)[3])out.triplets, out.score, out.n, out.metrics_json,
                               out.fallback, now_ms(), errmsg);
    if (c < 0)
        goto cleanup;
    if (c == 0 && early)
        LOG(LOG_INFO, "batch %d (prepared early) committed %lld ms after batch %d completed",
            st.last_index + 1, (long long)(now_ms() - t0), st.last_index);
    else if (c == 0)
        LOG(LOG_INFO, "batch %d prepared in %lld ms from %d accepted responses", st.last_index + 1,
            (long long)(now_ms() - t0), n_resp);
    rc = c == 0 ? 1 : 0;
cleanup:
    selector_output_clear(&out);
    return rc;
}

int batch_advance(Store *store, const Config *cfg, Selector *sel, char **errmsg)
{
    return batch_advance_ahead(store, cfg, sel, NULL, errmsg);
}

