/* lapack.h: the one door to LAPACK and BLAS.
 *
 * Everything numeric in triad that needs an eigensolver or a matrix product
 * goes through here, so the Fortran names, integer widths and workspace
 * queries live in one file.  Matrices are dense, column-major, n x n.
 */
#ifndef TRIAD_LAPACK_H
#define TRIAD_LAPACK_H

#include <stddef.h>

/* Reusable workspace for symmetric eigendecompositions of order n. */
typedef struct EigWork EigWork;

/* Allocates a workspace for order n (queries LAPACK once). NULL on failure. */
EigWork *eig_work_new(int n);
/* Frees it; NULL is fine. */
void eig_work_free(EigWork *w);

/* All eigenpairs of the symmetric matrix a (n x n, column-major, borrowed,
 * not modified).  Writes eigenvalues in ascending order to evals[n] and the
 * orthonormal eigenvectors as columns of evecs[n*n] (both the caller's).
 * Returns 0, or -1 if LAPACK's dsyevr reports failure. */
int eig_sym(EigWork *w, const double *a, double *evals, double *evecs);

/* Projects the symmetric matrix a (n x n, in place) onto the PSD cone:
 * a <- U max(Λ, 0) Uᵀ.  Returns 0, or -1 on an eigensolver failure. */
int psd_project(EigWork *w, double *a);

/* The PSD projection in stages, for large n, so that two threads can share it
 * (the result is the same whether the parts run one after the other or at
 * once):
 *   m = psd_reduce(w, a)          Householder reduction of a (dsytrd, lower
 *                                 triangle; a is overwritten by the reflectors)
 *                                 and m, the count of positive eigenvalues
 *                                 (Sturm count of the tridiagonal matrix);
 *   psd_part(w, a, part, nparts)  for each part in [0, nparts), independently:
 *                                 its share of the m largest eigenpairs by
 *                                 MRRR (dstemr, RANGE = 'I'), back-transformed
 *                                 with a's reflectors (dormtr) and scaled by
 *                                 √max(λ, 0);
 *   psd_assemble(w, a)            a <- Σ λ⁺ u uᵀ over those pairs (dsyrk),
 *                                 the lower triangle only (the caller mirrors
 *                                 it, in parts if it likes).
 * Only the m positive eigenpairs are computed, with MRRR (dsyevr switches to
 * bisection and inverse iteration for a subset).  nparts ≤ PSD_PARTS.
 * psd_reduce returns m ≥ 0 or -1, psd_part 0 or -1 (LAPACK failure). */
#define PSD_PARTS 2
int psd_reduce(EigWork *w, double *a);
int psd_part(EigWork *w, const double *a, int part, int nparts);
void psd_assemble(EigWork *w, double *a);

/* Cholesky factor of the symmetric positive definite a (n x n, column-major,
 * in place): the lower triangle becomes L with a = L Lᵀ (dpotrf); the strict
 * upper triangle is left as it was.  Returns 0, or -1 if a is not positive
 * definite (or n < 1). */
int chol_factor(int n, double *a);

/* Solves (L Lᵀ) x = b for nrhs right-hand sides with the factor of
 * chol_factor (borrowed); b (n x nrhs, column-major) is overwritten by x
 * (dpotrs).  Returns 0, or -1 on bad arguments. */
int chol_solve(int n, const double *L, double *b, int nrhs);

#endif
