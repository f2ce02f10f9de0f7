/* infogain.h: expected information gain, in bits, of the next answer to a
 * triplet, under a sampled posterior over the embedding (§4 "adaptive
 * sampling scheme", after Tamuz et al. 2011).
 *
 * Posterior.  Mean-field around the fitted embedding X: every stimulus i has
 * its own posterior over its position x_i, the others held at their fitted
 * positions (the conditional posterior Tamuz et al. use, with a continuous
 * position instead of support points):
 *
 *     p(x_i | answers) ∝ N(x_i; X_i, diag σ_k²) · Π_{t ∋ i} p(answer_t | x_i, X_-i)^{w_t}
 *
 * with p(answer | ·) the response model of response_model.h at its fitted
 * noise θ and σ_k = prior_scale · (standard deviation of coordinate k of X);
 * for X = U Σ^½ that is prior_scale · sqrt(eigenvalue_k / n), so weak
 * trailing components get a proportionally narrow prior.
 *
 * It is approximated by a Gaussian N(μ_i, C_i) whose moments come from
 * importance sampling: round 0 proposes M points from the Laplace
 * approximation at the posterior mode (damped Newton from X_i with the exact
 * gradient and Hessian of the response model, the precision's eigenvalues
 * floored at the weakest prior precision), variance widened by 1.2; weights
 * are prior·likelihood/proposal.  While the effective sample size is below
 * M/4 (at most max_rounds rounds) the next round proposes from the
 * moment-matched Gaussian, widened likewise (never more than 4x narrower in
 * sd than the previous proposal).  S joint samples X^(s) are then drawn
 * with each x_i^(s) ~ N(μ_i, C_i) independently.  A stimulus nobody has
 * answered about keeps the broad prior, so triplets with it score high.
 *
 * Variance reduction (balanced, the default): each stimulus's standard
 * normal draws, for the proposals and for the S samples, are antithetic
 * pairs (e, -e) in random order, whitened so that their sample mean is 0
 * and their sample covariance I exactly: the S samples of x_i have exactly
 * the moments (μ_i, C_i), and importance sampling a near-Gaussian target is
 * exact in its first two moments.  The order is shuffled per stimulus, so
 * samples stay independent across stimuli.  The IG of one triplet still
 * has Monte Carlo error from the joint (3d-dimensional) spread, falling as
 * 1/sqrt(S); S defaults to what the scoring budget allows (IG_SCORE_BUDGET).
 * Measured in tests/bench/bench_infogain.c (figures in tests/README.md).
 *
 * Information gain of triplet {a,b,c} (the mutual information between its
 * next answer y and the embedding):
 *
 *     IG = H( (1/S) Σ_s p(y | X^(s)) ) - (1/S) Σ_s H( p(y | X^(s)) )     [bits]
 *
 * 0 when every sample predicts the same distribution; 1 when half of the
 * samples are certain of one answer and half of another.
 */
#ifndef TRIAD_INFOGAIN_H
#define TRIAD_INFOGAIN_H

#include <stddef.h>
#include <stdint.h>

#include "response_model.h"
#include "triplets.h"

/* Largest embedding dimension the posterior handles. */
#define IG_MAX_DIM 64

/* Automatic sample count (samples = 0): S = IG_SCORE_BUDGET / C(n,3),
 * clamped.  One evaluation is ~5-9 ns of CPU here (tests/README.md,
 * bench_infogain), so scoring all triplets costs ~10-15 ms when the
 * budget decides. */
#define IG_SCORE_BUDGET 1.8e6
#define IG_SAMPLES_MIN 64
#define IG_SAMPLES_MAX 192

typedef struct {
    int samples;        /* S joint posterior samples; 0 (default): automatic, as many as
                           IG_SCORE_BUDGET sample evaluations over all C(n,3) triplets
                           allow, in [IG_SAMPLES_MIN, IG_SAMPLES_MAX] (192 at n = 39, 90 at n = 50,
                           64 from n = 56 on) */
    int proposals;      /* M importance proposals per stimulus and round (default 64) */
    int max_rounds;     /* importance-sampling rounds at most (default 6) */
    double prior_scale; /* σ_k as a fraction of the spread of coordinate k (default 0.5) */
    uint64_t seed;      /* sampling seed (default 1) */
    int balanced;       /* 1 (default): the standard-normal draws of each stimulus's
                           proposals and joint samples are antithetic pairs in random
                           order, whitened to sample mean 0 and covariance I exactly;
                           0: independent draws */
    int threads;        /* threads for the per-stimulus posteriors (default 2) */
} IgSettings;

