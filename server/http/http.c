/* http.c: the libmicrohttpd daemon, the routing table and reply helpers. */
#include "http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <stdatomic.h>
#include <netinet/in.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include "auth.h"
#include "client_addr.h"
#include "log.h"
#include "util.h"

typedef struct {
    char *body;
    size_t len;
    int too_large;
    int refused; /* a reply was queued from the headers alone; ignore the body */
    struct MHD_Connection *conn;
    WriterOp *op;          /* a deferred operation (http_defer), or NULL */
    HttpFinish finish;
    void (*release)(WriterOp *op);
    atomic_int op_done;    /* set by the writer before it resumes the connection */
    int finished;          /* finish was called */
} ReqState;

static enum MHD_Result count_content_length(void *cls, enum MHD_ValueKind kind, const char *key,
                                            const char *value)
{
    (void)kind;
    (void)value;
    if (!strcasecmp(key, "Content-Length"))
        ++*(int *)cls;
    return MHD_YES;
}

/* Whether path matches pattern; the first '*' segment goes to param, the
 * next ones to more[0], more[1]. */
static int match(const HttpRoute *rt, const char *path, char *param, size_t param_size,
                 char more[2][64])
{
    if (rt->flags & HTTP_ROUTE_PREFIX)
        return strncmp(path, "/api/", 5) != 0 && strcmp(path, "/api") != 0;
    const char *p = rt->pattern, *u = path;
    int star = 0;
    while (*p) {
        if (*p == '*') {
            const char *end = strchr(u, '/');
            size_t n = end ? (size_t)(end - u) : strlen(u);
            char *dst = star == 0 ? param : star <= 2 ? more[star - 1] : NULL;
            size_t cap = star == 0 ? param_size : 64;
            if (n == 0 || n >= cap || !dst)
                return 0;
            memcpy(dst, u, n);
            dst[n] = '\0';
            star++;
            u += n;
            p++;
        } else if (*p++ != *u++) {
            return 0;
        }
    }
    return *u == '\0';
}

/* Every API reply and every error (static files add their own, static_files.c):
 * JSON must not be sniffed as HTML, and no proxy or browser may keep a copy
 * (participant state, admin data). */
static void common_headers(struct MHD_Response *resp)
{
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    if (!MHD_get_response_header(resp, "Cache-Control"))
        MHD_add_response_header(resp, "Cache-Control", "no-store");
    /* No X-Frame-Options: MTurk shows the page in an iframe. */
}

static enum MHD_Result queue(Request *r, unsigned status, struct MHD_Response *resp)
{
    if (!resp)
        return MHD_NO;
    common_headers(resp);
    if (r->srv->deadlines) {
        /* An idle keep-alive connection ends at the request deadline (or the
         * idle timeout); say so, so that clients close it first instead of
         * racing the close. */
        const Config *cfg = r->srv->cfg;
        int idle = cfg->listen_request_timeout_s < cfg->listen_timeout_s ? cfg->listen_request_timeout_s
                                                                          : cfg->listen_timeout_s;
        char ka[32];
        snprintf(ka, sizeof ka, "timeout=%d", idle);
        MHD_add_response_header(resp, "Keep-Alive", ka);
    }
    enum MHD_Result ret = MHD_queue_response(r->conn, status, resp);
    MHD_destroy_response(resp);
    return ret;
}

enum MHD_Result http_reply_response(Request *r, unsigned status, struct MHD_Response *resp)
{
    return queue(r, status, resp);
}

enum MHD_Result http_reply_json(Request *r, unsigned status, json_t *body)
{
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    json_decref(body);
    if (!text)
        return MHD_NO;
    size_t len = strlen(text);
    text[len] = '\0';
    struct MHD_Response *resp = MHD_create_response_from_buffer(len, text, MHD_RESPMEM_MUST_FREE);
    if (!resp) {
        free(text);
        return MHD_NO;
    }
    MHD_add_response_header(resp, "Content-Type", "application/json");
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    return queue(r, status, resp);
}

/* The one error body, {"error": {"code", "message"}}, as a response whose
 * headers the caller may add to; NULL without memory. */
