/* figures.c: the embedding, λ cross-validation and convergence figures from JSON. */
#include "figures.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

FigureOptions figure_default_options(void)
{
    FigureOptions o;
    memset(&o, 0, sizeof o);
    o.dim_x = 0;
    o.dim_y = 1;
    o.thumbnails = 1;
    return o;
}

static double num(const json_t *v)
{
    return json_is_number(v) ? json_number_value(v) : NAN;
}

/* A JSON array of numbers as a new C array (NAN for null); NULL if not an
 * array of length n (n < 0: any length, stored in *n). */
static double *numbers(const json_t *a, int *n)
{
    if (!json_is_array(a) || (*n >= 0 && (int)json_array_size(a) != *n))
        return NULL;
    *n = (int)json_array_size(a);
    double *v = malloc((size_t)(*n ? *n : 1) * sizeof *v);
    for (int q = 0; v && q < *n; q++)
        v[q] = num(json_array_get(a, (size_t)q));
    return v;
}

int figure_embedding(const json_t *j, const FigureOptions *o, PlotFormat fmt, const PlotPage *pg,
                     unsigned char **out, size_t *len, char **note, char **errmsg)
{
    FigureOptions d = o ? *o : figure_default_options();
    if (note)
        *note = NULL;
    const json_t *e = j;
    if (json_object_get(j, "final") || json_object_get(j, "current")) {
        const char *w = d.which ? d.which : json_is_object(json_object_get(j, "final")) ? "final"
                                                                                        : "current";
        e = json_object_get(j, w);
        if (!json_is_object(e)) {
            put_err(errmsg, "figure: there is no %s embedding yet", w);
            return -1;
        }
    }
    const json_t *co = json_object_get(e, "coordinates"), *ids = json_object_get(e, "ids");
    const json_t *var = json_object_get(e, "variance_explained");
    int n = json_is_array(co) ? (int)json_array_size(co) : json_is_object(co) ? (int)json_object_size(co) : 0;
    if (n < 1) {
        put_err(errmsg, "figure: the embedding JSON has no \"coordinates\"");
        return -1;
    }
    double *x = calloc((size_t)n, sizeof *x), *y = calloc((size_t)n, sizeof *y);
    const char **lab = calloc((size_t)n, sizeof *lab), **img = calloc((size_t)n, sizeof *img);
    int rc = -1, k = 0, dims = -1;
    if (!x || !y || !lab || !img) {
        put_err(errmsg, "figure: out of memory");
        goto cleanup;
    }
    if (json_is_array(co)) {
        for (k = 0; k < n; k++) {
            const json_t *row = json_array_get(co, (size_t)k);
            lab[k] = json_string_value(json_array_get(ids, (size_t)k));
            if (dims < 0)
                dims = (int)json_array_size(row);
            x[k] = num(json_array_get(row, (size_t)d.dim_x));
            y[k] = num(json_array_get(row, (size_t)d.dim_y));
        }
    } else {
        const char *key;
        json_t *row;
        k = 0;
        json_object_foreach((json_t *)co, key, row) {
            lab[k] = key;
            if (dims < 0)
                dims = (int)json_array_size(row);
            x[k] = num(json_array_get(row, (size_t)d.dim_x));
            y[k] = num(json_array_get(row, (size_t)d.dim_y));
            k++;
        }
    }
    if (d.dim_x < 0 || d.dim_y < 0 || d.dim_x >= dims || d.dim_y >= dims || d.dim_x == d.dim_y) {
        put_err(errmsg, "figure: dimensions %d and %d: the embedding has %d (give two different "
                "ones from 1 to %d)", d.dim_x + 1, d.dim_y + 1, dims, dims);
        goto cleanup;
    }
    int found = 0;
    for (int q = 0; q < n && d.thumbnails; q++)
        for (int m = 0; m < d.n_images && lab[q]; m++)
            if (d.image_ids[m] && !strcmp(d.image_ids[m], lab[q])) {
                img[q] = d.image_paths[m];
                found++;
                break;
            }
    char xl[64], yl[64], title[96];
    double vx = num(json_array_get(var, (size_t)d.dim_x)), vy = num(json_array_get(var, (size_t)d.dim_y));
    if (isfinite(vx))
        snprintf(xl, sizeof xl, "dimension %d (%.1f%% of variance)", d.dim_x + 1, 100 * vx);
    else
        snprintf(xl, sizeof xl, "dimension %d", d.dim_x + 1);
    if (isfinite(vy))
        snprintf(yl, sizeof yl, "dimension %d (%.1f%% of variance)", d.dim_y + 1, 100 * vy);
    else
        snprintf(yl, sizeof yl, "dimension %d", d.dim_y + 1);
    double lam = num(json_object_get(e, "lambda"));
    if (isfinite(lam))
        snprintf(title, sizeof title, "Embedding of %d stimuli (λ = %g)", n, lam);
    else
        snprintf(title, sizeof title, "Embedding of %d stimuli", n);
    PlotScatter sc = {x, y, n, lab, found ? img : NULL, 0, title, xl, yl, NULL};
    PlotPage page = pg ? *pg : plot_default_page();
    if (!pg)
        page.height_pt = page.width_pt; /* a square page for a map */
    int missing = 0;
    rc = plot_scatter_render(fmt, &page, &sc, out, len, &missing, errmsg);
    if (rc == 0 && note && missing)
        *note = xasprintf("%d of %d images could not be read (missing, or not PNG); they are "
                          "labelled points", missing, found);
cleanup:
    free(x);
    free(y);
    free(lab);
    free(img);
    return rc;
}

