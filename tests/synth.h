/* synth.h: deterministic synthetic response sets for the solver tests and benchmarks.
 *
 * A planted embedding X (n points, d dimensions, standard normal coordinates)
 * answers random triplets: each response perturbs the three squared distances
 * with Gaussian noise of standard deviation `noise` (relative to the mean
 * squared distance) and picks the closest pair (paper §4's modified 2AFC).
 * Header-only (static functions) so tests and benches share it without
 * entering libtriad. */
#ifndef TRIAD_TESTS_SYNTH_H
#define TRIAD_TESTS_SYNTH_H

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "triplets.h"

typedef struct {
    uint64_t s;
} SynthRng;

static inline uint64_t synth_next(SynthRng *r)
{
    /* splitmix64 */
    uint64_t z = (r->s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static inline double synth_uniform(SynthRng *r)
{
    return (double)(synth_next(r) >> 11) * (1.0 / 9007199254740992.0);
}

static inline double synth_normal(SynthRng *r)
{
    double u = synth_uniform(r), v = synth_uniform(r);
    if (u < 1e-300)
        u = 1e-300;
    return sqrt(-2 * log(u)) * cos(6.283185307179586 * v);
}

static inline double synth_d2(const double *X, int d, int a, int b)
{
    double s = 0;
    for (int c = 0; c < d; c++) {
        double t = X[a * d + c] - X[b * d + c];
        s += t * t;
    }
    return s;
}

/* Fills X[n*d] (row-major, point-major) and out[ntrip*reps] with ODD
 * responses of weight 1; returns the number written.  The triplets are
 * distinct unordered triples when ntrip ≤ C(n,3). */
static inline size_t synth_responses(uint64_t seed, int n, int d, size_t ntrip, int reps,
                                     double noise, double *X, Triplet *out)
{
    SynthRng r = {seed};
    for (int q = 0; q < n * d; q++)
        X[q] = synth_normal(&r);
    double mean = 0;
    for (int a = 0; a < n; a++)
        for (int b = 0; b < a; b++)
            mean += synth_d2(X, d, a, b);
    mean /= 0.5 * n * (n - 1);
    size_t nbits = (size_t)n * n * n;
    unsigned char *seen = calloc(nbits, 1);
    size_t w = 0, maxdistinct = (size_t)n * (n - 1) * (n - 2) / 6;
    for (size_t t = 0; t < ntrip; t++) {
        int a, b, c;
        for (;;) {
            a = (int)(synth_next(&r) % (uint64_t)n);
            b = (int)(synth_next(&r) % (uint64_t)n);
            c = (int)(synth_next(&r) % (uint64_t)n);
            if (a == b || a == c || b == c)
                continue;
            int lo = a < b ? (a < c ? a : c) : (b < c ? b : c);
            int hi = a > b ? (a > c ? a : c) : (b > c ? b : c);
            int mid = a + b + c - lo - hi;
            size_t key = ((size_t)lo * n + mid) * n + hi;
            if (seen && t < maxdistinct) {
                if (seen[key])
                    continue;
                seen[key] = 1;
            }
            break;
        }
        double dab = synth_d2(X, d, a, b), dac = synth_d2(X, d, a, c), dbc = synth_d2(X, d, b, c);
        for (int q = 0; q < reps; q++) {
            double e1 = dab + noise * mean * synth_normal(&r);
            double e2 = dac + noise * mean * synth_normal(&r);
            double e3 = dbc + noise * mean * synth_normal(&r);
            Triplet x = {a, b, c, TRIPLET_ODD, 1.0};
            if (e2 < e1 && e2 <= e3)
                x = (Triplet){a, c, b, TRIPLET_ODD, 1.0};
            else if (e3 < e1 && e3 < e2)
                x = (Triplet){b, c, a, TRIPLET_ODD, 1.0};
            out[w++] = x;
        }
    }
    free(seen);
    return w;
}

#endif
