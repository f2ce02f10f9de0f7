/* sdpa.h: the GNMDS program (Eq. 7-8) as an SDPA sparse file for CSDP, the
 * independent interior-point reference ("Verification").
 *
 * CSDP solves  max tr(C X)  s.t.  tr(A_i X) = a_i,  X ⪰ 0.  We write
 * X = diag(K, L) with K the n x n Gram block and L a diagonal block holding
 * one slack ξ_t per response and one surplus s_c per constraint:
 *     ⟨A_tc, K⟩ + ξ_t - s_c = 1,    C = diag(-λ I, -w_t on ξ, 0 on s),
 * so CSDP's optimum is minus ours.  The centring Σ K = 0 is left out for
 * λ > 0: distances ignore translations and Tr(JKJ) ≤ Tr K, so the optimum
 * value is unchanged and the optimal K is centred anyway; for λ = 0 it is
 * written as an extra equality.
 */
#ifndef TRIAD_SDPA_H
#define TRIAD_SDPA_H

#include <stddef.h>

#include "triplets.h"

/* Writes the program for t[0..count) (borrowed; identical records may
 * repeat, they are merged) at weight λ to path.  Returns 0 or -1 with
 * *errmsg set (caller frees). */
int sdpa_write(const char *path, int n, const Triplet *t, size_t count, double lambda,
               char **errmsg);

/* Reads the K block (block 1 of the primal matrix, matno 2) of a CSDP
 * solution file into K (n*n, the caller's, column-major, symmetric).
 * Returns 0 or -1 with *errmsg set. */
int sdpa_read_solution(const char *path, int n, double *K, char **errmsg);

typedef struct {
    int exit_code;     /* csdp's: 0 solved, 3 partial success, others failures */
    double objective;  /* our sign: λ Tr K + Σ w ξ, from CSDP's primal value */
    double dual;       /* CSDP's dual objective, our sign */
    double seconds;    /* wall-clock time of the csdp run */
} CsdpResult;

/* Runs `csdp` (csdp_path, e.g. "/usr/bin/csdp"; borrowed) on the program in
 * temporary files, single-threaded, and reads back K (n*n, may be NULL).
 * Returns 0 when csdp ran and gave a solution (check exit_code), or -1 with
 * *errmsg set (not installed, crashed, unreadable output). */
int csdp_solve(const char *csdp_path, int n, const Triplet *t, size_t count, double lambda,
               double *K, CsdpResult *res, char **errmsg);

#endif
