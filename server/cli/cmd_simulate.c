/* cmd_simulate.c: `triad simulate`, a simulated crowd that plays complete
 * HITs against a running triad server over its HTTP API:
 * POST /api/v1/sessions, then GET .../trial and POST .../answer until the
 * session is done, waiting enable_after_ms before each answer as a real
 * participant must (the server refuses earlier answers).
 *
 * Worker types:
 *   diligent      answers from a ground-truth embedding: perceived distance
 *                 |x_p - x_q| + noise·N(0,1) for each of the three pairs, the
 *                 smallest wins (a Thurstonian observer; noise is --noise, in
 *                 the units of the truth file);
 *   random        picks one of the three pairs uniformly;
 *   biased        picks image positions (0,1) with probability 0.8, else
 *                 answers like a diligent worker;
 *   inconsistent  diligent the first time it sees a set of stimuli, but when
 *                 the same set comes back in the session (the validation
 *                 repeats) it picks a different pair than before;
 *   memoriser     a script that picks one of the three pairs uniformly the
 *                 first time it sees a set of stimuli and the same pair
 *                 whenever the set comes back: always consistent, so only
 *                 training can catch it;
 *   imagebot      a memoriser that also passes training: of two copies of
 *                 one image it picks those (what a bot comparing perceptual
 *                 hashes of the pictures does; tests/integration/
 *                 image_bot.test.mjs plays one on the real PNGs).
 * A mix is written type:weight,... (e.g. diligent:0.8,random:0.2); each
 * worker draws its type from it with the seed.
 *
 * Stimulus ids: image URLs are opaque, so what a trial shows comes
 * from the experimenter's side, GET /api/v1/admin/sessions/{s}/trials/{t},
 * with the admin token from $TRIAD_ADMIN_TOKEN (--admin-token-env NAME);
 * never from the participant API. Only random workers need no token.  Ground truth is a
 * CSV with a header row; the column named id (or stimulus, name; else the
 * first column) holds the id and every other numeric column except one
 * named index (the server's embedding.csv) a coordinate.
 * A stimulus missing from the file, or every stimulus without --truth, gets a
 * fixed pseudo-random 4-D position derived from its id and the seed: without
 * --truth the crowd agrees on a random embedding, not on the stimuli's looks.
 * Worker ids are sim<seed>-<run>-<n>, new on every run; --prefix fixes them.
 * A worker id the server already knows resumes its session ("resumed";
 * "already_done" when it was over: no outcome of this run).
 */
#include <jansson.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "commands.h"
#include "http_client.h"
#include "xrng.h"

enum { W_DILIGENT, W_RANDOM, W_BIASED, W_INCONSISTENT, W_MEMORISER, W_IMAGEBOT, W_TYPES };
static const char *const type_names[W_TYPES] = {"diligent", "random", "biased", "inconsistent",
                                                "memoriser", "imagebot"};

#define MAX_DIM 32
#define TRUTH_DIM_DEFAULT 4

typedef struct {
    char *id;
    double x[MAX_DIM];
} Point;

typedef struct {
    /* options */
    const char *url;
    int workers, concurrency;
    double mix[W_TYPES];
    double noise;
    uint64_t seed;
    char prefix[64];
    int quiet;
    const char *admin_token; /* for the trial truth; NULL if only random workers */
    /* ground truth: known points, plus generated ones (under lock) */
    Point *pts;
    int npts, cap, dim;
    pthread_mutex_t lock;
    /* shared progress */
    int next_worker;
    int stop;             /* set when the server says the experiment is over */
    long answers, too_early, errors, refused, started;
    long resumed, already_done; /* starts the server answered with an existing session */
    long outcomes[4];     /* accepted, rejected_training, rejected_validation, other */
    long by_type[W_TYPES];
    long accepted_by_type[W_TYPES];
    long outcomes_by_type[W_TYPES][4];
    FILE *sessions_log; /* --sessions: worker id, type, outcome per finished session */
    double t0;
} Sim;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void sleep_ms(double ms)
{
    if (ms <= 0)
        return;
    struct timespec ts = {(time_t)(ms / 1000), (long)(fmod(ms, 1000.0) * 1e6)};
    while (nanosleep(&ts, &ts) != 0)
        ;
}

