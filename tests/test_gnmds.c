/* test_gnmds.c: the GNMDS solver (Eq. 7-8) on known optima, against CSDP (an
 * interior-point solver fed the same program as an SDPA file), planted
 * embeddings, warm starts and degenerate input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "gnmds.h"
#include "lapack.h"
#include "sdpa.h"
#include <unistd.h>
#include "synth.h"

static void assert_psd_centred(const double *K, int n)
{
    for (int i = 0; i < n; i++) {
        double rs = 0;
        for (int j = 0; j < n; j++) {
            rs += K[(size_t)j * n + i];
            assert_true(fabs(K[(size_t)j * n + i] - K[(size_t)i * n + j]) < 1e-9);
        }
        assert_true(fabs(rs) < 1e-7);
    }
    EigWork *w = eig_work_new(n);
    double *ev = malloc((size_t)n * sizeof(double)), *u = malloc((size_t)n * n * sizeof(double));
    assert_int_equal(eig_sym(w, K, ev, u), 0);
    assert_true(ev[0] > -1e-8 * fmax(1.0, ev[n - 1]));
    free(ev);
    free(u);
    eig_work_free(w);
}

static void bad_input_is_refused(void **state)
{
    (void)state;
    char *err = NULL;
    Triplet t[1] = {{0, 1, 5, TRIPLET_ODD, 1}};
    assert_null(gnmds_init(4, t, 1, NULL, &err));
    assert_non_null(strstr(err, "out of range"));
    free(err);
    err = NULL;
    t[0] = (Triplet){0, 1, -1, TRIPLET_CLASSIC, 1};
    assert_null(gnmds_init(4, t, 1, NULL, &err));
    assert_non_null(err);
    free(err);
    err = NULL;
    t[0] = (Triplet){2, 1, 2, TRIPLET_ODD, 1};
    assert_null(gnmds_init(4, t, 1, NULL, &err));
    assert_non_null(strstr(err, "repeats"));
    free(err);
    err = NULL;
    t[0] = (Triplet){0, 1, 2, TRIPLET_ODD, -1};
    assert_null(gnmds_init(4, t, 1, NULL, &err));
    assert_non_null(strstr(err, "weight"));
    free(err);
    err = NULL;
    assert_null(gnmds_init(1, NULL, 0, NULL, &err));
    assert_non_null(err);
    free(err);
    err = NULL;
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = -1;
    assert_null(gnmds_init(4, NULL, 0, &s, &err));
    assert_non_null(strstr(err, "lambda"));
    free(err);
    err = NULL;
    s = gnmds_default_settings();
    GnmdsSolver *g = gnmds_init(4, NULL, 0, &s, &err);
    assert_non_null(g);
    s.tol = 0;
    assert_int_equal(gnmds_update_settings(g, &s, &err), -1);
    free(err);
    gnmds_finish(g);
    gnmds_finish(NULL);
}

static void no_responses_give_zero(void **state)
{
    (void)state;
    char *err = NULL;
    GnmdsSolver *g = gnmds_init(5, NULL, 0, NULL, &err);
    assert_non_null(g);
    double K[25];
    GnmdsInfo info;
    assert_int_equal(gnmds_solve(g, NULL, K, &info, &err), 0);
    assert_int_equal(info.status, GNMDS_SOLVED);
    assert_true(fabs(info.objective) < 1e-12);
    for (int q = 0; q < 25; q++)
        assert_true(fabs(K[q]) < 1e-12);
    gnmds_finish(g);
}

/* One classic triplet (0 nearer 1 than 2) on 3 points, weight 1.  The dual is
 * max α ≤ 1 with λJ ⪰ α(E_02 - E_01); E_02 - E_01 = uuᵀ - vvᵀ with |u|² = |v|² = 2,
 * ⟨u,v⟩ = 1 has top eigenvalue √(4 - 1) = √3, so P* = min(1, λ/√3). */
