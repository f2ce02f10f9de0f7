/* bench_store.c: what one participant answer costs in the store: the paper's
 * protocol (10 training, 100 test, 10 validation trials) for 10 sessions on a
 * 39-stimulus experiment with batches of 400, WAL + synchronous=FULL on the
 * build folder's disk. Prints figures; never pass/fail on timing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "config.h"
#include "scheduler.h"
#include "store.h"
#include "util.h"

#include "bench_study.h"

static double mono_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

int main(void)
{
    char dir[] = "build/bench_store_XXXXXX";
    Config *cfg = NULL;
    Store *s = NULL;
    if (bench_study_open("bench_store", dir, "{\"delay_ms\": 0}", "{\"selector\": \"random\", \"seed\": 1}",
                         &cfg, &s) < 0)
        return 1;
    char *err = NULL;
    int sessions = 10, answers = 0;
    double t_start = 0, t_trial = 0, t_answer = 0, worst = 0;
    int64_t now = 1800000000000LL;
    for (int k = 0; k < sessions; k++) {
        char worker[16];
        snprintf(worker, sizeof worker, "W%d", k);
        SessionStart in = {.worker_id = worker};
        json_t *r = NULL;
        double t0 = mono_ms();
        store_session_start(s, &in, now, &r, &err);
        t_start += mono_ms() - t0;
        char token[64];
        snprintf(token, sizeof token, "%s", json_string_value(json_object_get(r, "session")));
        json_decref(r);
        for (;;) {
            t0 = mono_ms();
            store_session_trial(s, token, now, &r, &(int){0}, &err);
            t_trial += mono_ms() - t0;
            json_t *t = json_object_get(r, "trial");
            if (!t) {
                json_decref(r);
                break;
            }
            char id[32];
            snprintf(id, sizeof id, "%s", json_string_value(json_object_get(t, "id")));
            json_t *imgs = json_object_get(t, "images");
            const char *a = json_string_value(json_array_get(imgs, 0));
            const char *b = json_string_value(json_array_get(imgs, 1));
            const char *c = json_string_value(json_array_get(imgs, 2));
            int pa = 0, pb = 1; /* training: the equal pair; else positions 0, 1 */
            if (!strcmp(a, c))
                pb = 2;
            else if (!strcmp(b, c))
                pa = 1, pb = 2;
            json_decref(r);
            int done = 0;
            now += 10;
            t0 = mono_ms();
            store_session_answer(s, token, id, pa, pb, 10, now, &r, &done, &err);
            double dt = mono_ms() - t0;
            t_answer += dt;
            if (dt > worst)
                worst = dt;
            answers++;
            json_decref(r);
        }
    }
    printf("store: %d sessions x 120 trials, N=39, batch 400, WAL synchronous=FULL\n", sessions);
    printf("  session start (plans 120 trials): %.2f ms mean\n", t_start / sessions);
    printf("  GET trial (serve + assign):       %.2f ms mean\n", t_trial / (answers + sessions));
    printf("  answer (committed, fsync'ed):     %.2f ms mean, %.2f ms worst, %d answers\n",
           t_answer / answers, worst, answers);
    return bench_study_close(dir, cfg, s);
}
