/* gnmds.c: PDHG solver for the GNMDS program (Eq. 7-8), certified by its dual.
 *
 * Notation: a "record" is one merged response with weight w; it owns one
 * (CLASSIC) or two (ODD) constraint "rows".  Row r reads ⟨A_r, K⟩ =
 * D_far(r) - D_near(r).  The adjoint Σ α_r A_r is a graph Laplacian of the
 * pair weights, so it is centred by construction.
 *
 * Iteration (Chambolle-Pock, primal weight ω, step η with η²‖A‖² < 1):
 *   K⁺ = Π_C(K - (η/ω)·(λJ - A*α))              C = {K ⪰ 0, K·1 = 0}
 *   α⁺ = Π_box(α + ηω·(1 - A(2K⁺ - K)))         per record: α ≥ 0, Σ_c α_c ≤ w
 * Every check_every iterations both the current and the averaged iterate are
 * scored by their certified gap; restarts and ω updates follow PDLP
 * (Applegate et al. 2021).  The best primal and the best dual bound seen are
 * kept, so the reported gap is always an honest certificate.
 */
#define _GNU_SOURCE 1
#include "gnmds.h"

#include <cblas.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lapack.h"

typedef struct {
    int a, b; /* far pair */
    int c, d; /* near pair */
} Row;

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
    double wsum;
    GnmdsSettings set;
    double opnorm; /* ‖A‖ on centred symmetric matrices (power iteration) */
    EigWork *eig;
    int have_solution;
    /* iterates and scratch, n*n or nrow each */
    double *K, *Kn, *Kavg, *Kref, *Kbest, *L, *tmp, *evals, *evecs;
    double *al, *aln, *alavg, *alref, *marg, *means;
};