static void single_triplet_large_lambda_is_zero(void **state)
{
    (void)state;
    Triplet t[1] = {{0, 1, 2, TRIPLET_CLASSIC, 1}};
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = 10;
    GnmdsSolver *g = gnmds_init(3, t, 1, &s, NULL);
    double K[9];
    GnmdsInfo info;
    assert_int_equal(gnmds_solve(g, NULL, K, &info, NULL), 0);
    assert_int_equal(info.status, GNMDS_SOLVED);
    assert_true(fabs(info.objective - 1) < 1e-4);
    assert_true(info.gap <= 1e-4);
    /* small λ: the constraint is met, P = λ·Tr K* < 1 */
    s.lambda = 0.01;
    gnmds_update_settings(g, &s, NULL);
    assert_int_equal(gnmds_solve(g, NULL, K, &info, NULL), 0);
    assert_int_equal(info.status, GNMDS_SOLVED);
    assert_true(fabs(info.objective - s.lambda / sqrt(3.0)) < 1e-4 * fmax(1, info.objective));
    assert_true(info.training_error == 0);
    assert_psd_centred(K, 3);
    /* objective recomputed from K agrees */
    assert_true(fabs(gnmds_objective(3, t, 1, s.lambda, K) - info.objective) < 1e-9);
    gnmds_finish(g);
}

static void planted_embedding_is_recovered(void **state)
{
    (void)state;
    int n = 15, d = 2;
    size_t T = 300;
    double X[15 * 2];
    Triplet *t = malloc(T * 3 * sizeof(Triplet));
    size_t m = synth_responses(42, n, d, T, 3, 0.02, X, t);
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = 2;
    char *err = NULL;
    GnmdsSolver *g = gnmds_init(n, t, m, &s, &err);
    assert_non_null(g);
    assert_true(gnmds_records(g) < m); /* identical responses were merged */
    double *K = malloc((size_t)n * n * sizeof(double));
    GnmdsInfo info;
    assert_int_equal(gnmds_solve(g, NULL, K, &info, &err), 0);
    assert_int_equal(info.status, GNMDS_SOLVED);
    assert_true(info.gap <= 1e-4);
    assert_true(info.training_error < 0.08);
    assert_psd_centred(K, n);
    /* fresh triplets answered by the planted points agree with K */
    int agree = 0, total = 0;
    SynthRng r = {99};
    for (int q = 0; q < 500; q++) {
        int a = (int)(synth_next(&r) % n), b = (int)(synth_next(&r) % n),
            c = (int)(synth_next(&r) % n);
        if (a == b || a == c || b == c)
            continue;
        double tab = synth_d2(X, d, a, b), tac = synth_d2(X, d, a, c);
        double kab = K[a * n + a] + K[b * n + b] - 2 * K[a * n + b];
        double kac = K[a * n + a] + K[c * n + c] - 2 * K[a * n + c];
        agree += (tab < tac) == (kab < kac);
        total++;
    }
    assert_true(agree > 0.9 * total);
    free(K);
    free(t);
    gnmds_finish(g);
}

