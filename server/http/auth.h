/* auth.h: the admin Bearer token check. */
#ifndef TRIAD_AUTH_H
#define TRIAD_AUTH_H

#include <stddef.h>

/* Whether the Authorization header value (NULL if absent) is exactly
 * "Bearer <token>". The comparison takes time that depends only on the
 * length of the expected token, not on where a guess differs. */
int auth_bearer_ok(const char *header, const char *token);

/* The shortest admin token the server accepts at start. */
#define AUTH_MIN_TOKEN_LEN 16

#endif
