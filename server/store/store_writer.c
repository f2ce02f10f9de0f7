/* store_writer.c: the group-commit writer thread (see store_writer.h). */
#include "store_writer.h"

#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "log.h"
#include "store_internal.h"
#include "util.h"

struct StoreWriter {
    Store *store;
    int max_batch;
    pthread_t thread;
    pthread_mutex_t mu; /* guards the queue, the flags and the stats */
    pthread_cond_t cond;
    WriterOp *head, *tail;
    int stop;     /* the thread finishes the queue, then exits */
    int stopping; /* submit runs operations itself */
    sqlite3_stmt *sp_begin, *sp_release, *sp_rollback; /* under store->mu */
    StoreWriterStats stats;
    double kind_ms[3];     /* per WriterOpKind: time running (under store->mu) */
    double kind_cpu_ms[3]; /* the writer thread's CPU time in them */
    long kind_n[3];
};

static double clock_ms(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

static double mono_ms(void) { return clock_ms(CLOCK_MONOTONIC); }

/* The one dispatch of an operation: inside the caller's open transaction
 * (in_tx), or in a transaction of its own. */
static ErrCode apply(Store *s, WriterOp *op, int64_t now, int in_tx)
{
    switch (op->kind) {
    case WOP_SESSION_START:
        return in_tx ? store_session_start_tx(s, &op->start, now, &op->reply, &op->err)
                     : store_session_start(s, &op->start, now, &op->reply, &op->err);
    case WOP_TRIAL:
        return in_tx ? store_session_trial_tx(s, op->token, now, &op->reply, &op->batch_completed,
                                              &op->err)
                     : store_session_trial(s, op->token, now, &op->reply, &op->batch_completed,
                                           &op->err);
    case WOP_ANSWER:
        return in_tx ? store_session_answer_tx(s, op->token, op->trial_id, op->pa, op->pb,
                                               op->rt_ms, now, &op->reply, &op->batch_completed,
                                               &op->err)
                     : store_session_answer(s, op->token, op->trial_id, op->pa, op->pb, op->rt_ms,
                                            now, &op->reply, &op->batch_completed, &op->err);
    }
    return ERR_INTERNAL;
}

void store_writer_run_alone(Store *s, WriterOp *op)
{
    op->reply = NULL;
    op->err = NULL;
    op->batch_completed = 0;
    op->code = apply(s, op, now_ms(), 0);
}

/* One operation inside the open transaction, in its own savepoint. */
static void run_op(StoreWriter *w, WriterOp *op)
{
    Store *s = w->store;
    op->code = ERR_INTERNAL;
    op->reply = NULL;
    op->err = NULL;
    op->batch_completed = 0;
    if (store_step_done(s, w->sp_begin, &op->err) < 0)
        return;
    int64_t now = now_ms();
    double t0 = mono_ms(), c0 = clock_ms(CLOCK_THREAD_CPUTIME_ID);
    op->code = apply(s, op, now, 1);
    w->kind_ms[op->kind] += mono_ms() - t0;
    w->kind_cpu_ms[op->kind] += clock_ms(CLOCK_THREAD_CPUTIME_ID) - c0;
    w->kind_n[op->kind]++;
    if (op->code != ERR_NONE) {
        /* A refusal or failure leaves nothing behind; the batch goes on. */
        json_decref(op->reply);
        op->reply = NULL;
        op->batch_completed = 0;
        if (sqlite3_get_autocommit(s->db))
            return; /* SQLite rolled the whole transaction back itself */
        store_step_done(s, w->sp_rollback, NULL);
    }
    store_step_done(s, w->sp_release, NULL);
}

static void fail_op(WriterOp *op, const char *why)
{
    json_decref(op->reply);
    op->reply = NULL;
    op->batch_completed = 0;
    op->code = ERR_INTERNAL;
    if (!op->err)
        op->err = xstrdup(why);
}

/* Runs the list head..(NULL) in one transaction, commits, then calls every
 * operation's done, in order. */
static void run_batch(StoreWriter *w, WriterOp *head, int n)
{
    Store *s = w->store;
    char *err = NULL;
    pthread_mutex_lock(&s->mu);
    double t0 = mono_ms();
    int ok = store_tx_begin(s, &err) == 0;
    int ran = 0;
    for (WriterOp *op = head; op; op = op->next) {
        if (!ok) {
            fail_op(op, err ? err : "cannot begin a transaction");
            continue;
        }
        run_op(w, op);
        if (sqlite3_get_autocommit(s->db)) { /* the transaction is gone: so is the work before */
            set_err(&err, "the transaction was rolled back (%s)", sqlite3_errmsg(s->db));
            ok = 0;
            for (WriterOp *o = head; o != op->next; o = o->next)
                fail_op(o, err);
        }
        ran = 1;
    }
    double t1 = mono_ms();
    if (ok && ran && store_tx_commit(s, &err) < 0) {
        store_tx_rollback(s);
        for (WriterOp *op = head; op; op = op->next)
            fail_op(op, err ? err : "commit failed");
        ok = 0;
    }
    double t2 = mono_ms();
    pthread_mutex_unlock(&s->mu);
    if (err)
        LOG(LOG_ERROR, "store writer: a batch of %d failed: %s", n, err);
    free(err);
    pthread_mutex_lock(&w->mu);
    w->stats.ops += (uint64_t)n;
    w->stats.commits += ok && ran;
    w->stats.run_ms += t1 - t0;
    w->stats.commit_ms += t2 - t1;
    if ((uint64_t)n > w->stats.max_batch_seen)
        w->stats.max_batch_seen = (uint64_t)n;
    pthread_mutex_unlock(&w->mu);
    /* Every reply of the batch is durable now (or the batch failed). */
    while (head) {
        WriterOp *next = head->next; /* done may free head */
        head->next = NULL;
        head->done(head, head->done_cls);
        head = next;
    }
}

static void *run(void *arg)
{
    StoreWriter *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (!w->head && !w->stop)
            pthread_cond_wait(&w->cond, &w->mu);
        if (!w->head)
            break; /* stopped and drained */
        WriterOp *batch = w->head, *last = w->head;
        int n = 1;
        while (last->next && n < w->max_batch) {
            last = last->next;
            n++;
        }
        w->head = last->next;
        if (!w->head)
            w->tail = NULL;
        last->next = NULL;
        pthread_mutex_unlock(&w->mu);
        run_batch(w, batch, n);
        pthread_mutex_lock(&w->mu);
    }
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

static sqlite3_stmt *prepare(Store *s, const char *sql, char **errmsg)
{
    sqlite3_stmt *q = NULL;
    if (sqlite3_prepare_v3(s->db, sql, -1, SQLITE_PREPARE_PERSISTENT, &q, NULL) != SQLITE_OK) {
        set_err(errmsg, "store writer: preparing %s: %s", sql, sqlite3_errmsg(s->db));
        return NULL;
    }
    return q;
}

static void writer_free(StoreWriter *w)
{
    sqlite3_finalize(w->sp_begin);
    sqlite3_finalize(w->sp_release);
    sqlite3_finalize(w->sp_rollback);
    pthread_cond_destroy(&w->cond);
    pthread_mutex_destroy(&w->mu);
    free(w);
}

StoreWriter *store_writer_start(Store *s, int max_batch, char **errmsg)
{
    StoreWriter *w = calloc(1, sizeof *w);
    if (!w) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    w->store = s;
    w->max_batch = max_batch < 1 ? 1 : max_batch;
    pthread_mutex_init(&w->mu, NULL);
    pthread_cond_init(&w->cond, NULL);
    pthread_mutex_lock(&s->mu);
    w->sp_begin = prepare(s, "SAVEPOINT op", errmsg);
    w->sp_release = w->sp_begin ? prepare(s, "RELEASE op", errmsg) : NULL;
    w->sp_rollback = w->sp_release ? prepare(s, "ROLLBACK TO op", errmsg) : NULL;
    pthread_mutex_unlock(&s->mu);
    if (!w->sp_rollback) {
        writer_free(w);
        return NULL;
    }
    if (pthread_create(&w->thread, NULL, run, w) != 0) {
        set_err(errmsg, "cannot start the store writer thread");
        writer_free(w);
        return NULL;
    }
    return w;
}

void store_writer_submit(StoreWriter *w, WriterOp *op)
{
    op->next = NULL;
    pthread_mutex_lock(&w->mu);
    if (w->stopping) {
        pthread_mutex_unlock(&w->mu);
        run_batch(w, op, 1);
        return;
    }
    if (w->tail)
        w->tail->next = op;
    else
        w->head = op;
    w->tail = op;
    pthread_cond_signal(&w->cond);
    pthread_mutex_unlock(&w->mu);
}

void store_writer_stop(StoreWriter *w)
{
    if (!w)
        return;
    pthread_mutex_lock(&w->mu);
    int joined = w->stop;
    pthread_mutex_unlock(&w->mu);
    if (joined)
        return;
    pthread_mutex_lock(&w->mu);
    w->stop = 1;
    w->stopping = 1;
    pthread_cond_signal(&w->cond);
    pthread_mutex_unlock(&w->mu);
    pthread_join(w->thread, NULL);
    StoreWriterStats st;
    store_writer_stats(w, &st);
    LOG(LOG_INFO, "store writer: %llu operations in %llu commits (largest batch %llu);"
        " %.0f ms running them, %.0f ms committing",
        (unsigned long long)st.ops, (unsigned long long)st.commits,
        (unsigned long long)st.max_batch_seen, st.run_ms, st.commit_ms);
    double m[3], c[3];
    for (int k = 0; k < 3; k++) {
        m[k] = w->kind_n[k] ? w->kind_ms[k] / (double)w->kind_n[k] : 0;
        c[k] = w->kind_n[k] ? w->kind_cpu_ms[k] / (double)w->kind_n[k] : 0;
    }
    LOG(LOG_INFO, "store writer: mean ms per start %.3f (CPU %.3f), trial %.3f (CPU %.3f),"
        " answer %.3f (CPU %.3f)", m[0], c[0], m[1], c[1], m[2], c[2]);
}

void store_writer_free(StoreWriter *w)
{
    if (!w)
        return;
    store_writer_stop(w);
    Store *s = w->store;
    pthread_mutex_lock(&s->mu);
    writer_free(w);
    pthread_mutex_unlock(&s->mu);
}

void store_writer_stats(StoreWriter *w, StoreWriterStats *out)
{
    pthread_mutex_lock(&w->mu);
    *out = w->stats;
    pthread_mutex_unlock(&w->mu);
}
