/* config_ready.h: what a loaded config still lacks before real, paid
 * participants may see it: Prolific completion codes, a consent text still
 * holding the template's [bracketed] placeholders, no study.contact. Each is
 * legal (a local pilot or an MTurk study runs without them), so `triad serve`
 * does not refuse: it states each at start-up and the dashboard shows them
 * for as long as they hold (GET /api/v1/admin/status, "not_ready"). */
#ifndef TRIAD_CONFIG_READY_H
#define TRIAD_CONFIG_READY_H

#include <stddef.h>

#include "config.h"

/* The missing pieces of cfg (borrowed), each a malloc'ed sentence naming the
 * config key and what it does to participants, in *out (a malloc'ed array,
 * NULL when there are none; the caller frees each and the array). Returns
 * how many, or -1 on no memory. */
int config_not_ready(const Config *cfg, char ***out);

/* The first [bracketed] placeholder of an HTML text outside <!-- comments -->
 * (a '[' followed by a letter, closed within 400 characters), copied into
 * out[cap], or 0 when there is none. */
int config_placeholder(const char *html, char *out, size_t cap);

#endif
