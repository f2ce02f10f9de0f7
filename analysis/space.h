/* space.h: the perceptual space (paper §6): Gaussian-process regression from
 * embedding coordinates to anything that is linear per stimulus (Eq. 10-11),
 * the per-axis bounding box and centre (§6.2), and its application to PNG
 * images and to MERL tabulated BRDFs.
 *
 * The model.  X is the N x d embedding (the leading d columns of a fit, in
 * decreasing order of variance), Z the N stimuli's data (one row each), m
 * the mean of the rows of Z (the prior mean).  For a point x*,
 *     z*ᵀ = mᵀ + v*ᵀ V⁻¹ (Z − 1 mᵀ),  v*_i = k(x_i, x*),  V = K + μ I  (Eq. 10)
 *     k(x, x') = exp(−‖x − x'‖² / 2l²)                                 (Eq. 11)
 * The nugget μ sits on V's diagonal only, so z* is continuous (smooth) in x;
 * at a stimulus it is within μ-smoothing of the stimulus's data, and far
 * from every stimulus it tends to the mean m.  Written as weights on Z,
 * z* = Σ_i a_i Z_i with a = w + (1 − Σ w)/N, w = V⁻¹ v*, so Σ a_i = 1.
 * SPACE_BLEND_CONVEX (the default) then sets negative a_i to 0 and rescales
 * the rest to sum 1: every prediction is a convex blend of the stimuli, so
 * images stay within 0-255 without clamping and a blend of non-negative
 * BRDFs is non-negative, with the same weights for both (§6.1: the weights
 * that render the image interpolate the BRDF).  SPACE_BLEND_AFFINE keeps a.
 *
 * l and μ.  space_new builds with l from the settings or, if 0, the RMS
 * distance of the points from their mean; space_fit_loo then chooses l (on
 * a log grid, r/8 to 4r) and, if asked, μ (1e-4 to 1, by decades) by the
 * leave-one-out error over the stimuli, which for a GP has a closed form
 * (one O(N³) inverse of V per candidate), measured on the data Z through
 * their Gram matrix, and records it (space_loo).
 *
 * Cost: V is factored once (LAPACK dpotrf); the weights of a point cost
 * O(N·d) for v* and two triangular solves, O(N²), and z* = Σ_i a_i Z_i.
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
 *       200 {"dimensions": d, "n": N, "mu": μ, "length_scale": l (both as chosen),
 *            "variance_kept": fraction of Σ eigenvalues in the d axes (null if
 *            unknown), "embedding_dimensions": columns the fit had,
 *            "axes": [{"min", "max", "centre"}, ...d], "centre": [...d],
 *            "stimuli": [{"id", "x": [...d]}, ...N],
 *            "source": {"kind": "final" | "file", "batch"?, "lambda"?, "path"?,
 *                       "created_at"?},
 *            "blend": "convex" | "affine",
 *            "loo": {"rmse", "nearest_rmse", "better_share", "self_rmse", "candidates",
 *                    "chosen", "data": "images"} or null (no leave-one-out),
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
/* Above this many points space_fit_loo keeps l and μ (only measures). */
#define SPACE_LOO_MAX_N 200

typedef enum { SPACE_BLEND_CONVEX = 0, SPACE_BLEND_AFFINE = 1 } SpaceBlend;

typedef struct {
    int dimensions;      /* axes wanted; capped by the embedding's columns (default 4) */
    double mu;           /* μ of Eq. 11 (default 1e-4, the paper's, until chosen) */
    double length_scale; /* l of Eq. 11; 0 = from the data (LOO, else RMS radius; default) */
    SpaceBlend blend;    /* default SPACE_BLEND_CONVEX */
    int choose_mu;       /* 1: space_fit_loo chooses μ too, from 1e-4 (default 1) */
} SpaceSettings;

/* The leave-one-out fit of space_fit_loo, in the data's units (0-255 for
 * images): RMS over stimuli of each stimulus's RMSE when predicted from the
 * others, the same for the nearest other stimulus in the embedding, the
 * share of stimuli whose prediction beats that neighbour, the (l, μ) pairs
 * tried, and whether l or μ were chosen (0: both were given).  The nugget
 * smooths: a stimulus's own coordinate gives its image within self_rmse. */
typedef struct {
    int done;
    double rmse, nearest_rmse, better_share;
    double self_rmse; /* the same for the image at each stimulus's own coordinate */
    int candidates, chosen;
} SpaceLoo;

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

/* v*_i = k(x_i, x) (Eq. 10-11) for x (d coordinates): O(N·d).  v is n long. */
void space_kernel(const Space *sp, const double *x, double *v);
/* The data-space weights a at x (see the model above: Σ a_i = 1, and all
 * a_i ≥ 0 with SPACE_BLEND_CONVEX), so that z* = Σ_i a_i Z_i for any
 * per-stimulus data Z.  w is n long (the caller's).  Returns 0, or -1 if x
 * holds a non-finite number. */
int space_weights(const Space *sp, const double *x, double *w);
SpaceBlend space_blend(const Space *sp);

/* Chooses l (when the settings left it 0) and μ (when choose_mu) by the
 * leave-one-out error on the data whose Gram matrix is gram (n*n, Z Zᵀ of
 * rows centred or not), `values` numbers per stimulus (pixels x channels),
 * refactors V there and records space_loo.  With fewer than 3 points it
 * does nothing (returns 0).  Call before the space is shared.  0, or -1
 * with *errmsg. */
int space_fit_loo(Space *sp, const double *gram, double values, char **errmsg);
/* The last space_fit_loo (done = 0 if none). */
const SpaceLoo *space_loo(const Space *sp);
/* Per stimulus at the current l and μ: the RMSE of its leave-one-out
 * prediction and of its nearest other stimulus in the embedding (each n
 * long, either may be NULL).  0, or -1 with *errmsg (fewer than 3 points). */
int space_loo_errors(const Space *sp, const double *gram, double values, double *loo,
                     double *nearest, char **errmsg);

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
/* The Gram matrix of the images' rows, centred on their mean (n*n, new, the
 * caller frees), for space_fit_loo; NULL when out of memory.  *values gets
 * pixels x channels. */
double *space_images_gram(const SpaceImages *set, double *values);
/* Share of the image's values at 0 or 255 (clipped or saturated). */
double space_image_clipped_share(const Image *img);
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
