/* plot.h: small raster line plots written as PNG (analysis/png_io.h), with a
 * built-in 5x7 bitmap font (digits, A-Z, a few signs; lower case is drawn as
 * upper case).  Generic: any number of (x, y ± err) series on linear axes.
 */
#ifndef TRIAD_PLOT_H
#define TRIAD_PLOT_H

#include <stdint.h>

#include "png_io.h"

typedef struct {
    const double *x, *y; /* n points each (borrowed) */
    const double *err;   /* n half-widths of a shaded band, or NULL */
    int n;
    uint8_t rgb[3];      /* line colour */
    const char *label;   /* legend text, or NULL */
} PlotSeries;

typedef struct {
    int width, height;   /* pixels (default 800 x 500) */
    int font_scale;      /* font pixel size (default 2) */
    const char *title, *xlabel, *ylabel; /* may be NULL */
    double xmin, xmax, ymin, ymax; /* axis ranges; min == max = from the data */
    double vline;        /* x of a dashed vertical marker, NAN for none */
} PlotSpec;

PlotSpec plot_default_spec(void);

/* Draws the series into a new RGB image (the caller frees it with
 * image_free).  NULL with *errmsg set on bad sizes or no memory. */
Image *plot_render(const PlotSpec *spec, const PlotSeries *series, int nseries, char **errmsg);

/* plot_render, then png_write to path.  Returns 0 or -1 with *errmsg set. */
int plot_lines(const char *path, const PlotSpec *spec, const PlotSeries *series, int nseries,
               char **errmsg);

/* Draws text at (x, y) (top-left) in the font, scale s, colour rgb, into an
 * RGB image; characters without a glyph are skipped as spaces. */
void plot_text(Image *img, int x, int y, int s, const char *text, const uint8_t rgb[3]);

#endif
