/* cmd_match_simulate.c: `triad match-simulate`, simulated participants of a
 * matching study that drive a running triad server over HTTP as a
 * browser does: start a session, wait out the introduction, play the
 * training trial, every task trial (one POST per operation, as the editor
 * sends them), and rate each result in the review.
 *
 * The matcher (one per condition, both configurable):
 *   it perceives the distance of a point x to the target t as
 *   ‖(x − t) / w‖ + noise·N(0, 1), w the box width per axis (GET /api/v1/space);
 *   grid + sliders (condition 1): each step it looks at the grid (every row,
 *   the columns at −2..2 steps of the current point) and clicks the cell it
 *   perceives closest, halving the step when none looks better; with
 *   probability --slider-share it moves a slider instead;
 *   sliders only (condition 3): it sets one axis at a time to its estimate of
 *   the target's coordinate, t_a + noise3·w_a·N(0, 1), round-robin;
 *   a move it perceives as worse is undone (and, with probability 0.2, redone
 *   and undone again), so all four operation types occur.
 * It stops after --max-ops operations or when no move looks better and the
 * step is below 1/64 of the box. Each operation waits --think1-ms or
 * --think3-ms (times 0.5-1.5) first, so the server's times to completion
 * depend on the condition. Rating: 5 for a final error below 0.05 box
 * widths, one less per doubling, at least 1.
 * Randomness comes from --seed, the worker number, the task and the
 * condition, so a worker's moves do not depend on the order the server gave.
 *
 * --log FILE writes every acknowledged operation as one JSON object a line
 * {worker_id, trial_id, seq, type, point, axis, col, step, client_ms}; the
 * summary (sessions, completed, ops, errors, mean final errors by condition)
 * goes to stdout as JSON.
 */
#include <jansson.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "commands.h"
#include "http_client.h"
#include "xrng.h"

#define MAXD 64

typedef struct {
    const char *url;
    int workers, concurrency, max_ops;
    uint64_t seed;
    double noise[4], think_ms[4], slider_share;
    char prefix[64];
    FILE *log;
    /* the space */
    int dims;
    double lo[MAXD], hi[MAXD];
    /* shared progress, under lock */
    pthread_mutex_t lock;
    int next_worker;
    long sessions, completed, ops, errors;
    double err_sum[4];
    long err_n[4];
} Sim;

static void sleep_ms(double ms)
{
    if (ms <= 0)
        return;
    struct timespec ts = {(time_t)(ms / 1000), (long)(fmod(ms, 1000.0) * 1e6)};
    while (nanosleep(&ts, &ts) != 0)
        ;
}

static double wall_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

/* POST/GET returning parsed JSON; *status gets the HTTP status. NULL on a
 * transport error or a body that is not JSON. */
static json_t *call(HttpClient *hc, const char *method, const char *path, json_t *body,
                    int *status, char **err)
{
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    HttpResponse resp = {0};
    json_t *j = NULL;
    *status = 0;
    if (http_request(hc, method, path, text ? "application/json" : NULL, text,
                     text ? strlen(text) : 0, NULL, &resp, err) == 0) {
        *status = resp.status;
        j = json_loadb(resp.body ? resp.body : "", resp.len, 0, NULL);
        if (!j && !*err)
            *err = strdup("the reply is not JSON");
    }
    free(text);
    http_response_clear(&resp);
    return j;
}

static double perceived(const Sim *sim, const double *x, const double *t, double noise, Xrng *r)
{
    double s = 0;
    for (int i = 0; i < sim->dims; i++) {
        double w = sim->hi[i] - sim->lo[i];
        double d = (x[i] - t[i]) / (w > 0 ? w : 1);
        s += d * d;
    }
    return sqrt(s) + noise * xrng_normal(r);
}

static double true_err(const Sim *sim, const double *x, const double *t)
{
    Xrng dummy;
    xrng_seed(&dummy, 0);
    return perceived(sim, x, t, 0, &dummy);
}

typedef struct {
    Sim *sim;
    HttpClient *hc;
    const char *worker_id, *token, *trial;
    int seq;
} Trial;

