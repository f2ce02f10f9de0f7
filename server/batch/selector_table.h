/* selector_table.h: the selectors by name (sampling.selector). */
#ifndef TRIAD_SELECTOR_TABLE_H
#define TRIAD_SELECTOR_TABLE_H

#include "selector.h"

/* Finds the selector called name in the table and constructs it. Returns 0,
 * or -1 with *errmsg listing the available ones. */
int selector_create(const char *name, const Config *cfg, Selector *sel, char **errmsg);

#endif
