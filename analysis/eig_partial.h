/* eig_partial.h: the few largest eigenpairs of a dense symmetric matrix by
 * Lanczos, and a Cholesky proof that its largest eigenvalue is at most θ.
 *
 * For large n the GNMDS solver (gnmds.c) needs from an n x n matrix only its
 * top eigenpairs (the directions a dual repair or polish acts on) and a
 * certified upper bound on the largest
 * eigenvalue (the dual bound of gnmds.h).  A full dsyevr costs O(n³) with a
 * large constant (0.30 s at n = 1,000); Lanczos costs O(n²) per step, and a
 * successful Cholesky factorisation of θI - A (n³/3 flops, 17x cheaper than
 * dsyevr at n = 1,000) proves θ ≥ λ_max(A) with the rounding error of the
 * factorisation accounted for.
 *
 * Matrices are dense, column-major, n x n, full (both triangles) storage.
 */
#ifndef TRIAD_EIG_PARTIAL_H
#define TRIAD_EIG_PARTIAL_H

/* Reusable Lanczos and Cholesky workspace of order n, with a Krylov basis of
 * at most mmax vectors (mmax ≥ 2; capped at n). */
typedef struct EigPartial EigPartial;

/* Allocates a workspace; NULL on failure or bad arguments. */
EigPartial *eigp_new(int n, int mmax);
/* Frees it; NULL is fine. */
void eigp_free(EigPartial *w);

/* Up to k largest eigenpairs of the symmetric a (borrowed), by Lanczos with
 * full reorthogonalisation from a fixed pseudo-random start; with centred = 1
 * the Krylov space is kept orthogonal to the all-ones vector (for matrices
 * with a·1 = 0 or 1ᵀa = 0 this drops the trivial direction).  Stops when the
 * k Ritz residuals ‖a v - θ v‖ are at most tol·‖a‖ or the basis is full.
 * Writes the Ritz values ascending to evals[0..m) and the orthonormal Ritz
 * vectors as columns of evecs (n x m), both the caller's, m = the return
 * value (m ≤ k; fewer when the basis is smaller than k), and their residual
 * norms ‖a v - θ v‖ to resid[0..m) (may be NULL).  Ritz values are lower
 * bounds on the eigenvalues they approximate, never certified upper bounds.
 * Returns -1 on a LAPACK failure or a non-finite matrix. */
int eigp_top(EigPartial *w, const double *a, int k, int centred, double tol, double *evals,
             double *evecs, double *resid);

/* Certified upper bound on λ_max(a): finds θ with θ ≥ floor and θ ≥ est, and
 * proves λ_max(a) ≤ θ by a successful Cholesky factorisation of
 * (θ - δ)I - a, δ the factorisation's backward-error bound (Higham, Thm 10.5:
 * (n+1)u·n·(|θ| + ‖a‖∞)).  Tries θ = floor first when est + slack ≤ floor
 * (so that "λ_max ≤ floor" is proven exactly), then est plus a slack that
 * grows by 100x per failure, four tries in all.  est is the caller's estimate
 * (e.g. the top Ritz value of eigp_top, which is ≤ λ_max), slack starts at
 * max(slack0, 1e-10·‖a‖∞).  Writes θ to *theta and returns 0, or returns 1
 * when every try failed (the caller then needs a full eigendecomposition),
 * floor may be -INFINITY;
 * -1 on a non-finite matrix.  a is not modified. */
int eigp_max_bound(EigPartial *w, const double *a, double est, double slack0, double floor,
                   double *theta);

#endif
