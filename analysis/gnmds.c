/* gnmds.c: ADMM solver for the GNMDS program (Eq. 7-8), certified by its dual.
 *
 * Notation: a "record" is one merged response with weight w; it owns one
 * (CLASSIC) or two (ODD) constraint "rows".  Row r reads ⟨A_r, K⟩ =
 * D_far(r) - D_near(r).  The adjoint Σ α_r A_r is a graph Laplacian of the
 * pair weights, so it is centred by construction.
 *
 * Split: minimise λ⟨J,x⟩ + Σ_t h_t(y_t) + I_C(Z)  s.t.  y = A x,  x = Z, with
 * h_t(y) = w_t·max(0, 1 - min_c y_c) and C = {K ⪰ 0, K·1 = 0}.  Scaled ADMM
 * with over-relaxation 1.6 (1.8 and 1.9 took 10-16% fewer iterations on the
 * benchmarks but failed numerically on a small instance solved to 1e-6 in
 * test_gnmds), the x = Z block weighted by β:
 *   x  = (A*A + βI)⁻¹ (A*(y - u) + β(Z - U) - (λ/ρ)J)       (CG, warm)
 *   y  = a + Π_box(ρ(1 - a))/ρ,  a = A x̂ + u                  (prox of h)
 *   Z  = Π_C(x̂ + U)                                           (dsyevr)
 * and α = Π_box(ρ(1 - a)) is the dual of the hinge, which gives the bound of
 * gnmds.h at every check, with dual_repair's improvement of it.  The best
 * primal and the best bound seen are kept, so the reported gap is always an
 * honest certificate.  One step is admm_step: it maps the state block
 * w = (y, u, Z, U) to f = F(w), and the two blocks are swapped.
 *
 * Each check first polishes α on the active set (polish_dual: the least
 * change on the rows at margin ≈ 1 that makes L(α) = λ on K's range and on
 * the directions where it exceeds λ), then repairs and re-verifies it; on a
 * λ path the start is extrapolated linearly from the last two solutions.
 * Measured on (a) and its λ paths: 464 -> 384 iterations on (a); a 101-λ
 * path on 4/5 of (a) 27,920 -> 22,720 iterations.  The polish with the
 * inactive records fixed at their complementary α (0 or w) was much worse
 * (μ(α′)/λ ≈ 1.2): K's margins are not yet accurate enough to fix them.
 * Extrapolation over relative λ steps above 15% (λ ≤ 5 on the unit grid)
 * tripled the iterations there, so it is skipped for those.
 * One ADMM step makes a single pass over the records (A x, prox, box, the
 * primal residual, and the pair weights of the next A*(y - u)) over compact
 * per-record weights, and CG carries (A*A + βI)x along so its warm start
 * needs no product; BᵀB is stored as its integer strict lower half.
 * Measured at N = 100 with 1M responses (tests/bench/bench_scale.c), same
 * 1,888 iterations: the symmetric BᵀB and the compact, branch-free record
 * pass took the CPU time from 37.3 to 30.4 s, the sparser certificates
 * (solve_from) to 20.2-20.9 s (all under load 14-22).
 *
 * Large n (eig_partial.h, from GNMDS_PARTIAL_N): μ(α) by Lanczos and a
 * Cholesky proof, repair and polish on the top eigenpairs (eig_top,
 * eig_top_of).  The Z-step from the top eigenpairs by dsyevr RANGE = 'I' was
 * measured slower at N = 1,000 (0.64 s CPU per iteration instead of 0.58:
 * for a subset dsyevr leaves MRRR for bisection and inverse iteration); the
 * staged projection (z_begin / z_end, lapack.h) keeps MRRR on the positive
 * part and is faster (see z_begin).  The steps at large n and with two
 * threads: see LARGE_N.  Measured at
 * N = 400, 100k responses: 832 iterations instead of 688 and no cheaper checks
 * (dsyevr is 0.02 s there), hence the threshold; at N = 1,000, 1M responses
 * the first 48 iterations' checks took 3.5 s CPU instead of 29 s (dual repair
 * walked every row for each of the hundreds of eigenvectors above λ).
 *
 * Tried and dropped (measured on the synthetic instance and its λ path):
 * Anderson acceleration of F (type II, memory 8, safeguarded): 10-15% fewer
 * iterations but more CPU, the history vectors being 2 nrow + 2 n² long;
 * dsyevr with RANGE = 'V' for the positive part only: slower (bisection and
 * inverse iteration replace MRRR); a Cholesky-factored x-step in place of
 * CG at n = 39: exact but slower, the 780 x 780 factor being memory-bound.
 * The x-step solved in pair space, (G + βM⁻¹) s = M⁻¹ D b with s = D x,
 * M = D D* = 2I + PPᵀ applied by Woodbury and x = (b - D* G s)/β, with and
 * without a Jacobi preconditioner (G_pp + β(M⁻¹)_pp): exact, and cheaper
 * per step, but per decade of the n x n residual it took as many CG steps
 * as CG on A*A + βI, and its residual is not the n x n one the CG accuracy
 * is set in: 25,130 steps instead of 19,800 at N = 100, 1M responses, for
 * the same CPU time.  Starting CG at x + θ(x - x_prev) with the energy-optimal θ
 * (two dot products, H(x - x_prev) carried): 1,252 -> 1,034 CG steps at
 * 10k responses, not measured at scale, so not kept.
 */
#include "gnmds.h"

#include <cblas.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <lapacke.h>

#include "eig_partial.h"
#include "lapack.h"
#include "worker.h"
#include "xstr.h"

/* Rounds of dual repair per certificate check (measured on the synthetic
 * λ path: 1 round saves 14% of the iterations, 3 rounds 25%, 8 rounds 29%,
 * but each round costs an eigendecomposition). */
#define REP_ROUNDS 3

/* At most this many checks between two certificates (solve_from). */
#define SCORE_SPREAD 4

typedef struct {
    int far, near; /* pair indices (see pair_index): ⟨A_r, K⟩ = D_far - D_near */
} Row;

/* Pairs a < b are numbered b(b-1)/2 + a. */
static inline int pair_index(int a, int b)
{
    if (a > b) {
        int t = a;
        a = b;
        b = t;
    }
    return b * (b - 1) / 2 + a;
}

typedef struct {
    int i, j, k;
    TripletKind kind;
    double w;
    int row;   /* first row */
    int nrows; /* 1 or 2 */
} Rec;

struct GnmdsSolver {
    int n;
    size_t nrec, nrow;
    Rec *rec;
    Row *row;
    int npair;         /* n(n-1)/2 */
    /* G = BᵀB in CSR over pairs, B the rows x pairs incidence (+1 far, -1 near):
     * A*A = D* G D with D the pair-distance map, so CG never touches the rows */
    int *g_ptr, *g_col, *g_val; /* strict lower part */
    double *g_diag;
    double *pv, *pw;   /* pair-space scratch */
    double wsum;
    GnmdsSettings set;
    double opnorm; /* ‖A‖ on centred symmetric matrices (power iteration) */
    EigWork *eig;
    /* Lanczos + Cholesky for the certificate's eigenpairs (eig_partial.h),
     * NULL when dsyevr does them (small n, see eigp_use) */
    EigPartial *eigp;
    int have_solution;
    double beta;   /* weight of the x = Z block in the ADMM split */
    double rho;    /* ADMM penalty: rho_for(λ) · rho_gain, or settings.rho */
    double rho_gain; /* the balancing's factor on rho_for, kept between solves (1 at start) */
    double last_lambda; /* λ of the iterate kept in x, Z, U, y, u */
    /* ADMM iterates (n*n: x, Z, U; nrow: y, u) and scratch */
    double *x, *Kbest, *L, *rhs, *tmp, *evals, *evecs, *means;
    double *cg_r, *cg_p, *cg_Ap;
    /* (A*A + βI) x, kept up to date by CG's own updates so that a warm CG
     * start costs no product; cg_hx_ok = 0 forces an exact recomputation */
    double *cg_hx;
    int cg_hx_ok;
    double *al, *marg;
    /* ADMM state w = (y, u, Z, U) in one block (dim = 2 nrow + 2 n²), and its
     * image f = F(w) under one ADMM step; y, u, Z, U point into w */
    size_t dim;
    double *w, *f;
    double *y, *u, *Z, *U;
    /* pair weights of A*(y - u) for w and for f (the x-step's right-hand
     * side, accumulated in the fused row pass of the step before) */
    double *pq_w, *pq_f;
    /* dual repair for the certificate: a copy of α, per-row curvatures */
    double *rep_al, *rep_c;
    /* per record, in record order, for the record pass: weight, rows */
    double *rec_w;
    unsigned char *rec_nr;
    /* active-set polish of α (polish_dual): candidate, free-row list, pair
     * endpoints, stimulus coordinates in K's range, and the reduced system */
    double *pol_al, *pol_W, *pol_ua, *pol_M, *pol_G, *pol_z, *pol_dl;
    int *pol_idx, *pair_a, *pair_b;
    size_t pol_cap; /* rows allocated in pol_M / pol_dl */
    /* the previous λ's final state, unscaled (y, ρu, Z, ρU), for the λ-path
     * extrapolation; prev_lambda is NAN when there is none */
    double *prev_w;
    double prev_lambda;
    double pol_eps, pol_tau;
    int pol_passes;
    /* wall seconds of the step's phases in this solve (GnmdsInfo) */
    double tm_cg, tm_rec, tm_proj;
    /* Large n and two threads (see LARGE_N): the worker, made at the first
     * two-thread solve; the halves' extents (the first half is [0, split)); a
     * second pair-space buffer and the two halves of the Laplacian's diagonal */
    Worker *wk;
    int par;           /* this solve runs on two threads */
    int large;         /* n ≥ LARGE_N */
    int split_g;       /* G v: rows of BᵀB */
    int split_c;       /* column-wise passes, whose cost grows with the column */
    size_t split_v;    /* n² vectors (a multiple of 64) */
    double *pw2, *dg;
};

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double thread_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

GnmdsSettings gnmds_default_settings(void)
{
    GnmdsSettings s;
    s.lambda = 1.0;
    s.tol = 1e-4;
    s.max_iterations = 20000;
    s.max_seconds = 0;
    s.max_cpu_seconds = 0;
    s.check_every = 16;
    s.verbose = 0;
    s.threads = 1;
    s.dual_repair = 1;
    s.eig_partial = 0;
    s.rho = 0;
    return s;
}

/* Whether the certificate's eigenpairs come from Lanczos (eig_partial.h). */
static int eigp_use(const GnmdsSettings *set, int n)
{
    return set->eig_partial > 0 || (set->eig_partial == 0 && n >= GNMDS_PARTIAL_N);
}

const char *gnmds_status_name(GnmdsStatus status)
{
    switch (status) {
    case GNMDS_SOLVED: return "solved";
    case GNMDS_MAX_ITERATIONS: return "max_iterations";
    case GNMDS_TIME_LIMIT: return "time_limit";
    case GNMDS_LOCAL: return "local_lambda0";
    case GNMDS_NUMERICAL_ERROR: return "numerical_error";
    }
    return "unknown";
}

