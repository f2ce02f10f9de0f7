/* stimuli.c: achromatic stimulus PNGs and their config entries (paper §4). */
#include "stimuli.h"

#include <jansson.h>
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
