/* test_space.c: the perceptual space (analysis/space*.c, server/store/space_source.c):
 * Eq. 10-11 against a direct solve, reproduction of the stimuli's images at
 * their own coordinates (within 2/255), linearity of the weights in the data,
 * MERL .binary round trips and streamed interpolation on synthetic files (no
 * MERL files here), the box, resampling, strips, PNG encoding, embedding
 * files, and the errors of bad input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "space.h"
#include "space_source.h"
#include "xrng.h"
#include "space_targets.h"

/* Where the test writes what a person should look at: the binary's folder. */
static char out_dir[1024];

#define N 7
#define D 3

static Xrng rng;

static double unif(void) { return xrng_uniform(&rng); }

static void random_embedding(double *X, int n, int d)
{
    for (int i = 0; i < n * d; i++)
        X[i] = 2 * unif() - 1;
}

/* μ tiny, so that the stimuli are reproduced within rounding. */
#define TEST_MU 1e-9

static Space *make_space_blend(const double *X, int n, int d, SpaceBlend blend)
{
    char *err = NULL;
    SpaceSettings s = space_default_settings();
    s.dimensions = d;
    s.mu = TEST_MU;
    s.blend = blend;
    Space *sp = space_new(n, d, X, NULL, NULL, &s, &err);
    if (!sp)
        fail_msg("space_new: %s", err);
    return sp;
}

static Space *make_space(const double *X, int n, int d)
{
    return make_space_blend(X, n, d, SPACE_BLEND_CONVEX);
}

static char *tmp_path(const char *suffix)
{
    char tmpl[] = "/tmp/triad_space_XXXXXX";
    int fd = mkstemp(tmpl);
    assert_true(fd >= 0);
    close(fd);
    unlink(tmpl);
    char *p = malloc(strlen(tmpl) + strlen(suffix) + 1);
    strcpy(p, tmpl);
    strcat(p, suffix);
    return p;
}

/* Eq. 10 by the book: Gauss-Jordan on V = K + μI, w = V⁻¹ v* (no nugget in
 * v*), then the prior mean (weights + (1 − Σw)/n) and, if convex, negative
 * weights to 0 and the rest rescaled. */
static void direct_weights(const double *X, int n, int d, double l, double mu, const double *x,
                           int convex, double *w)
{
    double *A = calloc((size_t)n * (n + 1), sizeof(double));
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            double s = 0;
            for (int c = 0; c < d; c++)
                s += (X[i * d + c] - X[j * d + c]) * (X[i * d + c] - X[j * d + c]);
            A[i * (n + 1) + j] = exp(-s / (2 * l * l)) + (i == j ? mu : 0);
        }
        double s = 0;
        for (int c = 0; c < d; c++)
            s += (X[i * d + c] - x[c]) * (X[i * d + c] - x[c]);
        A[i * (n + 1) + n] = exp(-s / (2 * l * l));
    }
    for (int c = 0; c < n; c++) {
        int p = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(A[r * (n + 1) + c]) > fabs(A[p * (n + 1) + c]))
                p = r;
        for (int k = 0; k <= n; k++) {
            double t = A[c * (n + 1) + k];
            A[c * (n + 1) + k] = A[p * (n + 1) + k];
            A[p * (n + 1) + k] = t;
        }
        for (int r = 0; r < n; r++) {
            if (r == c)
                continue;
            double f = A[r * (n + 1) + c] / A[c * (n + 1) + c];
            for (int k = c; k <= n; k++)
                A[r * (n + 1) + k] -= f * A[c * (n + 1) + k];
        }
    }
    double sum = 0, pos = 0;
    for (int i = 0; i < n; i++)
        sum += w[i] = A[i * (n + 1) + n] / A[i * (n + 1) + i];
    for (int i = 0; i < n; i++) {
        w[i] += (1 - sum) / n;
        if (convex)
            w[i] = w[i] > 0 ? w[i] : 0;
        pos += w[i];
    }
    for (int i = 0; convex && i < n; i++)
        w[i] /= pos;
    free(A);
}

