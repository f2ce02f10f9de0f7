/* cmd_space.c: `triad space`, the perceptual space offline.
 *
 *   triad space strips [SOURCE] -o strips.png [--steps 5] [--size S] [--gap G]
 *   triad space image  [SOURCE] --at x1,x2,... -o out.png [--size S]
 *   triad space brdf   [SOURCE] --at x1,x2,... -o out.binary
 *   triad space info   [SOURCE]                  the GET /api/v1/space JSON
 *   triad space serve  [SOURCE] [--listen ADDR:PORT] [--static DIR]
 *
 * SOURCE: --config CONFIG.json (its space.* keys and stimulus images) and/or
 * --embedding FIT (JSON or CSV of `triad fit`), --images DIR (ID.png),
 * --brdf-dir DIR (ID.binary), --dims D, --length-scale L.
 */
#define _GNU_SOURCE 1
#include <getopt.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "config.h"
#include "paths.h"
#include "handlers.h"
#include "http.h"
#include "space_live.h"
#include "util.h"

static const char usage_text[] =
    "usage: triad space strips|image|brdf|info|serve [options]\n"
    "  strips -o OUT.png [--steps 5] [--gap 8]   Fig. 4: one row per axis, the others at the centre\n"
    "  image  --at x1,x2,... -o OUT.png          the interpolated image at a point\n"
    "  brdf   --at x1,x2,... -o OUT.binary       the interpolated MERL BRDF at a point\n"
    "  info                                      the space as JSON (GET /api/v1/space)\n"
    "  serve  [--listen 127.0.0.1:8090] [--static DIR]   the editor and /api/v1/space only\n"
    "source of the space:\n"
    "  --config FILE       an experiment config: space.embedding, space.images, space.brdf_dir,\n"
    "                      space.dimensions, space.length_scale, and the stimuli's images\n"
    "  --embedding FIT     JSON or CSV written by triad fit (overrides the config's)\n"
    "  --images DIR        display renders DIR/ID.png (default: the config's stimuli)\n"
    "  --brdf-dir DIR      MERL BRDFs DIR/ID.binary\n"
    "  --dims D            axes (default 4, or the config's space.dimensions)\n"
    "  --length-scale L    l of Eq. 11 (default: by leave-one-out over the images)\n"
    "  --mu M              mu of Eq. 11 (default: by leave-one-out, or the config's space.mu)\n"
    "  --blend B           convex (default: weights >= 0, images and BRDFs stay in range)\n"
    "                      or affine (the plain GP mean; images clamped to 0-255)\n"
    "  --size S            images' longer side in pixels (default: the image set's)\n";

typedef struct {
    const char *config, *embedding, *images, *brdf, *out, *at, *listen, *static_dir;
    int dims, steps, gap, size, affine;
    double length_scale, mu;
} Opts;

