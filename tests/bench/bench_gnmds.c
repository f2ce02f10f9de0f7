/* bench_gnmds.c: figures for the solver's targets (analysis/README.md) (printed, never pass/fail).
 *
 *   (a) synthetic at paper size: N = 39, 6000 triplets x 5 responses from a
 *       planted 4-D embedding with noise, λ = 26; CSDP on the same program
 *       when it fits in memory (TRIAD_BENCH_CSDP_FULL=1), else on a 600-triplet
 *       subset, both timed;
 *   (b) MERL: ../shared/data/merl100/answers_train.json (or $TRIAD_SHARED/...),
 *       N = 100, 22,801 triplets, 92,892 votes; λ picked by the paper's CV
 *       (10 splits 4:1, grid 0..100 step 5, or TRIAD_BENCH_MERL_GRID=lo:step:hi),
 *       then majority agreement on answers_test.json;
 *   (c) the full λ sweep at paper size: 101 λ x 10 folds with warm starts.
 * Environment: TRIAD_BENCH_THREADS (default 2) for the CVs of (b) and (c); TRIAD_BENCH_SKIP_SWEEP=1
 * skips (c).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "cv.h"
#include "embedding.h"
#include "gnmds.h"
#include "responses_io.h"
#include "sdpa.h"
#include "../synth.h"
#include "bench_clock.h"

static void solve_once(const char *name, int n, const Triplet *t, size_t m, double lambda,
                       GnmdsInfo *info)
{
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = lambda;
    char *err = NULL;
    double c0 = cpu_s();
    GnmdsSolver *g = gnmds_init(n, t, m, &s, &err);
    if (!g || gnmds_solve(g, NULL, NULL, info, &err) != 0) {
        printf("%s: solver error: %s\n", name, err);
        free(err);
        gnmds_finish(g);
        return;
    }
    printf("%s: ours %.3f s wall, %.3f s CPU incl. setup  (%s, gap %.2e, %d iterations, "
           "%d CG steps, objective %.8g)\n", name, info->seconds, cpu_s() - c0,
           gnmds_status_name(info->status), info->gap, info->iterations, info->cg_iterations,
           info->objective);
    gnmds_finish(g);
}

static void versus_csdp(const char *name, int n, const Triplet *t, size_t m, double lambda)
{
    GnmdsInfo info;
    solve_once(name, n, t, m, lambda, &info);
    if (access("/usr/bin/csdp", X_OK) != 0) {
        printf("%s: csdp not installed (Debian coinor-csdp): no reference time\n", name);
        return;
    }
    CsdpResult cr;
    char *err = NULL;
    if (csdp_solve("/usr/bin/csdp", n, t, m, lambda, NULL, &cr, &err) != 0) {
        printf("%s: csdp failed: %s\n", name, err);
        free(err);
        return;
    }
    printf("%s: csdp %.3f s (exit %d, objective %.8g)  ratio csdp/ours %.1fx  "
           "objectives differ by %.2e relative\n",
           name, cr.seconds, cr.exit_code, cr.objective, cr.seconds / info.seconds,
           (info.objective - cr.objective) / cr.objective);
}

static void bench_synthetic(void)
{
    int n = 39;
    size_t T = 6000;
    double X[39 * 4];
    Triplet *t = malloc(T * 5 * sizeof(Triplet));
    size_t m = synth_responses(2021, n, 4, T, 5, 0.1, X, t);
    printf("(a) synthetic: N = %d, %zu triplets x 5 = %zu responses, planted 4-D, noise 0.1, "
           "lambda 26\n", n, T, m);
    GnmdsInfo info;
    double t0 = now_s();
    solve_once("(a)", n, t, m, 26, &info);
    printf("(a) wall time including setup %.3f s (target 0.3 s; the paper: ~200 s with SeDuMi)\n",
           now_s() - t0);
    if (getenv("TRIAD_BENCH_CSDP_FULL")) {
        versus_csdp("(a) full instance", n, t, m, 26);
    } else {
        /* The full instance has ~15k constraints: CSDP's dense Schur complement
         * alone would need ~2 GB and a long run, so compare on a subset. */
        size_t sub = 600 * 5;
        printf("(a) CSDP on the first 600 triplets x 5 (set TRIAD_BENCH_CSDP_FULL=1 for all):\n");
        versus_csdp("(a) subset", n, t, sub, 26);
    }
    free(t);
}