static struct MHD_Response *error_response(ErrCode code, const char *message)
{
    json_t *body = json_pack("{s:{s:s, s:s}}", "error", "code", err_name(code), "message",
                             message ? message : err_message(code));
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    json_decref(body);
    struct MHD_Response *resp =
        text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE) : NULL;
    if (!resp) {
        free(text);
        return NULL;
    }
    MHD_add_response_header(resp, "Content-Type", "application/json");
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    return resp;
}

/* Queues code's error with one extra header (name NULL: none). */
static enum MHD_Result reply_error_with(Request *r, ErrCode code, const char *message,
                                        const char *name, const char *value)
{
    if (code == ERR_INTERNAL) {
        LOG(LOG_ERROR, "%s %s: %s", r->method, r->url, message ? message : "internal error");
        message = NULL; /* details stay in the log */
    }
    struct MHD_Response *resp = error_response(code, message);
    if (resp && name)
        MHD_add_response_header(resp, name, value);
    return queue(r, (unsigned)err_status(code), resp);
}

enum MHD_Result http_reply_error(Request *r, ErrCode code, const char *message)
{
    if (code == ERR_UNAUTHORIZED)
        return reply_error_with(r, code, message, "WWW-Authenticate", "Bearer");
    return reply_error_with(r, code, message, NULL, NULL);
}

enum MHD_Result http_reply_internal(Request *r, char *err)
{
    enum MHD_Result ret = reply_error_with(r, ERR_INTERNAL, err, NULL, NULL);
    free(err);
    return ret;
}

enum MHD_Result http_reply_rate_limited(Request *r, int retry_s, const char *message)
{
    char retry[24];
    snprintf(retry, sizeof retry, "%d", retry_s);
    return reply_error_with(r, ERR_RATE_LIMITED, message, "Retry-After", retry);
}

enum MHD_Result http_reply_bytes(Request *r, unsigned status, const char *content_type,
                                 const char *data, size_t len, const char *filename)
{
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(len, (void *)data, MHD_RESPMEM_MUST_COPY);
    if (!resp)
        return MHD_NO;
    MHD_add_response_header(resp, "Content-Type", content_type);
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    if (filename) {
        char disp[256];
        snprintf(disp, sizeof disp, "attachment; filename=\"%s\"", filename);
        MHD_add_response_header(resp, "Content-Disposition", disp);
    }
    return queue(r, status, resp);
}

/* Whether a Content-Type is application/json exactly (any case), optionally
 * followed by parameters: "application/json; charset=utf-8" yes,
 * "application/jsonx" no. */
static int is_json_type(const char *ctype)
{
    if (strncasecmp(ctype, "application/json", 16) != 0)
        return 0;
    const char *p = ctype + 16;
    while (*p == ' ' || *p == '\t')
        p++;
    return *p == '\0' || *p == ';';
}

json_t *http_json_body(Request *r, enum MHD_Result *result)
{
    /* every body is JSON and says so: a form or a bare text/plain (which a
     * page on another site can post without asking) is refused, never parsed */
    const char *ctype = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "Content-Type");
    if (!ctype || !is_json_type(ctype)) {
        *result = http_reply_error(r, ERR_UNSUPPORTED_TYPE, NULL);
        return NULL;
    }
    json_error_t jerr;
    json_t *j = r->body_len ? json_loadb(r->body, r->body_len, JSON_REJECT_DUPLICATES, &jerr) : NULL;
    if (!j || !json_is_object(j)) {
        char msg[256];
        if (!r->body_len)
            snprintf(msg, sizeof msg, "the request body must be a JSON object (it is empty)");
        else if (!j)
            snprintf(msg, sizeof msg, "malformed JSON at line %d, column %d: %s", jerr.line,
                     jerr.column, jerr.text);
        else
            snprintf(msg, sizeof msg, "the request body must be a JSON object");
        json_decref(j);
        *result = http_reply_error(r, ERR_BAD_JSON, msg);
        return NULL;
    }
    return j;
}