static int parse(int argc, char **argv, Opts *o)
{
    static const struct option lo[] = {
        {"config", required_argument, 0, 'c'},  {"embedding", required_argument, 0, 'e'},
        {"images", required_argument, 0, 'i'},  {"brdf-dir", required_argument, 0, 'b'},
        {"out", required_argument, 0, 'o'},     {"at", required_argument, 0, 'a'},
        {"dims", required_argument, 0, 'd'},    {"length-scale", required_argument, 0, 'l'},
        {"steps", required_argument, 0, 's'},   {"gap", required_argument, 0, 'g'},
        {"size", required_argument, 0, 'S'},    {"listen", required_argument, 0, 'L'},
        {"static", required_argument, 0, 'T'},  {"help", no_argument, 0, 'h'},
        {"mu", required_argument, 0, 'M'},     {"blend", required_argument, 0, 'B'},
        {0, 0, 0, 0}};
    memset(o, 0, sizeof *o);
    o->steps = 5;
    o->gap = 8;
    o->length_scale = -1;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:h", lo, NULL)) != -1) {
        char *end = NULL;
        switch (c) {
        case 'c': o->config = optarg; break;
        case 'e': o->embedding = optarg; break;
        case 'i': o->images = optarg; break;
        case 'b': o->brdf = optarg; break;
        case 'o': o->out = optarg; break;
        case 'a': o->at = optarg; break;
        case 'L': o->listen = optarg; break;
        case 'T': o->static_dir = optarg; break;
        case 'd': o->dims = (int)strtol(optarg, &end, 10); break;
        case 's': o->steps = (int)strtol(optarg, &end, 10); break;
        case 'g': o->gap = (int)strtol(optarg, &end, 10); break;
        case 'S': o->size = (int)strtol(optarg, &end, 10); break;
        case 'l': o->length_scale = strtod(optarg, &end); break;
        case 'M': o->mu = strtod(optarg, &end); break;
        case 'B':
            if (strcmp(optarg, "convex") && strcmp(optarg, "affine")) {
                fprintf(stderr, "triad space: --blend must be convex or affine\n");
                return -2;
            }
            o->affine = !strcmp(optarg, "affine");
            break;
        case 'h': return -1;
        default: return -2;
        }
        if (end && (*end || end == optarg)) {
            fprintf(stderr, "triad space: bad number '%s'\n", optarg);
            return -2;
        }
    }
    if (o->dims < 0 || o->dims > 1000 || o->size < 0 || o->size > 8192 || !(o->mu >= 0)) {
        fprintf(stderr, "triad space: --dims must be 1-1000, --size 1-8192 and --mu > 0\n");
        return -2;
    }
    return optind;
}

/* --at x1,x2,...: exactly d numbers. */
static int parse_at(const char *s, int d, double *x)
{
    const char *p = s;
    for (int c = 0; c < d; c++) {
        char *end;
        x[c] = strtod(p, &end);
        if (end == p || (c < d - 1 ? *end != ',' : *end != '\0'))
            return -1;
        p = end + 1;
    }
    return 0;
}

static int write_png(const Image *img, const char *path)
{
    char *e = NULL;
    if (png_write(path, img, &e) < 0) {
        fprintf(stderr, "triad space: %s\n", e);
        free(e);
        return -1;
    }
    fprintf(stderr, "triad space: wrote %s (%d x %d, %s)\n", path, img->width, img->height,
            img->channels == 1 ? "gray" : "RGB");
    return 0;
}

static volatile sig_atomic_t stop_flag;
static void on_signal(int sig)
{
    (void)sig;
    stop_flag = 1;
}

/* triad space serve: only the space endpoints and static files (App.store NULL). */
static int serve(const Opts *o, SpaceLive *sl, const Config *cfg)
{
    char addr[256] = "127.0.0.1", root[PATH_MAX];
    int port = 8090;
    if (o->listen) {
        const char *colon = strrchr(o->listen, ':');
        char *end;
        if (!colon || colon == o->listen || (size_t)(colon - o->listen) >= sizeof addr ||
            (port = (int)strtol(colon + 1, &end, 10), *end) || port < 0 || port > 65535) {
            fprintf(stderr, "triad space: --listen must be ADDRESS:PORT\n");
            return 2;
        }
        snprintf(addr, sizeof addr, "%.*s", (int)(colon - o->listen), o->listen);
    }
    const char *sd = o->static_dir ? o->static_dir : cfg ? cfg->static_dir : "static";
    if (!realpath(sd, root)) {
        fprintf(stderr, "triad space: static folder %s not found (--static DIR)\n", sd);
        return 1;
    }
    Config lc = {0};
    lc.path = (char *)"triad space serve";
    lc.listen_address = addr;
    lc.listen_port = port;
    lc.listen_timeout_s = 30;
    lc.listen_max_connections = 256;
    lc.listen_max_connections_per_ip = 0;
    lc.listen_threads = 2;
    App app = {.cfg = &lc, .static_root = root, .started_at = now_ms(), .space = sl};
    HttpSettings hs = {.cfg = &lc, .routes = api_routes, .app = &app}; /* no store: offline routes */
    char *err = NULL;
    int bound = 0;
    struct MHD_Daemon *d = http_start(&hs, &bound, &err);
    if (!d) {
        fprintf(stderr, "triad space: %s\n", err);
        free(err);
        return 1;
    }
    printf("perceptual editor: http://%s:%d/editor.html\n", addr, bound);
    fflush(stdout);
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    while (!stop_flag)
        pause();
    http_stop(d);
    return 0;
}