static int check_settings(const GnmdsSettings *s, char **errmsg)
{
    if (!(s->lambda >= 0) || !isfinite(s->lambda)) {
        put_err(errmsg, "gnmds: lambda must be finite and >= 0 (got %g)", s->lambda);
        return -1;
    }
    if (!(s->tol > 0) || s->tol >= 1) {
        put_err(errmsg, "gnmds: tol must be in (0, 1) (got %g)", s->tol);
        return -1;
    }
    if (!(s->rho >= 0) || !isfinite(s->rho)) {
        put_err(errmsg, "gnmds: rho must be finite and >= 0 (got %g)", s->rho);
        return -1;
    }
    if (s->eig_partial < -1 || s->eig_partial > 1) {
        put_err(errmsg, "gnmds: eig_partial must be -1, 0 or 1 (got %d)", s->eig_partial);
        return -1;
    }
    if (s->max_iterations < 1 || s->check_every < 1 || s->max_seconds < 0 || s->max_cpu_seconds < 0 || s->threads < 0) {
        put_err(errmsg, "gnmds: max_iterations and check_every must be >= 1, "
                                "max_seconds, max_cpu_seconds and threads >= 0");
        return -1;
    }
    return 0;
}

/* Points y, u, Z, U into the block w. */
static void set_views(GnmdsSolver *s)
{
    size_t rr = s->nrow ? s->nrow : 1, nn = (size_t)s->n * s->n;
    s->y = s->w;
    s->u = s->w + rr;
    s->Z = s->w + 2 * rr;
    s->U = s->w + 2 * rr + nn;
}

/* w <- F(w) without copying: exchange the two blocks. */
static void swap_state(GnmdsSolver *s)
{
    double *t = s->w;
    s->w = s->f;
    s->f = t;
    t = s->pq_w;
    s->pq_w = s->pq_f;
    s->pq_f = t;
    set_views(s);
}

/* Records sort by kind, then indices; ODD records are normalised to i < j. */
static int rec_cmp(const void *pa, const void *pb)
{
    const Rec *a = pa, *b = pb;
    if (a->kind != b->kind) return a->kind < b->kind ? -1 : 1;
    if (a->i != b->i) return a->i < b->i ? -1 : 1;
    if (a->j != b->j) return a->j < b->j ? -1 : 1;
    if (a->k != b->k) return a->k < b->k ? -1 : 1;
    return 0;
}

static inline double dist(const double *K, int n, int a, int b)
{
    return K[(size_t)a * n + a] + K[(size_t)b * n + b] - 2 * K[(size_t)a * n + b];
}

/* d[p] = D_ab(K) for every pair (Eq. 2). */
static void pair_dist_cols(const GnmdsSolver *s, const double *K, double *d, size_t b0,
                           size_t b1)
{
    size_t n = (size_t)s->n;
    for (size_t b = b0; b < b1; b++) {
        const double *col = K + b * n;
        double kbb = col[b];
        double *db = d + b * (b - 1) / 2;
        for (size_t a = 0; a < b; a++)
            db[a] = K[a * n + a] + kbb - 2 * col[a];
    }
}

static void pair_dist(const GnmdsSolver *s, const double *K, double *d)
{
    pair_dist_cols(s, K, d, 1, (size_t)s->n);
}

/* L = Σ_p v_p (e_a - e_b)(e_a - e_b)ᵀ: the Laplacian of the pair weights v. */
static void pair_laplacian(const GnmdsSolver *s, const double *v, double *L)
{
    int n = s->n;
    for (int b = 0; b < n; b++)
        L[(size_t)b * n + b] = 0;
    for (int b = 1; b < n; b++) {
        const double *vb = v + (size_t)b * (b - 1) / 2;
        double *col = L + (size_t)b * n;
        for (int a = 0; a < b; a++) {
            col[a] = -vb[a];
            L[(size_t)a * n + b] = -vb[a];
            L[(size_t)a * n + a] += vb[a];
            col[b] += vb[a];
        }
    }
}

/* marg[r] = ⟨A_r, K⟩ for every row. */
static void apply_A(const GnmdsSolver *s, const double *K, double *marg)
{
    pair_dist(s, K, s->pv);
    for (size_t r = 0; r < s->nrow; r++)
        marg[r] = s->pv[s->row[r].far] - s->pv[s->row[r].near];
}

/* L = Σ_r α_r A_r (a Laplacian: symmetric, L·1 = 0). */
static void apply_At(const GnmdsSolver *s, const double *al, double *L)
{
    memset(s->pw, 0, (size_t)s->npair * sizeof(double));
    for (size_t r = 0; r < s->nrow; r++) {
        s->pw[s->row[r].far] += al[r];
        s->pw[s->row[r].near] -= al[r];
    }
    pair_laplacian(s, s->pw, L);
}

/* w = G v: the diagonal, then each stored entry of the strict lower part
 * twice (G is symmetric; half the entries are half the memory traffic, and
 * the product is memory-bound). */
static void gram_rows(const GnmdsSolver *s, const double *v, double *w, size_t p0, size_t p1)
{
    for (size_t p = p0; p < p1; p++)
        w[p] = s->g_diag[p] * v[p];
    for (size_t p = p0; p < p1; p++) {
        double acc = 0, vp = v[p];
        for (int q = s->g_ptr[p]; q < s->g_ptr[p + 1]; q++) {
            int c = s->g_col[q];
            double g = (double)s->g_val[q];
            acc += g * v[c];
            w[c] += g * vp;
        }
        w[p] += acc;
    }
}

/* (gram_rows over the rows [p0, p1) adds their entries to w below p0 too) */
static void gram_apply(const GnmdsSolver *s, const double *v, double *w)
{
    gram_rows(s, v, w, 0, (size_t)s->npair);
}

/* Y = A*A X = D*(G D X). */
static void apply_AtA(const GnmdsSolver *s, const double *X, double *Y)
{
    pair_dist(s, X, s->pv);
    gram_apply(s, s->pv, s->pw);
    pair_laplacian(s, s->pw, Y);
}

/* Large n and two threads.  From LARGE_N stimuli on, the step's dense and
 * pair-space work is done in two halves of fixed extent: G v as two
 * scatters over the row ranges [0, split_g) and [split_g, npair) into two
 * buffers that are then added, the Laplacian's diagonal as two partial sums
 * likewise, and the projection in stages (z_begin, z_end).  A two-thread
 * solve runs the halves at once, one on the caller and one on the worker,
 * and a one-thread solve one after the other: the same operations in the
 * same order, so iterates, iterations and gaps are bit-identical whatever
 * the thread count.  Element-wise work (pair distances, vector updates; the
 * latter through the same BLAS kernel on halves split at a multiple of 64
 * elements, so that each element sees the same code path) is split only
 * when two threads run it; dot products stay whole, on the caller.  Below
 * LARGE_N a two-thread solve only runs the Z-step on the worker during the
 * record pass, and is bit-identical to the serial solver.  (G v as a gather
 * per output in the serial order, which needs BᵀB also by columns, was
 * twice the work of the scatter at N = 1,000, 1M responses.) */
#define LARGE_N GNMDS_PARTIAL_N

typedef void (*HalfFn)(GnmdsSolver *s, int half, void *ctx);

typedef struct {
    GnmdsSolver *s;
    HalfFn fn;
    void *ctx;
} HalfJob;

static void half_job(void *p)
{
    HalfJob *h = p;
    h->fn(h->s, 1, h->ctx);
}

/* fn(s, 0, ctx) and fn(s, 1, ctx): at once on the caller and the worker in a
 * two-thread solve, else one after the other. */
static void halves(GnmdsSolver *s, HalfFn fn, void *ctx)
{
    if (!s->par) {
        fn(s, 0, ctx);
        fn(s, 1, ctx);
        return;
    }
    HalfJob h = {s, fn, ctx};
    worker_start(s->wk, half_job, &h);
    fn(s, 0, ctx);
    worker_wait(s->wk);
}

/* The range [*lo, *hi) of a half: [a, m) or [m, b). */
static void half_range(int half, size_t a, size_t m, size_t b, size_t *lo, size_t *hi)
{
    *lo = half ? m : a;
    *hi = half ? b : m;
}

/* The range of an element-wise pass over an n² vector: a half (split at
 * split_v), or all of it (half = -1). */
static void vec_range(const GnmdsSolver *s, int half, size_t *lo, size_t *hi)
{
    if (half < 0) {
        *lo = 0;
        *hi = (size_t)s->n * s->n;
    } else {
        half_range(half, 0, s->split_v, (size_t)s->n * s->n, lo, hi);
    }
}

/* An element-wise pass fn over an n² vector: as two halves at once in a
 * two-thread solve at large n, else whole (half = -1) on the caller; the
 * halves split at a multiple of 64 entries, so each entry sees the same code. */
static void elementwise(GnmdsSolver *s, HalfFn fn, void *ctx)
{
    if (s->par && s->large)
        halves(s, fn, ctx);
    else
        fn(s, -1, ctx);
}

typedef struct {
    const double *in;
    double *out;
    double a;
} VecArgs;

/* pair_dist over the columns b of a half (the same values as pair_dist) */
static void h_dist(GnmdsSolver *s, int half, void *ctx)
{
    const VecArgs *v = ctx;
    size_t b0, b1;
    half_range(half, 1, (size_t)s->split_c, (size_t)s->n, &b0, &b1);
    pair_dist_cols(s, v->in, v->out, b0, b1);
}

/* G v, one half of the rows: half 0 writes its rows' sums to pw2[0, split_g)
 * (its entries reach no further), half 1 to out (zero below split_g) */
static void h_gram(GnmdsSolver *s, int half, void *ctx)
{
    const VecArgs *va = ctx;
    const double *v = va->in;
    size_t p0, p1;
    half_range(half, 0, (size_t)s->split_g, (size_t)s->npair, &p0, &p1);
    double *w = half ? va->out : s->pw2;
    if (half)
        memset(w, 0, p0 * sizeof(double));
    gram_rows(s, v, w, p0, p1);
}

/* G v's sum of the two halves below split_g */
static void h_gram_add(GnmdsSolver *s, int half, void *ctx)
{
    const VecArgs *va = ctx;
    size_t lo, hi;
    half_range(half, 0, (size_t)s->split_g / 2, (size_t)s->split_g, &lo, &hi);
    for (size_t p = lo; p < hi; p++)
        va->out[p] = s->pw2[p] + va->out[p];
}

/* pair_laplacian, the columns b of a half: their off-diagonal entries, and
 * their contributions to the diagonal summed into s->dg[half] */
static void h_lap(GnmdsSolver *s, int half, void *ctx)
{
    const VecArgs *va = ctx;
    const double *v = va->in;
    double *L = va->out, *dg = s->dg + (size_t)half * s->n;
    int n = s->n;
    size_t b0, b1;
    half_range(half, 1, (size_t)s->split_c, (size_t)n, &b0, &b1);
    memset(dg, 0, (size_t)n * sizeof(double));
    for (size_t b = b0; b < b1; b++) {
        const double *vb = v + b * (b - 1) / 2;
        double *col = L + b * n;
        double db = 0;
        for (size_t a = 0; a < b; a++) {
            col[a] = -vb[a];
            L[a * n + b] = -vb[a];
            dg[a] += vb[a];
            db += vb[a];
        }
        dg[b] += db;
    }
}

