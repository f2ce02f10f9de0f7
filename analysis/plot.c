/* plot.c: raster line plots with a built-in 5x7 font, written via png_io. */
#include "plot.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

/* 5x7 glyphs, one byte per row, bit 4 = leftmost column. */
static const struct {
    char c;
    uint8_t rows[7];
} font[] = {
    {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}}, {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},
    {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}}, {'3', {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E}},
    {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}}, {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},
    {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}}, {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},
    {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}}, {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},
    {'A', {0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11}}, {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}}, {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}}, {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}}, {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}}, {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}}, {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}}, {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}}, {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}}, {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}}, {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}}, {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04}}, {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}}, {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}},
    {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}}, {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}}, {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}}, {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}},
    {'/', {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00}}, {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}},
    {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}},
};

static const uint8_t *glyph(char c)
{
    c = (char)toupper((unsigned char)c);
    for (size_t q = 0; q < sizeof font / sizeof font[0]; q++)
        if (font[q].c == c)
            return font[q].rows;
    return NULL;
}

PlotSpec plot_default_spec(void)
{
    PlotSpec s;
    memset(&s, 0, sizeof s);
    s.width = 800;
    s.height = 500;
    s.font_scale = 2;
    s.vline = NAN;
    return s;
}

static void put(Image *img, int x, int y, const uint8_t rgb[3])
{
    if (x < 0 || y < 0 || x >= img->width || y >= img->height)
        return;
    uint8_t *p = img->pixels + ((size_t)y * img->width + x) * 3;
    p[0] = rgb[0];
    p[1] = rgb[1];
    p[2] = rgb[2];
}

void plot_text(Image *img, int x, int y, int s, const char *text, const uint8_t rgb[3])
{
    for (; *text; text++, x += 6 * s) {
        const uint8_t *g = glyph(*text);
        if (!g)
            continue;
        for (int r = 0; r < 7; r++)
            for (int c = 0; c < 5; c++)
                if (g[r] & (0x10 >> c))
                    for (int dy = 0; dy < s; dy++)
                        for (int dx = 0; dx < s; dx++)
                            put(img, x + c * s + dx, y + r * s + dy, rgb);
    }
}

/* Bresenham line, `thick` pixels square pen; every `dash` pixels on/off if > 0. */
static void line(Image *img, int x0, int y0, int x1, int y1, int thick, int dash,
                 const uint8_t rgb[3])
{
    int dx = abs(x1 - x0), dy = -abs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
    int err = dx + dy, step = 0;
    for (;;) {
        if (dash <= 0 || (step / dash) % 2 == 0)
            for (int a = 0; a < thick; a++)
                for (int b = 0; b < thick; b++)
                    put(img, x0 + a - thick / 2, y0 + b - thick / 2, rgb);
        step++;
        if (x0 == x1 && y0 == y1)
            break;
        int e2 = 2 * err;
        if (e2 >= dy) {
            err += dy;
            x0 += sx;
        }
        if (e2 <= dx) {
            err += dx;
            y0 += sy;
        }
    }
}

