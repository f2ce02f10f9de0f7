/* fuzz_http.c: libFuzzer harness for the HTTP layer (server/http/http.c, the
 * session handlers, static files) on a real in-process daemon with a
 * temporary experiment (delay_ms 0, so answers are accepted at once).
 * Byte 0 picks what the rest of the input is (mod 4):
 *   0  raw bytes sent as the whole request (request line, headers, body);
 *   1  the JSON body of POST /api/v1/sessions;
 *   2  the JSON body of POST /api/v1/sessions/{live session}/answer, with
 *      every "TRIAL" replaced by the session's current trial id;
 *   3  the path (and query) of a GET.
 * Properties: no crash or leak in the server, never a 5xx reply, and the
 * server answers every well-formed request (no hang: a 10 s read timeout
 * fails). */
#define _GNU_SOURCE 1 /* strcasestr */
#include "fuzz_util.h"

#include <arpa/inet.h>
#include <errno.h>
#include <limits.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/time.h>

#include "config.h"
#include "handlers.h"
#include "http.h"
#include "log.h"
#include "scheduler.h"
#include "store.h"
#include "util.h"

static Config *cfg;
static App app;
static HttpSettings hs;
static int port;
static char token[64], trial_id[80];
static int sessions;

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void new_session(void)
{
    char worker[32];
    snprintf(worker, sizeof worker, "FUZZW%d", sessions++);
    SessionStart in = {.worker_id = worker};
    json_t *reply = NULL;
    char *err = NULL;
    if (store_session_start(app.store, &in, now_ms(), &reply, &err) != ERR_NONE) {
        fprintf(stderr, "fuzz_http: session start: %s\n", err ? err : "?");
        abort();
    }
    snprintf(token, sizeof token, "%s", json_string_value(json_object_get(reply, "session")));
    json_decref(reply);
}

/* The live session's current trial id; a new session when it is over. */
static void refresh_trial(void)
{
    for (int tries = 0; tries < 2; tries++) {
        json_t *reply = NULL;
        char *err = NULL;
        ErrCode c = store_session_trial(app.store, token, now_ms(), &reply, &(int){0}, &err);
        free(err);
        json_t *t = json_object_get(reply, "trial");
        if (c == ERR_NONE && t) {
            snprintf(trial_id, sizeof trial_id, "%s", json_string_value(json_object_get(t, "id")));
            json_decref(reply);
            return;
        }
        json_decref(reply);
        new_session();
    }
    snprintf(trial_id, sizeof trial_id, "none");
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    signal(SIGPIPE, SIG_IGN);
    log_level = LOG_ERROR + 1; /* quiet: errors show up as 5xx anyway */
    const char *dir = fuzz_tmpdir();
    char p[256];
    snprintf(p, sizeof p, "%s/static", dir);
    mkdir(p, 0700);
    snprintf(p, sizeof p, "%s/static/index.html", dir);
    fuzz_write(p, "<!doctype html><title>t</title>\n", 32);
    for (int i = 0; i < 7; i++) {
        snprintf(p, sizeof p, "%s/static/s%d.png", dir, i);
        fuzz_write(p, "png", 3);
    }
    const char *json =
        "{\"database\": \"fuzz.db\", \"static_dir\": \"static\", \"listen\": {\"port\": 0},"
        " \"stimuli\": [{\"id\": \"s0\", \"image\": \"s0.png\"}, {\"id\": \"s1\", \"image\": \"s1.png\"},"
        " {\"id\": \"s2\", \"image\": \"s2.png\"}, {\"id\": \"s3\", \"image\": \"s3.png\"},"
        " {\"id\": \"s4\", \"image\": \"s4.png\"}, {\"id\": \"s5\", \"image\": \"s5.png\"},"
        " {\"id\": \"s6\", \"image\": \"s6.png\"}],"
        " \"training\": [{\"stimuli\": [\"s0\", \"s0\", \"s1\"], \"pair\": [0, 1]},"
        " {\"stimuli\": [\"s2\", \"s3\", \"s3\"], \"pair\": [1, 2]}],"
        " \"protocol\": {\"delay_ms\": 0, \"training_trials\": 2, \"training_max_errors\": 2,"
        " \"test_trials\": 6, \"validation_trials\": 2, \"allow_repeat_workers\": false},"
        " \"sampling\": {\"selector\": \"random\", \"batch_size\": 20, \"responses_per_triplet\": 50,"
        " \"seed\": 7}}";
    snprintf(p, sizeof p, "%s/config.json", dir);
    fuzz_write(p, json, strlen(json));
    char *err = NULL;
    static char root[PATH_MAX];
    cfg = config_load(p, &err);
    Store *store = cfg ? store_open(cfg->database, &err) : NULL;
    if (!store || store_bind_config(store, cfg, &err) < 0 || batch_ensure_first(store, cfg, &err) < 0 ||
        !realpath(cfg->static_dir, root)) {
        fprintf(stderr, "fuzz_http: set-up: %s\n", err ? err : "?");
        abort();
    }
    app = (App){.cfg = cfg, .store = store, .static_root = root, .started_at = now_ms()};
    hs = (HttpSettings){.cfg = cfg, .routes = api_routes, .app = &app, .store = store,
                        .admin_token = "fuzz-admin-token-0123456789"};
    if (!http_start(&hs, &port, &err)) {
        fprintf(stderr, "fuzz_http: %s\n", err);
        abort();
    }
    new_session();
    return 0;
}

