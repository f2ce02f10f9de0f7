/* store_embedding.h: the adaptive selector's rows in the store (table
 * `embeddings`, sql/002_adaptive.sql) and the admin views built on them:
 * GET /api/v1/admin/batches and GET /api/v1/admin/embedding.
 *
 * Same locking as the rest of the Store: every call takes the store mutex,
 * writes run in one transaction. The selector calls these from the scheduler
 * thread, the handlers from HTTP threads.
 */
#ifndef TRIAD_STORE_EMBEDDING_H
#define TRIAD_STORE_EMBEDDING_H

#include <jansson.h>

#include "adaptive.h"
#include "store.h"

/* Writes (or, for the same kind and batch, replaces) one fit: r's K, X,
 * eigenvalues and figures (borrowed), with metrics (borrowed JSON object,
 * stored as text).  kind is "batch" or "final".  0 or -1 + *errmsg. */
int store_embedding_put(Store *s, const char *kind, int batch, int responses,
                        const AdaptiveResult *r, const char *noise_model, json_t *metrics,
                        int64_t now, char **errmsg);

/* The K of the newest fit for n stimuli, for a warm start after a restart:
 * 1 with *K (n*n column-major, caller frees), 0 if there is none, -1 + *errmsg. */
int store_embedding_latest_K(Store *s, int n, double **K, char **errmsg);

/* {batches: [...]}: one entry per batch (index, state, selector, times,
 * triplet count, the selector's metrics, and its triplets as stimulus ids
 * with their information gain), plus, for adaptive batches, the embedding
 * the choice used (dims, λ, objective, noise, eigenvalues, X; K too when
 * with_K).  *out is the caller's.  0 or -1 + *errmsg. */
int store_batches_json(Store *s, int with_K, json_t **out, char **errmsg);

/* {experiment_state, current, final}: current = the newest fit (any kind),
 * final = the fit stored at convergence or null; each with batch,
 * responses, dims, λ, objective, noise, coordinates by stimulus id,
 * eigenvalues and variance explained (each eigenvalue / trace).  0 or -1. */
int store_embedding_json(Store *s, json_t **out, char **errmsg);

/* {fits: [...]}: every stored fit, light (no K, no X), in batch order with
 * the final fit last: kind, batch, responses, dims, λ, objective, noise and
 * the stored metrics object.  A 'batch' fit with batch b was fitted when
 * batch b-1 completed (it chose batch b); the 'final' fit with batch b when
 * batch b, the last, completed.  *out is the caller's.  0 or -1 + *errmsg. */
int store_fits_json(Store *s, json_t **out, char **errmsg);

/* The λ of the newest final fit in the database at path, read through a
 * read-only connection of its own (no store open, no migration; for
 * `triad fit --config` while the server may run). 1 with *lambda, 0 if the
 * file or a final fit is missing. */
int store_final_lambda_at(const char *path, double *lambda);

#endif
