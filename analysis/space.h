/* space.h: the perceptual space (paper §6): Gaussian-process regression from
 * embedding coordinates to anything that is linear per stimulus (Eq. 10-11),
 * the per-axis bounding box and centre (§6.2), and its application to PNG
 * images and to MERL tabulated BRDFs.
 *
 * The model.  X is the N x d embedding (the leading d columns of a fit, in
 * decreasing order of variance), Z the N stimuli's data (one row each).  For
 * a point x*,
 *     z*ᵀ = v*ᵀ V⁻¹ Z,   v*_i = c(x_i, x*),   V_ij = c(x_i, x_j)        (Eq. 10)
 *     c(x, x') = μ δ(x, x') + exp(−‖x − x'‖² / 2l²)                   (Eq. 11)
 * with μ = 1e-4 and δ(x, x') = 1 exactly when the coordinates are equal, so
 * that a stimulus's own coordinates reproduce its data.  The length scale l
 * comes from the data: the RMS distance of the N points from their mean in
 * the d kept dimensions (the paper scales the embedding to unit order and
 * sets l = 1; this is the same with the scaling made explicit).  V is
 * factored once (LAPACK dpotrf); the data-space weights w = V⁻¹ v* of a
 * point then cost O(N·d) for v* and two triangular solves, O(N²), with that
 * factor, and z* = Σ_i w_i Z_i (linear in the data).
 *
 * Ownership: every pointer argument is borrowed unless said otherwise; what
 * a constructor returns is the caller's, freed with the matching *_free
 * (NULL is fine).  Errors: functions return 0 / a new object on success,
 * -1 / NULL with *errmsg set (the caller frees it; *errmsg starts NULL).
 * A built Space and SpaceImages are read-only, so any number of threads may
 * use them at once.
 *
 * HTTP (server/api/handlers_space.c, server/README.md), no authentication:
 *   GET /api/v1/space
 *       200 {"dimensions": d, "n": N, "mu": 1e-4, "length_scale": l,
 *            "variance_kept": fraction of Σ eigenvalues in the d axes (null if
 *            unknown), "embedding_dimensions": columns the fit had,
 *            "axes": [{"min", "max", "centre"}, ...d], "centre": [...d],
 *            "stimuli": [{"id", "x": [...d]}, ...N],
 *            "source": {"kind": "final" | "file", "batch"?, "lambda"?, "path"?,
 *                       "created_at"?},
 *            "version": "opaque string, changes whenever the space is rebuilt",
 *            "image": {"width", "height", "channels"} or null,
 *            "brdf": true | false}
 *       503 {"error": {"code": "unavailable", ...}} when there is no space.
 *   GET /api/v1/space/image?x=x1,x2,...,xd[&size=S][&v=VERSION]
 *       200 image/png of z* at x (exactly d comma-separated numbers); size
 *       (16-1024) is the longer side in pixels, default the image set's; v
 *       names the space the client mounted (the current one, or the one just
 *       before a rebuild, which is kept), and makes the reply cacheable.
 *       400 on a bad x or size, 503 without a space or an image set.
 *   GET /api/v1/space/brdf?x=x1,...,xd
 *       200 application/octet-stream, a MERL .binary; 404 when no BRDF files
 *       are configured (config key space.brdf_dir).
 * The editor (static/editor.js, an ES module) is the client of these.
 */
#ifndef TRIAD_SPACE_H
#define TRIAD_SPACE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "png_io.h"

/* The numeric defaults, in one place. */
#define SPACE_DEFAULT_DIMENSIONS 4
#define SPACE_DEFAULT_MU 1e-4

typedef struct {
    int dimensions;      /* axes wanted; capped by the embedding's columns (default 4) */
    double mu;           /* μ of Eq. 11 (default 1e-4) */
    double length_scale; /* l of Eq. 11; 0 = from the data (RMS radius, default) */
} SpaceSettings;

SpaceSettings space_default_settings(void);

typedef struct Space Space;

/* Builds the space of n points from the embedding X (n rows of cols
 * coordinates, row-major; copied).  explained (n fractions of Σ eigenvalues,
 * decreasing, may be NULL) gives the variance each column explains; ids (n
 * strings, copied, may be NULL).  Keeps min(s->dimensions, cols) columns.
 * Fails on n < 1, non-finite coordinates, two points with equal coordinates
 * in the kept columns, or a V that Cholesky cannot factor. */
Space *space_new(int n, int cols, const double *X, const double *explained,
                 const char *const *ids, const SpaceSettings *s, char **errmsg);
void space_free(Space *sp);

