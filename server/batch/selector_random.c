/* selector_random.c: the random selector (see selector_random.h). */
#include "selector_random.h"

#include "selector_adaptive.h"

int selector_random_create(const Config *cfg, Selector *sel, char **errmsg)
{
    return selector_adaptive_setup(cfg, SELECTOR_PICK_RANDOM, sel, errmsg);
}
