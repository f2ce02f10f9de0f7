/* match_stats.c: matching errors, trial summaries, error curves and the paired
 * tests of the appearance-matching study (paper §7.3). See match_stats.h and
 * analysis/README.md ("Matching study statistics") for the choice of tests. */
#include "match_stats.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "xstr.h"

static const char *const op_names[MATCH_OP_TYPES] = {"grid", "slider", "undo", "redo"};

const char *match_op_name(MatchOpType t)
{
    return (int)t >= 0 && t < MATCH_OP_TYPES ? op_names[t] : "?";
}

int match_op_from_name(const char *s)
{
    for (int i = 0; s && i < MATCH_OP_TYPES; i++)
        if (!strcmp(s, op_names[i]))
            return i;
    return -1;
}

/* ---- errors ---- */

static int image_errors(const MatchMetricSpace *sp, const double *x, const double *t,
                        const float *timg, MatchError *out, char **errmsg)
{
    int rc = -1;
    float *a = malloc((size_t)sp->npix * sizeof *a), *b = NULL;
    if (!a)
        goto oom;
    if (!timg) {
        if (!(b = malloc((size_t)sp->npix * sizeof *b)))
            goto oom;
        if (sp->render(sp->ctx, t, b) < 0) {
            set_err(errmsg, "cannot render the target image");
            goto cleanup;
        }
        timg = b;
    }
    if (sp->render(sp->ctx, x, a) < 0) {
        set_err(errmsg, "cannot render the result image");
        goto cleanup;
    }
    double se = 0, sc = 0;
    for (int i = 0; i < sp->npix; i++) {
        double u = a[i] < 0 ? 0 : a[i], v = timg[i] < 0 ? 0 : timg[i];
        se += (u - v) * (u - v);
        double c = cbrt(u) - cbrt(v); /* [NDM06]: differences of cube-root intensities */
        sc += c * c;
    }
    out->image_mse = se / sp->npix;
    out->cuberoot = sqrt(sc / sp->npix);
    rc = 0;
    goto cleanup;
oom:
    set_err(errmsg, "out of memory");
cleanup:
    free(a);
    free(b);
    return rc;
}

int match_error(const MatchMetricSpace *sp, const double *x, const double *t,
                const float *target_img, MatchError *out, char **errmsg)
{
    double d2 = 0, p2 = 0;
    for (int i = 0; i < sp->dims; i++) {
        double d = x[i] - t[i];
        d2 += d * d;
        double w = sp->lo && sp->hi ? sp->hi[i] - sp->lo[i] : 1.0;
        double p = w > 0 ? d / w : d;
        p2 += p * p;
    }
    out->space_dist = sqrt(d2);
    out->param_mse = sp->dims > 0 ? p2 / sp->dims : NAN;
    out->image_mse = out->cuberoot = NAN;
    if (sp->render && sp->npix > 0)
        return image_errors(sp, x, t, target_img, out, errmsg);
    return 0;
}

/* ---- trials ---- */

int match_trial_stats(const MatchMetricSpace *sp, const MatchTrialRec *trials, int n,
                      MatchTrialStats *out, char **errmsg)
{
    for (int i = 0; i < n; i++) {
        const MatchTrialRec *tr = &trials[i];
        MatchTrialStats *st = &out[i];
        memset(st, 0, sizeof *st);
        for (int k = 0; k < tr->n_ops; k++)
            if ((int)tr->ops[k].type >= 0 && tr->ops[k].type < MATCH_OP_TYPES)
                st->n_ops[tr->ops[k].type]++;
        int gs = st->n_ops[MATCH_OP_GRID] + st->n_ops[MATCH_OP_SLIDER];
        st->grid_share = gs ? (double)st->n_ops[MATCH_OP_GRID] / gs : NAN;
        if (!tr->final) {
            st->err.space_dist = st->err.param_mse = st->err.image_mse = st->err.cuberoot = NAN;
            continue;
        }
        if (match_error(sp, tr->final, tr->target, NULL, &st->err, errmsg) < 0)
            return -1;
    }
    return 0;
}