static void warm_start_reaches_same_optimum(void **state)
{
    (void)state;
    int n = 12;
    double X[12 * 3];
    Triplet *t = malloc(200 * 5 * sizeof(Triplet));
    size_t m = synth_responses(5, n, 3, 200, 5, 0.1, X, t);
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = 3;
    s.tol = 1e-6;
    GnmdsSolver *cold = gnmds_init(n, t, m, &s, NULL);
    double K1[144], K2[144], K0[144];
    GnmdsInfo i1, i2;
    assert_int_equal(gnmds_solve(cold, NULL, K1, &i1, NULL), 0);
    assert_int_equal(i1.status, GNMDS_SOLVED);
    /* warm start from the optimum of another λ, in a new solver */
    GnmdsSettings s2 = s;
    s2.lambda = 8;
    GnmdsSolver *other = gnmds_init(n, t, m, &s2, NULL);
    assert_int_equal(gnmds_solve(other, NULL, K0, NULL, NULL), 0);
    GnmdsSolver *warm = gnmds_init(n, t, m, &s, NULL);
    assert_int_equal(gnmds_solve(warm, K0, K2, &i2, NULL), 0);
    assert_int_equal(i2.status, GNMDS_SOLVED);
    assert_true(fabs(i1.objective - i2.objective) <= 2e-6 * i1.objective);
    /* and the solver's own warm start along a λ path */
    assert_int_equal(gnmds_update_settings(other, &s, NULL), 0);
    assert_int_equal(gnmds_solve(other, NULL, K2, &i2, NULL), 0);
    assert_true(fabs(i1.objective - i2.objective) <= 2e-6 * i1.objective);
    gnmds_finish(cold);
    gnmds_finish(warm);
    gnmds_finish(other);
    free(t);
}

static void degenerate_sets_are_solved(void **state)
{
    (void)state;
    /* fully contradictory: each pair of {0,1,2} chosen once; stimulus 3 never shown */
    Triplet t[3] = {{0, 1, 2, TRIPLET_ODD, 1}, {0, 2, 1, TRIPLET_ODD, 1},
                    {1, 2, 0, TRIPLET_ODD, 1}};
    GnmdsSettings s = gnmds_default_settings();
    s.lambda = 0.5;
    GnmdsSolver *g = gnmds_init(4, t, 3, &s, NULL);
    double K[16];
    GnmdsInfo info;
    assert_int_equal(gnmds_solve(g, NULL, K, &info, NULL), 0);
    assert_int_equal(info.status, GNMDS_SOLVED);
    assert_psd_centred(K, 4);
    /* by symmetry the best is K = 0, P = 3: any K helps one answer and hurts another */
    assert_true(fabs(info.objective - 3) < 1e-3);
    /* λ = 0 still ends (KKT residual) with a valid K */
    s.lambda = 0;
    gnmds_update_settings(g, &s, NULL);
    assert_int_equal(gnmds_solve(g, NULL, K, &info, NULL), 0);
    assert_psd_centred(K, 4);
    assert_true(info.objective <= 3 + 1e-6);
    /* ... and says it is no certificate */
    assert_int_equal(info.status, GNMDS_LOCAL);
    assert_string_equal(gnmds_status_name(info.status), "local_lambda0");
    /* an iteration limit is reported honestly */
    Triplet u[2] = {{0, 1, 2, TRIPLET_CLASSIC, 1}, {1, 3, 0, TRIPLET_CLASSIC, 2}};
    s = gnmds_default_settings();
    s.max_iterations = 1;
    s.check_every = 1;
    s.tol = 1e-9;
    GnmdsSolver *h = gnmds_init(4, u, 2, &s, NULL);
    assert_int_equal(gnmds_solve(h, NULL, K, &info, NULL), 0);
    assert_int_equal(info.status, GNMDS_MAX_ITERATIONS);
    assert_true(info.gap > 1e-9);
    assert_string_equal(gnmds_status_name(info.status), "max_iterations");
    gnmds_finish(h);
    gnmds_finish(g);
}

