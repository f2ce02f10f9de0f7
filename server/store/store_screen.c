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

int store_screen_expect(Store *s, const int t[3], double *c, char **errmsg)
{
    const LatestFit *f;
    *c = -1;
    if (store_fit_cached_locked(s, &f, errmsg) < 0)
        return -1;
    if (f)
        *c = anchor_consistency(&f->model, f->K, s->cfg->n_stimuli, t);
    return 0;
}

/* One answered test trial of the session, and the other sessions' answers
 * to its batch triplet, counted by outcome. */
typedef struct {
    int64_t bt;
    int t[3], o;
    double crowd[3];
} ScreenRow;

static int by_bt(const void *x, const void *y)
{
    const ScreenRow *a = *(const ScreenRow *const *)x, *b = *(const ScreenRow *const *)y;
    return (a->bt > b->bt) - (a->bt < b->bt);
}

/* Counts into rows[m].crowd the other sessions' answers to the rows'
 * triplets, in one query over all of them. 0 or -1 + *errmsg. */
static int crowd_counts(Store *s, int64_t session, ScreenRow *rows, size_t m, char **errmsg)
{
    ScreenRow **by = malloc((m ? m : 1) * sizeof *by);
    if (!by) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    for (size_t i = 0; i < m; i++)
        by[i] = &rows[i];
    qsort(by, m, sizeof *by, by_bt);
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_CROWD);
    sqlite3_bind_int64(q, 1, session);
    int st;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        ScreenRow key = {.bt = sqlite3_column_int64(q, 0)}, *kp = &key;
        ScreenRow **hit = bsearch(&kp, by, m, sizeof *by, by_bt);
        if (!hit)
            continue; /* a trial of the session the screen does not judge */
        while (hit > by && hit[-1]->bt == key.bt)
            hit--;
        int shown[3] = {sqlite3_column_int(q, 1), sqlite3_column_int(q, 2), sqlite3_column_int(q, 3)};
        for (; hit < by + m && (*hit)->bt == key.bt; hit++) {
            int o = screen_outcome((*hit)->t, shown, sqlite3_column_int(q, 4), sqlite3_column_int(q, 5));
            if (o >= 0)
                (*hit)->crowd[o]++;
        }
    }
    sqlite3_reset(q);
    free(by);
    return st == SQLITE_DONE ? 0 : store_db_err(s, "screening: the crowd's answers", errmsg);
}

/* The agreement statistic of the session's answered test trials; *basis
 * "fit", "crowd" or "none". 0 or -1 + *errmsg. */
static int agreement(Store *s, int64_t session, ScreenAgree *a, const char **basis, char **errmsg)
{
    const LatestFit *f;
    memset(a, 0, sizeof *a);
    if (store_fit_cached_locked(s, &f, errmsg) < 0)
        return -1;
    int n = s->cfg->n_stimuli;
    /* The session's trials first, then one query for the crowd's answers. */
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_TESTS);
    sqlite3_bind_int64(q, 1, session);
    size_t m = 0, cap = 0;
    ScreenRow *rows = NULL;
    int st;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        if (m == cap) {
            cap = cap ? 2 * cap : 128;
            ScreenRow *nr = realloc(rows, cap * sizeof *rows);
            if (!nr) {
                sqlite3_reset(q);
                free(rows);
                set_err(errmsg, "out of memory");
                return -1;
            }
            rows = nr;
        }
        ScreenRow *r = &rows[m];
        memset(r, 0, sizeof *r);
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
    if (crowd_counts(s, session, rows, m, errmsg) < 0) {
        free(rows);
        return -1;
    }
    long crowd = 0;
    for (size_t i = 0; i < m; i++) {
        const double *c = rows[i].crowd;
        double fit[3], p[3];
        if (f)
            anchor_probs(&f->model, f->K, n, rows[i].t, fit);
        crowd += (long)(c[0] + c[1] + c[2]);
        screen_reference(c, f ? fit : NULL, p);
        screen_agree_add(a, p, rows[i].o);
    }
    *basis = crowd && f ? "crowd and fit" : crowd ? "crowd" : f ? "fit" : "none";
    free(rows);
    if (!screen_agree_tested(a))
        *basis = "none";
    return 0;
}

/* The session's answered test and validation trials, counted by the pair
 * of positions picked: *n and the most picked pair's count *top. */
static int positions(Store *s, int64_t session, int *n, int *top, char **errmsg)
{
    int count[3] = {0, 0, 0}, st;
    sqlite3_stmt *q = store_stmt(s, ST_SCREEN_POSITIONS);
    sqlite3_bind_int64(q, 1, session);
    *n = 0;
    while ((st = sqlite3_step(q)) == SQLITE_ROW) {
        int k = screen_position_pair(sqlite3_column_int(q, 0), sqlite3_column_int(q, 1));
        if (k >= 0) {
            count[k]++;
            (*n)++;
        }
    }
    sqlite3_reset(q);
    if (st != SQLITE_DONE)
        return store_db_err(s, "screening: the positions", errmsg);
    *top = count[0] > count[1] ? count[0] : count[1];
    *top = *top > count[2] ? *top : count[2];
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
    int n_pos = 0, top = 0;
    if (positions(s, session, &n_pos, &top, errmsg) < 0)
        return -1;
    int top_max = screen_position_max(n_pos);
    double z = screen_agree_z(&a), z_min = screen_agree_min(&a);
    int tested = screen_agree_tested(&a);
    int repeats_ok = k >= k_min, agree_ok = !tested || z >= z_min, pos_ok = top < top_max;
    int flag = !agree_ok && !strcmp(p->screening_action, "flag");
    /* What decided: the first test failed, else the last one made. */
    const char *by = "repeats";
    double stat = k, thr = k_min;
    if (!pos_ok) {
        by = "positions";
        stat = top;
        thr = top_max;
    } else if (repeats_ok && tested) {
        by = "agreement";
        stat = z;
        thr = z_min;
    }
    *outcome = pos_ok && repeats_ok && (agree_ok || flag) ? OUTCOME_ACCEPTED : OUTCOME_REJECTED_VALIDATION;
    json_t *j = json_pack("{s:s, s:s, s:f, s:f, s:i, s:i, s:i, s:f, s:f, s:f, s:i, s:s, s:i, s:i, s:i, s:b}",
                          "rule", "fair", "decided_by", by, "statistic", stat, "threshold", thr,
                          "repeats", nv, "repeats_consistent", k, "repeats_min", k_min,
                          "repeats_honest_consistency", h_mean, "agreement_z", z,
                          "agreement_min", tested ? z_min : SCREEN_Z_AGREE, "agreement_trials", a.n,
                          "agreement_basis", basis, "positions", n_pos, "positions_top", top,
                          "positions_max", top_max, "flagged", flag);
    *json_text = j ? json_dumps(j, JSON_COMPACT) : NULL;
    json_decref(j);
    if (!*json_text) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    return 0;
}
