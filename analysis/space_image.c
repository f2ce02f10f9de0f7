/* space_image.c: the perceptual space applied to images (paper §6.1: "directly
 * applying Equation 10 to precomputed shaded images"), the editor's batches
 * and the Fig. 4 strips.  See space.h. */
#include <cblas.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "space.h"
#include "xstr.h"

struct SpaceImages {
    int n, width, height, channels;
    size_t stride; /* floats per image: width * height * channels */
    float *Z;      /* n * stride, the Z of Eq. 10, 0-255 */
};

void space_images_free(SpaceImages *set)
{
    if (!set)
        return;
    free(set->Z);
    free(set);
}

int space_images_n(const SpaceImages *set) { return set->n; }
int space_images_width(const SpaceImages *set) { return set->width; }
int space_images_height(const SpaceImages *set) { return set->height; }
int space_images_channels(const SpaceImages *set) { return set->channels; }

static SpaceImages *set_new(int n, int width, int height, int channels)
{
    SpaceImages *set = calloc(1, sizeof *set);
    if (!set)
        return NULL;
    set->n = n;
    set->width = width;
    set->height = height;
    set->channels = channels;
    set->stride = (size_t)width * height * channels;
    set->Z = malloc((size_t)n * set->stride * sizeof(float));
    if (!set->Z) {
        free(set);
        return NULL;
    }
    return set;
}

/* One axis of a separable resampling: for each output index, the source
 * indices [first, first + count) and their weights (summing to 1).  Area
 * average when shrinking, linear interpolation (pixel centres aligned) when
 * enlarging. */
typedef struct {
    int *first, *count;
    float *w; /* out * maxc */
    int maxc;
} Taps;

static void taps_free(Taps *t)
{
    free(t->first);
    free(t->count);
    free(t->w);
}

static int taps_make(Taps *t, int src, int dst)
{
    double scale = (double)src / dst;
    t->maxc = scale > 1 ? (int)ceil(scale) + 2 : 2;
    t->first = calloc((size_t)dst, sizeof(int));
    t->count = calloc((size_t)dst, sizeof(int));
    t->w = calloc((size_t)dst * t->maxc, sizeof(float));
    if (!t->first || !t->count || !t->w)
        return -1;
    for (int o = 0; o < dst; o++) {
        float *w = t->w + (size_t)o * t->maxc;
        if (scale > 1) { /* the box [o·s, (o+1)·s) of the source */
            double a = o * scale, b = (o + 1) * scale;
            int i0 = (int)floor(a), i1 = (int)ceil(b);
            if (i1 > src)
                i1 = src;
            t->first[o] = i0;
            double sum = 0;
            for (int i = i0; i < i1 && i - i0 < t->maxc; i++) {
                double lo = i > a ? i : a, hi = i + 1 < b ? i + 1 : b;
                w[i - i0] = (float)(hi - lo);
                sum += hi - lo;
                t->count[o] = i - i0 + 1;
            }
            for (int k = 0; k < t->count[o]; k++)
                w[k] = (float)(w[k] / sum);
        } else { /* linear between the two nearest source centres */
            double c = (o + 0.5) * scale - 0.5;
            if (c < 0)
                c = 0;
            if (c > src - 1)
                c = src - 1;
            int i0 = (int)floor(c);
            double f = c - i0;
            t->first[o] = i0;
            t->count[o] = i0 + 1 < src ? 2 : 1;
            w[0] = (float)(t->count[o] == 2 ? 1 - f : 1);
            if (t->count[o] == 2)
                w[1] = (float)f;
        }
    }
    return 0;
}

