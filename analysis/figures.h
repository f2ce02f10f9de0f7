/* figures.h: triad's figures from its own JSON, drawn with
 * analysis/plot.h; one code path for `triad plot` and the dashboard's
 * downloads (GET /api/v1/admin/figures/...).
 *
 *   embedding    the fit JSON of `triad fit` ({ids, coordinates: [[..]],
 *                variance_explained}), a stored fit ({coordinates: {id: [..]}, ...}),
 *                or GET /api/v1/admin/embedding's {current, final} (which picks)
 *   cv           cv.json of `triad cv`, the convergence reply's lambda_cv, or the
 *                convergence reply itself
 *   convergence  GET /api/v1/admin/convergence's reply: mean information gain
 *                and errors per batch
 */
#ifndef TRIAD_FIGURES_H
#define TRIAD_FIGURES_H

#include <jansson.h>
#include <stddef.h>

#include "plot.h"

typedef struct {
    int dim_x, dim_y;              /* 0-based dimensions on the axes (default 0, 1) */
    const char *which;             /* "final" or "current" for {current, final} (default final,
                                      else current) */
    int thumbnails;                /* draw images where known (default 1) */
    const char *const *image_ids;  /* image_ids[k] is drawn from image_paths[k] (borrowed) */
    const char *const *image_paths;
    int n_images;
} FigureOptions;

FigureOptions figure_default_options(void);

/* Each renders into *out (*len bytes, the caller frees) and returns 0, or -1
 * with *errmsg set (the JSON lacks what the figure needs, a bad dimension,
 * a drawing failure).  *note (may be NULL) receives a line for the user
 * (e.g. images that could not be drawn), the caller frees it. */
int figure_embedding(const json_t *j, const FigureOptions *o, PlotFormat fmt, const PlotPage *pg,
                     unsigned char **out, size_t *len, char **note, char **errmsg);
int figure_cv(const json_t *j, PlotFormat fmt, const PlotPage *pg, unsigned char **out,
              size_t *len, char **errmsg);
int figure_convergence(const json_t *j, PlotFormat fmt, const PlotPage *pg, unsigned char **out,
                       size_t *len, char **errmsg);

#endif