int match_error_curve(const MatchMetricSpace *sp, const MatchTrialRec *tr, MatchCurvePoint **out,
                      int *n_out, char **errmsg)
{
    *out = NULL;
    *n_out = 0;
    MatchCurvePoint *c = malloc(((size_t)tr->n_ops + 1) * sizeof *c);
    float *timg = NULL;
    if (!c)
        goto oom;
    int images = sp->render && sp->npix > 0;
    if (images) {
        if (!(timg = malloc((size_t)sp->npix * sizeof *timg)))
            goto oom;
        if (sp->render(sp->ctx, tr->target, timg) < 0) {
            set_err(errmsg, "cannot render the target image");
            goto fail;
        }
    }
    for (int k = 0; k <= tr->n_ops; k++) {
        const double *x = k == 0 ? tr->start : tr->ops[k - 1].point;
        MatchError e;
        if (match_error(sp, x, tr->target, timg, &e, errmsg) < 0)
            goto fail;
        c[k].t_s = k == 0 ? 0 : tr->ops[k - 1].t_ms / 1000.0;
        c[k].space_dist = e.space_dist;
        c[k].cuberoot = e.cuberoot;
    }
    free(timg);
    *out = c;
    *n_out = tr->n_ops + 1;
    return 0;
oom:
    set_err(errmsg, "out of memory");
fail:
    free(c);
    free(timg);
    return -1;
}

/* ---- distributions ---- */

/* Continued fraction of the incomplete beta function (modified Lentz). */
static double betacf(double a, double b, double x)
{
    const double tiny = 1e-300, eps = 1e-15;
    double qab = a + b, qap = a + 1, qam = a - 1, c = 1, d = 1 - qab * x / qap;
    if (fabs(d) < tiny)
        d = tiny;
    d = 1 / d;
    double h = d;
    for (int m = 1; m <= 500; m++) {
        int m2 = 2 * m;
        double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1 + aa * d;
        if (fabs(d) < tiny)
            d = tiny;
        c = 1 + aa / c;
        if (fabs(c) < tiny)
            c = tiny;
        d = 1 / d;
        h *= d * c;
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1 + aa * d;
        if (fabs(d) < tiny)
            d = tiny;
        c = 1 + aa / c;
        if (fabs(c) < tiny)
            c = tiny;
        d = 1 / d;
        double del = d * c;
        h *= del;
        if (fabs(del - 1) < eps)
            break;
    }
    return h;
}

/* The regularized incomplete beta function I_x(a, b). */
static double betai(double a, double b, double x)
{
    if (x <= 0)
        return 0;
    if (x >= 1)
        return 1;
    double lbt = lgamma(a + b) - lgamma(a) - lgamma(b) + a * log(x) + b * log1p(-x);
    if (x < (a + 1) / (a + b + 2))
        return exp(lbt) * betacf(a, b, x) / a;
    return 1 - exp(lbt) * betacf(b, a, 1 - x) / b;
}

double match_t_cdf(double t, double df)
{
    if (isnan(t) || !(df > 0))
        return NAN;
    if (isinf(t))
        return t > 0 ? 1 : 0;
    double tail = 0.5 * betai(df / 2, 0.5, df / (df + t * t)); /* P(T > |t|) */
    return t > 0 ? 1 - tail : tail;
}

static double norm_cdf(double z) { return 0.5 * erfc(-z / sqrt(2.0)); }

typedef struct {
    double v;
    int i;
} Ranked;

static int cmp_ranked(const void *a, const void *b)
{
    double x = ((const Ranked *)a)->v, y = ((const Ranked *)b)->v;
    return x < y ? -1 : x > y;
}

