/* store_study.h: the store's side of a researcher's own study:
 * whether the study takes a participant (asked before consent), and the
 * answers of the optional end-of-study questions step. */
#ifndef TRIAD_STORE_STUDY_H
#define TRIAD_STORE_STUDY_H

#include <stddef.h>
#include <stdint.h>

#include "csv.h"
#include "errors.h"
#include "store.h"

/* Whether the study takes new participants (*accepting: not converged, the
 * last batch not complete), whether worker_id (may be NULL) already has a
 * session on the same non-empty assignment_id, which a session start resumes
 * (*resumes: consent was given, finished or not), and whether worker_id has
 * taken part already and may not again (*taken_part; never with
 * allow_repeat_workers, nor when it resumes). Borrowed strings. Returns 0,
 * or -1 with *errmsg set. */
int store_study_status(Store *s, const char *worker_id, const char *assignment_id,
                       int *accepting, int *taken_part, int *resumes, char **errmsg);

/* Saves the questions step's answers (answers_json: a JSON object, checked by
 * the caller) for the session with this token, which must be done. Saving
 * twice keeps the first answers (a retried request). ERR_UNKNOWN_SESSION,
 * ERR_NOT_CURRENT (the session is not over yet), ERR_INTERNAL. */
ErrCode store_questions_save(Store *s, const char *token, const char *answers_json, int64_t now,
                             char **errmsg);

/* The saved answers as CSV: session, worker_id, platform, outcome,
 * answered_at, then one column per configured question id, in order.
 * *body is the caller's to free. Returns 0 or -1 + *errmsg. */
int store_questions_csv(Store *s, char **body, size_t *len, char **errmsg);

#endif