static char *fmt_err(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static char *fmt_err(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char *s = NULL;
    if (vasprintf(&s, fmt, ap) < 0)
        s = NULL;
    va_end(ap);
    return s;
}

static void set_err(char **errmsg, char *msg)
{
    if (errmsg)
        *errmsg = msg;
    else
        free(msg);
}

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

GnmdsSettings gnmds_default_settings(void)
{
    GnmdsSettings s;
    s.lambda = 1.0;
    s.tol = 1e-4;
    s.max_iterations = 100000;
    s.max_seconds = 0;
    s.check_every = 16;
    s.verbose = 0;
    s.threads = 1;
    return s;
}

const char *gnmds_status_name(GnmdsStatus status)
{
    switch (status) {
    case GNMDS_SOLVED: return "solved";
    case GNMDS_MAX_ITERATIONS: return "max_iterations";
    case GNMDS_TIME_LIMIT: return "time_limit";
    case GNMDS_NUMERICAL_ERROR: return "numerical_error";
    }
    return "unknown";
}

static int check_settings(const GnmdsSettings *s, char **errmsg)
{
    if (!(s->lambda >= 0) || !isfinite(s->lambda)) {
        set_err(errmsg, fmt_err("gnmds: lambda must be finite and >= 0 (got %g)", s->lambda));
        return -1;
    }
    if (!(s->tol > 0) || s->tol >= 1) {
        set_err(errmsg, fmt_err("gnmds: tol must be in (0, 1) (got %g)", s->tol));
        return -1;
    }
    if (s->max_iterations < 1 || s->check_every < 1 || s->max_seconds < 0 || s->threads < 0) {
        set_err(errmsg, fmt_err("gnmds: max_iterations and check_every must be >= 1, "
                                "max_seconds and threads >= 0"));
        return -1;
    }
    return 0;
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

/* marg[r] = ⟨A_r, K⟩ for every row. */
static void apply_A(const GnmdsSolver *s, const double *K, double *marg)
{
    int n = s->n;
    for (size_t r = 0; r < s->nrow; r++) {
        const Row *q = &s->row[r];
        marg[r] = dist(K, n, q->a, q->b) - dist(K, n, q->c, q->d);
    }
}

static inline void add_pair(double *L, int n, int a, int b, double v)
{
    L[(size_t)a * n + a] += v;
    L[(size_t)b * n + b] += v;
    L[(size_t)a * n + b] -= v;
    L[(size_t)b * n + a] -= v;
}

/* L = Σ_r α_r A_r (a Laplacian: symmetric, L·1 = 0). */
static void apply_At(const GnmdsSolver *s, const double *al, double *L)
{
    int n = s->n;
    memset(L, 0, (size_t)n * n * sizeof(double));
    for (size_t r = 0; r < s->nrow; r++) {
        double v = al[r];
        if (v == 0)
            continue;
        const Row *q = &s->row[r];
        add_pair(L, n, q->a, q->b, v);
        add_pair(L, n, q->c, q->d, -v);
    }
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

/* Per-record projection onto {α ≥ 0, Σ α ≤ w}. */
static void project_box(const GnmdsSolver *s, double *al)
{
    for (size_t t = 0; t < s->nrec; t++) {
        const Rec *r = &s->rec[t];
        double *a = al + r->row, w = r->w;
        if (r->nrows == 1) {
            a[0] = a[0] < 0 ? 0 : (a[0] > w ? w : a[0]);
            continue;
        }
        double b1 = a[0] > 0 ? a[0] : 0, b2 = a[1] > 0 ? a[1] : 0;
        if (b1 + b2 <= w) {
            a[0] = b1;
            a[1] = b2;
            continue;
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
}

/* Scores (K, α): primal value P(K), and a lower bound from α.  For λ > 0 the
 * bound Σα·min(1, λ/μ) is a certificate; for λ = 0 it is Σα - Tr K·μ⁺, the
 * Lagrangian bound over {Tr K' ≤ Tr K} (a KKT residual, see gnmds.h). */
static int score(GnmdsSolver *s, const double *K, const double *al, double *p, double *d)
{
    int n = s->n;
    apply_A(s, K, s->marg);
    *p = s->set.lambda * trace(K, n) + hinge(s, s->marg);
    double sa = 0;
    for (size_t r = 0; r < s->nrow; r++)
        sa += al[r];
    apply_At(s, al, s->L);
    if (eig_sym(s->eig, s->L, s->evals, s->evecs) != 0)
        return -1;
    double mu = s->evals[n - 1];
    double lam = s->set.lambda;
    if (lam > 0)
        *d = mu <= lam ? sa : sa * lam / mu;
    else
        *d = mu <= 0 ? sa : sa - trace(K, n) * mu;
    return 0;
}

static double rel_gap(double p, double d)
{
    double g = (p - d) / fmax(1.0, fabs(p));
    return g > 0 ? g : 0;
}

/* ‖A‖ by power iteration on A*A over centred symmetric matrices. */
static double estimate_opnorm(GnmdsSolver *s)
{
    int n = s->n;
    size_t nn = (size_t)n * n;
    double *X = s->tmp;
    unsigned state = 12345u;
    for (size_t q = 0; q < nn; q++) {
        state = state * 1103515245u + 12345u;
        X[q] = (double)((state >> 8) & 0xffff) / 65536.0 - 0.5;
    }
    centre(X, n, s->means);
    double nrm = 0;
    for (int it = 0; it < 60; it++) {
        double x2 = cblas_dnrm2((int)nn, X, 1);
        if (x2 == 0)
            return 0;
        cblas_dscal((int)nn, 1.0 / x2, X, 1);
        apply_A(s, X, s->marg);
        apply_At(s, s->marg, X);
        nrm = cblas_dnrm2((int)nn, X, 1);
    }
    return sqrt(nrm);
}

void gnmds_finish(GnmdsSolver *s)
{
    if (!s)
        return;
    free(s->rec);
    free(s->row);
    eig_work_free(s->eig);
    free(s->K);
    free(s->Kn);
    free(s->Kavg);
    free(s->Kref);
    free(s->Kbest);
    free(s->L);
    free(s->tmp);
    free(s->evals);
    free(s->evecs);
    free(s->al);
    free(s->aln);
    free(s->alavg);
    free(s->alref);
    free(s->marg);
    free(s->means);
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
        set_err(errmsg, fmt_err("gnmds: need at least 2 stimuli (got n = %d)", n));
        return NULL;
    }
    if (count > 0 && !t) {
        set_err(errmsg, fmt_err("gnmds: %zu responses but no array", count));
        return NULL;
    }
    for (size_t q = 0; q < count; q++) {
        const Triplet *x = &t[q];
        if (x->i < 0 || x->j < 0 || x->k < 0 || x->i >= n || x->j >= n || x->k >= n) {
            set_err(errmsg, fmt_err("gnmds: response %zu has index out of range [0, %d): "
                                    "(%d, %d, %d)", q, n, x->i, x->j, x->k));
            return NULL;
        }
        if (x->i == x->j || x->i == x->k || x->j == x->k) {
            set_err(errmsg, fmt_err("gnmds: response %zu repeats a stimulus: (%d, %d, %d)", q,
                                    x->i, x->j, x->k));
            return NULL;
        }
        if (x->kind != TRIPLET_ODD && x->kind != TRIPLET_CLASSIC) {
            set_err(errmsg, fmt_err("gnmds: response %zu has unknown kind %d", q, (int)x->kind));
            return NULL;
        }
        if (!(x->w >= 0) || !isfinite(x->w)) {
            set_err(errmsg, fmt_err("gnmds: response %zu has bad weight %g", q, x->w));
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
            s->row[nr++] = (Row){r->j, r->k, r->i, r->j};
            s->row[nr++] = (Row){r->i, r->k, r->i, r->j};
            r->nrows = 2;
        } else {
            s->row[nr++] = (Row){r->i, r->k, r->i, r->j}; /* D_ik - D_ij ≥ 1 - ξ */
            r->nrows = 1;
        }
    }
    s->nrow = nr;
    size_t nn = (size_t)n * n, rr = nr ? nr : 1;
    s->eig = eig_work_new(n);
    s->K = calloc(nn, sizeof(double));
    s->Kn = calloc(nn, sizeof(double));
    s->Kavg = calloc(nn, sizeof(double));
    s->Kref = calloc(nn, sizeof(double));
    s->Kbest = calloc(nn, sizeof(double));
    s->L = calloc(nn, sizeof(double));
    s->tmp = calloc(nn, sizeof(double));
    s->evecs = calloc(nn, sizeof(double));
    s->evals = calloc((size_t)n, sizeof(double));
    s->al = calloc(rr, sizeof(double));
    s->aln = calloc(rr, sizeof(double));
    s->alavg = calloc(rr, sizeof(double));
    s->alref = calloc(rr, sizeof(double));
    s->marg = calloc(rr, sizeof(double));
    s->means = calloc((size_t)n, sizeof(double));
    if (!s->eig || !s->K || !s->Kn || !s->Kavg || !s->Kref || !s->Kbest || !s->L || !s->tmp ||
        !s->evecs || !s->evals || !s->al || !s->aln || !s->alavg || !s->alref || !s->marg || !s->means)
        goto nomem;
    s->opnorm = nr ? estimate_opnorm(s) * 1.02 : 0;
    return s;
nomem:
    gnmds_finish(s);
    set_err(errmsg, fmt_err("gnmds: out of memory (n = %d, %zu responses)", n, count));
    return NULL;
}

int gnmds_update_settings(GnmdsSolver *s, const GnmdsSettings *settings, char **errmsg)
{
    if (check_settings(settings, errmsg) != 0)
        return -1;
    s->set = *settings;
    return 0;
}

void gnmds_reset(GnmdsSolver *s)
{
    s->have_solution = 0;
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

static double sqdiff(const double *x, const double *y, size_t len)
{
    double a = 0;
    for (size_t q = 0; q < len; q++)
        a += (x[q] - y[q]) * (x[q] - y[q]);
    return a;
}

int gnmds_solve(GnmdsSolver *s, const double *warm_K, double *K_out, GnmdsInfo *info,
                char **errmsg)
{
    int n = s->n, rc = -1;
    size_t nn = (size_t)n * n, nr = s->nrow;
    double t0 = now_seconds();
    double lam = s->set.lambda;
    GnmdsInfo out;
    memset(&out, 0, sizeof out);
    if (s->set.threads > 0)
        openblas_set_num_threads(s->set.threads);

    /* Starting point. */
    if (warm_K) {
        for (size_t q = 0; q < nn; q++)
            if (!isfinite(warm_K[q])) {
                set_err(errmsg, fmt_err("gnmds: warm start has a non-finite entry"));
                return -1;
            }
        memcpy(s->K, warm_K, nn * sizeof(double));
        if (project_C(s, s->K) != 0)
            goto numerr;
        if (!s->have_solution)
            memset(s->al, 0, (nr ? nr : 1) * sizeof(double));
    } else if (!s->have_solution) {
        memset(s->K, 0, nn * sizeof(double));
        memset(s->al, 0, (nr ? nr : 1) * sizeof(double));
    }
    /* else: s->K and s->al hold the previous solution */

    double pbest, dbest, p, d;
    if (score(s, s->K, s->al, &p, &d) != 0)
        goto numerr;
    memcpy(s->Kbest, s->K, nn * sizeof(double));
    pbest = p;
    dbest = d;
    /* K = 0 is feasible with P = Σw, and with λ > 0 the bound is never below 0 */
    if (lam > 0 && dbest < 0)
        dbest = 0;
    int it = 0, restarts = 0;
    GnmdsStatus status = GNMDS_MAX_ITERATIONS;
    if (nr == 0 || rel_gap(pbest, dbest) <= s->set.tol) {
        status = GNMDS_SOLVED;
        goto done;
    }

    /* Step sizes: τ = η/ω, σ = ηω, η‖A‖ < 1; ω from the data scales (PDLP). */
    double eta = 0.998 / s->opnorm;
    double omega = lam > 0 ? lam * sqrt((double)n - 1) / sqrt((double)nr) : 1.0;
    if (omega < 1e-3)
        omega = 1e-3;
    if (omega > 1e3)
        omega = 1e3;
    memcpy(s->Kref, s->K, nn * sizeof(double));
    memcpy(s->alref, s->al, nr * sizeof(double));
    memset(s->Kavg, 0, nn * sizeof(double));
    memset(s->alavg, 0, nr * sizeof(double));
    int navg = 0, since_restart = 0;
    double err_ref = rel_gap(p, d), err_prev_cand = INFINITY;

    while (it < s->set.max_iterations) {
        double tau = eta / omega, sigma = eta * omega;
        /* primal step: K⁺ = Π_C(K - τ(λJ - A*α)) */
        apply_At(s, s->al, s->L);
        for (size_t q = 0; q < nn; q++)
            s->Kn[q] = s->K[q] + tau * s->L[q];
        for (int i = 0; i < n; i++)
            s->Kn[(size_t)i * n + i] -= tau * lam; /* the J part is restored by centring */
        if (project_C(s, s->Kn) != 0)
            goto numerr;
        /* dual step at the extrapolated point 2K⁺ - K */
        for (size_t q = 0; q < nn; q++)
            s->tmp[q] = 2 * s->Kn[q] - s->K[q];
        apply_A(s, s->tmp, s->marg);
        for (size_t r = 0; r < nr; r++)
            s->al[r] += sigma * (1 - s->marg[r]);
        project_box(s, s->al);
        memcpy(s->K, s->Kn, nn * sizeof(double));
        for (size_t q = 0; q < nn; q++)
            s->Kavg[q] += s->K[q];
        for (size_t r = 0; r < nr; r++)
            s->alavg[r] += s->al[r];
        navg++;
        it++;
        since_restart++;
        if (it % s->set.check_every != 0 && it != s->set.max_iterations)
            continue;

        /* Check: score the current and the averaged iterate. */
        double pc, dc, pa, da;
        if (score(s, s->K, s->al, &pc, &dc) != 0)
            goto numerr;
        if (!isfinite(pc) || !isfinite(dc))
            goto numerr;
        for (size_t q = 0; q < nn; q++)
            s->tmp[q] = s->Kavg[q] / navg;
        for (size_t r = 0; r < nr; r++)
            s->aln[r] = s->alavg[r] / navg;
        if (score(s, s->tmp, s->aln, &pa, &da) != 0)
            goto numerr;
        if (pc < pbest) {
            pbest = pc;
            memcpy(s->Kbest, s->K, nn * sizeof(double));
        }
        if (pa < pbest) {
            pbest = pa;
            memcpy(s->Kbest, s->tmp, nn * sizeof(double));
        }
        if (lam > 0) {
            dbest = fmax(dbest, fmax(dc, da));
        } else {
            /* λ = 0: the bound depends on Tr K, so only pair it with its own K */
            double gc = rel_gap(pc, dc), ga = rel_gap(pa, da);
            if (gc <= ga && pc <= pbest * (1 + 1e-12)) dbest = fmax(dbest, dc);
            if (ga < gc && pa <= pbest * (1 + 1e-12)) dbest = fmax(dbest, da);
        }
        double g = rel_gap(pbest, dbest);
        if (s->set.verbose >= 2 && (it / s->set.check_every) % 16 == 0)
            fprintf(stderr, "gnmds: it %6d  P %.6e  D %.6e  gap %.2e  omega %.3g  restarts %d\n",
                    it, pbest, dbest, g, omega, restarts);
        if (g <= s->set.tol) {
            status = GNMDS_SOLVED;
            break;
        }
        if (s->set.max_seconds > 0 && now_seconds() - t0 > s->set.max_seconds) {
            status = GNMDS_TIME_LIMIT;
            break;
        }
        /* Restart (PDLP): to the better of current and average, on enough decay. */
        double ec = rel_gap(pc, dc), ea = rel_gap(pa, da);
        int use_avg = ea < ec;
        double ecand = use_avg ? ea : ec;
        int do_restart = ecand <= 0.2 * err_ref ||
                         (ecand <= 0.8 * err_ref && ecand > err_prev_cand) ||
                         since_restart >= 0.36 * it;
        err_prev_cand = ecand;
        if (!do_restart)
            continue;
        if (use_avg) {
            memcpy(s->K, s->tmp, nn * sizeof(double));
            memcpy(s->al, s->aln, nr * sizeof(double));
        }
        double dx = sqrt(sqdiff(s->K, s->Kref, nn)), dy = sqrt(sqdiff(s->al, s->alref, nr));
        if (dx > 1e-10 && dy > 1e-10) {
            omega = exp(0.5 * log(dy / dx) + 0.5 * log(omega));
            if (omega < 1e-4) omega = 1e-4;
            if (omega > 1e4) omega = 1e4;
        }
        memcpy(s->Kref, s->K, nn * sizeof(double));
        memcpy(s->alref, s->al, nr * sizeof(double));
        memset(s->Kavg, 0, nn * sizeof(double));
        memset(s->alavg, 0, nr * sizeof(double));
        navg = 0;
        since_restart = 0;
        err_ref = ecand;
        err_prev_cand = INFINITY;
        restarts++;
    }

done:
    /* Keep the iterate for the next solve; return the best primal. */
    s->have_solution = 1;
    out.status = status;
    out.objective = pbest;
    out.dual_bound = dbest;
    out.gap = rel_gap(pbest, dbest);
    out.trace = trace(s->Kbest, n);
    out.slack = pbest - lam * out.trace;
    out.training_error = training_error(s, s->Kbest);
    out.iterations = it;
    out.restarts = restarts;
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
                "%d it  %d restarts  %.3f s\n", lam, gnmds_status_name(status), out.objective,
                out.gap, out.rank, out.training_error, it, restarts, out.seconds);
    rc = 0;
    goto cleanup;
numerr:
    out.status = GNMDS_NUMERICAL_ERROR;
    out.seconds = now_seconds() - t0;
    s->have_solution = 0;
    set_err(errmsg, fmt_err("gnmds: numerical failure (eigensolver or non-finite iterate)"));
cleanup:
    if (info)
        *info = out;
    return rc;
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