double match_wilcoxon_p(const double *d, int n, double *w_plus, int *exact)
{
    *w_plus = NAN;
    *exact = 0;
    if (n < 1)
        return NAN;
    Ranked *r = malloc((size_t)n * sizeof *r);
    double *rank = malloc((size_t)n * sizeof *rank);
    double p = NAN;
    if (!r || !rank)
        goto cleanup;
    for (int i = 0; i < n; i++)
        r[i] = (Ranked){fabs(d[i]), i};
    qsort(r, (size_t)n, sizeof *r, cmp_ranked);
    double tie_term = 0; /* Σ (t³ − t) over groups of tied |d| */
    for (int i = 0; i < n;) {
        int j = i;
        while (j + 1 < n && r[j + 1].v == r[i].v)
            j++;
        double avg = (i + j) / 2.0 + 1; /* ranks are 1-based */
        for (int k = i; k <= j; k++)
            rank[r[k].i] = avg;
        double t = j - i + 1;
        tie_term += t * t * t - t;
        i = j + 1;
    }
    double wp = 0;
    for (int i = 0; i < n; i++)
        if (d[i] > 0)
            wp += rank[i];
    *w_plus = wp;
    if (n <= MATCH_WILCOXON_EXACT_MAX) {
        /* Under H0 each sign is ± with probability 1/2 independently: the
         * distribution of W+ is that of a random subset sum of the ranks.
         * Doubled ranks are integers (ties give halves), so count subsets by
         * their doubled sum. */
        int total = 0;
        for (int i = 0; i < n; i++)
            total += (int)llround(2 * rank[i]);
        double *cnt = calloc((size_t)total + 1, sizeof *cnt);
        if (!cnt)
            goto cleanup;
        cnt[0] = 1;
        int reach = 0;
        for (int i = 0; i < n; i++) {
            int w = (int)llround(2 * rank[i]);
            for (int s = reach; s >= 0; s--)
                if (cnt[s] != 0)
                    cnt[s + w] += cnt[s];
            reach += w;
        }
        int w2 = (int)llround(2 * wp);
        double lo = 0, hi = 0, all = ldexp(1.0, n);
        for (int s = 0; s <= total; s++) {
            if (s <= w2)
                lo += cnt[s];
            if (s >= w2)
                hi += cnt[s];
        }
        free(cnt);
        p = 2 * fmin(lo, hi) / all;
        *exact = 1;
    } else {
        double mean = n * (n + 1) / 4.0;
        double var = n * (n + 1) * (2.0 * n + 1) / 24.0 - tie_term / 48.0;
        double dev = fabs(wp - mean) - 0.5; /* continuity correction */
        p = var > 0 ? 2 * (1 - norm_cdf((dev < 0 ? 0 : dev) / sqrt(var))) : 1;
    }
    if (p > 1)
        p = 1;
cleanup:
    free(r);
    free(rank);
    return p;
}

void match_paired_test(const double *a, const double *b, int n, MatchPairedTest *out)
{
    memset(out, 0, sizeof *out);
    out->mean_a = out->mean_b = out->mean_diff = out->t = out->df = out->p_t = NAN;
    out->w_plus = out->p_w = NAN;
    double *d = malloc(((size_t)n + 1) * sizeof *d);
    if (!d)
        return;
    double sa = 0, sb = 0, sd = 0;
    int m = 0;
    for (int i = 0; i < n; i++)
        if (isfinite(a[i]) && isfinite(b[i])) {
            sa += a[i];
            sb += b[i];
            d[m++] = a[i] - b[i];
            sd += a[i] - b[i];
        }
    out->n = m;
    if (m > 0) {
        out->mean_a = sa / m;
        out->mean_b = sb / m;
        out->mean_diff = sd / m;
    }
    if (m >= 2) {
        double ss = 0;
        for (int i = 0; i < m; i++)
            ss += (d[i] - out->mean_diff) * (d[i] - out->mean_diff);
        double sdev = sqrt(ss / (m - 1));
        out->df = m - 1;
        if (sdev > 0) {
            out->t = out->mean_diff / (sdev / sqrt((double)m));
            out->p_t = 2 * match_t_cdf(-fabs(out->t), out->df);
        } else {
            out->t = out->mean_diff == 0 ? 0 : copysign(INFINITY, out->mean_diff);
            out->p_t = out->mean_diff == 0 ? 1 : 0;
        }
    }
    int k = 0;
    for (int i = 0; i < m; i++)
        if (d[i] != 0)
            d[k++] = d[i];
    out->n_nonzero = k;
    if (k > 0)
        out->p_w = match_wilcoxon_p(d, k, &out->w_plus, &out->exact);
    else if (m > 0) {
        out->w_plus = 0;
        out->p_w = 1;
        out->exact = 1;
    }
    free(d);
}