static const char *shared_dir(char *buf, size_t cap)
{
    const char *env = getenv("TRIAD_SHARED");
    const char *cands[3] = {NULL, "../shared", "../../shared"};
    if (env) {
        snprintf(buf, cap, "%s/data/merl100/answers_train.json", env);
        if (access(buf, R_OK) == 0) {
            snprintf(buf, cap, "%s/data/merl100", env);
            return buf;
        }
    }
    for (int q = 1; q < 3; q++) {
        snprintf(buf, cap, "%s/data/merl100/answers_train.json", cands[q]);
        if (access(buf, R_OK) == 0) {
            snprintf(buf, cap, "%s/data/merl100", cands[q]);
            return buf;
        }
    }
    return NULL;
}

static void merl_progress(void *ctx, int done, int total, double lambda, const GnmdsInfo *info)
{
    (void)ctx;
    (void)info;
    if (done % 50 == 0 || done == total)
        fprintf(stderr, "(b) %d/%d solves (last lambda %g)\n", done, total, lambda);
}

static void bench_merl(void)
{
    char dir[1024], train[1100], test[1100];
    if (!shared_dir(dir, sizeof dir)) {
        printf("(b) MERL data not found (../shared/data/merl100 or $TRIAD_SHARED): skipped\n");
        return;
    }
    snprintf(train, sizeof train, "%s/answers_train.json", dir);
    snprintf(test, sizeof test, "%s/answers_test.json", dir);
    ResponseSet tr, te;
    char *err = NULL;
    if (responses_read(train, RESP_MERL, NULL, 0, &tr, &err) != 0 ||
        responses_read(test, RESP_MERL, NULL, 0, &te, &err) != 0) {
        printf("(b) cannot read MERL data: %s\n", err);
        free(err);
        return;
    }
    printf("(b) MERL: N = %d, %.0f votes in %zu distinct classic records\n", tr.n, tr.responses,
           tr.count);
    GnmdsInfo info;
    solve_once("(b) lambda 26", tr.n, tr.t, tr.count, 26, &info);
    printf("(b) target 1.5 s; CSDP not run: %zu constraints make its dense Schur complement "
           "~%.0f GB\n", tr.count, 8.0 * (double)tr.count * tr.count / 1e9);
    /* λ by the paper's cross-validation on the training file (§5.2): 10 random
     * 4:1 splits, warm-started λ paths; the grid is 0..100 step 5 (the paper: step 1) unless
     * TRIAD_BENCH_MERL_GRID="lo:step:hi" says otherwise. */
    double lo = 0, step = 5, hi = 100;
    const char *ge = getenv("TRIAD_BENCH_MERL_GRID");
    if (ge && (sscanf(ge, "%lf:%lf:%lf", &lo, &step, &hi) != 3 || !(step > 0) || hi < lo)) {
        printf("(b) bad TRIAD_BENCH_MERL_GRID %s (want lo:step:hi)\n", ge);
        goto done;
    }
    int ng = (int)((hi - lo) / step + 1e-9) + 1;
    double *grid = malloc((size_t)ng * sizeof(double));
    for (int q = 0; q < ng; q++)
        grid[q] = lo + q * step;
    CvSettings cs = cv_default_settings(); /* 10 repeats, 4:1 */
    cs.lambdas = grid;
    cs.nlambda = ng;
    cs.threads = getenv("TRIAD_BENCH_THREADS") ? atoi(getenv("TRIAD_BENCH_THREADS")) : 2;
    if (cs.threads < 1)
        cs.threads = 1;
    cs.progress = merl_progress;
    CvResult r;
    double t0 = now_s(), c0 = cpu_s();
    int cvrc = cv_run(tr.n, tr.t, tr.count, &cs, &r, &err);
    free(grid);
    if (cvrc != 0) {
        printf("(b) cv failed: %s\n", err);
        free(err);
        goto done;
    }
    printf("(b) CV over lambda = %g..%g step %g (%d values) x %d splits 4:1, %d threads: %.1f s "
           "wall, %.1f s CPU, %d solves, %d uncertified; one-SE rule: lambda %g (validation "
           "error %.4f +- %.4f, training %.4f); lowest validation error: lambda %g (%.4f, "
           "threshold %.4f)%s\n", lo, hi, step, ng, r.repeats, cs.threads, now_s() - t0,
           cpu_s() - c0, r.solves, r.unsolved, r.best_lambda, r.val_mean[r.best],
           r.val_sd[r.best], r.train_mean[r.best], r.lambda[r.argmin], r.val_mean[r.argmin],
           r.threshold, r.at_edge ? " (at the grid's edge)" : "");
    /* held-out agreement at both choices */
    double pick[2] = {r.best_lambda, r.lambda[r.argmin]};
    const char *why[2] = {"one-SE", "argmin"};
    for (int c = 0; c < (pick[0] == pick[1] ? 1 : 2); c++) {
        GnmdsSettings s = gnmds_default_settings();
        s.lambda = pick[c];
        GnmdsSolver *g = gnmds_init(tr.n, tr.t, tr.count, &s, &err);
        double *K = malloc((size_t)tr.n * tr.n * sizeof(double));
        Embedding e;
        MajorityResult mr;
        if (g && gnmds_solve(g, NULL, K, &info, &err) == 0 &&
            embedding_from_gram(tr.n, K, 0, 0.99, &e, &err) == 0 &&
            majority_agreement(tr.n, e.d, e.X, te.t, te.count, &mr, &err) == 0) {
            size_t scored = mr.triplets - mr.ties;
            printf("(b) answers_test.json at the %s lambda %g (%d dims hold 99%%): majority "
                   "agreement %.2f%% of %zu triplets with a strict majority (%zu ties not "
                   "scored; %.2f%% of all %zu); target 84%%, Lagunas et al. 81.99%%\n", why[c],
                   pick[c], e.d, 100 * mr.agreement, scored, mr.ties,
                   100.0 * mr.agree / mr.triplets, mr.triplets);
            embedding_free(&e);
        } else {
            printf("(b) final fit failed: %s\n", err);
            free(err);
            err = NULL;
        }
        free(K);
        gnmds_finish(g);
    }
    cv_result_free(&r);
done:
    responses_free(&tr);
    responses_free(&te);
}

