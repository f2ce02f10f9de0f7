/* config_warn.c: warnings about config sizes that cannot work well (see config_warn.h). */
#include "config_warn.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

typedef struct {
    char **v;
    int n, cap, oom;
} List;

static void add(List *l, char *msg)
{
    if (!msg) {
        l->oom = 1;
        return;
    }
    if (l->n == l->cap) {
        int cap = l->cap ? 2 * l->cap : 8;
        char **nv = realloc(l->v, (size_t)cap * sizeof *nv);
        if (!nv) {
            free(msg);
            l->oom = 1;
            return;
        }
        l->v = nv;
        l->cap = cap;
    }
    l->v[l->n++] = msg;
}

int config_warnings(const Config *cfg, char ***out)
{
    const ProtocolConfig *p = &cfg->protocol;
    const SamplingConfig *s = &cfg->sampling;
    List l = {0};
    *out = NULL;
    if (cfg->matching) /* a matching study samples no triplets */
        return 0;
    int64_t n = cfg->n_stimuli, all = n * (n - 1) * (n - 2) / 6;
    int adaptive = s->selector && !strcmp(s->selector, "adaptive");
    *out = NULL;
    if ((int64_t)s->batch_size * s->max_iterations > all)
        add(&l, xasprintf("sampling: %d batches of batch_size %d ask %lld triplets, but %d stimuli "
                          "have only %lld: from batch %lld on, batches repeat triplets%s",
                          s->max_iterations, s->batch_size,
                          (long long)s->batch_size * s->max_iterations, cfg->n_stimuli,
                          (long long)all, (long long)(all / s->batch_size + 1),
                          adaptive ? " (the adaptive selector re-asks the uncertain ones)"
                                   : " (drawn uniformly)"));
    if (p->test_trials * 2 > s->batch_size)
        add(&l, xasprintf("protocol.test_trials %d is more than half of sampling.batch_size %d: "
                          "each participant sees most of the batch, and sessions under way when "
                          "it completes add many responses beyond responses_per_triplet",
                          p->test_trials, s->batch_size));
    if (p->validation_trials > 0 && p->validation_min_consistency > 0 &&
        (double)(p->validation_trials - 1) / p->validation_trials <
            p->validation_min_consistency - 1e-12)
        add(&l, xasprintf("protocol: with validation_trials %d and validation_min_consistency "
                          "%.2f, one inconsistent repeat rejects the session; honest workers "
                          "answer a close call differently now and then",
                          p->validation_trials, p->validation_min_consistency));
    if (p->training_trials > 0 && p->training_max_errors >= p->training_trials)
        add(&l, xasprintf("protocol.training_max_errors %d >= training_trials %d: training "
                          "rejects nobody", p->training_max_errors, p->training_trials));
    if (adaptive && s->max_iterations < 2)
        add(&l, xasprintf("sampling.max_iterations %d: the adaptive selector never chooses a "
                          "batch (batch 1 is always random)", s->max_iterations));
    if (adaptive && s->min_mean_info_gain >= log2(3.0))
        add(&l, xasprintf("sampling.min_mean_info_gain %g bits is at least log2(3) = 1.585, the "
                          "most a triplet can carry: the experiment stops after batch 1",
                          s->min_mean_info_gain));
    if ((int64_t)s->batch_size * s->responses_per_triplet < 2 * (int64_t)cfg->n_stimuli)
        add(&l, xasprintf("sampling: a batch yields %lld responses (batch_size %d x "
                          "responses_per_triplet %d), fewer than 2 per stimulus (%d): the fits "
                          "between batches have little to go on",
                          (long long)s->batch_size * s->responses_per_triplet, s->batch_size,
                          s->responses_per_triplet, cfg->n_stimuli));
    if (l.oom) {
        for (int i = 0; i < l.n; i++)
            free(l.v[i]);
        free(l.v);
        return -1;
    }
    *out = l.v;
    return l.n;
}
