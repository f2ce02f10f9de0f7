/* plot.c: cairo line plots with bands and scatter plots (PNG, SVG, PDF). */
#include "plot.h"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "xstr.h"

#define FONT "DejaVu Sans"
#define PLOT_PI 3.14159265358979323846

int plot_format_parse(const char *s)
{
    static const char *const names[] = {"png", "svg", "pdf"};
    const char *dot = strrchr(s, '.');
    const char *ext = dot ? dot + 1 : s;
    for (int q = 0; q < 3; q++)
        if (!strcasecmp(ext, names[q]))
            return q;
    return -1;
}

const char *plot_format_name(PlotFormat f)
{
    return f == PLOT_SVG ? "svg" : f == PLOT_PDF ? "pdf" : "png";
}

const char *plot_format_mime(PlotFormat f)
{
    return f == PLOT_SVG ? "image/svg+xml" : f == PLOT_PDF ? "application/pdf" : "image/png";
}

PlotPage plot_default_page(void)
{
    PlotPage p = {432, 288, 300};
    return p;
}

PlotPanel plot_default_panel(void)
{
    PlotPanel p;
    memset(&p, 0, sizeof p);
    p.vline = NAN;
    return p;
}

/* The output: a growing byte buffer fed by cairo's stream callbacks. */
typedef struct {
    unsigned char *data;
    size_t len, cap;
    int oom;
} Buf;

static cairo_status_t buf_write(void *closure, const unsigned char *data, unsigned int length)
{
    Buf *b = closure;
    if (b->len + length > b->cap) {
        size_t cap = b->cap ? b->cap : 65536;
        while (cap < b->len + length)
            cap *= 2;
        unsigned char *nd = realloc(b->data, cap);
        if (!nd) {
            b->oom = 1;
            return CAIRO_STATUS_WRITE_ERROR;
        }
        b->data = nd;
        b->cap = cap;
    }
    memcpy(b->data + b->len, data, length);
    b->len += length;
    return CAIRO_STATUS_SUCCESS;
}

/* A surface for the page: vector formats write into b as they draw; PNG is
 * an image surface (written by finish), scaled so that drawing is in points. */
static cairo_surface_t *page_surface(PlotFormat fmt, const PlotPage *pg, Buf *b)
{
    switch (fmt) {
    case PLOT_SVG: return cairo_svg_surface_create_for_stream(buf_write, b, pg->width_pt, pg->height_pt);
    case PLOT_PDF: return cairo_pdf_surface_create_for_stream(buf_write, b, pg->width_pt, pg->height_pt);
    default: break;
    }
    int w = (int)ceil(pg->width_pt / 72.0 * pg->dpi), h = (int)ceil(pg->height_pt / 72.0 * pg->dpi);
    return cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
}

static int check_page(const PlotPage *pg, char **errmsg)
{
    if (!(pg->width_pt >= 72 && pg->width_pt <= 7200 && pg->height_pt >= 72 &&
          pg->height_pt <= 7200 && pg->dpi >= 36 && pg->dpi <= 1200)) {
        put_err(errmsg, "plot: page %g x %g pt at %d dpi is out of range (72..7200 pt, "
                "36..1200 dpi)", pg->width_pt, pg->height_pt, pg->dpi);
        return -1;
    }
    return 0;
}

static cairo_t *begin(PlotFormat fmt, const PlotPage *pg, Buf *b, cairo_surface_t **sf,
                      char **errmsg)
{
    *sf = page_surface(fmt, pg, b);
    if (cairo_surface_status(*sf) != CAIRO_STATUS_SUCCESS) {
        put_err(errmsg, "plot: cannot create the %s surface: %s", plot_format_name(fmt),
                cairo_status_to_string(cairo_surface_status(*sf)));
        cairo_surface_destroy(*sf);
        *sf = NULL;
        return NULL;
    }
    cairo_t *cr = cairo_create(*sf);
    if (fmt == PLOT_PNG)
        cairo_scale(cr, pg->dpi / 72.0, pg->dpi / 72.0);
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    return cr;
}