static void sdpa_file_has_the_program(void **state)
{
    (void)state;
    /* one CLASSIC record: 1 constraint, blocks K (3x3) and LP (ξ, s) */
    Triplet t[2] = {{0, 1, 2, TRIPLET_CLASSIC, 1}, {0, 1, 2, TRIPLET_CLASSIC, 2}};
    char path[] = "/tmp/triad-test-sdpa-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    char *err = NULL;
    assert_int_equal(sdpa_write(path, 3, t, 2, 0.5, &err), 0);
    FILE *f = fopen(path, "r");
    char buf[2048];
    size_t len = fread(buf, 1, sizeof buf - 1, f);
    buf[len] = 0;
    fclose(f);
    unlink(path);
    /* m = 1, 2 blocks: 3 and diagonal 2; merged weight 3 on ξ; D_02 - D_01 */
    assert_non_null(strstr(buf, "\n1\n2\n3 -2\n1\n"));
    assert_non_null(strstr(buf, "0 1 1 1 -0.5\n"));
    assert_non_null(strstr(buf, "0 2 1 1 -3\n"));
    assert_non_null(strstr(buf, "1 1 3 3 1\n"));  /* +K_22 */
    assert_non_null(strstr(buf, "1 1 2 2 -1\n")); /* -K_11 */
    assert_non_null(strstr(buf, "1 1 1 3 -1\n")); /* -2 K_02 */
    assert_non_null(strstr(buf, "1 1 1 2 1\n"));  /* +2 K_01 */
    assert_null(strstr(buf, "1 1 1 1 ")); /* K_00 cancels */
    assert_non_null(strstr(buf, "1 2 2 2 -1\n")); /* surplus */
    assert_int_equal(sdpa_write("/nonexistent/dir/x", 3, t, 2, 0.5, &err), -1);
    assert_non_null(err);
    free(err);
}

/* Both solvers on the same small instances: objectives within 1e-4 relative,
 * and each one's dual bound below the other's primal. */
static void csdp_agrees_on_small_instances(void **state)
{
    (void)state;
    if (access("/usr/bin/csdp", X_OK) != 0) {
        fprintf(stderr, "csdp not installed (Debian coinor-csdp): skipping the cross-check\n");
        skip();
    }
    struct { int n, d; size_t T; int reps; double noise, lambda; int classic; } cases[] = {
        {6, 2, 20, 3, 0.1, 0.3, 0},
        {10, 2, 80, 5, 0.2, 1.0, 0},
        {12, 3, 120, 3, 0.1, 4.0, 1},
        {8, 2, 56, 1, 0.5, 0.05, 0},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        int n = cases[c].n;
        double X[64];
        Triplet *t = malloc(cases[c].T * (size_t)cases[c].reps * sizeof(Triplet));
        size_t m = synth_responses(100 + c, n, cases[c].d, cases[c].T, cases[c].reps,
                                   cases[c].noise, X, t);
        if (cases[c].classic)
            for (size_t q = 0; q < m; q++)
                t[q].kind = TRIPLET_CLASSIC; /* head i nearer j than k */
        GnmdsSettings s = gnmds_default_settings();
        s.lambda = cases[c].lambda;
        s.tol = 1e-6;
        GnmdsSolver *g = gnmds_init(n, t, m, &s, NULL);
        assert_non_null(g);
        double K[144], Kc[144];
        GnmdsInfo info;
        assert_int_equal(gnmds_solve(g, NULL, K, &info, NULL), 0);
        assert_int_equal(info.status, GNMDS_SOLVED);
        CsdpResult cr;
        char *err = NULL;
        int rc = csdp_solve("/usr/bin/csdp", n, t, m, s.lambda, Kc, &cr, &err);
        if (rc != 0)
            fprintf(stderr, "csdp: %s\n", err);
        assert_int_equal(rc, 0);
        assert_int_equal(cr.exit_code, 0);
        double ref = cr.objective;
        assert_true(fabs(info.objective - ref) <= 1e-4 * fabs(ref));
        assert_true(info.dual_bound <= ref * (1 + 1e-6));
        assert_true(cr.dual <= info.objective * (1 + 1e-6));
        /* CSDP's K, scored by our objective, gives its value too */
        assert_true(fabs(gnmds_objective(n, t, m, s.lambda, Kc) - ref) <= 1e-4 * fabs(ref));
        gnmds_finish(g);
        free(t);
    }
}

/* One λ of a path in two solvers that must agree: both certify (K[v] gets
 * each solution when K is not NULL). */
