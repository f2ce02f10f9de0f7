/* scheduler.c: the batch lifecycle thread (see scheduler.h). */
#include "scheduler.h"

#include <pthread.h>
#include <jansson.h>
#include <stdlib.h>
#include <string.h>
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
    BatchAhead *ahead;   /* the early start's next batch (scheduler thread only) */
};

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

/* While early start is on, the thread also looks at the active batch's
 * progress this often (answers do not notify it until a batch completes). */
#define EARLY_POLL_MS 100

static void *run(void *arg)
{
    Scheduler *sch = arg;
    /* Sweep a few times per timeout, at least every 30 s, at most every 100 ms. */
    long period = (long)sch->cfg->protocol.assignment_timeout_s * 1000 / 4;
    if (period > 30000)
        period = 30000;
    if (period < 100)
        period = 100;
    long wait = sch->cfg->sampling.early_start > 0 && period > EARLY_POLL_MS ? EARLY_POLL_MS
                                                                             : period;
    int64_t next_sweep = 0;
    pthread_mutex_lock(&sch->mu);
    while (!sch->stop) {
        sch->work = 0;
        pthread_mutex_unlock(&sch->mu);
        char *err = NULL;
        int r;
        while ((r = batch_advance_ahead(sch->store, sch->cfg, sch->sel, sch->ahead, &err)) > 0)
            ; /* e.g. converge right after committing, or commit what was prepared */
        if (r < 0) {
            LOG(LOG_ERROR, "scheduler: %s (retrying in %ld ms)", err ? err : "error", period);
            free(err);
            err = NULL;
        }
        if (now_ms() >= next_sweep) {
            int released = 0;
            if (store_sweep(sch->store, now_ms(), &released, &err) < 0) {
                LOG(LOG_ERROR, "scheduler: sweep: %s", err ? err : "error");
                free(err);
            }
            next_sweep = now_ms() + period;
        }
        pthread_mutex_lock(&sch->mu);
        struct timespec ts;
        deadline_after(&ts, r < 0 ? period : wait);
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
    sch->ahead = batch_ahead_new();
    if (!sch->ahead) {
        set_err(errmsg, "out of memory");
        free(sch);
        return NULL;
    }
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&sch->cond, &ca);
    pthread_condattr_destroy(&ca);
    pthread_mutex_init(&sch->mu, NULL);
    if (pthread_create(&sch->thread, NULL, run, sch) != 0) {
        set_err(errmsg, "cannot start the scheduler thread");
        batch_ahead_free(sch->ahead);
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
    batch_ahead_free(sch->ahead);
    pthread_cond_destroy(&sch->cond);
    pthread_mutex_destroy(&sch->mu);
    free(sch);
}
