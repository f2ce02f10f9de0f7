/* bench_infogain.c: how noisy is the information-gain estimate, and how much
 * does a ranking depend on the sampling seed?
 *
 * Per N: a planted 4-D truth (standard normal coordinates), RESP random
 * triplets answered by a Thurstonian crowd (each distance of the truth plus
 * N(0, noise²), the closest pair wins), fitted by one adaptive step
 * (analysis/adaptive.h: GNMDS at the step's settings, embedding, noise θ), as
 * the server does between batches.  Then the IG of every one of the C(N,3)
 * triplets under:
 *   - a reference: independent draws, REF_M proposals, REF_S samples;
 *   - each configuration S:M:balanced of BENCH_CONFIGS under SEEDS seeds
 *     (S = 0: the automatic sample count; balanced 0/1: IgSettings.balanced).
 * Per configuration: the relative RMS error against the reference
 * (sqrt(mean (ig - ref)²) / mean ref), the Spearman rank correlation with
 * the reference and between pairs of seeds, the top-k overlap (k = 5, 50,
 * 400) with the reference and between pairs of seeds (mean, min-max), and
 * the CPU time of the posterior build (2 threads: summed over both) and of
 * scoring all candidates (one thread).
 *
 * Environment: BENCH_N (comma list, default 39,100), BENCH_RESP (responses,
 * default 3000), BENCH_NOISE (0.2), BENCH_SEEDS (5), BENCH_CONFIGS
 * (default "64:64:0,64:512:0,64:64:1,64:512:1,128:64:1,256:64:1,0:64:1"), BENCH_REF_S
 * (4096 at N <= 60, else 2048), BENCH_REF_M (8192).
 * Not a timed test: it prints figures.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "adaptive.h"
#include "batch_select.h"
#include "infogain.h"
#include "xrng.h"
#include "bench_clock.h"

#define D_TRUE 4
#define MAX_SEEDS 16
#define MAX_CONF 16

static const int topk[] = {5, 50, 400};
#define NTOP 3

static double edist(const double *X, int a, int b)
{
    double s = 0;
    for (int k = 0; k < D_TRUE; k++)
        s += (X[a * D_TRUE + k] - X[b * D_TRUE + k]) * (X[a * D_TRUE + k] - X[b * D_TRUE + k]);
    return sqrt(s);
}

static const double *g_key;
static int cmp_desc(const void *x, const void *y)
{
    double a = g_key[*(const int *)x], b = g_key[*(const int *)y];
    return a > b ? -1 : a < b ? 1 : (*(const int *)x - *(const int *)y);
}

/* order[nc]: indices by decreasing v; rank[nc]: average ranks (ties). */
static void ranks(const double *v, size_t nc, int *order, double *rank)
{
    for (size_t q = 0; q < nc; q++)
        order[q] = (int)q;
    g_key = v;
    qsort(order, nc, sizeof *order, cmp_desc);
    for (size_t q = 0; q < nc;) {
        size_t e = q + 1;
        while (e < nc && v[order[e]] == v[order[q]])
            e++;
        for (size_t j = q; j < e; j++)
            rank[order[j]] = 0.5 * (double)(q + e - 1);
        q = e;
    }
}

static double spearman(const double *ra, const double *rb, size_t nc)
{
    double ma = 0, mb = 0;
    for (size_t q = 0; q < nc; q++) {
        ma += ra[q];
        mb += rb[q];
    }
    ma /= nc;
    mb /= nc;
    double sab = 0, saa = 0, sbb = 0;
    for (size_t q = 0; q < nc; q++) {
        sab += (ra[q] - ma) * (rb[q] - mb);
        saa += (ra[q] - ma) * (ra[q] - ma);
        sbb += (rb[q] - mb) * (rb[q] - mb);
    }
    return sab / sqrt(saa * sbb);
}

static int overlap(const int *oa, const int *ob, int k, size_t nc, char *mark)
{
    memset(mark, 0, nc);
    for (int q = 0; q < k; q++)
        mark[oa[q]] = 1;
    int c = 0;
    for (int q = 0; q < k; q++)
        c += mark[ob[q]];
    return c;
}

typedef struct {
    double n, sum, mn, mx;
} Stat;

static void st_add(Stat *s, double v)
{
    if (s->n == 0)
        s->mn = s->mx = v;
    s->n++;
    s->sum += v;
    s->mn = fmin(s->mn, v);
    s->mx = fmax(s->mx, v);
}

static void st_print(const char *fmt, const Stat *s)
{
    char a[32], b[32], c[32];
    snprintf(a, sizeof a, fmt, s->sum / s->n);
    snprintf(b, sizeof b, fmt, s->mn);
    snprintf(c, sizeof c, fmt, s->mx);
    printf(" %s [%s-%s]", a, b, c);
}

