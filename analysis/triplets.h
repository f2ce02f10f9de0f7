/* triplets.h: the response records every analysis module works on.
 *
 * Two kinds of comparison reach the solver:
 *   TRIPLET_ODD      the paper's modified 2AFC (§4): of {i, j, k} the pair
 *                    (i, j) was chosen as most alike, k is the odd one out.
 *                    Eq. 8: D_jk - D_ij >= 1 - xi and D_ik - D_ij >= 1 - xi.
 *   TRIPLET_CLASSIC  "head i is closer to j than to k": D_ik - D_ij >= 1 - xi.
 * Stimuli are 0-based indices; w is the number of identical responses
 * aggregated into the record (1 for a single answer).
 */
#ifndef TRIAD_TRIPLETS_H
#define TRIAD_TRIPLETS_H

typedef enum { TRIPLET_ODD = 0, TRIPLET_CLASSIC = 1 } TripletKind;

typedef struct {
    int i, j, k;      /* ODD: pair (i,j), odd k.  CLASSIC: head i, near j, far k. */
    TripletKind kind;
    double w;         /* weight: count of identical responses */
} Triplet;

#endif