static uint64_t hash_str(const char *s, uint64_t seed)
{
    uint64_t h = 1469598103934665603ULL ^ seed;
    for (; *s; s++)
        h = (h ^ (unsigned char)*s) * 1099511628211ULL;
    return h;
}

/* The position of stimulus id (the returned pointer stays valid: points are
 * never freed or moved while workers run, see the capacity reserve). */
static const double *point_of(Sim *sim, const char *id)
{
    pthread_mutex_lock(&sim->lock);
    for (int i = 0; i < sim->npts; i++)
        if (!strcmp(sim->pts[i].id, id)) {
            pthread_mutex_unlock(&sim->lock);
            return sim->pts[i].x;
        }
    const double *res = NULL;
    if (sim->npts < sim->cap) {
        Point *p = &sim->pts[sim->npts];
        p->id = strdup(id);
        if (p->id) {
            Xrng r;
            xrng_seed(&r, hash_str(id, sim->seed));
            for (int k = 0; k < sim->dim; k++)
                p->x[k] = xrng_normal(&r);
            sim->npts++;
            res = p->x;
        }
    }
    pthread_mutex_unlock(&sim->lock);
    return res;
}

/* ---- ground truth CSV ---- */

static int split_csv(char *line, char **f, int max)
{
    int n = 0;
    char *p = line;
    while (n < max) {
        while (*p == ' ')
            p++;
        f[n++] = p;
        char *c = strchr(p, ',');
        if (!c)
            break;
        *c = '\0';
        p = c + 1;
    }
    for (int i = 0; i < n; i++) {
        size_t l = strlen(f[i]);
        while (l > 0 && (f[i][l - 1] == '\n' || f[i][l - 1] == '\r' || f[i][l - 1] == ' '))
            f[i][--l] = '\0';
        if (l >= 2 && f[i][0] == '"' && f[i][l - 1] == '"') {
            f[i][l - 1] = '\0';
            f[i]++;
        }
    }
    return n;
}

static int load_truth(Sim *sim, const char *path)
{
    FILE *fp = fopen(path, "r");
    if (!fp) {
        fprintf(stderr, "triad simulate: cannot open %s\n", path);
        return -1;
    }
    char line[8192];
    char *f[MAX_DIM + 8];
    int rc = -1, idcol = 0, nf = 0, lineno = 1;
    if (!fgets(line, sizeof line, fp)) {
        fprintf(stderr, "triad simulate: %s is empty\n", path);
        goto done;
    }
    nf = split_csv(line, f, MAX_DIM + 8);
    int skip = -1; /* "index" (the server's embedding.csv) is not a coordinate */
    for (int i = 0; i < nf; i++) {
        if (!strcmp(f[i], "id") || !strcmp(f[i], "stimulus") || !strcmp(f[i], "name"))
            idcol = i;
        if (!strcmp(f[i], "index"))
            skip = i;
    }
    sim->dim = 0;
    while (fgets(line, sizeof line, fp)) {
        lineno++;
        int n = split_csv(line, f, MAX_DIM + 8);
        if (n <= idcol || !f[idcol][0])
            continue;
        if (sim->npts == sim->cap) {
            fprintf(stderr, "triad simulate: %s: too many rows\n", path);
            goto done;
        }
        Point *p = &sim->pts[sim->npts];
        int d = 0;
        for (int i = 0; i < n && d < MAX_DIM; i++) {
            if (i == idcol || i == skip)
                continue;
            char *end;
            double v = strtod(f[i], &end);
            if (end != f[i] && *end == '\0')
                p->x[d++] = v;
        }
        if (d == 0) {
            fprintf(stderr, "triad simulate: %s:%d: no coordinates\n", path, lineno);
            goto done;
        }
        if (sim->dim && d != sim->dim) {
            fprintf(stderr, "triad simulate: %s:%d: %d coordinates, expected %d\n", path, lineno, d, sim->dim);
            goto done;
        }
        sim->dim = d;
        p->id = strdup(f[idcol]);
        if (!p->id)
            goto done;
        sim->npts++;
    }
    if (sim->npts == 0) {
        fprintf(stderr, "triad simulate: %s has no rows\n", path);
        goto done;
    }
    rc = 0;
done:
    fclose(fp);
    return rc;
}

