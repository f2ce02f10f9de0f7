/* selector.c: what every selector shares (see selector.h). */
#include "selector.h"

#include <stdlib.h>
#include <string.h>

void selector_destroy(Selector *sel)
{
    if (sel && sel->destroy)
        sel->destroy(sel->ctx);
    if (sel)
        memset(sel, 0, sizeof *sel);
}

void selector_output_clear(SelectorOutput *out)
{
    free(out->triplets);
    free(out->score);
    free(out->metrics_json);
    free(out->fallback);
    memset(out, 0, sizeof *out);
}

