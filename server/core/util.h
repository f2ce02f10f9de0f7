/* util.h: small helpers shared by the server modules: clocks, time formatting,
 * OS randomness; the seeded PRNG (analysis/xrng.h) and the string and
 * error-message helpers (analysis/xstr.h) are included here for every
 * server module. */
#ifndef TRIAD_UTIL_H
#define TRIAD_UTIL_H

#include <stddef.h>
#include <stdint.h>

#include "xrng.h" /* the seeded PRNG (Xrng: not thread-safe, the owner locks) */
#include "xstr.h" /* xasprintf, xstrdup, set_err */

/* Wall-clock time in milliseconds since the Unix epoch. */
int64_t now_ms(void);

/* Formats ms since the epoch as UTC ISO-8601 with milliseconds,
 * e.g. "2026-12-13T02:46:40.123Z", into out (at least 32 bytes). */
void format_iso_ms(int64_t ms, char out[32]);

/* Fills buf with n bytes from the kernel (getrandom, else /dev/urandom).
 * Returns 0, or -1 if it cannot. */
int os_random(void *buf, size_t n);

/* Writes 2*n lowercase hex digits of n fresh /dev/urandom bytes into out
 * (2*n+1 bytes with the NUL). Returns 0 or -1. */
int random_hex(char *out, size_t n);

#endif