/* Resamples src (sw x sh x ch floats) into dst (dw x dh x ch). */
static int resample(const float *src, int sw, int sh, int ch, float *dst, int dw, int dh)
{
    if (sw == dw && sh == dh) {
        memcpy(dst, src, (size_t)sw * sh * ch * sizeof(float));
        return 0;
    }
    Taps tx = {0}, ty = {0};
    float *tmp = malloc((size_t)dw * sh * ch * sizeof(float));
    int rc = -1;
    if (!tmp || taps_make(&tx, sw, dw) < 0 || taps_make(&ty, sh, dh) < 0)
        goto cleanup;
    for (int y = 0; y < sh; y++) /* horizontal pass */
        for (int o = 0; o < dw; o++) {
            const float *w = tx.w + (size_t)o * tx.maxc;
            for (int c = 0; c < ch; c++) {
                float s = 0;
                for (int k = 0; k < tx.count[o]; k++)
                    s += w[k] * src[((size_t)y * sw + tx.first[o] + k) * ch + c];
                tmp[((size_t)y * dw + o) * ch + c] = s;
            }
        }
    for (int o = 0; o < dh; o++) { /* vertical pass */
        const float *w = ty.w + (size_t)o * ty.maxc;
        float *row = dst + (size_t)o * dw * ch;
        memset(row, 0, (size_t)dw * ch * sizeof(float));
        for (int k = 0; k < ty.count[o]; k++) {
            const float *in = tmp + (size_t)(ty.first[o] + k) * dw * ch;
            for (size_t q = 0; q < (size_t)dw * ch; q++)
                row[q] += w[k] * in[q];
        }
    }
    rc = 0;
cleanup:
    free(tmp);
    taps_free(&tx);
    taps_free(&ty);
    return rc;
}

SpaceImages *space_images_from(const Image *const *imgs, int n, char **errmsg)
{
    if (n < 1) {
        put_err(errmsg, "space images: none given");
        return NULL;
    }
    int channels = 1;
    for (int i = 0; i < n; i++)
        if (imgs[i]->channels >= 3)
            channels = 3;
    int w = imgs[0]->width, h = imgs[0]->height;
    SpaceImages *set = set_new(n, w, h, channels);
    float *tmp = NULL;
    size_t cap = 0;
    if (!set)
        goto nomem;
    for (int i = 0; i < n; i++) {
        const Image *im = imgs[i];
        size_t px = (size_t)im->width * im->height, need = px * channels;
        if (need > cap) {
            free(tmp);
            tmp = malloc(need * sizeof(float));
            cap = need;
            if (!tmp)
                goto nomem;
        }
        /* to `channels` floats: gray is replicated, alpha dropped */
        for (size_t p = 0; p < px; p++) {
            const uint8_t *s = im->pixels + p * im->channels;
            for (int c = 0; c < channels; c++)
                tmp[p * channels + c] = s[im->channels >= 3 ? c : 0];
        }
        if (resample(tmp, im->width, im->height, channels, set->Z + (size_t)i * set->stride, w,
                     h) < 0)
            goto nomem;
    }
    free(tmp);
    return set;
nomem:
    free(tmp);
    space_images_free(set);
    put_err(errmsg, "space images: out of memory");
    return NULL;
}

SpaceImages *space_images_load(const char *const *paths, int n, char **errmsg)
{
    if (n < 1) {
        put_err(errmsg, "space images: none given");
        return NULL;
    }
    Image **imgs = calloc((size_t)n, sizeof *imgs);
    SpaceImages *set = NULL;
    if (!imgs) {
        put_err(errmsg, "space images: out of memory");
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        char *e = NULL;
        imgs[i] = png_read_native(paths[i], &e);
        if (!imgs[i]) {
            put_err(errmsg, "%s", e ? e : "cannot read a PNG");
            free(e);
            goto cleanup;
        }
    }
    set = space_images_from((const Image *const *)imgs, n, errmsg);
cleanup:
    for (int i = 0; i < n; i++)
        image_free(imgs[i]);
    free(imgs);
    return set;
}

SpaceImages *space_images_resized(const SpaceImages *set, int longest, char **errmsg)
{
    if (longest < 1 || longest > 8192) {
        put_err(errmsg, "space images: size %d out of range 1-8192", longest);
        return NULL;
    }
    int w, h;
    if (set->width >= set->height) {
        w = longest;
        h = (int)lround((double)set->height * longest / set->width);
    } else {
        h = longest;
        w = (int)lround((double)set->width * longest / set->height);
    }
    w = w < 1 ? 1 : w;
    h = h < 1 ? 1 : h;
    SpaceImages *out = set_new(set->n, w, h, set->channels);
    if (!out)
        goto nomem;
    for (int i = 0; i < set->n; i++)
        if (resample(set->Z + (size_t)i * set->stride, set->width, set->height, set->channels,
                     out->Z + (size_t)i * out->stride, w, h) < 0)
            goto nomem;
    return out;
nomem:
    space_images_free(out);
    put_err(errmsg, "space images: out of memory");
    return NULL;
}

