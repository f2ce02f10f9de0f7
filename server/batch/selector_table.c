/* selector_table.c: the selectors by name (see selector_table.h). */
#include "selector_table.h"

#include <stdlib.h>
#include <string.h>

#include "selector_adaptive.h"
#include "selector_random.h"
#include "util.h"

typedef struct {
    const char *name;
    SelectorFactory create;
} SelectorRow;

/* One row per selector. */
static const SelectorRow selector_table[] = {
    {"random", selector_random_create},
    {"adaptive", selector_adaptive_create},
};

int selector_create(const char *name, const Config *cfg, Selector *sel, char **errmsg)
{
    memset(sel, 0, sizeof *sel);
    for (size_t i = 0; i < sizeof selector_table / sizeof selector_table[0]; i++)
        if (!strcmp(selector_table[i].name, name))
            return selector_table[i].create(cfg, sel, errmsg);
    char list[256] = "";
    for (size_t i = 0; i < sizeof selector_table / sizeof selector_table[0]; i++) {
        if (i)
            strncat(list, ", ", sizeof list - strlen(list) - 1);
        strncat(list, selector_table[i].name, sizeof list - strlen(list) - 1);
    }
    set_err(errmsg, "sampling.selector: '%s' is not available in this build (available: %s)", name,
            list);
    return -1;
}

