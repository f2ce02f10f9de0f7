/* store_anchor.c: validation anchors, the triplets that a
 * session's validation trials repeat while the current batch is adaptive.
 *
 * A repeat should measure the worker, not the triplet: an honest worker who
 * answers an ambiguous triplet differently the second time has done nothing
 * wrong.  Adaptive selection seeks ambiguous triplets, so the repeats are
 * not drawn from its batches but from the random batches, and among those
 * from the share that the newest fit predicts an honest worker answers the
 * same way twice (the ranking and its share: analysis/anchor_rank.h, which
 * bench_adaptive shares).  A random batch is a uniform sample of
 * all triplets, so without this ranking the anchors are exactly as clear as
 * that one sample happens to be.  The pool is a cache in the Store, rebuilt
 * when the current batch or the newest fit changes; every call runs under
 * the store mutex. */
#include <stdlib.h>
#include <string.h>

#include "anchor_rank.h"
#include "store_internal.h"

struct Anchor {
    int64_t bt; /* batch_triplets.id */
    int t[3];   /* canonical triplet */
};

void store_anchor_pool_free(Store *s)
{
    free(s->anchors);
    s->anchors = NULL;
    s->n_anchors = 0;
    s->anchor_batch = 0;
    s->anchor_fit = 0;
}

/* Keeps the pool's anchors by the fit's ranking (analysis/anchor_rank.h):
 * its more consistent share, the most consistent first. 0 or -1 + *errmsg. */
static int pool_rank(Store *s, const LatestFit *f, char **errmsg)
{
    int n = s->cfg->n_stimuli, rc = -1;
    size_t m = (size_t)s->n_anchors;
    int *abc = malloc((m ? m : 1) * 3 * sizeof *abc);
    size_t *order = malloc((m ? m : 1) * sizeof *order);
    struct Anchor *kept = malloc((m ? m : 1) * sizeof *kept);
    if (!abc || !order || !kept) {
        set_err(errmsg, "out of memory");
        goto cleanup;
    }
    for (size_t q = 0; q < m; q++)
        memcpy(abc + 3 * q, s->anchors[q].t, sizeof s->anchors[q].t);
    /* Rows come in batch_triplets.id order, so ties go to the older. */
    long keep = anchor_rank(&f->model, f->K, n, abc, m, s->cfg->protocol.validation_trials,
                            order, errmsg);
    if (keep < 0)
        goto cleanup;
    for (long q = 0; q < keep; q++)
        kept[q] = s->anchors[order[q]];
    free(s->anchors);
    s->anchors = kept;
    s->n_anchors = (int)keep;
    kept = NULL;
    rc = 0;
cleanup:
    free(abc);
    free(order);
    free(kept);
    return rc;
}

/* Rebuilds the pool for batch from the newest fit (row fit; 0: none). An
 * unreadable fit ranks nothing, and is read only once (store_fit_cached_locked).
 * 0 or -1 + *errmsg. */
static int pool_build(Store *s, int batch, int64_t fit, char **errmsg)
{
    int n = s->cfg->n_stimuli;
    const LatestFit *f;
    if (store_fit_cached_locked(s, &f, errmsg) < 0)
        return -1;
    store_anchor_pool_free(s);
    int cap = 0, rc = -1, step;
    sqlite3_stmt *q = store_stmt(s, ST_RANDOM_TRIPLETS);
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
        s->n_anchors++;
    }
    if (step != SQLITE_DONE) {
        store_db_err(s, "anchor pool", errmsg);
        goto cleanup;
    }
    if (f && s->n_anchors > 0 && pool_rank(s, f, errmsg) < 0)
        goto cleanup;
    s->anchor_batch = batch;
    s->anchor_fit = fit;
    rc = 0;
cleanup:
    sqlite3_reset(q);
    if (rc < 0)
        store_anchor_pool_free(s);
    return rc;
}

/* 1 if the session has seen triplet t, 0 if not, -1 + *errmsg. */
static int seen(Store *s, int64_t session, const int t[3], char **errmsg)
{
    sqlite3_stmt *q = store_stmt(s, ST_SEEN);
    sqlite3_bind_int64(q, 1, session);
    for (int k = 0; k < 3; k++)
        sqlite3_bind_int(q, 2 + k, t[k]);
    int st = sqlite3_step(q);
    sqlite3_reset(q);
    if (st != SQLITE_ROW && st != SQLITE_DONE)
        return store_db_err(s, "anchor seen", errmsg);
    return st == SQLITE_ROW;
}

int store_anchor_pick(Store *s, int64_t session, int batch, int64_t *bt, int tri[3], char **errmsg)
{
    int64_t fit;
    if (store_fit_latest_id_locked(s, s->cfg->n_stimuli, &fit, errmsg) < 0)
        return -1;
    if ((!s->anchors || s->anchor_batch != batch || s->anchor_fit != fit) &&
        pool_build(s, batch, fit, errmsg) < 0)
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