static void to_bytes(const float *f, size_t count, uint8_t *out)
{
    for (size_t q = 0; q < count; q++) {
        float v = f[q] + 0.5f;
        out[q] = v <= 0 ? 0 : v >= 255 ? 255 : (uint8_t)v;
    }
}

Image *space_images_apply(const SpaceImages *set, const double *w)
{
    Image *img = image_new(set->width, set->height, set->channels);
    float *acc = malloc(set->stride * sizeof(float)), *wf = malloc((size_t)set->n * sizeof(float));
    if (!img || !acc || !wf) {
        image_free(img);
        img = NULL;
        goto cleanup;
    }
    for (int i = 0; i < set->n; i++)
        wf[i] = (float)w[i];
    /* z*ᵀ = wᵀ Z (Eq. 10): one matrix-vector product over all pixels */
    cblas_sgemv(CblasRowMajor, CblasTrans, set->n, (int)set->stride, 1.0f, set->Z,
                (int)set->stride, wf, 1, 0.0f, acc, 1);
    to_bytes(acc, set->stride, img->pixels);
cleanup:
    free(acc);
    free(wf);
    return img;
}

Image *space_image_at(const Space *sp, const SpaceImages *set, const double *x, char **errmsg)
{
    Image *out = NULL;
    if (space_image_batch(sp, set, 1, x, &out, errmsg) < 0)
        return NULL;
    return out;
}

int space_image_batch(const Space *sp, const SpaceImages *set, int count, const double *xs,
                      Image **out, char **errmsg)
{
    int n = space_n(sp), d = space_dims(sp), rc = -1;
    if (set->n != n) {
        put_err(errmsg, "space: %d images for %d points", set->n, n);
        return -1;
    }
    if (count < 1)
        return 0;
    double *w = malloc((size_t)n * sizeof(double));
    float *W = malloc((size_t)count * n * sizeof(float));
    float *acc = malloc((size_t)count * set->stride * sizeof(float));
    for (int k = 0; k < count; k++)
        out[k] = NULL;
    if (!w || !W || !acc)
        goto nomem;
    for (int k = 0; k < count; k++) {
        if (space_weights(sp, xs + (size_t)k * d, w) < 0) {
            put_err(errmsg, "space: point %d has a coordinate that is not a finite number", k + 1);
            goto cleanup;
        }
        for (int i = 0; i < n; i++)
            W[(size_t)k * n + i] = (float)w[i];
    }
    /* all the points at once: (count x n) · (n x pixels) */
    if (count == 1)
        cblas_sgemv(CblasRowMajor, CblasTrans, n, (int)set->stride, 1.0f, set->Z,
                    (int)set->stride, W, 1, 0.0f, acc, 1);
    else
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, count, (int)set->stride, n, 1.0f,
                    W, n, set->Z, (int)set->stride, 0.0f, acc, (int)set->stride);
    for (int k = 0; k < count; k++) {
        out[k] = image_new(set->width, set->height, set->channels);
        if (!out[k])
            goto nomem;
        to_bytes(acc + (size_t)k * set->stride, set->stride, out[k]->pixels);
    }
    rc = 0;
    goto cleanup;
nomem:
    put_err(errmsg, "space: out of memory");
cleanup:
    if (rc < 0)
        for (int k = 0; k < count; k++) {
            image_free(out[k]);
            out[k] = NULL;
        }
    free(w);
    free(W);
    free(acc);
    return rc;
}

