/* handlers_figures.c: GET /api/v1/admin/figures/{embedding,cv,convergence}.{png,svg,pdf}
 *: the dashboard's figure downloads, drawn by analysis/figures.c from
 * the same JSON as GET /api/v1/admin/embedding and /convergence, so they match
 * `triad plot` exactly.  Query: ?which=final|current, ?dims=A,B, ?labels=1
 * (embedding); ?width=PT&height=PT&dpi=D (page). */
#include <microhttpd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "figures.h"
#include "handlers.h"
#include "monitor.h"
#include "store_embedding.h"
#include "xstr.h"

static const char *arg(Request *r, const char *name)
{
    return MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, name);
}

enum MHD_Result handle_admin_figure(Request *r)
{
    char kind[32];
    const char *dot = strrchr(r->param, '.');
    int fmt = dot ? plot_format_parse(dot) : -1;
    size_t kl = dot ? (size_t)(dot - r->param) : 0;
    if (fmt < 0 || kl == 0 || kl >= sizeof kind)
        return http_reply_error(r, ERR_NOT_FOUND, "figures are embedding, cv or convergence, "
                                "as .png, .svg or .pdf");
    memcpy(kind, r->param, kl);
    kind[kl] = 0;
    int is_emb = !strcmp(kind, "embedding"), is_cv = !strcmp(kind, "cv");
    if (!is_emb && !is_cv && strcmp(kind, "convergence"))
        return http_reply_error(r, ERR_NOT_FOUND, "figures are embedding, cv or convergence");
    const Config *cfg = r->app->cfg;
    FigureOptions fo = figure_default_options();
    PlotPage pg = plot_default_page(), *pp = NULL;
    const char *w = arg(r, "width"), *h = arg(r, "height"), *d = arg(r, "dpi");
    if (w || h || d) {
        if (w) pg.width_pt = atof(w);
        if (h) pg.height_pt = atof(h);
        if (d) pg.dpi = atoi(d);
        pp = &pg;
    }
    fo.which = arg(r, "which");
    if (fo.which && strcmp(fo.which, "final") && strcmp(fo.which, "current"))
        return http_reply_error(r, ERR_BAD_REQUEST, "which must be current or final");
    const char *dims = arg(r, "dims");
    if (dims) {
        if (sscanf(dims, "%d,%d", &fo.dim_x, &fo.dim_y) != 2)
            return http_reply_error(r, ERR_BAD_REQUEST, "dims must be two numbers, e.g. 1,2");
        fo.dim_x--;
        fo.dim_y--;
    }
    const char *lab = arg(r, "labels");
    if (lab && strcmp(lab, "0"))
        fo.thumbnails = 0;
    json_t *j = NULL;
    char *err = NULL, *note = NULL;
    unsigned char *buf = NULL;
    size_t len = 0;
    const char **ids = NULL;
    char **paths = NULL;
    int n = cfg->n_stimuli, rc;
    if ((is_emb ? store_embedding_json(r->app->store, &j, &err)
                : monitor_convergence_json(r->app->store, &j, &err)) < 0) {
        return http_reply_internal(r, err);
    }
    if (is_emb) {
        ids = calloc((size_t)(n ? n : 1), sizeof *ids);
        paths = calloc((size_t)(n ? n : 1), sizeof *paths);
        for (int q = 0; ids && paths && q < n; q++) {
            ids[q] = cfg->stimuli[q].id;
            paths[q] = xasprintf("%s/%s", r->app->static_root, cfg->stimuli[q].image);
        }
        fo.image_ids = ids;
        fo.image_paths = (const char *const *)paths;
        fo.n_images = ids && paths ? n : 0;
        rc = figure_embedding(j, &fo, (PlotFormat)fmt, pp, &buf, &len, &note, &err);
    } else if (is_cv) {
        rc = figure_cv(j, (PlotFormat)fmt, pp, &buf, &len, &err);
    } else {
        rc = figure_convergence(j, (PlotFormat)fmt, pp, &buf, &len, &err);
    }
    json_decref(j);
    for (int q = 0; paths && q < n; q++)
        free(paths[q]);
    free(paths);
    free(ids);
    free(note);
    enum MHD_Result ret;
    if (rc != 0 && strstr(err ? err : "", "dimension")) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, err); /* the embedding lacks it */
    } else if (rc != 0) {
        /* No data yet: say what the figure waits for (the dashboard's words). */
        ret = http_reply_error(
            r, ERR_NOT_FOUND,
            is_emb && fo.which && !strcmp(fo.which, "final")
                ? "No final embedding yet: it is fitted when data collection ends."
            : is_emb ? "No embedding yet: the first is fitted when batch 1 completes (with the random "
                       "selector, at the end)."
            : is_cv ? "No λ cross-validation yet: it runs on the final data when the config sets "
                      "sampling.final_cv."
                    : "No convergence figure yet: it comes with the fit after batch 1 completes.");
    } else {
        /* NAME-KIND.FMT: figures of two studies do not overwrite each other. */
        char name[128], study[80];
        size_t k = 0;
        for (const char *c = cfg->name; *c && k + 1 < sizeof study; c++)
            study[k++] = (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
                                 (*c >= '0' && *c <= '9') || *c == '.' || *c == '-' || *c == '_'
                             ? *c
                             : '_';
        study[k] = '\0';
        snprintf(name, sizeof name, "%s%s%s.%s", study, k ? "-" : "", kind,
                 plot_format_name((PlotFormat)fmt));
        ret = http_reply_bytes(r, MHD_HTTP_OK, plot_format_mime((PlotFormat)fmt), (const char *)buf,
                               len, name);
    }
    free(err);
    free(buf);
    return ret;
}
