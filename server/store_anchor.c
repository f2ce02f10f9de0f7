/* store_anchor.c: validation anchors (issue 8 §2), the triplets that a
 * session's validation trials repeat while the current batch is adaptive.
 *
 * A repeat should measure the worker, not the triplet: an honest worker who
 * answers an ambiguous triplet differently the second time has done nothing
 * wrong.  Adaptive selection seeks ambiguous triplets, so the repeats are
 * not drawn from its batches but from the random batches, and among those
 * from the share that the newest fit predicts an honest worker answers the
 * same way twice: the predicted repeat consistency Σ_k p_k² of the fit's
 * response model (response_model.h, p_k the probability of answer k from
 * the fit's squared distances, Eq. 8).  A random batch is a uniform sample of
 * all triplets, so without this ranking the anchors are exactly as clear as
 * that one sample happens to be.  The pool is a cache in the Store, rebuilt
 * when the current batch or the newest fit changes; every call runs under
 * the store mutex. */
#include <stdlib.h>
#include <string.h>

#include "store_internal.h"

/* Share of the random-batch triplets kept as anchors, the most consistent
 * first.  The half is a rank rule, not a probability threshold, because the
 * fitted noise (τ or δ) of an early fit is not calibrated: on the benchmark
 * of tests/README.md the fit that chose batch 2 predicted a mean repeat
 * consistency of 0.87 where the simulated workers' was 0.92, yet its more
 * consistent half was 0.98 consistent. */
#define ANCHOR_SHARE 0.5

struct Anchor {
    int64_t bt;  /* batch_triplets.id */
    int t[3];    /* canonical triplet */
    double cons; /* predicted repeat consistency, 0 without a fit */
};

void anchor_pool_free(Store *s)
{
    free(s->anchors);
    s->anchors = NULL;
    s->n_anchors = 0;
    s->anchor_batch = 0;
    s->anchor_fit = 0;
}

static int by_consistency(const void *x, const void *y)
{
    const struct Anchor *a = x, *b = y;
    if (a->cons != b->cons)
        return a->cons > b->cons ? -1 : 1;
    return a->bt < b->bt ? -1 : a->bt > b->bt; /* deterministic ties */
}

/* Σ_k p_k² of triplet t under the fit: the probability that two answers of
 * one observer to t agree, if the model were the observer. */
static double predicted_consistency(const LatestFit *f, int n, const int t[3])
{
    const double *K = f->K;
#define D(i, j) (K[(size_t)(i) * n + (i)] + K[(size_t)(j) * n + (j)] - 2 * K[(size_t)(i) * n + (j)])
    double p[3];
    resp_probs3(&f->model, D(t[0], t[1]), D(t[0], t[2]), D(t[1], t[2]), p);
#undef D
    return p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
}

/* Rebuilds the pool for batch from the newest fit. 0 or -1 + *errmsg. */
static int pool_build(Store *s, int batch, char **errmsg)
{
    int n = s->cfg->n_stimuli;
    LatestFit f;
    if (fit_latest_locked(s, n, &f, errmsg) < 0)
        return -1;
    anchor_pool_free(s);
    int cap = 0, rc = -1, step;
    sqlite3_stmt *q = stmt(s, ST_RANDOM_TRIPLETS);
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        if (s->n_anchors == cap) {
            cap = cap ? 2 * cap : 512;
            struct Anchor *na = realloc(s->anchors, (size_t)cap * sizeof *na);
            if (!na) {
                set_err(errmsg, "out of memory");
                goto cleanup;
            }
            s->anchors = na;
        }
        struct Anchor *a = &s->anchors[s->n_anchors];
        a->bt = sqlite3_column_int64(q, 0);
        int ok = 1;
        for (int k = 0; k < 3; k++) {
            a->t[k] = sqlite3_column_int(q, 1 + k);
            ok = ok && a->t[k] >= 0 && a->t[k] < n;
        }
        if (!ok) /* a stimulus the config no longer has: not an anchor */
            continue;
        a->cons = f.K ? predicted_consistency(&f, n, a->t) : 0;
        s->n_anchors++;
    }
    if (step != SQLITE_DONE) {
        db_err(s, "anchor pool", errmsg);
        goto cleanup;
    }
    if (f.K && s->n_anchors > 0) {
        qsort(s->anchors, (size_t)s->n_anchors, sizeof *s->anchors, by_consistency);
        /* The most consistent share, but never fewer than one session's
         * validation trials (a small study's random batch). */
        int keep = (int)(ANCHOR_SHARE * s->n_anchors + 0.5);
        if (keep < s->cfg->protocol.validation_trials)
            keep = s->cfg->protocol.validation_trials;
        if (keep < s->n_anchors)
            s->n_anchors = keep;
    }
    s->anchor_batch = batch;
    s->anchor_fit = f.K ? f.id : 0;
    rc = 0;
cleanup:
    sqlite3_reset(q);
    free(f.K);
    if (rc < 0)
        anchor_pool_free(s);
    return rc;
}

/* 1 if the session has seen triplet t, 0 if not, -1 + *errmsg. */
static int seen(Store *s, int64_t session, const int t[3], char **errmsg)
{
    sqlite3_stmt *q = stmt(s, ST_SEEN);
    sqlite3_bind_int64(q, 1, session);
    for (int k = 0; k < 3; k++)
        sqlite3_bind_int(q, 2 + k, t[k]);
    int st = sqlite3_step(q);
    sqlite3_reset(q);
    if (st != SQLITE_ROW && st != SQLITE_DONE)
        return db_err(s, "anchor seen", errmsg);
    return st == SQLITE_ROW;
}

int anchor_pick(Store *s, int64_t session, int batch, int64_t *bt, int tri[3], char **errmsg)
{
    sqlite3_stmt *q = stmt(s, ST_FIT_LATEST_ID);
    sqlite3_bind_int(q, 1, s->cfg->n_stimuli);
    int st = sqlite3_step(q);
    int64_t fit = st == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    sqlite3_reset(q);
    if (st != SQLITE_ROW && st != SQLITE_DONE)
        return db_err(s, "newest fit", errmsg);
    /* A fit that cannot be read leaves anchor_fit 0, so it is retried with
     * each pick until it can (or a batch without a fit is current). */
    if ((!s->anchors || s->anchor_batch != batch || s->anchor_fit != fit) &&
        pool_build(s, batch, errmsg) < 0)
        return -1;
    if (s->n_anchors == 0)
        return 0;
    /* Uniform: a random start, then the first the session has not seen (it
     * has seen at most a few of the pool). */
    int start = (int)xrng_below_exact(&s->rng, (uint64_t)s->n_anchors);
    for (int i = 0; i < s->n_anchors; i++) {
        const struct Anchor *a = &s->anchors[(start + i) % s->n_anchors];
        int r = seen(s, session, a->t, errmsg);
        if (r < 0)
            return -1;
        if (r == 0) {
            *bt = a->bt;
            memcpy(tri, a->t, sizeof a->t);
            return 1;
        }
    }
    return 0;
}
