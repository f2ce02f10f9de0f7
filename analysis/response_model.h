/* response_model.h: the probability of each answer to a triplet given an
 * embedding, and the maximum-likelihood fit of its noise parameter.
 *
 * An unordered triplet {a, b, c} of the paper's modified 2AFC (§4) has three
 * possible answers, indexed by the pair chosen as most alike:
 *     outcome 0 = pair (a,b) (odd c), 1 = pair (a,c) (odd b), 2 = pair (b,c) (odd a).
 * With D the squared Euclidean distance in the embedding (the D of Eq. 7-8):
 *
 *   RESP_SOFTMAX       p(ab) = exp(-D_ab/τ) / (exp(-D_ab/τ) + exp(-D_ac/τ) + exp(-D_bc/τ))
 *   RESP_CROWD_KERNEL  p(ab) = (δ + D_ab)^-1 / ((δ + D_ab)^-1 + (δ + D_ac)^-1 + (δ + D_bc)^-1)
 *
 * The crowd kernel is the three-answer extension of Tamuz et al. 2011,
 * p(b nearer a than c) = (δ + D_ac) / (2δ + D_ab + D_ac).  A classic triplet
 * (TRIPLET_CLASSIC, head i, near j, far k) uses the same formulas restricted
 * to the two pairs (i,j) and (i,k).  θ (τ or δ) is the noise parameter: large
 * θ means answers close to uniform, small θ nearly deterministic answers.
 *
 * Embeddings are row-major n x d: point i is X[i*d .. i*d+d-1].
 */
#ifndef TRIAD_RESPONSE_MODEL_H
#define TRIAD_RESPONSE_MODEL_H

#include <stddef.h>

#include "triplets.h"

typedef enum { RESP_SOFTMAX = 0, RESP_CROWD_KERNEL = 1 } RespModelKind;

typedef struct {
    RespModelKind kind;
    double theta; /* τ (softmax) or δ (crowd kernel), > 0, in squared-distance units */
} RespModel;

/* What resp_fit found. */
typedef struct {
    double theta;       /* the maximum-likelihood θ */
    double loglik;      /* Σ_t w_t ln p(answer_t) at theta (natural log) */
    double mean_loglik; /* loglik / Σ w_t; ln(1/3) = -1.0986 is chance for ODD */
    double weight;      /* Σ w_t over the responses used */
    int at_bound;       /* 1 if theta is at an end of the search range */
    double lo, hi;      /* the θ search range used */
} RespFitInfo;

/* Parses "softmax" / "crowd_kernel" into *kind.  Returns 0, or -1 if unknown. */
int resp_model_parse(const char *name, RespModelKind *kind);
/* The name of kind ("softmax" or "crowd_kernel"), static storage. */
const char *resp_model_name(RespModelKind kind);

/* Probabilities of the three outcomes (order above) from the three squared
 * distances; p[3] is the caller's.  m is borrowed. */
void resp_probs3(const RespModel *m, double dab, double dac, double dbc, double p[3]);

/* ln p(chosen answer) from squared distances: dc of the chosen pair, d1 and
 * d2 of the other pairs (d2 < 0: a two-answer classic triplet). */
double resp_logp(const RespModel *m, double dc, double d1, double d2);

/* ln p(chosen) and its derivatives with respect to the squared distances:
 * d[0] is the chosen pair's, d[1..nd-1] the others' (nd = 3 for a
 * modified-2AFC triplet, 2 for a classic one).  Writes *logp, g[k] =
 * ∂ln p/∂d[k] and h[k*3+l] = ∂²ln p/∂d[k]∂d[l] (the caller's arrays; h is
 * 3x3 even when nd = 2). */
void resp_logp_derivs(const RespModel *m, const double *d, int nd, double *logp,
                      double g[3], double h[9]);

/* Σ_t w_t ln p(observed answer of t | X) under m.  X (n x d), t[nt] borrowed.
 * Triplets with an index outside [0, n) are skipped. */
double resp_loglik(const RespModel *m, const double *X, int n, int d,
                   const Triplet *t, size_t nt);

/* Maximum-likelihood θ for model kind on the responses t[nt] given X:
 * a scan over 49 log-spaced values in [1e-4 s, 1e2 s], s the mean squared
 * distance between the points of X, refined by golden-section search on ln θ
 * between the neighbours of the best scan point (for the softmax the
 * log-likelihood is concave in 1/τ, so the maximum is global).  Writes *info
 * (the caller's).  Returns 0; -1 with *errmsg (caller frees) if there are no
 * usable responses, an index is out of range, or X has no spread. */
int resp_fit(RespModelKind kind, const double *X, int n, int d, const Triplet *t,
             size_t nt, RespFitInfo *info, char **errmsg);

#endif
