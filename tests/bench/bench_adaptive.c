/* bench_adaptive.c: adaptive (information gain) vs random triplet selection
 * with the same simulated crowd, at the paper's size (N = 39 stimuli, 4-D
 * planted embedding, batches of 400 triplets x 5 responses, 15 batches).
 *
 * The crowd: each response perceives the three Euclidean distances of the
 * planted embedding plus N(0, noise²) each and picks the closest pair (a
 * Thurstonian observer, deliberately not the softmax the selector assumes).
 * A triplet's k-th response is a function of (triplet, k) only, so both arms
 * see the same answers to the same question.
 *
 * Reported per batch and arm: accepted responses so far, held-out triplet
 * error (1000 random triplets never offered to either arm, labelled by the
 * majority of 5 crowd responses), error against the noise-free truth over
 * all C(39,3) triplets, Procrustes error against the truth, mean IG of the
 * batch, and the step's timings; plus IG scoring time for all 9,139 triplets.
 * Writes build/bench_adaptive.json and build/bench_adaptive.png.
 * Not a timed test: it prints figures.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <jansson.h>

#include "adaptive.h"
#include "batch_select.h"
#include "infogain.h"
#include "lapack.h"
#include "plot.h"
#include "xrng.h"

#define N 39
#define D_TRUE 4
#define BATCH 400
#define REPS 5
#define BATCHES 15
#define HELD 1000

static double truth[N * D_TRUE];
static int batches = BATCHES;
static double noise_sd;

static double edist(const double *X, int d, int a, int b)
{
    double s = 0;
    for (int k = 0; k < d; k++)
        s += (X[a * d + k] - X[b * d + k]) * (X[a * d + k] - X[b * d + k]);
    return sqrt(s);
}

/* The k-th crowd response to {a<b<c}: 0 = pair ab, 1 = ac, 2 = bc. */
static int crowd(int a, int b, int c, int k)
{
    Xrng r;
    xrng_seed(&r, select_rank(a, b, c) * 977 + (uint64_t)k + 12345);
    double d0 = edist(truth, D_TRUE, a, b) + noise_sd * xrng_normal(&r);
    double d1 = edist(truth, D_TRUE, a, c) + noise_sd * xrng_normal(&r);
    double d2 = edist(truth, D_TRUE, b, c) + noise_sd * xrng_normal(&r);
    return d0 <= d1 && d0 <= d2 ? 0 : (d1 <= d2 ? 1 : 2);
}

static Triplet as_triplet(int a, int b, int c, int ans)
{
    return ans == 0 ? (Triplet){a, b, c, TRIPLET_ODD, 1}
           : ans == 1 ? (Triplet){a, c, b, TRIPLET_ODD, 1}
                      : (Triplet){b, c, a, TRIPLET_ODD, 1};
}

/* Which pair X says is closest. */
static int predict(const double *X, int d, int a, int b, int c)
{
    double d0 = edist(X, d, a, b), d1 = edist(X, d, a, c), d2 = edist(X, d, b, c);
    return d0 < d1 && d0 < d2 ? 0 : (d1 < d2 ? 1 : 2);
}

/* Procrustes error: min over rotation R and scale s of ||s X R - T|| / ||T||
 * (both centred, X padded with zero columns to a common width).  Via the
 * polar factor of M = Xᵀ T: R = M (MᵀM)^-½. */
