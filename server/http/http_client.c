/* http_client.c: minimal keep-alive HTTP/1.1 client over TCP (see http_client.h). */
#include "http_client.h"

#include <errno.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/types.h>
#include <unistd.h>

#include "xstr.h"

#define MAX_HEADER_LINE 8192
#define MAX_BODY (256u << 20)

struct HttpClient {
    char host[256];
    char port[8];
    char prefix[512];
    int timeout_ms;
    int fd;          /* -1 when not connected */
    char buf[16384]; /* read buffer: unread bytes are buf[rpos..rend) */
    size_t rpos, rend;
};

HttpClient *http_client_new(const char *base_url, int timeout_ms, char **errmsg)
{
    if (!base_url || strncmp(base_url, "http://", 7) != 0) {
        set_err(errmsg, "URL '%s': only http://host[:port][/prefix] is supported", base_url ? base_url : "");
        return NULL;
    }
    HttpClient *c = calloc(1, sizeof *c);
    if (!c) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    c->fd = -1;
    c->timeout_ms = timeout_ms > 0 ? timeout_ms : 30000;
    const char *h = base_url + 7, *slash = strchr(h, '/');
    size_t hl = slash ? (size_t)(slash - h) : strlen(h);
    const char *colon = memchr(h, ':', hl);
    size_t namel = colon ? (size_t)(colon - h) : hl;
    size_t portl = colon ? hl - namel - 1 : 0;
    if (namel == 0 || namel >= sizeof c->host || portl >= sizeof c->port ||
        (slash && strlen(slash) >= sizeof c->prefix)) {
        set_err(errmsg, "URL '%s': bad host or port", base_url);
        free(c);
        return NULL;
    }
    memcpy(c->host, h, namel);
    if (colon) {
        memcpy(c->port, colon + 1, portl);
        for (size_t i = 0; i < portl; i++)
            if (c->port[i] < '0' || c->port[i] > '9') {
                set_err(errmsg, "URL '%s': bad port", base_url);
                free(c);
                return NULL;
            }
    } else {
        strcpy(c->port, "80");
    }
    if (slash) {
        strcpy(c->prefix, slash);
        size_t pl = strlen(c->prefix);
        while (pl > 0 && c->prefix[pl - 1] == '/')
            c->prefix[--pl] = '\0';
    }
    return c;
}

static void disconnect(HttpClient *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    c->rpos = c->rend = 0;
}

void http_client_free(HttpClient *c)
{
    if (!c)
        return;
    disconnect(c);
    free(c);
}

void http_response_clear(HttpResponse *resp)
{
    free(resp->body);
    memset(resp, 0, sizeof *resp);
}

static int do_connect(HttpClient *c, char **errmsg)
{
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    int gai = getaddrinfo(c->host, c->port, &hints, &res);
    if (gai != 0) {
        set_err(errmsg, "cannot resolve %s: %s", c->host, gai_strerror(gai));
        return -1;
    }
    int fd = -1, err = 0;
    for (struct addrinfo *a = res; a; a = a->ai_next) {
        fd = socket(a->ai_family, a->ai_socktype, a->ai_protocol);
        if (fd < 0) {
            err = errno;
            continue;
        }
        struct timeval tv = {c->timeout_ms / 1000, (c->timeout_ms % 1000) * 1000};
        setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        int one = 1;
        setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        if (connect(fd, a->ai_addr, a->ai_addrlen) == 0)
            break;
        err = errno;
        close(fd);
        fd = -1;
    }
    freeaddrinfo(res);
    if (fd < 0) {
        set_err(errmsg, "cannot connect to %s:%s: %s", c->host, c->port, strerror(err));
        return -1;
    }
    c->fd = fd;
    c->rpos = c->rend = 0;
    return 0;
}