/* L = pair_laplacian(v) at large n: the halves, then the diagonal */
static void laplacian_large(GnmdsSolver *s, const double *v, double *L)
{
    VecArgs l = {v, L, 0};
    halves(s, h_lap, &l);
    int n = s->n;
    for (int k = 0; k < n; k++)
        L[(size_t)k * n + k] = s->dg[k] + s->dg[n + k];
}

/* Y = A*A X at large n (same values with one thread or two). */
static void apply_AtA_large(GnmdsSolver *s, const double *X, double *Y)
{
    VecArgs d = {X, s->pv, 0}, g = {s->pv, s->pw, 0};
    if (s->par)
        halves(s, h_dist, &d);
    else
        pair_dist(s, X, s->pv);
    halves(s, h_gram, &g);
    halves(s, h_gram_add, &g);
    laplacian_large(s, s->pw, Y);
}

/* out += a·in over an n² vector (elementwise) */
static void h_axpy(GnmdsSolver *s, int half, void *ctx)
{
    const VecArgs *v = ctx;
    size_t lo, hi;
    vec_range(s, half, &lo, &hi);
    if (hi > lo)
        cblas_daxpy((int)(hi - lo), v->a, v->in + lo, 1, v->out + lo, 1);
}

typedef struct {
    const double *a, *b;
    double part[2];
} DotArgs;

static void h_dot(GnmdsSolver *s, int half, void *ctx)
{
    DotArgs *d = ctx;
    size_t lo, hi;
    half_range(half, 0, s->split_v, (size_t)s->n * s->n, &lo, &hi);
    d->part[half] = hi > lo ? cblas_ddot((int)(hi - lo), d->a + lo, 1, d->b + lo, 1) : 0;
}

/* ⟨a, b⟩ over n² entries; at large n the sum of the two halves' */
static double dot_nn(GnmdsSolver *s, const double *a, const double *b)
{
    if (!s->large)
        return cblas_ddot(s->n * s->n, a, 1, b, 1);
    DotArgs d = {a, b, {0, 0}};
    halves(s, h_dot, &d);
    return d.part[0] + d.part[1];
}

/* X <- (X + Xᵀ)/2 over the columns of a half (as symmetrise) */
static void h_symmetrise(GnmdsSolver *s, int half, void *ctx)
{
    double *X = ctx;
    size_t n = (size_t)s->n, j0, j1;
    half_range(half, 1, (size_t)s->split_c, n, &j0, &j1);
    for (size_t j = j0; j < j1; j++)
        for (size_t i = 0; i < j; i++) {
            double v = 0.5 * (X[j * n + i] + X[i * n + j]);
            X[j * n + i] = X[i * n + j] = v;
        }
}

/* the strict upper triangle of X from its lower one, over the columns of a half */
static void h_mirror(GnmdsSolver *s, int half, void *ctx)
{
    double *X = ctx;
    size_t n = (size_t)s->n, j0, j1;
    half_range(half, 1, (size_t)s->split_c, n, &j0, &j1);
    for (size_t j = j0; j < j1; j++)
        for (size_t i = 0; i < j; i++)
            X[j * n + i] = X[i * n + j];
}

/* Y = (A*A + βI) X, as the serial code computes it below LARGE_N */
static void apply_H(GnmdsSolver *s, const double *X, double *Y)
{
    VecArgs bx = {X, Y, s->beta};
    if (s->large)
        apply_AtA_large(s, X, Y);
    else
        apply_AtA(s, X, Y);
    elementwise(s, h_axpy, &bx);
}

/* The split points of the halves, and the buffers of the large-n path.
 * Returns 0 or -1 (no memory). */
static int large_setup(GnmdsSolver *s)
{
    int np = s->npair;
    long nnz = s->g_ptr[np], acc = 0;
    s->split_g = np;
    for (int p = 0; p < np; p++) {
        acc += 1 + s->g_ptr[p + 1] - s->g_ptr[p];
        if (2 * acc >= nnz + np) {
            s->split_g = p + 1;
            break;
        }
    }
    s->split_c = (int)lround(s->n / sqrt(2.0)); /* a column's work grows with it */
    if (s->split_c < 1)
        s->split_c = 1;
    s->split_v = ((size_t)s->n * s->n / 2) & ~(size_t)63;
    s->pw2 = calloc((size_t)np, sizeof(double));
    s->dg = calloc(2 * (size_t)s->n, sizeof(double));
    return s->pw2 && s->dg ? 0 : -1;
}

typedef struct {
    int r, c;
} PairPair;

static int pairpair_cmp(const void *pa, const void *pb)
{
    const PairPair *a = pa, *b = pb;
    if (a->r != b->r) return a->r < b->r ? -1 : 1;
    if (a->c != b->c) return a->c < b->c ? -1 : 1;
    return 0;
}

/* Builds G = BᵀB: B has one row e_far - e_near per constraint row, so
 * G_pp counts the rows that touch pair p and G_pq (p ≠ q) is minus the rows
 * joining p and q: integers, kept exactly as int.  The strict lower part is
 * in CSR (row p, columns q < p).  Returns 0 or -1 (no memory). */
static int build_gram(GnmdsSolver *s)
{
    size_t m = s->nrow;
    PairPair *t = malloc((m ? m : 1) * sizeof(PairPair));
    s->g_ptr = calloc((size_t)s->npair + 1, sizeof(int));
    s->g_diag = calloc((size_t)s->npair, sizeof(double));
    if (!t || !s->g_ptr || !s->g_diag) {
        free(t);
        return -1;
    }
    for (size_t r = 0; r < m; r++) {
        int f = s->row[r].far, e = s->row[r].near;
        s->g_diag[f] += 1;
        s->g_diag[e] += 1;
        t[r] = f > e ? (PairPair){f, e} : (PairPair){e, f};
    }
    qsort(t, m, sizeof(PairPair), pairpair_cmp);
    size_t u = 0;
    s->g_col = malloc((m ? m : 1) * sizeof(int));
    s->g_val = malloc((m ? m : 1) * sizeof(int));
    if (!s->g_col || !s->g_val) {
        free(t);
        return -1;
    }
    for (size_t q = 0; q < m; q++) {
        if (u > 0 && t[q].r == t[q - 1].r && t[q].c == t[q - 1].c) {
            s->g_val[u - 1]--;
            continue;
        }
        s->g_col[u] = t[q].c;
        s->g_val[u] = -1;
        s->g_ptr[t[q].r + 1]++;
        u++;
    }
    for (int p = 0; p < s->npair; p++)
        s->g_ptr[p + 1] += s->g_ptr[p];
    free(t);
    return 0;
}

/* X <- J X J, symmetrised; means[n] is scratch. */
static void centre(double *X, int n, double *means)
{
    double tot = 0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < j; i++) {
            double v = 0.5 * (X[(size_t)j * n + i] + X[(size_t)i * n + j]);
            X[(size_t)j * n + i] = X[(size_t)i * n + j] = v;
        }
    for (int j = 0; j < n; j++) {
        double m = 0;
        for (int i = 0; i < n; i++)
            m += X[(size_t)j * n + i];
        means[j] = m / n;
        tot += m;
    }
    tot /= (double)n * n;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++)
            X[(size_t)j * n + i] += tot - means[i] - means[j];
}

/* Π_C: centre, then clip the negative eigenvalues. */
static int project_C(GnmdsSolver *s, double *X)
{
    centre(X, s->n, s->means);
    return psd_project(s->eig, X);
}

static double trace(const double *K, int n)
{
    double t = 0;
    for (int i = 0; i < n; i++)
        t += K[(size_t)i * n + i];
    return t;
}

/* Σ w·max(0, 1 - min_c marg) with marg = A(K). */
static double hinge(const GnmdsSolver *s, const double *marg)
{
    double h = 0;
    for (size_t t = 0; t < s->nrec; t++) {
        const Rec *r = &s->rec[t];
        double m = marg[r->row];
        if (r->nrows == 2 && marg[r->row + 1] < m)
            m = marg[r->row + 1];
        if (m < 1)
            h += r->w * (1 - m);
    }
    return h;
}

/* Projection of one record's α onto {α ≥ 0, Σ α ≤ w}; without branches on
 * the data (the record pass runs it on every record of every step, and which
 * face is active is unpredictable).  For two rows outside the simplex the
 * projection is onto the edge Σ α = w: α₁ = (a₁ - a₂ + w)/2 clipped to
 * [0, w], α₂ = w - α₁. */
static inline void box_rec(double *a, int nrows, double w)
{
    if (nrows == 1) {
        a[0] = a[0] < 0 ? 0 : (a[0] > w ? w : a[0]);
        return;
    }
    double b1 = a[0] > 0 ? a[0] : 0, b2 = a[1] > 0 ? a[1] : 0;
    if (b1 + b2 <= w) {
        a[0] = b1;
        a[1] = b2;
        return;
    }
    double sh = 0.5 * (a[0] + a[1] - w);
    double c1 = a[0] - sh, c2 = a[1] - sh;
    if (c1 < 0) {
        c1 = 0;
        c2 = w;
    } else if (c2 < 0) {
        c1 = w;
        c2 = 0;
    }
    a[0] = c1;
    a[1] = c2;
}

/* Per-record projection onto {α ≥ 0, Σ α ≤ w}. */
static void project_box(const GnmdsSolver *s, double *al)
{
    for (size_t t = 0; t < s->nrec; t++)
        box_rec(al + s->rec[t].row, s->rec[t].nrows, s->rec[t].w);
}

/* Eigenpairs of s->L with eigenvalue > vl, ascending, as the first *m
 * entries of s->evals and columns of s->evecs, and in *mu (may be NULL) a
 * proven upper bound on λ_max(s->L), equal to vl when λ_max ≤ vl is proven.
 * With dsyevr these are all of them and μ is the top eigenvalue.  (dsyevr
 * with RANGE = 'V' was measured slower here: LAPACK then bisects and
 * inverse-iterates.)  With s->eigp, the largest by Lanczos (up to PART_KMAX)
 * and μ by
 * a Cholesky proof (eigp_max_bound); dsyevr when that proof fails. */
#define PART_K 16
#define PART_KMAX 64
static int eig_top(GnmdsSolver *s, double vl, int *m, double *mu)
{
    int n = s->n, cnt = n;
    if (s->eigp) {
        /* PART_K pairs, doubled while all are above vl (up to PART_KMAX): the
         * repair wants every direction above λ, as with dsyevr */
        double res[PART_KMAX];
        for (int k = PART_K;; k *= 2) {
            cnt = eigp_top(s->eigp, s->L, k, 1, 1e-8, s->evals, s->evecs, res);
            if (cnt < 0)
                return -1;
            if (cnt < k || s->evals[0] <= vl || 2 * k > PART_KMAX)
                break;
        }
        int pr = 0;
        if (mu) {
            double est = cnt > 0 ? s->evals[cnt - 1] : vl;
            pr = eigp_max_bound(s->eigp, s->L, est, cnt > 0 ? res[cnt - 1] : 0, vl, mu);
            if (pr < 0)
                return -1;
        }
        if (pr == 1)
            cnt = n; /* the proof failed: the full decomposition below */
    }
    if (cnt == n) {
        if (eig_sym(s->eig, s->L, s->evals, s->evecs) != 0)
            return -1;
    }
    int first = cnt;
    while (first > 0 && s->evals[first - 1] > vl)
        first--;
    *m = cnt - first;
    if (first > 0 && *m > 0) {
        memmove(s->evals, s->evals + first, (size_t)*m * sizeof(double));
        memmove(s->evecs, s->evecs + (size_t)first * n, (size_t)*m * n * sizeof(double));
    }
    if (mu && cnt == n)
        *mu = *m > 0 ? s->evals[*m - 1] : vl;
    return 0;
}