void http_client_addr(Request *r, char out[64])
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(r->conn, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    const char *xff = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "X-Forwarded-For");
    client_addr_resolve(r->srv->cfg->trusted_proxies, ci ? ci->client_addr : NULL, xff, out, 64);
}

/* X-Forwarded-For from a peer that is not a trusted proxy is ignored
 * (client_addr.h); when that peer is the researcher's own proxy, every client
 * then counts as the proxy (session starts, admin lock-out): say so, once. */
static void warn_untrusted_forward(Request *r)
{
    static atomic_int warned;
    if (atomic_load(&warned) ||
        !MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "X-Forwarded-For"))
        return;
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(r->conn, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    if (!ci || proxy_list_contains(r->srv->cfg->trusted_proxies, ci->client_addr) ||
        atomic_exchange(&warned, 1))
        return;
    char peer[64];
    client_addr_resolve(NULL, ci->client_addr, NULL, peer, sizeof peer);
    LOG(LOG_WARN, "requests from %s carry X-Forwarded-For, but %s is not in"
        " listen.trusted_proxies: the header is ignored and every client behind it counts as %s"
        " (session starts per address, failed admin logins); if it is your reverse proxy, add it"
        " to listen.trusted_proxies", peer, peer, peer);
}

static enum MHD_Result dispatch(Request *r)
{
    warn_untrusted_forward(r);
    char allow[64] = "";
    int path_known = 0;
    for (const HttpRoute *rt = r->srv->routes; rt->handler; rt++) {
        char param[sizeof r->param], more[2][64] = {"", ""};
        if (!match(rt, r->url, param, sizeof param, more))
            continue;
        path_known = 1;
        int head_ok = !strcmp(rt->method, "GET") && !strcmp(r->method, "HEAD") &&
                      !(rt->flags & HTTP_ROUTE_NO_HEAD); /* MHD drops the body */
        if (strcmp(rt->method, r->method) && !head_ok) {
            if (!strstr(allow, rt->method)) {
                if (allow[0])
                    strncat(allow, ", ", sizeof allow - strlen(allow) - 1);
                strncat(allow, rt->method, sizeof allow - strlen(allow) - 1);
            }
            continue;
        }
        memcpy(r->param, param, sizeof param);
        memcpy(r->params, more, sizeof more);
        if (!r->srv->store && !(rt->flags & HTTP_ROUTE_OFFLINE))
            return http_reply_error(r, ERR_UNAVAILABLE, "this server only serves the perceptual space");
        if (rt->flags & HTTP_ROUTE_ADMIN) {
            /* The right token always passes: the lock-out refuses failures only,
             * so no one can lock the researcher out of their own dashboard. */
            const char *h = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "Authorization");
            if (!auth_bearer_ok(h, r->srv->admin_token)) {
                char addr[64];
                int retry = 0;
                http_client_addr(r, addr);
                if (access_admin_locked(r->srv->access, addr, &retry)) /* too many failures from here */
                    return http_reply_rate_limited(r, retry, "too many failed admin logins from this address");
                access_admin_failed(r->srv->access, addr, r->method, r->url,
                                    h ? "wrong token" : "no Authorization header");
                return http_reply_error(r, ERR_UNAUTHORIZED, NULL);
            }
        }
        return rt->handler(r);
    }
    if (path_known)
        return reply_error_with(r, ERR_METHOD, NULL, "Allow", allow);
    return http_reply_error(r, ERR_NOT_FOUND, NULL);
}

static void op_done(WriterOp *op, void *cls)
{
    (void)op;
    ReqState *st = cls;
    atomic_store(&st->op_done, 1);
    MHD_resume_connection(st->conn);
}

enum MHD_Result http_defer(Request *r, WriterOp *op, HttpFinish finish,
                           void (*release)(WriterOp *op))
{
    ReqState *st = r->state;
    st->op = op;
    st->finish = finish;
    st->release = release;
    if (!r->srv->writer) { /* no writer: one call, one transaction */
        store_writer_run_alone(r->srv->store, op);
        atomic_store(&st->op_done, 1);
        st->finished = 1;
        return finish(r, op);
    }
    op->done = op_done;
    op->done_cls = st;
    MHD_suspend_connection(r->conn); /* before submitting: done may come at once */
    store_writer_submit(r->srv->writer, op);
    return MHD_YES;
}

