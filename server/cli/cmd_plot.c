/* cmd_plot.c: `triad plot`: figures for papers, PNG / SVG / PDF.
 *
 *   triad plot embedding EMB.json|EMB.csv  [--dims 1,2] [--labels] [--images DIR]
 *   triad plot cv CV.json
 *   triad plot convergence CONVERGENCE.json
 *   (or --config CONFIG instead of the file: the study's database)
 * The figure goes to --out (default KIND.pdf; the extension picks the format).
 */
#define _GNU_SOURCE 1
#include <errno.h>
#include <getopt.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "config.h"
#include "paths.h"
#include "figures.h"
#include "monitor.h"
#include "store.h"
#include "store_embedding.h"
#include "xstr.h"

static void usage(FILE *f)
{
    fprintf(f,
            "usage: triad plot embedding|cv|convergence (FILE | --config CONFIG) [options]\n"
            "  FILE             embedding: the JSON of triad fit or triad cv, or embedding.csv\n"
            "                   (id,index,dim_1..); cv: cv.json; convergence: the JSON of\n"
            "                   GET /api/v1/admin/convergence\n"
            "  --config CONFIG  read the study's database instead (and its stimulus images)\n"
            "  --out FILE       .png (300 dpi), .svg or .pdf (default KIND.pdf)\n"
            "  --dims A,B       embedding: the dimensions on the axes (default 1,2)\n"
            "  --which W        embedding from the database: final or current (default final\n"
            "                   when there is one)\n"
            "  --labels         embedding: labelled points even where images are known\n"
            "  --images DIR     embedding: thumbnails from DIR/ID.png\n"
            "  --width W --height H   page size in points (72 = 1 in); --dpi D for PNG\n");
}

/* embedding.csv (id,index,dim_1.. or id,x1..) -> {ids, coordinates}. */
static json_t *csv_embedding(const char *path, char **errmsg)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        *errmsg = xasprintf("%s: %s", path, strerror(errno));
        return NULL;
    }
    json_t *ids = json_array(), *co = json_array();
    char *line = NULL;
    size_t cap = 0;
    int lineno = 0, skip = -1;
    while (getline(&line, &cap, f) > 0) {
        line[strcspn(line, "\r\n")] = 0;
        if (!*line)
            continue;
        if (++lineno == 1) {
            if (strncmp(line, "id,", 3)) {
                *errmsg = xasprintf("%s:1: an embedding CSV starts with a header id,index,dim_1,..", path);
                break;
            }
            int col = 0;
            for (char *p = line; *p; p++)
                if (*p == ',' && (col++, !strncmp(p + 1, "index", 5)) && (p[6] == ',' || !p[6]))
                    skip = col;
            continue;
        }
        char *save = NULL, *tok = strtok_r(line, ",", &save);
        json_t *row = json_array();
        json_array_append_new(ids, json_string(tok ? tok : ""));
        for (int col = 1; (tok = strtok_r(NULL, ",", &save)); col++)
            if (col != skip)
                json_array_append_new(row, json_real(strtod(tok, NULL)));
        json_array_append_new(co, row);
    }
    free(line);
    fclose(f);
    if (*errmsg || json_array_size(ids) == 0) {
        if (!*errmsg)
            *errmsg = xasprintf("%s: no points", path);
        json_decref(ids);
        json_decref(co);
        return NULL;
    }
    return json_pack("{s:o, s:o}", "ids", ids, "coordinates", co);
}

