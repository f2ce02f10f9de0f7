/* map_refine.h: the fitted embedding refined to the response model's most
 * probable embedding given the answers.
 *
 * GNMDS (Eq. 7-8) fits hinge constraints: an answer only asks its pair to be
 * closer by a margin, and a triplet answered 3 : 2 is pushed as far as one
 * answered 5 : 0.  The refinement starts from that fit's X (n x d) and
 * maximises
 *
 *     Σ_t w_t ln p(answer_t | X) - Σ_k |X_{·k}|² / (2 σ_k²)
 *
 * with p the response model of response_model.h at its fitted noise θ and
 * σ_k² the mean square of column k of the starting X (the fit's own spread
 * per component, so weak trailing components stay weak).  The answers' split
 * on a triplet then sets how close its pairs are.  Gradient ascent with
 * Barzilai-Borwein steps, a step that loses is halved; it stops when an
 * accepted step gains less than 1e-10 of the objective, after max_iterations,
 * or once the calling thread has spent max_cpu_seconds of CPU on it.  The result is centred and rotated to its principal axes
 * (columns of decreasing variance, each signed to agree with the starting
 * column), as X = U Σ^½ is.  What it gives on simulated and real answers:
 * analysis/README.md, "Refinement".
 */
#ifndef TRIAD_MAP_REFINE_H
#define TRIAD_MAP_REFINE_H

#include <stddef.h>

#include "response_model.h"
#include "triplets.h"

/* Iterations at most by default: about 0.5 s of CPU on the 92,892 MERL
 * training votes in 41 dimensions (tests/README.md has the bench's step CPU). */
#define MAP_REFINE_ITERATIONS 100

typedef struct {
    int iterations;            /* gradient evaluations made */
    double logpost_start;      /* the objective above at the starting X */
    double logpost;            /* ... at the result (before its rotation; the
                                  log-likelihood does not change with it) */
    double mean_loglik_start;  /* Σ w ln p / Σ w at the starting X */
    double mean_loglik;        /* ... at the result */
    int limited;               /* 1: stopped by max_cpu_seconds */
} MapRefineInfo;

/* Refines X (n x d, row-major, in place) on the responses t[nt] (borrowed)
 * under m (borrowed), in at most max_iterations gradient steps (>= 1) and
 * max_cpu_seconds of the thread's CPU (0 = no limit; the step that crosses it
 * is kept if it gains).
 * info may be NULL.  Returns 0; -1 with *errmsg (caller frees) on bad
 * arguments (n < 3, d < 1, an index outside [0, n), no weight, a column of
 * X with no spread) or out of memory, X unchanged. */
int map_refine(const RespModel *m, double *X, int n, int d, const Triplet *t, size_t nt,
               int max_iterations, double max_cpu_seconds, MapRefineInfo *info, char **errmsg);

#endif