/* The *cnt largest eigenpairs of the centred symmetric K, ascending, in
 * s->evals / s->evecs: all n with dsyevr, at most kmax with s->eigp. */
static int eig_top_of(GnmdsSolver *s, const double *K, int kmax, int *cnt)
{
    if (s->eigp) {
        *cnt = eigp_top(s->eigp, K, kmax, 1, 1e-6, s->evals, s->evecs, NULL);
        return *cnt < 0 ? -1 : 0;
    }
    *cnt = s->n;
    return eig_sym(s->eig, K, s->evals, s->evecs);
}

static double rel_gap(double p, double d)
{
    double g = (p - d) / fmax(1.0, fabs(p));
    return g > 0 ? g : 0;
}

/* Dual repair.  Uniform scaling α·λ/μ makes α feasible but loses Σα(μ-λ)/μ,
 * and ADMM drives μ → λ slowly.  Instead, for each eigenvector v of L(α)
 * with eigenvalue μ_q > λ, remove α from the rows that push along v hardest
 * (c_r = ⟨A_r, vvᵀ⟩ > 0, largest first: a fractional knapsack) until the
 * first-order excess μ_q - λ is gone.  The result is only a candidate: the
 * caller re-verifies it with an eigendecomposition, so the bound stays exact.
 * Writes the candidate to s->rep_al; evals/evecs are those of L(al). */
static void dual_repair(GnmdsSolver *s, const double *al, const double *evals,
                        const double *evecs, int nabove, double lam)
{
    size_t nr = s->nrow;
    int n = s->n;
    double *pd = s->pv; /* pair scratch: (v_a - v_b)² */
    memcpy(s->rep_al, al, nr * sizeof(double));
    for (int q = nabove - 1; q >= 0; q--) {
        const double *v = evecs + (size_t)q * n;
        for (int b = 1; b < n; b++) {
            double *pb = pd + (size_t)b * (b - 1) / 2;
            for (int a = 0; a < b; a++)
                pb[a] = (v[a] - v[b]) * (v[a] - v[b]);
        }
        /* δ_r = θ α_r c_r⁺, θ so that Σ δ_r c_r = μ_q - λ (spread out: removing
         * α_r also adds E_near, so concentrated removals raise other directions) */
        double num = 0, cmax = 0;
        for (size_t r = 0; r < nr; r++) {
            double c = pd[s->row[r].far] - pd[s->row[r].near];
            c = c > 0 && s->rep_al[r] > 0 ? c : 0;
            s->rep_c[r] = c;
            num += s->rep_al[r] * c * c;
            if (c > cmax)
                cmax = c;
        }
        if (num <= 0)
            continue;
        double th = (evals[q] - lam) / num;
        if (th * cmax > 1)
            th = 1 / cmax;
        for (size_t r = 0; r < nr; r++)
            s->rep_al[r] -= th * s->rep_al[r] * s->rep_c[r];
    }
}

/* Active-set polish of the dual.  At the optimum, S = λI - L(α) ⪰ 0 with
 * S·K = 0, so L(α) = λ on the range of K and ≤ λ elsewhere; ADMM reaches this
 * slowly, which is its long tail.  The rows whose margin is within ε of 1
 * (the active hinges) are the only ones an optimal α moves between the
 * bounds, so: with W an orthonormal basis of K's range (the eigenvectors
 * above τ·top), solve Wᵀ L(α + Δ) W = λ I for the least change Δ on the
 * active rows (a p = d(d+1)/2-row system), clip to the box, then extend W by
 * the eigenvectors of L where it still exceeds λ and solve again.  Like
 * dual_repair this only proposes α′: the caller verifies it by dsyevr, so the
 * bound stays exact.  Writes s->pol_al; returns 0, 1 when there is nothing to
 * polish, -1 on failure.  Uses s->evals, s->evecs and s->L as scratch. */
#define POL_DMAX 12
#define POL_PMAX (POL_DMAX * (POL_DMAX + 1) / 2)
#define POL_PASSES 2

/* One least-change solve of Wᵀ L(pol_al) W = λ I over the nf listed rows,
 * W = s->pol_W (n x d, column-major, orthonormal). Returns 0 or 1 (singular). */
static int polish_solve(GnmdsSolver *s, int d, size_t nf, double lam)
{
    int n = s->n, p = d * (d + 1) / 2;
    size_t nr = s->nrow;
    const double r2 = sqrt(2.0);
    for (int q = 0; q < d; q++)
        for (int a = 0; a < n; a++)
            s->pol_ua[(size_t)a * d + q] = s->pol_W[(size_t)q * n + a];
    /* rows of M: vec(Wᵀ A_r W) = vec(g gᵀ - h hᵀ), off-diagonals weighted √2 */
    for (size_t f = 0; f < nf; f++) {
        const Row *rw = &s->row[s->pol_idx[f]];
        const double *fa = s->pol_ua + (size_t)s->pair_a[rw->far] * d;
        const double *fb = s->pol_ua + (size_t)s->pair_b[rw->far] * d;
        const double *na = s->pol_ua + (size_t)s->pair_a[rw->near] * d;
        const double *nb = s->pol_ua + (size_t)s->pair_b[rw->near] * d;
        double g[POL_DMAX], h[POL_DMAX];
        for (int q = 0; q < d; q++) {
            g[q] = fa[q] - fb[q];
            h[q] = na[q] - nb[q];
        }
        double *Mrow = s->pol_M + f * (size_t)p;
        int e = 0;
        for (int i = 0; i < d; i++)
            for (int j = i; j < d; j++)
                Mrow[e++] = (g[i] * g[j] - h[i] * h[j]) * (i == j ? 1 : r2);
    }
    /* residual R = λI - Wᵀ L(α) W, from the pair weights of L(α) */
    memset(s->pw, 0, (size_t)s->npair * sizeof(double));
    for (size_t r = 0; r < nr; r++) {
        s->pw[s->row[r].far] += s->pol_al[r];
        s->pw[s->row[r].near] -= s->pol_al[r];
    }
    double *z = s->pol_z;
    memset(z, 0, (size_t)p * sizeof(double));
    for (int q = 0; q < s->npair; q++) {
        double wq = s->pw[q];
        if (wq == 0)
            continue;
        const double *ua = s->pol_ua + (size_t)s->pair_a[q] * d;
        const double *ub = s->pol_ua + (size_t)s->pair_b[q] * d;
        double g[POL_DMAX];
        for (int i = 0; i < d; i++)
            g[i] = ua[i] - ub[i];
        int e = 0;
        for (int i = 0; i < d; i++)
            for (int j = i; j < d; j++)
                z[e++] -= wq * g[i] * g[j];
    }
    for (int i = 0, e = 0; i < d; i++)
        for (int j = i; j < d; j++, e++)
            z[e] = (z[e] + (i == j ? lam : 0)) * (i == j ? 1 : r2);
    /* least change: Δ = Mᵀ (M Mᵀ)⁻¹ R */
    double *G = s->pol_G;
    cblas_dsyrk(CblasRowMajor, CblasUpper, CblasTrans, p, (int)nf, 1.0, s->pol_M, p, 0.0, G, p);
    double tr = 0;
    for (int i = 0; i < p; i++)
        tr += G[(size_t)i * p + i];
    for (int i = 0; i < p; i++)
        G[(size_t)i * p + i] += 1e-12 * tr / p + 1e-300;
    if (LAPACKE_dposv(LAPACK_ROW_MAJOR, 'U', p, 1, G, p, z, 1) != 0)
        return 1;
    cblas_dgemv(CblasRowMajor, CblasNoTrans, (int)nf, p, 1.0, s->pol_M, p, z, 1, 0.0,
                s->pol_dl, 1);
    for (size_t f = 0; f < nf; f++)
        s->pol_al[s->pol_idx[f]] += s->pol_dl[f];
    project_box(s, s->pol_al);
    return 0;
}

static int polish_dual(GnmdsSolver *s, const double *K, const double *al, double lam)
{
    int n = s->n;
    size_t nr = s->nrow;
    const double eps = s->pol_eps, tau = s->pol_tau;
    int cnt;
    if (eig_top_of(s, K, POL_DMAX, &cnt) != 0)
        return -1;
    double top = cnt > 0 ? s->evals[cnt - 1] : 0;
    if (!(top > 0))
        return 1;
    int d = 0;
    while (d < POL_DMAX && d < cnt && s->evals[cnt - 1 - d] > tau * top) {
        memcpy(s->pol_W + (size_t)d * n, s->evecs + (size_t)(cnt - 1 - d) * n,
               (size_t)n * sizeof(double));
        d++;
    }
    /* the active rows: margin within ε of 1 */
    size_t nf = 0;
    for (size_t r = 0; r < nr; r++)
        if (fabs(s->marg[r] - 1) <= eps)
            s->pol_idx[nf++] = (int)r;
    if (d == 0 || nf < (size_t)POL_PMAX)
        return 1;
    if (nf > s->pol_cap) {
        double *M = realloc(s->pol_M, nf * (size_t)POL_PMAX * sizeof(double));
        if (!M)
            return -1;
        s->pol_M = M;
        double *dl = realloc(s->pol_dl, nf * sizeof(double));
        if (!dl)
            return -1;
        s->pol_dl = dl;
        s->pol_cap = nf;
    }
    memcpy(s->pol_al, al, nr * sizeof(double));
    for (int pass = 0; pass < s->pol_passes; pass++) {
        if (polish_solve(s, d, nf, lam) != 0)
            return pass > 0 ? 0 : 1;
        if (pass + 1 == s->pol_passes || d == POL_DMAX)
            break;
        /* extend W by the directions where L(α′) still exceeds λ */
        int na;
        apply_At(s, s->pol_al, s->L);
        if (eig_top(s, lam, &na, NULL) != 0)
            return -1;
        for (int q = na - 1; q >= 0 && d < POL_DMAX; q--) {
            double *v = s->pol_W + (size_t)d * n;
            memcpy(v, s->evecs + (size_t)q * n, (size_t)n * sizeof(double));
            for (int c = 0; c < d; c++) {
                const double *wc = s->pol_W + (size_t)c * n;
                double dot = cblas_ddot(n, v, 1, wc, 1);
                cblas_daxpy(n, -dot, wc, 1, v, 1);
            }
            double nv = cblas_dnrm2(n, v, 1);
            if (nv < 1e-6)
                continue;
            cblas_dscal(n, 1 / nv, v, 1);
            d++;
        }
    }
    return 0;
}

