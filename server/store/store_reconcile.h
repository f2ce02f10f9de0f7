/* store_reconcile.h: platform records into the database and the sessions'
 * reconciliation against them (tables of sql/005_field.sql). */
#ifndef TRIAD_STORE_RECONCILE_H
#define TRIAD_STORE_RECONCILE_H

#include <jansson.h>
#include <stdint.h>

#include "reconcile.h"
#include "store.h"

/* Adds (or updates) the n records (borrowed) of platform from file `source`,
 * then reconciles every session against all records held, in one
 * transaction. *summary (the caller's, decref) gets {platform, source,
 * records, confirmed, unmatched, reasons: {reason: count},
 * records_without_session: n, examples: [first 20 such worker ids]}.
 * Returns 0 or -1 with *errmsg. The server may be running. */
int store_reconcile(Store *s, Platform platform, const char *source, const PlatformRecord *recs,
                    int n, int64_t now, json_t **summary, char **errmsg);

#endif