/* The request's headers in arrival order (key and value pointers into MHD's
 * read buffer, where it parsed them in place). */
typedef struct {
    const char *key[128], *value[128];
    int n, overflow, hosts;
} HeaderList;

static enum MHD_Result collect_header(void *cls, enum MHD_ValueKind kind, const char *key,
                                      const char *value)
{
    (void)kind;
    HeaderList *h = cls;
    if (!strcasecmp(key, "Host"))
        h->hosts++;
    if (h->n == 128) {
        h->overflow = 1;
        return MHD_NO;
    }
    h->key[h->n] = key;
    h->value[h->n++] = value ? value : "";
    return MHD_YES;
}

/* Whether a header value held a NUL byte. MHD 0.9.75 keeps C strings, so
 * "X: a<NUL>b" reads as "a". But it parses the lines in place: each value
 * ends where its line ended (CR LF or LF, both overwritten with NULs) and the
 * next header's name starts right after. A value whose end is anything else
 * was cut short by a NUL (or is a folded line, which RFC 9112 lets us refuse). */
static int header_nul(const HeaderList *h)
{
    for (int i = 0; i < h->n; i++) {
        const char *end = h->value[i] + strlen(h->value[i]);
        if (i + 1 < h->n) {
            if (h->key[i + 1] != end + 1 && !(h->key[i + 1] == end + 2 && end[1] == '\0'))
                return 1;
        } else if (end[1] != '\0') { /* the last line: CR LF or LF, then the empty line */
            return 1;
        }
    }
    return 0;
}