static void solve_both(GnmdsSolver *g[2], GnmdsSettings s[2], double lam, double *K[2],
                       GnmdsInfo info[2])
{
    for (int v = 0; v < 2; v++) {
        s[v].lambda = lam;
        assert_int_equal(gnmds_update_settings(g[v], &s[v], NULL), 0);
        assert_int_equal(gnmds_solve(g[v], NULL, K ? K[v] : NULL, &info[v], NULL), 0);
        assert_int_equal(info[v].status, GNMDS_SOLVED);
    }
}

/* Two certified solves of one program: each bound stays below the other's
 * primal and the objectives agree to the gap. */
static void assert_same_optimum(const GnmdsInfo info[2])
{
    for (int v = 0; v < 2; v++)
        assert_true(info[v].dual_bound <= info[1 - v].objective * (1 + 1e-9));
    assert_true(fabs(info[0].objective - info[1].objective) <= 2e-4 * info[1].objective);
}

/* The repaired dual (gnmds.h) is a certificate like the plain one: a λ path
 * solved with and without it reaches the same optima, every bound stays below
 * the other run's primal, and the repair does not cost iterations. */
static void dual_repair_certifies_the_same_optima(void **state)
{
    (void)state;
    int n = 16;
    double X[16 * 3];
    Triplet *t = malloc(400 * 3 * sizeof(Triplet));
    size_t m = synth_responses(77, n, 3, 400, 3, 0.2, X, t);
    GnmdsSettings s[2] = {gnmds_default_settings(), gnmds_default_settings()};
    s[1].dual_repair = 0;
    GnmdsSolver *g[2];
    long iters[2] = {0, 0};
    for (int v = 0; v < 2; v++) {
        g[v] = gnmds_init(n, t, m, &s[v], NULL);
        assert_non_null(g[v]);
    }
    for (int l = 20; l >= 1; l -= 3) {
        GnmdsInfo info[2];
        solve_both(g, s, l, NULL, info);
        iters[0] += info[0].iterations;
        iters[1] += info[1].iterations;
        assert_same_optimum(info);
    }
    assert_true(iters[0] <= iters[1]);
    gnmds_finish(g[0]);
    gnmds_finish(g[1]);
    free(t);
}

/* The penalty balancing (settings.rho = 0) against rho_for's ρ held fixed:
 * one response per record, where the balancing moves ρ well below it, on a λ path.
 * Both certify, each bound stays below the other run's primal, and the
 * balanced path takes fewer iterations; a negative ρ is refused. */
static void balanced_penalty_certifies_the_same_optima(void **state)
{
    (void)state;
    int n = 60;
    double X[60 * 4];
    Triplet *t = malloc(20000 * sizeof(Triplet));
    size_t m = synth_responses(5, n, 4, 20000, 1, 0.1, X, t);
    GnmdsSettings s[2] = {gnmds_default_settings(), gnmds_default_settings()};
    s[1].rho = 1;
    GnmdsSolver *g[2];
    long iters[2] = {0, 0};
    for (int v = 0; v < 2; v++) {
        g[v] = gnmds_init(n, t, m, &s[v], NULL);
        assert_non_null(g[v]);
    }
    for (int l = 26; l >= 10; l -= 8) {
        GnmdsInfo info[2];
        s[1].rho = 0.1 * pow(l, 0.7); /* rho_for's rule below 100,000 responses */
        solve_both(g, s, l, NULL, info);
        iters[0] += info[0].iterations;
        iters[1] += info[1].iterations;
        assert_same_optimum(info);
    }
    assert_true(iters[0] < iters[1]);
    char *err = NULL;
    s[1].rho = -1;
    assert_int_equal(gnmds_update_settings(g[1], &s[1], &err), -1);
    assert_non_null(strstr(err, "rho"));
    free(err);
    gnmds_finish(g[0]);
    gnmds_finish(g[1]);
    free(t);
}

/* The Lanczos certificate (eig_partial = 1, what large n uses) reaches the
 * optima of the dsyevr path on a λ path, every bound stays below the other
 * run's primal, and the λ = 0 end stays local. */