static void weights_match_a_direct_solve_of_eq_10(void **state)
{
    (void)state;
    double X[N * D], x[D], w[N], ref[N];
    random_embedding(X, N, D);
    for (int convex = 0; convex <= 1; convex++) {
        Space *sp = make_space_blend(X, N, D, convex ? SPACE_BLEND_CONVEX : SPACE_BLEND_AFFINE);
        assert_int_equal(space_dims(sp), D);
        assert_true(space_length_scale(sp) > 0);
        for (int t = 0; t < 20; t++) {
            for (int c = 0; c < D; c++)
                x[c] = 2 * unif() - 1;
            assert_int_equal(space_weights(sp, x, w), 0);
            direct_weights(X, N, D, space_length_scale(sp), TEST_MU, x, convex, ref);
            double sum = 0;
            for (int i = 0; i < N; i++) {
                assert_float_equal(w[i], ref[i], 1e-6 * (1 + fabs(ref[i])));
                assert_true(!convex || w[i] >= 0);
                sum += w[i];
            }
            assert_float_equal(sum, 1, 1e-12); /* affine: the prior mean */
        }
        x[0] = NAN;
        assert_int_equal(space_weights(sp, x, w), -1);
        space_free(sp);
    }
}

/* The nugget on V's diagonal only: next to a stimulus the weights are those
 * at the stimulus (the δ of v* once made them jump), and far from all of
 * them the prediction is the mean (weights 1/n). */
static void weights_are_continuous_and_tend_to_the_mean(void **state)
{
    (void)state;
    double X[N * D], x[D], w[N], w2[N];
    random_embedding(X, N, D);
    SpaceSettings s = space_default_settings();
    s.dimensions = D;
    s.mu = 1e-2;
    Space *sp = space_new(N, D, X, NULL, NULL, &s, NULL);
    for (int i = 0; i < N; i++) {
        assert_int_equal(space_weights(sp, space_point(sp, i), w), 0);
        for (int c = 0; c < D; c++)
            x[c] = space_point(sp, i)[c] + (c == 0 ? 1e-9 : 0);
        assert_int_equal(space_weights(sp, x, w2), 0);
        for (int j = 0; j < N; j++)
            assert_float_equal(w[j], w2[j], 1e-6);
        assert_true(w[i] > 0.5); /* still mostly the stimulus itself */
    }
    for (int c = 0; c < D; c++)
        x[c] = 1e3;
    assert_int_equal(space_weights(sp, x, w), 0);
    for (int j = 0; j < N; j++)
        assert_float_equal(w[j], 1.0 / N, 1e-12);
    space_free(sp);
}

/* The closed-form leave-one-out equals refitting without each stimulus. */
static void leave_one_out_matches_refits(void **state)
{
    (void)state;
    enum { M = 9, P = 5 };
    double X[M * D], Z[M * P], G[M * M];
    random_embedding(X, M, D);
    for (int q = 0; q < M * P; q++)
        Z[q] = 255 * unif();
    for (int i = 0; i < M; i++)
        for (int j = 0; j < M; j++) {
            G[i * M + j] = 0;
            for (int q = 0; q < P; q++)
                G[i * M + j] += Z[i * P + q] * Z[j * P + q];
        }
    for (int convex = 0; convex <= 1; convex++) {
        SpaceSettings s = space_default_settings();
        s.dimensions = D;
        s.mu = 1e-3;
        s.blend = convex ? SPACE_BLEND_CONVEX : SPACE_BLEND_AFFINE;
        s.length_scale = 0.7;
        Space *sp = space_new(M, D, X, NULL, NULL, &s, NULL);
        double loo[M], nn[M];
        assert_int_equal(space_loo_errors(sp, G, P, loo, nn, NULL), 0);
        for (int i = 0; i < M; i++) {
            double Xo[(M - 1) * D], w[M - 1], e = 0;
            int k = 0;
            for (int j = 0; j < M; j++)
                if (j != i)
                    memcpy(Xo + D * k++, X + D * j, D * sizeof(double));
            Space *so = space_new(M - 1, D, Xo, NULL, NULL, &s, NULL);
            assert_int_equal(space_weights(so, X + D * i, w), 0);
            for (int q = 0; q < P; q++) {
                double z = 0;
                k = 0;
                for (int j = 0; j < M; j++)
                    if (j != i)
                        z += w[k++] * Z[j * P + q];
                e += (z - Z[i * P + q]) * (z - Z[i * P + q]);
            }
            assert_float_equal(loo[i], sqrt(e / P), 1e-6 * (1 + loo[i]));
            space_free(so);
        }
        /* and space_fit_loo picks the best of its grid, reporting it */
        s.length_scale = 0;
        Space *fit = space_new(M, D, X, NULL, NULL, &s, NULL);
        assert_int_equal(space_fit_loo(fit, G, P, NULL), 0);
        const SpaceLoo *r = space_loo(fit);
        assert_true(r->done && r->chosen && r->candidates == 21 * 5);
        double sl = 0;
        for (int i = 0; i < M; i++)
            sl += loo[i] * loo[i] / M;
        assert_true(r->rmse <= sqrt(sl) + 1e-9); /* no worse than l = 0.7, μ = 1e-3 */
        space_free(fit);
        space_free(sp);
    }
}

