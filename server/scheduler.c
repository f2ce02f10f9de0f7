/* scheduler.c: the batch lifecycle thread (see scheduler.h). */
#include "scheduler.h"

#include <pthread.h>
#include <stdlib.h>
#include <time.h>

#include "log.h"
#include "util.h"

struct Scheduler {
    Store *store;
    const Config *cfg;
    Selector *sel;
    pthread_t thread;
    pthread_mutex_t mu;
    pthread_cond_t cond; /* on CLOCK_MONOTONIC */
    int work;            /* a notify arrived */
    int stop;
};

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

int batch_advance(Store *store, const Config *cfg, Selector *sel, char **errmsg)
{
    BatchState st;
    Triplet *resp = NULL;
    int(*asked)[3] = NULL;
    int n_resp = 0, n_asked = 0, rc = -1;
    SelectorOutput out = {0};
    if (store_batch_state(store, &st, errmsg) < 0)
        return -1;
    if (st.converged || st.n_batches == 0 || !st.last_complete)
        return 0;
    int finished = st.n_complete >= cfg->sampling.max_iterations;
    if (finished && !sel->finish) {
        LOG(LOG_INFO, "%d batches complete (max_iterations): the experiment is finished",
            st.n_complete);
        return store_set_converged(store, now_ms(), errmsg) < 0 ? -1 : 1;
    }
    if (store_selector_input(store, &resp, &n_resp, &asked, &n_asked, errmsg) < 0)
        return -1;
    SelectorInput in = {
        .cfg = cfg,
        .n_stimuli = cfg->n_stimuli,
        .batch_index = st.last_index + 1,
        .batch_size = cfg->sampling.batch_size,
        .responses = resp,
        .n_responses = n_resp,
        .asked = (const int(*)[3])asked,
        .n_asked = n_asked,
        .seed = batch_seed(st.seed, st.last_index + 1),
        .store = store,
    };
    int64_t t0 = now_ms();
    if (finished) {
        /* The selector's final step (e.g. the final embedding), then the end. */
        char *ferr = NULL;
        if (sel->finish(sel->ctx, &in, &ferr) < 0)
            LOG(LOG_ERROR, "selector %s: final step: %s", sel->name, ferr ? ferr : "error");
        free(ferr);
        LOG(LOG_INFO, "%d batches complete (max_iterations): the experiment is finished",
            st.n_complete);
        rc = store_set_converged(store, now_ms(), errmsg) < 0 ? -1 : 1;
        goto cleanup;
    }
    if (sel->next_batch(sel->ctx, &in, &out, errmsg) < 0)
        goto cleanup;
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
    if (c == 0)
        LOG(LOG_INFO, "batch %d prepared in %lld ms from %d accepted responses", st.last_index + 1,
            (long long)(now_ms() - t0), n_resp);
    rc = c == 0 ? 1 : 0;
cleanup:
    selector_output_clear(&out);
    free(resp);
    free(asked);
    return rc;
}

static void deadline_after(struct timespec *ts, long ms)
{
    clock_gettime(CLOCK_MONOTONIC, ts);
    ts->tv_sec += ms / 1000;
    ts->tv_nsec += (ms % 1000) * 1000000L;
    if (ts->tv_nsec >= 1000000000L) {
        ts->tv_sec++;
        ts->tv_nsec -= 1000000000L;
    }
}

static void *run(void *arg)
{
    Scheduler *sch = arg;
    /* Sweep a few times per timeout, at least every 30 s, at most every 100 ms. */
    long period = (long)sch->cfg->protocol.assignment_timeout_s * 1000 / 4;
    if (period > 30000)
        period = 30000;
    if (period < 100)
        period = 100;
    pthread_mutex_lock(&sch->mu);
    while (!sch->stop) {
        sch->work = 0;
        pthread_mutex_unlock(&sch->mu);
        char *err = NULL;
        int r;
        while ((r = batch_advance(sch->store, sch->cfg, sch->sel, &err)) > 0)
            ; /* e.g. converge right after committing */
        if (r < 0) {
            LOG(LOG_ERROR, "scheduler: %s (retrying in %ld ms)", err ? err : "error", period);
            free(err);
            err = NULL;
        }
        int released = 0;
        if (store_sweep(sch->store, now_ms(), &released, &err) < 0) {
            LOG(LOG_ERROR, "scheduler: sweep: %s", err ? err : "error");
            free(err);
        }
        pthread_mutex_lock(&sch->mu);
        struct timespec ts;
        deadline_after(&ts, period);
        while (!sch->stop && !sch->work)
            if (pthread_cond_timedwait(&sch->cond, &sch->mu, &ts) != 0)
                break; /* timed out: periodic check */
    }
    pthread_mutex_unlock(&sch->mu);
    return NULL;
}

Scheduler *scheduler_start(Store *store, const Config *cfg, Selector *sel, char **errmsg)
{
    Scheduler *sch = calloc(1, sizeof *sch);
    if (!sch) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    sch->store = store;
    sch->cfg = cfg;
    sch->sel = sel;
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&sch->cond, &ca);
    pthread_condattr_destroy(&ca);
    pthread_mutex_init(&sch->mu, NULL);
    if (pthread_create(&sch->thread, NULL, run, sch) != 0) {
        set_err(errmsg, "cannot start the scheduler thread");
        pthread_cond_destroy(&sch->cond);
        pthread_mutex_destroy(&sch->mu);
        free(sch);
        return NULL;
    }
    return sch;
}

void scheduler_notify(Scheduler *sch)
{
    if (!sch)
        return;
    pthread_mutex_lock(&sch->mu);
    sch->work = 1;
    pthread_cond_signal(&sch->cond);
    pthread_mutex_unlock(&sch->mu);
}

void scheduler_stop(Scheduler *sch)
{
    if (!sch)
        return;
    pthread_mutex_lock(&sch->mu);
    sch->stop = 1;
    pthread_cond_signal(&sch->cond);
    pthread_mutex_unlock(&sch->mu);
    pthread_join(sch->thread, NULL);
    pthread_cond_destroy(&sch->cond);
    pthread_mutex_destroy(&sch->mu);
    free(sch);
}