/* Sends req, reads the reply until the server closes; returns its status or 0. */
static int roundtrip(const char *req, size_t len, int strict)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    FUZZ_CHECK(fd >= 0);
    struct sockaddr_in sa = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    struct timeval tv = {strict ? 10 : 0, strict ? 0 : 300000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    FUZZ_CHECK(connect(fd, (struct sockaddr *)&sa, sizeof sa) == 0);
    size_t off = 0;
    while (off < len) {
        ssize_t n = send(fd, req + off, len - off, MSG_NOSIGNAL);
        if (n <= 0)
            break; /* the server may close early (e.g. 413 before the body) */
        off += (size_t)n;
    }
    shutdown(fd, SHUT_WR);
    static char resp[65536];
    size_t got = 0;
    for (;;) {
        ssize_t n = recv(fd, resp + got, sizeof resp - 1 - got, 0);
        if (n < 0) {
            /* A well-formed request with Connection: close must be answered and
             * closed. Raw input may legitimately leave the connection open. */
            FUZZ_CHECK(!strict || (errno != EAGAIN && errno != EWOULDBLOCK));
            break;
        }
        if (n == 0)
            break;
        got += (size_t)n;
        resp[got] = '\0';
        if (got == sizeof resp - 1) {
            got = 16; /* keep the status line; drop the rest */
            continue;
        }
        /* Raw input: stop after one complete reply (MHD may keep the
         * connection open although we half-closed it). */
        const char *end = strstr(resp, "\r\n\r\n");
        if (!strict && end) {
            const char *cl = strcasestr(resp, "\r\nContent-Length:");
            size_t want = cl && cl < end ? strtoul(cl + 17, NULL, 10) : 0;
            if ((size_t)(resp + got - (end + 4)) >= want)
                break;
        }
    }
    char head[16];
    snprintf(head, sizeof head, "%s", got ? resp : "");
    close(fd);
    int status = 0;
    if (!strncmp(head, "HTTP/1.", 7) && strlen(head) >= 12)
        status = atoi(head + 9);
    if (status >= 500 && status != 505) { /* 505: MHD refuses the HTTP version itself */
        fprintf(stderr, "fuzz_http: status %d for:\n%.*s\n", status, (int)(len < 2000 ? len : 2000), req);
        FUZZ_CHECK(status < 500);
    }
    return status;
}

static void post(const char *path, const char *body, size_t blen)
{
    size_t cap = blen + strlen(path) + 256;
    char *req = malloc(cap);
    FUZZ_CHECK(req != NULL);
    int h = snprintf(req, cap,
                     "POST %s HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                     "Content-Length: %zu\r\nConnection: close\r\n\r\n",
                     path, blen);
    memcpy(req + h, body, blen);
    roundtrip(req, (size_t)h + blen, 1);
    free(req);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1 || size > 65536)
        return 0;
    const char *in = (const char *)data + 1;
    size_t n = size - 1;
    switch (data[0] % 4) {
    case 0:
        roundtrip(in, n, 0);
        break;
    case 1:
        post("/api/v1/sessions", in, n);
        break;
    case 2: {
        refresh_trial();
        size_t tl = strlen(trial_id), cap = n * (tl + 1) + 1, o = 0;
        char *body = malloc(cap);
        FUZZ_CHECK(body != NULL);
        for (size_t i = 0; i < n;) {
            if (i + 5 <= n && !memcmp(in + i, "TRIAL", 5)) {
                memcpy(body + o, trial_id, tl);
                o += tl;
                i += 5;
            } else {
                body[o++] = in[i++];
            }
        }
        char path[128];
        snprintf(path, sizeof path, "/api/v1/sessions/%s/answer", token);
        post(path, body, o);
        free(body);
        break;
    }
    default: {
        char *req = malloc(n + 128);
        FUZZ_CHECK(req != NULL);
        int h = snprintf(req, n + 128, "GET ");
        memcpy(req + h, in, n);
        size_t len = (size_t)h + n;
        len += (size_t)snprintf(req + len, 128, " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
        roundtrip(req, len, 1);
        free(req);
    }
    }
    return 0;
}
