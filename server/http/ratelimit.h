/* ratelimit.h: bounded per-key event counters over fixed windows:
 * session starts per client address, failed admin logins per address.
 *
 * Each key gets a window that opens at its first event and lasts window_ms;
 * within it at most `limit` events are allowed. The table holds at most
 * 2^14 keys: when the probe sequence of a new key is full of live keys, the
 * one under its limit whose window opened first is evicted (memory stays
 * bounded whatever the number of addresses). A key over its limit is never
 * evicted, so no flood of new keys lifts a block; a new key that finds only
 * such keys is allowed and not counted. Thread-safe.
 */
#ifndef TRIAD_RATELIMIT_H
#define TRIAD_RATELIMIT_H

#include <stdint.h>

typedef struct RateLimit RateLimit;

/* A new limiter: limit events per window_ms (limit 0 = no limit: every hit is
 * allowed and nothing is stored). NULL without memory. */
RateLimit *ratelimit_new(int limit, int64_t window_ms);

/* Frees rl; NULL is fine. */
void ratelimit_free(RateLimit *rl);

/* Counts one event of key (borrowed, copied up to 63 bytes) at now_ms.
 * Returns 1 when it is allowed, 0 when the key is over its limit (then the
 * event is not counted and *retry_after_s, if non-NULL, gets the seconds until
 * the window closes, at least 1). *count (may be NULL) gets the count in the
 * window, this event included when allowed. */
int ratelimit_hit(RateLimit *rl, const char *key, int64_t now_ms, int *retry_after_s, int *count);

/* Whether key is over its limit now (without counting); *retry_after_s as above. */
int ratelimit_blocked(RateLimit *rl, const char *key, int64_t now_ms, int *retry_after_s);

/* Takes back one allowed event of key (e.g. a session start that created
 * nothing). No-op if the key has none. */
void ratelimit_refund(RateLimit *rl, const char *key);

#endif
