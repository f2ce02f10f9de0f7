/* app.h: what every handler shares, as r->app (http.h's Request). */
#ifndef TRIAD_APP_H
#define TRIAD_APP_H

#include <stdint.h>

#include "config.h"
#include "http.h"
#include "scheduler.h"
#include "store.h"

typedef struct App App;

/* What handlers share (r->app); all borrowed from cmd_serve or cmd_space. */
struct App {
    const Config *cfg;
    Store *store;
    Scheduler *scheduler;
    const char *static_root; /* realpath of cfg->static_dir */
    const char *study_root;  /* realpath of cfg->stimuli_dir, served at /study/; NULL if none */
    int64_t started_at;
    struct MatchApp *match;  /* kind "matching" (match_app.h), else NULL */
    const struct WireImages *wire; /* the stimuli as served (wire_images.h) */
    struct Access *access;         /* entry key and rate limits (access.h); NULL = none */
    struct SpaceLive *space; /* the perceptual space (space_live.h); may be NULL */
};


#endif
