/* adaptive.h: one step of the adaptive sampling scheme (§4, after Tamuz et
 * al. 2011), with no HTTP or SQL: from every accepted response so far,
 *   1. refit GNMDS (Eq. 7-8) at λ, warm-started from the previous K;
 *   2. take the embedding X = U Σ^½ (Eq. 9) in d dimensions (d given, or the
 *      smallest holding >= 99% of the variance);
 *   3. fit the response model's noise parameter by maximum likelihood and
 *      refine X to the model's most probable embedding at it (map_refine.h);
 *   4. build the sampled posterior and score every candidate triplet's
 *      information gain (infogain.h);
 *   5. pick the batch by the rule of batch_select.h.
 * The scheduler calls this between batches (server/batch/selector_adaptive.c);
 * the benchmark calls it directly.
 */
#ifndef TRIAD_ADAPTIVE_H
#define TRIAD_ADAPTIVE_H

#include <stddef.h>
#include <stdint.h>

#include "batch_select.h"
#include "gnmds.h"
#include "infogain.h"
#include "map_refine.h"
#include "response_model.h"
#include "triplets.h"

/* The refit's solver settings between batches (adaptive_default_settings):
 * relative gap 1e-3 (the solver's default is 1e-4) and at most 1 s of the
 * solving thread's CPU time (not wall time: the budget, and so the refit,
 * does not depend on how busy the machine is). */
#define ADAPTIVE_STEP_TOL 1e-3
#define ADAPTIVE_STEP_MAX_CPU_SECONDS 1.0

typedef struct {
    double lambda;           /* GNMDS trace weight (default 26, the paper's CV value) */
    double lambda_responses; /* W0 > 0: the refit's λ is lambda · (W / W0)^lambda_power, W
                                the responses so far (their total weight), so λ follows the
                                data; 0 (default): λ fixed */
    double lambda_power;     /* that power (default 0.5: CV's λ grows as about √W, measured
                                in analysis/README.md, "λ that follows the data") */
    int dimensions;          /* embedding dimension; 0 = smallest with >= 99% variance */
    double variance_target;  /* that fraction (default 0.99) */
    double ig_variance_target; /* the info-gain model uses the leading components holding
                                  this fraction of the variance, at most d (default 1 = all d) */
    RespModelKind model;     /* response model (default softmax) */
    int refine_iterations;   /* > 0 (default MAP_REFINE_ITERATIONS): X is refined to the response
                                model's most probable embedding in at most this many steps and
                                gnmds.max_cpu_seconds of CPU (map_refine.h); 0: X is the GNMDS
                                fit's U Σ^½ */
    int rescore_asked;       /* 1: already-asked triplets stay candidates, scored by the
                                information of one more response; 0 (default): only unasked
                                ones (measured better: tests/README.md, bench_adaptive) */
    double sample_power;     /* > 0 (default 1): the IG rule ranks candidates by IG^p / E,
                                E ~ Exp(1) (a draw in proportion to IG^p without
                                replacement: a batch of diverse informative triplets, not
                                400 about the same uncertainty); 0: by IG */
    int epig_targets;        /* > 0: candidates are ranked by their EPIG about this many
                                uniformly random target triplets (infogain.h, ig_epig)
                                instead of their IG; 0 (default): by IG */
    double random_share;     /* fraction of the batch drawn uniformly from the candidates
                                the IG rule left, as a guard against model error (default 0) */
    double min_agreement;    /* > 0: when the fitted model's agreement (below) is under it,
                                the crowd is too noisy for information gain to pay (its
                                picks are near coin flips): the batch is drawn uniformly
                                from the candidates instead (hedged = 1); 0 (default): off */
    int fit_only;            /* 1: steps 1-3 only (the fit a random study stores between
                                batches; no candidates, count = 0); 0 (default): all five */
    const int *exclude;      /* 3*nexclude ints (borrowed) never candidates, e.g. a
                                benchmark's held-out triplets; NULL (default) for none */
    size_t nexclude;
    GnmdsSettings gnmds;     /* solver settings; lambda is overwritten by the field above;
                                tol and max_cpu_seconds default to the ADAPTIVE_STEP_* above */
    IgSettings ig;
    SelectSettings select;
} AdaptiveSettings;

typedef struct {
    int n, d;
    int d_ig;           /* leading components used by the response model and the posterior
                           (at most IG_MAX_DIM) */
    double *K;          /* n*n Gram matrix, column-major (owned) */
    double *X;          /* n*d embedding, row-major (owned): U Σ^½ of K refined (refine) */
    double *evals;      /* n eigenvalues of K, decreasing, negatives clipped to 0 (owned);
                           K and these are the GNMDS fit's, which chose d */
    double *variance;   /* n: fraction of Σ eigenvalues per component (owned) */
    GnmdsInfo fit;      /* solver figures (objective, gap, status, ...) */
    double lambda;      /* the refit's λ */
    RespFitInfo noise;  /* θ (fitted at U Σ^½) and the log-likelihood at X */
    MapRefineInfo refine; /* the refinement's figures (iterations 0: not refined) */
    double agreement;   /* the fitted model's agreement: over 2,000 random triplets, the mean
                           probability that an answer at the fitted noise picks the fit's
                           closest pair (the study's own estimate of the crowd's agreement) */
    int hedged;         /* 1: agreement < min_agreement, the batch is uniform (not by IG) */
    IgPosteriorInfo posterior;
    size_t n_records;   /* distinct (triplet, answer) records fitted */
    size_t n_candidates;
    double mean_ig_candidates; /* mean IG over all candidates */
    int *abc;           /* count selected triplets, 3 ints each, a<b<c, decreasing IG (owned) */
    double *ig;         /* their IG in bits (owned) */
    size_t count;
    double mean_ig, max_ig, min_ig; /* over the selected triplets */
    double t_fit, t_noise, t_refine, t_posterior, t_score, t_select, t_total; /* seconds */
} AdaptiveResult;

/* The defaults above in *s (the caller's). */
void adaptive_default_settings(AdaptiveSettings *s);

/* Runs steps 1-5 for n stimuli on the responses resp[nresp] (borrowed; any
 * weights; identical records are merged), for a batch of batch_size; the
 * asked triplets asked[3*nasked] (borrowed) are excluded from the candidates
 * only when s->rescore_asked is 0.
 * warm_K (n*n, borrowed, may be NULL) starts the solver.  s may be NULL for
 * the defaults.  Fills *out (the caller's; release with
 * adaptive_result_clear).  Returns 0, or -1 with *errmsg (caller frees):
 * no responses, solver failure, out of memory. */
int adaptive_step(int n, const Triplet *resp, size_t nresp, const int *asked, size_t nasked,
                  int batch_size, const double *warm_K, const AdaptiveSettings *s, uint64_t seed,
                  AdaptiveResult *out, char **errmsg);

/* The λ a step fits resp[nresp] at (s->lambda, or with lambda_responses
 * lambda · (W / lambda_responses)^lambda_power, W the positive weights' sum). */
double adaptive_lambda(const AdaptiveSettings *s, const Triplet *resp, size_t nresp);

/* Frees what *r owns and zeroes it; NULL is fine. */
void adaptive_result_clear(AdaptiveResult *r);

#endif
