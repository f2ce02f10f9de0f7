/* http_client.h: a minimal HTTP/1.1 client for `triad simulate` and tests:
 * plain TCP (no TLS), one keep-alive connection per client, Content-Length
 * and chunked bodies.  No libcurl.
 *
 * A client is used by one thread at a time; make one per thread.
 */
#ifndef TRIAD_HTTP_CLIENT_H
#define TRIAD_HTTP_CLIENT_H

#include <stddef.h>

typedef struct HttpClient HttpClient;

typedef struct {
    int status;  /* HTTP status code */
    char *body;  /* NUL-terminated body (malloc'ed, the caller's; free with http_response_clear) */
    size_t len;  /* body length without the NUL */
} HttpResponse;

/* Parses base_url "http://host[:port][/prefix]" (port 80 by default; a
 * trailing slash is dropped) and returns a client that connects lazily.
 * timeout_ms bounds every read and write (0: 30 s).  NULL with *errmsg
 * (caller frees) on a bad URL or no memory. */
HttpClient *http_client_new(const char *base_url, int timeout_ms, char **errmsg);

/* Closes the connection and frees c; NULL is fine. */
void http_client_free(HttpClient *c);

/* Sends method path (appended to the URL's prefix; must start with '/')
 * with an optional body (borrowed; body_len bytes; content_type may be NULL
 * when there is no body) and extra_headers (borrowed, each line ending in
 * "\r\n", or NULL), and reads the reply into *resp (the caller's; cleared
 * first).  A request on a kept-alive connection the server has closed is
 * retried once on a new connection.  Returns 0 when a reply was read (any
 * status), -1 with *errmsg on a connection or protocol error. */
int http_request(HttpClient *c, const char *method, const char *path, const char *content_type,
                 const char *body, size_t body_len, const char *extra_headers,
                 HttpResponse *resp, char **errmsg);

/* Frees resp->body and zeroes *resp. */
void http_response_clear(HttpResponse *resp);

#endif