static void partial_eigensolver_certifies_the_same_optima(void **state)
{
    (void)state;
    int n = 40;
    double X[40 * 3];
    Triplet *t = malloc(1500 * sizeof(Triplet));
    size_t m = synth_responses(91, n, 3, 1500, 1, 0.2, X, t);
    GnmdsSettings s[2] = {gnmds_default_settings(), gnmds_default_settings()};
    s[0].eig_partial = 1;
    s[1].eig_partial = -1;
    GnmdsSolver *g[2];
    for (int v = 0; v < 2; v++) {
        g[v] = gnmds_init(n, t, m, &s[v], NULL);
        assert_non_null(g[v]);
    }
    double K0[40 * 40], K1[40 * 40], *K[2] = {K0, K1};
    const double lams[] = {30, 10, 3, 1};
    for (size_t l = 0; l < sizeof lams / sizeof lams[0]; l++) {
        GnmdsInfo info[2];
        solve_both(g, s, lams[l], K, info);
        assert_psd_centred(K0, n);
        assert_psd_centred(K1, n);
        assert_same_optimum(info);
    }
    /* switching the Lanczos path off and on again between solves */
    s[0].eig_partial = 0; /* automatic: dsyevr at n = 40 */
    assert_int_equal(gnmds_update_settings(g[0], &s[0], NULL), 0);
    s[0].eig_partial = 2;
    assert_int_equal(gnmds_update_settings(g[0], &s[0], NULL), -1);
    gnmds_finish(g[0]);
    gnmds_finish(g[1]);
    free(t);
}

/* A two-thread solve (settings.threads = 2) gives the one-thread solve's
 * iterates bit for bit: the same iterations, CG steps, bounds and K, on a λ
 * path; and at n = 800, where the projection is staged, for a few iterations. */
static void two_threads_give_the_same_bits(void **state)
{
    (void)state;
    int n = 40;
    double X[40 * 3];
    Triplet *t = malloc(4000 * sizeof(Triplet));
    size_t m = synth_responses(93, n, 3, 1500, 1, 0.2, X, t);
    double *K[2] = {malloc(800 * 800 * sizeof(double)), malloc(800 * 800 * sizeof(double))};
    GnmdsSettings s[2] = {gnmds_default_settings(), gnmds_default_settings()};
    s[1].threads = 2;
    GnmdsSolver *g[2];
    for (int v = 0; v < 2; v++)
        assert_non_null(g[v] = gnmds_init(n, t, m, &s[v], NULL));
    const double lams[] = {30, 3};
    for (size_t l = 0; l < sizeof lams / sizeof lams[0]; l++) {
        GnmdsInfo info[2];
        solve_both(g, s, lams[l], K, info);
        assert_int_equal(info[0].iterations, info[1].iterations);
        assert_int_equal(info[0].cg_iterations, info[1].cg_iterations);
        assert_true(info[0].objective == info[1].objective);
        assert_true(info[0].dual_bound == info[1].dual_bound);
        assert_memory_equal(K[0], K[1], (size_t)n * n * sizeof(double));
    }
    for (int v = 0; v < 2; v++)
        gnmds_finish(g[v]);
    n = 800; /* random answers to random triplets */
    SynthRng r = {94};
    m = 4000;
    for (size_t q = 0; q < m; q++) {
        int a, b, c;
        do {
            a = (int)(synth_next(&r) % n);
            b = (int)(synth_next(&r) % n);
            c = (int)(synth_next(&r) % n);
        } while (a == b || a == c || b == c);
        t[q] = (Triplet){a, b, c, TRIPLET_ODD, 1.0};
    }
    GnmdsInfo info[2];
    for (int v = 0; v < 2; v++) {
        s[v].lambda = 1;
        s[v].max_iterations = 3;
        assert_non_null(g[v] = gnmds_init(n, t, m, &s[v], NULL));
        assert_int_equal(gnmds_solve(g[v], NULL, K[v], &info[v], NULL), 0);
        gnmds_finish(g[v]);
    }
    assert_int_equal(info[0].cg_iterations, info[1].cg_iterations);
    assert_true(info[0].objective == info[1].objective);
    assert_memory_equal(K[0], K[1], (size_t)n * n * sizeof(double));
    free(K[0]);
    free(K[1]);
    free(t);
}

