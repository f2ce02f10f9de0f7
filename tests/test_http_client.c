/* test_http_client.c: the minimal HTTP/1.1 client against a scripted
 * loopback server: Content-Length and chunked bodies, keep-alive reuse, the
 * retry when the server has closed an idle connection, bad URLs. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>
#include <cmocka.h>

#include "http_client.h"

typedef struct {
    int lfd, port;
    int accepted;      /* connections accepted */
    char last_req[4096];
} Srv;

/* Reads one request (headers + Content-Length body) from fd; 0 or -1. */
static int read_req(int fd, char *out, size_t cap)
{
    size_t n = 0;
    for (;;) {
        ssize_t r = recv(fd, out + n, cap - 1 - n, 0);
        if (r <= 0)
            return -1;
        n += (size_t)r;
        out[n] = '\0';
        char *end = strstr(out, "\r\n\r\n");
        if (end) {
            char *cl = strstr(out, "Content-Length: ");
            size_t body = cl ? (size_t)atoi(cl + 16) : 0;
            if (n >= (size_t)(end + 4 - out) + body)
                return 0;
        }
    }
}

static void sendstr(int fd, const char *s)
{
    ssize_t w = send(fd, s, strlen(s), 0);
    (void)w;
}

/* Script: connection 1 serves two requests (length, then chunked), then
 * closes; connection 2 serves one request with Connection: close. */
static void *serve(void *arg)
{
    Srv *s = arg;
    char buf[4096];
    int fd = accept(s->lfd, NULL, NULL);
    s->accepted++;
    if (read_req(fd, buf, sizeof buf) == 0) {
        memcpy(s->last_req, buf, sizeof buf);
        sendstr(fd, "HTTP/1.1 201 Created\r\nContent-Type: application/json\r\nContent-Length: 11\r\n\r\n{\"ok\":true}");
    }
    if (read_req(fd, buf, sizeof buf) == 0)
        sendstr(fd, "HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n6\r\n world\r\n0\r\n\r\n");
    close(fd); /* idle close: the client's next request must retry */
    fd = accept(s->lfd, NULL, NULL);
    s->accepted++;
    if (read_req(fd, buf, sizeof buf) == 0)
        sendstr(fd, "HTTP/1.1 404 Not Found\r\nConnection: close\r\n\r\nnope");
    close(fd);
    return NULL;
}

static void round_trip(void **state)
{
    (void)state;
    Srv s = {0};
    s.lfd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {0};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(bind(s.lfd, (struct sockaddr *)&a, sizeof a), 0);
    assert_int_equal(listen(s.lfd, 4), 0);
    socklen_t al = sizeof a;
    getsockname(s.lfd, (struct sockaddr *)&a, &al);
    s.port = ntohs(a.sin_port);
    pthread_t th;
    pthread_create(&th, NULL, serve, &s);

    char url[64], *err = NULL;
    snprintf(url, sizeof url, "http://127.0.0.1:%d/base/", s.port);
    HttpClient *c = http_client_new(url, 5000, &err);
    assert_non_null(c);
    HttpResponse r;
    const char *body = "{\"worker_id\":\"w\"}";
    assert_int_equal(http_request(c, "POST", "/api/v1/sessions", "application/json", body, strlen(body),
                                  "Authorization: Bearer x\r\n", &r, &err), 0);
    assert_int_equal(r.status, 201);
    assert_string_equal(r.body, "{\"ok\":true}");
    assert_non_null(strstr(s.last_req, "POST /base/api/v1/sessions HTTP/1.1\r\n"));
    assert_non_null(strstr(s.last_req, "Authorization: Bearer x\r\n"));
    assert_non_null(strstr(s.last_req, "\r\n\r\n{\"worker_id\":\"w\"}"));
    http_response_clear(&r);
    assert_int_equal(http_request(c, "GET", "/x", NULL, NULL, 0, NULL, &r, &err), 0);
    assert_int_equal(r.status, 200);
    assert_string_equal(r.body, "hello world");
    assert_int_equal(r.len, 11);
    http_response_clear(&r);
    /* The server closed the kept-alive connection: retried on a new one. */
    assert_int_equal(http_request(c, "GET", "/y", NULL, NULL, 0, NULL, &r, &err), 0);
    assert_int_equal(r.status, 404);
    assert_string_equal(r.body, "nope");
    http_response_clear(&r);
    pthread_join(th, NULL);
    assert_int_equal(s.accepted, 2);
    /* Nobody listens any more. */
    close(s.lfd);
    assert_int_equal(http_request(c, "GET", "/z", NULL, NULL, 0, NULL, &r, &err), -1);
    assert_non_null(err);
    free(err);
    err = NULL;
    assert_int_equal(http_request(c, "GET", "no-slash", NULL, NULL, 0, NULL, &r, &err), -1);
    free(err);
    http_client_free(c);
}

static void bad_urls(void **state)
{
    (void)state;
    const char *bad[] = {"https://x", "ftp://x", "http://", "http://h:12ab/", NULL};
    for (int i = 0; bad[i]; i++) {
        char *err = NULL;
        assert_null(http_client_new(bad[i], 0, &err));
        assert_non_null(err);
        free(err);
    }
    HttpClient *c = http_client_new("http://localhost", 0, NULL);
    assert_non_null(c);
    http_client_free(c);
    http_client_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(round_trip),
        cmocka_unit_test(bad_urls),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
