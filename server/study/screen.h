/* screen.h: the fair screening rule as pure functions (the store gathers a
 * session's answers and the predictions; server/README.md "Screening" states
 * the rule and its error rates).
 *
 * A finished session is judged twice, each time against what an honest
 * worker would do on the very trials it was shown and against a random
 * clicker:
 *
 *   repeats    its consistent validation repeats k against the fewest an
 *              honest worker gives with probability SCREEN_ALPHA_HONEST: the
 *              Poisson-binomial of the honest consistencies h_i predicted for
 *              its repeats (screen_honest_consistency).
 *   agreement  its test answers against a reference (the other sessions'
 *              answers to the same triplets, the newest fit as a prior):
 *              S = Σ ln 3q(answer), the log-likelihood ratio of "answers like
 *              the reference" over "clicks at random", standardised by its
 *              exact mean and variance under a random clicker (which need no
 *              calibrated reference).  A session is rejected when its Z
 *              is both below SCREEN_Z_AGREE (a random clicker reaches it
 *              with probability ~0.1%: no better than chance) and below
 *              what a worker answering like the reference reaches with
 *              probability ~99% (screen_agree_min).
 */
#ifndef TRIAD_SCREEN_H
#define TRIAD_SCREEN_H

/* The honest worker's allowed false-rejection probability on the repeats. */
#define SCREEN_ALPHA_HONEST 0.01
/* One-sided 0.1% point of the standard normal: the agreement threshold. */
#define SCREEN_Z_AGREE 3.090
/* A worker who answers like the reference falls below the agreement
 * threshold with probability at most ~1% (SCREEN_Z_HONEST of its own
 * standard deviations under its mean): where the trials or the reference
 * say too little to tell honest from random at both error rates, honest
 * workers are protected and the threshold is lowered (screen_agree_min). */
#define SCREEN_Z_HONEST 2.326
/* A repeat's honest consistency when no fit predicts it (batch 1): below
 * what an honest worker at 75% agreement gives on a random triplet. */
#define SCREEN_PRIOR_CONSISTENCY 0.55
/* The reference's probabilities are mixed with this share of uniform, so
 * that one answer against an over-confident reference costs at most ln 0.3. */
#define SCREEN_LAPSE 0.1
/* The newest fit's weight in the agreement reference, in answers. */
#define SCREEN_PRIOR_ANSWERS 2.0

/* The agreement reference p[3] of one test trial: the other sessions'
 * answers crowd[3] to its triplet (counts by outcome), with SCREEN_PRIOR_ANSWERS
 * pseudo-answers drawn from the newest fit's probabilities fit[3], half of
 * them uniform (fit NULL: no fit, all uniform). */
void screen_reference(const double crowd[3], const double *fit, double p[3]);

/* The honest consistency of a repeat whose predicted consistency (Σ p_k² of
 * the newest fit, analysis/anchor_rank.h) is c; c < 0: no prediction.  The
 * prediction is shrunk towards chance, because an early fit is not
 * calibrated, and never below SCREEN_PRIOR_CONSISTENCY. */
double screen_honest_consistency(double c);

/* The fewest consistent repeats of n (honest consistencies h[n]) an honest
 * worker falls below with probability at most SCREEN_ALPHA_HONEST. */
int screen_repeats_min(const double *h, int n);

/* The agreement statistic, accumulated one test answer at a time. */
typedef struct {
    double s, mean0, var0; /* Σ ln 3q(answer); its mean and variance for a random clicker */
    double mean_ref, var_ref; /* its mean and variance for a worker who answers like the reference */
    int n;                 /* answers counted */
} ScreenAgree;

/* Adds an answer (outcome 0..2, response_model.h's order) under the
 * reference probabilities p[3] (summing to 1). */
void screen_agree_add(ScreenAgree *a, const double p[3], int answer);

/* Z of the answers so far; 0 when they carry no information (no answers, or
 * a uniform reference), which the caller reports as untested. */
double screen_agree_z(const ScreenAgree *a);

/* Whether the answers carry any information on the reference (some trial
 * whose reference is not uniform). */
int screen_agree_tested(const ScreenAgree *a);

/* The Z below which the session is rejected: SCREEN_Z_AGREE, or lower
 * where a worker answering like the reference would fall below that more
 * often than ~1% of the time; -HUGE_VAL when untested. */
double screen_agree_min(const ScreenAgree *a);

/* The position test: the server shows a triplet's images in a uniformly
 * random order, so whatever an honest worker sees, the two positions it
 * picks are each of the three pairs with probability 1/3.  A session that
 * picks one pair of positions in screen_position_max(n) or more of its n
 * answered trials clicks places, not pictures: at least
 * SCREEN_POSITION_SHARE of them, and beyond what a position-blind worker
 * reaches with probability SCREEN_ALPHA_POSITION (over the three pairs). */
#define SCREEN_POSITION_SHARE 0.6
#define SCREEN_ALPHA_POSITION 1e-4
int screen_position_max(int n);

/* The position pair (0 = (0,1), 1 = (0,2), 2 = (1,2)) of two positions;
 * -1 if they are not two distinct positions 0-2. */
int screen_position_pair(int pa, int pb);

/* The outcome (0, 1, 2) of the pair at positions (pa, pb) of the display
 * shown[3], for the canonical triplet t[3]: 0 = (t0,t1), 1 = (t0,t2),
 * 2 = (t1,t2); -1 if the display is not a permutation of t. */
int screen_outcome(const int t[3], const int shown[3], int pa, int pb);

#endif