/* Diagnostics of ig_posterior_build. */
typedef struct {
    double sigma_prior;   /* RMS of the σ_k used */
    double mean_sd;       /* mean over stimuli of sqrt(tr C_i / d) */
    double mean_ess;      /* mean over stimuli of the final round's ESS */
    double min_ess;       /* smallest final ESS */
    double mean_rounds;   /* mean number of rounds used */
} IgPosteriorInfo;

typedef struct IgPosterior IgPosterior;

/* Fills *s (the caller's) with the defaults above. */
void ig_default_settings(IgSettings *s);

/* Builds the posterior described above from the fitted X (n x d, row-major),
 * the response model m (θ fitted) and the responses t[nt] (all borrowed,
 * copied where needed).  s may be NULL for the defaults; info may be NULL.
 * Returns 0 and *out (free with ig_posterior_free); -1 with *errmsg (caller
 * frees) on bad arguments or out of memory.  Responses with an index outside
 * [0, n) are an error. */
int ig_posterior_build(const RespModel *m, const double *X, int n, int d,
                       const Triplet *t, size_t nt, const IgSettings *s,
                       IgPosterior **out, IgPosteriorInfo *info, char **errmsg);

/* A posterior given by explicit joint samples: samples[S][n][d] (borrowed,
 * copied).  For tests and for callers with their own sampler. */
int ig_posterior_from_samples(const RespModel *m, const double *samples, int S,
                              int n, int d, IgPosterior **out, char **errmsg);

/* Frees p; NULL is fine. */
void ig_posterior_free(IgPosterior *p);

/* Number of stimuli, samples. */
int ig_posterior_n(const IgPosterior *p);
int ig_posterior_samples(const IgPosterior *p);

/* The Gaussian mean of stimulus i's posterior (d values, points into p;
 * NULL for a posterior made from samples). */
const double *ig_posterior_mean(const IgPosterior *p, int i);

/* Targets of the expected predictive information gain (EPIG, after Bickford
 * Smith et al. 2023, "Prediction-oriented Bayesian active learning"): the
 * triplets whose answers the study wants to predict, e.g. a uniform random
 * set.  Built from p (borrowed; their answer probabilities per sample are
 * kept, so conditioning p afterwards does not reach them); abc[3*nt] (any
 * order within a triplet) borrowed. */
typedef struct IgTargets IgTargets;
int ig_targets_new(const IgPosterior *p, const int *abc, int nt, IgTargets **out, char **errmsg);
void ig_targets_free(IgTargets *T);

/* EPIG of the unordered triplet {a,b,c} in bits: the mean over the targets
 * t* of the mutual information between the next answer to {a,b,c} and the
 * next answer to t*, under p,
 *     I(y; y*) = Σ P(y,y*) ln P(y,y*) / (P(y) P(y*)),  P(y,y*) = mean_s p(y|s) p(y*|s).
 * The stimuli's posteriors are independent, so targets sharing no stimulus
 * with {a,b,c} contribute 0 and are skipped.  Where IG asks what the answer
 * tells about the embedding, EPIG asks what it tells about the answers to
 * the targets: an ambiguous triplet whose answer moves no prediction scores
 * low.  Returns a negative value for invalid indices or targets of another
 * posterior. */
double ig_epig(const IgPosterior *p, const IgTargets *T, int a, int b, int c);

/* ig_epig of nc candidates abc[3*nc] (borrowed) into out[nc] (the caller's),
 * over `threads` threads (p and T are only read). */
void ig_epig_score(const IgPosterior *p, const IgTargets *T, const int *abc, size_t nc,
                   int threads, double *out);

/* IG in bits of the unordered triplet {a,b,c} (distinct, in [0, n)); p is
 * borrowed and only read, so several threads may score at once.  Returns a
 * negative value for invalid indices. */
double ig_triplet(const IgPosterior *p, int a, int b, int c);

/* IG of nc triplets: abc[3*q .. 3*q+2] (borrowed) -> ig[q] (the caller's). */
void ig_score(const IgPosterior *p, const int *abc, size_t nc, double *ig);

/* IG in bits from explicit answer distributions: probs[S][3] (borrowed),
 * each row summing to 1, equally weighted.  The formula above, exposed for
 * tests. */
double ig_from_probs(const double *probs, int S);

#endif
