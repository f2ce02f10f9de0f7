/* stimuli.c: achromatic stimulus PNGs and their config entries (paper §4). */
#include "stimuli.h"

#include <jansson.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "png_io.h"

int stimuli_valid_id(const char *name)
{
    size_t len = strlen(name);
    if (len == 0 || len > 64 || name[0] == '.')
        return 0;
    for (size_t i = 0; i < len; i++) {
        char c = name[i];
        int ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                 c == '.' || c == '_' || c == '-';
        if (!ok)
            return 0;
    }
    return 1;
}

int stimuli_convert_file(const char *src, const char *dst, int *width, int *height,
                         char **errmsg)
{
    int rc = -1;
    Image *rgb = NULL, *gray = NULL;
    if (!strcmp(src, dst)) {
        size_t len = strlen(src) + 64;
        *errmsg = malloc(len);
        if (*errmsg)
            snprintf(*errmsg, len, "cannot convert %s onto itself", src);
        goto cleanup;
    }
    rgb = png_read(src, 3, errmsg);
    if (!rgb)
        goto cleanup;
    gray = image_to_gray_mean(rgb);
    if (!gray) {
        *errmsg = strdup("out of memory");
        goto cleanup;
    }
    if (png_write(dst, gray, errmsg) < 0)
        goto cleanup;
    if (width)
        *width = gray->width;
    if (height)
        *height = gray->height;
    rc = 0;
cleanup:
    image_free(rgb);
    image_free(gray);
    return rc;
}

Image *stimuli_fit(const Image *img, int max_w, int max_h)
{
    int w = img->width, h = img->height;
    if (w > max_w || h > max_h) { /* scale by the tighter side */
        if ((int64_t)w * max_h >= (int64_t)h * max_w) {
            h = (int)(((int64_t)h * max_w + w / 2) / w);
            w = max_w;
        } else {
            w = (int)(((int64_t)w * max_h + h / 2) / h);
            h = max_h;
        }
        if (w < 1)
            w = 1;
        if (h < 1)
            h = 1;
    }
    Image *out = image_new(w, h, img->channels);
    if (!out)
        return NULL;
    int c = img->channels;
    /* Each output pixel averages the source pixels whose centres fall in its
     * footprint [x*W/w, (x+1)*W/w) x [y*H/h, (y+1)*H/h); at least one. */
    for (int y = 0; y < h; y++) {
        int y0 = (int)((int64_t)y * img->height / h), y1 = (int)((int64_t)(y + 1) * img->height / h);
        if (y1 <= y0)
            y1 = y0 + 1;
        for (int x = 0; x < w; x++) {
            int x0 = (int)((int64_t)x * img->width / w), x1 = (int)((int64_t)(x + 1) * img->width / w);
            if (x1 <= x0)
                x1 = x0 + 1;
            for (int k = 0; k < c; k++) {
                uint64_t sum = 0;
                for (int sy = y0; sy < y1; sy++)
                    for (int sx = x0; sx < x1; sx++)
                        sum += img->pixels[((size_t)sy * img->width + sx) * c + k];
                uint64_t n = (uint64_t)(y1 - y0) * (uint64_t)(x1 - x0);
                out->pixels[((size_t)y * w + x) * c + k] = (uint8_t)((sum + n / 2) / n);
            }
        }
    }
    return out;
}

int stimuli_prepare(const char *src, const char *dst, const char *dst_2x, const StimuliOptions *opt,
                    int *width, int *height, int *wrote_2x, char **errmsg)
{
    int rc = -1;
    Image *rgb = NULL, *base = NULL, *one = NULL, *two = NULL;
    if (wrote_2x)
        *wrote_2x = 0;
    if (!strcmp(src, dst) || (dst_2x && !strcmp(src, dst_2x))) {
        size_t len = strlen(src) + 64;
        *errmsg = malloc(len);
        if (*errmsg)
            snprintf(*errmsg, len, "cannot convert %s onto itself", src);
        goto cleanup;
    }
    rgb = png_read(src, 3, errmsg);
    if (!rgb)
        goto cleanup;
    base = opt->color ? rgb : image_to_gray_mean(rgb);
    if (!base)
        goto oom;
    int size = opt->size;
    one = size > 0 ? stimuli_fit(base, size, size) : NULL;
    if (size > 0 && !one)
        goto oom;
    if (png_write(dst, one ? one : base, errmsg) < 0)
        goto cleanup;
    if (dst_2x && size > 0 && base->width >= 2 * size && base->height >= 2 * size) {
        two = stimuli_fit(base, 2 * size, 2 * size);
        if (!two)
            goto oom;
        if (png_write(dst_2x, two, errmsg) < 0)
            goto cleanup;
        if (wrote_2x)
            *wrote_2x = 1;
    }
    if (width)
        *width = (one ? one : base)->width;
    if (height)
        *height = (one ? one : base)->height;
    rc = 0;
    goto cleanup;
oom:
    *errmsg = strdup("out of memory");
cleanup:
    if (base != rgb)
        image_free(base);
    image_free(rgb);
    image_free(one);
    image_free(two);
    return rc;
}

char *stimuli_config_json(const char *const *ids, int n, const char *prefix)
{
    char *out = NULL;
    json_t *arr = json_array();
    if (!arr)
        return NULL;
    for (int i = 0; i < n; i++) {
        size_t len = strlen(prefix) + strlen(ids[i]) + 6;
        char *image = malloc(len);
        if (!image)
            goto cleanup;
        snprintf(image, len, "%s%s%s.png", prefix, *prefix ? "/" : "", ids[i]);
        json_t *entry = json_pack("{s:s, s:s}", "id", ids[i], "image", image);
        free(image);
        if (!entry || json_array_append_new(arr, entry) < 0)
            goto cleanup;
    }
    char *text = json_dumps(arr, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
    if (!text)
        goto cleanup;
    size_t len = strlen(text);
    out = malloc(len + 2);
    if (out) {
        memcpy(out, text, len);
        out[len] = '\n';
        out[len + 1] = '\0';
    }
    free(text);
cleanup:
    json_decref(arr);
    return out;
}