/* Sends one operation and waits for its acknowledgement. 0 or -1. */
static int send_op(Trial *T, const char *type, const double *x, int axis, int col, double step)
{
    Sim *sim = T->sim;
    json_t *pt = json_array();
    for (int i = 0; i < sim->dims; i++)
        json_array_append_new(pt, json_real(x[i]));
    double cms = wall_ms();
    json_t *op = json_pack("{s:i, s:s, s:o, s:f}", "seq", T->seq, "type", type, "point", pt,
                           "client_ms", cms);
    if (axis >= 0)
        json_object_set_new(op, "axis", json_integer(axis));
    if (col >= 0)
        json_object_set_new(op, "col", json_integer(col));
    if (step > 0)
        json_object_set_new(op, "step", json_real(step));
    json_t *body = json_pack("{s:s, s:[O]}", "trial_id", T->trial, "ops", op);
    char path[160], *err = NULL;
    snprintf(path, sizeof path, "/api/v1/match/sessions/%s/ops", T->token);
    int status;
    json_t *rep = call(T->hc, "POST", path, body, &status, &err);
    int ok = status == 200 && json_integer_value(json_object_get(rep, "next_seq")) == T->seq + 1;
    if (ok && sim->log) {
        json_t *line = json_pack("{s:s, s:s, s:O}", "worker_id", T->worker_id, "trial_id", T->trial,
                                 "op", op);
        char *txt = line ? json_dumps(line, JSON_COMPACT) : NULL;
        pthread_mutex_lock(&sim->lock);
        if (txt)
            fprintf(sim->log, "%s\n", txt);
        pthread_mutex_unlock(&sim->lock);
        free(txt);
        json_decref(line);
    }
    if (!ok)
        fprintf(stderr, "triad match-simulate: %s: op %d: HTTP %d %s\n", T->worker_id, T->seq,
                status, err ? err : "");
    free(err);
    json_decref(rep);
    json_decref(body);
    json_decref(op);
    if (!ok)
        return -1;
    T->seq++;
    pthread_mutex_lock(&sim->lock);
    sim->ops++;
    pthread_mutex_unlock(&sim->lock);
    return 0;
}

static void clamp(const Sim *sim, double *x)
{
    for (int i = 0; i < sim->dims; i++)
        x[i] = x[i] < sim->lo[i] ? sim->lo[i] : x[i] > sim->hi[i] ? sim->hi[i] : x[i];
}

/* Plays one trial from x toward t; x ends at the final point. 0 or -1. */
static int play_trial(Trial *T, int condition, double *x, const double *t, Xrng *r)
{
    Sim *sim = T->sim;
    int d = sim->dims, n = 0, axis_rr = 0;
    double noise = sim->noise[condition], frac = 0.125;
    double prev[MAXD];
    while (n < sim->max_ops) {
        sleep_ms(sim->think_ms[condition] * (0.5 + xrng_uniform(r)));
        memcpy(prev, x, (size_t)d * sizeof *x);
        double before = perceived(sim, x, t, noise, r);
        int use_slider = condition == 3 || xrng_uniform(r) < sim->slider_share;
        if (use_slider) {
            int a = axis_rr++ % d;
            double w = sim->hi[a] - sim->lo[a];
            x[a] = t[a] + noise * w * xrng_normal(r);
            clamp(sim, x);
            if (send_op(T, "slider", x, a, -1, -1) < 0)
                return -1;
        } else {
            int best_a = -1, best_c = -1;
            double best = before;
            for (int a = 0; a < d; a++)
                for (int c = 0; c < 5; c++) {
                    if (c == 2)
                        continue;
                    double y[MAXD];
                    memcpy(y, x, (size_t)d * sizeof *x);
                    y[a] += (c - 2) * frac * (sim->hi[a] - sim->lo[a]);
                    if (y[a] < sim->lo[a] || y[a] > sim->hi[a])
                        continue; /* the editor does not offer points off the box */
                    double p = perceived(sim, y, t, noise, r);
                    if (p < best) {
                        best = p;
                        best_a = a;
                        best_c = c;
                    }
                }
            if (best_a < 0) {
                frac /= 2;
                if (frac < 1.0 / 64)
                    break;
                continue;
            }
            x[best_a] += (best_c - 2) * frac * (sim->hi[best_a] - sim->lo[best_a]);
            if (send_op(T, "grid", x, best_a, best_c, frac) < 0)
                return -1;
        }
        n++;
        if (perceived(sim, x, t, noise, r) > before + noise && n < sim->max_ops) {
            /* looks worse: undo (and sometimes hesitate: redo, undo again) */
            double after[MAXD];
            memcpy(after, x, (size_t)d * sizeof *x);
            memcpy(x, prev, (size_t)d * sizeof *x);
            if (send_op(T, "undo", x, -1, -1, -1) < 0)
                return -1;
            n++;
            if (xrng_uniform(r) < 0.2 && n + 2 <= sim->max_ops) {
                if (send_op(T, "redo", after, -1, -1, -1) < 0 || send_op(T, "undo", x, -1, -1, -1) < 0)
                    return -1;
                n += 2;
            }
        }
        if (condition == 3 && n >= 2 * d && before < 0.02)
            break;
    }
    return 0;
}

