/* space_live.c: the server's current perceptual space and its caches.  See
 * space_live.h. */
#define _XOPEN_SOURCE 700
#include "space_live.h"

#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "log.h"
#include "space_source.h"
#include "util.h"

#define MAX_SIZES 8                   /* cached resampled image sets per view */
#define PNG_CACHE_ENTRIES 1024        /* cached PNGs per view ... */
#define PNG_CACHE_BYTES (48u << 20)   /* ... and their bytes at most */

typedef struct {
    int size;
    SpaceImages *set; /* owned */
} SizedSet;

typedef struct {
    double *x;          /* d coordinates, owned; NULL = free slot */
    int size;
    unsigned char *png; /* owned */
    size_t len;
    uint64_t used;      /* LRU clock */
} PngEntry;

struct SpaceView {
    pthread_mutex_t mu; /* refs and the caches */
    int refs;
    int n;               /* points (and BRDF paths) */
    Space *space;
    SpaceImages *images; /* native size; NULL = no image set */
    SizedSet sized[MAX_SIZES];
    int n_sized;
    char **brdfs;        /* n paths, or NULL */
    json_t *info;
    char version[64];
    PngEntry *cache;     /* PNG_CACHE_ENTRIES */
    size_t cache_bytes;
    uint64_t clock;
};

struct SpaceLive {
    pthread_mutex_t mu; /* cur, the check state */
    SpaceLiveOptions o; /* strings owned (copies) */
    SpaceView *cur;
    SpaceView *prev;    /* the view cur replaced, kept for requests that name its version */
    const char *why;    /* why there is no view */
    int64_t checked_ms;
    int64_t final_created; /* created_at of the final fit in cur or tried; 0 = none */
    char **stim_ids;    /* the experiment's ids, borrowed from cfg */
};

static void view_free(SpaceView *v)
{
    if (!v)
        return;
    space_free(v->space);
    space_images_free(v->images);
    for (int k = 0; k < v->n_sized; k++)
        space_images_free(v->sized[k].set);
    for (int i = 0; v->brdfs && i < v->n; i++)
        free(v->brdfs[i]);
    free(v->brdfs);
    json_decref(v->info);
    for (int k = 0; v->cache && k < PNG_CACHE_ENTRIES; k++) {
        free(v->cache[k].x);
        free(v->cache[k].png);
    }
    free(v->cache);
    pthread_mutex_destroy(&v->mu);
    free(v);
}

void space_view_release(SpaceView *v)
{
    if (!v)
        return;
    pthread_mutex_lock(&v->mu);
    int last = --v->refs == 0;
    pthread_mutex_unlock(&v->mu);
    if (last)
        view_free(v);
}

/* The info JSON of GET /api/v1/space. */
static json_t *info_json(const SpaceView *v, json_t *source)
{
    const Space *sp = v->space;
    int d = space_dims(sp), n = space_n(sp);
    double *lo = malloc((size_t)d * sizeof(double)), *hi = malloc((size_t)d * sizeof(double)),
           *ce = malloc((size_t)d * sizeof(double));
    json_t *axes = json_array(), *centre = json_array(), *stim = json_array();
    if (lo && hi && ce) {
        space_bounds(sp, lo, hi, ce);
        for (int c = 0; c < d; c++) {
            json_array_append_new(axes, json_pack("{s:f, s:f, s:f}", "min", lo[c], "max", hi[c],
                                                  "centre", ce[c]));
            json_array_append_new(centre, json_real(ce[c]));
        }
    }
    for (int i = 0; i < n; i++) {
        json_t *x = json_array();
        for (int c = 0; c < d; c++)
            json_array_append_new(x, json_real(space_point(sp, i)[c]));
        json_array_append_new(stim, json_pack("{s:s, s:o}", "id", space_id(sp, i), "x", x));
    }
    double var = space_variance_kept(sp);
    json_t *img = v->images ? json_pack("{s:i, s:i, s:i}", "width", space_images_width(v->images),
                                        "height", space_images_height(v->images), "channels",
                                        space_images_channels(v->images))
                            : json_null();
    const SpaceLoo *loo = space_loo(sp);
    json_t *jloo = loo->done ? json_pack("{s:f, s:f, s:f, s:f, s:i, s:b, s:s}", "rmse", loo->rmse,
                                         "nearest_rmse", loo->nearest_rmse, "better_share",
                                         loo->better_share, "self_rmse", loo->self_rmse,
                                         "candidates", loo->candidates,
                                         "chosen", loo->chosen, "data", "images")
                             : json_null();
    json_t *info = json_pack("{s:i, s:i, s:i, s:f, s:f, s:o, s:o, s:o, s:o, s:o, s:s, s:o, s:b, "
                             "s:s, s:o}",
                             "dimensions", d, "n", n, "embedding_dimensions",
                             space_embedding_dims(sp), "mu", space_mu(sp), "length_scale",
                             space_length_scale(sp), "variance_kept",
                             var >= 0 ? json_real(var) : json_null(), "axes", axes, "centre",
                             centre, "stimuli", stim, "source", source, "version", v->version,
                             "image", img, "brdf", v->brdfs != NULL, "blend",
                             space_blend(sp) == SPACE_BLEND_CONVEX ? "convex" : "affine", "loo",
                             jloo);
    free(lo);
    free(hi);
    free(ce);
    return info;
}