int space_n(const Space *sp);
int space_dims(const Space *sp);
/* Columns the embedding had (before the cap). */
int space_embedding_dims(const Space *sp);
double space_length_scale(const Space *sp);
double space_mu(const Space *sp);
/* Σ explained[0..d) of the kept axes, or a negative number if not given. */
double space_variance_kept(const Space *sp);
/* The id of point i (NULL if none was given); borrowed from sp. */
const char *space_id(const Space *sp, int i);
/* The d coordinates of point i; borrowed from sp. */
const double *space_point(const Space *sp, int i);
/* Per-axis box of the points' coordinates (§6.2) and its centre; each
 * array d long (the caller's); any may be NULL. */
void space_bounds(const Space *sp, double *lo, double *hi, double *centre);

/* v*_i = c(x_i, x) (Eq. 10-11) for x (d coordinates): O(N·d).  v is n long. */
void space_kernel(const Space *sp, const double *x, double *v);
/* The data-space weights w = V⁻¹ v* at x, so that z* = Σ_i w_i Z_i for any
 * per-stimulus data Z.  w is n long (the caller's).  Returns 0, or -1 if x
 * holds a non-finite number. */
int space_weights(const Space *sp, const double *x, double *w);

/* ---- images ---------------------------------------------------------- */

/* N images of one size and channel count, stored as floats (0-255), one
 * contiguous row per stimulus (the Z of Eq. 10). */
typedef struct SpaceImages SpaceImages;

/* Reads n PNGs (paths borrowed), gray or RGB, any size.  All are converted to
 * RGB if any of them has colour, else kept gray (alpha is dropped), and
 * resampled (area average / bilinear) to the size of the first, so that the
 * set is linear per pixel. */
SpaceImages *space_images_load(const char *const *paths, int n, char **errmsg);
/* The same from images in memory (copied). */
SpaceImages *space_images_from(const Image *const *imgs, int n, char **errmsg);
/* A copy resampled so that its longer side is `longest` pixels. */
SpaceImages *space_images_resized(const SpaceImages *set, int longest, char **errmsg);
void space_images_free(SpaceImages *set);
int space_images_n(const SpaceImages *set);
int space_images_width(const SpaceImages *set);
int space_images_height(const SpaceImages *set);
int space_images_channels(const SpaceImages *set);

/* Applies n weights (one per image) and rounds to 8 bits, clamped to 0-255:
 * a new Image, or NULL when out of memory. */
Image *space_images_apply(const SpaceImages *set, const double *w);
/* Interpolated image at x (d coordinates): space_weights then apply. */
Image *space_image_at(const Space *sp, const SpaceImages *set, const double *x, char **errmsg);
/* count images at the points xs (count rows of d, row-major) in one matrix
 * product (the editor's grid); out[count] gets new Images (the caller frees
 * each).  Returns 0 or -1 with *errmsg (then no out[] is left allocated). */
int space_image_batch(const Space *sp, const SpaceImages *set, int count, const double *xs,
                      Image **out, char **errmsg);

/* Fig. 4 strips: one row per axis, `steps` images from the box's low to
 * high end along that axis, the other axes at the centre.  A new Image of
 * d rows x steps columns of tiles (each tile the set's size, `gap` pixels of
 * background 255 between tiles), or NULL with *errmsg. */
Image *space_strips(const Space *sp, const SpaceImages *set, int steps, int gap, char **errmsg);

/* PNG bytes for HTTP replies: png_encode (png_io.h). */

/* ---- MERL tabulated BRDFs (Matusik et al. 2003) ------------------------ */

/* The format: three int32 dims (90, 90, 180 for the real database, but any
 * positive dims are accepted), then 3 * dims[0]*dims[1]*dims[2] doubles, the
 * R, G and B planes one after the other, little-endian as written by x86. */
typedef struct {
    int32_t dims[3];
    size_t samples; /* dims[0] * dims[1] * dims[2] */
} MerlHeader;

/* Reads and checks the header of path (file size must match). */
int merl_header(const char *path, MerlHeader *h, char **errmsg);
/* Reads a whole file: *data (3 * samples doubles, the caller frees). */
int merl_read(const char *path, MerlHeader *h, double **data, char **errmsg);
/* Writes a whole file from dims and 3 * samples doubles. */
int merl_write(const char *path, const int32_t dims[3], const double *data, char **errmsg);

/* Streams Σ_i w_i BRDF_i of the n files (paths borrowed; all with equal dims)
 * into out (borrowed, opened for binary writing), a chunk of every file at a
 * time: memory is O(n · chunk), never n whole files.  Returns 0 or -1 with
 * *errmsg.  *bytes (may be NULL) gets the size written. */
int space_brdf_write(const char *const *paths, int n, const double *w, FILE *out,
                     size_t *bytes, char **errmsg);
/* The same into the file at out_path (written in full or removed). */
int space_brdf_export(const char *const *paths, int n, const double *w, const char *out_path,
                      char **errmsg);

#endif
