/* bench_scale.c: how the certified solve grows with responses M and stimuli N
 * (issue 13).  Printed figures, never pass/fail.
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
    printf("N = %5d: dsyevr %.3f s CPU, Cholesky %.3f s, Lanczos top 16 %.3f s and its proof "
           "%.3f s\n", n, c1 - c0, c4 - c3, c2 - c1, c3 - c2);
done:
    eigp_free(p);
    eig_work_free(w);
    free(a);
    free(ev);
    free(vec);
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
    if (getenv("TRIAD_BENCH_SCALE_VERBOSE")) /* 1 or 2: the gap every 256 iterations, 3: every check */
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
    GnmdsSolver *g = gnmds_init(n, t, m, &s, &err);
    double csetup = cpu_s() - c0;
    GnmdsInfo info;
    if (!g || gnmds_solve(g, NULL, NULL, &info, &err) != 0) {
        printf("N = %d, M = %zu: solver error: %s\n", n, m, err ? err : "?");
        free(err);
        gnmds_finish(g);
        free(t);
        return;
    }
    printf("N = %5d  M = %8zu  records %8zu  lambda %g: %s, gap %.2e, %d iterations, %d CG, "
           "%.2f s CPU (setup %.2f, checks %.2f), %.2f s wall, train err %.4f, peak RSS %ld MB\n",
           n, m, gnmds_records(g), lambda, gnmds_status_name(info.status), info.gap,
           info.iterations, info.cg_iterations, cpu_s() - c0, csetup, info.check_seconds,
           now_s() - w0,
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
