/* bench_space.c: what the perceptual space costs (targets, server/README.md "Perceptual space": <= 5 ms per
 * 256² interpolated image, <= 50 ms for the editor's 20-image grid, a BRDF export
 * bounded by disk speed).  Prints figures; never pass/fail on timing.
 *
 *   (a) synthetic: N = 27 and 100 random images of 256², gray and RGB, random 4-D
 *       embedding: one image (weights + sgemv + bytes), PNG encoding, a 20-image
 *       grid as one batch (sgemm) and as 20 single images;
 *   (b) the demo: config/demo-space.json with static/space/stpeters (27 gray 256²);
 *       ../shared/data/merl100/havran_stpeters (100 RGB 256²) when present;
 *   (c) BRDF export: 4 synthetic 90x90x180 .binary files (35 MB each) in build/,
 *       interpolated into a fifth, against reading the 4 and writing 1 plainly.
 *   (d) the demo's targets (analysis/README.md "The perceptual space's targets",
 *       also asserted by tests/test_space.c): strips' clipped share, continuity,
 *       leave-one-out against the nearest stimulus, BRDF negatives; and the same
 *       for the affine blend and for the 27 metals' rows of an all-votes fit
 *       made here from ../shared/data/merl100 when present (skipped without).
 * The editor's grid at its 128-pixel thumbnails too.
 * Wall and process CPU time; with other engineers' jobs on the machine, CPU time
 * and the ratios are the steadier figures. TRIAD_BENCH_SKIP_BRDF=1 skips (c). */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "space.h"
#include "space_source.h"
#include "xrng.h"
#include "../space_targets.h"

static Xrng rng;

