/* space_targets.h: the perceptual space's targets measured on a space and its
 * images (analysis/README.md "The perceptual space's targets"), shared by
 * tests/test_space.c (asserts them on the demo) and tests/bench/bench_space.c
 * (prints them).  Header-only (static functions) so tests and benches share
 * it without entering libtriad.
 *
 *   strips:     9 steps over the box per axis, the others at the centre: the
 *               largest share of values at 0 or 255 in a step, against the
 *               stimuli's largest;
 *   continuity: the largest value difference (of 255) between x and x + 1e-3
 *               of the box width (per axis, and a random direction), at every
 *               stimulus and at random points of the box;
 *   loo:        the share of stimuli whose leave-one-out image is nearer
 *               (RMSE) to the real one than the nearest other stimulus's;
 *   brdf:       negative values in exports of n strictly positive synthetic
 *               MERL files at the box centre and the strips' points. */
#ifndef TRIAD_TESTS_SPACE_TARGETS_H
#define TRIAD_TESTS_SPACE_TARGETS_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "space.h"
#include "space_source.h"

/* The demo: config/demo-space.json (or another fit of the demo metals) with
 * static/space/stpeters, l chosen by leave-one-out as the server does.  Run
 * from the repo's root. */
static int targets_demo(const char *embedding, Space **sp, SpaceImages **set,
                        const SpaceSettings *s, char **err)
{
    SpaceSource src;
    *sp = NULL;
    *set = NULL;
    if (space_source_read(embedding, &src, err) < 0)
        return -1;
    char **paths = calloc((size_t)src.n, sizeof(char *));
    for (int i = 0; i < src.n; i++) {
        paths[i] = malloc(512);
        snprintf(paths[i], 512, "static/space/stpeters/%s.png", src.ids[i]);
    }
    *sp = space_new(src.n, src.cols, src.X, src.explained, (const char *const *)src.ids, s, err);
    if (*sp)
        *set = space_images_load((const char *const *)paths, src.n, err);
    double values = 0, *gram = *set ? space_images_gram(*set, &values) : NULL;
    int rc = gram && space_fit_loo(*sp, gram, values, err) == 0 ? 0 : -1;
    free(gram);
    for (int i = 0; i < src.n; i++)
        free(paths[i]);
    free(paths);
    space_source_free(&src);
    return rc;
}

/* The strip points: d * steps rows of d. */
static double *targets_strip_points(const Space *sp, int steps)
{
    int d = space_dims(sp);
    double lo[64], hi[64], ce[64];
    space_bounds(sp, lo, hi, ce);
    double *xs = malloc((size_t)d * steps * d * sizeof(double));
    for (int a = 0; a < d; a++)
        for (int k = 0; k < steps; k++) {
            double *x = xs + ((size_t)a * steps + k) * d;
            memcpy(x, ce, (size_t)d * sizeof(double));
            x[a] = lo[a] + (hi[a] - lo[a]) * k / (steps - 1);
        }
    return xs;
}

static double targets_clip_at(const Space *sp, const SpaceImages *set, const double *x)
{
    Image *img = space_image_at(sp, set, x, NULL);
    double c = img ? space_image_clipped_share(img) : 1;
    image_free(img);
    return c;
}

/* Largest clipped share over the 9-step strips (*strip) and the stimuli. */
static void targets_strips(const Space *sp, const SpaceImages *set, double *strip, double *stimuli)
{
    int d = space_dims(sp), n = space_n(sp), steps = 9;
    double *xs = targets_strip_points(sp, steps);
    *strip = *stimuli = 0;
    for (int k = 0; k < d * steps; k++) {
        double c = targets_clip_at(sp, set, xs + (size_t)k * d);
        *strip = c > *strip ? c : *strip;
    }
    double *w = calloc((size_t)n, sizeof(double));
    for (int i = 0; i < n; i++) { /* the stimulus itself: weight 1 on it */
        memset(w, 0, (size_t)n * sizeof(double));
        w[i] = 1;
        Image *img = space_images_apply(set, w);
        double c = space_image_clipped_share(img);
        *stimuli = c > *stimuli ? c : *stimuli;
        image_free(img);
    }
    free(w);
    free(xs);
}

static int max_diff(const Image *a, const Image *b)
{
    size_t count = (size_t)a->width * a->height * a->channels;
    int m = 0;
    for (size_t q = 0; q < count; q++) {
        int t = abs((int)a->pixels[q] - (int)b->pixels[q]);
        m = t > m ? t : m;
    }
    return m;
}

