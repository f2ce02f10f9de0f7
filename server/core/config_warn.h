/* config_warn.h: sizes in a loaded config that are legal but will not work
 * as the researcher probably expects: a study that repeats every
 * triplet, one slip that rejects an honest worker, a stop rule that fires at
 * once.  `triad serve` logs each at start-up, so they also reach the
 * dashboard's panel of recent warnings. */
#ifndef TRIAD_CONFIG_WARN_H
#define TRIAD_CONFIG_WARN_H

#include "config.h"

/* The warnings for cfg (borrowed), each a malloc'ed sentence naming the
 * config keys, in *out (a malloc'ed array, NULL when there are none; the
 * caller frees each string and the array).  Returns how many, or -1 on no
 * memory. */
int config_warnings(const Config *cfg, char ***out);

#endif