static int env_int(const char *k, int def)
{
    const char *v = getenv(k);
    return v && *v ? atoi(v) : def;
}

/* Scores all candidates under settings st; returns 0, fills ig, times. */
static int score_all(const RespModel *m, const double *X, int n, int d, const Triplet *t, size_t nt,
                     const IgSettings *st, const int *abc, size_t nc, double *ig, double *t_build,
                     double *t_score)
{
    IgPosterior *p = NULL;
    char *err = NULL;
    double c0 = cpu_s();
    if (ig_posterior_build(m, X, n, d, t, nt, st, &p, NULL, &err) < 0) {
        fprintf(stderr, "bench_infogain: %s\n", err);
        free(err);
        return -1;
    }
    double c1 = cpu_s(), s0 = thread_cpu_s();
    ig_score(p, abc, nc, ig);
    *t_score = thread_cpu_s() - s0;
    *t_build = c1 - c0;
    ig_posterior_free(p);
    return 0;
}

static int run_n(int n, int nresp, double noise, int nseeds, const char *configs)
{
    Xrng r;
    xrng_seed(&r, 1000 + (uint64_t)n);
    double *truth = malloc((size_t)n * D_TRUE * sizeof *truth);
    for (int q = 0; q < n * D_TRUE; q++)
        truth[q] = xrng_normal(&r);
    Triplet *resp = malloc((size_t)nresp * sizeof *resp);
    for (int q = 0; q < nresp; q++) {
        int a = (int)(xrng_uniform(&r) * n), b, c;
        do
            b = (int)(xrng_uniform(&r) * n);
        while (b == a);
        do
            c = (int)(xrng_uniform(&r) * n);
        while (c == a || c == b);
        double d0 = edist(truth, a, b) + noise * xrng_normal(&r);
        double d1 = edist(truth, a, c) + noise * xrng_normal(&r);
        double d2 = edist(truth, b, c) + noise * xrng_normal(&r);
        resp[q] = d0 <= d1 && d0 <= d2 ? (Triplet){a, b, c, TRIPLET_ODD, 1}
                  : d1 <= d2           ? (Triplet){a, c, b, TRIPLET_ODD, 1}
                                       : (Triplet){b, c, a, TRIPLET_ODD, 1};
    }
    AdaptiveSettings as;
    adaptive_default_settings(&as);
    AdaptiveResult ar;
    char *err = NULL;
    if (adaptive_step(n, resp, (size_t)nresp, NULL, 0, 1, NULL, &as, 1, &ar, &err) < 0) {
        fprintf(stderr, "bench_infogain: %s\n", err);
        free(err);
        return -1;
    }
    int d = ar.d_ig;
    double *X = malloc((size_t)n * d * sizeof *X);
    for (int i = 0; i < n; i++)
        memcpy(X + (size_t)i * d, ar.X + (size_t)i * ar.d, (size_t)d * sizeof *X);
    RespModel m = {as.model, ar.noise.theta};
    size_t nc = (size_t)n * (n - 1) * (n - 2) / 6, q = 0;
    int *abc = malloc(nc * 3 * sizeof *abc);
    for (int a = 0; a < n; a++)
        for (int b = a + 1; b < n; b++)
            for (int c = b + 1; c < n; c++, q++) {
                abc[3 * q] = a;
                abc[3 * q + 1] = b;
                abc[3 * q + 2] = c;
            }
    printf("N = %d: %d responses (noise %.2g), fitted d = %d (IG model d = %d), theta = %.4g, "
           "%zu candidates\n",
           n, nresp, noise, ar.d, d, m.theta, nc);
    adaptive_result_clear(&ar);

    IgSettings ref;
    ig_default_settings(&ref);
    ref.samples = env_int("BENCH_REF_S", n <= 60 ? 4096 : 2048);
    ref.proposals = env_int("BENCH_REF_M", 8192);
    ref.balanced = 0;
    ref.seed = 424242;
    double *rig = malloc(nc * sizeof *rig), *rrank = malloc(nc * sizeof *rrank), tb, ts;
    int *rord = malloc(nc * sizeof *rord);
    char *mark = malloc(nc);
    if (score_all(&m, X, n, d, resp, (size_t)nresp, &ref, abc, nc, rig, &tb, &ts) < 0)
        return -1;
    ranks(rig, nc, rord, rrank);
    double rmean = 0;
    for (q = 0; q < nc; q++)
        rmean += rig[q] / nc;
    printf("  reference S = %d, M = %d, independent draws: mean IG %.4f bits, top-400 IG >= %.4f "
           "(build %.2f s, score %.2f s CPU)\n",
           ref.samples, ref.proposals, rmean, rig[rord[399 < nc ? 399 : nc - 1]], tb, ts);
    printf("  %-12s %-22s %-22s %-22s %-16s %-16s %-16s %-14s %-14s %-16s %-16s %-16s\n", "S:M:bal",
           "rel.err", "rho(ref)", "rho(seeds)", "top5(ref)", "top50(ref)", "top400(ref)",
           "build ms", "score ms", "top5(seeds)", "top50(seeds)", "top400(seeds)");

    double *ig = malloc((size_t)nseeds * nc * sizeof *ig), *rk = malloc((size_t)nseeds * nc * sizeof *rk);
    int *ord = malloc((size_t)nseeds * nc * sizeof *ord);
    char buf[512];
    snprintf(buf, sizeof buf, "%s", configs);
    for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        IgSettings st;
        ig_default_settings(&st);
        int S, M, bal;
        if (sscanf(tok, "%d:%d:%d", &S, &M, &bal) != 3) {
            fprintf(stderr, "bench_infogain: bad config %s (S:M:balanced)\n", tok);
            return -1;
        }
        st.samples = S;
        st.proposals = M;
        st.balanced = bal;
        Stat rel = {0}, rho = {0}, rhos = {0}, tbs = {0}, tss = {0}, ovr[NTOP] = {{0}}, ovs[NTOP] = {{0}};
        for (int sd = 0; sd < nseeds; sd++) {
            st.seed = 1 + (uint64_t)sd * 7919;
            double *v = ig + (size_t)sd * nc;
            if (score_all(&m, X, n, d, resp, (size_t)nresp, &st, abc, nc, v, &tb, &ts) < 0)
                return -1;
            st_add(&tbs, 1e3 * tb);
            st_add(&tss, 1e3 * ts);
            ranks(v, nc, ord + (size_t)sd * nc, rk + (size_t)sd * nc);
            double se = 0;
            for (q = 0; q < nc; q++)
                se += (v[q] - rig[q]) * (v[q] - rig[q]);
            st_add(&rel, 100 * sqrt(se / nc) / rmean);
            st_add(&rho, spearman(rk + (size_t)sd * nc, rrank, nc));
            for (int k = 0; k < NTOP; k++)
                st_add(&ovr[k], overlap(rord, ord + (size_t)sd * nc, topk[k], nc, mark));
            for (int o = 0; o < sd; o++) {
                st_add(&rhos, spearman(rk + (size_t)sd * nc, rk + (size_t)o * nc, nc));
                for (int k = 0; k < NTOP; k++)
                    st_add(&ovs[k], overlap(ord + (size_t)o * nc, ord + (size_t)sd * nc, topk[k], nc, mark));
            }
        }
        printf("  %-12s", tok);
        st_print("%.1f%%", &rel);
        st_print("%.3f", &rho);
        st_print("%.3f", &rhos);
        for (int k = 0; k < NTOP; k++)
            st_print("%.0f", &ovr[k]);
        st_print("%.0f", &tbs);
        st_print("%.0f", &tss);
        for (int k = 0; k < NTOP; k++)
            st_print("%.0f", &ovs[k]);
        printf("\n");
        fflush(stdout);
    }
    free(ig);
    free(rk);
    free(ord);
    free(rig);
    free(rrank);
    free(rord);
    free(mark);
    free(abc);
    free(X);
    free(resp);
    free(truth);
    return 0;
}

