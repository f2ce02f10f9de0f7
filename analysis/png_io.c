/* png_io.c: PNG I/O through libpng's simplified API (no setjmp needed). */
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

int png_encode(const Image *img, unsigned char **out, size_t *len, char **errmsg)
{
    png_image pi;
    memset(&pi, 0, sizeof pi);
    pi.version = PNG_IMAGE_VERSION;
    pi.width = (png_uint_32)img->width;
    pi.height = (png_uint_32)img->height;
    *out = NULL;
    *len = 0;
    if (!valid_channels(img->channels)) {
        *errmsg = xasprintf("cannot encode a PNG: channels must be 1, 3 or 4");
        return -1;
    }
    pi.format = format_for(img->channels);
    png_alloc_size_t size = 0;
    /* First call sizes the buffer, the second fills it. */
    if (!png_image_write_to_memory(&pi, NULL, &size, 0, img->pixels, 0, NULL) || size == 0) {
        *errmsg = xasprintf("cannot encode a PNG: %s", pi.message);
        return -1;
    }
    unsigned char *buf = malloc(size);
    if (!buf) {
        *errmsg = xasprintf("cannot encode a PNG: out of memory");
        return -1;
    }
    if (!png_image_write_to_memory(&pi, buf, &size, 0, img->pixels, 0, NULL)) {
        *errmsg = xasprintf("cannot encode a PNG: %s", pi.message);
        free(buf);
        return -1;
    }
    *out = buf;
    *len = size;
    return 0;
}