/* Ends the drawing and hands the bytes over.  0 or -1 with *errmsg. */
static int finish(PlotFormat fmt, cairo_t *cr, cairo_surface_t *sf, Buf *b, unsigned char **out,
                  size_t *len, char **errmsg)
{
    cairo_status_t st = cairo_status(cr);
    cairo_destroy(cr);
    if (st == CAIRO_STATUS_SUCCESS && fmt == PLOT_PNG)
        st = cairo_surface_write_to_png_stream(sf, buf_write, b);
    cairo_surface_finish(sf);
    if (st == CAIRO_STATUS_SUCCESS)
        st = cairo_surface_status(sf);
    cairo_surface_destroy(sf);
    if (st != CAIRO_STATUS_SUCCESS || b->oom) {
        put_err(errmsg, "plot: %s", b->oom ? "out of memory" : cairo_status_to_string(st));
        free(b->data);
        return -1;
    }
    *out = b->data;
    *len = b->len;
    return 0;
}

static void text_at(cairo_t *cr, double x, double y, double size, double ax, double ay,
                    const char *s)
{
    cairo_text_extents_t te;
    cairo_set_font_size(cr, size);
    cairo_text_extents(cr, s, &te);
    cairo_move_to(cr, x - ax * te.width - te.x_bearing, y - ay * te.height - te.y_bearing);
    cairo_show_text(cr, s);
}

static double text_width(cairo_t *cr, double size, const char *s)
{
    cairo_text_extents_t te;
    cairo_set_font_size(cr, size);
    cairo_text_extents(cr, s, &te);
    return te.x_advance;
}

