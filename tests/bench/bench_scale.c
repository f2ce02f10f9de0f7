/* bench_scale.c: how the certified solve grows with responses M and stimuli N
 *.  Printed figures, never pass/fail.
 *
 * Instances: a planted 4-D embedding of N points (standard normal), M
 * responses to uniformly random triplets (repeats allowed, so identical
 * responses merge into weights), each choosing the closest pair after
 * Gaussian noise of 0.1 x the mean squared distance (tests/synth.h's model).
 * Every solve runs to the certified gap 1e-4 (or the iteration limit).
 *
 *   default: the growth over M at N = 100, λ = 26 (10k, 100k, 1M responses),
 *            and over N at 100k responses (N = 100, 200, 400), then the CPU
 *            time of the dense kernels (dsyevr, Cholesky) at N = 100, 400, 1000
 *   TRIAD_BENCH_SCALE="N:M:LAMBDA,..."   other instances, e.g. 1000:1000000:26
 *   TRIAD_BENCH_SCALE_PRESOLVE="F:TOL"    start each solve from a subsample's solution (presolve)
 *   TRIAD_BENCH_SCALE_REPEAT=R            R solves in a row from the kept iterate (checkpoints)
 * CPU time is the process's (all threads), RSS the peak so far.
 */
#include <cblas.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "eig_partial.h"
#include "gnmds.h"
#include "lapack.h"
#include "../synth.h"
#include "bench_clock.h"

/* M random-triplet responses on a planted 4-D embedding of n points. */
static Triplet *make_instance(uint64_t seed, int n, size_t m)
{
    SynthRng r = {seed};
    int d = 4;
    double *X = malloc((size_t)n * d * sizeof(double));
    Triplet *t = malloc(m * sizeof(Triplet));
    if (!X || !t) {
        free(X);
        free(t);
        return NULL;
    }
    for (int q = 0; q < n * d; q++)
        X[q] = synth_normal(&r);
    double mean = 0;
    for (int a = 0; a < n; a++)
        for (int b = 0; b < a; b++)
            mean += synth_d2(X, d, a, b);
    mean /= 0.5 * n * (n - 1);
    for (size_t q = 0; q < m; q++) {
        int a, b, c;
        do {
            a = (int)(synth_next(&r) % (uint64_t)n);
            b = (int)(synth_next(&r) % (uint64_t)n);
            c = (int)(synth_next(&r) % (uint64_t)n);
        } while (a == b || a == c || b == c);
        double e1 = synth_d2(X, d, a, b) + 0.1 * mean * synth_normal(&r);
        double e2 = synth_d2(X, d, a, c) + 0.1 * mean * synth_normal(&r);
        double e3 = synth_d2(X, d, b, c) + 0.1 * mean * synth_normal(&r);
        Triplet x = {a, b, c, TRIPLET_ODD, 1.0};
        if (e2 < e1 && e2 <= e3)
            x = (Triplet){a, c, b, TRIPLET_ODD, 1.0};
        else if (e3 < e1 && e3 < e2)
            x = (Triplet){b, c, a, TRIPLET_ODD, 1.0};
        t[q] = x;
    }
    free(X);
    return t;
}

/* CPU seconds of the two dense n x n kernels an ADMM step and a certificate
 * check need: the PSD projection (dsyevr, every iteration) and a Cholesky
 * factorisation (what a θ ≥ μ(α) test would cost). */
