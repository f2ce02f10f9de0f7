/* png_io.h: reading and writing 8-bit PNG images (libpng).
 *
 * An Image owns its pixels: rows top to bottom, channels interleaved
 * (1 = gray, 3 = RGB, 4 = RGBA), stride = width * channels.
 */
#ifndef TRIAD_PNG_IO_H
#define TRIAD_PNG_IO_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    int width, height, channels;
    uint8_t *pixels; /* owned; width * height * channels bytes */
} Image;

/* Allocates a zeroed image; NULL on bad sizes or no memory. Free with image_free. */
Image *image_new(int width, int height, int channels);
void image_free(Image *img); /* NULL is fine */

/* Reads path, converting to `channels` (1, 3 or 4) whatever the file's format.
 * On failure returns NULL and sets *errmsg (the caller frees it). */
Image *png_read(const char *path, int channels, char **errmsg);

/* Writes img to path. Returns 0, or -1 with *errmsg set (the caller frees it). */
int png_write(const char *path, const Image *img, char **errmsg);

/* Reads path in its own colour: 1 channel if the file is gray (with or
 * without alpha), else 3 (alpha is dropped, composited on black as libpng
 * does).  NULL with *errmsg set on failure. */
Image *png_read_native(const char *path, char **errmsg);

/* PNG bytes of img in memory: *out (the caller frees) of *len bytes.
 * Returns 0, or -1 with *errmsg set (the caller frees it). */
int png_encode(const Image *img, unsigned char **out, size_t *len, char **errmsg);

/* Achromatic copy of an RGB(A) image: the mean of R, G and B (paper §4,
 * "Stimuli"), rounded. Returns a new 1-channel image, or NULL. */
Image *image_to_gray_mean(const Image *img);

#endif
