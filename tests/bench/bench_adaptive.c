/* bench_adaptive.c: adaptive (information gain) vs random triplet selection,
 * measured in what a researcher pays for: paid sessions (HITs), counting the
 * ones that training and validation reject.
 *
 * Grid: N stimuli x crowd noise x seeds.  Each seed plants a 4-D truth
 * (standard normal coordinates; or BENCH_TRUTH's), draws a held-out set of HELD triplets that
 * neither arm is ever offered, and plays both arms with batches of BATCH
 * triplets x REPS accepted responses.
 *
 * The protocol model follows the server (server/store/store_session.c): a session
 * is TRAIN training trials (at most TRAIN_MAX_ERR errors), TEST test trials
 * and VAL validation repeats, judged by the server's fair rule (BENCH_SCREEN,
 * below).  Test trials go to the current batch's least-answered triplets
 * (ties at random); under adaptive batches (BENCH_ANCHORS) the first VAL test
 * trials of a session that starts while the batch is young are anchors, drawn uniformly from
 * the better half of batch 1 (random) as the newest fit ranks it by predicted
 * repeat consistency (analysis/anchor_rank.h), and validation repeats only
 * those, as the server does; otherwise the repeats are of the session's own
 * test trials in the better half.  Anchors are test trials: their answers are
 * fitted, as the server's.  The crowd: 90% diligent (a Thurstonian observer: each of
 * the three distances of the truth plus N(0, noise²), the closest pair wins),
 * 5% random clickers, 5% inconsistent workers (diligent, but a repeat never
 * matches).  Every session started is paid; only accepted sessions' test
 * answers are used.  Both arms draw the worker types from the same stream.
 *
 * Per batch and arm: accepted responses, paid sessions, and the error on the
 * held-out triplets against the noise-free truth (the fraction whose
 * closest pair the embedding gets wrong).  Per cell: random's final error,
 * the responses and paid sessions adaptive needs to reach it (linear
 * interpolation between batches) as ratios to random's, the honest-worker
 * rejection rate of each arm, the largest per-batch excess of adaptive's
 * error over random's, and the adaptive step time.
 *
 * Settings (environment): BENCH_FULL=1 runs N 39,60,100 x noise 0.1,0.2,0.5;
 * the default (quick) runs N 39 x noise 0.2,0.5.  BENCH_N, BENCH_NOISE
 * (comma lists), BENCH_SEEDS (3), BENCH_BATCHES (15), BENCH_LAMBDA,
 * BENCH_DIMS, BENCH_TOL and BENCH_MAXCPU (the refits' GNMDS tolerance and
 * CPU budget; default the adaptive step's), BENCH_LAMRESP, BENCH_LAMPOW (λ's
 * rule; default the server's 30000, 0.5), BENCH_MINAGREE (min_agreement;
 * default the server's 0.65), BENCH_TRUTH=merl (the truth is the 5-D fit of
 * ../shared/data/merl100's votes, fitted here; skipped without them),
 * BENCH_AGREE (agreement levels, comma list, instead of BENCH_NOISE: the
 * noise is calibrated to each), BENCH_RESCORE (sampling.rescore_asked; default the library's, 0),
 * BENCH_REFINE (AdaptiveSettings.refine_iterations; 0 = the GNMDS fit's X unrefined),
 * BENCH_ANCHORS (4, the default, the server's: under the fair rule ranked
 * anchors only for a session that starts while some triplet of the batch has
 * fewer than BENCH_ANCHORMIN (1) answers, else as 3; under the paper's rule as
 * 1; 1 = ranked anchors in every session; 0 = repeats of any test trial, the
 * protocol before anchors; 2 = anchors uniform over batch 1, unranked; 3 = no
 * anchors, repeats of the session's own test trials the fit ranks clear), BENCH_ANCHORN (anchors per session, VAL: the validation
 * repeats draw from all of them, the rest are fitted only), BENCH_SCREEN (fair, the default: the server's fair rule
 * (server/study/screen.h) decides, its repeats test against the honest minimum
 * and its agreement test against every earlier session's answers with the
 * newest fit as prior; paper: at least MIN_CONS of the repeats consistent),
 * BENCH_BATCH (400: triplets per adaptive batch after the first, a divisor
 * of 400; the adaptive arm then plays 1 + 14 x 400 / BENCH_BATCH batches,
 * the same total), BENCH_FIRST (400: triplets of the adaptive arm's first
 * batch, a prefix of the random arm's; BENCH_FIRST=BENCH_BATCH is what
 * sampling.batch_size does in the server, which sizes every batch), BENCH_REPS (5: accepted responses per triplet, in both
 * arms; a batch is then 2,000 / BENCH_REPS triplets), BENCH_RANKRAND (1, the default;
 * the random arm's validation repeats come from the test trials whose
 * triplet is in the better half of its batch by the newest fit, the
 * anchors' rule applied to a random-selector study), BENCH_FITVAL (0; 1: both arms also fit the validation
 * repeats' answers of accepted sessions),
 * BENCH_EARLY (1; below 1, the step that chooses the next batch sees only
 * this share of the last batch's responses, as the server's
 * sampling.early_start; the errors are then of a fit on every response).
 * Writes build/bench_adaptive.json.  Not a timed test: it prints figures.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <jansson.h>

#include "adaptive.h"
#include "embedding.h"
#include "gnmds.h"
#include "responses_io.h"
#include "anchor_rank.h"
#include "batch_select.h"
#include "infogain.h"
#include "screen.h"
#include "xrng.h"
#include "bench_clock.h"

#define D_TRUE 4
#define BATCH_RESPONSES 2000 /* accepted responses per batch (the paper: 400 x 5) */
#define MAX_BATCHES 128
#define HELD 1000
/* The error is measured on EVAL distinct random triplets (all of them when
 * C(N,3) is smaller), asked or not: at 4% error 1,000 triplets alone read
 * it to +-0.6 pp, more than the arms differ by. */
#define EVAL 20000
#define TRAIN 10
#define TRAIN_MAX_ERR 2
#define TEST 100
#define VAL 10
#define MIN_CONS 0.8
#define MAX_SEEDS 10

enum { W_DILIGENT, W_RANDOM, W_INCONSISTENT };

/* One cell's world: truth, held-out set, answer counters. */
typedef struct {
    int n, d;               /* stimuli, truth dimensions */
    double noise;
    uint64_t seed;
    double *truth;          /* n x d */
    int held[HELD * 3];
    int held_label[HELD];   /* noise-free closest pair: 0 ab, 1 ac, 2 bc */
    int *eval, *eval_label; /* the EVAL triplets (3 ints each) and their closest pairs */
    size_t neval;
    unsigned short *kcount; /* answers so far per triplet rank (the crowd's k) */
    unsigned short *votes;  /* BENCH_SCREEN fair: every session's test answers so far per triplet
                               rank and outcome (3 per rank), whatever the session's outcome:
                               the agreement test's crowd reference, as the server's */
} World;

/* BENCH_ANCHORS: the validation repeats under adaptive batches. */
enum { ANCHORS_NONE, ANCHORS_RANKED, ANCHORS_UNIFORM, ANCHORS_OWN, ANCHORS_YOUNG };
/* BENCH_ANCHORS 4 (the server's under the fair rule): a session gets anchors
 * while some triplet of the current batch has fewer than anchor_min
 * (BENCH_ANCHORMIN) accepted answers, i.e. while its own test trials would
 * have a thin crowd reference; otherwise as 3. */
static int anchor_min = 1;