static double procrustes(const double *X, int d)
{
    int p = d > D_TRUE ? d : D_TRUE;
    double *A = calloc((size_t)N * p, sizeof *A), *T = calloc((size_t)N * p, sizeof *T);
    double M[64 * 64] = {0}, MtM[64 * 64] = {0}, ev[64], U[64 * 64], R[64 * 64] = {0};
    for (int i = 0; i < N; i++) {
        for (int k = 0; k < d; k++)
            A[i * p + k] = X[i * d + k];
        for (int k = 0; k < D_TRUE; k++)
            T[i * p + k] = truth[i * D_TRUE + k];
    }
    for (int k = 0; k < p; k++) {
        double ma = 0, mt = 0;
        for (int i = 0; i < N; i++) {
            ma += A[i * p + k] / N;
            mt += T[i * p + k] / N;
        }
        for (int i = 0; i < N; i++) {
            A[i * p + k] -= ma;
            T[i * p + k] -= mt;
        }
    }
    for (int a = 0; a < p; a++)
        for (int b = 0; b < p; b++)
            for (int i = 0; i < N; i++)
                M[a * p + b] += A[i * p + a] * T[i * p + b];
    for (int a = 0; a < p; a++)
        for (int b = 0; b < p; b++)
            for (int k = 0; k < p; k++)
                MtM[a + b * p] += M[k * p + a] * M[k * p + b];
    EigWork *w = eig_work_new(p);
    eig_sym(w, MtM, ev, U);
    eig_work_free(w);
    /* (MᵀM)^-½ = U Λ^-½ Uᵀ (pseudo-inverse on the null space). */
    double S[64 * 64] = {0};
    for (int k = 0; k < p; k++) {
        if (ev[k] <= 1e-12 * ev[p - 1])
            continue;
        double f = 1.0 / sqrt(ev[k]);
        for (int a = 0; a < p; a++)
            for (int b = 0; b < p; b++)
                S[a * p + b] += f * U[k * p + a] * U[k * p + b];
    }
    for (int a = 0; a < p; a++)
        for (int b = 0; b < p; b++)
            for (int k = 0; k < p; k++)
                R[a * p + b] += M[a * p + k] * S[k * p + b];
    /* best scale s = tr(Rᵀ M) / ||A||² */
    double num = 0, den = 0, tt = 0, err = 0;
    for (int a = 0; a < p * p; a++)
        num += R[a] * M[a];
    for (int q = 0; q < N * p; q++) {
        den += A[q] * A[q];
        tt += T[q] * T[q];
    }
    double s = den > 0 ? num / den : 0;
    for (int i = 0; i < N; i++)
        for (int b = 0; b < p; b++) {
            double v = 0;
            for (int a = 0; a < p; a++)
                v += A[i * p + a] * R[a * p + b];
            v = s * v - T[i * p + b];
            err += v * v;
        }
    free(A);
    free(T);
    return sqrt(err / tt);
}

typedef struct {
    int responses;
    double held_err, truth_err, procrustes, mean_ig, t_fit, t_post, t_score, t_total, theta;
    int d, d_ig;
} Point;

static int held[HELD * 3], held_label[HELD];

static void evaluate(const double *X, int d, Point *pt)
{
    int wrong = 0;
    for (int q = 0; q < HELD; q++)
        wrong += predict(X, d, held[3 * q], held[3 * q + 1], held[3 * q + 2]) != held_label[q];
    pt->held_err = (double)wrong / HELD;
    int tw = 0, tn = 0;
    for (int a = 0; a < N; a++)
        for (int b = a + 1; b < N; b++)
            for (int c = b + 1; c < N; c++, tn++)
                tw += predict(X, d, a, b, c) != predict(truth, D_TRUE, a, b, c);
    pt->truth_err = (double)tw / tn;
    pt->procrustes = procrustes(X, d);
}


/* Held-out and truth error vs responses, both arms (analysis/plot.h). */
static int plot_png(const char *path, const Point *pa, const Point *pr, int nb)
{
    double x[2][BATCHES], yh[2][BATCHES], yt[2][BATCHES];
    const Point *arms[2] = {pa, pr};
    for (int a = 0; a < 2; a++)
        for (int i = 0; i < nb; i++) {
            x[a][i] = arms[a][i].responses;
            yh[a][i] = arms[a][i].held_err;
            yt[a][i] = arms[a][i].truth_err;
        }
    PlotSeries ser[4] = {
        {x[0], yh[0], NULL, NULL, nb, {200, 30, 30}, "adaptive held-out", 1, 0},
        {x[1], yh[1], NULL, NULL, nb, {30, 60, 200}, "random held-out", 1, 0},
        {x[0], yt[0], NULL, NULL, nb, {200, 30, 30}, "adaptive vs truth", 0, 1},
        {x[1], yt[1], NULL, NULL, nb, {30, 60, 200}, "random vs truth", 0, 1},
    };
    PlotPanel sp = plot_default_panel();
    sp.title = "Adaptive vs random selection, N = 39";
    sp.xlabel = "accepted responses";
    sp.ylabel = "triplet error";
    sp.y_percent = 1;
    sp.series = ser;
    sp.nseries = 4;
    char *err = NULL;
    int rc = plot_lines(path, &sp, &err);
    if (rc < 0) {
        fprintf(stderr, "bench: %s\n", err);
        free(err);
    }
    return rc;
}

static json_t *arm_json(const Point *p, int nb)
{
    json_t *a = json_array();
    for (int i = 0; i < nb; i++)
        json_array_append_new(
            a, json_pack("{s:i,s:i,s:i,s:i,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f}", "batch", i + 1,
                         "responses", p[i].responses, "d", p[i].d, "d_ig", p[i].d_ig, "held_out_error",
                         p[i].held_err, "truth_error", p[i].truth_err, "procrustes", p[i].procrustes,
                         "mean_ig_next_batch", p[i].mean_ig, "theta", p[i].theta, "fit_s", p[i].t_fit,
                         "posterior_s", p[i].t_post, "score_ms", p[i].t_score * 1e3, "step_s",
                         p[i].t_total));
    return a;
}

