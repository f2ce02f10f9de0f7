/* match_stats.h: the analysis of an appearance-matching study
 * (paper §7.3, Figs. 9-13, Table 1): matching errors, per-trial summaries,
 * error-over-time curves, and paired tests between interface conditions.
 *
 * Pure C: no HTTP, no SQL. The caller (server/match/match_export.c) loads the trials
 * and their operation logs and supplies the perceptual space through
 * MatchMetricSpace: its box, and optionally a renderer of interpolated images
 * for the image metrics. Every pointer passed in is borrowed; every array
 * that comes back is malloc'ed and the caller's (free with the *_free calls).
 */
#ifndef TRIAD_MATCH_STATS_H
#define TRIAD_MATCH_STATS_H

#include <stdint.h>

/* ---- errors against the target (§7.3 "Matching Errors") ---- */

typedef struct {
    int dims;
    const double *lo, *hi; /* the space's box per axis, for parameter error; NULL = no scaling */
    /* Renders the (gray, linear, values in [0, 1]) image of point x into
     * out[npix]. 0 ok, -1 failure. NULL: no image metrics (they become NAN). */
    int (*render)(void *ctx, const double *x, float *out);
    void *ctx;
    int npix;
} MatchMetricSpace;

typedef struct {
    double space_dist; /* Euclidean distance ‖x − t‖ in the perceptual space */
    double param_mse;  /* mean over axes of ((x_i − t_i) / (hi_i − lo_i))², §7.3's
                          "parameter error" with parameters normalised to the box */
    double image_mse;  /* mean squared pixel difference of the two images */
    double cuberoot;   /* [NDM06] cube-root metric: RMS of I^(1/3) − J^(1/3) per pixel */
} MatchError;

/* Errors of x against target t. target_img (npix, may be NULL) is t's image
 * when the caller has it already (it is rendered otherwise). 0 or -1 + *errmsg. */
int match_error(const MatchMetricSpace *sp, const double *x, const double *t,
                const float *target_img, MatchError *out, char **errmsg);

/* ---- per-trial records and summaries ---- */

typedef enum { MATCH_OP_GRID, MATCH_OP_SLIDER, MATCH_OP_UNDO, MATCH_OP_REDO, MATCH_OP_TYPES } MatchOpType;

/* "grid", "slider", "undo", "redo"; and back (-1 if none). */
const char *match_op_name(MatchOpType t);
int match_op_from_name(const char *s);

typedef struct {
    MatchOpType type;
    double t_ms;          /* since the trial started (server clock) */
    const double *point;  /* the current point after the operation (dims) */
} MatchOpRec;

typedef struct {
    int participant;      /* any id; pairs are formed by it */
    int task;             /* 0.. n_tasks-1 */
    int condition;        /* 1 or 3 (paper numbering) */
    double time_ms;       /* time to completion; < 0 if unfinished */
    const double *start, *target, *final; /* final NULL if unfinished */
    const MatchOpRec *ops;
    int n_ops;
    int rating;           /* 1-5, 0 = none yet */
} MatchTrialRec;

typedef struct {
    MatchError err;       /* final point vs target (NAN fields if unfinished) */
    int n_ops[MATCH_OP_TYPES];
    double grid_share;    /* grid / (grid + slider) operations; NAN if neither */
} MatchTrialStats;

/* Statistics of each trial (out[n], caller's array). 0 or -1 + *errmsg. */
int match_trial_stats(const MatchMetricSpace *sp, const MatchTrialRec *trials, int n,
                      MatchTrialStats *out, char **errmsg);

/* ---- Fig. 11: error over time ---- */

typedef struct {
    double t_s;           /* seconds since the trial started; the start point is at 0 */
    double space_dist;
    double cuberoot;      /* NAN without a renderer */
} MatchCurvePoint;

/* The error curve of one trial: the start point, then the point after each
 * operation. *out (n_ops + 1 entries) is the caller's to free. 0 or -1. */
int match_error_curve(const MatchMetricSpace *sp, const MatchTrialRec *tr, MatchCurvePoint **out,
                      int *n_out, char **errmsg);

/* ---- paired tests between two conditions (Table 1) ---- */

typedef struct {
    int n;                /* pairs with both values finite */
    double mean_a, mean_b, mean_diff; /* mean_diff = mean(a − b) */
    double t, df, p_t;    /* paired t-test, two-sided (= repeated-measures ANOVA with 2 levels) */
    double w_plus;        /* Wilcoxon signed-rank: sum of ranks of positive a − b */
    int n_nonzero;        /* pairs with a ≠ b (zeros are dropped, Wilcoxon's method) */
    double p_w;           /* two-sided p of the signed-rank test */
    int exact;            /* 1: p_w from the exact permutation distribution
                             (conditional on tied ranks), 0: normal approximation */
} MatchPairedTest;

/* Paired tests of a[i] vs b[i], i < n, skipping pairs with a NAN. NAN
 * statistics when fewer than 2 pairs (t) or no non-zero pair (Wilcoxon). */
void match_paired_test(const double *a, const double *b, int n, MatchPairedTest *out);

/* The exact two-sided Wilcoxon signed-rank p (n ≤ MATCH_WILCOXON_EXACT_MAX)
 * or the normal approximation with tie and continuity corrections. d: the
 * non-zero differences. Exposed for the tests. */
#define MATCH_WILCOXON_EXACT_MAX 50
double match_wilcoxon_p(const double *d, int n, double *w_plus, int *exact);

/* Student's t CDF P(T ≤ t) with df degrees of freedom (df > 0). */
double match_t_cdf(double t, double df);

/* ---- the whole study ---- */

enum { MATCH_METRIC_TIME, MATCH_METRIC_SPACE, MATCH_METRIC_PARAM, MATCH_METRIC_MSE,
       MATCH_METRIC_CUBEROOT, MATCH_METRIC_RATING, MATCH_METRIC_GRID_SHARE, MATCH_METRICS };

/* "time_s", "space_dist", "param_mse", "image_mse", "cuberoot", "rating", "grid_share". */
const char *match_metric_name(int metric);

/* The value of metric for one trial (time in seconds; NAN where it has none). */
double match_metric_value(const MatchTrialRec *tr, const MatchTrialStats *st, int metric);

typedef struct {
    int n;
    double mean, sd, se;  /* over the trials with a finite value; NAN if n = 0 (sd, se: n < 2) */
} MatchSummary;

/* Summary of metric over the trials of (task, condition); task -1 = all tasks. */
MatchSummary match_summary(const MatchTrialRec *trials, const MatchTrialStats *st, int n,
                           int task, int condition, int metric);

/* Paired test of metric between conditions ca and cb over participants, for
 * one task (or task -1: each participant's mean over the tasks). */
void match_compare(const MatchTrialRec *trials, const MatchTrialStats *st, int n, int task,
                   int ca, int cb, int metric, MatchPairedTest *out);

#endif
