/* bench_http.c: load benchmark of the real server over HTTP on loopback.
 *
 * Starts build/triad serve on a fresh experiment (39 stimuli, the paper's
 * protocol: 10 training, 100 test, 10 validation trials; batches of 400 x 5)
 * and drives it with N simulated participants, one keep-alive connection each,
 * from one epoll loop. Every participant arrives at t = 0 (the ramp: session
 * start latency with everyone arriving at once), then loops: GET the trial,
 * think, POST the answer; a finished session starts a new one.
 *
 * Scenarios: 1,000, 2,000 and 4,000 participants thinking 3-5 s per trial
 * (delay_ms 3000, as people do), and a flat-out run (200 participants
 * answering 50 ms after each trial appears, delay_ms 20). Reports answers/s,
 * p50/p95/p99 of trial, answer and session start, errors, the server's RSS,
 * CPU and commits per operation. Prints figures; never pass/fail on timing.
 *
 * usage: bench_http [SECONDS [SCENARIO...]]   (default 20 s; scenarios
 * h1000 h2000 h4000 flat; TRIAD_BIN overrides build/triad)
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <stdint.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/epoll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

typedef struct {
    const char *name;
    int participants;
    int think_min_ms, think_max_ms;
    int delay_ms;
} Scenario;

static const Scenario scenarios[] = {
    {"h1000", 1000, 3000, 5000, 3000},
    {"h2000", 2000, 3000, 5000, 3000},
    {"h4000", 4000, 3000, 5000, 3000},
    {"flat", 200, 50, 50, 20},
};

enum { A_START, A_TRIAL, A_ANSWER };
enum { C_IDLE, C_CONNECTING, C_SENDING, C_RECEIVING };

typedef struct {
    int fd, conn_state, action;
    int gen;           /* session number of this participant */
    char token[64];
    char trial[64];
    char out[512];
    int out_len, out_off;
    char in[16384];
    int in_len;
    double sent_at;    /* when the request was started (connect included) */
    int think_ms;
} Part;

typedef struct {
    double *v;
    size_t n, cap;
} Lat;