/* ---- study summaries ---- */

static const char *const metric_names[MATCH_METRICS] = {
    "time_s", "space_dist", "param_mse", "image_mse", "cuberoot", "rating", "grid_share"};

const char *match_metric_name(int metric)
{
    return metric >= 0 && metric < MATCH_METRICS ? metric_names[metric] : "?";
}

double match_metric_value(const MatchTrialRec *tr, const MatchTrialStats *st, int metric)
{
    switch (metric) {
    case MATCH_METRIC_TIME:
        return tr->final && tr->time_ms >= 0 ? tr->time_ms / 1000.0 : NAN;
    case MATCH_METRIC_SPACE:
        return st->err.space_dist;
    case MATCH_METRIC_PARAM:
        return st->err.param_mse;
    case MATCH_METRIC_MSE:
        return st->err.image_mse;
    case MATCH_METRIC_CUBEROOT:
        return st->err.cuberoot;
    case MATCH_METRIC_RATING:
        return tr->rating >= 1 ? tr->rating : NAN;
    case MATCH_METRIC_GRID_SHARE:
        return st->grid_share;
    }
    return NAN;
}

MatchSummary match_summary(const MatchTrialRec *trials, const MatchTrialStats *st, int n,
                           int task, int condition, int metric)
{
    MatchSummary s = {0, NAN, NAN, NAN};
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; i++) {
        if ((task >= 0 && trials[i].task != task) || trials[i].condition != condition)
            continue;
        double v = match_metric_value(&trials[i], &st[i], metric);
        if (!isfinite(v))
            continue;
        s.n++;
        sum += v;
    }
    if (s.n == 0)
        return s;
    s.mean = sum / s.n;
    for (int i = 0; i < n; i++) {
        if ((task >= 0 && trials[i].task != task) || trials[i].condition != condition)
            continue;
        double v = match_metric_value(&trials[i], &st[i], metric);
        if (isfinite(v))
            sum2 += (v - s.mean) * (v - s.mean);
    }
    if (s.n >= 2) {
        s.sd = sqrt(sum2 / (s.n - 1));
        s.se = s.sd / sqrt((double)s.n);
    }
    return s;
}

/* Mean of metric over a participant's trials of (task or all, condition). */
static double participant_value(const MatchTrialRec *trials, const MatchTrialStats *st, int n,
                                int participant, int task, int condition, int metric)
{
    double sum = 0;
    int k = 0;
    for (int i = 0; i < n; i++) {
        if (trials[i].participant != participant || trials[i].condition != condition ||
            (task >= 0 && trials[i].task != task))
            continue;
        double v = match_metric_value(&trials[i], &st[i], metric);
        if (isfinite(v)) {
            sum += v;
            k++;
        }
    }
    return k ? sum / k : NAN;
}

void match_compare(const MatchTrialRec *trials, const MatchTrialStats *st, int n, int task,
                   int ca, int cb, int metric, MatchPairedTest *out)
{
    int *ids = malloc(((size_t)n + 1) * sizeof *ids), m = 0;
    double *a = malloc(((size_t)n + 1) * sizeof *a), *b = malloc(((size_t)n + 1) * sizeof *b);
    if (!ids || !a || !b) {
        match_paired_test(NULL, NULL, 0, out);
        goto cleanup;
    }
    for (int i = 0; i < n; i++) {
        int seen = 0;
        for (int j = 0; j < m && !seen; j++)
            seen = ids[j] == trials[i].participant;
        if (!seen)
            ids[m++] = trials[i].participant;
    }
    for (int j = 0; j < m; j++) {
        a[j] = participant_value(trials, st, n, ids[j], task, ca, metric);
        b[j] = participant_value(trials, st, n, ids[j], task, cb, metric);
    }
    match_paired_test(a, b, m, out);
cleanup:
    free(ids);
    free(a);
    free(b);
}