/* ---- one worker ---- */

/* The stimulus ids trial tid of session token shows, from the admin API, into
 * ids. Returns 0, or -1 with *err set. */
static int trial_truth(const Sim *sim, HttpClient *hc, const char *token, const char *tid,
                       char ids[3][128], char **err)
{
    char path[256], hdr[600];
    snprintf(path, sizeof path, "/api/v1/admin/sessions/%s/trials/%s", token, tid);
    snprintf(hdr, sizeof hdr, "Authorization: Bearer %s\r\n", sim->admin_token);
    HttpResponse resp = {0};
    if (http_request(hc, "GET", path, NULL, NULL, 0, hdr, &resp, err) < 0)
        return -1;
    json_t *j = resp.status == 200 ? json_loads(resp.body, 0, NULL) : NULL;
    json_t *stim = json_object_get(j, "stimuli");
    int rc = json_array_size(stim) == 3 ? 0 : -1;
    for (int i = 0; i < 3 && rc == 0; i++) {
        const char *id = json_string_value(json_array_get(stim, (size_t)i));
        if (!id)
            rc = -1;
        else
            snprintf(ids[i], sizeof ids[i], "%s", id);
    }
    if (rc < 0) {
        char *e = malloc(160);
        if (e)
            snprintf(e, 160, "admin trial truth: HTTP %d (is the admin token right?)", resp.status);
        *err = e;
    }
    json_decref(j);
    http_response_clear(&resp);
    return rc;
}

typedef struct {
    uint64_t key; /* hash of the sorted ids */
    char pair[2][128];
} Memory;

static double dist(const double *a, const double *b, int d)
{
    double s = 0;
    for (int k = 0; k < d; k++)
        s += (a[k] - b[k]) * (a[k] - b[k]);
    return sqrt(s);
}

/* Chooses the pair of positions (*pa < *pb) for stimuli ids[3]. */
static int answer(Sim *sim, int type, Xrng *r, char ids[3][128], Memory *mem, int *nmem,
                  int memcap, int *pa, int *pb)
{
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    if (type == W_RANDOM) {
        int k = (int)xrng_below(r, 3);
        *pa = pairs[k][0];
        *pb = pairs[k][1];
        return 0;
    }
    if (type == W_BIASED && xrng_uniform(r) < 0.8) {
        *pa = 0;
        *pb = 1;
        return 0;
    }
    int best = 0;
    if (type == W_IMAGEBOT) /* two copies of one image: the training answer */
        for (int k = 0; k < 3; k++)
            if (!strcmp(ids[pairs[k][0]], ids[pairs[k][1]])) {
                *pa = pairs[k][0];
                *pb = pairs[k][1];
                return 0;
            }
    if (type == W_MEMORISER || type == W_IMAGEBOT) {
        best = (int)xrng_below(r, 3);
    } else {
        const double *x[3];
        for (int i = 0; i < 3; i++)
            if (!(x[i] = point_of(sim, ids[i])))
                return -1;
        double bd = INFINITY;
        for (int k = 0; k < 3; k++) {
            double d = dist(x[pairs[k][0]], x[pairs[k][1]], sim->dim) + sim->noise * xrng_normal(r);
            if (d < bd) {
                bd = d;
                best = k;
            }
        }
    }
    if (type == W_INCONSISTENT || type == W_MEMORISER || type == W_IMAGEBOT) {
        /* Key: the multiset of ids, independent of the display order. */
        const char *s[3] = {ids[0], ids[1], ids[2]}, *t;
        if (strcmp(s[0], s[1]) > 0) { t = s[0]; s[0] = s[1]; s[1] = t; }
        if (strcmp(s[1], s[2]) > 0) { t = s[1]; s[1] = s[2]; s[2] = t; }
        if (strcmp(s[0], s[1]) > 0) { t = s[0]; s[0] = s[1]; s[1] = t; }
        uint64_t key = hash_str(s[2], hash_str(s[1], hash_str(s[0], 7)));
        for (int m = 0; m < *nmem; m++) {
            if (mem[m].key != key)
                continue;
            /* Seen before: the remembered pair (memoriser) or another one. */
            int prev = -1;
            for (int k = 0; k < 3; k++) {
                const char *u = ids[pairs[k][0]], *v = ids[pairs[k][1]];
                if ((!strcmp(u, mem[m].pair[0]) && !strcmp(v, mem[m].pair[1])) ||
                    (!strcmp(u, mem[m].pair[1]) && !strcmp(v, mem[m].pair[0])))
                    prev = k;
            }
            int k = (int)xrng_below(r, 2);
            if (prev >= 0)
                best = type != W_INCONSISTENT ? prev : (k >= prev ? k + 1 : k);
            goto chosen;
        }
        if (*nmem < memcap) {
            mem[*nmem].key = key;
            snprintf(mem[*nmem].pair[0], 128, "%s", ids[pairs[best][0]]);
            snprintf(mem[*nmem].pair[1], 128, "%s", ids[pairs[best][1]]);
            (*nmem)++;
        }
    }
chosen:
    *pa = pairs[best][0];
    *pb = pairs[best][1];
    return 0;
}

