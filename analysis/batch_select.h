/* batch_select.h: candidate triplets for the next batch and the choice of a
 * batch from their information gain ("Selection").
 *
 * Triplets are unordered: abc[3q..3q+2] with a < b < c, stimuli in [0, n).
 *
 * Candidates: every unordered triplet not yet asked when C(n,3) <=
 * full_limit, otherwise random_candidates distinct unasked triplets drawn
 * uniformly.
 *
 * Selection rule (keeps every stimulus represented).  With B the batch size
 * and fair = 3B/n the number of appearances each stimulus would have in a
 * balanced batch:
 *   1. floor: round-robin over the stimuli, each stimulus still below
 *      ceil(min_share · fair) appearances takes its highest-IG candidate not
 *      yet chosen, until every stimulus reaches the floor or runs out;
 *   2. the rest of the batch is filled by decreasing IG;
 *   in both steps a triplet is skipped if one of its stimuli already has
 *   ceil(max_share · fair) appearances (the cap);
 *   3. if the cap leaves the batch short, it is filled by decreasing IG
 *      without the cap.
 * Ties in IG are broken by the triplet's rank, so the choice is
 * deterministic.
 */
#ifndef TRIAD_BATCH_SELECT_H
#define TRIAD_BATCH_SELECT_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    uint64_t full_limit;      /* score all unasked triplets when C(n,3) <= this (2e6) */
    size_t random_candidates; /* otherwise this many random ones (100000) */
    double min_share;         /* floor as a fraction of the fair share (0.25) */
    double max_share;         /* cap as a multiple of the fair share (3.0) */
} SelectSettings;

/* Fills *s (the caller's) with the defaults above. */
void select_default_settings(SelectSettings *s);

/* C(n,3). */
uint64_t select_num_triplets(int n);

/* The rank of the unordered triplet {a,b,c} in colex order, C(c,3)+C(b,2)+a
 * after sorting; any order of arguments. */
uint64_t select_rank(int a, int b, int c);

/* The candidates: unordered triplets of [0,n) not in asked (asked[3*na],
 * any order within a triplet, borrowed; duplicates fine).  seed drives the
 * random candidate set.  Returns 0 with *abc_out (3 * *nc_out ints, caller
 * frees; may be empty) or -1 with *errmsg (caller frees). */
int select_candidates(int n, const int *asked, size_t na, const SelectSettings *s,
                      uint64_t seed, int **abc_out, size_t *nc_out, char **errmsg);

/* Chooses min(batch_size, nc) candidates by the rule above from abc[3*nc]
 * and their ig[nc] (borrowed).  Writes the indices of the chosen candidates,
 * in decreasing IG, to chosen[] (the caller's, room for batch_size) and their
 * number to *nchosen.  Returns 0, or -1 with *errmsg on bad arguments or out
 * of memory. */
int select_batch(int n, const int *abc, const double *ig, size_t nc, int batch_size,
                 const SelectSettings *s, size_t *chosen, size_t *nchosen, char **errmsg);

/* A uniformly random batch of min(batch_size, unasked) distinct unasked
 * triplets (the random selector; batch 1).  Same ownership as
 * select_candidates. */
int select_random(int n, const int *asked, size_t na, int batch_size, uint64_t seed,
                  int **abc_out, size_t *n_out, char **errmsg);

#endif