/* Scores (K, α): primal value P(K), and a lower bound from α.  For λ > 0 the
 * bound Σα'·min(1, λ/μ(α')) is a certificate for any α' in the box; it is
 * taken at α, at its polish (polish_dual) and at its repair (dual_repair);
 * pref is the best primal value known, to skip repairs that cannot certify.  For λ = 0 it is Σα - Tr K·μ⁺,
 * the Lagrangian bound over {Tr K' ≤ Tr K} (a KKT residual, see gnmds.h). */
static int score(GnmdsSolver *s, const double *K, const double *al, double pref, double *p,
                 double *d)
{
    int n = s->n;
    apply_A(s, K, s->marg);
    *p = s->set.lambda * trace(K, n) + hinge(s, s->marg);
    double sa = 0;
    for (size_t r = 0; r < s->nrow; r++)
        sa += al[r];
    /* only the eigenpairs above λ matter: μ, and the directions to repair */
    double lam = s->set.lambda;
    int na;
    double mu;
    apply_At(s, al, s->L);
    if (eig_top(s, lam, &na, &mu) != 0)
        return -1;
    if (lam > 0)
        *d = mu <= lam ? sa : sa * lam / mu;
    else
        *d = mu <= 0 ? sa : sa - trace(K, n) * mu;
    const double *src = al;
    double ssrc = sa;
    if (lam > 0 && s->set.dual_repair && s->pol_eps > 0 && rel_gap(*p, *d) > s->set.tol) {
        int pr = polish_dual(s, K, al, lam);
        if (pr < 0)
            return -1;
        if (pr == 0) {
            double sp = 0;
            for (size_t r = 0; r < s->nrow; r++)
                sp += s->pol_al[r];
            int np;
            double mp;
            apply_At(s, s->pol_al, s->L);
            if (eig_top(s, lam, &np, &mp) != 0)
                return -1;
            double dp = mp <= lam ? sp : sp * lam / mp;
            /* the repair continues from α′ even when its own bound is lower:
             * α′ sits much closer to μ = λ, so repair closes more of the gap */
            if (dp > *d)
                *d = dp;
            src = s->pol_al;
            ssrc = sp;
            mu = mp;
            na = np;
        }
    }
    if (lam > 0 && mu > lam && s->set.dual_repair) {
        /* a few rounds while each still closes a tenth of the gap left */
        double pr = fmin(*p, pref);
        for (int round = 0; round < REP_ROUNDS && mu > lam; round++) {
            /* repair only lowers α, so its bound is at most Σα: skip the
             * rounds when even that could not certify (pref, the best primal) */
            if (rel_gap(pr, ssrc) > s->set.tol)
                break;
            double before = *d;
            dual_repair(s, src, s->evals, s->evecs, na, lam);
            src = s->rep_al;
            double sr = 0;
            for (size_t r = 0; r < s->nrow; r++)
                sr += s->rep_al[r];
            apply_At(s, s->rep_al, s->L);
            if (eig_top(s, lam, &na, &mu) != 0)
                return -1;
            ssrc = sr;
            double dr = mu <= lam ? sr : sr * lam / mu;
            if (dr > *d)
                *d = dr;
            if (*d - before < 0.1 * (*p - before))
                break;
        }
    }
    return 0;
}

/* ‖A‖ by power iteration on A*A over centred symmetric matrices. */
static double estimate_opnorm(GnmdsSolver *s)
{
    int n = s->n;
    size_t nn = (size_t)n * n;
    double *X = s->x;
    unsigned state = 12345u;
    for (size_t q = 0; q < nn; q++) {
        state = state * 1103515245u + 12345u;
        X[q] = (double)((state >> 8) & 0xffff) / 65536.0 - 0.5;
    }
    centre(X, n, s->means);
    double nrm = 0;
    for (int it = 0; it < 40; it++) {
        double x2 = cblas_dnrm2((int)nn, X, 1);
        if (x2 == 0)
            return 0;
        cblas_dscal((int)nn, 1.0 / x2, X, 1);
        apply_AtA(s, X, s->L);
        memcpy(X, s->L, nn * sizeof(double));
        nrm = cblas_dnrm2((int)nn, X, 1);
    }
    memset(X, 0, nn * sizeof(double));
    return sqrt(nrm);
}

void gnmds_finish(GnmdsSolver *s)
{
    if (!s)
        return;
    double *bufs[] = {s->x, s->Kbest, s->L, s->rhs, s->tmp, s->evals, s->evecs, s->means,
                      s->cg_r, s->cg_p, s->cg_Ap, s->cg_hx, s->al, s->marg, s->w, s->f,
                      s->rep_al, s->rep_c, s->prev_w, s->pol_al, s->pol_W, s->pol_ua, s->pol_M, s->pol_G,
                      s->pol_z, s->pol_dl};
    for (size_t q = 0; q < sizeof bufs / sizeof bufs[0]; q++)
        free(bufs[q]);
    free(s->rec);
    free(s->row);
    free(s->pv);
    free(s->pw);
    free(s->pq_w);
    free(s->pq_f);
    free(s->g_ptr);
    free(s->g_col);
    free(s->g_val);
    free(s->g_diag);
    free(s->rec_w);
    free(s->rec_nr);
    free(s->pol_idx);
    worker_free(s->wk);
    free(s->pw2);
    free(s->dg);
    free(s->pair_a);
    free(s->pair_b);
    eig_work_free(s->eig);
    eigp_free(s->eigp);
    free(s);
}

GnmdsSolver *gnmds_init(int n, const Triplet *t, size_t count, const GnmdsSettings *settings,
                        char **errmsg)
{
    GnmdsSolver *s = NULL;
    GnmdsSettings set = settings ? *settings : gnmds_default_settings();
    if (check_settings(&set, errmsg) != 0)
        return NULL;
    if (n < 2) {
        put_err(errmsg, "gnmds: need at least 2 stimuli (got n = %d)", n);
        return NULL;
    }
    if (count > 0 && !t) {
        put_err(errmsg, "gnmds: %zu responses but no array", count);
        return NULL;
    }
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &t[q];
        if (x->i < 0 || x->j < 0 || x->k < 0 || x->i >= n || x->j >= n || x->k >= n) {
            put_err(errmsg, "gnmds: response %zu has index out of range [0, %d): "
                                    "(%d, %d, %d)", q, n, x->i, x->j, x->k);
            return NULL;
        }
        if (x->i == x->j || x->i == x->k || x->j == x->k) {
            put_err(errmsg, "gnmds: response %zu repeats a stimulus: (%d, %d, %d)", q,
                                    x->i, x->j, x->k);
            return NULL;
        }
        if (x->kind != TRIPLET_ODD && x->kind != TRIPLET_CLASSIC) {
            put_err(errmsg, "gnmds: response %zu has unknown kind %d", q, (int)x->kind);
            return NULL;
        }
        if (!(x->w >= 0) || !isfinite(x->w)) {
            put_err(errmsg, "gnmds: response %zu has bad weight %g", q, x->w);
            return NULL;
        }
    }
    s = calloc(1, sizeof *s);
    if (!s)
        goto nomem;
    s->n = n;
    s->set = set;
    s->rec = malloc((count ? count : 1) * sizeof(Rec));
    if (!s->rec)
        goto nomem;
    size_t m = 0;
    for (size_t q = 0; q < count; q++) {
        if (t[q].w == 0)
            continue;
        Rec r = {t[q].i, t[q].j, t[q].k, t[q].kind, t[q].w, 0, 0};
        if (r.kind == TRIPLET_ODD && r.i > r.j) {
            int x = r.i;
            r.i = r.j;
            r.j = x;
        }
        s->rec[m++] = r;
    }
    qsort(s->rec, m, sizeof(Rec), rec_cmp);
    size_t u = 0;
    for (size_t q = 0; q < m; q++) {
        if (u > 0 && rec_cmp(&s->rec[u - 1], &s->rec[q]) == 0)
            s->rec[u - 1].w += s->rec[q].w;
        else
            s->rec[u++] = s->rec[q];
    }
    s->nrec = u;
    s->row = malloc((2 * u + 1) * sizeof(Row));
    if (!s->row)
        goto nomem;
    size_t nr = 0;
    for (size_t q = 0; q < u; q++) {
        Rec *r = &s->rec[q];
        r->row = (int)nr;
        s->wsum += r->w;
        if (r->kind == TRIPLET_ODD) {
            /* Eq. 8: D_jk - D_ij ≥ 1 - ξ and D_ik - D_ij ≥ 1 - ξ */
            s->row[nr++] = (Row){pair_index(r->j, r->k), pair_index(r->i, r->j)};
            s->row[nr++] = (Row){pair_index(r->i, r->k), pair_index(r->i, r->j)};
            r->nrows = 2;
        } else {
            s->row[nr++] = (Row){pair_index(r->i, r->k), pair_index(r->i, r->j)}; /* D_ik - D_ij */
            r->nrows = 1;
        }
    }
    s->nrow = nr;
    s->rec_w = malloc((s->nrec ? s->nrec : 1) * sizeof(double));
    s->rec_nr = malloc(s->nrec ? s->nrec : 1);
    if (!s->rec_w || !s->rec_nr)
        goto nomem;
    for (size_t q = 0; q < s->nrec; q++) {
        s->rec_w[q] = s->rec[q].w;
        s->rec_nr[q] = (unsigned char)s->rec[q].nrows;
    }
    size_t nn = (size_t)n * n, rr = nr ? nr : 1;
    s->eig = eig_work_new(n);
    if (eigp_use(&set, n) && !(s->eigp = eigp_new(n, 2 * PART_KMAX + 40)))
        goto nomem;
    double **nbufs[] = {&s->x, &s->Kbest, &s->L, &s->rhs, &s->tmp, &s->evecs, &s->cg_r,
                        &s->cg_p, &s->cg_Ap, &s->cg_hx};
    double **rbufs[] = {&s->al, &s->marg};
    int ok = s->eig != NULL;
    for (size_t q = 0; q < sizeof nbufs / sizeof nbufs[0]; q++)
        ok &= (*nbufs[q] = calloc(nn, sizeof(double))) != NULL;
    for (size_t q = 0; q < sizeof rbufs / sizeof rbufs[0]; q++)
        ok &= (*rbufs[q] = calloc(rr, sizeof(double))) != NULL;
    s->dim = 2 * rr + 2 * nn;
    ok &= (s->w = calloc(s->dim, sizeof(double))) != NULL;
    ok &= (s->f = calloc(s->dim, sizeof(double))) != NULL;
    if (ok)
        set_views(s);
    ok &= (s->evals = calloc((size_t)n, sizeof(double))) != NULL;
    ok &= (s->means = calloc((size_t)n, sizeof(double))) != NULL;
    s->npair = n * (n - 1) / 2;
    ok &= (s->rep_al = calloc(rr, sizeof(double))) != NULL;
    ok &= (s->rep_c = calloc(rr, sizeof(double))) != NULL;
    ok &= (s->pv = calloc((size_t)s->npair, sizeof(double))) != NULL;
    ok &= (s->pw = calloc((size_t)s->npair, sizeof(double))) != NULL;
    ok &= (s->pq_w = calloc((size_t)s->npair, sizeof(double))) != NULL;
    ok &= (s->pq_f = calloc((size_t)s->npair, sizeof(double))) != NULL;
    ok &= (s->pol_al = calloc(rr, sizeof(double))) != NULL;
    ok &= (s->prev_w = calloc(s->dim, sizeof(double))) != NULL;
    s->prev_lambda = NAN;
    ok &= (s->pol_idx = calloc(rr, sizeof(int))) != NULL;
    ok &= (s->pol_ua = calloc((size_t)n * POL_DMAX, sizeof(double))) != NULL;
    ok &= (s->pol_W = calloc((size_t)n * POL_DMAX, sizeof(double))) != NULL;
    ok &= (s->pol_G = calloc((size_t)POL_PMAX * POL_PMAX, sizeof(double))) != NULL;
    ok &= (s->pol_z = calloc(POL_PMAX, sizeof(double))) != NULL;
    ok &= (s->pair_a = calloc((size_t)s->npair + 1, sizeof(int))) != NULL;
    ok &= (s->pair_b = calloc((size_t)s->npair + 1, sizeof(int))) != NULL;
    if (!ok || build_gram(s) != 0)
        goto nomem;
    s->large = n >= LARGE_N;
    if (s->large && large_setup(s) != 0)
        goto nomem;
    for (int b = 1; b < n; b++)
        for (int a = 0; a < b; a++) {
            s->pair_a[pair_index(a, b)] = a;
            s->pair_b[pair_index(a, b)] = b;
        }
    /* measured on (a) and its λ path: τ = 1e-2 admits a dozen first-order
     * directions (the range is 4-D), ε in 3e-3..3e-2 made no difference */
    s->pol_eps = 1e-2;
    s->pol_tau = 0.3;
    s->pol_passes = POL_PASSES;
    s->opnorm = nr ? estimate_opnorm(s) : 0;
    /* β balances the two blocks of the split; ‖A‖²/100 keeps CG well conditioned */
    s->beta = fmax(1e-3, s->opnorm * s->opnorm / 100);
    s->rho = 1.0;
    s->rho_gain = 1.0;
    s->last_lambda = set.lambda;

    return s;