static int batches = 15, use_rescore = -1, use_anchors = ANCHORS_YOUNG;
static int reps = 5;        /* BENCH_REPS: accepted responses per triplet */
static int rbatch = 400;    /* triplets per random batch (and the first): BATCH_RESPONSES / reps */
static int abatch;          /* BENCH_BATCH: triplets per adaptive batch after the first (rbatch) */
static int afirst;          /* BENCH_FIRST: triplets of the adaptive arm's first batch (rbatch), the
                               first of the random arm's (the server's batch_size sizes every batch) */
static int fit_val;        /* BENCH_FITVAL: validation repeats' answers are fitted too */
static int rank_random = 1; /* BENCH_RANKRAND: the random arm's repeats from the better half of
                              its batch by the newest fit (anchor_rank.h), not from any trial */
static double early = 1; /* BENCH_EARLY: the share of a batch's responses the adaptive step sees */
static int epig_from;     /* BENCH_EPIGFROM: > 0, batches before this one are chosen by IG drawn
                             with sample power 1 (the young model), EPIG as set from it on */
static int switch_at;     /* BENCH_SWITCH: > 0, batches from this one on are random in the adaptive arm */
static int anchors_per_session = VAL; /* BENCH_ANCHORN: anchors per session (at least VAL) */
static int fair = 1;      /* BENCH_SCREEN: 1 (fair) the server's fair rule decides a session
                             (server/study/screen.h: repeats against the honest minimum,
                             agreement with the crowd and the newest fit); 0 (paper) at least
                             MIN_CONS of the repeats consistent */

static double edist(const double *X, int d, int a, int b)
{
    double s = 0;
    for (int k = 0; k < d; k++)
        s += (X[a * d + k] - X[b * d + k]) * (X[a * d + k] - X[b * d + k]);
    return sqrt(s);
}

static int predict(const double *X, int d, int a, int b, int c)
{
    double d0 = edist(X, d, a, b), d1 = edist(X, d, a, c), d2 = edist(X, d, b, c);
    return d0 < d1 && d0 < d2 ? 0 : (d1 < d2 ? 1 : 2);
}

/* The k-th crowd answer to {a<b<c} (a function of the triplet and k only). */
static int crowd(const World *w, int a, int b, int c, int k)
{
    Xrng r;
    xrng_seed(&r, (select_rank(a, b, c) * 977 + (uint64_t)k + 12345) ^ (w->seed * 0x9e3779b97f4a7c15ULL));
    double d0 = edist(w->truth, w->d, a, b) + w->noise * xrng_normal(&r);
    double d1 = edist(w->truth, w->d, a, c) + w->noise * xrng_normal(&r);
    double d2 = edist(w->truth, w->d, b, c) + w->noise * xrng_normal(&r);
    return d0 <= d1 && d0 <= d2 ? 0 : (d1 <= d2 ? 1 : 2);
}

/* The mean over the triplets abc[3*nt] of the share of 24 crowd answers
 * (never played: k from 60000) that pick the truth's closest pair: how clear
 * a batch's questions are to the crowd. */
static double batch_clarity(const World *w, const int *abc, size_t nt)
{
    double s = 0;
    for (size_t q = 0; q < nt; q++) {
        int a = abc[3 * q], b = abc[3 * q + 1], c = abc[3 * q + 2], hit = 0;
        int truth = predict(w->truth, w->d, a, b, c);
        for (int k = 0; k < 24; k++)
            hit += crowd(w, a, b, c, 60000 + k) == truth;
        s += hit / 24.0;
    }
    return nt ? s / nt : 0;
}

static int next_answer(World *w, const int *t)
{
    uint64_t r = select_rank(t[0], t[1], t[2]);
    return crowd(w, t[0], t[1], t[2], w->kcount[r]++);
}

static Triplet as_triplet(const int *t, int ans)
{
    int a = t[0], b = t[1], c = t[2];
    return ans == 0 ? (Triplet){a, b, c, TRIPLET_ODD, 1}
           : ans == 1 ? (Triplet){a, c, b, TRIPLET_ODD, 1}
                      : (Triplet){b, c, a, TRIPLET_ODD, 1};
}

static double held_error(const World *w, const double *X, int d)
{
    size_t wrong = 0;
    for (size_t q = 0; q < w->neval; q++)
        wrong += predict(X, d, w->eval[3 * q], w->eval[3 * q + 1], w->eval[3 * q + 2]) != w->eval_label[q];
    return (double)wrong / (double)w->neval;
}

/* A JSON number, or null for NaN (jansson refuses NaN). */
static json_t *jnum(double v)
{
    return isfinite(v) ? json_real(v) : json_null();
}

typedef struct {
    int responses, sessions, d;
    double err, step_s, step_cpu_s, mean_ig, gap, lambda, agreement;
    int hedged;
    int limited; /* the refit stopped at its CPU budget before the gap */
    double clarity; /* the next batch's mean share of crowd answers picking the truth's
                       closest pair (1/3: coin flips among three) */
} Point;

typedef struct {
    Point pt[MAX_BATCHES];
    int nb; /* batches played */
    int honest_sessions, honest_rejected;
    int scripts, scripts_accepted; /* random clickers past training, and inconsistent workers */
    int anchored;                  /* sessions served anchors */
    int bare_weak;                 /* sessions without anchors whose agreement test was weak */
    int sessions, rejected_training, rejected_validation;
    double step_cpu_total_s; /* every step's CPU time, the first (cold) one included */
    int fallbacks;           /* adaptive steps that failed, so that the batch was random */
} Arm;

/* A batch under collection: triplets and accepted answers per triplet. */
typedef struct {
    int n;
    int *abc;
    int *acc;
    unsigned char *clear; /* BENCH_RANKRAND: 1 for the entries validation may repeat, or NULL */
} Pool;

/* The k least-answered entries of p (ties at random), avoiding ranks in
 * taken[ntaken]; their indices into out[].  Returns how many. */
static int least_answered(const Pool *p, int k, Xrng *r, const uint64_t *taken, int ntaken, int *out)
{
    int got = 0;
    double *key = malloc((size_t)p->n * sizeof *key);
    int *idx = malloc((size_t)p->n * sizeof *idx);
    for (int i = 0; i < p->n; i++) {
        key[i] = p->acc[i] + xrng_uniform(r) * 0.5;
        idx[i] = i;
    }
    /* partial selection sort is fine at these sizes: sort indices by key */
    for (int i = 1; i < p->n; i++) {
        int v = idx[i];
        int j = i - 1;
        while (j >= 0 && key[idx[j]] > key[v]) {
            idx[j + 1] = idx[j];
            j--;
        }
        idx[j + 1] = v;
    }
    for (int i = 0; i < p->n && got < k; i++) {
        const int *t = p->abc + 3 * idx[i];
        uint64_t rk = select_rank(t[0], t[1], t[2]);
        int dup = 0;
        for (int q = 0; q < ntaken && !dup; q++)
            dup = taken[q] == rk;
        if (!dup)
            out[got++] = idx[i];
    }
    free(key);
    free(idx);
    return got;
}

static int pool_done(const Pool *p)
{
    for (int i = 0; i < p->n; i++)
        if (p->acc[i] < reps)
            return 0;
    return 1;
}

/* The fair rule on one finished session (server/store/store_screen.c): its
 * ok consistent repeats of the test trials rep_of[nval] against the honest
 * minimum, and its test answers ans[ntest] to tri[] against the other
 * sessions' answers so far with the newest fit (K, m; K NULL: none) as a
 * prior (screen_reference).  The answers then join the crowd,
 * whatever the outcome.  *weak: the agreement test was below full strength
 * (untested, or its threshold lowered).  1 accepted, 0 rejected. */
