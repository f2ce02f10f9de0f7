/* mturk.h: Amazon Mechanical Turk glue that needs no network: the
 * ExternalQuestion XML for a HIT, and the review decision per session that
 * the assignments CSV export (batch review upload) is made of. */
#ifndef TRIAD_MTURK_H
#define TRIAD_MTURK_H

#include <stddef.h>

/* The namespace of the ExternalQuestion schema (2006-07-14, still current). */
#define MTURK_EXTERNAL_QUESTION_NS \
    "http://mechanicalturk.amazonaws.com/AWSMechanicalTurkDataSchemas/2006-07-14/ExternalQuestion.xsd"

/* Build the ExternalQuestion XML document for `url` (borrowed), shown in a
 * frame `frame_height` pixels high (0 lets MTurk fit the frame to the window).
 * MTurk only accepts https URLs; `allow_http` lets http through for local
 * dry runs. The URL is XML-escaped. On success *out is a malloc'd,
 * NUL-terminated document (caller frees) and 0 is returned; on error -1 with
 * *errmsg set (caller frees). */
int mturk_external_question(const char *url, int frame_height, int allow_http, char **out,
                            char **errmsg);

/* Append `s` to the malloc'd buffer *buf (length *len, capacity *cap) with the
 * five XML special characters escaped. Returns 0, or -1 if out of memory. */
int mturk_xml_escape(char **buf, size_t *len, size_t *cap, const char *s);

/* What the requester should do with a finished session's assignment. */
typedef enum { MTURK_APPROVE = 0, MTURK_REJECT = 1, MTURK_SKIP = 2 } MturkDecision;

/* Which outcomes are rejected (bit flags); the default rejects validation only:
 * a worker who failed training did all the work we let them do. */
enum { MTURK_REJECT_VALIDATION = 1, MTURK_REJECT_TRAINING = 2 };

/* Decide a session's review row. `outcome` is the session outcome/state
 * string (borrowed); `assignment_id` may be NULL. Unfinished sessions, and
 * sessions without a real assignment id (non-MTurk, preview), are skipped.
 * For a rejection, *reason (caller frees) explains it to the worker using the
 * numbers given: training errors / max, validation consistency / minimum
 * (negative values mean unknown). */
MturkDecision mturk_decide(const char *outcome, const char *assignment_id, int reject_mask,
                           int training_errors, int training_max_errors, double consistency,
                           double min_consistency, char **reason);

#endif
