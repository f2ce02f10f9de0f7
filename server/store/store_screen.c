/* store_screen.c: a finished session's screening under the fair rule
 * (server/study/screen.h states the statistics; server/README.md
 * "Screening" the rule and its error rates), and the newest fit's predicted
 * repeat consistency that chooses and judges its validation repeats.
 *
 * The reference a session's test answers are compared with is the other
 * sessions' answers to the same triplets so far, with the newest fit (if
 * any) as a prior worth SCREEN_PRIOR_ANSWERS answers (see agreement()).
 * Every call runs under the store mutex. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "anchor_rank.h"
#include "screen.h"
#include "store_internal.h"

/* The newest fit, cached by its row id: a session's end must not parse an
 * n*n Gram matrix each time. */
struct ScreenFit {
    LatestFit f;
};

void store_screen_fit_free(Store *s)
{
    if (s->screen_fit)
        free(s->screen_fit->f.K);
    free(s->screen_fit);
    s->screen_fit = NULL;
}

/* The newest fit (NULL if none can be read) in *f. 0 or -1 + *errmsg. */
static int newest_fit(Store *s, const LatestFit **f, char **errmsg)
{
    int n = s->cfg->n_stimuli;
    int64_t id;
    *f = NULL;
    int have = store_fit_latest_id_locked(s, n, &id, errmsg);
    if (have < 0)
        return -1;
    if (!have)
        return 0;
    if (!s->screen_fit || s->screen_fit->f.id != id) {
        store_screen_fit_free(s);
        struct ScreenFit *c = calloc(1, sizeof *c);
        if (!c) {
            set_err(errmsg, "out of memory");
            return -1;
        }
        if (store_fit_latest_locked(s, n, &c->f, errmsg) < 0) {
            free(c);
            return -1;
        }
        s->screen_fit = c; /* K NULL: unreadable, kept so it is not re-read */
        c->f.id = id;
    }
    *f = s->screen_fit->f.K ? &s->screen_fit->f : NULL;
    return 0;
}

int store_screen_expect(Store *s, const int t[3], double *c, char **errmsg)
{
    const LatestFit *f;
    *c = -1;
    if (newest_fit(s, &f, errmsg) < 0)
        return -1;
    if (f)
        *c = anchor_consistency(&f->model, f->K, s->cfg->n_stimuli, t);
    return 0;
}

static void fit_probs(const LatestFit *f, int n, const int t[3], double p[3])
{
#define D(i, j) (f->K[(size_t)(i) * n + (i)] + f->K[(size_t)(j) * n + (j)] - 2 * f->K[(size_t)(i) * n + (j)])
    resp_probs3(&f->model, D(t[0], t[1]), D(t[0], t[2]), D(t[1], t[2]), p);
#undef D
}

/* The other sessions' answers to batch triplet bt, counted by outcome
 * into c[3]. 0 or -1 + *errmsg. */
static int crowd_counts(Store *s, int64_t session, int64_t bt, const int t[3], double c[3],
                        char **errmsg)
{
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_CROWD);
    sqlite3_bind_int64(q, 1, bt);
    sqlite3_bind_int64(q, 2, session);
    int st;
    c[0] = c[1] = c[2] = 0;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        int shown[3] = {sqlite3_column_int(q, 0), sqlite3_column_int(q, 1), sqlite3_column_int(q, 2)};
        int o = screen_outcome(t, shown, sqlite3_column_int(q, 3), sqlite3_column_int(q, 4));
        if (o >= 0)
            c[o]++;
    }
    sqlite3_reset(q);
    return st == SQLITE_DONE ? 0 : store_db_err(s, "screening: the crowd's answers", errmsg);
}

/* The agreement statistic of the session's answered test trials; *basis
 * "fit", "crowd" or "none". 0 or -1 + *errmsg. */