static int fair_accepts(World *w, const double *K, const RespModel *m, const int *const *tri,
                        const int *ans, int ntest, const int *rep_of, int nval, int ok, int *weak)
{
    double h[VAL];
    for (int q = 0; q < nval; q++)
        h[q] = screen_honest_consistency(K ? anchor_consistency(m, K, w->n, tri[rep_of[q]]) : -1);
    ScreenAgree a;
    memset(&a, 0, sizeof a);
    /* A session's test triplets are distinct, so each trial's reference is
     * the others' answers even as the session's own join the crowd. */
    for (int q = 0; q < ntest; q++) {
        unsigned short *v = w->votes + 3 * select_rank(tri[q][0], tri[q][1], tri[q][2]);
        double crowd[3] = {v[0], v[1], v[2]}, fit[3], p[3];
        if (K)
            anchor_probs(m, K, w->n, tri[q], fit);
        screen_reference(crowd, K ? fit : NULL, p);
        screen_agree_add(&a, p, ans[q]);
        v[ans[q]]++;
    }
    int tested = screen_agree_tested(&a);
    *weak = !tested || screen_agree_min(&a) < SCREEN_Z_AGREE - 1e-9;
    int agree_ok = !tested || screen_agree_z(&a) >= screen_agree_min(&a);
    return ok >= screen_repeats_min(h, nval) && agree_ok;
}

/* Plays sessions until the current batch cur is complete; appends accepted
 * test answers to resp (and with fit_val the validation repeats' answers).
 * b1 is batch 1; the anchors are drawn uniformly from its entries
 * apool[napool] (napool 0: no anchors). */
static void collect(World *w, Pool *cur, Pool *b1, const size_t *apool, int napool, const double *K,
                    const RespModel *m, Xrng *types, Xrng *r, Triplet *resp, size_t *nr, Arm *arm)
{
    int ti[TEST], ai[TEST], ans[TEST], nt, rep_ans[VAL], rep_of[VAL];
    uint64_t taken[TEST];
    while (!pool_done(cur)) {
        double u = xrng_uniform(types);
        int type = u < 0.9 ? W_DILIGENT : u < 0.95 ? W_RANDOM : W_INCONSISTENT;
        arm->sessions++;
        if (type == W_DILIGENT)
            arm->honest_sessions++;
        if (type == W_RANDOM) { /* training: each answer right with probability 1/3 */
            int errors = 0;
            for (int q = 0; q < TRAIN; q++)
                errors += xrng_below(types, 3) != 0;
            if (errors > TRAIN_MAX_ERR) {
                arm->rejected_training++;
                continue;
            }
        }
        arm->scripts += type != W_DILIGENT;
        /* Anchors uniformly from the pool (as the server: least-answered would
         * re-serve the ones that got honest workers rejected); under
         * BENCH_ANCHORS 4 and the fair rule only while the batch is young. */
        int na = 0, want = napool > 0 ? anchors_per_session : 0;
        if (want && fair && use_anchors == ANCHORS_YOUNG) {
            int young = 0;
            for (int q = 0; q < cur->n && !young; q++)
                young = cur->acc[q] < anchor_min;
            want = young ? want : 0;
        }
        arm->anchored += want > 0;
        while (na < want && na < napool) {
            int x = (int)apool[xrng_below(r, (uint64_t)napool)], dup = 0;
            for (int q = 0; q < na && !dup; q++)
                dup = ai[q] == x;
            if (!dup)
                ai[na++] = x;
        }
        for (int q = 0; q < na; q++) {
            const int *t = b1->abc + 3 * ai[q];
            taken[q] = select_rank(t[0], t[1], t[2]);
        }
        nt = least_answered(cur, TEST - na, r, taken, na, ti);
        /* The session's test triplets: anchors first, then the batch's. */
        const int *tri[TEST];
        for (int q = 0; q < na; q++)
            tri[q] = b1->abc + 3 * ai[q];
        for (int q = 0; q < nt; q++)
            tri[na + q] = cur->abc + 3 * ti[q];
        int ntest = na + nt;
        for (int q = 0; q < ntest; q++)
            ans[q] = type == W_RANDOM ? (int)xrng_below(r, 3) : next_answer(w, tri[q]);
        /* Validation: VAL distinct repeats of anchors, or of any test trial
         * (with cur->clear, of those the fit ranks clear if there are VAL). */
        int elig = na > 0 ? na : ntest, order[TEST];
        for (int q = 0; q < elig; q++)
            order[q] = q;
        if (na == 0 && cur->clear) {
            int m = 0;
            for (int q = 0; q < nt; q++)
                if (cur->clear[ti[q]])
                    order[m++] = q;
            if (m >= VAL)
                elig = m;
            else
                for (int q = 0; q < elig; q++)
                    order[q] = q;
        }
        int nval = VAL < elig ? VAL : elig, ok = 0;
        for (int q = 0; q < nval; q++) {
            int j = q + (int)xrng_below(r, (uint64_t)(elig - q));
            int x = order[q];
            order[q] = order[j];
            order[j] = x;
            int o = order[q], rep;
            if (type == W_RANDOM)
                rep = (int)xrng_below(r, 3);
            else if (type == W_INCONSISTENT)
                rep = (ans[o] + 1 + (int)xrng_below(r, 2)) % 3;
            else
                rep = next_answer(w, tri[o]);
            ok += rep == ans[o];
            rep_ans[q] = rep;
            rep_of[q] = o;
        }
        int weak = 0, accept = fair ? fair_accepts(w, K, m, tri, ans, ntest, rep_of, nval, ok, &weak)
                                    : !(nval > 0 && (double)ok / nval < MIN_CONS - 1e-12);
        arm->bare_weak += fair && weak && na == 0 && napool > 0;
        if (!accept) {
            arm->rejected_validation++;
            if (type == W_DILIGENT)
                arm->honest_rejected++;
            continue;
        }
        arm->scripts_accepted += type != W_DILIGENT;
        for (int q = 0; q < ntest; q++)
            resp[(*nr)++] = as_triplet(tri[q], ans[q]);
        for (int q = 0; fit_val && q < nval; q++)
            resp[(*nr)++] = as_triplet(tri[rep_of[q]], rep_ans[q]);
        for (int q = 0; q < na; q++)
            b1->acc[ai[q]]++;
        for (int q = 0; q < nt; q++)
            cur->acc[ti[q]]++;
    }
}

static int pool_set(Pool *p, int *abc, int n)
{
    free(p->abc);
    free(p->acc);
    free(p->clear);
    p->clear = NULL;
    p->abc = abc;
    p->n = n;
    p->acc = calloc((size_t)n + 1, sizeof *p->acc);
    return p->acc ? 0 : -1;
}

/* The batches an arm plays: random ones are rbatch triplets; adaptive ones
 * after the first are abatch, as many as give the same total. */
static int arm_batches(int adaptive)
{
    return adaptive ? 1 + (batches * rbatch - afirst) / abatch : batches;
}

/* The adaptive batch that ends where random batch i (0-based) ends, at the
 * same number of planned triplets. */
static int aligned(int i)
{
    return (rbatch * (i + 1) - afirst) / abatch;
}

/* The anchor pool for the next adaptive batch: batch 1's entries, all
 * (uniform) or the better share by the newest fit (K, theta), as the
 * server's (server/store/store_anchor.c, analysis/anchor_rank.h).  Returns the
 * pool's size, 0 for no anchors, -1 + *err. */