/* -o must not name a file the space is made of: the config, its database, the
 * embedding, a display image or a BRDF file. 0, or -1 with *err. */
static int out_reads_input(const Opts *o, const SpaceLiveOptions *so, const Config *cfg,
                           const SpaceView *v, char **err)
{
    const Space *sp = space_view_space(v);
    int n = space_n(sp), rc = 0;
    const char *in[] = {o->config, so->embedding, cfg ? cfg->database : NULL};
    const char *const *brdfs = space_view_brdfs(v);
    if (paths_check_outputs(in, 3, &o->out, 1, "-o", err) < 0 ||
        (brdfs && paths_check_outputs(brdfs, n, &o->out, 1, "-o", err) < 0))
        return -1;
    for (int i = 0; i < n && !rc && (so->images || cfg); i++) {
        int k = so->images ? -1 : config_stimulus_index(cfg, space_id(sp, i));
        char *img = so->images ? xasprintf("%s/%s.png", so->images, space_id(sp, i))
                    : k >= 0   ? xasprintf("%s/%s", cfg->static_dir, cfg->stimuli[k].image)
                               : NULL;
        const char *one[] = {img};
        rc = paths_check_outputs(one, 1, &o->out, 1, "-o", err);
        free(img);
    }
    return rc;
}

int cmd_space(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        fputs(usage_text, argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const char *sub = argv[1];
    if (strcmp(sub, "strips") && strcmp(sub, "image") && strcmp(sub, "brdf") &&
        strcmp(sub, "info") && strcmp(sub, "serve")) {
        fprintf(stderr, "triad space: unknown subcommand '%s'\n%s", sub, usage_text);
        return 2;
    }
    Opts o;
    int first = parse(argc - 1, argv + 1, &o);
    if (first < 0 || first != argc - 1) {
        fputs(usage_text, first == -1 ? stdout : stderr);
        return first == -1 ? 0 : 2;
    }
    int need_out = strcmp(sub, "info") && strcmp(sub, "serve");
    if ((need_out && !o.out) || ((!strcmp(sub, "image") || !strcmp(sub, "brdf")) && !o.at)) {
        fprintf(stderr, "triad space %s: needs%s%s\n", sub, o.out || !need_out ? "" : " -o FILE",
                o.at || !strcmp(sub, "strips") ? "" : " --at x1,x2,...");
        return 2;
    }
    int rc = 1;
    char *err = NULL;
    Config *cfg = NULL;
    SpaceLive *sl = NULL;
    SpaceView *v = NULL;
    double *x = NULL, *w = NULL;
    Image *img = NULL;
    char emb[PATH_MAX], ims[PATH_MAX], brd[PATH_MAX];
    SpaceLiveOptions so = {0};
    so.settings = space_default_settings();
    if (o.config) {
        cfg = config_load(o.config, &err);
        if (!cfg)
            goto done;
        so = space_live_options(cfg, NULL, emb, ims, brd);
    }
    if (o.embedding)
        so.embedding = o.embedding;
    if (o.images)
        so.images = o.images;
    if (o.brdf)
        so.brdf_dir = o.brdf;
    if (o.dims)
        so.settings.dimensions = o.dims;
    if (o.length_scale >= 0)
        so.settings.length_scale = o.length_scale;
    if (o.mu > 0) {
        so.settings.mu = o.mu;
        so.settings.choose_mu = 0;
    }
    so.settings.blend = o.affine ? SPACE_BLEND_AFFINE : SPACE_BLEND_CONVEX;
    if (!so.embedding) {
        err = xstrdup("no embedding: give --embedding FIT.json or a --config with space.embedding");
        goto done;
    }
    sl = space_live_new(&so, &err);
    if (!sl)
        goto done;
    const char *why = NULL;
    v = space_live_acquire(sl, &why);
    if (!v) {
        err = xstrdup(why);
        goto done;
    }
    const Space *sp = space_view_space(v);
    int d = space_dims(sp), n = space_n(sp);
    double var = space_variance_kept(sp);
    fprintf(stderr, "triad space: %d points, %d of %d axes", n, d, space_embedding_dims(sp));
    if (var >= 0)
        fprintf(stderr, " holding %.1f%% of the variance", 100 * var);
    fprintf(stderr, ", length scale %.4g, mu %g, %s blend\n", space_length_scale(sp),
            space_mu(sp), space_blend(sp) == SPACE_BLEND_CONVEX ? "convex" : "affine");
    const SpaceLoo *loo = space_loo(sp);
    if (loo->done)
        fprintf(stderr, "triad space: leave-one-out RMSE %.2f/255 (nearest stimulus %.2f/255), "
                        "better than the nearest for %.0f%% of %d stimuli; at the stimuli %.2f/255; %s\n",
                loo->rmse, loo->nearest_rmse, 100 * loo->better_share, n, loo->self_rmse,
                loo->chosen ? "l and mu chosen by it" : "l and mu as given");
    if (!strcmp(sub, "info")) {
        json_t *info = space_view_info(v);
        char *txt = json_dumps(info, JSON_INDENT(1) | JSON_REAL_PRECISION(10));
        json_decref(info);
        if (txt)
            printf("%s\n", txt);
        free(txt);
        rc = txt ? 0 : 1;
        goto done;
    }
    if (!strcmp(sub, "serve")) {
        rc = serve(&o, sl, cfg);
        goto done;
    }
    if (out_reads_input(&o, &so, cfg, v, &err) < 0)
        goto done;
    x = malloc((size_t)d * sizeof(double));
    w = malloc((size_t)n * sizeof(double));
    if (!x || !w)
        goto done;
    if (o.at && parse_at(o.at, d, x) < 0) {
        fprintf(stderr, "triad space: --at must be exactly %d numbers, comma-separated\n", d);
        rc = 2;
        goto done;
    }
    if (!strcmp(sub, "brdf")) {
        const char *const *paths = space_view_brdfs(v);
        if (!paths) {
            err = xstrdup("no BRDF files: give --brdf-dir DIR (ID.binary) or a config whose "
                          "stimuli all have a data file");
            goto done;
        }
        if (space_weights(sp, x, w) < 0 || space_brdf_export(paths, n, w, o.out, &err) < 0)
            goto done;
        fprintf(stderr, "triad space: wrote %s\n", o.out);
        rc = 0;
        goto done;
    }
    /* strips and image need the image set, at --size */
    int native = space_view_image_size(v);
    if (!native) {
        err = xstrdup("no images: give --images DIR (ID.png) or a --config");
        goto done;
    }
    if (!strcmp(sub, "image")) {
        unsigned char *png = NULL;
        size_t len = 0;
        if (space_view_png(v, x, o.size == native ? 0 : o.size, &png, &len, &err) < 0)
            goto done;
        FILE *f = fopen(o.out, "wb");
        int ok = f && fwrite(png, 1, len, f) == len;
        if (f && fclose(f) != 0)
            ok = 0;
        free(png);
        if (!ok) {
            err = xasprintf("%s: write failed", o.out);
            goto done;
        }
        fprintf(stderr, "triad space: wrote %s\n", o.out);
        rc = 0;
        goto done;
    }
    /* strips: tiles at --size */
    img = space_view_strips(v, o.size, o.steps, o.gap, &err);
    if (img && write_png(img, o.out) == 0)
        rc = 0;
done:
    if (err)
        fprintf(stderr, "triad space %s: %s\n", sub, err);
    free(err);
    image_free(img);
    free(x);
    free(w);
    space_view_release(v);
    space_live_free(sl);
    config_free(cfg);
    return rc;
}
