/* access.h: who may take part and who may try the admin API (issue 11).
 *
 *   - entry key: with access.entry_key set, POST /api/v1/sessions needs
 *     {"entry_key": KEY} (the page sends the link's key=... parameter);
 *     a missing or wrong key is 403 entry_key, compared in constant time;
 *   - session starts per address: at most access.session_starts_per_ip new
 *     sessions per client address (http_client_addr: the peer, or the client
 *     named by a trusted proxy) per access.session_start_window_s; more is
 *     429 rate_limited with Retry-After. A resumed session or a refused start
 *     does not count. IPv6 clients count per /64 (one subscriber's prefix);
 *   - failed admin logins: after access.admin_failures_per_ip failures from
 *     an address within access.admin_failure_window_s, every admin request
 *     from it is 429 until the window closes (a correct token too: otherwise
 *     guessing would go on). Logging is bounded: the first failure of an
 *     address per window and its lock-out are logged, the rest counted, and
 *     at most 10 such lines a minute are written overall.
 */
#ifndef TRIAD_ACCESS_H
#define TRIAD_ACCESS_H

#include <jansson.h>

#include "config.h"
#include "http.h"

typedef struct Access Access;

/* A new gate for cfg (borrowed; must outlive it). NULL without memory. */
Access *access_new(const AccessConfig *cfg);

/* Frees a; NULL is fine. */
void access_free(Access *a);

/* Checks a session start's entry key (body borrowed) and reserves one start
 * for the client's address, whose key goes to addr_key[64]. Returns 0 to go
 * on, or -1 when an error reply was queued (*ret is its result). */
int access_session_gate(Request *r, json_t *body, char addr_key[64], enum MHD_Result *ret);

/* Gives back the reservation of a start that created no session. */
void access_session_release(Request *r, const char *addr_key);

/* Before an admin token is checked: returns 0 to go on, or -1 when the
 * address is locked out and a 429 was queued (*ret is its result). */
int access_admin_gate(Request *r, enum MHD_Result *ret);

/* Counts a failed admin authentication (why: for the log) from r's client. */
void access_admin_failed(Request *r, const char *why);

/* Queues a 429 rate_limited error with Retry-After: retry_s. */
enum MHD_Result access_reply_rate_limited(Request *r, int retry_s, const char *message);

#endif