static long anchor_pool(const World *w, const Pool *b1, const double *K, const AdaptiveSettings *st,
                        double theta, size_t *pool, char **err)
{
    if (use_anchors == ANCHORS_NONE || use_anchors == ANCHORS_OWN)
        return 0;
    if (use_anchors == ANCHORS_UNIFORM || !K) {
        for (int q = 0; q < b1->n; q++)
            pool[q] = (size_t)q;
        return b1->n;
    }
    RespModel m = {st->model, theta};
    return anchor_rank(&m, K, w->n, b1->abc, (size_t)b1->n, VAL, pool, err);
}

/* One arm of one cell. */
static int run_arm(World *w, int adaptive, const AdaptiveSettings *st0, Arm *arm)
{
    memset(arm, 0, sizeof *arm);
    memset(w->kcount, 0, (size_t)select_num_triplets(w->n) * sizeof *w->kcount);
    memset(w->votes, 0, 3 * (size_t)select_num_triplets(w->n) * sizeof *w->votes);
    AdaptiveSettings st = *st0;
    st.exclude = w->held;
    st.nexclude = HELD;
    int nb_arm = arm_batches(adaptive), bsize = adaptive ? abatch : rbatch;
    /* Room for every answer: reps per triplet, the validation repeats, and a
     * batch's last session overshooting by a whole session. */
    size_t cap = (size_t)batches * rbatch * reps * 3 + (size_t)nb_arm * (TEST + VAL) + 100000;
    Triplet *resp = malloc(cap * sizeof *resp);
    int *asked = malloc(((size_t)rbatch + (size_t)nb_arm * (size_t)bsize + HELD) * 3 * sizeof *asked);
    size_t *apool = malloc(rbatch * sizeof *apool);
    long napool = 0;
    double theta = 0;
    size_t nr = 0, na = HELD;
    memcpy(asked, w->held, sizeof w->held);
    Xrng types, r;
    xrng_seed(&types, w->seed * 31 + 7); /* the same crowd in both arms */
    xrng_seed(&r, w->seed * 37 + (uint64_t)adaptive);
    Pool cur = {0}, b1 = {0};
    int *abc = NULL;
    size_t nb = 0;
    double *K = NULL;
    char *err = NULL;
    int rc = -1, fallback = 0; /* the current batch is the server's random fallback */
    if (select_random(w->n, asked, na, adaptive ? afirst : rbatch, w->seed + 2021, &abc, &nb, &err) < 0)
        goto done;
    int *abc1 = malloc(nb * 3 * sizeof *abc1);
    memcpy(abc1, abc, nb * 3 * sizeof *abc1);
    pool_set(&b1, abc1, (int)nb);
    pool_set(&cur, abc, (int)nb);
    for (int it = 0; it < nb_arm; it++) {
        for (int q = 0; q < cur.n; q++)
            memcpy(asked + 3 * na++, cur.abc + 3 * q, 3 * sizeof(int));
        /* Batch 1 is the anchors' own batch; random arms need no anchors. */
        size_t nr0 = nr;
        if (adaptive && it > 0 && (napool = anchor_pool(w, &b1, K, &st, theta, apool, &err)) < 0)
            goto done;
        /* repeats of its own trials (under BENCH_ANCHORS 4, for the sessions without anchors) */
        int own = !adaptive || fallback || use_anchors >= ANCHORS_OWN;
        if (own && rank_random && K && (cur.clear = calloc((size_t)cur.n + 1, 1))) {
            RespModel m = {st.model, theta};
            size_t *ord = malloc(((size_t)cur.n + 1) * sizeof *ord);
            long keep = ord ? anchor_rank(&m, K, w->n, cur.abc, (size_t)cur.n, VAL, ord, &err) : -1;
            for (long q = 0; q < keep; q++)
                cur.clear[ord[q]] = 1;
            free(ord);
            if (keep < 0)
                goto done;
        }
        RespModel fit_model = {st.model, theta};
        collect(w, &cur, &b1, apool, adaptive && it > 0 && !fallback ? (int)napool : 0, K, &fit_model, &types,
                &r, resp, &nr, arm);
        if (it == 0)
            memcpy(b1.acc, cur.acc, (size_t)cur.n * sizeof *cur.acc);
        /* The server's early start (sampling.early_start): the step that
         * chooses the next batch sees the batch's first responses only. */
        size_t nsel = adaptive && early < 1 ? nr0 + (size_t)(early * (double)(nr - nr0)) : nr;
        AdaptiveResult res;
        st.epig_targets = st0->epig_targets;
        st.sample_power = st0->sample_power;
        if (epig_from > 0 && it + 2 < epig_from) { /* BENCH_EPIGFROM */
            st.epig_targets = 0;
            st.sample_power = 1;
        }
        double t0 = now_s(), c0 = thread_cpu_s();
        int sr = adaptive_step(w->n, resp, nsel, asked, na, bsize, K, &st,
                               (uint64_t)it + 1 + w->seed * 100, &res, &err);
        if (sr < 0 && nsel < nr) { /* as the server: a failed early try is redone at completion */
            free(err);
            err = NULL;
            nsel = nr;
            sr = adaptive_step(w->n, resp, nr, asked, na, bsize, K, &st,
                               (uint64_t)it + 1 + w->seed * 100, &res, &err);
        }
        if (sr < 0 && adaptive) {
            /* As the server: the batch is drawn at random instead (a random
             * batch, so no anchors while it is current), and there is no fit:
             * the held-out error is that of no embedding. */
            fprintf(stderr, "bench: N %d seed %d batch %d: %s; a random batch instead\n", w->n,
                    (int)w->seed, it + 2, err ? err : "error");
            free(err);
            err = NULL;
            Point *pt = &arm->pt[it];
            pt->step_s = now_s() - t0;
            pt->step_cpu_s = thread_cpu_s() - c0;
            arm->step_cpu_total_s += pt->step_cpu_s;
            pt->responses = (int)nr;
            pt->sessions = arm->sessions;
            double *none = calloc((size_t)w->n, sizeof *none);
            pt->err = none ? held_error(w, none, 1) : 1;
            free(none);
            arm->fallbacks++;
            int *next = NULL;
            size_t nn = 0;
            if (select_random(w->n, asked, na, bsize, w->seed + 4242 + (uint64_t)it, &next, &nn, &err) < 0)
                goto done;
            pool_set(&cur, next, (int)nn);
            fallback = 1;
            continue;
        }
        if (sr < 0)
            goto done;
        int switched = adaptive && switch_at > 0 && it + 2 > switch_at; /* BENCH_SWITCH */
        fallback = adaptive && (res.hedged || switched); /* a uniform batch, as the server's: no anchors */
        Point *pt = &arm->pt[it];
        pt->step_s = now_s() - t0;
        pt->step_cpu_s = thread_cpu_s() - c0;
        arm->step_cpu_total_s += pt->step_cpu_s;
        pt->responses = (int)nr;
        pt->sessions = arm->sessions;
        pt->err = held_error(w, res.X, res.d);
        pt->d = res.d;
        pt->gap = res.fit.gap;
        pt->lambda = res.lambda;
        pt->agreement = res.agreement;
        pt->hedged = res.hedged;
        pt->limited = res.fit.status == GNMDS_TIME_LIMIT;
        if (nsel < nr) { /* the error is the embedding of every response so far */
            AdaptiveResult full;
            if (adaptive_step(w->n, resp, nr, asked, na, bsize, res.K, &st,
                              (uint64_t)it + 1 + w->seed * 100, &full, &err) < 0) {
                adaptive_result_clear(&res);
                goto done;
            }
            pt->err = held_error(w, full.X, full.d);
            adaptive_result_clear(&full);
        }
        pt->mean_ig = res.mean_ig;
        theta = res.noise.theta; /* the newest fit, which ranks the next batch's anchors */
        free(K);
        K = res.K;
        res.K = NULL;
        int *next = NULL;
        size_t nn = 0;
        if (adaptive && !switched) {
            next = res.abc;
            nn = res.count;
            res.abc = NULL;
        } else if (select_random(w->n, asked, na, bsize, w->seed + 2021 + (uint64_t)it + 1, &next, &nn,
                                 &err) < 0) {
            adaptive_result_clear(&res);
            goto done;
        }
        adaptive_result_clear(&res);
        pt->clarity = batch_clarity(w, next, nn);
        if (nn < (size_t)bsize && it + 1 < nb_arm) {
            fprintf(stderr, "bench: batch %d has %zu triplets, not %d: C(%d,3) is too few for %d batches of "
                    "%d responses per triplet\n", it + 2, nn, bsize, w->n, nb_arm, reps);
            free(next);
            goto done;
        }
        pool_set(&cur, next, (int)nn);
    }
    arm->nb = nb_arm;
    rc = 0;
done:
    if (err) {
        fprintf(stderr, "bench: %s\n", err);
        free(err);
    }
    free(cur.abc);
    free(cur.acc);
    free(cur.clear);
    free(b1.abc);
    free(b1.acc);
    free(b1.clear);
    free(K);
    free(resp);
    free(asked);
    free(apool);
    return rc;
}