static int get_point(json_t *a, double *x, int d)
{
    if (!json_is_array(a) || (int)json_array_size(a) != d)
        return -1;
    for (int i = 0; i < d; i++)
        x[i] = json_number_value(json_array_get(a, (size_t)i));
    return 0;
}

static uint64_t mix(uint64_t a, uint64_t b)
{
    uint64_t x = a ^ (b + 0x9e3779b97f4a7c15ULL + (a << 6) + (a >> 2));
    return xrng_splitmix(&x);
}

static uint64_t hash_str(const char *s)
{
    uint64_t h = 1469598103934665603ULL;
    for (; *s; s++)
        h = (h ^ (unsigned char)*s) * 1099511628211ULL;
    return h;
}

/* One participant, start to completion code. 0 or -1. */
static int play(Sim *sim, HttpClient *hc, int w)
{
    char worker[96], assignment[96], path[160], token[64] = "", *err = NULL;
    snprintf(worker, sizeof worker, "%s%d", sim->prefix, w);
    snprintf(assignment, sizeof assignment, "A-%s%d", sim->prefix, w);
    int status, rc = -1;
    json_t *body = json_pack("{s:s, s:s, s:s}", "worker_id", worker, "assignment_id", assignment,
                             "hit_id", "SIMHIT");
    json_t *st = call(hc, "POST", "/api/v1/match/sessions", body, &status, &err);
    json_decref(body);
    if ((status != 201 && status != 200) || !json_is_string(json_object_get(st, "session"))) {
        fprintf(stderr, "triad match-simulate: %s: start: HTTP %d %s\n", worker, status, err ? err : "");
        goto cleanup;
    }
    snprintf(token, sizeof token, "%s", json_string_value(json_object_get(st, "session")));
    pthread_mutex_lock(&sim->lock);
    sim->sessions++;
    pthread_mutex_unlock(&sim->lock);
    for (int guard = 0; guard < 1000; guard++) {
        json_decref(st);
        snprintf(path, sizeof path, "/api/v1/match/sessions/%s", token);
        st = call(hc, "GET", path, NULL, &status, &err);
        if (status != 200) {
            fprintf(stderr, "triad match-simulate: %s: state: HTTP %d\n", worker, status);
            goto cleanup;
        }
        const char *phase = json_string_value(json_object_get(st, "phase"));
        if (!phase)
            goto cleanup;
        if (!strcmp(phase, "intro")) {
            sleep_ms((double)json_integer_value(json_object_get(st, "intro_remaining_ms")) + 5);
            snprintf(path, sizeof path, "/api/v1/match/sessions/%s/intro", token);
            json_t *e = json_object(), *rep = call(hc, "POST", path, e, &status, &err);
            json_decref(e);
            json_decref(rep);
            if (status != 200 && status != 425)
                goto cleanup;
        } else if (!strcmp(phase, "training") || !strcmp(phase, "tasks")) {
            json_t *tr = json_object_get(st, "trial");
            int cond = (int)json_integer_value(json_object_get(tr, "condition"));
            double x[MAXD], t[MAXD];
            if ((cond != 1 && cond != 3) ||
                get_point(json_object_get(tr, "current"), x, sim->dims) < 0 ||
                get_point(json_object_get(tr, "target"), t, sim->dims) < 0) {
                fprintf(stderr, "triad match-simulate: %s: a trial of another space\n", worker);
                goto cleanup;
            }
            Trial T = {sim, hc, worker, token,
                       json_string_value(json_object_get(tr, "id")),
                       (int)json_integer_value(json_object_get(tr, "next_seq"))};
            Xrng r;
            const char *task = json_string_value(json_object_get(tr, "task"));
            xrng_seed(&r, mix(mix(sim->seed, (uint64_t)w), mix(hash_str(task ? task : ""), (uint64_t)cond)));
            if (play_trial(&T, cond, x, t, &r) < 0)
                goto cleanup;
            json_t *pt = json_array();
            for (int i = 0; i < sim->dims; i++)
                json_array_append_new(pt, json_real(x[i]));
            json_t *fb = json_pack("{s:s, s:o, s:f}", "trial_id", T.trial, "point", pt, "client_ms",
                                   wall_ms());
            snprintf(path, sizeof path, "/api/v1/match/sessions/%s/finish", token);
            json_t *rep = call(hc, "POST", path, fb, &status, &err);
            json_decref(fb);
            json_decref(rep);
            if (status != 200) {
                fprintf(stderr, "triad match-simulate: %s: finish: HTTP %d\n", worker, status);
                goto cleanup;
            }
            if (!strcmp(json_string_value(json_object_get(tr, "kind")), "task")) {
                pthread_mutex_lock(&sim->lock);
                sim->err_sum[cond] += true_err(sim, x, t);
                sim->err_n[cond]++;
                pthread_mutex_unlock(&sim->lock);
            }
        } else if (!strcmp(phase, "review")) {
            size_t i;
            json_t *it;
            json_array_foreach(json_object_get(st, "review"), i, it) {
                if (json_is_integer(json_object_get(it, "rating")))
                    continue;
                double x[MAXD], t[MAXD];
                if (get_point(json_object_get(it, "final"), x, sim->dims) < 0 ||
                    get_point(json_object_get(it, "target"), t, sim->dims) < 0)
                    goto cleanup;
                double e = true_err(sim, x, t);
                int rating = e < 0.05 ? 5 : 5 - (int)ceil(log2(e / 0.05));
                rating = rating < 1 ? 1 : rating > 5 ? 5 : rating;
                json_t *rb = json_pack("{s:O, s:i}", "trial_id", json_object_get(it, "id"),
                                       "rating", rating);
                snprintf(path, sizeof path, "/api/v1/match/sessions/%s/rating", token);
                json_t *rep = call(hc, "POST", path, rb, &status, &err);
                json_decref(rb);
                json_decref(rep);
                if (status != 200)
                    goto cleanup;
            }
        } else if (!strcmp(phase, "done")) {
            if (json_is_string(json_object_get(st, "completion_code"))) {
                pthread_mutex_lock(&sim->lock);
                sim->completed++;
                pthread_mutex_unlock(&sim->lock);
                rc = 0;
            }
            goto cleanup;
        }
    }
cleanup:
    if (err)
        fprintf(stderr, "triad match-simulate: %s: %s\n", worker, err);
    free(err);
    json_decref(st);
    return rc;
}

