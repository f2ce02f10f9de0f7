/* selector_random.c: the random selector (see selector_random.h). */
#include "selector_random.h"

#include <stdlib.h>
#include <string.h>

#include "triplet_draw.h"
#include "util.h"

static int random_next(void *ctx, const SelectorInput *in, SelectorOutput *out, char **errmsg)
{
    (void)ctx;
    memset(out, 0, sizeof *out);
    out->triplets = malloc(((size_t)in->batch_size + 1) * sizeof *out->triplets);
    if (!out->triplets) {
        set_err(errmsg, "random selector: out of memory");
        return -1;
    }
    int n = triplets_draw(in->seed, in->n_stimuli, in->batch_size, in->asked, in->n_asked,
                          out->triplets);
    if (n <= 0) {
        selector_output_clear(out);
        set_err(errmsg, "random selector: cannot draw triplets");
        return -1;
    }
    out->n = n;
    return 0;
}

int selector_random_create(const Config *cfg, Selector *sel, char **errmsg)
{
    (void)cfg;
    (void)errmsg;
    sel->name = "random";
    sel->ctx = NULL;
    sel->next_batch = random_next;
    sel->destroy = NULL;
    return 0;
}