/* Responses (or sessions) the arm needs to reach err; -1 if never. */
static double to_reach(const Arm *a, double err, int sessions)
{
    for (int i = 0; i < a->nb; i++) {
        double x1 = sessions ? a->pt[i].sessions : a->pt[i].responses;
        if (a->pt[i].err <= err) {
            if (i == 0)
                return x1;
            double x0 = sessions ? a->pt[i - 1].sessions : a->pt[i - 1].responses;
            double e0 = a->pt[i - 1].err, e1 = a->pt[i].err;
            double f = e0 > e1 ? (e0 - err) / (e0 - e1) : 1;
            return x0 + f * (x1 - x0);
        }
    }
    return -1;
}

/* BENCH_TRUTH=merl: the 5-D fit of the merl100 votes (merl_truth), N <= 100
 * of its rows (round(k * 100 / N), as /work/truths' 39-stimulus subset). */
static double *merl_X;
static int merl_n;
#define MERL_DIMS 5

/* Fits the merl100 training votes (GNMDS at λ 26, the solver's defaults, 5
 * axes of X = U Σ^½) into merl_X.  0, 1 when the data are not there (the
 * benchmark then skips), -1 on error. */
static int merl_truth(void)
{
    const char *paths[] = {"../shared/data/merl100/answers_train.json",
                           "/work/shared/data/merl100/answers_train.json"};
    const char *path = NULL;
    for (size_t i = 0; i < sizeof paths / sizeof paths[0] && !path; i++) {
        FILE *f = fopen(paths[i], "r");
        if (f) {
            fclose(f);
            path = paths[i];
        }
    }
    if (!path)
        return 1;
    ResponseSet rs;
    char *err = NULL;
    if (responses_read(path, RESP_MERL, NULL, 0, &rs, &err) < 0) {
        fprintf(stderr, "bench: %s\n", err);
        free(err);
        return -1;
    }
    GnmdsSettings gs = gnmds_default_settings();
    gs.lambda = 26;
    GnmdsSolver *sv = gnmds_init(rs.n, rs.t, rs.count, &gs, &err);
    double *K = malloc((size_t)rs.n * rs.n * sizeof *K);
    GnmdsInfo info;
    Embedding emb;
    int rc = -1;
    if (sv && K && gnmds_solve(sv, NULL, K, &info, &err) == 0 &&
        embedding_from_gram(rs.n, K, MERL_DIMS, 0.99, &emb, &err) == 0) {
        merl_X = emb.X;
        merl_n = rs.n;
        free(emb.eigenvalues);
        free(emb.explained);
        printf("truth: %s, %d stimuli, %.0f votes, lambda 26: %d iterations, gap %.1e, %d axes\n", path,
               rs.n, rs.responses, info.iterations, info.gap, MERL_DIMS);
        rc = 0;
    }
    if (err) {
        fprintf(stderr, "bench: %s\n", err);
        free(err);
    }
    gnmds_finish(sv);
    free(K);
    responses_free(&rs);
    return rc;
}

/* The share of 40,000 uniformly random triplets on which the crowd's
 * observer at noise picks the noise-free closest pair. */
static double agreement(World *w, double noise)
{
    Xrng r;
    xrng_seed(&r, 4040);
    int agree = 0, m = 40000;
    double keep = w->noise;
    w->noise = noise;
    for (int q = 0; q < m; q++) {
        int a = (int)xrng_below(&r, (uint64_t)w->n), b, c;
        do
            b = (int)xrng_below(&r, (uint64_t)w->n);
        while (b == a);
        do
            c = (int)xrng_below(&r, (uint64_t)w->n);
        while (c == a || c == b);
        agree += crowd(w, a, b, c, q + 100000) == predict(w->truth, w->d, a, b, c);
    }
    w->noise = keep;
    return (double)agree / m;
}

/* The noise at which agreement(w) is target (bisection on a log scale). */
static double calibrate(World *w, double target)
{
    double lo = 1e-4, hi = 10;
    for (int it = 0; it < 30; it++) {
        double mid = sqrt(lo * hi);
        if (agreement(w, mid) > target)
            lo = mid;
        else
            hi = mid;
    }
    return sqrt(lo * hi);
}

static void world_init(World *w, int n, double noise, uint64_t seed)
{
    w->n = n;
    w->d = merl_X ? MERL_DIMS : D_TRUE;
    w->noise = noise;
    w->seed = seed;
    w->truth = malloc((size_t)n * w->d * sizeof *w->truth);
    w->kcount = calloc((size_t)select_num_triplets(n), sizeof *w->kcount);
    w->votes = calloc(3 * (size_t)select_num_triplets(n), sizeof *w->votes);
    Xrng r;
    xrng_seed(&r, 39 + seed * 1000 + (uint64_t)n);
    if (merl_X) {
        for (int k = 0; k < n; k++)
            memcpy(w->truth + (size_t)k * w->d,
                   merl_X + (size_t)lround((double)k * merl_n / n) * MERL_DIMS,
                   MERL_DIMS * sizeof *w->truth);
    } else {
        for (int q = 0; q < n * w->d; q++)
            w->truth[q] = xrng_normal(&r);
    }
    int *all = NULL;
    size_t nall = 0;
    select_random(n, NULL, 0, HELD, 777 + seed, &all, &nall, NULL);
    memcpy(w->held, all, sizeof w->held);
    for (int q = 0; q < HELD; q++)
        w->held_label[q] = predict(w->truth, w->d, all[3 * q], all[3 * q + 1], all[3 * q + 2]);
    free(all);
    size_t ne = select_num_triplets(n) < EVAL ? (size_t)select_num_triplets(n) : EVAL;
    select_random(n, NULL, 0, ne, 555 + seed, &w->eval, &w->neval, NULL);
    w->eval_label = malloc(w->neval * sizeof *w->eval_label);
    for (size_t q = 0; q < w->neval; q++)
        w->eval_label[q] = predict(w->truth, w->d, w->eval[3 * q], w->eval[3 * q + 1], w->eval[3 * q + 2]);
}

static void world_free(World *w)
{
    free(w->eval);
    free(w->eval_label);
    free(w->truth);
    free(w->kcount);
    free(w->votes);
}