static void lat_add(Lat *l, double x)
{
    if (l->n == l->cap) {
        l->cap = l->cap ? 2 * l->cap : 4096;
        l->v = realloc(l->v, l->cap * sizeof *l->v);
        if (!l->v) {
            perror("realloc");
            exit(1);
        }
    }
    l->v[l->n++] = x;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static double pct(Lat *l, double p)
{
    if (!l->n)
        return 0;
    size_t i = (size_t)(p * (double)(l->n - 1) + 0.5);
    return l->v[i];
}

static double mono_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

/* ---- timers: a binary heap of (time, participant) ---- */
typedef struct {
    double t;
    int p;
} Timer;
static Timer *heap;
static int heap_n, heap_cap;

static void heap_push(double t, int p)
{
    if (heap_n == heap_cap) {
        heap_cap = heap_cap ? 2 * heap_cap : 8192;
        heap = realloc(heap, (size_t)heap_cap * sizeof *heap);
        if (!heap)
            exit(1);
    }
    int i = heap_n++;
    while (i > 0 && heap[(i - 1) / 2].t > t) {
        heap[i] = heap[(i - 1) / 2];
        i = (i - 1) / 2;
    }
    heap[i] = (Timer){t, p};
}

static Timer heap_pop(void)
{
    Timer top = heap[0], last = heap[--heap_n];
    int i = 0;
    for (;;) {
        int c = 2 * i + 1;
        if (c >= heap_n)
            break;
        if (c + 1 < heap_n && heap[c + 1].t < heap[c].t)
            c++;
        if (heap[c].t >= last.t)
            break;
        heap[i] = heap[c];
        i = c;
    }
    if (heap_n)
        heap[i] = last;
    return top;
}

/* ---- the run ---- */
static struct sockaddr_in server_addr;
static int epfd;
static Part *parts;
static int run_id;
static double t_window0, t_window1; /* measurement window */
static Lat lat_trial, lat_answer, lat_start, lat_ramp;
static long n_answers, n_errors, n_ramp_left;
static char first_error[256];

static void note_error(const char *what)
{
    if (!first_error[0])
        snprintf(first_error, sizeof first_error, "%s", what);
    n_errors++;
}

static void build_request(Part *p, int i)
{
    char body[256];
    int bl = 0;
    if (p->action == A_START) {
        bl = snprintf(body, sizeof body, "{\"worker_id\":\"W%d_%d_%d\"}", run_id, i, p->gen);
        p->out_len = snprintf(p->out, sizeof p->out,
                              "POST /api/v1/sessions HTTP/1.1\r\nHost: b\r\nContent-Type: "
                              "application/json\r\nContent-Length: %d\r\n\r\n%s", bl, body);
    } else if (p->action == A_TRIAL) {
        p->out_len = snprintf(p->out, sizeof p->out,
                              "GET /api/v1/sessions/%s/trial HTTP/1.1\r\nHost: b\r\n\r\n", p->token);
    } else {
        bl = snprintf(body, sizeof body, "{\"trial_id\":\"%s\",\"pair\":[0,1],\"rt_ms\":%d}",
                      p->trial, p->think_ms);
        p->out_len = snprintf(p->out, sizeof p->out,
                              "POST /api/v1/sessions/%s/answer HTTP/1.1\r\nHost: b\r\nContent-Type: "
                              "application/json\r\nContent-Length: %d\r\n\r\n%s", p->token, bl, body);
    }
    p->out_off = 0;
    p->in_len = 0;
}

static void arm(Part *p, int i, unsigned ev)
{
    struct epoll_event e = {.events = ev, .data.u32 = (uint32_t)i};
    if (epoll_ctl(epfd, EPOLL_CTL_MOD, p->fd, &e) < 0 && errno == ENOENT)
        epoll_ctl(epfd, EPOLL_CTL_ADD, p->fd, &e);
}

static void open_conn(Part *p, int i)
{
    p->fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (p->fd < 0) {
        perror("socket");
        exit(1);
    }
    int one = 1;
    setsockopt(p->fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    int r = connect(p->fd, (struct sockaddr *)&server_addr, sizeof server_addr);
    if (r < 0 && errno != EINPROGRESS) {
        perror("connect");
        exit(1);
    }
    p->conn_state = C_CONNECTING;
    struct epoll_event e = {.events = EPOLLOUT, .data.u32 = (uint32_t)i};
    epoll_ctl(epfd, EPOLL_CTL_ADD, p->fd, &e);
}

static void close_conn(Part *p)
{
    if (p->fd >= 0) {
        epoll_ctl(epfd, EPOLL_CTL_DEL, p->fd, NULL);
        close(p->fd);
    }
    p->fd = -1;
    p->conn_state = C_IDLE;
}

/* Starts p's next request now. */
static void go(Part *p, int i)
{
    build_request(p, i);
    p->sent_at = mono_ms();
    if (p->fd < 0) {
        open_conn(p, i);
        return;
    }
    p->conn_state = C_SENDING;
    arm(p, i, EPOLLOUT);
}

static int in_window(double t) { return t >= t_window0 && t < t_window1; }

static void on_response(Part *p, int i, int status, const char *body, size_t blen, const Scenario *sc)
{
    double now = mono_ms(), lat = now - p->sent_at;
    json_error_t jerr;
    json_t *j = json_loadb(body, blen, 0, &jerr);
    int action = p->action;
    if (action == A_START) {
        if (n_ramp_left > 0 && p->gen == 0) {
            lat_add(&lat_ramp, lat);
            n_ramp_left--;
        } else if (in_window(p->sent_at)) {
            lat_add(&lat_start, lat);
        }
        const char *tok = json_string_value(json_object_get(j, "session"));
        if (status != 201 || !tok) {
            char m[200];
            snprintf(m, sizeof m, "session start: %d %.*s", status, (int)(blen > 120 ? 120 : blen), body);
            note_error(m);
            p->gen++;
            heap_push(now + 1000, i);
            p->conn_state = C_IDLE;
            json_decref(j);
            return;
        }
        snprintf(p->token, sizeof p->token, "%s", tok);
        p->action = A_TRIAL;
        json_decref(j);
        go(p, i);
        return;
    }
    if (in_window(p->sent_at))
        lat_add(action == A_TRIAL ? &lat_trial : &lat_answer, lat);
    if (status != 200) {
        char m[200];
        snprintf(m, sizeof m, "%s: %d %.*s", action == A_TRIAL ? "trial" : "answer", status,
                 (int)(blen > 120 ? 120 : blen), body);
        note_error(m);
        p->action = A_START; /* start over as a new participant */
        p->gen++;
        p->conn_state = C_IDLE;
        heap_push(now + 1000, i);
        json_decref(j);
        return;
    }
    if (action == A_ANSWER) {
        if (in_window(now))
            n_answers++;
        p->action = A_TRIAL;
        json_decref(j);
        go(p, i);
        return;
    }
    const char *state = json_string_value(json_object_get(j, "state"));
    if (state && !strcmp(state, "done")) {
        p->action = A_START;
        p->gen++;
        json_decref(j);
        go(p, i);
        return;
    }
    const char *tid = json_string_value(json_object_get(json_object_get(j, "trial"), "id"));
    if (!tid) {
        note_error("trial without an id");
        json_decref(j);
        close_conn(p);
        return;
    }
    snprintf(p->trial, sizeof p->trial, "%s", tid);
    json_decref(j);
    p->action = A_ANSWER;
    p->think_ms = sc->think_min_ms +
                  (sc->think_max_ms > sc->think_min_ms ? rand() % (sc->think_max_ms - sc->think_min_ms + 1) : 0);
    p->conn_state = C_IDLE;
    heap_push(now + p->think_ms, i);
}

/* Parses a complete response in p->in, if there is one: 1 done, 0 need more, -1 bad. */
static int parse(Part *p, int *status, const char **body, size_t *blen)
{
    p->in[p->in_len < (int)sizeof p->in ? p->in_len : (int)sizeof p->in - 1] = '\0';
    char *end = strstr(p->in, "\r\n\r\n");
    if (!end)
        return p->in_len >= (int)sizeof p->in - 1 ? -1 : 0;
    if (sscanf(p->in, "HTTP/1.%*d %d", status) != 1)
        return -1;
    long cl = 0;
    for (char *h = strstr(p->in, "\r\n"); h && h < end; h = strstr(h + 2, "\r\n"))
        if (!strncasecmp(h + 2, "Content-Length:", 15))
            cl = strtol(h + 17, NULL, 10);
    size_t hl = (size_t)(end + 4 - p->in);
    if (hl + (size_t)cl > sizeof p->in - 1)
        return -1;
    if ((size_t)p->in_len < hl + (size_t)cl)
        return 0;
    *body = end + 4;
    *blen = (size_t)cl;
    return 1;
}

static void on_event(int i, unsigned ev, const Scenario *sc)
{
    Part *p = &parts[i];
    if (p->conn_state == C_CONNECTING) {
        int err = 0;
        socklen_t el = sizeof err;
        getsockopt(p->fd, SOL_SOCKET, SO_ERROR, &err, &el);
        if (err) {
            note_error(strerror(err));
            close_conn(p);
            heap_push(mono_ms() + 100, i);
            return;
        }
        p->conn_state = C_SENDING;
    }
    if (p->conn_state == C_SENDING && (ev & (EPOLLOUT | EPOLLERR | EPOLLHUP))) {
        ssize_t w = send(p->fd, p->out + p->out_off, (size_t)(p->out_len - p->out_off), MSG_NOSIGNAL);
        if (w < 0 && errno != EAGAIN) {
            note_error("send failed");
            close_conn(p);
            heap_push(mono_ms() + 100, i);
            return;
        }
        if (w > 0)
            p->out_off += (int)w;
        if (p->out_off == p->out_len) {
            p->conn_state = C_RECEIVING;
            arm(p, i, EPOLLIN);
        } else {
            arm(p, i, EPOLLOUT);
        }
        return;
    }
    if (p->conn_state == C_RECEIVING) {
        ssize_t r = recv(p->fd, p->in + p->in_len, sizeof p->in - 1 - (size_t)p->in_len, 0);
        if (r <= 0) {
            if (r < 0 && errno == EAGAIN)
                return;
            /* The server closed a keep-alive connection: reconnect and resend. */
            if (p->in_len == 0 && p->out_off == p->out_len && r == 0) {
                close_conn(p);
                note_error("connection closed before a response");
                heap_push(mono_ms(), i);
                return;
            }
            note_error("connection error");
            close_conn(p);
            heap_push(mono_ms() + 100, i);
            return;
        }
        p->in_len += (int)r;
        int status = 0;
        const char *body = NULL;
        size_t blen = 0;
        int k = parse(p, &status, &body, &blen);
        if (k < 0) {
            note_error("unparsable response");
            close_conn(p);
            heap_push(mono_ms() + 100, i);
            return;
        }
        if (k == 1)
            on_response(p, i, status, body, blen, sc);
        return;
    }
    if (ev & (EPOLLHUP | EPOLLERR | EPOLLIN)) { /* closed while idle */
        close_conn(p);
    }
}

/* ---- the server ---- */
static pid_t server_pid;

static void write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (!f || fputs(text, f) < 0 || fclose(f) != 0) {
        perror(path);
        exit(1);
    }
}

static int start_server(const char *bin, const char *dir, const Scenario *sc)
{
    char p[512];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    snprintf(p, sizeof p, "%s/static/img", dir);
    mkdir(p, 0700);
    char *stim = calloc(1, 8192), *train = calloc(1, 8192);
    for (int i = 0; i < 39; i++) {
        snprintf(p, sizeof p, "%s/static/img/m%d.png", dir, i);
        write_file(p, "png");
        snprintf(stim + strlen(stim), 8192 - strlen(stim), "%s{\"id\":\"m%d\",\"image\":\"img/m%d.png\"}",
                 i ? "," : "", i, i);
        if (i < 10)
            snprintf(train + strlen(train), 8192 - strlen(train),
                     "%s{\"stimuli\":[\"m%d\",\"m%d\",\"m%d\"],\"pair\":[0,1]}", i ? "," : "", i, i,
                     (i + 13) % 39);
    }
    /* The installed page (the repository's static/, the bench runs from its root);
     * the stimuli are the study's own folder (stimuli_dir). */
    char page[PATH_MAX];
    if (!realpath("static", page)) {
        perror("bench_http: static/ (run from the repository root)");
        exit(1);
    }
    char *cfg = NULL;
    if (asprintf(&cfg,
                 "{\"name\":\"bench\",\"listen\":{\"address\":\"127.0.0.1\",\"port\":0,"
                 "\"max_connections\":10000,\"max_connections_per_ip\":0},"
                 "\"database\":\"exp.db\",\"admin_token_env\":\"TRIAD_BENCH_TOKEN\","
                 "\"static_dir\":\"%s\",\"stimuli_dir\":\"static\",\"stimuli\":[%s],\"training\":[%s],"
                 "\"protocol\":{\"delay_ms\":%d,\"training_trials\":10,\"training_max_errors\":10,"
                 "\"image_variants\":0,"
                 "\"test_trials\":100,\"validation_trials\":10,\"validation_min_consistency\":0,"
                 "\"assignment_timeout_s\":3600},"
                 "\"sampling\":{\"selector\":\"random\",\"batch_size\":400,"
                 "\"responses_per_triplet\":5,\"max_iterations\":100000,\"seed\":7}}",
                 page, stim, train, sc->delay_ms) < 0)
        exit(1);
    free(stim);
    free(train);
    snprintf(p, sizeof p, "%s/config.json", dir);
    write_file(p, cfg);
    free(cfg);
    int out[2];
    if (pipe(out) < 0)
        exit(1);
    server_pid = fork();
    if (server_pid == 0) {
        dup2(out[1], 1);
        close(out[0]);
        char log[512];
        snprintf(log, sizeof log, "%s/server.log", dir);
        int fd = open(log, O_WRONLY | O_CREAT | O_TRUNC, 0600);
        if (fd >= 0)
            dup2(fd, 2);
        setenv("TRIAD_BENCH_TOKEN", "bench-admin-token-0123456789", 1);
        execl(bin, bin, "serve", p, (char *)NULL);
        perror(bin);
        _exit(127);
    }
    close(out[1]);
    FILE *f = fdopen(out[0], "r");
    char line[512];
    int port = -1;
    while (fgets(line, sizeof line, f)) {
        char *m = strstr(line, "listening on http://127.0.0.1:");
        if (m) {
            port = atoi(m + strlen("listening on http://127.0.0.1:"));
            break;
        }
    }
    /* keep the pipe open (the server may print more) but never read it again */
    return port;
}

static long rss_kb(const char *field)
{
    char p[64], line[256];
    snprintf(p, sizeof p, "/proc/%d/status", (int)server_pid);
    FILE *f = fopen(p, "r");
    long v = -1;
    while (f && fgets(line, sizeof line, f))
        if (!strncmp(line, field, strlen(field)))
            v = atol(line + strlen(field) + 1);
    if (f)
        fclose(f);
    return v;
}

static double cpu_s(void)
{
    char p[64];
    snprintf(p, sizeof p, "/proc/%d/stat", (int)server_pid);
    FILE *f = fopen(p, "r");
    if (!f)
        return 0;
    char buf[2048];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = '\0';
    char *s = strrchr(buf, ')');
    unsigned long ut = 0, st = 0;
    if (s)
        sscanf(s + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &ut, &st);
    return (double)(ut + st) / (double)sysconf(_SC_CLK_TCK);
}

static void run(const char *bin, const Scenario *sc, int seconds)
{
    char dir[] = "build/bench_http_XXXXXX";
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        exit(1);
    }
    int port = start_server(bin, dir, sc);
    if (port <= 0) {
        fprintf(stderr, "bench_http: the server did not start (see %s/server.log)\n", dir);
        exit(1);
    }
    server_addr.sin_family = AF_INET;
    server_addr.sin_port = htons((uint16_t)port);
    inet_pton(AF_INET, "127.0.0.1", &server_addr.sin_addr);
    epfd = epoll_create1(EPOLL_CLOEXEC);
    int n = sc->participants;
    parts = calloc((size_t)n, sizeof *parts);
    lat_trial.n = lat_answer.n = lat_start.n = lat_ramp.n = 0;
    n_answers = n_errors = 0;
    first_error[0] = '\0';
    heap_n = 0;
    run_id++;
    n_ramp_left = n;
    double t0 = mono_ms();
    /* The ramp: everyone arrives at once. */
    for (int i = 0; i < n; i++) {
        parts[i].fd = -1;
        parts[i].action = A_START;
        go(&parts[i], i);
    }
    /* A warm-up of 5 s (or until the ramp is served), then the window. */
    t_window0 = t0 + 5000;
    t_window1 = t_window0 + seconds * 1000.0;
    double cpu0 = 0, rss_peak = 0;
    int cpu_taken = 0;
    struct epoll_event evs[512];
    for (;;) {
        double now = mono_ms();
        if (now >= t_window1)
            break;
        if (!cpu_taken && now >= t_window0) {
            cpu0 = cpu_s();
            cpu_taken = 1;
        }
        while (heap_n && heap[0].t <= now) {
            Timer t = heap_pop();
            go(&parts[t.p], t.p);
        }
        int timeout = heap_n ? (int)(heap[0].t - now) + 1 : 50;
        if (timeout > 50)
            timeout = 50;
        int k = epoll_wait(epfd, evs, 512, timeout);
        for (int e = 0; e < k; e++)
            on_event((int)evs[e].data.u32, evs[e].events, sc);
        long r = rss_kb("VmRSS:");
        if (r > rss_peak)
            rss_peak = (double)r;
    }
    double cpu = cpu_s() - cpu0;
    long rss = rss_kb("VmRSS:");
    qsort(lat_trial.v, lat_trial.n, sizeof(double), cmp_d);
    qsort(lat_answer.v, lat_answer.n, sizeof(double), cmp_d);
    qsort(lat_start.v, lat_start.n, sizeof(double), cmp_d);
    qsort(lat_ramp.v, lat_ramp.n, sizeof(double), cmp_d);
    for (int i = 0; i < n; i++)
        close_conn(&parts[i]);
    close(epfd);
    kill(server_pid, SIGTERM);
    waitpid(server_pid, NULL, 0);
    char lp[512], line[512], writer[256] = "", per_op[256] = "";
    snprintf(lp, sizeof lp, "%s/server.log", dir);
    FILE *f = fopen(lp, "r");
    while (f && fgets(line, sizeof line, f)) {
        char *m = strstr(line, "store writer: ");
        if (m && strstr(m, "mean ms")) {
            snprintf(per_op, sizeof per_op, "%s", m + 14);
            per_op[strcspn(per_op, "\n")] = '\0';
        } else if (m) {
            snprintf(writer, sizeof writer, "%s", m + 14);
            writer[strcspn(writer, "\n")] = '\0';
        }
    }
    if (f)
        fclose(f);
    double la[3] = {0};
    FILE *lf = fopen("/proc/loadavg", "r");
    if (lf) {
        if (fscanf(lf, "%lf %lf %lf", &la[0], &la[1], &la[2]) != 3)
            la[0] = la[1] = la[2] = 0;
        fclose(lf);
    }
    printf("%-6s %5d participants, think %d-%d ms, window %d s (load average %.2f %.2f %.2f)\n",
           sc->name, n, sc->think_min_ms, sc->think_max_ms, seconds, la[0], la[1], la[2]);
    printf("  answers/s %.0f   errors %ld%s%s\n", n_answers / (double)seconds, n_errors,
           first_error[0] ? "  first: " : "", first_error);
    printf("  trial   ms p50 %6.1f  p95 %6.1f  p99 %6.1f  (n %zu)\n", pct(&lat_trial, .5),
           pct(&lat_trial, .95), pct(&lat_trial, .99), lat_trial.n);
    printf("  answer  ms p50 %6.1f  p95 %6.1f  p99 %6.1f  (n %zu)\n", pct(&lat_answer, .5),
           pct(&lat_answer, .95), pct(&lat_answer, .99), lat_answer.n);
    printf("  ramp start ms p50 %6.1f  p95 %6.1f  p99 %6.1f  (%zu of %d at once)\n",
           pct(&lat_ramp, .5), pct(&lat_ramp, .95), pct(&lat_ramp, .99), lat_ramp.n, n);
    if (lat_start.n)
        printf("  later starts ms p50 %6.1f  p95 %6.1f  p99 %6.1f  (n %zu)\n", pct(&lat_start, .5),
               pct(&lat_start, .95), pct(&lat_start, .99), lat_start.n);
    printf("  server RSS %.1f MB (peak %.1f MB), CPU %.2f cores; writer: %s\n", rss / 1024.0,
           rss_peak / 1024.0, cpu / seconds, writer);
    printf("  writer %s (whole run)\n", per_op);
    fflush(stdout);
    free(parts);
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        fprintf(stderr, "bench_http: could not remove %s\n", dir);
}