static int send_all(int fd, const char *p, size_t n)
{
    while (n > 0) {
        ssize_t w = send(fd, p, n, MSG_NOSIGNAL);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return -1;
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

/* Refills the read buffer.  Returns bytes read, 0 at EOF, -1 on error. */
static ssize_t fill(HttpClient *c)
{
    if (c->rpos == c->rend)
        c->rpos = c->rend = 0;
    if (c->rend == sizeof c->buf) {
        memmove(c->buf, c->buf + c->rpos, c->rend - c->rpos);
        c->rend -= c->rpos;
        c->rpos = 0;
    }
    for (;;) {
        ssize_t r = recv(c->fd, c->buf + c->rend, sizeof c->buf - c->rend, 0);
        if (r < 0 && errno == EINTR)
            continue;
        if (r > 0)
            c->rend += (size_t)r;
        return r;
    }
}

/* Reads one line (without CRLF) into line[cap].  0 ok, -1 error/EOF. */
static int read_line(HttpClient *c, char *line, size_t cap)
{
    size_t n = 0;
    for (;;) {
        while (c->rpos < c->rend) {
            char ch = c->buf[c->rpos++];
            if (ch == '\n') {
                if (n > 0 && line[n - 1] == '\r')
                    n--;
                line[n] = '\0';
                return 0;
            }
            if (n + 1 >= cap)
                return -1;
            line[n++] = ch;
        }
        if (fill(c) <= 0)
            return -1;
    }
}

/* Appends exactly n body bytes (or, with n = SIZE_MAX, everything to EOF). */
static int read_body(HttpClient *c, char **body, size_t *len, size_t *cap, size_t n)
{
    size_t want = n;
    while (want > 0) {
        if (c->rpos == c->rend) {
            ssize_t r = fill(c);
            if (r == 0 && n == SIZE_MAX)
                return 0;
            if (r <= 0)
                return -1;
        }
        size_t take = c->rend - c->rpos;
        if (n != SIZE_MAX && take > want)
            take = want;
        if (*len + take + 1 > *cap) {
            size_t nc = *cap ? *cap : 4096;
            while (nc < *len + take + 1)
                nc *= 2;
            if (nc > MAX_BODY)
                return -1;
            char *nb = realloc(*body, nc);
            if (!nb)
                return -1;
            *body = nb;
            *cap = nc;
        }
        memcpy(*body + *len, c->buf + c->rpos, take);
        *len += take;
        c->rpos += take;
        if (n != SIZE_MAX)
            want -= take;
    }
    return 0;
}

/* Reads a whole reply.  *got_any tells whether a byte arrived (for retry). */
static int read_reply(HttpClient *c, const char *method, HttpResponse *resp, int *got_any,
                      char **errmsg)
{
    char line[MAX_HEADER_LINE];
    *got_any = 0;
    if (c->rpos == c->rend && fill(c) <= 0) {
        set_err(errmsg, "connection closed before the reply");
        return -1;
    }
    *got_any = 1;
    int status = 0;
    do { /* skip 1xx interim replies */
        if (read_line(c, line, sizeof line) < 0 || sscanf(line, "HTTP/1.%*d %d", &status) != 1) {
            set_err(errmsg, "malformed status line");
            return -1;
        }
        long long clen = -1;
        int chunked = 0, close_after = 0;
        for (;;) {
            if (read_line(c, line, sizeof line) < 0) {
                set_err(errmsg, "truncated headers");
                return -1;
            }
            if (!line[0])
                break;
            char *colon = strchr(line, ':');
            if (!colon)
                continue;
            *colon = '\0';
            char *v = colon + 1;
            while (*v == ' ' || *v == '\t')
                v++;
            if (!strcasecmp(line, "Content-Length"))
                clen = atoll(v);
            else if (!strcasecmp(line, "Transfer-Encoding") && strstr(v, "chunked"))
                chunked = 1;
            else if (!strcasecmp(line, "Connection") && !strncasecmp(v, "close", 5))
                close_after = 1;
        }
        if (status >= 100 && status < 200)
            continue;
        size_t cap = 0;
        resp->status = status;
        int nobody = !strcmp(method, "HEAD") || status == 204 || status == 304;
        int rc = 0;
        if (nobody) {
            /* nothing */
        } else if (chunked) {
            for (;;) {
                if (read_line(c, line, sizeof line) < 0) {
                    rc = -1;
                    break;
                }
                size_t sz = (size_t)strtoull(line, NULL, 16);
                if (sz == 0) {
                    while (read_line(c, line, sizeof line) == 0 && line[0])
                        ; /* trailers */
                    break;
                }
                if (read_body(c, &resp->body, &resp->len, &cap, sz) < 0 ||
                    read_line(c, line, sizeof line) < 0) {
                    rc = -1;
                    break;
                }
            }
        } else if (clen >= 0) {
            rc = read_body(c, &resp->body, &resp->len, &cap, (size_t)clen);
        } else {
            rc = read_body(c, &resp->body, &resp->len, &cap, SIZE_MAX);
            close_after = 1;
        }
        if (rc < 0) {
            set_err(errmsg, "truncated or oversized body");
            return -1;
        }
        if (!resp->body) {
            resp->body = malloc(1);
            if (!resp->body) {
                set_err(errmsg, "out of memory");
                return -1;
            }
        }
        resp->body[resp->len] = '\0';
        if (close_after)
            disconnect(c);
        return 0;
    } while (1);
}

int http_request(HttpClient *c, const char *method, const char *path, const char *content_type,
                 const char *body, size_t body_len, const char *extra_headers,
                 HttpResponse *resp, char **errmsg)
{
    memset(resp, 0, sizeof *resp);
    if (!path || path[0] != '/') {
        set_err(errmsg, "request path must start with '/'");
        return -1;
    }
    const char *fmt = "%s %s%s HTTP/1.1\r\nHost: %s:%s\r\nUser-Agent: triad-simulate\r\n"
                      "Accept: application/json\r\n%s%s%s%s";
    const char *ct0 = content_type ? "Content-Type: " : "", *ct1 = content_type ? content_type : "",
               *ct2 = content_type ? "\r\n" : "", *xh = extra_headers ? extra_headers : "";
    int hn = snprintf(NULL, 0, fmt, method, c->prefix, path, c->host, c->port, ct0, ct1, ct2, xh);
    char *full = hn < 0 ? NULL : malloc((size_t)hn + 64 + body_len);
    if (!full) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    snprintf(full, (size_t)hn + 1, fmt, method, c->prefix, path, c->host, c->port, ct0, ct1, ct2, xh);
    size_t hl = (size_t)hn;
    int k = snprintf(full + hl, 64, "Content-Length: %zu\r\n\r\n", body_len);
    size_t total = hl + (size_t)k;
    if (body_len)
        memcpy(full + total, body, body_len);
    total += body_len;
    int rc = -1;
    for (int attempt = 0; attempt < 2; attempt++) {
        int reused = c->fd >= 0;
        if (!reused && do_connect(c, errmsg) < 0)
            break;
        int got_any = 0;
        char *err = NULL;
        if (send_all(c->fd, full, total) == 0 && read_reply(c, method, resp, &got_any, &err) == 0) {
            rc = 0;
            break;
        }
        disconnect(c);
        http_response_clear(resp);
        if (reused && !got_any) { /* the server had closed the idle connection */
            free(err);
            continue;
        }
        if (errmsg && !*errmsg)
            *errmsg = err ? err : xstrdup("send failed");
        else
            free(err);
        break;
    }
    free(full);
    return rc;
}
