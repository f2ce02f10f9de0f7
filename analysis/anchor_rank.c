/* anchor_rank.c: the validation anchors' ranking by the newest fit (see
 * anchor_rank.h). */
#include "anchor_rank.h"

#include <stdlib.h>

#include "xstr.h"

void anchor_probs(const RespModel *m, const double *K, int n, const int t[3], double p[3])
{
#define D(i, j) (K[(size_t)(i) * n + (i)] + K[(size_t)(j) * n + (j)] - 2 * K[(size_t)(i) * n + (j)])
    resp_probs3(m, D(t[0], t[1]), D(t[0], t[2]), D(t[1], t[2]), p);
#undef D
}

double anchor_consistency(const RespModel *m, const double *K, int n, const int t[3])
{
    double p[3];
    anchor_probs(m, K, n, t, p);
    return p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
}

typedef struct {
    double cons;
    size_t pos;
} Ranked;

static int by_consistency(const void *x, const void *y)
{
    const Ranked *a = x, *b = y;
    if (a->cons != b->cons)
        return a->cons > b->cons ? -1 : 1;
    return a->pos < b->pos ? -1 : a->pos > b->pos; /* deterministic ties */
}

long anchor_rank(const RespModel *m, const double *K, int n, const int *abc, size_t count,
                 int min_keep, size_t *order, char **errmsg)
{
    Ranked *r = malloc((count ? count : 1) * sizeof *r);
    if (!r) {
        put_err(errmsg, "anchor ranking: out of memory");
        return -1;
    }
    for (size_t q = 0; q < count; q++) {
        r[q].cons = anchor_consistency(m, K, n, abc + 3 * q);
        r[q].pos = q;
    }
    qsort(r, count, sizeof *r, by_consistency);
    for (size_t q = 0; q < count; q++)
        order[q] = r[q].pos;
    free(r);
    size_t keep = (size_t)(ANCHOR_SHARE * (double)count + 0.5);
    if (min_keep > 0 && keep < (size_t)min_keep)
        keep = (size_t)min_keep;
    return (long)(keep < count ? keep : count);
}