/* A new view of src (borrowed).  kind is "final" or "file". */
static SpaceView *view_build(const SpaceLive *sl, const SpaceSource *src, const char *kind,
                             const char *path, char **errmsg)
{
    const SpaceLiveOptions *o = &sl->o;
    const Config *cfg = o->cfg;
    SpaceView *v = calloc(1, sizeof *v);
    char **paths = calloc((size_t)src->n, sizeof(char *));
    int ok = 0, n = src->n;
    if (!v || !paths) {
        free(v);
        free(paths);
        set_err(errmsg, "space: out of memory");
        return NULL;
    }
    pthread_mutex_init(&v->mu, NULL);
    v->refs = 1;
    v->n = n;
    v->cache = calloc(PNG_CACHE_ENTRIES, sizeof *v->cache);
    v->space = space_new(n, src->cols, src->X, src->explained, (const char *const *)src->ids,
                         &o->settings, errmsg);
    if (!v->cache || !v->space)
        goto cleanup;
    /* The display images: ID.png in space.images, else the stimuli's own. */
    int have_images = o->images || cfg;
    for (int i = 0; have_images && i < n; i++) {
        const char *id = src->ids[i];
        if (o->images) {
            paths[i] = xasprintf("%s/%s.png", o->images, id);
        } else {
            int k = config_stimulus_index(cfg, id);
            if (k < 0) {
                set_err(errmsg, "space: %s: '%s' is not a stimulus of %s (set space.images to a "
                                "folder of ID.png renders)", path, id, cfg->path);
                goto cleanup;
            }
            paths[i] = xstrdup(cfg->stimuli[k].file); /* under stimuli_dir or static_dir */
        }
        if (!paths[i]) {
            set_err(errmsg, "space: out of memory");
            goto cleanup;
        }
    }
    if (have_images) {
        char *e = NULL;
        v->images = space_images_load((const char *const *)paths, n, &e);
        if (!v->images) {
            set_err(errmsg, "space images: %s", e ? e : "cannot load");
            free(e);
            goto cleanup;
        }
        /* l (and μ when asked) by leave-one-out over the display images */
        double values = 0, *gram = space_images_gram(v->images, &values);
        char *e2 = NULL;
        if (!gram || space_fit_loo(v->space, gram, values, &e2) < 0) {
            set_err(errmsg, "space: %s", e2 ? e2 : "out of memory");
            free(e2);
            free(gram);
            goto cleanup;
        }
        free(gram);
    }
    /* BRDFs: ID.binary in space.brdf_dir, else stimuli[].data when all have one. */
    int have_brdf = o->brdf_dir != NULL;
    if (!have_brdf && cfg) {
        have_brdf = 1;
        for (int i = 0; i < n && have_brdf; i++) {
            int k = config_stimulus_index(cfg, src->ids[i]);
            have_brdf = k >= 0 && cfg->stimuli[k].data;
        }
    }
    if (have_brdf) {
        v->brdfs = calloc((size_t)n, sizeof(char *));
        if (!v->brdfs) {
            set_err(errmsg, "space: out of memory");
            goto cleanup;
        }
        MerlHeader h0 = {{0, 0, 0}, 0};
        for (int i = 0; i < n; i++) {
            v->brdfs[i] = o->brdf_dir
                              ? xasprintf("%s/%s.binary", o->brdf_dir, src->ids[i])
                              : xstrdup(cfg->stimuli[config_stimulus_index(cfg, src->ids[i])].data);
            MerlHeader h;
            char *e = NULL;
            if (!v->brdfs[i] || merl_header(v->brdfs[i], &h, &e) < 0) {
                set_err(errmsg, "space BRDFs: %s", e ? e : "out of memory");
                free(e);
                goto cleanup;
            }
            if (i == 0)
                h0 = h;
            else if (memcmp(h.dims, h0.dims, sizeof h.dims)) {
                set_err(errmsg, "space BRDFs: %s and %s have different dims", v->brdfs[0],
                        v->brdfs[i]);
                goto cleanup;
            }
        }
    }
    json_t *source = json_pack("{s:s}", "kind", kind);
    if (!strcmp(kind, "final")) {
        json_object_set_new(source, "batch", json_integer(src->batch));
        char iso[32];
        format_iso_ms(src->created_at, iso);
        json_object_set_new(source, "created_at", json_string(iso));
        snprintf(v->version, sizeof v->version, "final-%d-%lld-d%d", src->batch,
                 (long long)src->created_at, space_dims(v->space));
    } else {
        struct stat st;
        long long mt = stat(path, &st) == 0 ? (long long)st.st_mtime : 0;
        json_object_set_new(source, "path", json_string(path));
        snprintf(v->version, sizeof v->version, "file-%lld-d%d", mt, space_dims(v->space));
    }
    if (src->lambda >= 0)
        json_object_set_new(source, "lambda", json_real(src->lambda));
    v->info = info_json(v, source);
    ok = v->info != NULL;
    if (!ok)
        set_err(errmsg, "space: out of memory");
cleanup:
    for (int i = 0; i < n; i++)
        free(paths[i]);
    free(paths);
    if (!ok) {
        view_free(v);
        return NULL;
    }
    return v;
}