Image *space_strips(const Space *sp, const SpaceImages *set, int steps, int gap, char **errmsg)
{
    int d = space_dims(sp), count = d * steps;
    if (steps < 2 || steps > 64 || gap < 0 || gap > 256) {
        put_err(errmsg, "space strips: steps must be 2-64 and gap 0-256");
        return NULL;
    }
    int tw = set->width, th = set->height, ch = set->channels;
    long long W = (long long)steps * tw + (long long)(steps - 1) * gap;
    long long H = (long long)d * th + (long long)(d - 1) * gap;
    if (W > 1 << 15 || H > 1 << 15) {
        put_err(errmsg, "space strips: %lld x %lld pixels is too large; resize the images", W, H);
        return NULL;
    }
    double *xs = malloc((size_t)count * d * sizeof(double));
    double *lo = malloc((size_t)d * sizeof(double)), *hi = malloc((size_t)d * sizeof(double));
    double *ce = malloc((size_t)d * sizeof(double));
    Image **tiles = calloc((size_t)count, sizeof *tiles);
    Image *img = NULL;
    if (!xs || !lo || !hi || !ce || !tiles) {
        put_err(errmsg, "space strips: out of memory");
        goto cleanup;
    }
    space_bounds(sp, lo, hi, ce);
    /* §6.2: one axis at a time, the others at the centre */
    for (int a = 0; a < d; a++)
        for (int k = 0; k < steps; k++) {
            double *x = xs + ((size_t)a * steps + k) * d;
            memcpy(x, ce, (size_t)d * sizeof(double));
            x[a] = lo[a] + (hi[a] - lo[a]) * k / (steps - 1);
        }
    if (space_image_batch(sp, set, count, xs, tiles, errmsg) < 0)
        goto cleanup;
    img = image_new((int)W, (int)H, ch);
    if (!img) {
        put_err(errmsg, "space strips: out of memory");
        goto cleanup;
    }
    memset(img->pixels, 255, (size_t)W * H * ch);
    for (int a = 0; a < d; a++)
        for (int k = 0; k < steps; k++) {
            const Image *t = tiles[a * steps + k];
            for (int y = 0; y < th; y++)
                memcpy(img->pixels + (((size_t)a * (th + gap) + y) * W + (size_t)k * (tw + gap)) * ch,
                       t->pixels + (size_t)y * tw * ch, (size_t)tw * ch);
        }
cleanup:
    for (int k = 0; tiles && k < count; k++)
        image_free(tiles[k]);
    free(tiles);
    free(xs);
    free(lo);
    free(hi);
    free(ce);
    return img;
}

double *space_images_gram(const SpaceImages *set, double *values)
{
    int n = set->n;
    size_t P = set->stride, chunk = 4096;
    double *G = calloc((size_t)n * n, sizeof(double)), *mean = calloc(chunk, sizeof(double));
    double *D = malloc((size_t)n * chunk * sizeof(double));
    if (!G || !mean || !D) {
        free(G);
        G = NULL;
        goto cleanup;
    }
    /* centred rows, in double, a chunk of values at a time: G += D Dᵀ */
    for (size_t q0 = 0; q0 < P; q0 += chunk) {
        size_t m = P - q0 < chunk ? P - q0 : chunk;
        memset(mean, 0, m * sizeof(double));
        for (int i = 0; i < n; i++)
            for (size_t q = 0; q < m; q++)
                mean[q] += set->Z[(size_t)i * P + q0 + q];
        for (size_t q = 0; q < m; q++)
            mean[q] /= n;
        for (int i = 0; i < n; i++)
            for (size_t q = 0; q < m; q++)
                D[(size_t)i * m + q] = set->Z[(size_t)i * P + q0 + q] - mean[q];
        cblas_dsyrk(CblasRowMajor, CblasUpper, CblasNoTrans, n, (int)m, 1.0, D, (int)m, 1.0, G, n);
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < i; j++)
            G[(size_t)i * n + j] = G[(size_t)j * n + i];
    if (values)
        *values = (double)P;
cleanup:
    free(mean);
    free(D);
    return G;
}

double space_image_clipped_share(const Image *img)
{
    size_t count = (size_t)img->width * img->height * img->channels, c = 0;
    for (size_t q = 0; q < count; q++)
        c += img->pixels[q] == 0 || img->pixels[q] == 255;
    return count ? (double)c / count : 0;
}