static enum MHD_Result access_cb(void *cls, struct MHD_Connection *conn, const char *url,
                                 const char *method, const char *version, const char *upload,
                                 size_t *upload_size, void **req_cls)
{
    const HttpSettings *hs = cls;
    ReqState *st = *req_cls;
    Request r = {.conn = conn, .app = hs->app, .srv = hs, .method = method, .url = url, .state = st};
    if (!st) { /* first call: headers only */
        st = calloc(1, sizeof *st);
        if (!st)
            return MHD_NO;
        st->conn = conn;
        r.state = st;
        *req_cls = st;
        HeaderList hl = {.n = 0};
        MHD_get_connection_values(conn, MHD_HEADER_KIND, collect_header, &hl);
        const char *why = NULL;
        if (strcmp(version, MHD_HTTP_VERSION_1_1) && strcmp(version, MHD_HTTP_VERSION_1_0))
            why = "unsupported HTTP version (HTTP/1.0 and HTTP/1.1 are)";
        else if (hl.overflow)
            why = "too many header fields";
        else if (header_nul(&hl))
            why = "a header field contains a NUL byte or is folded over lines";
        else if (!strcmp(version, MHD_HTTP_VERSION_1_1) && hl.hosts != 1)
            why = hl.hosts ? "more than one Host header" : "HTTP/1.1 requests need a Host header";
        if (why) {
            st->refused = 1;
            return http_reply_error(&r, ERR_BAD_REQUEST, why);
        }
        /* Two Content-Lengths, or one with chunked encoding, frame the body
         * ambiguously (request smuggling behind a proxy): refuse. */
        int n_cl = 0;
        MHD_get_connection_values(conn, MHD_HEADER_KIND, count_content_length, &n_cl);
        if (n_cl > 1 ||
            (n_cl && MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Transfer-Encoding"))) {
            st->refused = 1;
            return http_reply_error(&r, ERR_BAD_REQUEST,
                                    "conflicting Content-Length / Transfer-Encoding headers");
        }
        const char *cl = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Content-Length");
        if (cl && strtoull(cl, NULL, 10) > HTTP_MAX_BODY) {
            st->too_large = 1; /* refuse before reading it */
            return http_reply_error(&r, ERR_TOO_LARGE, NULL);
        }
        return MHD_YES;
    }
    if (st->refused) {
        *upload_size = 0;
        return MHD_YES;
    }
    if (st->op) { /* resumed: the deferred operation is done */
        if (st->finished || !atomic_load(&st->op_done))
            return MHD_YES;
        st->finished = 1;
        snprintf(r.param, sizeof r.param, "%s", st->op->token ? st->op->token : "");
        return st->finish(&r, st->op);
    }
    if (*upload_size) { /* a piece of the body */
        if (!st->too_large && st->len + *upload_size <= HTTP_MAX_BODY) {
            char *nb = realloc(st->body, st->len + *upload_size + 1);
            if (!nb)
                return MHD_NO;
            st->body = nb;
            memcpy(st->body + st->len, upload, *upload_size);
            st->len += *upload_size;
            st->body[st->len] = '\0';
        } else {
            st->too_large = 1; /* chunked and too long: drain, then 413 */
        }
        *upload_size = 0;
        return MHD_YES;
    }
    if (st->too_large)
        return http_reply_error(&r, ERR_TOO_LARGE, NULL);
    deadlines_request_in(conn); /* all of it is in: the clock stops */
    r.body = st->body ? st->body : "";
    r.body_len = st->len;
    return dispatch(&r);
}

static void completed_cb(void *cls, struct MHD_Connection *conn, void **req_cls,
                         enum MHD_RequestTerminationCode toe)
{
    const HttpSettings *hs = cls;
    (void)toe;
    if (hs->deadlines)
        deadlines_request_end(conn); /* the next request's clock starts now */
    ReqState *st = *req_cls;
    if (st) {
        if (st->op && st->release)
            st->release(st->op);
        free(st->body);
        free(st);
    }
    *req_cls = NULL;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

/* Percent-decoding of paths and query values, as MHD's default, except that an
 * encoded NUL becomes 0x01 instead of cutting the string short, so that
 * "/a.png%00.html" is refused (control character) rather than read as "/a.png". */
static size_t unescape_cb(void *cls, struct MHD_Connection *conn, char *s)
{
    (void)cls;
    (void)conn;
    char *w = s;
    for (const char *r = s; *r; r++) {
        int hi, lo;
        if (r[0] == '%' && r[1] && r[2] && (hi = hexval(r[1])) >= 0 && (lo = hexval(r[2])) >= 0) {
            int c = hi * 16 + lo;
            *w++ = (char)(c ? c : 0x01);
            r += 2;
        } else {
            *w++ = *r;
        }
    }
    *w = '\0';
    return (size_t)(w - s);
}

static void mhd_log(void *cls, const char *fmt, va_list ap)
{
    (void)cls;
    char line[512];
    vsnprintf(line, sizeof line, fmt, ap);
    size_t n = strlen(line);
    while (n && (line[n - 1] == '\n' || line[n - 1] == '\r'))
        line[--n] = '\0';
    LOG(LOG_WARN, "microhttpd: %s", line);
}

int http_listen(const Config *cfg, int *port, char **errmsg)
{
    struct sockaddr_storage ss;
    memset(&ss, 0, sizeof ss);
    struct sockaddr_in *v4 = (struct sockaddr_in *)&ss;
    struct sockaddr_in6 *v6 = (struct sockaddr_in6 *)&ss;
    socklen_t len;
    if (inet_pton(AF_INET, cfg->listen_address, &v4->sin_addr) == 1) {
        v4->sin_family = AF_INET;
        v4->sin_port = htons((uint16_t)cfg->listen_port);
        len = sizeof *v4;
    } else if (inet_pton(AF_INET6, cfg->listen_address, &v6->sin6_addr) == 1) {
        v6->sin6_family = AF_INET6;
        v6->sin6_port = htons((uint16_t)cfg->listen_port);
        len = sizeof *v6;
    } else {
        set_err(errmsg, "%s: listen.address: '%s' is not an IPv4 or IPv6 address", cfg->path,
                cfg->listen_address);
        return -1;
    }
    int fd = socket(ss.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
    int on = 1;
    if (fd < 0 || setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on) < 0 ||
        (ss.ss_family == AF_INET6 && setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &on, sizeof on) < 0) ||
        bind(fd, (struct sockaddr *)&ss, len) < 0 || listen(fd, SOMAXCONN) < 0) {
        int e = errno;
        set_err(errmsg, "%s: listen: cannot listen on %s port %d: %s%s", cfg->path,
                cfg->listen_address, cfg->listen_port, strerror(e),
                e == EADDRINUSE ? " (another server holds it: stop it or choose another listen.port)"
                : e == EACCES   ? " (ports below 1024 need privileges: use a higher listen.port)"
                                : "");
        if (fd >= 0)
            close(fd);
        return -1;
    }
    len = sizeof ss;
    *port = cfg->listen_port;
    if (getsockname(fd, (struct sockaddr *)&ss, &len) == 0)
        *port = ntohs(ss.ss_family == AF_INET6 ? v6->sin6_port : v4->sin_port);
    return fd;
}

struct MHD_Daemon *http_start_on(const HttpSettings *hs, int listen_fd, char **errmsg)
{
    const Config *cfg = hs->cfg;
    unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_ERROR_LOG | MHD_ALLOW_SUSPEND_RESUME |
                     MHD_USE_EPOLL;
    if (strchr(cfg->listen_address, ':'))
        flags |= MHD_USE_IPv6;
    /* Connections beyond the open-file limit would make accept(), and worse
     * SQLite's own files (WAL, backups), fail: keep 64 descriptors spare. */
    unsigned max_conn = (unsigned)cfg->listen_max_connections;
    struct rlimit rl;
    /* Raise the soft limit as far as the hard one allows (thousands of
     * participants, each a connection), then cap to what we got. */
    if (getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY &&
        rl.rlim_cur < (rlim_t)max_conn + 64) {
        rlim_t want = (rlim_t)max_conn + 64;
        rl.rlim_cur = rl.rlim_max == RLIM_INFINITY || rl.rlim_max > want ? want : rl.rlim_max;
        setrlimit(RLIMIT_NOFILE, &rl);
    }
    if (getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY) {
        rlim_t cap = rl.rlim_cur > 64 + 16 ? rl.rlim_cur - 64 : 16;
        if (max_conn > cap)
            max_conn = (unsigned)cap;
    }
    struct MHD_Daemon *d = MHD_start_daemon(
        flags, 0, NULL, NULL, access_cb, (void *)hs, MHD_OPTION_EXTERNAL_LOGGER, mhd_log, NULL,
        MHD_OPTION_LISTEN_SOCKET, listen_fd,
        MHD_OPTION_THREAD_POOL_SIZE, (unsigned)cfg->listen_threads,
        MHD_OPTION_NOTIFY_COMPLETED, completed_cb, (void *)hs,
        MHD_OPTION_NOTIFY_CONNECTION, hs->deadlines ? deadlines_notify : NULL, hs->deadlines,
        /* An idle (or slowloris) connection is closed after timeout_s. */
        MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)cfg->listen_timeout_s,
        MHD_OPTION_CONNECTION_LIMIT, max_conn,
        MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)cfg->listen_max_connections_per_ip,
        /* MHD clears the whole pool on every request, so each open connection
         * costs this much RSS; up to 32 KB it is malloc'ed (no mmap/munmap
         * per connection). API requests are a few KB of headers + 16 KB body. */
        MHD_OPTION_CONNECTION_MEMORY_LIMIT, (size_t)(16 * 1024), MHD_OPTION_UNESCAPE_CALLBACK,
        unescape_cb, NULL, MHD_OPTION_END);
    if (!d) {
        set_err(errmsg, "cannot start the HTTP daemon on %s:%d", cfg->listen_address,
                cfg->listen_port);
        close(listen_fd);
    }
    return d;
}

struct MHD_Daemon *http_start(const HttpSettings *hs, int *port, char **errmsg)
{
    int fd = http_listen(hs->cfg, port, errmsg);
    return fd < 0 ? NULL : http_start_on(hs, fd, errmsg);
}

void http_stop(struct MHD_Daemon *d)
{
    if (d)
        MHD_stop_daemon(d);
}