static const char *err_code(json_t *j)
{
    json_t *e = json_object_get(j, "error");
    const char *c = json_string_value(json_object_get(e, "code"));
    return c ? c : "";
}

/* Plays worker number w.  Returns 0, or -1 on a transport/protocol error. */
static int play(Sim *sim, HttpClient *hc, int w)
{
    int rc = -1;
    Xrng r;
    xrng_seed(&r, sim->seed * 1000003ULL + (uint64_t)w);
    double u = xrng_uniform(&r), acc = 0, tot = 0;
    for (int t = 0; t < W_TYPES; t++)
        tot += sim->mix[t];
    int type = W_DILIGENT;
    for (int t = 0; t < W_TYPES; t++) {
        acc += sim->mix[t] / tot;
        if (u < acc && sim->mix[t] > 0) {
            type = t;
            break;
        }
    }
    enum { MEMCAP = 512 };
    Memory *mem = calloc(MEMCAP, sizeof *mem);
    int nmem = 0;
    HttpResponse resp = {0};
    char *err = NULL, path[256], body[512], token[256] = "";
    json_t *j = NULL;
    if (!mem)
        goto done;
    snprintf(body, sizeof body,
             "{\"worker_id\":\"%s%d\",\"assignment_id\":\"%sA%d\",\"hit_id\":\"%sHIT\"}",
             sim->prefix, w, sim->prefix, w, sim->prefix);
    if (http_request(hc, "POST", "/api/v1/sessions", "application/json", body, strlen(body), NULL,
                     &resp, &err) < 0)
        goto done;
    j = json_loads(resp.body, 0, NULL);
    if (resp.status != 201 && resp.status != 200) {
        const char *code = err_code(j);
        pthread_mutex_lock(&sim->lock);
        sim->refused++;
        if (strstr(code, "finish") || strstr(code, "converged") || resp.status == 410)
            sim->stop = 1;
        pthread_mutex_unlock(&sim->lock);
        if (!sim->quiet)
            fprintf(stderr, "triad simulate: worker %d refused: %d %s\n", w, resp.status, code);
        rc = 0;
        goto done;
    }
    const char *tok = json_string_value(json_object_get(j, "session"));
    if (!tok || strlen(tok) >= sizeof token) {
        err = strdup("session start reply has no session");
        goto done;
    }
    strcpy(token, tok);
    /* 200, not 201: this worker id already has a session there (an earlier
     * run's, with the same --prefix): it is resumed, and one that is already
     * over is not this run's outcome. */
    int resumed = resp.status == 200, answered = 0;
    pthread_mutex_lock(&sim->lock);
    sim->started += !resumed;
    sim->resumed += resumed;
    if (!resumed)
        sim->by_type[type]++;
    pthread_mutex_unlock(&sim->lock);
    int idle = 0;
    for (;;) {
        json_decref(j);
        j = NULL;
        http_response_clear(&resp);
        snprintf(path, sizeof path, "/api/v1/sessions/%s/trial", token);
        double t_get = now_s();
        if (http_request(hc, "GET", path, NULL, NULL, 0, NULL, &resp, &err) < 0)
            goto done;
        j = json_loads(resp.body, 0, NULL);
        if (resp.status != 200 || !j) {
            err = strdup("trial request failed");
            if (!sim->quiet)
                fprintf(stderr, "triad simulate: worker %d: GET trial -> %d %s\n", w, resp.status, resp.body);
            goto done;
        }
        const char *state = json_string_value(json_object_get(j, "state"));
        if (state && !strcmp(state, "done")) {
            const char *oc = json_string_value(json_object_get(j, "outcome"));
            int slot = !oc ? 3 : !strcmp(oc, "accepted") ? 0 : !strcmp(oc, "rejected_training") ? 1
                                 : !strcmp(oc, "rejected_validation") ? 2 : 3;
            pthread_mutex_lock(&sim->lock);
            if (resumed && !answered) {
                sim->already_done++;
            } else {
                sim->outcomes[slot]++;
                if (slot == 0 && !resumed)
                    sim->accepted_by_type[type]++;
                sim->outcomes_by_type[type][slot]++;
            }
            if (sim->sessions_log)
                fprintf(sim->sessions_log, "%s%d\t%s\t%s\n", sim->prefix, w, type_names[type],
                        oc ? oc : "");
            pthread_mutex_unlock(&sim->lock);
            break;
        }
        json_t *trial = json_object_get(j, "trial");
        json_t *images = json_object_get(trial, "images");
        const char *tid = json_string_value(json_object_get(trial, "id"));
        if (!trial || !tid || json_array_size(images) != 3) {
            /* No trial right now: wait a little (bounded). */
            if (++idle > 2000) {
                err = strdup("no trial served for too long");
                goto done;
            }
            sleep_ms(10);
            continue;
        }
        idle = 0;
        char ids[3][128] = {"", "", ""};
        if (type != W_RANDOM && trial_truth(sim, hc, token, tid, ids, &err) < 0)
            goto done;
        double wait = json_number_value(json_object_get(trial, "enable_after_ms"));
        int pa, pb;
        if (answer(sim, type, &r, ids, mem, &nmem, MEMCAP, &pa, &pb) < 0) {
            err = strdup("out of memory for stimulus positions");
            goto done;
        }
        char tidbuf[128];
        snprintf(tidbuf, sizeof tidbuf, "%s", tid);
        sleep_ms(wait + 1);
        snprintf(path, sizeof path, "/api/v1/sessions/%s/answer", token);
        for (int attempt = 0;; attempt++) {
            long rt = (long)((now_s() - t_get) * 1000);
            snprintf(body, sizeof body, "{\"trial_id\":\"%s\",\"pair\":[%d,%d],\"rt_ms\":%ld}", tidbuf,
                     pa, pb, rt);
            http_response_clear(&resp);
            if (http_request(hc, "POST", path, "application/json", body, strlen(body), NULL, &resp,
                             &err) < 0)
                goto done;
            if (resp.status == 200 || resp.status == 201)
                break;
            json_t *e = json_loads(resp.body, 0, NULL);
            int early = !strcmp(err_code(e), "too_early");
            json_decref(e);
            if (early && attempt < 50) {
                pthread_mutex_lock(&sim->lock);
                sim->too_early++;
                pthread_mutex_unlock(&sim->lock);
                sleep_ms(5);
                continue;
            }
            err = strdup("answer refused");
            if (!sim->quiet)
                fprintf(stderr, "triad simulate: worker %d: POST answer -> %d %s\n", w, resp.status, resp.body);
            goto done;
        }
        answered++;
        pthread_mutex_lock(&sim->lock);
        sim->answers++;
        pthread_mutex_unlock(&sim->lock);
    }
    rc = 0;
done:
    if (rc < 0) {
        pthread_mutex_lock(&sim->lock);
        sim->errors++;
        pthread_mutex_unlock(&sim->lock);
        if (!sim->quiet)
            fprintf(stderr, "triad simulate: worker %d: %s\n", w, err ? err : "error");
    }
    free(err);
    json_decref(j);
    http_response_clear(&resp);
    free(mem);
    return rc;
}