/* Regression: a 6-stimulus run from the adaptive browser test.  Warm-started at
 * its own optimum (same λ), loose CG froze ADMM at an inexact fixed point and
 * the solve hit the iteration limit with a gap of 8e-3. */
static void warm_start_at_the_optimum_certifies(void **state)
{
    (void)state;
    static const int odd[][3] = {
        {4, 2, 3}, {0, 5, 4}, {4, 1, 5}, {5, 3, 0}, {1, 2, 0}, {4, 3, 0}, {4, 3, 0}, {2, 1, 0},
        {3, 5, 0}, {4, 1, 5}, {5, 0, 4}, {2, 4, 3}, {0, 5, 2}, {2, 3, 0}, {1, 5, 0}, {3, 1, 2},
        {1, 3, 5}, {4, 2, 1}, {1, 3, 5}, {2, 4, 1}, {1, 5, 0}, {5, 0, 2}, {2, 3, 0}, {1, 3, 2},
        {2, 4, 0}, {5, 1, 2}, {3, 2, 5}, {1, 3, 4}, {4, 1, 0}, {4, 3, 5}, {3, 1, 4}, {3, 2, 5},
        {1, 4, 0}, {4, 3, 5}, {4, 2, 0}, {5, 1, 2}, {1, 4, 0}, {1, 5, 2}, {3, 4, 5}, {4, 2, 0},
        {3, 1, 4}, {3, 2, 5}};
    enum { N = 6, T = sizeof odd / sizeof odd[0] };
    Triplet t[T];
    for (int q = 0; q < T; q++)
        t[q] = (Triplet){odd[q][0], odd[q][1], odd[q][2], TRIPLET_ODD, 1.0};
    GnmdsSettings set = gnmds_default_settings();
    set.lambda = 1;
    double K[N * N];
    GnmdsInfo cold, warm;
    char *err = NULL;
    GnmdsSolver *s = gnmds_init(N, t, T, &set, &err);
    assert_non_null(s);
    assert_int_equal(gnmds_solve(s, NULL, K, &cold, &err), 0);
    assert_int_equal(cold.status, GNMDS_SOLVED);
    gnmds_finish(s);
    s = gnmds_init(N, t, T, &set, &err); /* a new solver, as the scheduler makes */
    assert_int_equal(gnmds_solve(s, K, NULL, &warm, &err), 0);
    assert_int_equal(warm.status, GNMDS_SOLVED);
    assert_true(fabs(warm.objective - cold.objective) <= 2e-4 * cold.objective);
    gnmds_finish(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bad_input_is_refused),
        cmocka_unit_test(no_responses_give_zero),
        cmocka_unit_test(single_triplet_large_lambda_is_zero),
        cmocka_unit_test(planted_embedding_is_recovered),
        cmocka_unit_test(warm_start_reaches_same_optimum),
        cmocka_unit_test(degenerate_sets_are_solved),
        cmocka_unit_test(sdpa_file_has_the_program),
        cmocka_unit_test(csdp_agrees_on_small_instances),
        cmocka_unit_test(dual_repair_certifies_the_same_optima),
        cmocka_unit_test(warm_start_at_the_optimum_certifies),
        cmocka_unit_test(partial_eigensolver_certifies_the_same_optima),
        cmocka_unit_test(two_threads_give_the_same_bits),
        cmocka_unit_test(balanced_penalty_certifies_the_same_optima),
    };
    return cmocka_run_group_tests_name("gnmds", tests, NULL, NULL);
}