int cmd_plot(int argc, char **argv)
{
    static const struct option lo[] = {
        {"config", required_argument, 0, 'c'}, {"out", required_argument, 0, 'o'},
        {"dims", required_argument, 0, 'd'},   {"which", required_argument, 0, 'w'},
        {"labels", no_argument, 0, 'l'},       {"images", required_argument, 0, 'i'},
        {"width", required_argument, 0, 'W'},  {"height", required_argument, 0, 'H'},
        {"dpi", required_argument, 0, 'D'},    {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0}};
    const char *config = NULL, *outp = NULL, *images = NULL;
    FigureOptions fo = figure_default_options();
    PlotPage pg = plot_default_page();
    int page_given = 0, c, rc = 1;
    optind = 1;
    while ((c = getopt_long(argc, argv, "h", lo, NULL)) != -1) {
        switch (c) {
        case 'c': config = optarg; break;
        case 'o': outp = optarg; break;
        case 'd':
            if (sscanf(optarg, "%d,%d", &fo.dim_x, &fo.dim_y) != 2) {
                fprintf(stderr, "triad plot: --dims wants two numbers, e.g. 1,3\n");
                return 2;
            }
            fo.dim_x--;
            fo.dim_y--;
            break;
        case 'w': fo.which = optarg; break;
        case 'l': fo.thumbnails = 0; break;
        case 'i': images = optarg; break;
        case 'W': pg.width_pt = atof(optarg); page_given = 1; break;
        case 'H': pg.height_pt = atof(optarg); page_given = 1; break;
        case 'D': pg.dpi = atoi(optarg); page_given = 1; break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    int nops = argc - optind;
    const char *kind = nops >= 1 ? argv[optind] : NULL;
    const char *file = nops >= 2 ? argv[optind + 1] : NULL;
    if (!kind || nops > 2 || (!file == !config) ||
        (strcmp(kind, "embedding") && strcmp(kind, "cv") && strcmp(kind, "convergence"))) {
        usage(stderr);
        return 2;
    }
    char defout[64];
    snprintf(defout, sizeof defout, "%s.pdf", kind);
    if (!outp)
        outp = defout;
    int fmt = plot_format_parse(outp);
    if (fmt < 0) {
        fprintf(stderr, "triad plot: %s: the name must end in .png, .svg or .pdf\n", outp);
        return 2;
    }
    json_t *j = NULL;
    char *err = NULL, *note = NULL;
    Config *cfg = NULL;
    Store *st = NULL;
    char **paths = NULL;
    const char **pids = NULL;
    int npaths = 0;
    unsigned char *buf = NULL;
    size_t len = 0;
    if (file) {
        size_t fl = strlen(file);
        if (!strcmp(kind, "embedding") && fl > 4 && !strcmp(file + fl - 4, ".csv")) {
            j = csv_embedding(file, &err);
        } else {
            json_error_t je;
            j = json_load_file(file, 0, &je);
            if (!j)
                err = xasprintf("%s:%d: %s", file, je.line, je.text);
        }
    } else {
        if (!(cfg = config_load(config, &err)) || !(st = store_open(cfg->database, &err)) ||
            store_bind_config(st, cfg, &err) < 0)
            goto done;
        if (!strcmp(kind, "embedding"))
            store_embedding_json(st, &j, &err);
        else
            monitor_convergence_json(st, &j, &err);
    }
    if (!j)
        goto done;
    /* thumbnails: --images DIR/ID.png, else the config's stimulus images */
    if (!strcmp(kind, "embedding") && fo.thumbnails && (images || cfg)) {
        int n = cfg ? cfg->n_stimuli : 0;
        json_t *ids = json_object_get(j, "ids");
        if (!cfg && json_is_array(ids))
            n = (int)json_array_size(ids);
        paths = calloc((size_t)(n ? n : 1), sizeof *paths);
        pids = calloc((size_t)(n ? n : 1), sizeof *pids);
        for (int q = 0; paths && pids && q < n; q++) {
            const char *id = cfg ? cfg->stimuli[q].id : json_string_value(json_array_get(ids, (size_t)q));
            if (!id)
                continue;
            pids[npaths] = id;
            paths[npaths++] = images ? xasprintf("%s/%s.png", images, id)
                                     : xasprintf("%s/%s", cfg->static_dir, cfg->stimuli[q].image);
        }
        fo.image_ids = pids;
        fo.image_paths = (const char *const *)paths;
        fo.n_images = npaths;
    }
    const char *in[] = {file, config, cfg ? cfg->database : NULL};
    if (paths_check_outputs(in, 3, &outp, 1, "--out", &err) < 0 ||
        paths_check_outputs((const char *const *)paths, npaths, &outp, 1, "--out", &err) < 0)
        goto done;
    PlotPage *pp = page_given ? &pg : NULL;
    int r = !strcmp(kind, "embedding") ? figure_embedding(j, &fo, (PlotFormat)fmt, pp, &buf, &len, &note, &err)
            : !strcmp(kind, "cv")      ? figure_cv(j, (PlotFormat)fmt, pp, &buf, &len, &err)
                                       : figure_convergence(j, (PlotFormat)fmt, pp, &buf, &len, &err);
    if (r != 0 || plot_write_file(outp, buf, len, &err) != 0)
        goto done;
    if (note)
        fprintf(stderr, "triad plot: note: %s\n", note);
    fprintf(stderr, "triad plot: wrote %s (%s, %zu bytes)\n", outp, plot_format_name((PlotFormat)fmt), len);
    rc = 0;
done:
    if (rc)
        fprintf(stderr, "triad plot: %s\n", err ? err : "failed");
    for (int q = 0; q < npaths; q++)
        free(paths[q]);
    free(paths);
    free(pids);
    free(buf);
    free(err);
    free(note);
    json_decref(j);
    store_close(st);
    config_free(cfg);
    return rc;
}
