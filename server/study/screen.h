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
 *              calibrated reference).  Z below SCREEN_Z_AGREE (a random
 *              clicker reaches it with probability ~0.1%) means the answers
 *              agree with the reference no better than chance.
 */
#ifndef TRIAD_SCREEN_H
#define TRIAD_SCREEN_H

/* The honest worker's allowed false-rejection probability on the repeats. */
#define SCREEN_ALPHA_HONEST 0.01
/* One-sided 0.1% point of the standard normal: the agreement threshold. */
#define SCREEN_Z_AGREE 3.090
/* The agreement test is only made when a worker who answered like the
 * reference would on average pass it: a session of a few uninformative
 * trials is not rejected for the reference's silence.  (References are
 * under-confident, the crowd's with few answers most of all, so honest
 * workers score well above this average: tests/README.md "Screening".) */
#define SCREEN_Z_POWER SCREEN_Z_AGREE
/* A repeat's honest consistency when no fit predicts it (batch 1): below
 * what an honest worker at 75% agreement gives on a random triplet. */
#define SCREEN_PRIOR_CONSISTENCY 0.55
/* The reference's probabilities are mixed with this share of uniform, so
 * that one answer against an over-confident reference costs at most ln 0.3. */
#define SCREEN_LAPSE 0.1
/* The newest fit's weight in the agreement reference, in answers. */
#define SCREEN_PRIOR_ANSWERS 2.0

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
    double mean_ref;       /* its mean for a worker who answers like the reference */
    int n;                 /* answers counted */
} ScreenAgree;

/* Adds an answer (outcome 0..2, response_model.h's order) under the
 * reference probabilities p[3] (summing to 1). */
void screen_agree_add(ScreenAgree *a, const double p[3], int answer);

/* Z of the answers so far; 0 when they carry no information (no answers, or
 * a uniform reference), which the caller reports as untested. */
double screen_agree_z(const ScreenAgree *a);

/* Whether the test has the power to be made (SCREEN_Z_POWER). */
int screen_agree_tested(const ScreenAgree *a);

/* The outcome (0, 1, 2) of the pair at positions (pa, pb) of the display
 * shown[3], for the canonical triplet t[3]: 0 = (t0,t1), 1 = (t0,t2),
 * 2 = (t1,t2); -1 if the display is not a permutation of t. */
int screen_outcome(const int t[3], const int shown[3], int pa, int pb);

#endif