nomem:
    gnmds_finish(s);
    put_err(errmsg, "gnmds: out of memory (n = %d, %zu responses)", n, count);
    return NULL;
}

int gnmds_update_settings(GnmdsSolver *s, const GnmdsSettings *settings, char **errmsg)
{
    if (check_settings(settings, errmsg) != 0)
        return -1;
    int use = eigp_use(settings, s->n);
    if (use && !s->eigp && !(s->eigp = eigp_new(s->n, 2 * PART_KMAX + 40))) {
        put_err(errmsg, "gnmds: out of memory (Lanczos workspace, n = %d)", s->n);
        return -1;
    }
    if (!use) {
        eigp_free(s->eigp);
        s->eigp = NULL;
    }
    s->set = *settings;
    return 0;
}

void gnmds_reset(GnmdsSolver *s)
{
    s->have_solution = 0;
    s->rho_gain = 1.0;
    s->prev_lambda = NAN;
}

int gnmds_n(const GnmdsSolver *s) { return s->n; }
size_t gnmds_records(const GnmdsSolver *s) { return s->nrec; }

static double training_error(const GnmdsSolver *s, const double *K)
{
    if (s->wsum <= 0)
        return 0;
    int n = s->n;
    double bad = 0;
    for (size_t t = 0; t < s->nrec; t++) {
        const Rec *r = &s->rec[t];
        double dij = dist(K, n, r->i, r->j), dik = dist(K, n, r->i, r->k);
        int ok = dij < dik;
        if (r->kind == TRIPLET_ODD)
            ok = ok && dij < dist(K, n, r->j, r->k);
        if (!ok)
            bad += r->w;
    }
    return bad / s->wsum;
}

/* X <- (X + Xᵀ)/2.  A*A reads one triangle of its argument (pair_dist) and
 * writes both (pair_laplacian), so on a non-symmetric vector it is not a
 * symmetric operator, and CG fed with the rounding-level asymmetry of Z - U
 * (dsyevr's reconstruction) could diverge: seen on a 6-stimulus instance
 * after a change of rounding elsewhere.  With b and the start symmetric,
 * every CG vector stays exactly symmetric. */
static void symmetrise(double *X, int n)
{
    for (int j = 1; j < n; j++)
        for (int i = 0; i < j; i++) {
            double v = 0.5 * (X[(size_t)j * n + i] + X[(size_t)i * n + j]);
            X[(size_t)j * n + i] = X[(size_t)i * n + j] = v;
        }
}

typedef struct {
    double *x, *hx, *r, *p;
    const double *Ap;
    double a, bt;
} CgStep;

/* x += a p, (A*A + βI) x += a Ap, r -= a Ap */
static void h_cg_update(GnmdsSolver *s, int half, void *ctx)
{
    CgStep *c = ctx;
    size_t lo, hi;
    vec_range(s, half, &lo, &hi);
    int m = (int)(hi - lo);
    if (m <= 0)
        return;
    cblas_daxpy(m, c->a, c->p + lo, 1, c->x + lo, 1);
    cblas_daxpy(m, c->a, c->Ap + lo, 1, c->hx + lo, 1);
    cblas_daxpy(m, -c->a, c->Ap + lo, 1, c->r + lo, 1);
}

/* p = r + bt p */
static void h_cg_direction(GnmdsSolver *s, int half, void *ctx)
{
    CgStep *c = ctx;
    size_t lo, hi;
    vec_range(s, half, &lo, &hi);
    for (size_t q = lo; q < hi; q++)
        c->p[q] = c->r[q] + c->bt * c->p[q];
}

/* CG on (A*A + βI) x = b, warm-started from x; stops at ‖r‖ ≤ tol or maxit.
 * Returns the iterations used. */
static int cg_solve(GnmdsSolver *s, const double *b, double *x, double tol, int maxit)
{
    int n = s->n;
    int nn = n * n;
    double *r = s->cg_r, *p = s->cg_p, *Ap = s->cg_Ap;
    double *hx = s->cg_hx;
    if (!s->cg_hx_ok) {
        symmetrise(x, n);
        apply_H(s, x, hx);
        s->cg_hx_ok = 1;
    }
    for (int q = 0; q < nn; q++)
        r[q] = b[q] - hx[q];
    memcpy(p, r, (size_t)nn * sizeof(double));
    double rr = dot_nn(s, r, r);
    int k = 0;
    for (; k < maxit && sqrt(rr) > tol; k++) {
        apply_H(s, p, Ap);
        double pAp = dot_nn(s, p, Ap);
        if (!(pAp > 0))
            break;
        double a = rr / pAp;
        CgStep st = {x, hx, r, p, Ap, a, 0};
        elementwise(s, h_cg_update, &st);
        double rn = dot_nn(s, r, r);
        st.bt = rn / rr;
        rr = rn;
        elementwise(s, h_cg_direction, &st);
    }
    return k;
}

/* From LARGE_N stimuli on, the Z-step's projection is staged (lapack.h's
 * psd_reduce / psd_part / psd_assemble: only the positive eigenpairs, by
 * MRRR, in two parts that two threads run at once); below, one dsyevr
 * (psd_project), so that small solves are unchanged.  At
 * n = 1,000 (the iterate of iteration 200 of bench_scale's 1M instance, 283
 * positive eigenvalues, one thread) dsyevr took 0.196 s CPU, dsyevd 0.154,
 * dsyevr RANGE = 'V' on the positive side 0.189; the stages: dsytrd 0.052,
 * dstemr on the positive side 0.067 (or two halves of 0.033 and 0.032), dormtr
 * on those 283 columns 0.020, the dsyrk 0.007. */

typedef struct {
    GnmdsSolver *s;
    double relax;
    int rc;         /* 0, or -1 on an eigensolver failure */
    int part_rc[PSD_PARTS];
    double part_d2[2];
    double dZ2;     /* ‖ΔZ‖² */
    double seconds; /* wall time */
} ZStep;

/* F's U = U + x̂ - F's Z and its ‖ΔZ‖², on the entries [lo, hi). */
static double z_finish_range(GnmdsSolver *s, size_t lo, size_t hi)
{
    size_t nn = (size_t)s->n * s->n, rr = s->nrow ? s->nrow : 1;
    double *fZ = s->f + 2 * rr, *fU = s->f + 2 * rr + nn;
    double d2 = 0;
    for (size_t q = lo; q < hi; q++) {
        fU[q] = s->U[q] + s->tmp[q] - fZ[q];
        d2 += (fZ[q] - s->Z[q]) * (fZ[q] - s->Z[q]);
    }
    return d2;
}

static void z_finish(ZStep *z)
{
    z->dZ2 = z_finish_range(z->s, 0, (size_t)z->s->n * z->s->n);
}

/* at large n: the two halves, ‖ΔZ‖² summed per half */
static void h_z_finish(GnmdsSolver *s, int half, void *ctx)
{
    ZStep *z = ctx;
    size_t lo, hi;
    half_range(half, 0, s->split_v, (size_t)s->n * s->n, &lo, &hi);
    z->part_d2[half] = z_finish_range(s, lo, hi);
}

/* Z-step of admm_step, first part (a WorkerFn): F's Z = Π_C(x̂ + U) with
 * x̂ = relax·x + (1 - relax)·Z, and F's U = U + x̂ - F's Z; for a staged
 * projection only up to the reduction (z_end does the rest). */
static void z_begin(void *arg)
{
    ZStep *z = arg;
    GnmdsSolver *s = z->s;
    double t0 = now_seconds();
    size_t nn = (size_t)s->n * s->n, rr = s->nrow ? s->nrow : 1;
    double *fZ = s->f + 2 * rr;
    const double relax = z->relax;
    for (size_t q = 0; q < nn; q++) {
        double xr = relax * s->x[q] + (1 - relax) * s->Z[q];
        s->tmp[q] = xr;
        fZ[q] = xr + s->U[q];
    }
    if (s->large) {
        centre(fZ, s->n, s->means);
        z->rc = psd_reduce(s->eig, fZ) < 0 ? -1 : 0;
    } else if (project_C(s, fZ) != 0) {
        z->rc = -1;
    } else {
        z_finish(z);
    }
    z->seconds = now_seconds() - t0;
}

/* one part of the staged projection's eigenpairs */
static void h_psd_part(GnmdsSolver *s, int half, void *ctx)
{
    ZStep *z = ctx;
    size_t rr = s->nrow ? s->nrow : 1;
    z->part_rc[half] = psd_part(s->eig, s->f + 2 * rr, half, PSD_PARTS);
}

/* Z-step, second part: a staged projection's eigenpairs (both threads when
 * there are two), the assembly and z_finish. */
static void z_end(ZStep *z)
{
    GnmdsSolver *s = z->s;
    if (!s->large)
        return;
    double t0 = now_seconds();
    size_t nn = (size_t)s->n * s->n, rr = s->nrow ? s->nrow : 1;
    double *fZ = s->f + 2 * rr;
    if (z->rc == 0) {
        halves(s, h_psd_part, z);
        for (int p = 0; p < PSD_PARTS; p++)
            if (z->part_rc[p] != 0)
                z->rc = -1;
    }
    if (z->rc == 0) {
        psd_assemble(s->eig, fZ);
        halves(s, h_mirror, fZ);
        halves(s, h_z_finish, z);
        z->dZ2 = z->part_d2[0] + z->part_d2[1];
    } else {
        /* a stage failed (MRRR can, rarely): the whole dsyevr projection of
         * x̂ + U, rebuilt from x̂ (kept in tmp) */
        for (size_t q = 0; q < nn; q++)
            fZ[q] = s->tmp[q] + s->U[q];
        z->rc = project_C(s, fZ);
        if (z->rc == 0)
            z_finish(z);
    }
    z->seconds += now_seconds() - t0;
}

