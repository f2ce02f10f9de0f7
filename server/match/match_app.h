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

/* Builds the study on store s for cfg (kind "matching") in the space sp
 * (borrowed; it must outlive the MatchApp). With with_images, the display
 * images are loaded for the image metrics from image_folder/ID.png (NULL:
 * the stimuli's images), as the space's own. NULL + *errmsg. */
MatchApp *match_app_new(Store *s, const Config *cfg, const struct Space *sp,
                        const char *image_folder, int with_images, char **errmsg);
void match_app_free(MatchApp *a);

#endif
