/* access.h: who may take part and who may try the admin API.
 *
 *   - entry key: with access.entry_key set, POST /api/v1/sessions needs
 *     {"entry_key": KEY} (the page sends the link's key=... parameter);
 *     a missing or wrong key is 403 entry_key, compared in constant time;
 *   - session starts per address: at most access.session_starts_per_ip new
 *     sessions per client address (the TCP peer, or the client
 *     named by a trusted proxy) per access.session_start_window_s; more is
 *     429 rate_limited with Retry-After. A resumed session or a refused start
 *     does not count. IPv6 clients count per /64 (one subscriber's prefix);
 *   - failed admin logins: after access.admin_failures_per_ip failures from
 *     an address within access.admin_failure_window_s, every further failure
 *     from it is 429 until the window closes; the correct token is checked
 *     first and always passes (http.c's dispatch). Logging is bounded: the first failure of an
 *     address per window and its lock-out are logged, the rest counted, and
 *     at most 10 such lines a minute are written overall.
 */
#ifndef TRIAD_ACCESS_H
#define TRIAD_ACCESS_H

#include "config.h"

typedef struct Access Access;

/* A new gate for cfg (borrowed; must outlive it). NULL without memory. */
Access *access_new(const AccessConfig *cfg);

/* Frees a; NULL is fine. */
void access_free(Access *a);

/* The counting key of a client address (http_client_addr's text) into
 * out[64]: the address, an IPv6 one cut to its /64. */
void access_addr_key(const char *addr, char out[64]);

/* Whether given (NULL = none) is the entry key, compared in constant time;
 * 1 when no entry key is set or a is NULL. */
int access_entry_key_ok(const Access *a, const char *given);

/* Reserves one session start for addr_key (access_addr_key's): 0, or -1 when
 * the address has used its starts (*retry_s: when to try again). */
int access_session_reserve(Access *a, const char *addr_key, int *retry_s);

/* Gives back the reservation of a start that created no session; a NULL a
 * or an empty key is fine. */
void access_session_release(Access *a, const char *addr_key);

/* Whether the client at addr is locked out of the admin API (*retry_s: for
 * how long); 0 if a is NULL. */
int access_admin_locked(Access *a, const char *addr, int *retry_s);

/* Counts a failed admin authentication (why, method and url: for the log)
 * from addr; with a NULL a it only logs. */
void access_admin_failed(Access *a, const char *addr, const char *method, const char *url,
                         const char *why);

#endif