typedef struct {
    double beta, shift;
} RhsArgs;

/* rhs += β(Z - U) + shift on a half of the n² entries, or all (half = -1) */
static void h_rhs(GnmdsSolver *s, int half, void *ctx)
{
    const RhsArgs *a = ctx;
    size_t lo, hi;
    vec_range(s, half, &lo, &hi);
    for (size_t q = lo; q < hi; q++)
        s->rhs[q] += a->beta * (s->Z[q] - s->U[q]) + a->shift;
}

/* One over-relaxed ADMM step F: reads the state w = (y, u, Z, U), writes
 * F(w) to f, the CG solution to s->x and, when want_al (a certificate check
 * follows), the hinge dual α (in the box) to s->al.  dy2 and dZ2 get ‖Δy‖²
 * and ‖ΔZ‖², ry2 the primal residual ‖A x - y‖² of F(w) (for the CG
 * accuracy, so a check needs no pass of its own).  Returns CG steps, or -1 on an
 * eigensolver failure. */
static int admm_step(GnmdsSolver *s, double lam, double cg_tol, int want_al, double *dy2,
                     double *dZ2, double *ry2)
{
    int n = s->n;
    size_t nr = s->nrow, rr = nr ? nr : 1;
    const double relax = 1.6, rho = s->rho, beta = s->beta;
    double *fy = s->f, *fu = s->f + rr;
    double t0 = now_seconds();
    /* x-step: (A*A + βI) x = A*(y - u) + β(Z - U) - (λ/ρ) J */
    RhsArgs ra = {beta, lam / rho / n};
    if (s->large)
        laplacian_large(s, s->pq_w, s->rhs);
    else
        pair_laplacian(s, s->pq_w, s->rhs);
    elementwise(s, h_rhs, &ra);
    for (int i = 0; i < n; i++)
        s->rhs[(size_t)i * n + i] -= lam / rho;
    if (s->large && s->par)
        halves(s, h_symmetrise, s->rhs);
    else
        symmetrise(s->rhs, n);
    int cg = cg_solve(s, s->rhs, s->x, cg_tol, 100);
    double t1 = now_seconds();
    s->tm_cg += t1 - t0;
    /* The Z-step needs only x: with two threads it runs on the worker during
     * the record pass below (which reads x and writes only y, u, α, pq_f). */
    ZStep zs = {s, relax, 0, {0}, {0, 0}, 0, 0};
    if (s->par)
        worker_start(s->wk, z_begin, &zs);
    /* y-step, one pass over the records: A x, the prox of the hinge (Eq. 7's
     * slack) at the relaxed point with its dual α = Π_box(ρ(1 - a)), and the
     * pair weights of the next x-step's A*(y - u) */
    pair_dist(s, s->x, s->pv);
    double *pq = s->pq_f;
    memset(pq, 0, (size_t)s->npair * sizeof(double));
    const double *pv = s->pv, *y = s->y, *u = s->u, *wt = s->rec_w;
    const unsigned char *nrs = s->rec_nr;
    const Row *row = s->row;
    double *al = want_al ? s->al : NULL;
    const double irho = 1 / rho;
    double d2 = 0, p2 = 0;
    size_t r = 0;
    for (size_t t = 0; t < s->nrec; t++) {
        int nrw = nrs[t];
        double a[2], pt[2], ax[2];
        for (int c = 0; c < nrw; c++) {
            Row rw = row[r + c];
            ax[c] = pv[rw.far] - pv[rw.near];
            double axr = relax * ax[c] + (1 - relax) * y[r + c];
            pt[c] = axr + u[r + c]; /* a */
            a[c] = rho * (1 - pt[c]);
        }
        box_rec(a, nrw, wt[t]);
        for (int c = 0; c < nrw; c++, r++) {
            Row rw = row[r];
            double ai = a[c] * irho, ynew = pt[c] + ai, dy = ynew - y[r];
            d2 += dy * dy;
            p2 += (ax[c] - ynew) * (ax[c] - ynew);
            fy[r] = ynew;
            fu[r] = -ai;
            if (al)
                al[r] = a[c];
            double v = ynew + ai; /* y - u of F(w) */
            pq[rw.far] += v;
            pq[rw.near] -= v;
        }
    }
    *dy2 = d2;
    *ry2 = p2;
    s->tm_rec += now_seconds() - t1;
    if (s->par)
        worker_wait(s->wk);
    else
        z_begin(&zs);
    z_end(&zs);
    if (zs.rc != 0)
        return -1;
    *dZ2 = zs.dZ2;
    s->tm_proj += zs.seconds;
    return cg;
}

/* The ADMM penalty for a given λ and data.  Small λ means a large-trace K
 * against duals of fixed size, so a smaller ρ balances the two; measured on the
 * synthetic paper-size instance (λ = 0.2: 2,544 iterations instead of more than
 * 6,000 with ρ = 1; λ = 26: ρ = 1 was best) and checked on MERL.  More
 * response weight W makes the same λ relatively weaker (Σ w ξ grows with W,
 * λ Tr K does not), so beyond W_ref = 100,000 responses λ is taken at its
 * effective size λ·√(W_ref / W).  Measured (tests/bench/bench_scale.c, N = 100,
 * λ = 26): at 1M responses fixed ρ = 1 took 13,888 iterations, 0.3 took 1,968
 * and 0.1 3,184.  Below W_ref the best ρ is not a function of W alone (MERL,
 * 93k votes on 34k records, wants ρ ≈ 1; a synthetic 100k on 77k records wants
 * 0.1-0.3), so ρ stays as it was there: every earlier benchmark and CSDP check
 * runs unchanged.  This is only the start: solve_from balances ρ where the
 * rule is far off (RHO_BAND below). */
static double rho_for(const GnmdsSolver *s, double lambda)
{
    const double w_ref = 1e5;
    double eff = s->wsum > w_ref ? lambda * sqrt(w_ref / s->wsum) : lambda;
    double r = 0.1 * pow(eff, 0.7);
    return r < 0.02 ? 0.02 : (r > 1 ? 1 : r);
}

/* Penalty balancing.  rho_for was fitted at N ≤ 100; at N = 400-1,000 its ρ
 * was 3-6x the best fixed one (e.g. N = 500, 250k responses: ρ = 0.71 left a
 * gap of 1.6e-2 after 512 iterations, ρ = 0.1-0.2 certified in 400).  What
 * the best fixed ρ tracked on every instance measured is the ratio of the
 * dual to the primal iterate on the hinge block, ‖α‖/‖A K‖ (= ρ‖u‖/‖y‖ in
 * scaled form; the usual ρ ≈ ‖dual‖/‖primal‖ scaling), which settles within
 * a few dozen iterations and does not depend on ρ (N = 500: 0.13 at
 * ρ = 0.05, 0.15 and 0.71).  So at each check ρ moves to that ratio when it
 * is more than RHO_BAND times away; inside the band ρ is left alone, which
 * keeps the instances rho_for was tuned on (ratio within 1.1-2.3 of it)
 * exactly as they were.  Once ρ has left the rule it follows the ratio more
 * closely (RHO_TRACK): at N = 1,000 the first move lands at 0.135, taken while
 * the ratio still falls, and the ratio settles at 0.093 (fixed ρ = 0.1
 * certified in 720 iterations).  After a change the next RHO_WAIT checks keep ρ. */
#define RHO_BAND 3.0
#define RHO_TRACK 1.25
#define RHO_WAIT 3

/* The balanced penalty ‖α‖/‖y‖ at the state f (α = -ρu), or 0 when either is zero. */
static double rho_balanced(const GnmdsSolver *s)
{
    size_t rr = s->nrow ? s->nrow : 1;
    const double *fy = s->f, *fu = s->f + rr;
    double y2 = 0, u2 = 0;
    for (size_t r = 0; r < s->nrow; r++) {
        y2 += fy[r] * fy[r];
        u2 += fu[r] * fu[r];
    }
    return y2 > 0 && u2 > 0 ? s->rho * sqrt(u2 / y2) : 0;
}

/* s->pq_w = the pair weights of A*(y - u) at the state w (the x-step's right-hand side). */
static void pair_weights_yu(GnmdsSolver *s)
{
    memset(s->pq_w, 0, (size_t)s->npair * sizeof(double));
    for (size_t r = 0; r < s->nrow; r++) {
        double v = s->y[r] - s->u[r];
        s->pq_w[s->row[r].far] += v;
        s->pq_w[s->row[r].near] -= v;
    }
}

/* ρ <- rho_new with the unscaled duals α = -ρu and S = -ρβU kept. */
static void set_rho(GnmdsSolver *s, double rho_new)
{
    size_t nn = (size_t)s->n * s->n;
    cblas_dscal((int)s->nrow, s->rho / rho_new, s->u, 1);
    cblas_dscal((int)nn, s->rho / rho_new, s->U, 1);
    s->rho = rho_new;
}

