/* space_live.h: the server's current perceptual space, which follows the
 * experiment: built at start from the experiment's final fit if it has one,
 * else from the config's space.embedding (a `triad fit` file), and rebuilt
 * from the final fit once the experiment converges (checked at most every
 * SPACE_LIVE_CHECK_MS when a request asks for the space).
 *
 * A SpaceView is an immutable, reference-counted snapshot: a request takes
 * one (space_live_acquire), uses it without locks (its caches have their
 * own), and releases it; a rebuild replaces the current view while old
 * requests finish on theirs.
 */
#ifndef TRIAD_SPACE_LIVE_H
#define TRIAD_SPACE_LIVE_H

#include <jansson.h>
#include <stddef.h>
#include <stdint.h>

#include "config.h"
#include "space.h"
#include "store.h"

#define SPACE_LIVE_CHECK_MS 2000

typedef struct SpaceLive SpaceLive;
typedef struct SpaceView SpaceView;

typedef struct {
    Store *store;             /* borrowed; NULL = no experiment (triad space serve) */
    const Config *cfg;        /* borrowed; NULL = no experiment */
    const char *embedding;    /* resolved path of a triad fit file, or NULL */
    const char *images;       /* resolved folder of ID.png, or NULL = the stimuli's images */
    const char *brdf_dir;     /* resolved folder of ID.binary, or NULL */
    SpaceSettings settings;
} SpaceLiveOptions;

/* The options of cfg's "space" section, its paths resolved against the
 * config's folder into the caller's buffers (each PATH_MAX long). */
SpaceLiveOptions space_live_options(const Config *cfg, Store *store, char *emb, char *img,
                                    char *brdf);

/* Builds the first view (an error in the files is an error here: the server
 * should not start with a broken space).  No space at all (no final fit, no
 * embedding file) is not an error: the endpoints answer 503 until one
 * exists.  Strings in o are copied. */
SpaceLive *space_live_new(const SpaceLiveOptions *o, char **errmsg);
void space_live_free(SpaceLive *sl);

/* The current view (checks the store first, at most every
 * SPACE_LIVE_CHECK_MS), or NULL with *why (static text) when there is none.
 * Release it with space_view_release. */
SpaceView *space_live_acquire(SpaceLive *sl, const char **why);
void space_view_release(SpaceView *v);
/* The same, but the view before the current one when version names it: an
 * editor opened before a rebuild keeps drawing from the space it started
 * with (its coordinates mean nothing in the new one) until it reloads. */
SpaceView *space_live_acquire_version(SpaceLive *sl, const char *version, const char **why);

/* Borrowed from the view. */
const Space *space_view_space(const SpaceView *v);
const char *space_view_version(const SpaceView *v);
/* The GET /api/v1/space body (a new reference). */
json_t *space_view_info(const SpaceView *v);
/* Whether BRDF files are configured; their n paths (borrowed). */
const char *const *space_view_brdfs(const SpaceView *v);
/* Whether an image set is there; its native longer side. */
int space_view_image_size(const SpaceView *v);

/* PNG of the image at x (d coordinates) with longer side `size` (0 = the
 * set's): from the view's cache, or made and cached.  *png is the caller's
 * (free()).  Returns 0, or -1 with *errmsg. */
int space_view_png(SpaceView *v, const double *x, int size, unsigned char **png, size_t *len,
                   char **errmsg);

/* Fig. 4 strips (space_strips) with tiles of longer side `size` (0 = the
 * set's): a new Image, or NULL with *errmsg. */
Image *space_view_strips(SpaceView *v, int size, int steps, int gap, char **errmsg);

#endif