int figure_cv(const json_t *j, PlotFormat fmt, const PlotPage *pg, unsigned char **out,
              size_t *len, char **errmsg)
{
    if (json_is_object(json_object_get(j, "lambda_cv")))
        j = json_object_get(j, "lambda_cv");
    int n = -1;
    double *lam = numbers(json_object_get(j, "lambda"), &n);
    double *tm = lam ? numbers(json_object_get(j, "training_error_mean"), &n) : NULL;
    double *ts = tm ? numbers(json_object_get(j, "training_error_sd"), &n) : NULL;
    double *vm = ts ? numbers(json_object_get(j, "validation_error_mean"), &n) : NULL;
    double *vs = vm ? numbers(json_object_get(j, "validation_error_sd"), &n) : NULL;
    unsigned char *flag = calloc((size_t)(n > 0 ? n : 1), 1);
    int rc = -1;
    if (!vs || !flag || n < 1) {
        put_err(errmsg, "figure: the cross-validation JSON needs \"lambda\" and "
                "training_error_mean/sd, validation_error_mean/sd of the same length (cv.json, "
                "or the convergence reply's lambda_cv)");
        goto cleanup;
    }
    /* curves in percent (older servers' stored metrics) become fractions */
    const char *unit = json_string_value(json_object_get(j, "error_unit"));
    if (unit && !strncmp(unit, "percent", 7))
        for (int q = 0; q < n; q++) {
            tm[q] /= 100;
            ts[q] /= 100;
            vm[q] /= 100;
            vs[q] /= 100;
        }
    const json_t *unc = json_object_get(j, "uncertified");
    int any = 0;
    for (int q = 0; q < n; q++)
        any |= flag[q] = json_integer_value(json_array_get(unc, (size_t)q)) > 0;
    PlotSeries ser[2] = {
        {lam, tm, ts, flag, n, {37, 99, 235}, "training", 0, 0},
        {lam, vm, vs, flag, n, {220, 38, 38}, "validation", 0, 0},
    };
    double best = num(json_object_get(j, "best_lambda"));
    const char *rule = json_string_value(json_object_get(j, "rule"));
    const char *edge = json_string_value(json_object_get(j, "at_grid_edge"));
    json_int_t reps = json_integer_value(json_object_get(j, "repeats"));
    char vl[96], nt[200];
    snprintf(vl, sizeof vl, "λ = %g%s", best,
             !rule ? "" : !strcmp(rule, "min") ? " (lowest error)" : " (one-SE rule)");
    snprintf(nt, sizeof nt, "mean ± sd over %lld random splits%s%s", (long long)reps,
             any ? "; hollow: not every solve certified" : "",
             edge && strcmp(edge, "no") ? "; the choice is at the edge of the grid" : "");
    PlotPanel p = plot_default_panel();
    p.title = "Cross-validation of λ";
    p.xlabel = "λ";
    p.ylabel = "error (majority triplets contradicted)";
    p.y_percent = 1;
    p.vline = best;
    p.vline_label = isfinite(best) ? vl : NULL;
    p.note = nt;
    p.series = ser;
    p.nseries = 2;
    rc = plot_render(fmt, pg, &p, 1, out, len, errmsg);
cleanup:
    free(lam);
    free(tm);
    free(ts);
    free(vm);
    free(vs);
    free(flag);
    return rc;
}

