/* cv.h: choosing λ by cross-validation (§5.2, Fig. 3).
 *
 * For each of `repeats` random 4:1 splits of the triplets (a triplet and all
 * its responses fall on the same side, so a held-out majority answer is never
 * seen in training), the program is solved along the whole λ grid with warm
 * starts, and the training and validation errors are the FRACTIONS (0..1) of
 * triplets whose majority answer the embedding contradicts (triplets without
 * a strict majority are not scored) -- the one error definition of triad
 * (embedding.h, majority_agreement).  The chosen λ follows `rule`:
 *   CV_RULE_ONE_SE (default)  the largest λ (the simplest embedding) whose mean
 *                             validation error is within one standard error
 *                             (sd / √repeats) of the minimum;
 *   CV_RULE_MIN               the λ of the minimum (the smallest such λ on ties).
 * A choice at either end of the grid is flagged (the optimum may lie outside);
 * solves that ended without a certificate are counted per λ, and λ = 0 solves
 * (a KKT residual, GNMDS_LOCAL) separately.
 */
#ifndef TRIAD_CV_H
#define TRIAD_CV_H

#include <stddef.h>
#include <stdint.h>

#include "gnmds.h"
#include "triplets.h"

typedef enum { CV_RULE_ONE_SE = 0, CV_RULE_MIN = 1 } CvRule;

/* The unit of every error figure, as written into JSON. */
#define CV_ERROR_UNIT "fraction of triplets whose majority answer the embedding contradicts"

typedef struct {
    const double *lambdas; /* grid (borrowed); NULL = 0, 1, ..., 100 (the paper's) */
    int nlambda;
    int repeats;           /* random splits (default 10) */
    double holdout;        /* validation fraction (default 0.2, i.e. 4:1) */
    uint64_t seed;         /* split seed (default 1) */
    double min_variance;   /* the "rank" reported is the dimension holding this (0.99) */
    int threads;           /* splits solved concurrently (default 1) */
    CvRule rule;           /* how the λ is chosen (default CV_RULE_ONE_SE) */
    GnmdsSettings solver;  /* λ is overwritten by the grid */
    /* progress, called after each solve from the calling thread's workers (may be NULL) */
    void (*progress)(void *ctx, int done, int total, double lambda, const GnmdsInfo *info);
    void *progress_ctx;
} CvSettings;

typedef struct {
    int nlambda;
    double *lambda;                 /* nlambda each, owned */
    double *train_mean, *train_sd;  /* error fraction on the training triplets */
    double *val_mean, *val_sd;      /* error fraction on the held-out triplets */
    double *rank_mean;              /* dimension holding min_variance */
    int *uncertified;               /* per λ: solves that hit a limit (no certificate) */
    int *local;                     /* per λ: λ = 0 solves (GNMDS_LOCAL) */
    int best;                       /* index of the chosen λ (by rule) */
    double best_lambda;
    int argmin;                     /* index of the lowest mean validation error */
    double threshold;               /* ONE_SE: val_mean[argmin] + its standard error */
    CvRule rule;
    int at_edge;                    /* -1 / +1: the choice or the minimum is the grid's
                                       smallest / largest λ; 0 inside */
    int repeats;
    int solves, unsolved;           /* solves run; those not certified (limit hit) */
    double seconds;
} CvResult;

CvSettings cv_default_settings(void);

/* Runs the cross-validation on n stimuli and responses t[0..count)
 * (borrowed).  *out is the caller's, free with cv_result_free.  Returns 0 or
 * -1 with *errmsg set (bad input, fewer than 2 triplets on a side, a solver
 * failure). */
int cv_run(int n, const Triplet *t, size_t count, const CvSettings *s, CvResult *out,
           char **errmsg);

void cv_result_free(CvResult *r); /* NULL is fine */

/* Writes the curves as JSON to path.  Returns 0 or -1 with *errmsg set. */
int cv_write_json(const CvResult *r, const char *path, char **errmsg);

/* The rule's name ("one_se", "min") and its parser (-1 if unknown). */
const char *cv_rule_name(CvRule r);
int cv_rule_parse(const char *name);

/* Writes a Fig. 3-style plot (training and validation error ± sd against λ,
 * the chosen λ marked, uncertified λ hollow) with analysis/plot.h, as PNG,
 * SVG or PDF by path's extension.  Returns 0 or -1 with *errmsg set. */
int cv_write_png(const CvResult *r, const char *path, char **errmsg);

#endif
