/* triplet_draw.h: uniform draws of unordered triplets, and their ranks. */
#ifndef TRIAD_TRIPLET_DRAW_H
#define TRIAD_TRIPLET_DRAW_H

#include <stdint.h>

/* Draws n distinct unordered triplets of N stimuli uniformly, avoiding the
 * sorted list asked[n_asked] while possible (see above). Writes them sorted
 * (a < b < c, lexicographic) to out[n] (the caller's). Returns the number
 * written (n unless C(N,3) < n), or -1 on no memory. */
int triplets_draw(uint64_t seed, int N, int n, const int (*asked)[3], int n_asked, int (*out)[3]);

/* Rank of {a < b < c} among all C(N,3) triplets in lexicographic order, and back. */
int64_t triplet_rank(int N, int a, int b, int c);
void triplet_unrank(int N, int64_t r, int *a, int *b, int *c);

#endif