/* Responses the arm needed to reach err (held-out, or truth error with
 * truth set), linearly interpolated; -1 if never. */
static double responses_to_reach(const Point *p, int nb, double err, int truth)
{
    for (int i = 0; i < nb; i++) {
        double e = truth ? p[i].truth_err : p[i].held_err;
        if (e <= err) {
            if (i == 0)
                return p[0].responses;
            double e0 = truth ? p[i - 1].truth_err : p[i - 1].held_err;
            double f = (e0 - err) / (e0 - e);
            return p[i - 1].responses + f * (p[i].responses - p[i - 1].responses);
        }
    }
    return -1;
}

/* Median time of scoring all 9,139 triplets (best of 21 runs is too kind on
 * a shared machine, the median is honest). */
static int dcmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double scoring_ms(void)
{
    RespModel m = {RESP_SOFTMAX, 0.5};
    Triplet t[2000];
    Xrng r;
    xrng_seed(&r, 5);
    for (int q = 0; q < 2000; q++) {
        int a, b, c;
        do {
            a = (int)xrng_below(&r, N);
            b = (int)xrng_below(&r, N);
            c = (int)xrng_below(&r, N);
        } while (a == b || a == c || b == c);
        t[q] = as_triplet(a, b, c, predict(truth, D_TRUE, a, b, c));
    }
    IgPosterior *p = NULL;
    if (ig_posterior_build(&m, truth, N, D_TRUE, t, 2000, NULL, &p, NULL, NULL) < 0)
        return -1;
    int *abc = NULL;
    size_t nc = 0;
    select_candidates(N, NULL, 0, NULL, 1, &abc, &nc, NULL);
    double *ig = malloc(nc * sizeof *ig), times[21];
    for (int k = 0; k < 21; k++) {
        double t0 = now_s();
        ig_score(p, abc, nc, ig);
        times[k] = (now_s() - t0) * 1e3;
    }
    qsort(times, 21, sizeof *times, dcmp);
    free(ig);
    free(abc);
    ig_posterior_free(p);
    return times[10];
}

/* Runs one arm; adaptive != 0 selects by IG.  Fills pts[BATCHES]. */
static int run_arm(int adaptive, const AdaptiveSettings *st, Point *pts, double *score_ms)
{
    int *asked = malloc((size_t)(BATCHES * BATCH + HELD) * 3 * sizeof *asked);
    Triplet *resp = malloc((size_t)BATCHES * BATCH * REPS * sizeof *resp);
    size_t na = 0, nr = 0;
    double *K = NULL;
    /* The held-out triplets are never offered. */
    memcpy(asked, held, sizeof held);
    na = HELD;
    int *batch = NULL;
    size_t nb = 0;
    char *err = NULL;
    if (select_random(N, asked, na, BATCH, 2021, &batch, &nb, &err) < 0)
        return -1;
    for (int it = 0; it < batches; it++) {
        for (size_t q = 0; q < nb; q++) {
            int a = batch[3 * q], b = batch[3 * q + 1], c = batch[3 * q + 2];
            memcpy(asked + 3 * na++, batch + 3 * q, 3 * sizeof(int));
            for (int k = 0; k < REPS; k++)
                resp[nr++] = as_triplet(a, b, c, crowd(a, b, c, k));
        }
        free(batch);
        batch = NULL;
        /* Refit (and, adaptive, select the next batch). */
        AdaptiveResult res;
        if (adaptive_step(N, resp, nr, asked, na, BATCH, K, st, (uint64_t)it + 1, &res, &err) < 0) {
            fprintf(stderr, "bench: %s\n", err);
            free(err);
            return -1;
        }
        Point *pt = &pts[it];
        pt->responses = (int)nr;
        pt->d = res.d;
        pt->d_ig = res.d_ig;
        pt->theta = res.noise.theta;
        pt->mean_ig = res.mean_ig;
        pt->t_fit = res.t_fit;
        pt->t_post = res.t_posterior;
        pt->t_score = res.t_score;
        pt->t_total = res.t_total;
        evaluate(res.X, res.d, pt);
        free(K);
        K = res.K;
        res.K = NULL;
        if (adaptive) {
            batch = res.abc;
            nb = res.count;
            res.abc = NULL;
        } else if (select_random(N, asked, na, BATCH, 2021 + (uint64_t)it + 1, &batch, &nb, &err) < 0) {
            return -1;
        }
        if (score_ms && it == batches - 1)
            *score_ms = res.t_score * 1e3;
        printf("  %-8s batch %2d  responses %5d  d %d/%d  theta %.3f  held-out err %.4f  truth err %.4f"
               "  procrustes %.4f  mean IG %.5f  fit %.2fs post %.2fs score %.1fms step %.2fs\n",
               adaptive ? "adaptive" : "random", it + 1, pt->responses, pt->d, pt->d_ig, pt->theta,
               pt->held_err, pt->truth_err, pt->procrustes, pt->mean_ig, pt->t_fit, pt->t_post,
               pt->t_score * 1e3, pt->t_total);
        fflush(stdout);
        adaptive_result_clear(&res);
    }
    free(batch);
    free(K);
    free(asked);
    free(resp);
    return 0;
}