/* The targets of analysis/README.md "The perceptual space's targets" on the
 * shipped demo (config/demo-space.json, static/space/stpeters); the strips
 * image goes to build/test_space_strips.png. */
static void demo_space_meets_its_targets(void **state)
{
    (void)state;
    Space *sp;
    SpaceImages *set;
    char *err = NULL;
    SpaceSettings s = space_default_settings();
    if (targets_demo("config/demo-space.json", &sp, &set, &s, &err) < 0)
        fail_msg("demo space: %s", err);
    assert_int_equal(space_dims(sp), 4);
    double strip, stimuli;
    targets_strips(sp, set, &strip, &stimuli);
    int where;
    int cont = targets_continuity(sp, set, 100, &where);
    double lr, nr, share = targets_loo(sp, set, &lr, &nr), min;
    char scratch[] = "/tmp/triad_space_targets_XXXXXX";
    assert_non_null(mkdtemp(scratch));
    double neg = targets_brdf(sp, scratch, &min);
    rmdir(scratch);
    Image *img = space_strips(sp, set, 9, 8, &err);
    assert_non_null(img);
    char strips[1100];
    snprintf(strips, sizeof strips, "%s/test_space_strips.png", out_dir);
    if (png_write(strips, img, &err) < 0)
        fail_msg("%s", err);
    image_free(img);
    print_message("demo space: l %.4g, mu %g; strips clipped <= %.2f%% (stimuli %.2f%%); "
                  "continuity %d/255; leave-one-out beats the nearest for %.0f%% (RMSE %.2f vs "
                  "%.2f); BRDF negatives %.2f%% (min %g); strips in %s\n",
                  space_length_scale(sp), space_mu(sp), 100 * strip, 100 * stimuli, cont,
                  100 * share, lr, nr, 100 * neg, min, strips);
    assert_true(strip <= stimuli + 0.01);
    assert_true(cont <= 2);
    assert_true(share >= 0.8);
    assert_true(neg == 0 && min > 0);
    space_images_free(set);
    space_free(sp);
}

static void length_scale_is_the_rms_radius(void **state)
{
    (void)state;
    /* four points at (±1, 0), (0, ±1): mean 0, every radius 1 */
    double X[] = {1, 0, -1, 0, 0, 1, 0, -1};
    Space *sp = make_space(X, 4, 2);
    assert_float_equal(space_length_scale(sp), 1.0, 1e-12);
    double lo[2], hi[2], ce[2];
    space_bounds(sp, lo, hi, ce);
    assert_float_equal(lo[0], -1, 0);
    assert_float_equal(hi[1], 1, 0);
    assert_float_equal(ce[0], 0, 0);
    space_free(sp);
    /* scaling the embedding scales l: the weights are invariant (§6.1) */
    double Y[8], w1[4], w2[4], x[2] = {0.3, -0.2}, y[2] = {3, -2};
    for (int i = 0; i < 8; i++)
        Y[i] = 10 * X[i];
    Space *a = make_space(X, 4, 2), *b = make_space(Y, 4, 2);
    space_weights(a, x, w1);
    space_weights(b, y, w2);
    for (int i = 0; i < 4; i++)
        assert_float_equal(w1[i], w2[i], 1e-10);
    space_free(a);
    space_free(b);
}