static void sweep_progress(void *ctx, int done, int total, double lambda, const GnmdsInfo *info)
{
    (void)ctx;
    (void)info;
    if (done % 101 == 0 || done == total)
        fprintf(stderr, "(c) %d/%d solves (last lambda %g)\n", done, total, lambda);
}

static void bench_sweep(void)
{
    if (getenv("TRIAD_BENCH_SKIP_SWEEP")) {
        printf("(c) skipped (TRIAD_BENCH_SKIP_SWEEP)\n");
        return;
    }
    int n = 39;
    size_t T = 6000;
    double X[39 * 4];
    Triplet *t = malloc(T * 5 * sizeof(Triplet));
    size_t m = synth_responses(2021, n, 4, T, 5, 0.1, X, t);
    CvSettings cs = cv_default_settings(); /* 0..100 step 1, 10 repeats, 4:1 */
    cs.threads = getenv("TRIAD_BENCH_THREADS") ? atoi(getenv("TRIAD_BENCH_THREADS")) : 2;
    if (cs.threads < 1)
        cs.threads = 1;
    cs.progress = sweep_progress;
    CvResult r;
    char *err = NULL;
    printf("(c) full sweep: 101 lambda x 10 splits on instance (a), warm starts, %d threads\n",
           cs.threads);
    fflush(stdout);
    double c0 = cpu_s();
    if (cv_run(n, t, m, &cs, &r, &err) != 0) {
        printf("(c) failed: %s\n", err);
        free(err);
    } else {
        printf("(c) %d solves in %.1f s wall, %.1f s CPU (%.3f s wall each), %d not certified; "
               "one-SE lambda %g (argmin %g), validation error %.4f +- %.4f, training %.4f, "
               "rank %.1f (target 60 s)\n", r.solves, r.seconds, cpu_s() - c0,
               r.seconds / r.solves, r.unsolved, r.best_lambda, r.lambda[r.argmin],
               r.val_mean[r.best], r.val_sd[r.best], r.train_mean[r.best], r.rank_mean[r.best]);
        cv_result_free(&r);
    }
    free(t);
}

int main(void)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    bench_synthetic();
    printf("peak RSS so far %ld MB\n", peak_rss_mb());
    bench_merl();
    printf("peak RSS so far %ld MB\n", peak_rss_mb());
    bench_sweep();
    printf("peak RSS %ld MB (this process; csdp runs as a child)\n", peak_rss_mb());
    return 0;
}
