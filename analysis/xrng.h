/* xrng.h: a small, seedable PRNG (splitmix64-seeded xoshiro256**) for the
 * whole tree: the adaptive-sampling code, the simulated crowd, and the
 * server's trial orders, ids, salts and random batches.
 *
 * Header-only (static inline) so that every user gets its own independent,
 * reproducible stream: the state is a plain struct owned by the caller, with
 * no globals, so it is safe to use one Xrng per thread.
 */
#ifndef TRIAD_XRNG_H
#define TRIAD_XRNG_H

#include <math.h>
#include <stdint.h>

typedef struct {
    uint64_t s[4];
} Xrng;

static inline uint64_t xrng_splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* Seeds r (the caller's) from any 64-bit value, 0 included. */
static inline void xrng_seed(Xrng *r, uint64_t seed)
{
    uint64_t x = seed;
    for (int i = 0; i < 4; i++)
        r->s[i] = xrng_splitmix(&x);
}

static inline uint64_t xrng_rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

/* Next 64 random bits. */
static inline uint64_t xrng_next(Xrng *r)
{
    uint64_t *s = r->s;
    uint64_t result = xrng_rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = xrng_rotl(s[3], 45);
    return result;
}

/* Uniform double in [0, 1). */
static inline double xrng_uniform(Xrng *r)
{
    return (double)(xrng_next(r) >> 11) * 0x1.0p-53;
}

/* Uniform integer in [0, n), 0 < n <= 2^53. */
static inline uint64_t xrng_below(Xrng *r, uint64_t n)
{
    uint64_t v = (uint64_t)(xrng_uniform(r) * (double)n);
    return v < n ? v : n - 1;
}

/* Uniform integer in [0, n), n > 0, exactly: rejection drops the incomplete
 * last block of 2^64 mod n values, so there is no modulo bias at any n.
 * (A different stream from xrng_below; the server's draws use this one.) */
static inline uint64_t xrng_below_exact(Xrng *r, uint64_t n)
{
    uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    uint64_t x;
    do
        x = xrng_next(r);
    while (x >= limit);
    return x % n;
}

/* Fisher-Yates shuffle of a[0..n) with xrng_below_exact. */
static inline void xrng_shuffle_int(Xrng *r, int *a, int n)
{
    for (int i = n - 1; i > 0; i--) {
        int j = (int)xrng_below_exact(r, (uint64_t)i + 1);
        int t = a[i];
        a[i] = a[j];
        a[j] = t;
    }
}

/* Standard normal (Box-Muller; one value per call, the twin is dropped so
 * the stream stays stateless beyond s[]). */
static inline double xrng_normal(Xrng *r)
{
    double u1 = xrng_uniform(r), u2 = xrng_uniform(r);
    if (u1 < 1e-300)
        u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586476925 * u2);
}

#endif