static void dimensions_are_capped_and_variance_reported(void **state)
{
    (void)state;
    double X[N * 5], ex[N] = {0.5, 0.3, 0.1, 0.06, 0.04, 0, 0};
    random_embedding(X, N, 5);
    char *err = NULL;
    SpaceSettings s = space_default_settings();
    assert_int_equal(s.dimensions, 4);
    Space *sp = space_new(N, 5, X, ex, NULL, &s, &err);
    assert_non_null(sp);
    assert_int_equal(space_dims(sp), 4);
    assert_int_equal(space_embedding_dims(sp), 5);
    assert_float_equal(space_variance_kept(sp), 0.96, 1e-12);
    /* the kept columns are the leading ones */
    assert_float_equal(space_point(sp, 2)[3], X[2 * 5 + 3], 0);
    space_free(sp);
    s.dimensions = 40;
    sp = space_new(N, 5, X, NULL, NULL, &s, &err);
    assert_int_equal(space_dims(sp), 5);
    assert_true(space_variance_kept(sp) < 0);
    space_free(sp);
}

static void bad_embeddings_are_refused(void **state)
{
    (void)state;
    char *err = NULL;
    double X[] = {0, 0, 1, 1, 0, 0};
    assert_null(space_new(3, 2, X, NULL, NULL, NULL, &err));
    assert_non_null(strstr(err, "same coordinates"));
    free(err);
    err = NULL;
    double Y[] = {0, 0, 1, NAN};
    assert_null(space_new(2, 2, Y, NULL, NULL, NULL, &err));
    assert_non_null(strstr(err, "finite"));
    free(err);
    err = NULL;
    assert_null(space_new(0, 2, Y, NULL, NULL, NULL, &err));
    free(err);
    err = NULL;
    SpaceSettings s = space_default_settings();
    s.mu = -1;
    assert_null(space_new(2, 2, X, NULL, NULL, &s, &err));
    free(err);
}

static Image *random_image(int w, int h, int ch)
{
    Image *img = image_new(w, h, ch);
    for (size_t q = 0; q < (size_t)w * h * ch; q++)
        img->pixels[q] = (uint8_t)(unif() * 256);
    return img;
}

static void images_are_reproduced_at_the_stimuli_within_2_of_255(void **state)
{
    (void)state;
    double X[N * D];
    random_embedding(X, N, D);
    Space *sp = make_space(X, N, D);
    for (int ch = 1; ch <= 3; ch += 2) {
        Image *imgs[N];
        for (int i = 0; i < N; i++)
            imgs[i] = random_image(37, 23, ch);
        char *err = NULL;
        SpaceImages *set = space_images_from((const Image *const *)imgs, N, &err);
        assert_non_null(set);
        assert_int_equal(space_images_channels(set), ch);
        for (int i = 0; i < N; i++) {
            Image *out = space_image_at(sp, set, space_point(sp, i), &err);
            assert_non_null(out);
            for (size_t q = 0; q < (size_t)37 * 23 * ch; q++)
                assert_true(abs((int)out->pixels[q] - (int)imgs[i]->pixels[q]) <= 2);
            image_free(out);
        }
        /* the batch (one matrix product) gives the same images as one at a time */
        double xs[4 * D];
        for (int q = 0; q < 4 * D; q++)
            xs[q] = unif() - 0.5;
        Image *batch[4];
        assert_int_equal(space_image_batch(sp, set, 4, xs, batch, &err), 0);
        for (int k = 0; k < 4; k++) {
            Image *one = space_image_at(sp, set, xs + k * D, &err);
            for (size_t q = 0; q < (size_t)37 * 23 * ch; q++)
                assert_true(abs((int)one->pixels[q] - (int)batch[k]->pixels[q]) <= 1);
            image_free(one);
            image_free(batch[k]);
        }
        space_images_free(set);
        for (int i = 0; i < N; i++)
            image_free(imgs[i]);
    }
    space_free(sp);
}

