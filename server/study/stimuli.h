/* stimuli.h: preparing stimulus images for an experiment.
 *
 * The paper shows achromatic stimuli: each pixel is the mean of its R, G and
 * B values (§4, "Stimuli"), so that colour does not bias the similarity
 * judgments. These helpers turn renders into such gray PNGs and describe
 * them as the `stimuli` array of a triad config (config/example.json).
 */
#ifndef TRIAD_STIMULI_H
#define TRIAD_STIMULI_H

#include "png_io.h"

/* Stimulus ids are file names without ".png": 1-64 characters of
 * [A-Za-z0-9._-], not starting with '.'. Returns 1 if name is one, else 0.
 * name is borrowed. */
int stimuli_valid_id(const char *name);

/* Reads the PNG at src (any colour type; libpng converts it to RGB),
 * writes its achromatic version (mean of R, G, B, rounded) to dst as an
 * 8-bit gray PNG. Stores the size in *width and *height when they are not
 * NULL. src and dst are borrowed and may not be the same file.
 * Returns 0, or -1 with *errmsg set (the caller frees it). */
int stimuli_convert_file(const char *src, const char *dst, int *width, int *height,
                         char **errmsg);

/* Options of stimuli_prepare. */
typedef struct {
    int color;  /* bool: keep RGB instead of the achromatic mean */
    int size;   /* fit within size x size pixels (area average, aspect kept;
                   never enlarged); 0 = keep the size */
} StimuliOptions;

/* Reads the PNG at src and writes dst: grey (mean of R, G, B) unless
 * opt->color, reduced to fit opt->size. When dst_2x is not NULL, opt->size
 * > 0 and the source holds at least twice that size, also writes dst_2x at
 * double the size (for srcset on high-density screens) and sets *wrote_2x.
 * *width and *height (may be NULL) get dst's size. Borrowed strings. Returns 0,
 * or -1 with *errmsg set (the caller frees it). */
int stimuli_prepare(const char *src, const char *dst, const char *dst_2x, const StimuliOptions *opt,
                    int *width, int *height, int *wrote_2x, char **errmsg);

/* A copy of img reduced by area averaging to fit within max_w x max_h, the
 * aspect ratio kept (a copy at the same size if it already fits). Returns a
 * new image, or NULL (no memory). img is borrowed. */
Image *stimuli_fit(const Image *img, int max_w, int max_h);

/* The config's `stimuli` array for ids[0..n-1]:
 *   [{"id": ID, "image": PREFIX "/" ID ".png"}, ...]
 * pretty-printed with a final newline. prefix is the images' folder under
 * the config's static_dir (no trailing slash; "" for none). ids and prefix
 * are borrowed. Returns a new string the caller frees, or NULL (no memory). */
char *stimuli_config_json(const char *const *ids, int n, const char *prefix);

#endif