static void kernels(int n)
{
    double *a = malloc((size_t)n * n * sizeof(double)), *ev = malloc((size_t)n * sizeof(double));
    double *vec = malloc((size_t)n * n * sizeof(double));
    EigWork *w = eig_work_new(n);
    EigPartial *p = NULL;
    if (!a || !ev || !vec || !w)
        goto done;
    SynthRng r = {7};
    for (int j = 0; j < n; j++)
        for (int i = 0; i <= j; i++)
            a[(size_t)j * n + i] = a[(size_t)i * n + j] = synth_normal(&r) + (i == j ? 2.0 * n : 0);
    p = eigp_new(n, 2 * 64 + 40);
    if (!p)
        goto done;
    double c0 = cpu_s();
    eig_sym(w, a, ev, vec);
    double c1 = cpu_s();
    double th, res[16];
    int got = eigp_top(p, a, 16, 0, 1e-8, ev, vec, res);
    double c2 = cpu_s();
    eigp_max_bound(p, a, got > 0 ? ev[got - 1] : 0, got > 0 ? res[got - 1] : 0, -INFINITY, &th);
    double c3 = cpu_s();
    chol_factor(n, a);
    double c4 = cpu_s();
    /* the Z-step's projection, dsyevr and staged, on a matrix with about a
     * quarter of its eigenvalues positive (as the 1M iterate at N = 1,000) */
    for (int j = 0; j < n; j++)
        for (int i = 0; i <= j; i++)
            a[(size_t)j * n + i] = a[(size_t)i * n + j] =
                synth_normal(&r) - (i == j ? 0.85 * sqrt((double)n) : 0.0);
    memcpy(vec, a, (size_t)n * n * sizeof(double));
    double c5 = cpu_s();
    psd_project(w, vec);
    double c6 = cpu_s();
    int pos = psd_reduce(w, a);
    for (int q = 0; q < PSD_PARTS; q++)
        psd_part(w, a, q, PSD_PARTS);
    psd_assemble(w, a);
    double c7 = cpu_s();
    printf("N = %5d: dsyevr %.3f s CPU, Cholesky %.3f s, Lanczos top 16 %.3f s and its proof "
           "%.3f s; projection with %d of %d eigenvalues positive: dsyevr %.3f s, staged "
           "%.3f s\n", n, c1 - c0, c4 - c3, c2 - c1, c3 - c2, pos, n, c6 - c5, c7 - c6);
done:
    eigp_free(p);
    eig_work_free(w);
    free(a);
    free(ev);
    free(vec);
}

/* TRIAD_BENCH_SCALE_PRESOLVE="F:TOL": a start for the full solve from the first
 * F·m responses (a uniform subsample: the responses are in random order) at
 * weight 1/F, solved to the gap TOL with the same settings; its K is the full
 * solve's warm_K (the public API's start: primal only).  Prints the presolve's
 * figures; returns the n x n start (the caller frees it) or NULL. */
static double *presolve(int n, const Triplet *t, size_t m, const GnmdsSettings *set)
{
    const char *spec = getenv("TRIAD_BENCH_SCALE_PRESOLVE");
    double f, tol;
    if (!spec || sscanf(spec, "%lf:%lf", &f, &tol) != 2 || !(f > 0 && f < 1) || !(tol > 0 && tol < 1))
        return NULL;
    size_t ms = (size_t)(f * (double)m);
    Triplet *ts = malloc((ms ? ms : 1) * sizeof(Triplet));
    double *K = malloc((size_t)n * n * sizeof(double));
    GnmdsSettings ss = *set;
    ss.tol = tol;
    char *err = NULL;
    GnmdsSolver *g = NULL;
    GnmdsInfo info;
    double c0 = cpu_s();
    if (!ts || !K)
        goto fail;
    for (size_t q = 0; q < ms; q++) {
        ts[q] = t[q];
        ts[q].w = 1 / f;
    }
    g = gnmds_init(n, ts, ms, &ss, &err);
    if (!g || gnmds_solve(g, NULL, K, &info, &err) != 0)
        goto fail;
    printf("  presolve on %zu responses (%zu records, weight %g): %s, gap %.2e, %d iterations, "
           "%d CG, %.2f s CPU, P %.6e\n", ms, gnmds_records(g), 1 / f,
           gnmds_status_name(info.status), info.gap, info.iterations, info.cg_iterations,
           cpu_s() - c0, info.objective);
    gnmds_finish(g);
    free(ts);
    return K;
fail:
    printf("  presolve failed: %s\n", err ? err : "out of memory");
    free(err);
    gnmds_finish(g);
    free(ts);
    free(K);
    return NULL;
}

