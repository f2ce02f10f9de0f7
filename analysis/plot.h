/* plot.h: figures for papers, drawn with cairo: line plots with
 * ±sd bands (one or more stacked panels) and scatter plots with labels or
 * image thumbnails, as PNG at print resolution, SVG or PDF, text in a real
 * font (DejaVu Sans through fontconfig; SVG and PDF embed the glyphs).
 * Generic: nothing here knows about triplets; analysis/figures.c builds
 * triad's figures (embedding, λ cross-validation, convergence) from JSON.
 */
#ifndef TRIAD_PLOT_H
#define TRIAD_PLOT_H

#include <stddef.h>
#include <stdint.h>

typedef enum { PLOT_PNG = 0, PLOT_SVG = 1, PLOT_PDF = 2 } PlotFormat;

/* "png" / "svg" / "pdf", or a path ending in .png / .svg / .pdf; -1 otherwise. */
int plot_format_parse(const char *name_or_path);
const char *plot_format_name(PlotFormat f);
const char *plot_format_mime(PlotFormat f);

typedef struct {
    const double *x, *y;        /* n points each (borrowed); NAN y = a gap */
    const double *err;          /* n half-widths: a shaded band, or error bars when
                                   markers is set; or NULL */
    const unsigned char *flag;  /* n: nonzero draws the point hollow (e.g. not
                                   certified), or NULL */
    int n;
    uint8_t rgb[3];             /* colour */
    const char *label;          /* legend text, or NULL */
    int markers;                /* draw a marker at each point */
    int dashed;
} PlotSeries;

typedef struct {
    const char *title, *xlabel, *ylabel; /* may be NULL */
    double xmin, xmax, ymin, ymax;       /* axis ranges; min == max = from the data */
    int y_percent;                       /* y values are fractions: ticks read "12%" */
    int x_integer;                       /* x counts (batches): ticks on whole numbers only */
    double vline;                        /* x of a dashed vertical marker, NAN for none */
    const char *vline_label;             /* its text, or NULL */
    const char *note;                    /* a line of small text under the plot, or NULL */
    const PlotSeries *series;            /* borrowed */
    int nseries;
} PlotPanel;

typedef struct {
    double width_pt, height_pt; /* page size in points (default 432 x 288: 6 x 4 in) */
    int dpi;                    /* PNG pixels per inch (default 300) */
} PlotPage;

PlotPage plot_default_page(void);
PlotPanel plot_default_panel(void); /* ranges from the data, no marker line */

/* Draws npanels panels stacked top to bottom (sharing the page height) into a
 * new buffer *out (*len bytes, the caller frees) in format fmt.  Returns 0 or
 * -1 with *errmsg set (bad sizes, no data, a cairo failure). */
int plot_render(PlotFormat fmt, const PlotPage *page, const PlotPanel *panels, int npanels,
                unsigned char **out, size_t *len, char **errmsg);

typedef struct {
    const double *x, *y;             /* n points (borrowed) */
    int n;
    const char *const *labels;       /* n texts drawn by the points, or NULL */
    const char *const *images;       /* n PNG paths drawn as thumbnails (NULL entries or a
                                        file cairo cannot read: a labelled point), or NULL */
    double thumb_pt;                 /* thumbnail size (default 28 pt) */
    const char *title, *xlabel, *ylabel;
    const char *note;
} PlotScatter;

/* A scatter plot with equal scales on both axes (distances read true).
 * Returns 0 or -1 with *errmsg set; *missing (may be NULL) counts images that
 * could not be drawn. */
int plot_scatter_render(PlotFormat fmt, const PlotPage *page, const PlotScatter *sc,
                        unsigned char **out, size_t *len, int *missing, char **errmsg);

/* The tick step over span: 1, 2 or 5 x 10^k giving about `want` intervals;
 * at least 1 when whole (an axis of counts, such as batches). */
double plot_tick_step(double span, int want, int whole);

/* Writes len bytes to path.  Returns 0 or -1 with *errmsg set. */
int plot_write_file(const char *path, const unsigned char *buf, size_t len, char **errmsg);

/* plot_render of one panel to path, the format by the path's extension. */
int plot_lines(const char *path, const PlotPanel *panel, char **errmsg);

#endif
