/* match_config.h: the `matching` section of an experiment config (paper
 * §7.2): the interface conditions, the training trial and the tasks of
 * an appearance-matching study. config.c calls match_config_parse when the
 * config has kind "matching"; the keys are described in config/README.md.
 *
 * A task's start and target are each either a stimulus of the config (its
 * coordinates come from the perceptual space at serve time) or an explicit
 * point in the space. */
#ifndef TRIAD_MATCH_CONFIG_H
#define TRIAD_MATCH_CONFIG_H

#include <jansson.h>

/* The paper's interface numbers (§7.2); (2), the physical GGX interface, is
 * not offered (no GGX renderer here). */
typedef enum { MATCH_GRID_SLIDERS = 1, MATCH_SLIDERS = 3 } MatchCondition;

#define MATCH_MAX_DIMS 64
#define MATCH_MAX_TASKS 32

typedef struct {
    int stimulus;  /* index into cfg->stimuli, or -1 for an explicit point */
    double *point; /* the explicit point (dims numbers), or NULL */
    int dims;      /* length of point; 0 for a stimulus or the space centre */
} MatchPoint;

typedef struct {
    char *id;     /* [A-Za-z0-9._-]{1,64}, unique */
    char *prompt; /* shown to the participant */
    MatchPoint start;  /* stimulus -1 and no point: the centre of the space */
    MatchPoint target;
} MatchTask;

typedef struct MatchConfig {
    MatchCondition conditions[2];
    int n_conditions;
    MatchTask training;  /* the introduction's training trial (free play) */
    MatchTask *tasks;
    int n_tasks;
    int intro_min_ms;    /* the introduction cannot be left sooner */
    int image_size;      /* side of the images the server compares (MSE) */
} MatchConfig;

/* Parses the "matching" object m (borrowed) for a config whose stimuli are
 * already loaded (cfg_stimulus_index resolves ids; ctx is its argument).
 * file names the config in messages. Returns a new MatchConfig (free with
 * match_config_free) or NULL with *errmsg set ("FILE: matching.KEY: ..."). */
MatchConfig *match_config_parse(json_t *m, const char *file,
                                int (*stimulus_index)(const void *ctx, const char *id),
                                const void *ctx, char **errmsg);

void match_config_free(MatchConfig *mc);

/* "grid_sliders" / "sliders". */
const char *match_condition_name(MatchCondition c);

/* The number of coordinates all explicit points share, or 0 if none is given. */
int match_config_point_dims(const MatchConfig *mc);

#endif
