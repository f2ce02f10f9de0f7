/* anchor_rank.h: which random-batch triplets serve as validation anchors
 *, ranked by the newest fit.  No SQL: the server's anchor pool
 * (server/store/store_anchor.c) and the benchmark (tests/bench/bench_adaptive.c)
 * both call this.
 *
 * A validation repeat should measure the worker, not the triplet.  The
 * anchors are therefore the share of the random-batch triplets that the fit
 * predicts an honest worker answers the same way twice: the predicted repeat
 * consistency Σ_k p_k², p_k the fit's response model (response_model.h) on
 * the squared distances of its Gram matrix K (Eq. 8).
 *
 * The share is a rank rule, not a probability threshold, because the fitted
 * noise (τ or δ) of an early fit is not calibrated: in bench_adaptive (N = 39,
 * noise 0.2) the fit that chose batch 2 predicted a mean repeat
 * consistency of 0.87 where the simulated workers' was 0.92, yet its more
 * consistent half was 0.98 consistent.
 */
#ifndef TRIAD_ANCHOR_RANK_H
#define TRIAD_ANCHOR_RANK_H

#include <stddef.h>

#include "response_model.h"

/* Share of the random-batch triplets kept as anchors, the most consistent first. */
#define ANCHOR_SHARE 0.5

/* The fit's answer probabilities of the triplet t[3] (stimuli in [0, n)):
 * p[3] for the pairs (t0,t1), (t0,t2), (t1,t2) under the response model m
 * on the squared distances of the Gram matrix K (n*n, borrowed). */
void anchor_probs(const RespModel *m, const double *K, int n, const int t[3], double p[3]);

/* Σ_k p_k² of the triplet t[3] (stimuli in [0, n)) under the Gram matrix K
 * (n*n, column-major, borrowed) and the response model m: the probability
 * that two answers of one observer agree, if the model were the observer. */
double anchor_consistency(const RespModel *m, const double *K, int n, const int t[3]);

/* Ranks the count triplets abc[3*count] (borrowed, stimuli in [0, n)) by
 * decreasing anchor_consistency under K and m, ties by position (the
 * caller's order decides them), and writes their positions to order[count]
 * (the caller's).  Returns how many of the first are anchors: ANCHOR_SHARE
 * of count, rounded, but never fewer than min_keep (one session's
 * validation trials, for a small study's random batch) nor more than count;
 * -1 with *errmsg (caller frees) when out of memory. */
long anchor_rank(const RespModel *m, const double *K, int n, const int *abc, size_t count,
                 int min_keep, size_t *order, char **errmsg);

#endif
