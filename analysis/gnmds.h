/* gnmds.h: the generalized non-metric MDS program of the paper (§5.1, Eq. 7-8)
 * and its first-order solver, with an SCS-style init / solve / finish API.
 *
 * The program, over the Gram matrix K (n x n) of the embedding:
 *
 *   minimise  λ·Tr K + Σ_t w_t·ξ_t
 *   s.t.      ⟨A_tc, K⟩ ≥ 1 - ξ_t  for every constraint c of response t,
 *             ξ ≥ 0,  K ⪰ 0,  K·1 = 0   (Eq. 6: Σ K = 0 with K ⪰ 0)
 *
 * A TRIPLET_ODD response (i,j | k) has two constraints sharing one slack,
 * D_jk - D_ij ≥ 1 - ξ and D_ik - D_ij ≥ 1 - ξ (Eq. 8); a TRIPLET_CLASSIC
 * response (head i, near j, far k) has one, D_ik - D_ij ≥ 1 - ξ.  Here
 * D_ab = K_aa + K_bb - 2 K_ab (Eq. 2).  Eliminating ξ, the primal is
 *
 *   P(K) = λ·Tr K + Σ_t w_t·max(0, 1 - min_c ⟨A_tc, K⟩)   over K ⪰ 0, K·1 = 0,
 *
 * and its dual is: maximise Σ α  over α_tc ≥ 0, Σ_c α_tc ≤ w_t, subject to
 * λ·J - Σ α_tc A_tc ⪰ 0 on the centred subspace (J = I - 11ᵀ/n).  Any α in
 * the box gives the lower bound  Σα·min(1, λ/μ(α))  with μ the largest
 * eigenvalue of Σ α A; the solver stops when the relative gap between P(K)
 * and that bound is at most `tol`, so every "solved" result is certified.
 * The bound is also taken at a "repaired" α' (α with mass removed along the
 * eigenvectors of Σ α A above λ, then re-verified by its own eigenvalues),
 * which is exact for the same reason and closes the gap sooner.
 * At λ = 0 the program has no scale; the bound used there, Σα - Tr K·μ⁺,
 * holds only over {Tr K' ≤ Tr K}, so a λ = 0 result is a KKT-residual
 * solution, not a global certificate: it ends as GNMDS_LOCAL, never SOLVED.
 *
 * The method is over-relaxed ADMM (Boyd et al. 2011) on the split
 * y = A(K), Z = K: a conjugate-gradient solve with A*A + βI, the closed-form
 * prox of each response's hinge, and the exact projection onto
 * {K ⪰ 0, K·1 = 0} with LAPACK's dsyevr (analysis/lapack.h); the penalty ρ is
 * set from λ and the response weight, balanced at the checks towards ‖α‖/‖A(K)‖
 * and, with the whole iterate, kept between solves.  From
 * GNMDS_PARTIAL_N stimuli on (settings.eig_partial), the certificate's μ is a
 * Lanczos estimate proven an upper bound by a Cholesky factorisation
 * (analysis/eig_partial.h), so "solved" keeps its meaning.
 *
 * From GNMDS_PARTIAL_N stimuli on, the Z-step's projection computes only the
 * positive eigenpairs (dsytrd, MRRR in two parts, dormtr; lapack.h's staged
 * projection) and the step's products run in two fixed halves.
 *
 * Threading: a GnmdsSolver is not shared between threads; distinct solvers
 * may run concurrently.  settings.threads = 2 makes one solve use two: a
 * persistent worker thread of the solver runs the Z-step beside the record
 * pass and, from GNMDS_PARTIAL_N stimuli on, one half of every product,
 * vector update and projection part.  The iterates are bit-identical to the
 * one-thread solve's (same iterations, gaps and K).  A solve sets OpenBLAS's
 * process-wide thread count to 1 (threads ≥ 1; 0 leaves it as it is).
 */
#ifndef TRIAD_GNMDS_H
#define TRIAD_GNMDS_H

#include <stddef.h>

#include "triplets.h"

typedef enum {
    GNMDS_SOLVED = 0,          /* certified: relative gap ≤ tol */
    GNMDS_MAX_ITERATIONS = 1,  /* iteration limit hit; K is the best iterate, gap honest */
    GNMDS_TIME_LIMIT = 2,      /* time limit hit; likewise */
    GNMDS_LOCAL = 3,           /* λ = 0: gap ≤ tol, but the bound holds only over
                                  {Tr K' ≤ Tr K} (a KKT residual, not a certificate) */
    GNMDS_NUMERICAL_ERROR = -1 /* eigensolver failure or non-finite values */
} GnmdsStatus;