static void *worker_thread(void *arg)
{
    Sim *sim = arg;
    char *err = NULL;
    HttpClient *hc = http_client_new(sim->url, 30000, &err);
    if (!hc) {
        fprintf(stderr, "triad match-simulate: %s\n", err);
        free(err);
        return NULL;
    }
    for (;;) {
        pthread_mutex_lock(&sim->lock);
        int w = sim->next_worker++;
        pthread_mutex_unlock(&sim->lock);
        if (w >= sim->workers)
            break;
        if (play(sim, hc, w) < 0) {
            pthread_mutex_lock(&sim->lock);
            sim->errors++;
            pthread_mutex_unlock(&sim->lock);
        }
    }
    http_client_free(hc);
    return NULL;
}

/* The space's dimensions and box from GET /api/v1/space. 0 or -1. */
static int load_space(Sim *sim)
{
    char *err = NULL;
    HttpClient *hc = http_client_new(sim->url, 30000, &err);
    int status = 0, rc = -1;
    json_t *j = hc ? call(hc, "GET", "/api/v1/space", NULL, &status, &err) : NULL;
    json_t *axes = json_object_get(j, "axes");
    int d = (int)json_array_size(axes);
    if (status == 200 && d >= 1 && d <= MAXD) {
        sim->dims = d;
        for (int i = 0; i < d; i++) {
            json_t *a = json_array_get(axes, (size_t)i);
            sim->lo[i] = json_number_value(json_object_get(a, "min"));
            sim->hi[i] = json_number_value(json_object_get(a, "max"));
        }
        rc = 0;
    } else {
        fprintf(stderr, "triad match-simulate: GET /api/v1/space: HTTP %d %s\n", status,
                err ? err : "(no space?)");
    }
    free(err);
    json_decref(j);
    http_client_free(hc);
    return rc;
}