static int parse_list(const char *s, double *v, int max)
{
    int n = 0;
    while (s && *s && n < max) {
        char *end;
        v[n++] = strtod(s, &end);
        s = *end == ',' ? end + 1 : end;
        if (end == s && *s)
            break;
    }
    return n;
}

static void mean_sd(const double *v, int n, double *m, double *sd, double *lo, double *hi)
{
    double s = 0, ss = 0;
    *lo = INFINITY;
    *hi = -INFINITY;
    for (int i = 0; i < n; i++) {
        s += v[i];
        *lo = fmin(*lo, v[i]);
        *hi = fmax(*hi, v[i]);
    }
    *m = n ? s / n : NAN;
    for (int i = 0; i < n; i++)
        ss += (v[i] - *m) * (v[i] - *m);
    *sd = n > 1 ? sqrt(ss / (n - 1)) : 0;
}

/* "mean (min–max)" over the seeds whose ratio is finite, with "k/n seeds"
 * when adaptive never reached random's final error in some. */
static void ratio_cell(const double *v, int n, char *out, size_t cap)
{
    double f[MAX_SEEDS], m, sd, lo, hi;
    int k = 0;
    for (int i = 0; i < n; i++)
        if (isfinite(v[i]))
            f[k++] = v[i];
    if (!k) {
        snprintf(out, cap, "never (0/%d seeds)", n);
        return;
    }
    mean_sd(f, k, &m, &sd, &lo, &hi);
    if (k == n)
        snprintf(out, cap, "%.2f (%.2f–%.2f)", m, lo, hi);
    else
        snprintf(out, cap, "%.2f (%.2f–%.2f) in %d/%d seeds; never in the rest", m, lo, hi, k, n);
}

static double scoring_ms(int n)
{
    World w;
    world_init(&w, n, 0.2, 1);
    RespModel m = {RESP_SOFTMAX, 0.5};
    Triplet *t = malloc(2000 * sizeof *t);
    Xrng r;
    xrng_seed(&r, 5);
    for (int q = 0; q < 2000; q++) {
        int x[3];
        do {
            x[0] = (int)xrng_below(&r, (uint64_t)n);
            x[1] = (int)xrng_below(&r, (uint64_t)n);
            x[2] = (int)xrng_below(&r, (uint64_t)n);
        } while (x[0] == x[1] || x[0] == x[2] || x[1] == x[2]);
        t[q] = as_triplet(x, predict(w.truth, w.d, x[0], x[1], x[2]));
    }
    IgPosterior *p = NULL;
    double med = -1;
    if (ig_posterior_build(&m, w.truth, n, w.d, t, 2000, NULL, &p, NULL, NULL) == 0) {
        int *abc = NULL;
        size_t nc = 0;
        select_candidates(n, NULL, 0, NULL, 1, &abc, &nc, NULL);
        double *ig = malloc(nc * sizeof *ig), times[11];
        for (int k = 0; k < 11; k++) {
            double t0 = now_s();
            ig_score(p, abc, nc, ig);
            times[k] = (now_s() - t0) * 1e3;
        }
        for (int i = 1; i < 11; i++) /* median */
            for (int j = i; j > 0 && times[j - 1] > times[j]; j--) {
                double x = times[j];
                times[j] = times[j - 1];
                times[j - 1] = x;
            }
        med = times[5];
        free(ig);
        free(abc);
        ig_posterior_free(p);
    }
    free(t);
    world_free(&w);
    return med;
}