static void *worker_thread(void *arg)
{
    Sim *sim = arg;
    char *err = NULL;
    HttpClient *hc = http_client_new(sim->url, 30000, &err);
    if (!hc) {
        fprintf(stderr, "triad simulate: %s\n", err);
        free(err);
        pthread_mutex_lock(&sim->lock);
        sim->errors++;
        pthread_mutex_unlock(&sim->lock);
        return NULL;
    }
    for (;;) {
        pthread_mutex_lock(&sim->lock);
        int w = sim->stop ? sim->workers : sim->next_worker++;
        long done = sim->outcomes[0] + sim->outcomes[1] + sim->outcomes[2] + sim->outcomes[3];
        long answers = sim->answers;
        pthread_mutex_unlock(&sim->lock);
        if (w >= sim->workers)
            break;
        if (!sim->quiet && w > 0 && w % 25 == 0)
            fprintf(stderr, "triad simulate: %ld sessions done, %ld answers, %.1f s\n", done,
                    answers, now_s() - sim->t0);
        play(sim, hc, w);
    }
    http_client_free(hc);
    return NULL;
}

static int parse_mix(const char *s, double mix[W_TYPES])
{
    for (int t = 0; t < W_TYPES; t++)
        mix[t] = 0;
    char buf[256];
    snprintf(buf, sizeof buf, "%s", s);
    for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        char *colon = strchr(tok, ':');
        double wgt = 1;
        if (colon) {
            *colon = '\0';
            char *end;
            wgt = strtod(colon + 1, &end);
            if (*end || !(wgt >= 0))
                return -1;
        }
        int found = -1;
        for (int t = 0; t < W_TYPES; t++)
            if (!strcmp(tok, type_names[t]))
                found = t;
        if (found < 0)
            return -1;
        mix[found] += wgt;
    }
    double tot = 0;
    for (int t = 0; t < W_TYPES; t++)
        tot += mix[t];
    return tot > 0 ? 0 : -1;
}