int figure_convergence(const json_t *j, PlotFormat fmt, const PlotPage *pg, unsigned char **out,
                       size_t *len, char **errmsg)
{
    const json_t *se = json_object_get(j, "series");
    int n = json_is_array(se) ? (int)json_array_size(se) : 0;
    if (n < 1) {
        put_err(errmsg, "figure: the convergence JSON has no \"series\" of batches yet");
        return -1;
    }
    double *b = malloc((size_t)n * sizeof *b), *ig = malloc((size_t)n * sizeof *ig);
    double *te = malloc((size_t)n * sizeof *te), *cv = malloc((size_t)n * sizeof *cv);
    double *cs = malloc((size_t)n * sizeof *cs);
    int rc = -1;
    if (!b || !ig || !te || !cv || !cs) {
        put_err(errmsg, "figure: out of memory");
        goto cleanup;
    }
    int has_cv = 0;
    for (int q = 0; q < n; q++) {
        const json_t *r = json_array_get(se, (size_t)q);
        b[q] = num(json_object_get(r, "batch"));
        ig[q] = num(json_object_get(r, "mean_ig"));
        te[q] = num(json_object_get(r, "training_error"));
        cv[q] = num(json_object_get(r, "cv_error"));
        cs[q] = num(json_object_get(r, "cv_error_sd"));
        has_cv |= isfinite(cv[q]);
        if (!isfinite(cs[q]))
            cs[q] = 0;
    }
    PlotSeries s1[1] = {{b, ig, NULL, NULL, n, {22, 128, 60}, "mean information gain", 1, 0}};
    PlotSeries s2[2] = {{b, te, NULL, NULL, n, {37, 99, 235}, "training error", 1, 0},
                        {b, cv, cs, NULL, n, {220, 38, 38}, "held-out error (λ CV)", 1, 0}};
    PlotPanel p[2] = {plot_default_panel(), plot_default_panel()};
    p[0].title = "Convergence";
    p[0].xlabel = "batch";
    p[0].x_integer = p[1].x_integer = 1; /* no batch 2.5 */
    p[0].ylabel = "information gain (bits)";
    p[0].series = s1;
    p[0].nseries = 1;
    p[1].xlabel = "batch";
    p[1].ylabel = "error";
    p[1].y_percent = 1;
    p[1].series = s2;
    p[1].nseries = has_cv ? 2 : 1;
    PlotPage page = pg ? *pg : plot_default_page();
    if (!pg)
        page.height_pt = 432; /* two panels */
    /* a panel with no finite points (e.g. no IG under a random selector) is left out */
    int use[2], nu = 0;
    for (int k = 0; k < 2; k++) {
        int ok = 0;
        for (int s = 0; s < p[k].nseries; s++)
            for (int q = 0; q < n; q++)
                ok |= isfinite(p[k].series[s].y[q]);
        if (ok)
            use[nu++] = k;
    }
    if (nu == 0) {
        put_err(errmsg, "figure: no batch has an information gain or an error yet");
        goto cleanup;
    }
    PlotPanel chosen[2] = {p[use[0]], nu > 1 ? p[use[1]] : p[use[0]]};
    chosen[0].title = "Convergence";
    if (nu == 1)
        page.height_pt = 288;
    rc = plot_render(fmt, &page, chosen, nu, out, len, errmsg);
cleanup:
    free(b);
    free(ig);
    free(te);
    free(cv);
    free(cs);
    return rc;
}
