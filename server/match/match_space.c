/* match_space.c: the matching study in the server's perceptual space
 * (analysis/space.h): resolves the configured points, and renders
 * the interpolated images the analysis compares (image MSE, the cube-root
 * metric). The image set is loaded here from the same files as the space's
 * own (space.images/ID.png, else the stimuli's images), at the study's
 * image_size: a SpaceView does not expose its set, and the analysis wants
 * float pixels rather than PNGs. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "match_app.h"
#include "space.h"
#include "xstr.h"

typedef struct {
    const Space *sp;
    SpaceImages *images; /* owned; NULL = no image metrics */
    int n;
} Render;

typedef struct {
    const Space *sp;
    const Config *cfg;
} StimCtx;

/* The coordinates of the config's stimulus k: the space point with its id. */
static int stim_point(void *ctx, int k, double *out)
{
    StimCtx *c = ctx;
    const char *id = c->cfg->stimuli[k].id;
    for (int i = 0; i < space_n(c->sp); i++)
        if (space_id(c->sp, i) && !strcmp(space_id(c->sp, i), id)) {
            memcpy(out, space_point(c->sp, i), (size_t)space_dims(c->sp) * sizeof *out);
            return 0;
        }
    return -1;
}

/* Gray pixels in [0, 1] of the interpolated image at x (the mean of the
 * channels for RGB, as the stimuli are made, paper §4). */
static int render(void *ctx, const double *x, float *out)
{
    Render *r = ctx;
    double *w = malloc((size_t)r->n * sizeof *w);
    Image *img = NULL;
    int rc = -1;
    if (w && space_weights(r->sp, x, w) == 0 && (img = space_images_apply(r->images, w))) {
        int npix = img->width * img->height, ch = img->channels;
        for (int p = 0; p < npix; p++) {
            int s = 0;
            for (int c = 0; c < ch; c++)
                s += img->pixels[p * ch + c];
            out[p] = (float)s / (255.0f * (float)ch);
        }
        rc = 0;
    }
    image_free(img);
    free(w);
    return rc;
}

static SpaceImages *load_images(const Config *cfg, const Space *sp, const char *folder, int size,
                                char **errmsg)
{
    int n = space_n(sp);
    char **paths = calloc((size_t)n, sizeof *paths);
    SpaceImages *set = NULL, *sized = NULL;
    if (!paths) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        const char *id = space_id(sp, i);
        int k = id ? config_stimulus_index(cfg, id) : -1;
        if (folder)
            paths[i] = xasprintf("%s/%s.png", folder, id ? id : "");
        else if (k >= 0)
            paths[i] = xasprintf("%s/%s", cfg->static_dir, cfg->stimuli[k].image);
        if (!paths[i]) {
            set_err(errmsg, "matching: no image for space point %d ('%s')", i, id ? id : "");
            goto cleanup;
        }
    }
    if ((set = space_images_load((const char *const *)paths, n, errmsg)))
        sized = space_images_resized(set, size, errmsg);
cleanup:
    for (int i = 0; i < n; i++)
        free(paths[i]);
    free(paths);
    space_images_free(set);
    return sized;
}

/* Every trial's start within the space's box: the editor's sliders cannot show a point beyond
 * it, and the screen must start where the record does. 0, or -1 + *errmsg naming the key. */
static int starts_in_box(const MatchPlan *p, const double *lo, const double *hi, char **errmsg)
{
    const MatchConfig *mc = p->mc;
    for (int t = -1; t < mc->n_tasks; t++) {
        const double *x = t < 0 ? p->train_start : p->task_start[t];
        for (int a = 0; a < p->dims; a++) {
            double slack = 1e-9 * (hi[a] - lo[a]);
            if (x[a] >= lo[a] - slack && x[a] <= hi[a] + slack)
                continue;
            char key[48];
            if (t < 0)
                snprintf(key, sizeof key, "training");
            else
                snprintf(key, sizeof key, "tasks[%d]", t);
            set_err(errmsg,
                    "matching.%s.start: coordinate %d is %.6g, outside the space's box [%.6g, %.6g] "
                    "(the stimuli's extent), where the editor cannot show it",
                    key, a + 1, x[a], lo[a], hi[a]);
            return -1;
        }
    }
    return 0;
}

MatchApp *match_app_new(Store *s, const Config *cfg, const struct Space *sp,
                        const char *image_folder, int with_images, char **errmsg)
{
    const MatchConfig *mc = cfg->matching;
    MatchApp *a = calloc(1, sizeof *a);
    Render *r = calloc(1, sizeof *r);
    if (!a || !r) {
        free(a);
        free(r);
        set_err(errmsg, "out of memory");
        return NULL;
    }
    a->render_ctx = r;
    int d = space_dims(sp);
    a->lo = calloc((size_t)d, sizeof *a->lo);
    a->hi = calloc((size_t)d, sizeof *a->hi);
    a->centre = calloc((size_t)d, sizeof *a->centre);
    if (!a->lo || !a->hi || !a->centre) {
        set_err(errmsg, "out of memory");
        goto fail;
    }
    space_bounds(sp, a->lo, a->hi, a->centre);
    StimCtx sc = {sp, cfg};
    char *e = NULL;
    if (!(a->plan = match_plan_new(mc, d, a->centre, stim_point, &sc, &e))) {
        set_err(errmsg, "%s: %s", cfg->path, e ? e : "out of memory");
        free(e);
        goto fail;
    }
    if (starts_in_box(a->plan, a->lo, a->hi, &e) < 0) {
        set_err(errmsg, "%s: %s", cfg->path, e);
        free(e);
        goto fail;
    }
    r->sp = sp;
    r->n = space_n(sp);
    if (with_images && !(r->images = load_images(cfg, sp, image_folder, mc->image_size, errmsg)))
        goto fail;
    a->metric = (MatchMetricSpace){d, a->lo, a->hi, r->images ? render : NULL, r,
                                   r->images ? space_images_width(r->images) *
                                                   space_images_height(r->images)
                                             : 0};
    if (!(a->store = match_store_open(s, cfg, a->plan, errmsg)))
        goto fail;
    return a;
fail:
    match_app_free(a);
    return NULL;
}

void match_app_free(MatchApp *a)
{
    if (!a)
        return;
    match_store_close(a->store);
    match_plan_free(a->plan);
    Render *r = a->render_ctx;
    if (r)
        space_images_free(r->images);
    free(r);
    free(a->lo);
    free(a->hi);
    free(a->centre);
    free(a);
}
