/* bench_serve_kind.c: whether serving a trial (its first GET) costs the same
 * whatever its kind, so that a validation repeat cannot be told apart by its
 * serving time: the paper's protocol without training (100 test, 10
 * validation trials) for 40 sessions on a 39-stimulus random study with batches of 400,
 * then the same with a stored fit (the validation repeats then rank the
 * session's trials by it).  Per kind the median, p90 and mean thread CPU time
 * of store_session_trial (CPU, not wall: the commit's fsync is the same for
 * both and would drown the difference), and their ratio.  Prints figures;
 * never pass/fail on timing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include <sqlite3.h>
#include <unistd.h>

#include "config.h"
#include "scheduler.h"
#include "store.h"
#include "util.h"

#include "bench_study.h"

static double cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

enum { SESSIONS = 40, TRIALS = 110 };
static double cost[SESSIONS][TRIALS];

static int by_double(const void *x, const void *y)
{
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

static void report(const char *what, double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, by_double);
    double mean = 0;
    for (int i = 0; i < n; i++)
        mean += v[i] / n;
    printf("  %-10s n %4d  median %.3f ms  p90 %.3f ms  mean %.3f ms\n", what, n, v[n / 2],
           v[(int)(0.9 * n)], mean);
}

int main(void)
{
    char dir[] = "build/bench_serve_kind_XXXXXX";
    Config *cfg = NULL;
    Store *s = NULL;
    if (bench_study_open("bench_serve_kind", dir, "{\"delay_ms\": 0, \"training_trials\": 0}",
                         "{\"selector\": \"random\", \"responses_per_triplet\": 20, \"seed\": 1}", &cfg,
                         &s) < 0)
        return 1;
    char *err = NULL;
    int64_t now = 1800000000000LL;
    for (int k = 0; k < SESSIONS; k++) {
        if (k == SESSIONS / 2) { /* the second half with a fit: a 2-D line of the stimuli */
            sqlite3 *db;
            sqlite3_open(cfg->database, &db);
            char *K = NULL;
            size_t len = 0;
            FILE *m = open_memstream(&K, &len);
            fputc('[', m);
            for (int i = 0; i < 39; i++) {
                fprintf(m, "%s[", i ? "," : "");
                for (int j = 0; j < 39; j++)
                    fprintf(m, "%s%g", j ? "," : "", (double)i * j / 39.0 + (i == j));
                fputc(']', m);
            }
            fputc(']', m);
            fclose(m);
            sqlite3_stmt *q;
            sqlite3_prepare_v2(db, "INSERT INTO embeddings (kind, batch, created_at, responses, n, dims,"
                               " lambda, objective, noise_model, noise, X, eigenvalues, metrics, K)"
                               " VALUES ('batch', 2, 0, 100, 39, 1, 1, 0, 'softmax', 0.5, '[]', '[]', '{}', ?1)",
                               -1, &q, NULL);
            sqlite3_bind_text(q, 1, K, -1, SQLITE_TRANSIENT);
            if (sqlite3_step(q) != SQLITE_DONE)
                fprintf(stderr, "bench_serve_kind: storing the fit: %s\n", sqlite3_errmsg(db));
            sqlite3_finalize(q);
            sqlite3_close(db);
            free(K);
        }
        char worker[16];
        snprintf(worker, sizeof worker, "W%d", k);
        SessionStart in = {.worker_id = worker};
        json_t *r = NULL;
        store_session_start(s, &in, now, &r, &err);
        char token[64];
        snprintf(token, sizeof token, "%s", json_string_value(json_object_get(r, "session")));
        json_decref(r);
        for (int idx = 0;; idx++) {
            double t0 = cpu_ms();
            store_session_trial(s, token, now, &r, &(int){0}, &err);
            if (idx < TRIALS)
                cost[k][idx] = cpu_ms() - t0;
            json_t *t = json_object_get(r, "trial");
            if (!t) {
                json_decref(r);
                break;
            }
            char id[32];
            snprintf(id, sizeof id, "%s", json_string_value(json_object_get(t, "id")));
            int pa = 0, pb = 1; /* positions 0, 1: every session is the same clicker */
            json_decref(r);
            int done = 0;
            now += 10;
            store_session_answer(s, token, id, pa, pb, 10, now, &r, &done, &err);
            json_decref(r);
        }
    }
    /* Which trials were which: the store's own record. */
    static double v[2][2][SESSIONS * TRIALS];
    int nv[2][2] = {{0, 0}, {0, 0}};
    sqlite3 *db;
    sqlite3_open(cfg->database, &db);
    sqlite3_stmt *q;
    sqlite3_prepare_v2(db, "SELECT session, idx, kind FROM trials WHERE kind <> 'training'", -1, &q,
                       NULL);
    while (sqlite3_step(q) == SQLITE_ROW) {
        int k = sqlite3_column_int(q, 0) - 1, idx = sqlite3_column_int(q, 1);
        int val = !strcmp((const char *)sqlite3_column_text(q, 2), "validation");
        int fit = k >= SESSIONS / 2;
        if (k >= 0 && k < SESSIONS && idx < TRIALS)
            v[fit][val][nv[fit][val]++] = cost[k][idx];
    }
    sqlite3_finalize(q);
    sqlite3_close(db);
    printf("serving cost by trial kind: %d sessions x 110 trials, N=39, batch 400 (thread CPU)\n",
           SESSIONS);
    for (int fit = 0; fit < 2; fit++) {
        printf(" %s:\n", fit ? "with a fit" : "no fit");
        report("test", v[fit][0], nv[fit][0]);
        double tm = v[fit][0][nv[fit][0] / 2];
        report("validation", v[fit][1], nv[fit][1]);
        printf("  validation/test medians %.3f\n", v[fit][1][nv[fit][1] / 2] / tm);
    }
    return bench_study_close(dir, cfg, s);
}
