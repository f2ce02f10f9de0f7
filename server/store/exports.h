/* exports.h: the admin downloads built on the store: responses as JSON,
 * participants CSV, the MTurk assignments CSV (batch review upload), and the
 * embedding CSV. Each fills *body (malloc'd, *len bytes, the caller's) and
 * returns 0, or -1 with *errmsg set (caller frees). Columns: README
 * "Exports". The responses CSV itself is store_export_csv. */
#ifndef TRIAD_EXPORTS_H
#define TRIAD_EXPORTS_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "store.h"

/* The responses CSV (store_export_csv) as JSON: {experiment, cleaned, count,
 * columns, responses: [{column: value}]} with numbers for the numeric columns
 * and null for empty fields. */
int exports_responses_json(Store *s, int cleaned, char **body, size_t *len, char **errmsg);

/* One row per session, the fields of GET /admin/participants. */
int exports_participants_csv(Store *s, int64_t now, char **body, size_t *len, char **errmsg);

/* HITId,AssignmentId,WorkerId,Approve,Reject for every finished session with
 * a real assignment id; reject_mask as in mturk.h. */
int exports_assignments_csv(Store *s, int64_t now, int reject_mask, char **body, size_t *len,
                            char **errmsg);

/* Parses "validation,training" / "none" into a reject mask; -1 if unknown. */
int exports_reject_mask(const char *spec);

/* Prolific's review file: one row per finished Prolific session,
 * participant_id,submission_id,study_id,outcome,completion_code,action,reason
 * with action APPROVE, REJECT (reject_mask as for MTurk) or SCREENED_OUT.
 * *body is the caller's to free. Returns 0 or -1 + *errmsg. */
int exports_prolific_csv(Store *s, int64_t now, int reject_mask, char **body, size_t *len,
                         char **errmsg);

/* An embedding object (borrowed; from GET /admin/embedding: "points"
 * [{id, x}] or "coordinates" {id: [..]}) as CSV: id,index,dim_1..dim_d,
 * with `index` the stimulus position in `ids` (borrowed, n_ids; -1 when not
 * listed). -1 + *errmsg when it holds no coordinates. */
int exports_embedding_csv(json_t *embedding, const char *const *ids, int n_ids, char **body,
                          size_t *len, char **errmsg);

/* The triplets added by `triad import`, as classic CSV with stimulus ids:
 * head,near,far,worker_id,source,line (head is closer to near than to far),
 * in source then line order; `triad fit` reads it as classic data. */
int exports_imported_csv(Store *s, char **body, size_t *len, char **errmsg);

#endif