static int solve_from(GnmdsSolver *s, const double *warm_K, double *K_out, GnmdsInfo *info,
                      char **errmsg)
{
    int n = s->n, rc = -1;
    size_t nn = (size_t)n * n, nr = s->nrow, nrb = nr ? nr : 1;
    double t0 = now_seconds(), c0 = thread_seconds();
    double lam = s->set.lambda;
    GnmdsInfo out;
    memset(&out, 0, sizeof out);
    /* OpenBLAS single-threaded in a solve: its kernels here are too small to
     * gain from more, and a two-thread solve runs its own halves */
    if (s->set.threads > 0)
        openblas_set_num_threads(1);
    s->par = s->set.threads >= 2 && s->nrow > 0;
    if (s->par && !s->wk && !(s->wk = worker_new())) {
        put_err(errmsg, "gnmds: out of memory or no thread for a two-thread solve");
        return -1;
    }
    s->tm_cg = s->tm_rec = s->tm_proj = 0;

    /* Starting point: x = Z = K0, y = A(K0); duals from the previous solve. */
    if (warm_K) {
        for (size_t q = 0; q < nn; q++)
            if (!isfinite(warm_K[q])) {
                put_err(errmsg, "gnmds: warm start has a non-finite entry");
                return -1;
            }
        memcpy(s->Z, warm_K, nn * sizeof(double));
        if (project_C(s, s->Z) != 0)
            goto numerr;
        memcpy(s->x, s->Z, nn * sizeof(double));
        apply_A(s, s->x, s->y);
        if (!s->have_solution) {
            memset(s->u, 0, nrb * sizeof(double));
            memset(s->U, 0, nn * sizeof(double));
        }
    } else if (!s->have_solution) {
        memset(s->x, 0, nn * sizeof(double));
        memset(s->Z, 0, nn * sizeof(double));
        memset(s->U, 0, nn * sizeof(double));
        memset(s->y, 0, nrb * sizeof(double));
        memset(s->u, 0, nrb * sizeof(double));
    }
    /* else: the previous iterate */
    if (warm_K || !s->have_solution)
        s->prev_lambda = NAN;
    int extrap = 0;
    if (!warm_K && s->have_solution && lam != s->last_lambda && 1) {
        /* λ path: predict the state at λ linearly from the last two solutions,
         * in unscaled duals (ρ changes with λ); the prediction is only a start */
        double l1 = s->last_lambda, l0 = s->prev_lambda;
        double ratio = isfinite(l0) && l0 != l1 ? (lam - l1) / (l1 - l0) : -1;
        double *c = s->f; /* scratch: the current state, unscaled */
        memcpy(c, s->w, s->dim * sizeof(double));
        cblas_dscal((int)nrb, s->rho, c + nrb, 1);
        cblas_dscal((int)nn, s->rho, c + 2 * nrb + nn, 1);
        if (ratio > 0 && ratio <= 2 && lam >= 0.85 * l1 && lam <= l1 / 0.85) {
            for (size_t q = 0; q < s->dim; q++)
                s->w[q] = c[q] + ratio * (c[q] - s->prev_w[q]);
            cblas_dscal((int)nrb, 1 / s->rho, s->u, 1);
            cblas_dscal((int)nn, 1 / s->rho, s->U, 1);
            extrap = 1;
        }
        memcpy(s->prev_w, c, s->dim * sizeof(double));
        s->prev_lambda = l1;
    }
    int balance = s->set.rho == 0;
    double rho_new = balance ? rho_for(s, lam) * s->rho_gain : s->set.rho;
    if (rho_new != s->rho)
        set_rho(s, rho_new);
    if (s->have_solution && lam != s->last_lambda && !extrap) {
        /* At a fixed point λJ - L(α) + ρβU = 0, so a new λ moves U by -(Δλ/ρβ)J:
         * without this shift a λ path gains little from warm starts. */
        double sh = (lam - s->last_lambda) / (s->rho * s->beta);
        for (int j = 0; j < n; j++)
            for (int i = 0; i < n; i++)
                s->U[(size_t)j * n + i] -= sh * ((i == j) - 1.0 / n);
    }
    s->last_lambda = lam;

    double pbest, dbest, p, d;
    s->cg_hx_ok = 0;
    /* pair weights of A*(y - u) for the first x-step (then kept by the steps) */
    pair_weights_yu(s);
    for (size_t r = 0; r < nr; r++)
        s->al[r] = -s->rho * s->u[r];
    project_box(s, s->al);
    if (score(s, s->Z, s->al, INFINITY, &p, &d) != 0)
        goto numerr;
    memcpy(s->Kbest, s->Z, nn * sizeof(double));
    pbest = p;
    dbest = lam > 0 ? fmax(d, 0) : d; /* with λ > 0, α = 0 bounds by 0 */
    int it = 0, cg_total = 0;
    GnmdsStatus status = GNMDS_MAX_ITERATIONS;
    if (nr == 0 || rel_gap(pbest, dbest) <= s->set.tol) {
        status = GNMDS_SOLVED;
        goto done;
    }
    double cg_tol = 1e-3 * fmax(1.0, sqrt((double)nn));
    /* CG solves to cg_fac times the ADMM residuals.  Loose (1.0) is ~3x cheaper
     * but can freeze ADMM at an inexact fixed point (seen on warm starts at the
     * optimum): when the gap stops falling, tighten it. */
    double cg_fac = 1.0, g_prev = INFINITY;
    int stalled = 0;
    /* The certificate (score) is the costly part of a check: at N = 100 with
     * 1M responses one costs about four ADMM steps.  While the gap falls and
     * is far from tol, it is taken less often: the next one at half the
     * iterations its log-linear trend needs to reach tol, between 1 and
     * SCORE_SPREAD checks ahead; a gap that does not fall is scored at every
     * check.  The other checks still set the CG accuracy from the residuals.
     * The stall test below compares scores, so a slow but steady fall no
     * longer counts as a stall: on that instance the CG tightening it caused
     * had doubled the CG steps (19,800 -> 10,380) for the same 1,888
     * iterations. */
    int next_score = s->set.check_every, it_last = 0;
    int rho_wait = 0; /* checks until ρ may change again */
    double rho_next = 0;
    double g_last = NAN;
    while (it < s->set.max_iterations) {
        double dy2, dZ2, ry2;
        it++;
        int check = it % s->set.check_every == 0 || it >= s->set.max_iterations;
        int scored = check && (it >= next_score || it >= s->set.max_iterations);
        int cg = admm_step(s, lam, cg_tol, scored, &dy2, &dZ2, &ry2);
        if (cg < 0)
            goto numerr;
        cg_total += cg;
        const double *fZ = s->f + 2 * (nr ? nr : 1);
        if (scored) {
            /* Certificate at (F's Z, α): Z is an exact projection, α is in the box. */
            double c0 = thread_seconds();
            if (score(s, fZ, s->al, pbest, &p, &d) != 0)
                goto numerr;
            out.check_seconds += thread_seconds() - c0;
            if (!isfinite(p) || !isfinite(d))
                goto numerr;
            if (p < pbest) {
                pbest = p;
                memcpy(s->Kbest, fZ, nn * sizeof(double));
            }
            if (lam > 0)
                dbest = fmax(dbest, d);
            else if (p <= pbest)
                dbest = fmax(dbest, d); /* λ = 0: the bound is tied to this K's trace */
            double g = rel_gap(pbest, dbest);
            if (g > 0.999 * g_prev) {
                if (++stalled >= 4 && cg_fac > 1e-3) {
                    cg_fac *= 0.1;
                    stalled = 0;
                }
            } else {
                stalled = 0;
            }
            g_prev = fmin(g, g_prev);
            if (s->set.verbose >= 2 &&
                (it / s->set.check_every) % (s->set.verbose >= 3 ? 1 : 16) == 0)
                fprintf(stderr, "gnmds: it %6d  P %.6e  D %.6e  gap %.2e  rho %.3g  cg %d\n",
                        it, pbest, dbest, g, s->rho, cg_total);
            if (g <= s->set.tol) {
                status = GNMDS_SOLVED;
                swap_state(s);
                break;
            }
            int ahead = 1;
            if (isfinite(g_last) && g > 0 && g < g_last) {
                double need = log(s->set.tol / g) / (log(g / g_last) / (it - it_last));
                double h = 0.5 * need / s->set.check_every;
                ahead = h >= SCORE_SPREAD ? SCORE_SPREAD : (h >= 1 ? (int)h : 1);
            }
            next_score = it + ahead * s->set.check_every;
            g_last = g;
            it_last = it;
        }
        if (check) {
            s->cg_hx_ok = 0; /* bound the drift of the updated (A*A + βI) x */
            if ((s->set.max_seconds > 0 && now_seconds() - t0 > s->set.max_seconds) ||
                (s->set.max_cpu_seconds > 0 && thread_seconds() - c0 > s->set.max_cpu_seconds)) {
                status = GNMDS_TIME_LIMIT;
                swap_state(s);
                break;
            }
            /* Residuals of the last step (Boyd et al. §3.3) set the CG accuracy. */
            double xz = 0;
            for (size_t q = 0; q < nn; q++)
                xz += (s->x[q] - fZ[q]) * (s->x[q] - fZ[q]);
            double rp2 = sqrt(ry2 + s->beta * xz);
            double rd = s->rho * (s->opnorm * sqrt(dy2) + s->beta * sqrt(dZ2));
            cg_tol = fmax(1e-10, cg_fac * fmin(rp2, rd / s->rho));
            if (balance && rho_wait-- <= 0) {
                double rb = rho_balanced(s);
                double band = s->rho_gain != 1.0 ? RHO_TRACK : RHO_BAND;
                if (rb > band * s->rho || rb * band < s->rho) {
                    rho_next = rb;
                    rho_wait = RHO_WAIT;
                }
            }
        }
        swap_state(s);
        if (rho_next > 0) {
            set_rho(s, rho_next);
            s->rho_gain = rho_next / rho_for(s, lam);
            pair_weights_yu(s); /* u changed */
            rho_next = 0;
        }
    }

done:
    /* Keep the iterate for the next solve; return the best primal. */
    if (status == GNMDS_SOLVED && lam == 0 && nr > 0)
        status = GNMDS_LOCAL; /* the λ = 0 bound is not global */
    s->have_solution = 1;
    out.status = status;
    out.objective = pbest;
    out.dual_bound = dbest;
    out.gap = rel_gap(pbest, dbest);
    out.trace = trace(s->Kbest, n);
    out.slack = pbest - lam * out.trace;
    out.training_error = training_error(s, s->Kbest);
    out.iterations = it;
    out.cg_iterations = cg_total;
    out.cg_seconds = s->tm_cg;
    out.records_seconds = s->tm_rec;
    out.project_seconds = s->tm_proj;
    if (eig_sym(s->eig, s->Kbest, s->evals, s->evecs) != 0)
        goto numerr;
    {
        double top = s->evals[n - 1];
        for (int q = 0; q < n; q++)
            if (top > 0 && s->evals[q] > 1e-6 * top)
                out.rank++;
    }
    if (K_out)
        memcpy(K_out, s->Kbest, nn * sizeof(double));
    out.seconds = now_seconds() - t0;
    if (s->set.verbose >= 1)
        fprintf(stderr, "gnmds: lambda %g  %s  P %.6e  gap %.2e  rank %d  train err %.4f  "
                "%d it  %d cg  %.3f s (checks %.3f s CPU)\n", lam, gnmds_status_name(status),
                out.objective, out.gap, out.rank, out.training_error, it, cg_total, out.seconds,
                out.check_seconds);
    rc = 0;
    goto cleanup;
numerr:
    out.status = GNMDS_NUMERICAL_ERROR;
    out.seconds = now_seconds() - t0;
    s->have_solution = 0;
    put_err(errmsg, "gnmds: numerical failure (eigensolver or non-finite iterate)");
cleanup:
    if (info)
        *info = out;
    return rc;
}

int gnmds_solve(GnmdsSolver *s, const double *warm_K, double *K_out, GnmdsInfo *info,
                char **errmsg)
{
    int warm = warm_K != NULL || s->have_solution;
    char *err = NULL;
    if (solve_from(s, warm_K, K_out, info, &err) == 0)
        return 0;
    if (warm) {
        /* A start carried over (a λ path's extrapolation, a refit's previous K)
         * can fail numerically on a small instance where a start from zero
         * does not: one cold start before giving up. */
        free(err);
        gnmds_reset(s);
        return solve_from(s, NULL, K_out, info, errmsg);
    }
    if (errmsg)
        *errmsg = err; /* put_err's convention: the caller's to free */
    else
        free(err);
    return -1;
}

double gnmds_objective(int n, const Triplet *t, size_t count, double lambda, const double *K)
{
    double h = 0;
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &t[q];
        double dij = dist(K, n, x->i, x->j), m = dist(K, n, x->i, x->k) - dij;
        if (x->kind == TRIPLET_ODD) {
            double m2 = dist(K, n, x->j, x->k) - dij;
            if (m2 < m)
                m = m2;
        }
        if (m < 1)
            h += x->w * (1 - m);
    }
    return lambda * trace(K, n) + h;
}