int main(int argc, char **argv)
{
    int seconds = argc > 1 ? atoi(argv[1]) : 20;
    if (seconds < 1 || seconds > 600) {
        fprintf(stderr, "usage: bench_http [SECONDS (1-600) [SCENARIO...]]\n");
        return 2;
    }
    const char *bin = getenv("TRIAD_BIN") ? getenv("TRIAD_BIN") : "build/triad";
    if (access(bin, X_OK) != 0) {
        fprintf(stderr, "bench_http: %s not found (make first)\n", bin);
        return 1;
    }
    /* 4,000 connections on each side: raise the descriptor limit (the server inherits it). */
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur < rl.rlim_max) {
        rl.rlim_cur = rl.rlim_max;
        setrlimit(RLIMIT_NOFILE, &rl);
    }
    getrlimit(RLIMIT_NOFILE, &rl);
    if (rl.rlim_cur < 9000)
        fprintf(stderr, "bench_http: only %llu file descriptors; the 4,000 run needs ~9,000\n",
                (unsigned long long)rl.rlim_cur);
    signal(SIGPIPE, SIG_IGN);
    srand(11);
    printf("bench_http: %d s windows after a 5 s warm-up; latencies include loopback HTTP\n", seconds);
    for (size_t s = 0; s < sizeof scenarios / sizeof scenarios[0]; s++) {
        int want = argc <= 2;
        for (int a = 2; a < argc; a++)
            want |= !strcmp(argv[a], scenarios[s].name);
        if (want)
            run(bin, &scenarios[s], seconds);
    }
    return 0;
}
