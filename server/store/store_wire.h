/* store_wire.h: the read-only store lookups behind the opaque image URLs and
 * the admin-side trial truth. Neither writes to the database. */
#ifndef TRIAD_STORE_WIRE_H
#define TRIAD_STORE_WIRE_H

#include <stdint.h>

#include "errors.h"
#include "store.h"

typedef struct {
    int64_t trial;          /* row id */
    char kind[16];          /* "training", "test", "validation" */
    int shown[3];           /* stimulus indices at positions 0-2 */
    int64_t salt;           /* the session's secret salt */
    int64_t orig_trial;     /* validation: the original's row id, else 0 */
    int orig_shown[3];      /* ... and its stimuli */
    char orig_public[40];   /* ... and its public id ("" if none) */
    int64_t served_at;      /* ms since the epoch */
    int64_t answered_at;    /* -1 if not answered */
} WireTrial;

/* The served trial public_id of the session with this token, into *out.
 * ERR_NONE; ERR_UNKNOWN_SESSION; ERR_UNKNOWN_TRIAL (no such trial, or not yet
 * served: its images do not exist yet); ERR_INTERNAL with *errmsg. */
ErrCode store_wire_trial(Store *s, const char *token, const char *public_id, WireTrial *out,
                         char **errmsg);

#endif