double plot_tick_step(double span, int want, int whole)
{
    double raw = span / want, p = pow(10, floor(log10(raw))), f = raw / p;
    double step = (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
    return whole && step < 1 ? 1 : step;
}

static void fmt_tick(char *buf, size_t cap, double v, double step, int percent)
{
    if (fabs(v) < step * 1e-9)
        v = 0;
    if (percent) {
        double pv = 100 * v, ps = 100 * step;
        int dec = ps >= 1 ? 0 : (int)ceil(-log10(ps) - 1e-9);
        snprintf(buf, cap, "%.*f%%", dec, pv);
    } else {
        int dec = step >= 1 ? 0 : (int)ceil(-log10(step) - 1e-9);
        snprintf(buf, cap, "%.*f", dec > 6 ? 6 : dec, v);
    }
}

typedef struct {
    double x0, y0, w, h;       /* plot area in points */
    double xmin, xmax, ymin, ymax;
} Frame;

static double fx(const Frame *f, double x) { return f->x0 + (x - f->xmin) / (f->xmax - f->xmin) * f->w; }
static double fy(const Frame *f, double y) { return f->y0 + f->h - (y - f->ymin) / (f->ymax - f->ymin) * f->h; }

/* Axes box, ticks with labels, axis titles. */
static void draw_axes(cairo_t *cr, const Frame *f, const char *xl, const char *yl, int ypct,
                      int xint, int grid)
{
    char lab[32];
    cairo_set_line_width(cr, 0.6);
    double xs = plot_tick_step(f->xmax - f->xmin, 6, xint), ys = plot_tick_step(f->ymax - f->ymin, 5, 0);
    for (int axis = 0; axis < 2; axis++) {
        double st = axis ? ys : xs, lo = axis ? f->ymin : f->xmin, hi = axis ? f->ymax : f->xmax;
        for (double v = ceil(lo / st - 1e-9) * st; v <= hi + st * 1e-9; v += st) {
            if (axis == 0) {
                double x = fx(f, v);
                if (grid) {
                    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
                    cairo_move_to(cr, x, f->y0);
                    cairo_line_to(cr, x, f->y0 + f->h);
                    cairo_stroke(cr);
                }
                cairo_set_source_rgb(cr, 0, 0, 0);
                cairo_move_to(cr, x, f->y0 + f->h);
                cairo_line_to(cr, x, f->y0 + f->h + 3);
                cairo_stroke(cr);
                fmt_tick(lab, sizeof lab, v, st, 0);
                text_at(cr, x, f->y0 + f->h + 5, 8, 0.5, 0, lab);
            } else {
                double y = fy(f, v);
                if (grid) {
                    cairo_set_source_rgb(cr, 0.9, 0.9, 0.9);
                    cairo_move_to(cr, f->x0, y);
                    cairo_line_to(cr, f->x0 + f->w, y);
                    cairo_stroke(cr);
                }
                cairo_set_source_rgb(cr, 0, 0, 0);
                cairo_move_to(cr, f->x0 - 3, y);
                cairo_line_to(cr, f->x0, y);
                cairo_stroke(cr);
                fmt_tick(lab, sizeof lab, v, st, ypct);
                text_at(cr, f->x0 - 5, y, 8, 1, 0.5, lab);
            }
        }
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_line_width(cr, 0.8);
    cairo_rectangle(cr, f->x0, f->y0, f->w, f->h);
    cairo_stroke(cr);
    if (xl)
        text_at(cr, f->x0 + f->w / 2, f->y0 + f->h + 18, 9.5, 0.5, 0, xl);
    if (yl) {
        cairo_save(cr);
        cairo_translate(cr, f->x0 - 40, f->y0 + f->h / 2);
        cairo_rotate(cr, -PLOT_PI / 2);
        text_at(cr, 0, 0, 9.5, 0.5, 0.5, yl);
        cairo_restore(cr);
    }
}

static void set_rgb(cairo_t *cr, const uint8_t c[3], double a)
{
    cairo_set_source_rgba(cr, c[0] / 255.0, c[1] / 255.0, c[2] / 255.0, a);
}

/* One panel into the box (bx, by, bw, bh). */
static int draw_panel(cairo_t *cr, const PlotPanel *p, double bx, double by, double bw, double bh,
                      char **errmsg)
{
    double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    for (int s = 0; s < p->nseries; s++) {
        const PlotSeries *se = &p->series[s];
        for (int q = 0; q < se->n; q++) {
            if (!isfinite(se->x[q]) || !isfinite(se->y[q]))
                continue;
            double e = se->err && isfinite(se->err[q]) ? se->err[q] : 0;
            xmin = fmin(xmin, se->x[q]);
            xmax = fmax(xmax, se->x[q]);
            ymin = fmin(ymin, se->y[q] - e);
            ymax = fmax(ymax, se->y[q] + e);
        }
    }
    if (!(xmin <= xmax)) {
        put_err(errmsg, "plot: no finite points to draw");
        return -1;
    }
    if (p->xmin < p->xmax) {
        xmin = p->xmin;
        xmax = p->xmax;
    } else {
        int markers = 0;
        for (int s = 0; s < p->nseries; s++)
            markers |= p->series[s].markers;
        double pad = markers ? 0.04 * (xmax - xmin) : 0; /* whole markers at the edges */
        xmin -= pad;
        xmax += pad;
    }
    if (p->ymin < p->ymax) {
        ymin = p->ymin;
        ymax = p->ymax;
    } else {
        double pad = 0.05 * (ymax - ymin);
        ymin -= pad;
        ymax += pad;
    }
    if (xmax - xmin < 1e-12) {
        xmin -= 0.5;
        xmax += 0.5;
    }
    if (ymax - ymin < 1e-12) {
        ymin -= 0.5;
        ymax += 0.5;
    }
    double top = p->title ? 20 : 8, bottom = p->note ? 44 : 34;
    Frame f = {bx + 54, by + top, bw - 54 - 16, bh - top - bottom, xmin, xmax, ymin, ymax};
    if (f.w < 40 || f.h < 30) {
        put_err(errmsg, "plot: the page is too small for the plot");
        return -1;
    }
    draw_axes(cr, &f, p->xlabel, p->ylabel, p->y_percent, p->x_integer, 1);
    if (p->title) {
        cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
        text_at(cr, f.x0 + f.w / 2, by + 4, 10.5, 0.5, 0, p->title);
        cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    }
    if (p->note) {
        cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
        text_at(cr, f.x0, by + bh - 4, 7.5, 0, 1, p->note);
    }
    cairo_save(cr);
    cairo_rectangle(cr, f.x0, f.y0, f.w, f.h);
    cairo_clip(cr);
    if (isfinite(p->vline)) {
        double x = fx(&f, p->vline);
        cairo_set_source_rgb(cr, 0.35, 0.35, 0.35);
        cairo_set_line_width(cr, 0.8);
        double dash[2] = {3, 2};
        cairo_set_dash(cr, dash, 2, 0);
        cairo_move_to(cr, x, f.y0);
        cairo_line_to(cr, x, f.y0 + f.h);
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0);
        if (p->vline_label) { /* at the bottom, on the side with room */
            cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
            int left = text_width(cr, 7.5, p->vline_label) + 6 > f.x0 + f.w - x;
            text_at(cr, left ? x - 3 : x + 3, f.y0 + f.h - 3, 7.5, left ? 1 : 0, 1,
                    p->vline_label);
        }
    }
    for (int s = 0; s < p->nseries; s++) {
        const PlotSeries *se = &p->series[s];
        if (se->err && se->markers) { /* error bars */
            set_rgb(cr, se->rgb, 0.8);
            cairo_set_line_width(cr, 0.9);
            for (int q = 0; q < se->n; q++)
                if (isfinite(se->y[q]) && isfinite(se->err[q]) && se->err[q] > 0) {
                    double X = fx(&f, se->x[q]);
                    cairo_move_to(cr, X, fy(&f, se->y[q] - se->err[q]));
                    cairo_line_to(cr, X, fy(&f, se->y[q] + se->err[q]));
                    cairo_move_to(cr, X - 2.5, fy(&f, se->y[q] - se->err[q]));
                    cairo_line_to(cr, X + 2.5, fy(&f, se->y[q] - se->err[q]));
                    cairo_move_to(cr, X - 2.5, fy(&f, se->y[q] + se->err[q]));
                    cairo_line_to(cr, X + 2.5, fy(&f, se->y[q] + se->err[q]));
                    cairo_stroke(cr);
                }
        } else if (se->err) { /* the band: y + err forward, y - err back */
            int open = 0;
            for (int q = 0; q <= se->n; q++) {
                int ok = q < se->n && isfinite(se->y[q]) && isfinite(se->err[q]);
                if (!ok && open) {
                    for (int r = q - 1; r >= 0 && isfinite(se->y[r]) && isfinite(se->err[r]); r--)
                        cairo_line_to(cr, fx(&f, se->x[r]), fy(&f, se->y[r] - se->err[r]));
                    cairo_close_path(cr);
                    set_rgb(cr, se->rgb, 0.18);
                    cairo_fill(cr);
                    open = 0;
                } else if (ok) {
                    double X = fx(&f, se->x[q]), Y = fy(&f, se->y[q] + se->err[q]);
                    if (!open)
                        cairo_move_to(cr, X, Y);
                    else
                        cairo_line_to(cr, X, Y);
                    open = 1;
                }
            }
        }
        set_rgb(cr, se->rgb, 1);
        cairo_set_line_width(cr, 1.3);
        if (se->dashed) {
            double dash[2] = {4, 2};
            cairo_set_dash(cr, dash, 2, 0);
        }
        int pen = 0;
        for (int q = 0; q < se->n; q++) {
            if (!isfinite(se->y[q]) || !isfinite(se->x[q])) {
                pen = 0;
                continue;
            }
            if (pen)
                cairo_line_to(cr, fx(&f, se->x[q]), fy(&f, se->y[q]));
            else
                cairo_move_to(cr, fx(&f, se->x[q]), fy(&f, se->y[q]));
            pen = 1;
        }
        cairo_stroke(cr);
        cairo_set_dash(cr, NULL, 0, 0);
        for (int q = 0; q < se->n; q++) {
            int hollow = se->flag && se->flag[q];
            if ((!se->markers && !hollow) || !isfinite(se->y[q]))
                continue;
            cairo_new_sub_path(cr);
            cairo_arc(cr, fx(&f, se->x[q]), fy(&f, se->y[q]), hollow ? 2.6 : 1.9, 0, 2 * PLOT_PI);
            if (hollow) {
                cairo_set_source_rgb(cr, 1, 1, 1);
                cairo_fill_preserve(cr);
                set_rgb(cr, se->rgb, 1);
                cairo_set_line_width(cr, 0.9);
                cairo_stroke(cr);
            } else {
                cairo_fill(cr);
            }
        }
    }
    cairo_restore(cr);
    /* legend, top right inside the frame */
    double lw = 0;
    int nl = 0;
    for (int s = 0; s < p->nseries; s++)
        if (p->series[s].label) {
            lw = fmax(lw, text_width(cr, 8, p->series[s].label));
            nl++;
        }
    if (nl) {
        double lx = f.x0 + f.w - lw - 30, ly = f.y0 + 6;
        cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
        cairo_rectangle(cr, lx - 4, ly - 2, lw + 30, 12.0 * nl + 4);
        cairo_fill(cr);
        for (int s = 0, k = 0; s < p->nseries; s++) {
            const PlotSeries *se = &p->series[s];
            if (!se->label)
                continue;
            double y = ly + 12.0 * k++ + 6;
            set_rgb(cr, se->rgb, 1);
            cairo_set_line_width(cr, 1.3);
            if (se->dashed) {
                double dash[2] = {4, 2};
                cairo_set_dash(cr, dash, 2, 0);
            }
            cairo_move_to(cr, lx, y);
            cairo_line_to(cr, lx + 18, y);
            cairo_stroke(cr);
            cairo_set_dash(cr, NULL, 0, 0);
            cairo_set_source_rgb(cr, 0, 0, 0);
            text_at(cr, lx + 22, y, 8, 0, 0.5, se->label);
        }
    }
    return 0;
}

int plot_render(PlotFormat fmt, const PlotPage *page, const PlotPanel *panels, int npanels,
                unsigned char **out, size_t *len, char **errmsg)
{
    *out = NULL;
    *len = 0;
    PlotPage pg = page ? *page : plot_default_page();
    if (check_page(&pg, errmsg) != 0)
        return -1;
    if (npanels < 1) {
        put_err(errmsg, "plot: nothing to draw");
        return -1;
    }
    Buf b = {0};
    cairo_surface_t *sf;
    cairo_t *cr = begin(fmt, &pg, &b, &sf, errmsg);
    if (!cr)
        return -1;
    double ph = pg.height_pt / npanels;
    for (int q = 0; q < npanels; q++)
        if (draw_panel(cr, &panels[q], 0, q * ph, pg.width_pt, ph, errmsg) != 0) {
            cairo_destroy(cr);
            cairo_surface_finish(sf);
            cairo_surface_destroy(sf);
            free(b.data);
            return -1;
        }
    return finish(fmt, cr, sf, &b, out, len, errmsg);
}

int plot_scatter_render(PlotFormat fmt, const PlotPage *page, const PlotScatter *sc,
                        unsigned char **out, size_t *len, int *missing, char **errmsg)
{
    *out = NULL;
    *len = 0;
    if (missing)
        *missing = 0;
    PlotPage pg = page ? *page : plot_default_page();
    if (check_page(&pg, errmsg) != 0)
        return -1;
    double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
    for (int q = 0; q < sc->n; q++)
        if (isfinite(sc->x[q]) && isfinite(sc->y[q])) {
            xmin = fmin(xmin, sc->x[q]);
            xmax = fmax(xmax, sc->x[q]);
            ymin = fmin(ymin, sc->y[q]);
            ymax = fmax(ymax, sc->y[q]);
        }
    if (!(xmin <= xmax)) {
        put_err(errmsg, "plot: no finite points to draw");
        return -1;
    }
    double thumb = sc->thumb_pt > 0 ? sc->thumb_pt : 28;
    double top = sc->title ? 22 : 10, bottom = sc->note ? 44 : 34;
    Frame f = {54, top, pg.width_pt - 54 - 12, pg.height_pt - top - bottom, 0, 0, 0, 0};
    if (f.w < 60 || f.h < 60) {
        put_err(errmsg, "plot: the page is too small for the plot");
        return -1;
    }
    /* equal scales: the larger span decides, the other is centred; room for a
     * thumbnail or label at the edges */
    double margin = sc->images ? thumb / 2 + 2 : sc->labels ? 14 : 6;
    double sx = (xmax - xmin) / (f.w - 2 * margin), sy = (ymax - ymin) / (f.h - 2 * margin);
    double sc_ = fmax(fmax(sx, sy), 1e-12);
    double cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
    f.xmin = cx - sc_ * f.w / 2;
    f.xmax = cx + sc_ * f.w / 2;
    f.ymin = cy - sc_ * f.h / 2;
    f.ymax = cy + sc_ * f.h / 2;
    Buf b = {0};
    cairo_surface_t *sf;
    cairo_t *cr = begin(fmt, &pg, &b, &sf, errmsg);
    if (!cr)
        return -1;
    draw_axes(cr, &f, sc->xlabel, sc->ylabel, 0, 0, 0);
    if (sc->title) {
        cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
        text_at(cr, f.x0 + f.w / 2, 5, 10.5, 0.5, 0, sc->title);
        cairo_select_font_face(cr, FONT, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
    }
    if (sc->note) {
        cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
        text_at(cr, f.x0, pg.height_pt - 4, 7.5, 0, 1, sc->note);
    }
    cairo_save(cr);
    cairo_rectangle(cr, f.x0, f.y0, f.w, f.h);
    cairo_clip(cr);
    /* images first, then the points and labels of the rest on top */
    unsigned char *drawn = calloc((size_t)(sc->n ? sc->n : 1), 1);
    for (int q = 0; q < sc->n && drawn && sc->images; q++) {
        if (!isfinite(sc->x[q]) || !isfinite(sc->y[q]) || !sc->images[q])
            continue;
        double X = fx(&f, sc->x[q]), Y = fy(&f, sc->y[q]);
        cairo_surface_t *im = cairo_image_surface_create_from_png(sc->images[q]);
        if (cairo_surface_status(im) == CAIRO_STATUS_SUCCESS) {
            int iw = cairo_image_surface_get_width(im), ih = cairo_image_surface_get_height(im);
            double s = thumb / (iw > ih ? iw : ih);
            cairo_save(cr);
            cairo_translate(cr, X - iw * s / 2, Y - ih * s / 2);
            cairo_scale(cr, s, s);
            cairo_set_source_surface(cr, im, 0, 0);
            cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_GOOD);
            cairo_paint(cr);
            cairo_restore(cr);
            drawn[q] = 1;
        } else if (missing) {
            (*missing)++;
        }
        cairo_surface_destroy(im);
    }
    for (int q = 0; q < sc->n; q++) {
        if (!isfinite(sc->x[q]) || !isfinite(sc->y[q]) || (drawn && drawn[q]))
            continue;
        double X = fx(&f, sc->x[q]), Y = fy(&f, sc->y[q]);
        cairo_set_source_rgb(cr, 0.15, 0.35, 0.75);
        cairo_new_sub_path(cr);
        cairo_arc(cr, X, Y, 2.2, 0, 2 * PLOT_PI);
        cairo_fill(cr);
        if (sc->labels && sc->labels[q]) {
            cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
            text_at(cr, X + 3.5, Y - 1, 6.5, 0, 1, sc->labels[q]);
        }
    }
    free(drawn);
    cairo_restore(cr);
    return finish(fmt, cr, sf, &b, out, len, errmsg);
}

int plot_write_file(const char *path, const unsigned char *buf, size_t len, char **errmsg)
{
    FILE *f = fopen(path, "wb");
    if (!f) {
        put_err(errmsg, "%s: cannot write", path);
        return -1;
    }
    size_t w = fwrite(buf, 1, len, f);
    if (fclose(f) != 0 || w != len) {
        put_err(errmsg, "%s: write failed", path);
        return -1;
    }
    return 0;
}

int plot_lines(const char *path, const PlotPanel *panel, char **errmsg)
{
    int fmt = plot_format_parse(path);
    if (fmt < 0) {
        put_err(errmsg, "%s: the figure's name must end in .png, .svg or .pdf", path);
        return -1;
    }
    unsigned char *buf = NULL;
    size_t len = 0;
    PlotPage pg = plot_default_page();
    if (plot_render((PlotFormat)fmt, &pg, panel, 1, &buf, &len, errmsg) != 0)
        return -1;
    int rc = plot_write_file(path, buf, len, errmsg);
    free(buf);
    return rc;
}