static double now(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

typedef struct {
    double w0, c0;
} Timer;

static Timer start(void) { return (Timer){now(CLOCK_MONOTONIC), now(CLOCK_PROCESS_CPUTIME_ID)}; }
static void stop(Timer t, int reps, const char *what)
{
    double w = (now(CLOCK_MONOTONIC) - t.w0) / reps, c = (now(CLOCK_PROCESS_CPUTIME_ID) - t.c0) / reps;
    printf("  %-44s %8.3f ms wall  %8.3f ms CPU\n", what, w, c);
}

static Space *random_space(int n, int d)
{
    double *X = malloc((size_t)n * d * sizeof(double));
    for (int i = 0; i < n * d; i++)
        X[i] = 2 * xrng_uniform(&rng) - 1;
    char *err = NULL;
    SpaceSettings s = space_default_settings();
    s.dimensions = d;
    Space *sp = space_new(n, d, X, NULL, NULL, &s, &err);
    free(X);
    return sp;
}

static void random_point(const Space *sp, double *x)
{
    int d = space_dims(sp);
    double lo[64], hi[64];
    space_bounds(sp, lo, hi, NULL);
    for (int c = 0; c < d; c++)
        x[c] = lo[c] + (hi[c] - lo[c]) * xrng_uniform(&rng);
}

static void run_set(const Space *sp, const SpaceImages *set, const char *label)
{
    int d = space_dims(sp), reps = 100;
    double x[64], xs[20 * 64];
    char *err = NULL, what[128];
    printf("%s: N = %d, %dx%d, %s\n", label, space_images_n(set), space_images_width(set),
           space_images_height(set), space_images_channels(set) == 1 ? "gray" : "RGB");
    Timer t = start();
    for (int r = 0; r < reps; r++) {
        random_point(sp, x);
        image_free(space_image_at(sp, set, x, &err));
    }
    stop(t, reps, "one image (weights + interpolation)");
    random_point(sp, x);
    Image *img = space_image_at(sp, set, x, &err);
    unsigned char *png;
    size_t len;
    t = start();
    for (int r = 0; r < reps / 4; r++) {
        png_encode(img, &png, &len, &err);
        free(png);
    }
    snprintf(what, sizeof what, "PNG encoding of it (%zu bytes)", len);
    stop(t, reps / 4, what);
    image_free(img);
    Image *out[20];
    t = start();
    for (int r = 0; r < reps / 5; r++) {
        for (int k = 0; k < 20; k++)
            random_point(sp, xs + k * d);
        space_image_batch(sp, set, 20, xs, out, &err);
        for (int k = 0; k < 20; k++)
            image_free(out[k]);
    }
    stop(t, reps / 5, "20-image grid, one batch (sgemm)");
    t = start();
    for (int r = 0; r < reps / 5; r++)
        for (int k = 0; k < 20; k++) {
            random_point(sp, x);
            image_free(space_image_at(sp, set, x, &err));
        }
    stop(t, reps / 5, "20-image grid, 20 single images");
    /* the editor's grid asks for 128-pixel thumbnails */
    SpaceImages *small = space_images_resized(set, 128, &err);
    t = start();
    for (int r = 0; r < reps / 5; r++) {
        for (int k = 0; k < 20; k++)
            random_point(sp, xs + k * d);
        space_image_batch(sp, small, 20, xs, out, &err);
        for (int k = 0; k < 20; k++)
            image_free(out[k]);
    }
    stop(t, reps / 5, "20-image grid at 128 px (the editor's), batch");
    space_images_free(small);
}

static SpaceImages *random_set(int n, int size, int ch)
{
    Image **imgs = malloc((size_t)n * sizeof *imgs);
    for (int i = 0; i < n; i++) {
        imgs[i] = image_new(size, size, ch);
        for (size_t q = 0; q < (size_t)size * size * ch; q++)
            imgs[i]->pixels[q] = (uint8_t)(xrng_uniform(&rng) * 256);
    }
    char *err = NULL;
    SpaceImages *set = space_images_from((const Image *const *)imgs, n, &err);
    for (int i = 0; i < n; i++)
        image_free(imgs[i]);
    free(imgs);
    return set;
}

static void demo(void)
{
    SpaceSource src;
    char *err = NULL;
    if (space_source_read("config/demo-space.json", &src, &err) < 0) {
        printf("(b) demo: skipped (%s)\n", err);
        free(err);
        return;
    }
    char **paths = calloc((size_t)src.n, sizeof(char *));
    for (int i = 0; i < src.n; i++) {
        paths[i] = malloc(512);
        snprintf(paths[i], 512, "static/space/stpeters/%s.png", src.ids[i]);
    }
    SpaceSettings s = space_default_settings();
    Space *sp = space_new(src.n, src.cols, src.X, src.explained, NULL, &s, &err);
    Timer t = start();
    SpaceImages *set = space_images_load((const char *const *)paths, src.n, &err);
    stop(t, 1, "load the 27 demo PNGs");
    double values = 0, *gram = NULL;
    t = start();
    gram = set ? space_images_gram(set, &values) : NULL;
    stop(t, 1, "Gram matrix of the 27 images");
    t = start();
    if (sp && gram && space_fit_loo(sp, gram, values, &err) < 0)
        printf("  leave-one-out failed: %s\n", err);
    stop(t, 1, "l and mu by leave-one-out (105 candidates)");
    free(gram);
    if (sp && set)
        run_set(sp, set, "(b) demo space, St. Peter's renders");
    space_images_free(set);
    /* the 100 RGB renders of the shared data, with a random 4-D embedding */
    DIR *dir = opendir("../shared/data/merl100/havran_stpeters");
    if (dir) {
        char *all[128];
        int n = 0;
        struct dirent *e;
        while ((e = readdir(dir)) && n < 128)
            if (strstr(e->d_name, ".png")) {
                all[n] = malloc(600);
                snprintf(all[n++], 600, "../shared/data/merl100/havran_stpeters/%s", e->d_name);
            }
        closedir(dir);
        SpaceImages *rgb = space_images_load((const char *const *)all, n, &err);
        Space *sp100 = random_space(n, 4);
        double v100 = 0, *g100 = NULL;
        Timer tg = start();
        g100 = rgb ? space_images_gram(rgb, &v100) : NULL;
        stop(tg, 1, "Gram matrix of the 100 RGB images");
        tg = start();
        if (sp100 && g100 && space_fit_loo(sp100, g100, v100, &err) < 0)
            printf("  leave-one-out failed: %s\n", err);
        stop(tg, 1, "l and mu by leave-one-out, N = 100");
        free(g100);
        if (rgb && sp100)
            run_set(sp100, rgb, "(b) 100 MERL renders (RGB), random 4-D embedding");
        space_images_free(rgb);
        space_free(sp100);
        for (int i = 0; i < n; i++)
            free(all[i]);
    } else {
        printf("(b) ../shared/data/merl100/havran_stpeters absent: skipped\n");
    }
    for (int i = 0; i < src.n; i++)
        free(paths[i]);
    free(paths);
    space_free(sp);
    space_source_free(&src);
}

static void report_targets(const char *label, const char *embedding, SpaceBlend blend)
{
    Space *sp;
    SpaceImages *set;
    char *err = NULL;
    SpaceSettings s = space_default_settings();
    s.blend = blend;
    if (targets_demo(embedding, &sp, &set, &s, &err) < 0) {
        printf("  %s: skipped (%s)\n", label, err);
        free(err);
        space_free(sp);
        space_images_free(set);
        return;
    }
    double strip, stimuli, lr, nr, min;
    int where, cont = targets_continuity(sp, set, 200, &where);
    targets_strips(sp, set, &strip, &stimuli);
    double share = targets_loo(sp, set, &lr, &nr), neg = targets_brdf(sp, "build", &min);
    const SpaceLoo *loo = space_loo(sp);
    /* the path chrome -> black-oxidized-steel, at its midpoint */
    int a = -1, b = -1, d = space_dims(sp);
    for (int i = 0; i < space_n(sp); i++) {
        a = !strcmp(space_id(sp, i), "chrome") ? i : a;
        b = !strcmp(space_id(sp, i), "black-oxidized-steel") ? i : b;
    }
    double mid[64], midclip = -1;
    if (a >= 0 && b >= 0) {
        for (int c = 0; c < d; c++)
            mid[c] = 0.5 * (space_point(sp, a)[c] + space_point(sp, b)[c]);
        midclip = targets_clip_at(sp, set, mid);
    }
    printf("  %s: %d axes, l %.4g, mu %g\n"
           "    strips (9 steps) clipped <= %.2f%% (stimuli <= %.2f%%; target <= +1 pp)\n"
           "    continuity %d/255 over 1e-3 of the box (worst at %s; target <= 2)\n"
           "    leave-one-out RMSE %.2f/255, nearest stimulus %.2f/255, better for %.0f%% "
           "(target >= 80%%); at the stimuli %.2f/255\n"
           "    BRDF export: %.2f%% negative, min %.3g (target: none)\n"
           "    chrome -> black-oxidized-steel midpoint: %.2f%% clipped\n",
           label, space_dims(sp), space_length_scale(sp), space_mu(sp), 100 * strip,
           100 * stimuli, cont, where >= 0 ? space_id(sp, where) : "a random point", lr, nr,
           100 * share, loo->self_rmse, 100 * neg, min, 100 * midclip);
    space_images_free(set);
    space_free(sp);
}

/* The 27 metals' rows of a fit of all the MERL votes, made here (node and
 * build/triad), at lambda; NULL when ../shared is absent or a step fails. */
static const char *all_votes_demo(double lambda)
{
    static char out[128];
    if (access("../shared/data/merl100/answers_train.json", R_OK) != 0)
        return NULL;
    char cmd[1024];
    snprintf(out, sizeof out, "build/bench_space_demo_%g.json", lambda);
    snprintf(cmd, sizeof cmd,
             "node config/demo-space.mjs votes ../shared/data/merl100 build/bench_merl100 2>/dev/null"
             " && build/triad fit --format merl --names build/bench_merl100-names.txt --lambda %g"
             " --dims 0 --out build/bench_merl100_fit build/bench_merl100-votes.json >/dev/null 2>&1"
             " && node config/demo-space.mjs subset build/bench_merl100_fit.json"
             " config/demo-stimuli.txt > %s 2>/dev/null", lambda, out);
    return system(cmd) == 0 ? out : NULL;
}

static void targets(void)
{
    printf("(d) the demo's targets\n");
    report_targets("shipped demo, convex blend", "config/demo-space.json", SPACE_BLEND_CONVEX);
    report_targets("shipped demo, affine blend (clamped)", "config/demo-space.json",
                   SPACE_BLEND_AFFINE);
    const double lambdas[] = {26, 75};
    for (int k = 0; k < 2; k++) {
        const char *emb = all_votes_demo(lambdas[k]);
        char label[96];
        snprintf(label, sizeof label, "all MERL votes, lambda %g, regenerated", lambdas[k]);
        if (emb)
            report_targets(label, emb, SPACE_BLEND_CONVEX);
        else
            printf("  %s: skipped (../shared/data/merl100, node or build/triad absent)\n", label);
    }
}

static void brdf(void)
{
    if (getenv("TRIAD_BENCH_SKIP_BRDF")) {
        printf("(c) BRDF export: skipped (TRIAD_BENCH_SKIP_BRDF)\n");
        return;
    }
    const int32_t dims[3] = {90, 90, 180};
    size_t m = 3 * (size_t)90 * 90 * 180;
    double *v = malloc(m * sizeof(double));
    char *paths[4], *err = NULL;
    mkdir("build", 0755);
    for (int i = 0; i < 4; i++) {
        for (size_t q = 0; q < m; q++)
            v[q] = xrng_uniform(&rng);
        paths[i] = malloc(64);
        snprintf(paths[i], 64, "build/bench_space_%d.binary", i);
        merl_write(paths[i], dims, v, &err);
    }
    free(v);
    double w[4] = {0.4, 0.3, 0.2, 0.1};
    printf("(c) BRDF export: 4 inputs of %.1f MB (page cache warm), 1 output\n",
           (12 + m * 8.0) / 1e6);
    Timer t = start();
    if (space_brdf_export((const char *const *)paths, 4, w, "build/bench_space_out.binary", &err) < 0)
        printf("  failed: %s\n", err);
    stop(t, 1, "interpolated export (streamed)");
    /* the same bytes read and written plainly: the disk-bound floor */
    t = start();
    FILE *in[4], *out = fopen("build/bench_space_copy.binary", "wb");
    char *buf = malloc(1 << 19);
    for (int i = 0; i < 4; i++)
        in[i] = fopen(paths[i], "rb");
    for (;;) {
        size_t got = 0;
        for (int i = 0; i < 4; i++)
            got = fread(buf, 1, 1 << 19, in[i]);
        if (!got)
            break;
        fwrite(buf, 1, got, out);
    }
    fclose(out);
    for (int i = 0; i < 4; i++)
        fclose(in[i]);
    stop(t, 1, "plain read of the 4 + write of 1 (floor)");
    free(buf);
    for (int i = 0; i < 4; i++) {
        unlink(paths[i]);
        free(paths[i]);
    }
    unlink("build/bench_space_out.binary");
    unlink("build/bench_space_copy.binary");
}

int main(void)
{
    xrng_seed(&rng, 1);
    for (int n = 27; n <= 100; n += 73)
        for (int ch = 1; ch <= 3; ch += 2) {
            Space *sp = random_space(n, 4);
            SpaceImages *set = random_set(n, 256, ch);
            run_set(sp, set, "(a) synthetic");
            space_images_free(set);
            space_free(sp);
        }
    demo();
    targets();
    brdf();
    return 0;
}