static char *dup_or_null(const char *s) { return s && s[0] ? xstrdup(s) : NULL; }

static void resolve_into(const Config *cfg, const char *p, char *out)
{
    out[0] = '\0';
    if (!p || !p[0])
        return;
    if (p[0] == '/' || !cfg)
        snprintf(out, PATH_MAX, "%s", p);
    else
        snprintf(out, PATH_MAX, "%s/%s", cfg->dir, p);
}

SpaceLiveOptions space_live_options(const Config *cfg, Store *store, char *emb, char *img,
                                    char *brdf)
{
    SpaceLiveOptions o = {0};
    o.store = store;
    o.cfg = cfg;
    o.settings = space_default_settings();
    o.settings.dimensions = cfg->space.dimensions;
    o.settings.length_scale = cfg->space.length_scale;
    if (cfg->space.mu > 0) {
        o.settings.mu = cfg->space.mu;
        o.settings.choose_mu = 0;
    }
    resolve_into(cfg, cfg->space.embedding, emb);
    resolve_into(cfg, cfg->space.images, img);
    resolve_into(cfg, cfg->space.brdf_dir, brdf);
    o.embedding = emb[0] ? emb : NULL;
    o.images = img[0] ? img : NULL;
    o.brdf_dir = brdf[0] ? brdf : NULL;
    return o;
}

void space_live_free(SpaceLive *sl)
{
    if (!sl)
        return;
    space_view_release(sl->cur);
    space_view_release(sl->prev);
    free((char *)sl->o.embedding);
    free((char *)sl->o.images);
    free((char *)sl->o.brdf_dir);
    free(sl->stim_ids);
    pthread_mutex_destroy(&sl->mu);
    free(sl);
}

