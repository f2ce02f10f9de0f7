/* embedding.h: from the Gram matrix K to coordinates (Eq. 9), the variance
 * each component explains, the dimension choice (§5.2), and the majority
 * agreement of an embedding with held-out responses (§5.2, Fig. 3).
 */
#ifndef TRIAD_EMBEDDING_H
#define TRIAD_EMBEDDING_H

#include <stddef.h>

#include "triplets.h"

typedef struct {
    int n, d;            /* points; dimensions kept */
    double *X;           /* n*d, row-major (X[i*d + c]), owned */
    double *eigenvalues; /* n eigenvalues of K, decreasing, negatives clipped to 0, owned */
    double *explained;   /* n fractions eigenvalue / Σ eigenvalues, owned */
} Embedding;

/* X = U·Σ^½ (Eq. 9) with components in decreasing order of eigenvalue.
 * K (n*n, column-major, symmetric, borrowed).  dims > 0 keeps that many
 * (at most n); dims = 0 keeps the smallest d whose components hold at least
 * min_variance (e.g. 0.99) of Σ eigenvalues (at least 1).  Each coordinate
 * column is signed so that its largest-magnitude entry is positive (the
 * eigenvectors' sign is arbitrary).  *out is the caller's (free with
 * embedding_free).  Returns 0 or -1 with *errmsg set. */
int embedding_from_gram(int n, const double *K, int dims, double min_variance, Embedding *out,
                        char **errmsg);

/* Frees what e owns and zeroes it; NULL is fine. */
void embedding_free(Embedding *e);

/* Smallest d (≥ 1) with explained[0] + ... + explained[d-1] ≥ min_variance. */
int embedding_choose_dimension(const double *explained, int n, double min_variance);

typedef struct {
    size_t triplets; /* distinct triplets (unordered for ODD; head + pair for CLASSIC) */
    size_t ties;     /* of those, without a strict majority answer: not scored */
    size_t agree;    /* scored triplets whose majority answer the embedding reproduces */
    double agreement; /* agree / (triplets - ties); 0 if none scored */
} MajorityResult;

/* Groups the responses t[0..count) by triplet, takes the majority answer of
 * each (by weight), and counts how many the embedding reproduces: for ODD,
 * the pair with the strictly smallest distance is the chosen pair; for
 * CLASSIC, the strictly nearer of the two to the head.  Equal distances
 * count as disagreement.  X is n*d row-major (borrowed).  Returns 0, or -1
 * with *errmsg set (an index out of range, no memory). */
int majority_agreement(int n, int d, const double *X, const Triplet *t, size_t count,
                       MajorityResult *out, char **errmsg);

#endif