/* splitmix64 in [0, 1) */
static double targets_uniform(unsigned long long *s)
{
    unsigned long long z = (*s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return (double)((z ^ (z >> 31)) >> 11) / 9007199254740992.0;
}

/* Largest difference of 255 over steps of 1e-3 of the box width, at every
 * stimulus (along each axis and back, and a random direction) and at
 * `random` random points of the box; *where gets the stimulus index of the
 * worst, or -1 for a random point. */
static int targets_continuity(const Space *sp, const SpaceImages *set, int random, int *where)
{
    int d = space_dims(sp), n = space_n(sp), worst = 0;
    double lo[64], hi[64], ce[64], x[64], y[64];
    space_bounds(sp, lo, hi, ce);
    unsigned long long seed = 1;
    *where = -1;
    for (int p = 0; p < n + random; p++) {
        for (int c = 0; c < d; c++)
            x[c] = p < n ? space_point(sp, p)[c] : lo[c] + (hi[c] - lo[c]) * targets_uniform(&seed);
        Image *a = space_image_at(sp, set, x, NULL);
        for (int dir = 0; dir <= 2 * d; dir++) {
            double len = 0;
            for (int c = 0; c < d; c++) {
                double u = dir < 2 * d ? (c == dir / 2 ? (dir % 2 ? -1 : 1) : 0)
                                       : 2 * targets_uniform(&seed) - 1;
                y[c] = u;
                len += u * u;
            }
            for (int c = 0; c < d; c++)
                y[c] = x[c] + 1e-3 * (hi[c] - lo[c]) * y[c] / sqrt(len);
            Image *b = space_image_at(sp, set, y, NULL);
            int m = max_diff(a, b);
            if (m > worst)
                worst = m, *where = p < n ? p : -1;
            image_free(b);
        }
        image_free(a);
    }
    return worst;
}

/* Share of stimuli whose leave-one-out prediction beats the nearest one. */
static double targets_loo(const Space *sp, const SpaceImages *set, double *loo_rmse, double *nn_rmse)
{
    int n = space_n(sp), better = 0;
    double values = 0, *gram = space_images_gram(set, &values);
    double *loo = malloc((size_t)n * sizeof(double)), *nn = malloc((size_t)n * sizeof(double));
    *loo_rmse = *nn_rmse = 0;
    if (space_loo_errors(sp, gram, values, loo, nn, NULL) == 0)
        for (int i = 0; i < n; i++) {
            better += loo[i] < nn[i];
            *loo_rmse += loo[i] * loo[i] / n;
            *nn_rmse += nn[i] * nn[i] / n;
        }
    *loo_rmse = sqrt(*loo_rmse);
    *nn_rmse = sqrt(*nn_rmse);
    free(gram);
    free(loo);
    free(nn);
    return (double)better / n;
}

/* Negative values over exports at the box centre and the 9-step strips'
 * points, from n strictly positive synthetic BRDFs of dims 8 x 8 x 16 in
 * dir; *min gets the smallest value seen.  Returns the negative share, or -1
 * if a file could not be written. */
static double targets_brdf(const Space *sp, const char *dir, double *min)
{
    int n = space_n(sp), d = space_dims(sp), steps = 9, bad = 0;
    const int32_t dims[3] = {8, 8, 16};
    size_t m = 3 * 8 * 8 * 16, neg = 0, total = 0;
    char **paths = calloc((size_t)n, sizeof(char *)), out[512];
    double *v = malloc(m * sizeof(double)), *w = malloc((size_t)n * sizeof(double));
    unsigned long long seed = 7;
    for (int i = 0; i < n; i++) { /* log-normal, as measured reflectances are */
        paths[i] = malloc(512);
        snprintf(paths[i], 512, "%s/targets_brdf_%d.binary", dir, i);
        for (size_t q = 0; q < m; q++)
            v[q] = exp(4 * targets_uniform(&seed) - 3);
        bad |= merl_write(paths[i], dims, v, NULL) < 0;
    }
    snprintf(out, sizeof out, "%s/targets_brdf_out.binary", dir);
    double *xs = targets_strip_points(sp, steps), ce[64];
    space_bounds(sp, NULL, NULL, ce);
    *min = INFINITY;
    for (int k = 0; !bad && k <= d * steps; k++) {
        const double *x = k < d * steps ? xs + (size_t)k * d : ce;
        MerlHeader h;
        double *data = NULL;
        if (space_weights(sp, x, w) < 0 ||
            space_brdf_export((const char *const *)paths, n, w, out, NULL) < 0 ||
            merl_read(out, &h, &data, NULL) < 0) {
            bad = 1;
            break;
        }
        for (size_t q = 0; q < m; q++) {
            neg += data[q] < 0;
            *min = data[q] < *min ? data[q] : *min;
        }
        total += m;
        free(data);
    }
    unlink(out);
    for (int i = 0; i < n; i++) {
        unlink(paths[i]);
        free(paths[i]);
    }
    free(paths);
    free(v);
    free(w);
    free(xs);
    return bad ? -1 : (double)neg / total;
}

#endif