/* Looks for a new final fit; on one, replaces cur.  Called with sl->mu held. */
static int check_final(SpaceLive *sl, char **errmsg)
{
    if (!sl->o.store || !sl->o.cfg)
        return 0;
    SpaceSource src;
    int r = space_source_final(sl->o.store, (const char *const *)sl->stim_ids,
                               sl->o.cfg->n_stimuli, sl->final_created, &src, errmsg);
    if (r <= 0)
        return r;
    sl->final_created = src.created_at; /* tried: not again, even if it fails */
    SpaceView *v = view_build(sl, &src, "final", NULL, errmsg);
    space_source_free(&src);
    if (!v)
        return -1;
    space_view_release(sl->prev);
    sl->prev = sl->cur;
    sl->cur = v;
    LOG(LOG_INFO, "perceptual space: now the experiment's final embedding (%s, %d axes)",
        v->version, space_dims(v->space));
    return 1;
}

SpaceLive *space_live_new(const SpaceLiveOptions *o, char **errmsg)
{
    SpaceLive *sl = calloc(1, sizeof *sl);
    if (!sl) {
        set_err(errmsg, "space: out of memory");
        return NULL;
    }
    pthread_mutex_init(&sl->mu, NULL);
    sl->o = *o;
    sl->o.embedding = dup_or_null(o->embedding);
    sl->o.images = dup_or_null(o->images);
    sl->o.brdf_dir = dup_or_null(o->brdf_dir);
    sl->why = "no perceptual space yet: the experiment has no final embedding and the config "
              "sets no space.embedding";
    if (o->cfg) {
        sl->stim_ids = calloc((size_t)o->cfg->n_stimuli, sizeof(char *));
        if (!sl->stim_ids) {
            set_err(errmsg, "space: out of memory");
            goto fail;
        }
        for (int i = 0; i < o->cfg->n_stimuli; i++)
            sl->stim_ids[i] = o->cfg->stimuli[i].id;
    }
    sl->checked_ms = now_ms();
    if (check_final(sl, errmsg) < 0)
        goto fail;
    if (!sl->cur && sl->o.embedding) {
        SpaceSource src;
        if (space_source_read(sl->o.embedding, &src, errmsg) < 0)
            goto fail;
        sl->cur = view_build(sl, &src, "file", sl->o.embedding, errmsg);
        space_source_free(&src);
        if (!sl->cur)
            goto fail;
    }
    return sl;
fail:
    space_live_free(sl);
    return NULL;
}

SpaceView *space_live_acquire(SpaceLive *sl, const char **why)
{
    return space_live_acquire_version(sl, NULL, why);
}

SpaceView *space_live_acquire_version(SpaceLive *sl, const char *version, const char **why)
{
    if (!sl) {
        *why = "no perceptual space is configured";
        return NULL;
    }
    pthread_mutex_lock(&sl->mu);
    int64_t now = now_ms();
    if (sl->o.store && now - sl->checked_ms >= SPACE_LIVE_CHECK_MS) {
        sl->checked_ms = now;
        char *err = NULL;
        if (check_final(sl, &err) < 0)
            LOG(LOG_ERROR, "perceptual space from the final embedding: %s", err ? err : "failed");
        free(err);
    }
    SpaceView *v = sl->cur;
    if (version && sl->prev && !strcmp(version, sl->prev->version) &&
        !(v && !strcmp(version, v->version)))
        v = sl->prev;
    if (v) {
        pthread_mutex_lock(&v->mu);
        v->refs++;
        pthread_mutex_unlock(&v->mu);
    } else {
        *why = sl->why;
    }
    pthread_mutex_unlock(&sl->mu);
    return v;
}

const Space *space_view_space(const SpaceView *v) { return v->space; }
const char *space_view_version(const SpaceView *v) { return v->version; }
json_t *space_view_info(const SpaceView *v) { return json_incref(v->info); }
const char *const *space_view_brdfs(const SpaceView *v)
{
    return (const char *const *)v->brdfs;
}

int space_view_image_size(const SpaceView *v)
{
    if (!v->images)
        return 0;
    int w = space_images_width(v->images), h = space_images_height(v->images);
    return w > h ? w : h;
}

/* The image set at `size` (cached), or a temporary one in *tmp when the
 * cache of sizes is full.  Called without v->mu. */