/* A "nice" tick step for a range split into about k parts. */
static double nice_step(double range, int k)
{
    double raw = range / k, mag = pow(10, floor(log10(raw))), f = raw / mag;
    return (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
}

Image *plot_render(const PlotSpec *spec, const PlotSeries *series, int nseries, char **errmsg)
{
    int W = spec->width, H = spec->height, s = spec->font_scale > 0 ? spec->font_scale : 1;
    if (W < 100 || H < 80 || W > 10000 || H > 10000 || nseries < 0) {
        if (errmsg)
            *errmsg = xasprintf("plot: bad size %d x %d", W, H);
        return NULL;
    }
    Image *img = image_new(W, H, 3);
    if (!img) {
        if (errmsg)
            *errmsg = xasprintf("plot: out of memory");
        return NULL;
    }
    memset(img->pixels, 255, (size_t)W * H * 3);
    double xmin = spec->xmin, xmax = spec->xmax, ymin = spec->ymin, ymax = spec->ymax;
    if (!(xmax > xmin)) {
        xmin = INFINITY;
        xmax = -INFINITY;
        for (int q = 0; q < nseries; q++)
            for (int p = 0; p < series[q].n; p++) {
                xmin = fmin(xmin, series[q].x[p]);
                xmax = fmax(xmax, series[q].x[p]);
            }
    }
    if (!(ymax > ymin)) {
        ymin = INFINITY;
        ymax = -INFINITY;
        for (int q = 0; q < nseries; q++)
            for (int p = 0; p < series[q].n; p++) {
                double e = series[q].err ? fabs(series[q].err[p]) : 0;
                ymin = fmin(ymin, series[q].y[p] - e);
                ymax = fmax(ymax, series[q].y[p] + e);
            }
        double pad = 0.05 * (ymax - ymin);
        ymin -= pad;
        ymax += pad;
    }
    if (!isfinite(xmin) || !isfinite(xmax)) { xmin = 0; xmax = 1; }
    if (!isfinite(ymin) || !isfinite(ymax)) { ymin = 0; ymax = 1; }
    if (!(xmax > xmin)) xmax = xmin + 1;
    if (!(ymax > ymin)) { ymin -= 0.5; ymax += 0.5; }
    int L = 14 * s * 6 / 2 + 20, R = 20, T = 14 * s, B = 12 * s + 24;
    int pw = W - L - R, ph = H - T - B;
    const uint8_t black[3] = {0, 0, 0}, grey[3] = {225, 225, 225}, dark[3] = {90, 90, 90};
#define PX(v) (L + (int)lround(((v) - xmin) / (xmax - xmin) * pw))
#define PY(v) (T + ph - (int)lround(((v) - ymin) / (ymax - ymin) * ph))
    char buf[64];
    double xs = nice_step(xmax - xmin, 8), ys = nice_step(ymax - ymin, 6);
    for (double v = ceil(xmin / xs) * xs; v <= xmax + 1e-9 * xs; v += xs) {
        line(img, PX(v), T, PX(v), T + ph, 1, 0, grey);
        snprintf(buf, sizeof buf, "%g", fabs(v) < 1e-12 * xs ? 0.0 : v);
        plot_text(img, PX(v) - (int)strlen(buf) * 3 * s, T + ph + 6, s, buf, black);
    }
    for (double v = ceil(ymin / ys) * ys; v <= ymax + 1e-9 * ys; v += ys) {
        line(img, L, PY(v), L + pw, PY(v), 1, 0, grey);
        snprintf(buf, sizeof buf, "%g", fabs(v) < 1e-12 * ys ? 0.0 : v);
        plot_text(img, L - 6 - (int)strlen(buf) * 6 * s, PY(v) - 3 * s, s, buf, black);
    }
    /* shaded ± err bands, then lines */
    for (int q = 0; q < nseries; q++) {
        const PlotSeries *c = &series[q];
        if (!c->err)
            continue;
        uint8_t band[3];
        for (int z = 0; z < 3; z++)
            band[z] = (uint8_t)(255 - (255 - c->rgb[z]) / 4);
        for (int p = 0; p + 1 < c->n; p++) {
            int xa = PX(c->x[p]), xb = PX(c->x[p + 1]);
            for (int x = xa; x <= xb; x++) {
                double f = xb > xa ? (double)(x - xa) / (xb - xa) : 0;
                double y = c->y[p] + f * (c->y[p + 1] - c->y[p]);
                double e = c->err[p] + f * (c->err[p + 1] - c->err[p]);
                int y0 = PY(y + e), y1 = PY(y - e);
                for (int yy = y0; yy <= y1; yy++)
                    if (yy >= T && yy <= T + ph && x >= L && x <= L + pw)
                        put(img, x, yy, band);
            }
        }
    }
    for (int q = 0; q < nseries; q++) {
        const PlotSeries *c = &series[q];
        for (int p = 0; p + 1 < c->n; p++)
            line(img, PX(c->x[p]), PY(c->y[p]), PX(c->x[p + 1]), PY(c->y[p + 1]), 2, 0, c->rgb);
        if (c->n == 1)
            line(img, PX(c->x[0]), PY(c->y[0]), PX(c->x[0]), PY(c->y[0]), 4, 0, c->rgb);
    }
    if (isfinite(spec->vline) && spec->vline >= xmin && spec->vline <= xmax) {
        line(img, PX(spec->vline), T, PX(spec->vline), T + ph, 1, 6, dark);
        snprintf(buf, sizeof buf, "%g", spec->vline);
        plot_text(img, PX(spec->vline) + 4, T + 4, s, buf, dark);
    }
    line(img, L, T, L, T + ph, 1, 0, black);
    line(img, L, T + ph, L + pw, T + ph, 1, 0, black);
    line(img, L, T, L + pw, T, 1, 0, black);
    line(img, L + pw, T, L + pw, T + ph, 1, 0, black);
    /* legend, top right */
    int ly = T + 8;
    for (int q = 0; q < nseries; q++) {
        if (!series[q].label)
            continue;
        int tw = (int)strlen(series[q].label) * 6 * s;
        int lx = L + pw - tw - 40;
        line(img, lx, ly + 3 * s, lx + 24, ly + 3 * s, 3, 0, series[q].rgb);
        plot_text(img, lx + 30, ly, s, series[q].label, black);
        ly += 10 * s;
    }
    if (spec->title)
        plot_text(img, L + (pw - (int)strlen(spec->title) * 6 * s) / 2, 3 * s, s, spec->title,
                  black);
    if (spec->xlabel)
        plot_text(img, L + (pw - (int)strlen(spec->xlabel) * 6 * s) / 2, H - 9 * s, s,
                  spec->xlabel, black);
    if (spec->ylabel)
        plot_text(img, 4, 3 * s, s, spec->ylabel, black);
#undef PX
#undef PY
    return img;
}

int plot_lines(const char *path, const PlotSpec *spec, const PlotSeries *series, int nseries,
               char **errmsg)
{
    Image *img = plot_render(spec, series, nseries, errmsg);
    if (!img)
        return -1;
    int rc = png_write(path, img, errmsg);
    image_free(img);
    return rc;
}