int main(void)
{
    const char *ns = getenv("BENCH_N");
    const char *configs = getenv("BENCH_CONFIGS");
    const char *noise_s = getenv("BENCH_NOISE");
    char buf[128];
    snprintf(buf, sizeof buf, "%s", ns && *ns ? ns : "39,100");
    if (!configs || !*configs)
        configs = "64:64:0,64:512:0,64:64:1,64:512:1,128:64:1,256:64:1,0:64:1";
    double noise = noise_s && *noise_s ? atof(noise_s) : 0.2;
    int nresp = env_int("BENCH_RESP", 3000), nseeds = env_int("BENCH_SEEDS", 5);
    if (nseeds < 2 || nseeds > MAX_SEEDS) {
        fprintf(stderr, "bench_infogain: BENCH_SEEDS must be in [2, %d]\n", MAX_SEEDS);
        return 1;
    }
    printf("bench_infogain: IG of every triplet vs a reference posterior; mean [min-max] over %d seeds "
           "(seed pairs for the between-seed columns)\n",
           nseeds);
    int nlist[16], nn = 0;
    for (char *tok = strtok(buf, ","); tok && nn < 16; tok = strtok(NULL, ","))
        nlist[nn++] = atoi(tok);
    for (int k = 0; k < nn; k++)
        if (run_n(nlist[k], nresp, noise, nseeds, configs) < 0)
            return 1;
    return 0;
}