static int usage(void)
{
    fprintf(stderr,
            "usage: triad simulate URL --workers N [--type diligent|random|biased|inconsistent|memoriser|imagebot|T:w,...]\n"
            "                      [--truth embedding.csv] [--noise s] [--concurrency k] [--seed s]\n"
            "                      [--prefix worker_id_prefix] [--admin-token-env NAME] [--quiet]\n"
            "                      [--sessions FILE: worker id, type, outcome per line]\n"
            "  Non-random workers read what each trial shows from the admin API, with the\n"
            "  token in $TRIAD_ADMIN_TOKEN (or $NAME). Without --truth they answer from a\n"
            "  random embedding (a fixed position per stimulus id and seed), not the images.\n"
            "  Worker ids are new on every run (sim<seed>-<run>-<n>) unless --prefix is given.\n");
    return 2;
}

int cmd_simulate(int argc, char **argv)
{
    Sim sim;
    memset(&sim, 0, sizeof sim);
    sim.workers = -1;
    sim.concurrency = 4;
    sim.seed = 1;
    sim.mix[W_DILIGENT] = 1;
    sim.dim = TRUTH_DIM_DEFAULT;
    const char *truth = NULL, *prefix = NULL, *token_env = "TRIAD_ADMIN_TOKEN";
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--workers") && v) {
            sim.workers = atoi(v);
            i++;
        } else if (!strcmp(a, "--type") && v) {
            if (parse_mix(v, sim.mix) < 0) {
                fprintf(stderr, "triad simulate: bad --type '%s'\n", v);
                return 2;
            }
            i++;
        } else if (!strcmp(a, "--truth") && v) {
            truth = v;
            i++;
        } else if (!strcmp(a, "--noise") && v) {
            sim.noise = atof(v);
            i++;
        } else if (!strcmp(a, "--concurrency") && v) {
            sim.concurrency = atoi(v);
            i++;
        } else if (!strcmp(a, "--seed") && v) {
            sim.seed = strtoull(v, NULL, 10);
            i++;
        } else if (!strcmp(a, "--prefix") && v) {
            prefix = v;
            i++;
        } else if (!strcmp(a, "--admin-token-env") && v) {
            token_env = v;
            i++;
        } else if (!strcmp(a, "--sessions") && v) {
            if (!(sim.sessions_log = fopen(v, "w"))) {
                fprintf(stderr, "triad simulate: cannot write %s\n", v);
                return 2;
            }
            i++;
        } else if (!strcmp(a, "--quiet")) {
            sim.quiet = 1;
        } else if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage();
            return 0;
        } else if (a[0] != '-' && !sim.url) {
            sim.url = a;
        } else {
            return usage();
        }
    }
    if (!sim.url || sim.workers < 0 || sim.concurrency < 1 || sim.noise < 0)
        return usage();
    sim.admin_token = getenv(token_env);
    int need_truth = 0;
    for (int t = 0; t < W_TYPES; t++)
        need_truth |= t != W_RANDOM && sim.mix[t] > 0;
    if (need_truth && (!sim.admin_token || !sim.admin_token[0])) {
        fprintf(stderr, "triad simulate: $%s must hold the admin token: what a trial shows comes"
                        " from the admin API (the participant API does not say)\n", token_env);
        return 2;
    }
    /* Worker ids new on every run (the answers still follow the seed), so
     * that a second run is a second crowd; --prefix gives fixed ids. */
    if (prefix)
        snprintf(sim.prefix, sizeof sim.prefix, "%s", prefix);
    else
        snprintf(sim.prefix, sizeof sim.prefix, "sim%llu-%06x-", (unsigned long long)sim.seed,
                 (unsigned)(((uint64_t)time(NULL) * 2654435761u) ^ (uint64_t)getpid()) & 0xffffffu);
    sim.cap = 100000;
    sim.pts = calloc((size_t)sim.cap, sizeof *sim.pts);
    if (!sim.pts)
        return 1;
    pthread_mutex_init(&sim.lock, NULL);
    int status = 1;
    if (truth && load_truth(&sim, truth) < 0)
        goto cleanup;
    sim.t0 = now_s();
    int nt = sim.concurrency < sim.workers ? sim.concurrency : sim.workers;
    pthread_t *th = calloc((size_t)(nt > 0 ? nt : 1), sizeof *th);
    if (!th)
        goto cleanup;
    int started = 0;
    for (int t = 0; t < nt; t++)
        if (pthread_create(&th[t], NULL, worker_thread, &sim) == 0)
            started++;
        else
            break;
    for (int t = 0; t < started; t++)
        pthread_join(th[t], NULL);
    free(th);
    double secs = now_s() - sim.t0;
    json_t *out = json_pack("{s:i,s:i,s:i,s:{s:i,s:i,s:i,s:i},s:i,s:i,s:i,s:f,s:f}",
                            "workers", sim.workers, "sessions", (int)sim.started, "refused",
                            (int)sim.refused, "outcomes", "accepted", (int)sim.outcomes[0],
                            "rejected_training", (int)sim.outcomes[1], "rejected_validation",
                            (int)sim.outcomes[2], "other", (int)sim.outcomes[3], "answers",
                            (int)sim.answers, "too_early_retries", (int)sim.too_early, "errors",
                            (int)sim.errors, "seconds", secs, "answers_per_second",
                            secs > 0 ? sim.answers / secs : 0.0);
    json_t *types = json_object();
    for (int t = 0; t < W_TYPES; t++)
        if (sim.by_type[t])
            json_object_set_new(types, type_names[t],
                                json_pack("{s:i,s:i,s:i,s:i}", "sessions", (int)sim.by_type[t],
                                          "accepted", (int)sim.accepted_by_type[t],
                                          "rejected_training", (int)sim.outcomes_by_type[t][1],
                                          "rejected_validation", (int)sim.outcomes_by_type[t][2]));
    json_object_set_new(out, "types", types);
    /* Not new sessions: ids the server already knew, and of those the ones
     * over before this run (counted in no outcome). */
    json_object_set_new(out, "resumed", json_integer(sim.resumed));
    json_object_set_new(out, "already_done", json_integer(sim.already_done));
    if (sim.resumed)
        fprintf(stderr, "triad simulate: %ld worker id%s already had a session on the server "
                "(resumed; %ld already over): give a new --prefix for new participants\n",
                sim.resumed, sim.resumed == 1 ? "" : "s", sim.already_done);
    char *txt = json_dumps(out, JSON_INDENT(2));
    if (txt)
        printf("%s\n", txt);
    free(txt);
    json_decref(out);
    status = sim.errors ? 1 : 0;
cleanup:
    if (sim.sessions_log)
        fclose(sim.sessions_log);
    for (int i = 0; i < sim.npts; i++)
        free(sim.pts[i].id);
    free(sim.pts);
    pthread_mutex_destroy(&sim.lock);
    return status;
}