typedef struct {
    double lambda;       /* trace weight λ ≥ 0 (Eq. 7) */
    double tol;          /* target relative duality gap (default 1e-4) */
    int max_iterations;  /* ADMM iteration limit (default 20000) */
    double max_seconds;  /* wall-clock limit per solve, 0 = none (default 0) */
    double max_cpu_seconds; /* limit on the solving thread's CPU time per solve, 0 = none
                               (default 0): a budget that does not shrink when the
                               machine is busy */
    int check_every;     /* iterations between certificate checks (default 16) */
    int verbose;         /* 0 silent, 1 one line per solve, 2 progress (stderr) */
    int threads;         /* 1 = one thread (default), ≥ 2 = two (see Threading); OpenBLAS
                            is set to 1 thread, except with 0 = one thread and OpenBLAS
                            left unchanged */
    int dual_repair;     /* 1 = also bound with a repaired α (default), 0 = not */
    int eig_partial;     /* the certificate's eigenpairs: 0 = automatic (default: Lanczos
                            and a Cholesky proof of μ from GNMDS_PARTIAL_N stimuli on,
                            dsyevr below), 1 = always Lanczos, -1 = always dsyevr */
    double rho;          /* ADMM penalty: 0 = automatic (default: the rule of λ and the
                            response weight, balanced at the checks), > 0 = fixed */
} GnmdsSettings;

/* From this many stimuli on, eig_partial = 0 means Lanczos (see gnmds.c). */
#define GNMDS_PARTIAL_N 800

typedef struct {
    GnmdsStatus status;
    double objective;      /* P(K) = λ Tr K + Σ w ξ at the returned K */
    double dual_bound;     /* certified lower bound on the optimum (see above) */
    double gap;            /* (objective - dual_bound) / max(1, |objective|) */
    double trace;          /* Tr K */
    double slack;          /* Σ w ξ */
    double training_error; /* weighted fraction of responses K contradicts (ties count as
                              contradicted): ODD pair (i,j) not strictly the closest of the
                              three, CLASSIC D_ij ≥ D_ik */
    int rank;              /* eigenvalues of K above 1e-6 · largest */
    int iterations;        /* ADMM iterations */
    int cg_iterations;     /* conjugate-gradient steps, all iterations together */
    double seconds;        /* wall-clock time of the solve */
    double check_seconds;  /* CPU time (the solving thread's) of the certificate checks */
    /* wall seconds of the ADMM steps' phases: x-step (right-hand side and CG), y-step
     * (the record pass), Z-step (the projection); with two threads the last two overlap */
    double cg_seconds, records_seconds, project_seconds;
} GnmdsInfo;

typedef struct GnmdsSolver GnmdsSolver;

/* The defaults, in one place: λ = 1, tol = 1e-4, ... (see the struct). */
GnmdsSettings gnmds_default_settings(void);

/* Creates a solver for n stimuli (n ≥ 2) and `count` responses t[0..count).
 * The responses are copied (t is borrowed); identical records are merged by
 * adding weights.  Returns NULL with *errmsg set (the caller frees it) on bad
 * input: n < 2, an index outside [0, n), repeated indices in one record, a
 * negative or non-finite weight, or settings out of range.  count may be 0
 * (the optimum is then K = 0).  settings may be NULL for the defaults. */
GnmdsSolver *gnmds_init(int n, const Triplet *t, size_t count, const GnmdsSettings *settings,
                        char **errmsg);

/* Replaces the settings (e.g. the next λ of a path).  Returns 0, or -1 with
 * *errmsg set if they are out of range (the old ones are then kept). */
int gnmds_update_settings(GnmdsSolver *s, const GnmdsSettings *settings, char **errmsg);

/* Solves the program.  warm_K (n*n, column-major, borrowed, may be NULL)
 * starts the iteration from that matrix (it is projected first); with NULL
 * the solver starts from its previous solution, primal and dual, if it has
 * one (so a λ path needs no warm_K), else from zero.  Writes the solution to
 * K_out (n*n, the caller's; may be NULL) and the figures to info (may be
 * NULL).  Returns 0 when a result was produced (check info->status: an
 * iteration or time limit is not an error), or -1 with *errmsg set on a
 * numerical failure. */
int gnmds_solve(GnmdsSolver *s, const double *warm_K, double *K_out, GnmdsInfo *info,
                char **errmsg);

/* Forgets the previous solution, so the next solve without warm_K starts from zero. */
void gnmds_reset(GnmdsSolver *s);

/* Number of stimuli and of distinct (merged) records. */
int gnmds_n(const GnmdsSolver *s);
size_t gnmds_records(const GnmdsSolver *s);

/* Frees the solver; NULL is fine. */
void gnmds_finish(GnmdsSolver *s);

/* Status as text ("solved", "max_iterations", ...); a static string. */
const char *gnmds_status_name(GnmdsStatus status);

/* Primal objective P(K) of an arbitrary symmetric K (not projected) for the
 * responses t at weight λ; for tests and for comparing with CSDP. */
double gnmds_objective(int n, const Triplet *t, size_t count, double lambda, const double *K);

#endif
