/* png_io.c: PNG I/O through libpng's simplified API (no setjmp needed), and
 * fast in-memory encoding through the full API (png_encode, its setjmp here). */
#include "png_io.h"

#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

static int valid_channels(int channels)
{
    return channels == 1 || channels == 3 || channels == 4;
}

/* Note PNG_FORMAT_GRAY is 0: check valid_channels first. */
static png_uint_32 format_for(int channels)
{
    switch (channels) {
    case 1: return PNG_FORMAT_GRAY;
    case 3: return PNG_FORMAT_RGB;
    case 4: return PNG_FORMAT_RGBA;
    default: return 0;
    }
}

Image *image_new(int width, int height, int channels)
{
    if (width <= 0 || height <= 0 || !valid_channels(channels) || width > 1 << 15 || height > 1 << 15)
        return NULL;
    Image *img = malloc(sizeof *img);
    if (!img)
        return NULL;
    img->width = width;
    img->height = height;
    img->channels = channels;
    img->pixels = calloc((size_t)width * (size_t)height, (size_t)channels);
    if (!img->pixels) {
        free(img);
        return NULL;
    }
    return img;
}

void image_free(Image *img)
{
    if (!img)
        return;
    free(img->pixels);
    free(img);
}

Image *png_read(const char *path, int channels, char **errmsg)
{
    png_image pi;
    memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    if (!valid_channels(channels)) {
        *errmsg = xasprintf("cannot read %s: channels must be 1, 3 or 4", path);
        return NULL;
    }
    if (!png_image_begin_read_from_file(&pi, path)) {
        *errmsg = xasprintf("cannot read %s: %s", path, pi.message);
        return NULL;
    }
    pi.format = format_for(channels);
    Image *img = image_new((int)pi.width, (int)pi.height, channels);
    if (!img) {
        png_image_free(&pi);
        *errmsg = xasprintf("cannot read %s: image too large", path);
        return NULL;
    }
    if (!png_image_finish_read(&pi, NULL, img->pixels, 0, NULL)) {
        *errmsg = xasprintf("cannot read %s: %s", path, pi.message);
        image_free(img);
        return NULL;
    }
    return img;
}

int png_write(const char *path, const Image *img, char **errmsg)
{
    png_image pi;
    memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    pi.width = (png_uint_32)img->width;
    pi.height = (png_uint_32)img->height;
    pi.format = format_for(img->channels);
    if (!valid_channels(img->channels)) {
        *errmsg = xasprintf("cannot write %s: channels must be 1, 3 or 4", path);
        return -1;
    }
    if (!png_image_write_to_file(&pi, path, 0, img->pixels, 0, NULL)) {
        *errmsg = xasprintf("cannot write %s: %s", path, pi.message);
        return -1;
    }
    return 0;
}

Image *image_to_gray_mean(const Image *img)
{
    if (img->channels < 3)
        return NULL;
    Image *g = image_new(img->width, img->height, 1);
    if (!g)
        return NULL;
    size_t n = (size_t)img->width * (size_t)img->height;
    for (size_t p = 0; p < n; p++) {
        const uint8_t *px = img->pixels + p * (size_t)img->channels;
        g->pixels[p] = (uint8_t)((px[0] + px[1] + px[2] + 1) / 3);
    }
    return g;
}

Image *png_read_native(const char *path, char **errmsg)
{
    png_image pi;
    memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&pi, path)) {
        *errmsg = xasprintf("cannot read %s: %s", path, pi.message);
        return NULL;
    }
    int channels = (pi.format & PNG_FORMAT_FLAG_COLOR) ? 3 : 1;
    png_image_free(&pi);
    return png_read(path, channels, errmsg);
}

/* png_encode: the full libpng API (its setjmp stays here) so that the
 * compression suits interactive replies: zlib level 1 and the Sub filter
 * only, about 5x faster than the simplified API's defaults at a few percent
 * more bytes on rendered images. */
typedef struct {
    unsigned char *buf;
    size_t len, cap;
    int oom;
} MemOut;

static void mem_write(png_structp png, png_bytep data, png_size_t n)
{
    MemOut *m = png_get_io_ptr(png);
    if (m->oom)
        return;
    if (m->len + n > m->cap) {
        size_t cap = m->cap ? m->cap : 65536;
        while (cap < m->len + n)
            cap *= 2;
        unsigned char *nb = realloc(m->buf, cap);
        if (!nb) {
            m->oom = 1;
            return;
        }
        m->buf = nb;
        m->cap = cap;
    }
    memcpy(m->buf + m->len, data, n);
    m->len += n;
}

static void mem_flush(png_structp png) { (void)png; }

int png_encode(const Image *img, unsigned char **out, size_t *len, char **errmsg)
{
    *out = NULL;
    *len = 0;
    if (!valid_channels(img->channels)) {
        *errmsg = xasprintf("cannot encode a PNG: channels must be 1, 3 or 4");
        return -1;
    }
    MemOut m = {NULL, 0, 0, 0};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!png || !info) {
        png_destroy_write_struct(&png, NULL);
        *errmsg = xasprintf("cannot encode a PNG: out of memory");
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        free(m.buf);
        *errmsg = xasprintf("cannot encode a PNG: libpng error");
        return -1;
    }
    png_set_write_fn(png, &m, mem_write, mem_flush);
    int type = img->channels == 1 ? PNG_COLOR_TYPE_GRAY
                                  : img->channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA;
    png_set_IHDR(png, info, (png_uint_32)img->width, (png_uint_32)img->height, 8, type,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 1);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
    png_write_info(png, info);
    size_t stride = (size_t)img->width * (size_t)img->channels;
    for (int y = 0; y < img->height; y++)
        png_write_row(png, img->pixels + (size_t)y * stride);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    if (m.oom) {
        free(m.buf);
        *errmsg = xasprintf("cannot encode a PNG: out of memory");
        return -1;
    }
    *out = m.buf;
    *len = m.len;
    return 0;
}
