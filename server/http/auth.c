/* auth.c: constant-time Bearer token comparison. */
#include "auth.h"

#include <string.h>

int auth_bearer_ok(const char *header, const char *token)
{
    if (!header || !token || !token[0])
        return 0;
    /* The scheme is case-insensitive (RFC 7235); the token is not. */
    static const char scheme[] = "bearer ";
    for (size_t i = 0; i < 7; i++) {
        char c = header[i];
        if (c >= 'A' && c <= 'Z')
            c = (char)(c - 'A' + 'a');
        if (c != scheme[i])
            return 0;
    }
    const char *given = header + 7;
    size_t glen = strlen(given), tlen = strlen(token);
    /* volatile: keep the compiler from turning the loop into an early exit. */
    volatile unsigned char diff = (unsigned char)(glen != tlen);
    for (size_t i = 0; i < tlen; i++)
        diff |= (unsigned char)token[i] ^ (unsigned char)(i < glen ? given[i] : 0);
    return diff == 0;
}
