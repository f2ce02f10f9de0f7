/* match_app.h: what the matching study's handlers share (App.match): its
 * store, the resolved plan, and the perceptual space it is measured in. Built
 * by match_space.c from the server's space (analysis/space.h) at start and
 * fixed for the server's lifetime, so every trial of a study is set and
 * measured in the same space. */
#ifndef TRIAD_MATCH_APP_H
#define TRIAD_MATCH_APP_H

#include "match_stats.h"
#include "match_store.h"

typedef struct MatchApp {
    MatchStore *store;
    MatchPlan *plan;
    MatchMetricSpace metric;   /* dims, box, renderer (image_size² gray pixels) */
    double *lo, *hi, *centre;  /* the space's box and centre (dims each) */
    void *render_ctx;          /* match_space.c's renderer state */
} MatchApp;

struct Space;
struct SpaceImages;

/* Builds the study on store s for cfg (kind "matching") in the space sp with
 * its display images (both borrowed; they must outlive the MatchApp, and
 * images may be NULL: then no image metrics). NULL + *errmsg. */
MatchApp *match_app_new(Store *s, const Config *cfg, const struct Space *sp,
                        const struct SpaceImages *images, char **errmsg);
void match_app_free(MatchApp *a);

#endif