static void mixed_sizes_and_colour_make_one_set(void **state)
{
    (void)state;
    Image *a = image_new(40, 20, 1), *b = image_new(80, 40, 3), *c = image_new(20, 10, 1);
    memset(a->pixels, 100, 800);
    memset(b->pixels, 200, 80 * 40 * 3);
    memset(c->pixels, 50, 200);
    const Image *imgs[] = {a, b, c};
    char *err = NULL;
    SpaceImages *set = space_images_from(imgs, 3, &err);
    assert_non_null(set);
    assert_int_equal(space_images_width(set), 40); /* the first's size */
    assert_int_equal(space_images_height(set), 20);
    assert_int_equal(space_images_channels(set), 3); /* one has colour */
    double w[3] = {0, 1, 0};
    Image *out = space_images_apply(set, w); /* b, shrunk: still flat 200 */
    for (int q = 0; q < 40 * 20 * 3; q++)
        assert_int_equal(out->pixels[q], 200);
    image_free(out);
    double w2[3] = {0, 0, 1};
    out = space_images_apply(set, w2); /* c, enlarged: flat 50, replicated to RGB */
    for (int q = 0; q < 40 * 20 * 3; q++)
        assert_int_equal(out->pixels[q], 50);
    image_free(out);
    double w3[3] = {-1, 0, 0}; /* clamped at 0 */
    out = space_images_apply(set, w3);
    assert_int_equal(out->pixels[0], 0);
    image_free(out);
    SpaceImages *small = space_images_resized(set, 10, &err);
    assert_int_equal(space_images_width(small), 10);
    assert_int_equal(space_images_height(small), 5);
    space_images_free(small);
    space_images_free(set);
    image_free(a);
    image_free(b);
    image_free(c);
}

static void strips_have_one_row_per_axis(void **state)
{
    (void)state;
    double X[N * D];
    random_embedding(X, N, D);
    Space *sp = make_space(X, N, D);
    Image *imgs[N];
    for (int i = 0; i < N; i++)
        imgs[i] = random_image(16, 12, 1);
    char *err = NULL;
    SpaceImages *set = space_images_from((const Image *const *)imgs, N, &err);
    Image *s = space_strips(sp, set, 5, 2, &err);
    assert_non_null(s);
    assert_int_equal(s->width, 5 * 16 + 4 * 2);
    assert_int_equal(s->height, D * 12 + (D - 1) * 2);
    assert_int_equal(s->pixels[16], 255); /* the gap */
    image_free(s);
    assert_null(space_strips(sp, set, 1, 2, &err));
    free(err);
    space_images_free(set);
    for (int i = 0; i < N; i++)
        image_free(imgs[i]);
    space_free(sp);
}

static void png_encoding_round_trips(void **state)
{
    (void)state;
    Image *img = random_image(9, 7, 3);
    unsigned char *buf = NULL;
    size_t len = 0;
    char *err = NULL;
    assert_int_equal(png_encode(img, &buf, &len, &err), 0);
    char *p = tmp_path(".png");
    FILE *f = fopen(p, "wb");
    fwrite(buf, 1, len, f);
    fclose(f);
    Image *back = png_read_native(p, &err);
    assert_non_null(back);
    assert_int_equal(back->channels, 3);
    assert_memory_equal(back->pixels, img->pixels, 9 * 7 * 3);
    image_free(back);
    unlink(p);
    free(p);
    free(buf);
    image_free(img);
}

/* Writes a synthetic MERL file of dims with values f(i, q). */
static char *synthetic_merl(const int32_t dims[3], double scale, double offset)
{
    size_t m = 3 * (size_t)dims[0] * dims[1] * dims[2];
    double *v = malloc(m * sizeof(double));
    for (size_t q = 0; q < m; q++)
        v[q] = offset + scale * sin(0.001 * (double)q) + (q % 7 == 0 ? -1 : 0);
    char *p = tmp_path(".binary"), *err = NULL;
    assert_int_equal(merl_write(p, dims, v, &err), 0);
    free(v);
    return p;
}

static void merl_binary_round_trips(void **state)
{
    (void)state;
    /* the real layout: 90 x 90 x 180, 35 MB, not a multiple of the streaming chunk */
    const int32_t dims[3] = {90, 90, 180};
    char *p = synthetic_merl(dims, 0.5, 0.25), *err = NULL;
    MerlHeader h;
    double *v = NULL;
    assert_int_equal(merl_read(p, &h, &v, &err), 0);
    assert_int_equal(h.dims[2], 180);
    assert_int_equal(h.samples, 90 * 90 * 180);
    /* streamed with weights (1, 0): the same bytes back */
    char *q = synthetic_merl(dims, 2, 1), *out = tmp_path(".binary");
    const char *paths[] = {p, q};
    double w[2] = {1, 0};
    assert_int_equal(space_brdf_export(paths, 2, w, out, &err), 0);
    double *back = NULL;
    assert_int_equal(merl_read(out, &h, &back, &err), 0);
    assert_memory_equal(back, v, 3 * h.samples * sizeof(double));
    free(back);
    free(v);
    unlink(p);
    unlink(q);
    unlink(out);
    free(p);
    free(q);
    free(out);
}