static void run(int n, size_t m, double lambda)
{
    Triplet *t = make_instance(2021 + (uint64_t)n, n, m);
    if (!t) {
        printf("N = %d, M = %zu: out of memory\n", n, m);
        return;
    }
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = lambda;
    s.max_iterations = 100000;
    if (getenv("TRIAD_BENCH_SCALE_MAXSEC"))
        s.max_seconds = atof(getenv("TRIAD_BENCH_SCALE_MAXSEC"));
    /* 1 (or any value below 3): the gap every 256 iterations; 3: at every certificate */
    if (getenv("TRIAD_BENCH_SCALE_VERBOSE"))
        s.verbose = atoi(getenv("TRIAD_BENCH_SCALE_VERBOSE")) >= 3 ? 3 : 2;
    if (getenv("TRIAD_BENCH_SCALE_MAXIT"))
        s.max_iterations = atoi(getenv("TRIAD_BENCH_SCALE_MAXIT"));
    if (getenv("TRIAD_BENCH_SCALE_EIG")) /* -1 dsyevr, 0 automatic, 1 Lanczos */
        s.eig_partial = atoi(getenv("TRIAD_BENCH_SCALE_EIG"));
    if (getenv("TRIAD_BENCH_SCALE_RHO")) /* a fixed ADMM penalty (0: automatic) */
        s.rho = atof(getenv("TRIAD_BENCH_SCALE_RHO"));
    if (getenv("TRIAD_BENCH_SCALE_THREADS")) /* OpenBLAS threads */
        s.threads = atoi(getenv("TRIAD_BENCH_SCALE_THREADS"));
    char *err = NULL;
    double c0 = cpu_s(), w0 = now_s();
    double *warm = presolve(n, t, m, &s);
    GnmdsSolver *g = gnmds_init(n, t, m, &s, &err);
    double csetup = cpu_s() - c0;
    GnmdsInfo info;
    /* TRIAD_BENCH_SCALE_REPEAT=R: R solves in a row, each continuing from the kept
     * iterate (with MAXIT, checkpoints of P and D every MAXIT iterations) */
    int repeat = getenv("TRIAD_BENCH_SCALE_REPEAT") ? atoi(getenv("TRIAD_BENCH_SCALE_REPEAT")) : 1;
    int total = 0, cg_total = 0;
    double checks = 0;
    for (int rep = 0; rep < (repeat > 1 ? repeat : 1); rep++) {
        int rc = g ? gnmds_solve(g, rep == 0 ? warm : NULL, NULL, &info, &err) : -1;
        if (rc != 0) {
            printf("N = %d, M = %zu: solver error: %s\n", n, m, err ? err : "?");
            free(err);
            free(warm);
            gnmds_finish(g);
            free(t);
            return;
        }
        total += info.iterations;
        cg_total += info.cg_iterations;
        checks += info.check_seconds;
        if (repeat > 1)
            printf("  after %d iterations: P %.6e  D %.6e  gap %.3e  (%s)\n", total,
                   info.objective, info.dual_bound, info.gap, gnmds_status_name(info.status));
        if (info.status == GNMDS_SOLVED)
            break;
    }
    free(warm);
    info.iterations = total; /* the result line counts all the solves */
    info.cg_iterations = cg_total;
    info.check_seconds = checks;
    printf("N = %5d  M = %8zu  records %8zu  lambda %g: %s, gap %.2e, %d iterations, %d CG, "
           "%.2f s CPU (setup %.2f, checks %.2f), %.2f s wall (CG %.2f, records %.2f, "
           "projection %.2f), train err %.4f, peak RSS %ld MB\n",
           n, m, gnmds_records(g), lambda, gnmds_status_name(info.status), info.gap,
           info.iterations, info.cg_iterations, cpu_s() - c0, csetup, info.check_seconds,
           now_s() - w0, info.cg_seconds, info.records_seconds, info.project_seconds,
           info.training_error, peak_rss_mb());
    gnmds_finish(g);
    free(t);
}

int main(void)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (getenv("TRIAD_BENCH_SCALE_KERNELS")) { /* only the kernel lines, one thread as a solve */
        openblas_set_num_threads(1);
        kernels(100);
        kernels(400);
        kernels(1000);
        return 0;
    }
    const char *spec = getenv("TRIAD_BENCH_SCALE");
    if (spec) {
        char *dup = strdup(spec), *save = NULL;
        for (char *tok = strtok_r(dup, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
            int n;
            double m, lam;
            if (sscanf(tok, "%d:%lf:%lf", &n, &m, &lam) != 3 || n < 3 || m < 1 || lam < 0) {
                printf("bad TRIAD_BENCH_SCALE entry '%s' (want N:M:LAMBDA)\n", tok);
                continue;
            }
            run(n, (size_t)m, lam);
        }
        free(dup);
        return 0;
    }
    printf("growth over responses M (N = 100, lambda 26):\n");
    run(100, 10000, 26);
    run(100, 100000, 26);
    run(100, 1000000, 26);
    printf("growth over stimuli N (M = 100,000, lambda 26):\n");
    run(200, 100000, 26);
    run(400, 100000, 26);
    printf("dense kernels per step (N = 1,000 with 1M responses: TRIAD_BENCH_SCALE=1000:1000000:26):\n");
    kernels(100);
    kernels(400);
    kernels(1000);
    return 0;
}
