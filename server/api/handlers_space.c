/* handlers_space.c: GET /api/v1/space, /api/v1/space/image and
 * /api/v1/space/brdf, the perceptual space (paper §6-7).  The
 * shapes are documented in analysis/space.h and server/README.md.  No
 * authentication: the editor runs in participants' browsers. */
#define _XOPEN_SOURCE 700 /* mkstemp, fdopen */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "handlers.h"
#include "log.h"
#include "space_live.h"
#include "util.h"

#define MIN_SIZE 16
#define MAX_SIZE 1024

/* The view the request's v= names (the current one, or the one before a
 * rebuild), else the current one. */
static SpaceView *acquire(Request *r, enum MHD_Result *res)
{
    const char *why = NULL;
    const char *ver = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "v");
    SpaceView *v = space_live_acquire_version(r->app->space, ver, &why);
    if (!v)
        *res = http_reply_error(r, ERR_UNAVAILABLE, why);
    return v;
}

enum MHD_Result handle_space(Request *r)
{
    enum MHD_Result res;
    SpaceView *v = acquire(r, &res);
    if (!v)
        return res;
    res = http_reply_json(r, 200, space_view_info(v));
    space_view_release(v);
    return res;
}

/* x=x1,...,xd: exactly d finite numbers into x.  0, or -1 with msg filled. */
static int parse_point(const char *s, int d, double *x, char *msg, size_t cap)
{
    if (!s || !*s) {
        snprintf(msg, cap, "x must give the %d coordinates, comma-separated", d);
        return -1;
    }
    const char *p = s;
    for (int c = 0; c < d; c++) {
        char *end;
        errno = 0;
        x[c] = strtod(p, &end);
        if (end == p || !isfinite(x[c]) || errno == ERANGE || (*end && *end != ',') ||
            (c < d - 1 && *end != ',') || (c == d - 1 && *end)) {
            snprintf(msg, cap, "x must be exactly %d finite numbers, comma-separated", d);
            return -1;
        }
        p = end + 1;
    }
    return 0;
}

/* The point of ?x=, or NULL after queueing the 400 reply. */
static double *query_point(Request *r, const Space *sp, enum MHD_Result *res)
{
    int d = space_dims(sp);
    char msg[128];
    double *x = malloc((size_t)d * sizeof(double));
    if (!x) {
        *res = http_reply_error(r, ERR_INTERNAL, "out of memory");
        return NULL;
    }
    const char *q = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "x");
    if (parse_point(q, d, x, msg, sizeof msg) < 0) {
        free(x);
        *res = http_reply_error(r, ERR_BAD_REQUEST, msg);
        return NULL;
    }
    return x;
}

enum MHD_Result handle_space_image(Request *r)
{
    enum MHD_Result res;
    SpaceView *v = acquire(r, &res);
    if (!v)
        return res;
    double *x = NULL;
    unsigned char *png = NULL;
    size_t len = 0;
    char *err = NULL;
    if (!space_view_image_size(v)) {
        res = http_reply_error(r, ERR_UNAVAILABLE, "the perceptual space has no image set");
        goto done;
    }
    x = query_point(r, space_view_space(v), &res);
    if (!x)
        goto done;
    int size = 0;
    const char *qs = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "size");
    if (qs) {
        char *end;
        long s = strtol(qs, &end, 10);
        if (end == qs || *end || s < MIN_SIZE || s > MAX_SIZE) {
            res = http_reply_error(r, ERR_BAD_REQUEST, "size must be an integer in [16, 1024]");
            goto done;
        }
        size = (int)s;
    }
    if (space_view_png(v, x, size, &png, &len, &err) < 0) {
        res = http_reply_error(r, ERR_INTERNAL, err);
        goto done;
    }
    struct MHD_Response *resp = MHD_create_response_from_buffer(len, png, MHD_RESPMEM_MUST_FREE);
    if (!resp) {
        res = MHD_NO;
        goto done;
    }
    png = NULL;
    MHD_add_response_header(resp, "Content-Type", "image/png");
    /* The same x, size and version always give the same bytes. */
    const char *ver = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "v");
    int immutable = ver && !strcmp(ver, space_view_version(v));
    MHD_add_response_header(resp, "Cache-Control", immutable ? "public, max-age=86400" : "no-store");
    MHD_add_response_header(resp, "X-Space-Version", space_view_version(v));
    res = http_reply_response(r, 200, resp);
done:
    free(png);
    free(x);
    free(err);
    space_view_release(v);
    return res;
}

enum MHD_Result handle_space_brdf(Request *r)
{
    enum MHD_Result res;
    SpaceView *v = acquire(r, &res);
    if (!v)
        return res;
    const Space *sp = space_view_space(v);
    const char *const *paths = space_view_brdfs(v);
    double *x = NULL, *w = NULL;
    char *err = NULL;
    int fd = -1;
    FILE *f = NULL;
    if (!paths) {
        res = http_reply_error(r, ERR_NOT_FOUND, "no BRDF files are configured (space.brdf_dir)");
        goto done;
    }
    x = query_point(r, sp, &res);
    if (!x)
        goto done;
    w = malloc((size_t)space_n(sp) * sizeof(double));
    if (!w || space_weights(sp, x, w) < 0) {
        res = http_reply_error(r, ERR_INTERNAL, "out of memory");
        goto done;
    }
    /* Streamed to an unlinked temporary file, then sent from its descriptor:
     * neither the inputs nor the output sit in memory. */
    const char *tmpdir = getenv("TMPDIR");
    char tmpl[4096];
    snprintf(tmpl, sizeof tmpl, "%s/triad-brdf-XXXXXX", tmpdir && *tmpdir ? tmpdir : "/tmp");
    fd = mkstemp(tmpl);
    if (fd < 0) {
        err = xasprintf("BRDF export: cannot create a temporary file in %s: %s",
                        tmpdir && *tmpdir ? tmpdir : "/tmp", strerror(errno));
        res = http_reply_error(r, ERR_INTERNAL, err);
        goto done;
    }
    unlink(tmpl);
    int fd2 = dup(fd);
    f = fd2 >= 0 ? fdopen(fd2, "w+b") : NULL;
    size_t bytes = 0;
    if (!f || space_brdf_write(paths, space_n(sp), w, f, &bytes, &err) < 0) {
        res = http_reply_error(r, ERR_INTERNAL, err ? err : "BRDF export failed");
        if (!f && fd2 >= 0)
            close(fd2);
        goto done;
    }
    fclose(f);
    f = NULL;
    struct MHD_Response *resp = MHD_create_response_from_fd_at_offset64(bytes, fd, 0);
    if (!resp) {
        res = MHD_NO;
        goto done;
    }
    fd = -1; /* MHD closes it */
    MHD_add_response_header(resp, "Content-Type", "application/octet-stream");
    MHD_add_response_header(resp, "Content-Disposition", "attachment; filename=\"triad-space.binary\"");
    res = http_reply_response(r, 200, resp);
done:
    if (f)
        fclose(f);
    if (fd >= 0)
        close(fd);
    free(x);
    free(w);
    free(err);
    space_view_release(v);
    return res;
}
