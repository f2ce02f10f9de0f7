/* reconcile.h: the platforms' own records of who submitted, parsed
 * for `triad reconcile`.
 *
 *   mturk     the Requester site's batch results CSV ("Download CSV" of a
 *             batch): columns WorkerId, AssignmentId, AssignmentStatus
 *             (Submitted, Approved, Rejected) and, from the page's submit
 *             form, Answer.completion_code;
 *   prolific  the study's submissions export: columns "Participant id",
 *             "Submission id" (the SESSION_ID the link carried), "Status"
 *             (APPROVED, AWAITING REVIEW, RETURNED, TIMED-OUT, REJECTED, ...)
 *             and "Completion code".
 * Header names are matched without regard to case; other columns are ignored.
 * The platform is recognised from the header when not given.
 *
 * Worker and assignment ids are read in the platform's form (platform_id.h).
 * A record confirms a session when its worker and assignment are the session's
 * (a session without an assignment id: the worker's only record), its status
 * is a submission (MTurk Submitted or Approved; Prolific APPROVED or AWAITING
 * REVIEW), the session has finished, and the record holds the code the session
 * showed (store_reconcile.c; no code in the record: no confirmation).
 */
#ifndef TRIAD_RECONCILE_H
#define TRIAD_RECONCILE_H

typedef enum { PLATFORM_UNKNOWN = -1, PLATFORM_MTURK = 0, PLATFORM_PROLIFIC = 1 } Platform;

typedef struct {
    char *worker_id;       /* owned by the array */
    char *assignment_id;   /* "" when the file has none */
    char *status;
    char *completion_code; /* NULL when the file has none */
    int line;
} PlatformRecord;

/* "mturk", "prolific"; NULL for PLATFORM_UNKNOWN. */
const char *platform_name(Platform p);
Platform platform_from_name(const char *s);

/* Parses text (borrowed). *platform: the platform, or PLATFORM_UNKNOWN to
 * recognise it (then set). Returns 0 with *recs (free with
 * platform_records_free) and *n, or -1 with *errmsg (caller frees) naming the
 * line or the missing column. */
int reconcile_parse(const char *text, Platform *platform, PlatformRecord **recs, int *n,
                    char **errmsg);

void platform_records_free(PlatformRecord *recs, int n);

/* Whether a record's status counts as submitted on that platform. */
int reconcile_status_submitted(Platform p, const char *status);

#endif