static void brdf_interpolation_is_linear_in_the_data(void **state)
{
    (void)state;
    const int32_t dims[3] = {9, 10, 7};
    double X[3 * 2] = {0, 0, 1, 0, 0, 1}, x[2] = {0.3, 0.4}, w[3];
    Space *sp = make_space(X, 3, 2);
    assert_int_equal(space_weights(sp, x, w), 0);
    char *f[3], *g[3], *h3[3], *err = NULL;
    for (int i = 0; i < 3; i++) {
        f[i] = synthetic_merl(dims, 1 + i, 0.1 * i);
        g[i] = synthetic_merl(dims, 0.5, -0.3 * i);
        /* h = 2 f - 3 g, file by file */
        MerlHeader hh;
        double *fv, *gv;
        assert_int_equal(merl_read(f[i], &hh, &fv, &err), 0);
        assert_int_equal(merl_read(g[i], &hh, &gv, &err), 0);
        for (size_t q = 0; q < 3 * hh.samples; q++)
            fv[q] = 2 * fv[q] - 3 * gv[q];
        h3[i] = tmp_path(".binary");
        assert_int_equal(merl_write(h3[i], dims, fv, &err), 0);
        free(fv);
        free(gv);
    }
    char *of = tmp_path(".binary"), *og = tmp_path(".binary"), *oh = tmp_path(".binary");
    assert_int_equal(space_brdf_export((const char *const *)f, 3, w, of, &err), 0);
    assert_int_equal(space_brdf_export((const char *const *)g, 3, w, og, &err), 0);
    assert_int_equal(space_brdf_export((const char *const *)h3, 3, w, oh, &err), 0);
    MerlHeader hh;
    double *a, *b, *c;
    merl_read(of, &hh, &a, &err);
    merl_read(og, &hh, &b, &err);
    merl_read(oh, &hh, &c, &err);
    for (size_t q = 0; q < 3 * hh.samples; q++)
        assert_float_equal(c[q], 2 * a[q] - 3 * b[q], 1e-12 * (1 + fabs(c[q])));
    /* and a point of the embedding gives its own BRDF */
    double w1[3];
    space_weights(sp, space_point(sp, 1), w1);
    assert_int_equal(space_brdf_export((const char *const *)f, 3, w1, of, &err), 0);
    double *self, *orig;
    merl_read(of, &hh, &self, &err);
    merl_read(f[1], &hh, &orig, &err);
    for (size_t q = 0; q < 3 * hh.samples; q++)
        assert_float_equal(self[q], orig[q], 1e-6 * (1 + fabs(orig[q])));
    free(self);
    free(orig);
    free(a);
    free(b);
    free(c);
    for (int i = 0; i < 3; i++) {
        unlink(f[i]);
        unlink(g[i]);
        unlink(h3[i]);
        free(f[i]);
        free(g[i]);
        free(h3[i]);
    }
    unlink(of);
    unlink(og);
    unlink(oh);
    free(of);
    free(og);
    free(oh);
    space_free(sp);
}

