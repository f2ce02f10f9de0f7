/* monitor.h: the admin monitoring views built on the store: status with
 * progress and an ETA, the convergence series, and participants with the
 * reason for their outcome. Replies are new jansson objects, the caller's.
 * Shapes: server/README.md, "Admin endpoints". */
#ifndef TRIAD_MONITOR_H
#define TRIAD_MONITOR_H

#include <jansson.h>
#include <stdint.h>

#include "store.h"

/* How far back the response rate behind the ETA looks: this window, or the
 * time since the first session started if shorter, but at least the minimum. */
#define MONITOR_RATE_WINDOW_S 3600
#define MONITOR_RATE_MIN_S 60

/* store_status_json plus "progress" {responses_collected, responses_needed,
 * responses_per_hour, window_s, eta_s, batch_eta_s}, "participants.in_progress",
 * "sampling" {batch_size, responses_per_triplet, max_iterations,
 * min_mean_info_gain}, "stimuli" [{id, image}] and "imported_triplets" (the
 * count `triad import` added), and "server_log" (monitor_log_json of the
 * MONITOR_LOG_RECENT newest). 0, or -1 + *errmsg. */
int monitor_status_json(Store *s, int64_t now, json_t **out, char **errmsg);

#define MONITOR_LOG_RECENT 20

/* The server's recent warnings and errors (log.h), a new reference or NULL:
 * {warnings, errors (counts since the start), recent: [{at, level
 * ("warn"|"error"), message}], newest first, at most max}. */
json_t *monitor_log_json(int max);

/* {series: [{batch, state, selector, responses_accepted,
 * responses_accepted_cumulative, mean_ig, fit, responses_fitted, lambda,
 * dims, training_error, cv_error, cv_error_sd}], lambda_cv: {...} | null,
 * timeline: [[t_s, accepted_test_responses_so_far]]}.  mean_ig is the
 * batch's (scored when it was chosen); fit .. cv_error_sd describe the refit
 * on all accepted responses when the batch completed (store_fits_json).
 * Errors are fractions; figures nothing has stored are null. */
int monitor_convergence_json(Store *s, json_t **out, char **errmsg);

/* store_participants_json with "reason" (why the outcome, "" if none) and
 * "duration_s" (start to finish, or to the last activity) on every entry. */
int monitor_participants_json(Store *s, int64_t now, json_t **out, char **errmsg);

/* The reason text for an outcome (malloc'd, caller frees): training errors
 * against the allowed maximum, validation consistency against the minimum,
 * or the abandonment timeout; "" for accepted and unfinished sessions. */
char *monitor_reason(const char *outcome, int training_errors, int training_max_errors,
                     double consistency, double min_consistency, int timeout_s);

/* Milliseconds since the epoch of "YYYY-MM-DDTHH:MM:SS[.mmm]Z"; -1 if malformed. */
int64_t monitor_parse_iso_ms(const char *s);

#endif