int main(void)
{
    const char *ns = getenv("BENCH_NOISE");
    noise_sd = ns ? atof(ns) : 0.5;
    Xrng r;
    xrng_seed(&r, 39);
    for (int q = 0; q < N * D_TRUE; q++)
        truth[q] = xrng_normal(&r);
    /* held-out set: distinct random triplets, majority of 5 responses */
    int *all = NULL;
    size_t nall = 0;
    select_random(N, NULL, 0, HELD, 777, &all, &nall, NULL);
    for (int q = 0; q < HELD; q++) {
        memcpy(held + 3 * q, all + 3 * q, 3 * sizeof(int));
        int votes[3] = {0, 0, 0};
        for (int k = 0; k < 5; k++)
            votes[crowd(held[3 * q], held[3 * q + 1], held[3 * q + 2], 100 + k)]++;
        held_label[q] = votes[0] >= votes[1] && votes[0] >= votes[2] ? 0 : (votes[1] >= votes[2] ? 1 : 2);
    }
    free(all);
    AdaptiveSettings st;
    adaptive_default_settings(&st);
    const char *ls = getenv("BENCH_LAMBDA");
    if (ls)
        st.lambda = atof(ls);
    const char *ds = getenv("BENCH_DIMS");
    if (ds)
        st.dimensions = atoi(ds);
    const char *is = getenv("BENCH_IGVAR");
    if (is)
        st.ig_variance_target = atof(is);
    const char *bs = getenv("BENCH_BATCHES");
    batches = bs ? atoi(bs) : BATCHES;
    printf("adaptive vs random: N=%d, %d-D truth, noise %.2f, %d batches x %d triplets x %d responses, lambda %g\n",
           N, D_TRUE, noise_sd, BATCHES, BATCH, REPS, st.lambda);
    static Point pa[BATCHES], pr[BATCHES];
    double score_ms = 0;
    double sms = scoring_ms();
    printf("IG scoring of all 9139 triplets (N=39, S=64, 4-D): median %.2f ms of 21 runs\n", sms);
    if (run_arm(1, &st, pa, &score_ms) < 0 || run_arm(0, &st, pr, NULL) < 0)
        return 1;
    /* The target: adaptive reaches random's final error with <= 2/3 of the
     * responses.  Held-out error is noisy (1,000 triplets with noisy
     * labels), so the noise-free truth error is reported too. */
    double ratio[2];
    for (int m = 0; m < 2; m++) {
        double fin = m ? pr[batches - 1].truth_err : pr[batches - 1].held_err;
        double need = responses_to_reach(pa, batches, fin, m);
        ratio[m] = need < 0 ? -1.0 : need / pr[batches - 1].responses;
        printf("random's final %s error %.4f after %d responses; adaptive reaches it after %s%.0f responses"
               " (ratio %.2f; target <= 0.67)\n",
               m ? "truth" : "held-out", fin, pr[batches - 1].responses, need < 0 ? "never, " : "", need,
               ratio[m]);
    }
    json_t *out = json_pack("{s:i,s:i,s:i,s:i,s:f,s:f,s:f,s:o,s:o,s:f,s:f}", "n", N, "truth_dims", D_TRUE,
                            "batch_size", BATCH, "responses_per_triplet", REPS, "noise", noise_sd,
                            "lambda", st.lambda, "ig_scoring_ms_all_9139", sms, "adaptive",
                            arm_json(pa, batches), "random", arm_json(pr, batches),
                            "ratio_held_out", ratio[0], "ratio_truth", ratio[1]);
    const char *jpath = getenv("BENCH_JSON") ? getenv("BENCH_JSON") : "build/bench_adaptive.json";
    const char *ppath = getenv("BENCH_PNG") ? getenv("BENCH_PNG") : "build/bench_adaptive.png";
    if (json_dump_file(out, jpath, JSON_INDENT(2)) == 0)
        printf("wrote %s\n", jpath);
    json_decref(out);
    if (plot_png(ppath, pa, pr, batches) == 0)
        printf("wrote %s\n", ppath);
    return 0;
}