static int usage(void)
{
    fprintf(stderr,
            "usage: triad match-simulate URL --workers N [--concurrency k] [--seed s]\n"
            "           [--noise1 s] [--noise3 s] [--think1-ms ms] [--think3-ms ms]\n"
            "           [--slider-share p] [--max-ops n] [--prefix P] [--log FILE]\n"
            "  Simulated participants of a matching study (1 = grid + sliders, 3 = sliders only).\n");
    return 2;
}

int cmd_match_simulate(int argc, char **argv)
{
    Sim sim;
    memset(&sim, 0, sizeof sim);
    sim.workers = -1;
    sim.concurrency = 4;
    sim.seed = 1;
    sim.max_ops = 40;
    sim.noise[1] = sim.noise[3] = 0.02;
    sim.think_ms[1] = sim.think_ms[3] = 20;
    sim.slider_share = 0.3;
    const char *log = NULL, *prefix = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        double *dst = !strcmp(a, "--noise1") ? &sim.noise[1] : !strcmp(a, "--noise3") ? &sim.noise[3]
                    : !strcmp(a, "--think1-ms") ? &sim.think_ms[1]
                    : !strcmp(a, "--think3-ms") ? &sim.think_ms[3]
                    : !strcmp(a, "--slider-share") ? &sim.slider_share : NULL;
        if (dst && v) {
            char *end;
            *dst = strtod(v, &end);
            if (*end || !(*dst >= 0)) {
                fprintf(stderr, "triad match-simulate: %s: not a number >= 0: %s\n", a, v);
                return 2;
            }
            i++;
        } else if (!strcmp(a, "--workers") && v) {
            sim.workers = atoi(v), i++;
        } else if (!strcmp(a, "--concurrency") && v) {
            sim.concurrency = atoi(v), i++;
        } else if (!strcmp(a, "--max-ops") && v) {
            sim.max_ops = atoi(v), i++;
        } else if (!strcmp(a, "--seed") && v) {
            sim.seed = strtoull(v, NULL, 10), i++;
        } else if (!strcmp(a, "--prefix") && v) {
            prefix = v, i++;
        } else if (!strcmp(a, "--log") && v) {
            log = v, i++;
        } else if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage();
            return 0;
        } else if (a[0] != '-' && !sim.url) {
            sim.url = a;
        } else {
            return usage();
        }
    }
    if (!sim.url || sim.workers < 0 || sim.concurrency < 1 || sim.max_ops < 1 ||
        sim.slider_share > 1)
        return usage();
    snprintf(sim.prefix, sizeof sim.prefix, "%s", prefix ? prefix : "msim-");
    if (log && !(sim.log = fopen(log, "w"))) {
        fprintf(stderr, "triad match-simulate: cannot write %s\n", log);
        return 1;
    }
    pthread_mutex_init(&sim.lock, NULL);
    int status = 1;
    if (load_space(&sim) < 0)
        goto cleanup;
    int nt = sim.concurrency < sim.workers ? sim.concurrency : sim.workers, started = 0;
    pthread_t th[64];
    if (nt > 64)
        nt = 64;
    for (int t = 0; t < nt; t++)
        if (pthread_create(&th[t], NULL, worker_thread, &sim) == 0)
            started++;
    for (int t = 0; t < started; t++)
        pthread_join(th[t], NULL);
    json_t *out = json_pack("{s:i, s:i, s:i, s:i, s:i, s:{s:o, s:o}}", "workers", sim.workers,
                            "sessions", (int)sim.sessions, "completed", (int)sim.completed, "ops",
                            (int)sim.ops, "errors", (int)sim.errors, "mean_final_error",
                            "1", sim.err_n[1] ? json_real(sim.err_sum[1] / sim.err_n[1]) : json_null(),
                            "3", sim.err_n[3] ? json_real(sim.err_sum[3] / sim.err_n[3]) : json_null());
    char *txt = out ? json_dumps(out, JSON_INDENT(2)) : NULL;
    if (txt)
        printf("%s\n", txt);
    free(txt);
    json_decref(out);
    status = sim.errors || sim.completed < sim.workers ? 1 : 0;
cleanup:
    if (sim.log)
        fclose(sim.log);
    pthread_mutex_destroy(&sim.lock);
    return status;
}