static void bad_brdf_files_are_refused(void **state)
{
    (void)state;
    const int32_t dims[3] = {4, 5, 6}, other[3] = {4, 5, 7};
    char *a = synthetic_merl(dims, 1, 0), *b = synthetic_merl(other, 1, 0), *err = NULL;
    char *out = tmp_path(".binary");
    const char *paths[] = {a, b};
    double w[2] = {0.5, 0.5};
    assert_int_equal(space_brdf_export(paths, 2, w, out, &err), -1);
    assert_non_null(strstr(err, "differ"));
    assert_int_equal(access(out, F_OK), -1); /* nothing half-written is left */
    free(err);
    err = NULL;
    /* truncated: the size does not match the header */
    FILE *f = fopen(b, "r+b");
    assert_int_equal(ftruncate(fileno(f), 100), 0);
    fclose(f);
    MerlHeader h;
    assert_int_equal(merl_header(b, &h, &err), -1);
    assert_non_null(strstr(err, "bytes"));
    free(err);
    err = NULL;
    /* not a MERL file at all */
    f = fopen(b, "wb");
    fputs("hello", f);
    fclose(f);
    assert_int_equal(merl_header(b, &h, &err), -1);
    free(err);
    err = NULL;
    assert_int_equal(merl_header("/nonexistent/x.binary", &h, &err), -1);
    free(err);
    unlink(a);
    unlink(b);
    free(a);
    free(b);
    free(out);
}

static void embedding_files_are_read(void **state)
{
    (void)state;
    char *js = tmp_path(".json"), *csv = tmp_path(".csv"), *err = NULL;
    FILE *f = fopen(js, "w");
    fputs("{\"ids\": [\"a\", \"b\", \"c\"], \"coordinates\": [[1, 2], [3, 4], [5, 6.5]],"
          " \"variance_explained\": [0.7, 0.3, 0], \"lambda\": 26}\n", f);
    fclose(f);
    SpaceSource s;
    assert_int_equal(space_source_read(js, &s, &err), 0);
    assert_int_equal(s.n, 3);
    assert_int_equal(s.cols, 2);
    assert_string_equal(s.ids[2], "c");
    assert_float_equal(s.X[5], 6.5, 0);
    assert_float_equal(s.explained[0], 0.7, 0);
    assert_float_equal(s.lambda, 26, 0);
    space_source_free(&s);
    f = fopen(csv, "w");
    fputs("id,index,x1,x2\na,0,1,2\nb,1,3,4\nc,2,5,6.5\n", f);
    fclose(f);
    assert_int_equal(space_source_read(csv, &s, &err), 0);
    assert_int_equal(s.cols, 2);
    assert_float_equal(s.X[5], 6.5, 0);
    assert_null(s.explained);
    space_source_free(&s);
    f = fopen(csv, "w");
    fputs("id,x1,x2\na,1,2\nb,3\n", f);
    fclose(f);
    assert_int_equal(space_source_read(csv, &s, &err), -1);
    assert_non_null(strstr(err, ":3:"));
    free(err);
    err = NULL;
    f = fopen(js, "w");
    fputs("{\"ids\": [\"a\"], \"coordinates\": [[1, \"x\"]]}", f);
    fclose(f);
    assert_int_equal(space_source_read(js, &s, &err), -1);
    assert_non_null(strstr(err, "finite"));
    free(err);
    unlink(js);
    unlink(csv);
    free(js);
    free(csv);
}

int main(int argc, char **argv)
{
    (void)argc;
    /* The strips go beside the test binary (build/ or build-asan/). */
    snprintf(out_dir, sizeof out_dir, "%s", argv[0]);
    char *slash = strrchr(out_dir, '/');
    if (slash)
        *slash = '\0';
    else
        snprintf(out_dir, sizeof out_dir, ".");
    xrng_seed(&rng, 9);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(weights_match_a_direct_solve_of_eq_10),
        cmocka_unit_test(weights_are_continuous_and_tend_to_the_mean),
        cmocka_unit_test(leave_one_out_matches_refits),
        cmocka_unit_test(demo_space_meets_its_targets),
        cmocka_unit_test(length_scale_is_the_rms_radius),
        cmocka_unit_test(dimensions_are_capped_and_variance_reported),
        cmocka_unit_test(bad_embeddings_are_refused),
        cmocka_unit_test(images_are_reproduced_at_the_stimuli_within_2_of_255),
        cmocka_unit_test(mixed_sizes_and_colour_make_one_set),
        cmocka_unit_test(strips_have_one_row_per_axis),
        cmocka_unit_test(png_encoding_round_trips),
        cmocka_unit_test(merl_binary_round_trips),
        cmocka_unit_test(brdf_interpolation_is_linear_in_the_data),
        cmocka_unit_test(bad_brdf_files_are_refused),
        cmocka_unit_test(embedding_files_are_read),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