static const SpaceImages *sized_set(SpaceView *v, int size, SpaceImages **tmp, char **errmsg)
{
    *tmp = NULL;
    if (size == 0 || size == space_view_image_size(v))
        return v->images;
    pthread_mutex_lock(&v->mu);
    for (int k = 0; k < v->n_sized; k++)
        if (v->sized[k].size == size) {
            const SpaceImages *s = v->sized[k].set;
            pthread_mutex_unlock(&v->mu);
            return s;
        }
    /* made under the lock, once; sets are never dropped while the view lives */
    SpaceImages *s = space_images_resized(v->images, size, errmsg);
    if (s && v->n_sized < MAX_SIZES) {
        v->sized[v->n_sized].size = size;
        v->sized[v->n_sized++].set = s;
    } else {
        *tmp = s;
    }
    pthread_mutex_unlock(&v->mu);
    return s;
}

int space_view_png(SpaceView *v, const double *x, int size, unsigned char **png, size_t *len,
                   char **errmsg)
{
    int d = space_dims(v->space);
    size_t xb = (size_t)d * sizeof(double);
    *png = NULL;
    if (!v->images) {
        set_err(errmsg, "the perceptual space has no image set");
        return -1;
    }
    pthread_mutex_lock(&v->mu);
    for (int k = 0; k < PNG_CACHE_ENTRIES; k++) {
        PngEntry *e = &v->cache[k];
        if (e->x && e->size == size && !memcmp(e->x, x, xb)) {
            e->used = ++v->clock;
            *png = malloc(e->len);
            if (*png) {
                memcpy(*png, e->png, e->len);
                *len = e->len;
            }
            pthread_mutex_unlock(&v->mu);
            if (!*png)
                set_err(errmsg, "out of memory");
            return *png ? 0 : -1;
        }
    }
    pthread_mutex_unlock(&v->mu);
    SpaceImages *tmp = NULL;
    const SpaceImages *set = sized_set(v, size, &tmp, errmsg);
    if (!set)
        return -1;
    Image *img = space_image_at(v->space, set, x, errmsg);
    space_images_free(tmp);
    if (!img)
        return -1;
    char *e = NULL;
    int rc = png_encode(img, png, len, &e);
    image_free(img);
    if (rc < 0) {
        set_err(errmsg, "%s", e ? e : "cannot encode a PNG");
        free(e);
        return -1;
    }
    /* into the cache: the least recently used slot, and within the byte cap */
    double *kx = malloc(xb);
    unsigned char *copy = malloc(*len);
    if (!kx || !copy || *len > PNG_CACHE_BYTES / 4) {
        free(kx);
        free(copy);
        return 0;
    }
    memcpy(kx, x, xb);
    memcpy(copy, *png, *len);
    pthread_mutex_lock(&v->mu);
    for (;;) { /* evict least recently used entries until it fits */
        int victim = -1, free_slot = -1;
        for (int k = 0; k < PNG_CACHE_ENTRIES; k++) {
            if (!v->cache[k].x)
                free_slot = k;
            else if (victim < 0 || v->cache[k].used < v->cache[victim].used)
                victim = k;
        }
        if (free_slot >= 0 && v->cache_bytes + *len <= PNG_CACHE_BYTES) {
            PngEntry *ent = &v->cache[free_slot];
            ent->x = kx;
            ent->png = copy;
            ent->len = *len;
            ent->size = size;
            ent->used = ++v->clock;
            v->cache_bytes += *len;
            break;
        }
        if (victim < 0) { /* cannot happen: len <= cap / 4 */
            free(kx);
            free(copy);
            break;
        }
        PngEntry *ent = &v->cache[victim];
        v->cache_bytes -= ent->len;
        free(ent->x);
        free(ent->png);
        ent->x = NULL;
        ent->png = NULL;
    }
    pthread_mutex_unlock(&v->mu);
    return 0;
}

Image *space_view_strips(SpaceView *v, int size, int steps, int gap, char **errmsg)
{
    if (!v->images) {
        set_err(errmsg, "the perceptual space has no image set");
        return NULL;
    }
    SpaceImages *tmp = NULL;
    const SpaceImages *set = sized_set(v, size, &tmp, errmsg);
    if (!set)
        return NULL;
    char *e = NULL;
    Image *img = space_strips(v->space, set, steps, gap, &e);
    if (!img) {
        set_err(errmsg, "%s", e ? e : "out of memory");
        free(e);
    }
    space_images_free(tmp);
    return img;
}