static int agreement(Store *s, int64_t session, ScreenAgree *a, const char **basis, char **errmsg)
{
    const LatestFit *f;
    memset(a, 0, sizeof *a);
    if (newest_fit(s, &f, errmsg) < 0)
        return -1;
    int n = s->cfg->n_stimuli;
    /* Read the session's trials first: the crowd query reuses the connection. */
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_TESTS);
    sqlite3_bind_int64(q, 1, session);
    size_t m = 0, cap = 0;
    struct Row {
        int64_t bt;
        int t[3], o;
    } *rows = NULL;
    int st;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        if (m == cap) {
            cap = cap ? 2 * cap : 128;
            struct Row *nr = realloc(rows, cap * sizeof *rows);
            if (!nr) {
                sqlite3_reset(q);
                free(rows);
                set_err(errmsg, "out of memory");
                return -1;
            }
            rows = nr;
        }
        struct Row *r = &rows[m];
        r->bt = sqlite3_column_int64(q, 0);
        int shown[3], ok = 1;
        for (int k = 0; k < 3; k++) {
            r->t[k] = sqlite3_column_int(q, 1 + k);
            shown[k] = sqlite3_column_int(q, 4 + k);
            ok = ok && r->t[k] >= 0 && r->t[k] < n;
        }
        r->o = screen_outcome(r->t, shown, sqlite3_column_int(q, 7), sqlite3_column_int(q, 8));
        if (ok && r->o >= 0)
            m++;
    }
    sqlite3_reset(q);
    if (st != SQLITE_DONE) {
        free(rows);
        return store_db_err(s, "screening: the session's answers", errmsg);
    }
    /* The reference: the other sessions' answers, with SCREEN_PRIOR_ANSWERS
     * pseudo-answers drawn from the newest fit (half of it uniform) or,
     * without one, uniform.  The crowd outweighs a fit as soon as it has a
     * few answers, so a poor early fit cannot reject honest workers for
     * disagreeing with it (and their answers count in the crowd whatever
     * their outcome, so no rejection can starve it). */
    long crowd = 0;
    for (size_t i = 0; i < m; i++) {
        double c[3], p[3] = {1.0 / 3, 1.0 / 3, 1.0 / 3};
        if (crowd_counts(s, session, rows[i].bt, rows[i].t, c, errmsg) < 0) {
            free(rows);
            return -1;
        }
        if (f) {
            fit_probs(f, n, rows[i].t, p);
            for (int k = 0; k < 3; k++)
                p[k] = 0.5 * p[k] + 0.5 / 3;
        }
        double tot = c[0] + c[1] + c[2];
        crowd += (long)tot;
        for (int k = 0; k < 3; k++)
            p[k] = (c[k] + SCREEN_PRIOR_ANSWERS * p[k]) / (tot + SCREEN_PRIOR_ANSWERS);
        screen_agree_add(a, p, rows[i].o);
    }
    *basis = crowd && f ? "crowd and fit" : crowd ? "crowd" : f ? "fit" : "none";
    free(rows);
    if (!screen_agree_tested(a))
        *basis = "none";
    return 0;
}

int store_screen_decide(Store *s, int64_t session, Outcome *outcome, double *consistency,
                        char **json_text, char **errmsg)
{
    const ProtocolConfig *p = &s->cfg->protocol;
    *json_text = NULL;
    /* The repeats: how many were consistent, against the honest minimum. */
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_REPEATS);
    sqlite3_bind_int64(q, 1, session);
    int nv = 0, cap = 0, k = 0, st;
    double *h = NULL;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        if (nv == cap) {
            cap = cap ? 2 * cap : 32;
            double *nh = realloc(h, (size_t)cap * sizeof *h);
            if (!nh) {
                sqlite3_reset(q);
                free(h);
                set_err(errmsg, "out of memory");
                return -1;
            }
            h = nh;
        }
        k += sqlite3_column_int(q, 0) == 1;
        h[nv++] = screen_honest_consistency(
            sqlite3_column_type(q, 1) == SQLITE_NULL ? -1 : sqlite3_column_double(q, 1));
    }
    sqlite3_reset(q);
    if (st != SQLITE_DONE) {
        free(h);
        return store_db_err(s, "screening: the repeats", errmsg);
    }
    int k_min = screen_repeats_min(h, nv);
    double h_mean = 0;
    for (int i = 0; i < nv; i++)
        h_mean += h[i] / nv;
    free(h);
    *consistency = nv > 0 ? (double)k / nv : 1.0;

    ScreenAgree a;
    const char *basis = "none";
    if (agreement(s, session, &a, &basis, errmsg) < 0)
        return -1;
    double z = screen_agree_z(&a);
    int tested = screen_agree_tested(&a);
    int repeats_ok = k >= k_min, agree_ok = !tested || z >= SCREEN_Z_AGREE;
    int flag = !agree_ok && !strcmp(p->screening_action, "flag");
    const char *by = !repeats_ok ? "repeats" : tested ? "agreement" : "repeats";
    *outcome = repeats_ok && (agree_ok || flag) ? OUTCOME_ACCEPTED : OUTCOME_REJECTED_VALIDATION;
    json_t *j = json_pack("{s:s, s:s, s:f, s:f, s:i, s:i, s:i, s:f, s:f, s:f, s:i, s:s, s:b}",
                          "rule", "fair", "decided_by", by, "statistic",
                          !strcmp(by, "repeats") ? (double)k : z, "threshold",
                          !strcmp(by, "repeats") ? (double)k_min : SCREEN_Z_AGREE, "repeats",
                          nv, "repeats_consistent", k, "repeats_min", k_min,
                          "repeats_honest_consistency", h_mean, "agreement_z", z,
                          "agreement_min", SCREEN_Z_AGREE, "agreement_trials", a.n,
                          "agreement_basis", basis, "flagged", flag);
    *json_text = j ? json_dumps(j, JSON_COMPACT) : NULL;
    json_decref(j);
    if (!*json_text) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    return 0;
}
