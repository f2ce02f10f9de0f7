/* space_source.h: where a perceptual space's embedding comes from: a file
 * written by `triad fit` (JSON or CSV), or the experiment's final fit in the
 * store (table `embeddings`, kind 'final').  Used by space_live.c and
 * cmd_space.c. */
#ifndef TRIAD_SPACE_SOURCE_H
#define TRIAD_SPACE_SOURCE_H

#include <stdint.h>

#include "store.h"

typedef struct {
    int n, cols;       /* points; coordinates per point */
    char **ids;        /* n stimulus ids, owned */
    double *X;         /* n*cols row-major, owned */
    double *explained; /* n fractions of Σ eigenvalues, owned; NULL if unknown */
    double lambda;     /* the fit's λ; negative if unknown */
    int batch;         /* store: the batch of the final fit; else 0 */
    int64_t created_at;/* store: when the final fit was stored (ms); else 0 */
} SpaceSource;

/* Frees what src owns and zeroes it; NULL is fine. */
void space_source_free(SpaceSource *src);

/* Reads the JSON of `triad fit` (ids, coordinates, variance_explained or
 * eigenvalues, lambda) or a CSV "id,x1,...,xd" (an "index" column, as in the
 * server's embedding.csv, is skipped).  0, or -1 with *errmsg (the caller
 * frees) naming the file. */
int space_source_read(const char *path, SpaceSource *out, char **errmsg);

/* The newest final fit of the store, ids from the store's stimulus order
 * (ids, n borrowed).  Returns 1 with *out filled, 0 if there is none, or if
 * its created_at equals known_created_at (nothing new: *out untouched), -1
 * with *errmsg. */
int space_source_final(Store *s, const char *const *ids, int n, int64_t known_created_at,
                       SpaceSource *out, char **errmsg);

#endif