int main(void)
{
    int full = getenv("BENCH_FULL") && atoi(getenv("BENCH_FULL"));
    double ns[8], noises[8];
    int nn = parse_list(getenv("BENCH_N") ? getenv("BENCH_N") : full ? "39,60,100" : "39", ns, 8);
    int nz = parse_list(getenv("BENCH_NOISE") ? getenv("BENCH_NOISE") : full ? "0.1,0.2,0.5" : "0.2,0.5",
                        noises, 8);
    /* BENCH_TRUTH=merl: the 5-D fit of the merl100 votes; BENCH_AGREE: the
     * crowd's agreement levels (the noise is calibrated to each). */
    const char *truth = getenv("BENCH_TRUTH");
    if (truth && strcmp(truth, "merl")) {
        fprintf(stderr, "bench: BENCH_TRUTH is merl (the 5-D fit of the merl100 votes)\n");
        return 2;
    }
    if (truth) {
        int m = merl_truth();
        if (m == 1) {
            printf("bench_adaptive: no ../shared/data/merl100 (nor /work/shared): skipped\n");
            return 0;
        }
        if (m < 0)
            return 1;
    }
    int by_agreement = getenv("BENCH_AGREE") != NULL;
    if (by_agreement)
        nz = parse_list(getenv("BENCH_AGREE"), noises, 8);
    int seeds = getenv("BENCH_SEEDS") ? atoi(getenv("BENCH_SEEDS")) : 3;
    if (seeds < 1 || seeds > MAX_SEEDS)
        seeds = 3;
    if (getenv("BENCH_BATCHES"))
        batches = atoi(getenv("BENCH_BATCHES"));
    if (batches < 2 || batches > MAX_BATCHES)
        batches = 15;
    if (getenv("BENCH_RESCORE"))
        use_rescore = atoi(getenv("BENCH_RESCORE"));
    if (getenv("BENCH_ANCHORS"))
        use_anchors = atoi(getenv("BENCH_ANCHORS"));
    if (use_anchors < ANCHORS_NONE || use_anchors > ANCHORS_YOUNG) {
        fprintf(stderr, "bench: BENCH_ANCHORS is 0 (none), 1 (ranked, every session), 2 (uniform), 3 (none, "
                "repeats of the session's own trials the fit ranks clear) or 4 (ranked while the batch is "
                "young, BENCH_ANCHORMIN)\n");
        return 2;
    }
    if (getenv("BENCH_REPS"))
        reps = atoi(getenv("BENCH_REPS"));
    if (reps < 1 || BATCH_RESPONSES % reps) {
        fprintf(stderr, "bench: BENCH_REPS divides %d\n", BATCH_RESPONSES);
        return 2;
    }
    rbatch = abatch = BATCH_RESPONSES / reps;
    if (getenv("BENCH_BATCH"))
        abatch = atoi(getenv("BENCH_BATCH"));
    afirst = rbatch;
    if (getenv("BENCH_FIRST"))
        afirst = atoi(getenv("BENCH_FIRST"));
    if (abatch < 1 || afirst < 1 || rbatch % afirst || afirst % abatch || arm_batches(1) > MAX_BATCHES) {
        fprintf(stderr, "bench: BENCH_BATCH divides BENCH_FIRST, which divides %d; at most %d adaptive batches\n",
                rbatch, MAX_BATCHES);
        return 2;
    }
    if (getenv("BENCH_FITVAL"))
        fit_val = atoi(getenv("BENCH_FITVAL"));
    if (getenv("BENCH_EPIGFROM"))
        epig_from = atoi(getenv("BENCH_EPIGFROM"));
    if (getenv("BENCH_SWITCH"))
        switch_at = atoi(getenv("BENCH_SWITCH"));
    if (getenv("BENCH_ANCHORMIN"))
        anchor_min = atoi(getenv("BENCH_ANCHORMIN"));
    if (getenv("BENCH_ANCHORN"))
        anchors_per_session = atoi(getenv("BENCH_ANCHORN"));
    if (getenv("BENCH_SCREEN"))
        fair = strcmp(getenv("BENCH_SCREEN"), "paper") != 0;
    if (getenv("BENCH_RANKRAND"))
        rank_random = atoi(getenv("BENCH_RANKRAND"));
    AdaptiveSettings st;
    adaptive_default_settings(&st);
    if (getenv("BENCH_LAMBDA"))
        st.lambda = atof(getenv("BENCH_LAMBDA"));
    st.lambda_responses = 30000; /* the server's sampling.lambda_responses, lambda_power */
    st.lambda_power = 0.5;
    if (getenv("BENCH_LAMRESP"))
        st.lambda_responses = atof(getenv("BENCH_LAMRESP"));
    if (getenv("BENCH_LAMPOW"))
        st.lambda_power = atof(getenv("BENCH_LAMPOW"));
    if (getenv("BENCH_DIMS"))
        st.dimensions = atoi(getenv("BENCH_DIMS"));
    if (getenv("BENCH_TOL"))
        st.gnmds.tol = atof(getenv("BENCH_TOL"));
    if (getenv("BENCH_MAXCPU"))
        st.gnmds.max_cpu_seconds = atof(getenv("BENCH_MAXCPU"));
    if (getenv("BENCH_IGVAR"))
        st.ig_variance_target = atof(getenv("BENCH_IGVAR"));
    if (getenv("BENCH_MINSHARE"))
        st.select.min_share = atof(getenv("BENCH_MINSHARE"));
    if (getenv("BENCH_MAXSHARE"))
        st.select.max_share = atof(getenv("BENCH_MAXSHARE"));
    st.min_agreement = 0.65; /* the server's sampling.min_agreement */
    if (getenv("BENCH_MINAGREE"))
        st.min_agreement = atof(getenv("BENCH_MINAGREE"));
    if (getenv("BENCH_RANDOM"))
        st.random_share = atof(getenv("BENCH_RANDOM"));
    if (getenv("BENCH_POWER"))
        st.sample_power = atof(getenv("BENCH_POWER"));
    if (getenv("BENCH_EPIG"))
        st.epig_targets = atoi(getenv("BENCH_EPIG"));
    if (getenv("BENCH_MODEL") && resp_model_parse(getenv("BENCH_MODEL"), &st.model) < 0) {
        fprintf(stderr, "bench: BENCH_MODEL is softmax or crowd_kernel\n");
        return 2;
    }
    if (getenv("BENCH_REFINE"))
        st.refine_iterations = atoi(getenv("BENCH_REFINE"));
    if (getenv("BENCH_IGS"))
        st.ig.samples = atoi(getenv("BENCH_IGS"));
    if (getenv("BENCH_PRIOR"))
        st.ig.prior_scale = atof(getenv("BENCH_PRIOR"));
    if (getenv("BENCH_EARLY"))
        early = atof(getenv("BENCH_EARLY"));
    if (!(early > 0 && early <= 1))
        early = 1;
    if (use_rescore >= 0)
        st.rescore_asked = use_rescore;
    use_rescore = st.rescore_asked;
    printf("adaptive vs random in paid sessions: %d-D truth, %d batches x %d triplets x %d responses, "
           "HITs of %d training + %d test + %d validation (screening %s), crowd 90%% diligent / "
           "5%% random / 5%% inconsistent, %d seeds, error on %d random triplets vs noise-free truth (%d held out from both arms), "
           "lambda %g at %g responses, power %g, dimensions %d, ig variance %g, shares %g-%g, prior %g, random share %g, sample power %g, epig %d from batch %d, model %s, refine %d, gnmds tol %g max %g s CPU, rescore_asked %d, anchors %d, early start %g, adaptive batches of %d after %d (%d batches), validation repeats fitted %d, random arm's repeats ranked %d\n",
           merl_X ? MERL_DIMS : D_TRUE, batches, rbatch, reps, TRAIN, TEST, VAL, fair ? "fair" : "paper, min consistency 0.8", seeds, EVAL, HELD, st.lambda, st.lambda_responses, st.lambda_power,
           st.dimensions, st.ig_variance_target, st.select.min_share, st.select.max_share, st.ig.prior_scale, st.random_share, st.sample_power, st.epig_targets, epig_from, resp_model_name(st.model), st.refine_iterations, st.gnmds.tol, st.gnmds.max_cpu_seconds, use_rescore, use_anchors, early, abatch, afirst, arm_batches(1), fit_val, rank_random);
    printf("IG scoring of all C(39,3) = 9139 triplets (S = %d): median %.2f ms of 11 runs\n",
           st.ig.samples, scoring_ms(39));
    fflush(stdout);
    json_t *cells = json_array();
    char table[8192];
    int tl = snprintf(table, sizeof table,
                      "\n|   N | noise (or agreement) | random final err | adaptive final err | responses ratio | "
                      "paid-session ratio | honest rejected adaptive / random | worst batch excess "
                      "from batch 3 (mean, sd) | adaptive step s, wall (CPU), median / max; all steps' CPU |\n|---|---|---|---|---|---|---|---|---|\n");
    for (int a = 0; a < nn; a++)
        for (int b = 0; b < nz; b++) {
            int n = (int)ns[a];
            double noise = noises[b], agree = NAN;
            if (merl_X && n > merl_n) {
                fprintf(stderr, "bench: N %d: the merl truth has %d stimuli\n", n, merl_n);
                return 2;
            }
            double fin_r[MAX_SEEDS], fin_a[MAX_SEEDS], rr[MAX_SEEDS], sr[MAX_SEEDS], hra[MAX_SEEDS],
                hrr[MAX_SEEDS], steps[MAX_SEEDS * MAX_BATCHES], cpus[MAX_SEEDS * MAX_BATCHES],
                tot[MAX_SEEDS];
            double diff[MAX_BATCHES][MAX_SEEDS];
            int nsteps = 0;
            json_t *cj = json_array();
            for (int s = 0; s < seeds; s++) {
                World w;
                world_init(&w, n, by_agreement ? 0 : noise, (uint64_t)s + 1);
                if (by_agreement) {
                    agree = noises[b];
                    w.noise = noise = calibrate(&w, agree);
                    printf("N %d seed %d: noise %.4f for %.1f%% agreement (check %.2f%%)\n", n, s + 1,
                           noise, 100 * agree, 100 * agreement(&w, noise));
                }
                static Arm ad, ra;
                if (run_arm(&w, 1, &st, &ad) < 0 || run_arm(&w, 0, &st, &ra) < 0)
                    return 1;
                const Point *lr = &ra.pt[ra.nb - 1], *la = &ad.pt[ad.nb - 1];
                double fr = lr->err;
                double need_r = to_reach(&ad, fr, 0), need_s = to_reach(&ad, fr, 1);
                fin_r[s] = fr;
                fin_a[s] = la->err;
                tot[s] = ad.step_cpu_total_s;
                rr[s] = need_r < 0 ? NAN : need_r / lr->responses;
                sr[s] = need_s < 0 ? NAN : need_s / lr->sessions;
                hra[s] = ad.honest_sessions ? (double)ad.honest_rejected / ad.honest_sessions : 0;
                hrr[s] = ra.honest_sessions ? (double)ra.honest_rejected / ra.honest_sessions : 0;
                json_t *ba = json_array(), *br = json_array();
                for (int i = 0; i < batches; i++) /* at the same planned triplets */
                    diff[i][s] = ad.pt[aligned(i)].err - ra.pt[i].err;
                for (int i = 1; i < ad.nb; i++) {
                    cpus[nsteps] = ad.pt[i].step_cpu_s;
                    steps[nsteps++] = ad.pt[i].step_s;
                }
                for (int i = 0; i < ad.nb; i++)
                    json_array_append_new(ba, json_pack("{s:i,s:i,s:f,s:f,s:f,s:f}", "responses",
                                                        ad.pt[i].responses, "sessions", ad.pt[i].sessions,
                                                        "error", ad.pt[i].err, "step_s", ad.pt[i].step_s,
                                                        "step_cpu_s", ad.pt[i].step_cpu_s,
                                                        "mean_ig_next", ad.pt[i].mean_ig));
                for (int i = 0; i < ra.nb; i++)
                    json_array_append_new(br, json_pack("{s:i,s:i,s:f}", "responses", ra.pt[i].responses,
                                                        "sessions", ra.pt[i].sessions, "error",
                                                        ra.pt[i].err));
                json_array_append_new(
                    cj, json_pack("{s:i,s:f,s:o,s:o,s:o,s:o,s:f,s:f,s:{s:i,s:i,s:i,s:i},s:{s:i,s:i,s:i,s:i}}",
                                  "seed", s + 1, "adaptive_step_cpu_total_s", tot[s], "adaptive", ba, "random", br, "ratio_responses",
                                  jnum(rr[s]), "ratio_sessions", jnum(sr[s]), "honest_rejected_adaptive", hra[s],
                                  "honest_rejected_random", hrr[s], "adaptive_counts", "sessions",
                                  ad.sessions, "honest", ad.honest_sessions, "rejected_training",
                                  ad.rejected_training, "rejected_validation", ad.rejected_validation,
                                  "random_counts", "sessions", ra.sessions, "honest", ra.honest_sessions,
                                  "rejected_training", ra.rejected_training, "rejected_validation",
                                  ra.rejected_validation));
                printf("N %3d noise %.2f seed %d: random final %.4f (%d resp, %d sessions); adaptive final "
                       "%.4f (%d resp, %d sessions); to reach random's: responses x%.2f, sessions x%.2f; "
                       "honest rejected %.1f%% / %.1f%%; scripts accepted %d/%d / %d/%d; sessions with anchors %d (without, weakly judged %d); %d adaptive steps (%d failed: random batches), %.1f s CPU\n",
                       n, noise, s + 1, fr, lr->responses, lr->sessions, fin_a[s], la->responses,
                       la->sessions, rr[s], sr[s], 100 * hra[s], 100 * hrr[s], ad.scripts_accepted, ad.scripts, ra.scripts_accepted, ra.scripts, ad.anchored, ad.bare_weak, ad.nb,
                       ad.fallbacks, tot[s]);
                printf("   per batch error (adaptive/random):");
                for (int i = 0; i < batches; i++)
                    printf(" %.3f/%.3f", ad.pt[aligned(i)].err, ra.pt[i].err);
                printf("\n   next batch's clarity, the crowd's share picking the truth's pair (adaptive/random):");
                for (int i = 0; i < batches - 1; i++)
                    printf(" %.3f/%.3f", ad.pt[aligned(i)].clarity, ra.pt[i].clarity);
                printf("\n   per batch dimension (adaptive/random):");
                for (int i = 0; i < batches; i++)
                    printf(" %d/%d", ad.pt[aligned(i)].d, ra.pt[i].d);
                int limited = 0;
                double gmax = 0;
                printf("\n   adaptive refits' lambda:");
                for (int i = 0; i < ad.nb; i++) {
                    limited += ad.pt[i].limited;
                    gmax = fmax(gmax, ad.pt[i].gap);
                    printf(" %.1f", ad.pt[i].lambda);
                }
                printf("\n   adaptive refits' model agreement (* = batch drawn uniformly):");
                for (int i = 0; i < ad.nb; i++)
                    printf(" %.3f%s", ad.pt[i].agreement, ad.pt[i].hedged ? "*" : "");
                printf("\n   adaptive refits at the CPU budget before the gap: %d of %d; largest gap %.1e\n",
                       limited, ad.nb, gmax);
                fflush(stdout);
                world_free(&w);
            }
            double m, sd, lo, hi, m2, sd2, lo2, hi2;
            char c1[64], c2[64], c3[64], c4[64], c5[64], c6[64], c7[96];
            mean_sd(fin_r, seeds, &m, &sd, &lo, &hi);
            snprintf(c1, sizeof c1, "%.2f%% ± %.2f", 100 * m, 100 * sd);
            mean_sd(fin_a, seeds, &m, &sd, &lo, &hi);
            snprintf(c2, sizeof c2, "%.2f%% ± %.2f", 100 * m, 100 * sd);
            ratio_cell(rr, seeds, c3, sizeof c3);
            ratio_cell(sr, seeds, c4, sizeof c4);
            mean_sd(hra, seeds, &m, &sd, &lo, &hi);
            mean_sd(hrr, seeds, &m2, &sd2, &lo2, &hi2);
            snprintf(c5, sizeof c5, "%.1f%% / %.1f%%", 100 * m, 100 * m2);
            double worst = -INFINITY, worst_sd = 0;
            for (int i = 2; i < batches; i++) { /* from batch 3 on */
                mean_sd(diff[i], seeds, &m, &sd, &lo, &hi);
                if (m > worst) {
                    worst = m;
                    worst_sd = sd;
                }
            }
            snprintf(c6, sizeof c6, "%+.2f pp (%.2f)", 100 * worst, 100 * worst_sd);
            for (int i = 1; i < nsteps; i++)
                for (int j = i; j > 0 && steps[j - 1] > steps[j]; j--) {
                    double x = steps[j];
                    steps[j] = steps[j - 1];
                    steps[j - 1] = x;
                }
            for (int i = 1; i < nsteps; i++)
                for (int j = i; j > 0 && cpus[j - 1] > cpus[j]; j--) {
                    double x = cpus[j];
                    cpus[j] = cpus[j - 1];
                    cpus[j - 1] = x;
                }
            mean_sd(tot, seeds, &m, &sd, &lo, &hi);
            snprintf(c7, sizeof c7, "%.2f / %.2f (CPU %.2f / %.2f); CPU %.1f s per seed",
                     nsteps ? steps[nsteps / 2] : NAN, nsteps ? steps[nsteps - 1] : NAN,
                     nsteps ? cpus[nsteps / 2] : NAN, nsteps ? cpus[nsteps - 1] : NAN, m);
            tl += snprintf(table + tl, sizeof table - (size_t)tl, "| %3d | %.3g | %s | %s | %s | %s | %s | %s | %s |\n",
                           n, by_agreement ? agree : noise, c1, c2, c3, c4, c5, c6, c7);
            json_array_append_new(cells, json_pack("{s:i,s:f,s:o,s:o}", "n", n, "noise", noise, "agreement",
                                                   jnum(agree), "seeds", cj));
        }
    printf("%s", table);
    printf("(ratios: what adaptive needs to reach random's final held-out error, over what random "
           "used, mean (min–max) over seeds; worst batch excess: the largest mean over seeds of "
           "adaptive's minus random's error at the same batch, with its sd)\n");
    const char *jpath = getenv("BENCH_JSON") ? getenv("BENCH_JSON") : "build/bench_adaptive.json";
    json_t *out = json_pack("{s:i,s:i,s:i,s:i,s:i,s:i,s:i,s:f,s:i,s:i,s:o}", "batches", batches, "batch_size",
                            rbatch, "adaptive_batch_size", abatch, "adaptive_first_batch", afirst, "fit_validation", fit_val,
                            "responses_per_triplet", reps, "seeds", seeds, "lambda", st.lambda,
                            "rescore_asked", use_rescore, "anchors", use_anchors, "cells", cells);
    if (json_dump_file(out, jpath, JSON_INDENT(1)) == 0)
        printf("wrote %s\n", jpath);
    json_decref(out);
    return 0;
}
