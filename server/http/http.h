/* http.h: the HTTP service (libmicrohttpd): one routing table, per-request
 * state, body size cap, and the reply helpers every handler uses.
 *
 * A handler runs once the whole request body has arrived. It has three
 * outcomes (Taler style): it queued a success reply; it queued a client
 * error reply; or an internal error happened, for which it queues a 500 via
 * http_reply_error(r, ERR_INTERNAL, ...). It returns the MHD_Result of the
 * queueing call.
 */
#ifndef TRIAD_HTTP_H
#define TRIAD_HTTP_H

#include <jansson.h>
#include <microhttpd.h>
#include <stddef.h>
#include <stdint.h>

#include "access.h"
#include "config.h"
#include "errors.h"
#include "http_deadline.h"
#include "store.h"
#include "store_writer.h"

/* Bodies above this are refused with 413 (API bodies are a few hundred bytes). */
#define HTTP_MAX_BODY 16384

struct App; /* what the handlers share (api/app.h); opaque here */
typedef struct HttpSettings HttpSettings;

typedef struct {
    struct MHD_Connection *conn;
    struct App *app;          /* the handlers' (HttpSettings.app) */
    const HttpSettings *srv;  /* the server's settings */
    const char *method;
    const char *url;
    const char *body; /* NUL-terminated; body_len bytes */
    size_t body_len;
    char param[160];  /* the '*' segment of the route, e.g. the session token */
    char params[2][64]; /* further '*' segments, in order (e.g. trial id, image position) */
    void *state;      /* http.c's per-request state */
} Request;

typedef enum MHD_Result (*Handler)(Request *r);

/* Route flags. HTTP_ROUTE_OFFLINE: served without a store too (`triad space
 * serve`); HTTP_ROUTE_NO_HEAD: a GET that a HEAD must not run. */
enum { HTTP_ROUTE_ADMIN = 1, HTTP_ROUTE_PREFIX = 2, HTTP_ROUTE_OFFLINE = 4, HTTP_ROUTE_NO_HEAD = 8 };

typedef struct {
    const char *method;  /* "GET", "POST"; "GET" rows also answer HEAD, unless HTTP_ROUTE_NO_HEAD */
    const char *pattern; /* '*' matches one non-empty path segment */
    Handler handler;
    int flags;
} HttpRoute;

/* What the daemon needs; borrowed, and must outlive http_stop. */
struct HttpSettings {
    const Config *cfg;        /* listen.*, trusted proxies */
    const HttpRoute *routes;  /* the routing table, ending in a NULL-handler row (the 404) */
    struct App *app;          /* handed to every handler as r->app */
    Store *store;             /* NULL: only HTTP_ROUTE_OFFLINE routes are served */
    StoreWriter *writer;      /* group commit for http_defer; NULL = call the store directly */
    Deadlines *deadlines;     /* per-request deadlines; NULL = only MHD's idle timeout */
    Access *access;           /* admin lock-out (access.h); NULL = none */
    const char *admin_token;  /* HTTP_ROUTE_ADMIN routes need it as a Bearer token */
};

/* Queues the reply of a deferred operation, once it is done (see http_defer). */
typedef enum MHD_Result (*HttpFinish)(Request *r, WriterOp *op);

/* Runs op through the app's store writer without holding an HTTP thread: the
 * connection is suspended, and once op is committed finish(r, op) queues the
 * reply (r then has the same method, url and param; body is gone). op and
 * what it points to become the request's: release(op) frees them when the
 * request ends. Without a writer (app->writer NULL) op runs at once, in its
 * own transaction. Returns what the handler returns. */
enum MHD_Result http_defer(Request *r, WriterOp *op, HttpFinish finish,
                           void (*release)(WriterOp *op));

/* Queues body (stolen: decref'ed here) as JSON with the given status. */
enum MHD_Result http_reply_json(Request *r, unsigned status, json_t *body);

/* Queues {"error": {"code", "message"}} with code's status; message NULL =
 * the table's default. ERR_INTERNAL logs message and sends the generic text. */
enum MHD_Result http_reply_error(Request *r, ErrCode code, const char *message);

/* http_reply_error(r, ERR_INTERNAL, err), then frees err (the caller's
 * errmsg from a failed call; NULL is fine). */
enum MHD_Result http_reply_internal(Request *r, char *err);

/* A 429 rate_limited error with Retry-After: retry_s. */
enum MHD_Result http_reply_rate_limited(Request *r, int retry_s, const char *message);

/* Queues len bytes of data (copied) with a content type and optional
 * Content-Disposition filename. */
enum MHD_Result http_reply_bytes(Request *r, unsigned status, const char *content_type,
                                 const char *data, size_t len, const char *filename);

/* Queues resp (destroyed here) with the common headers; for replies the
 * helpers above do not cover (own Cache-Control, a file descriptor). */
enum MHD_Result http_reply_response(Request *r, unsigned status, struct MHD_Response *resp);

/* The request's body as a JSON object sent as application/json (parameters
 * allowed; no Content-Type, or another, is 415 unsupported_media_type), or
 * NULL after queueing the error reply (*result gets the queueing result).
 * Every POST route reads its body through it, an empty one included. */
json_t *http_json_body(Request *r, enum MHD_Result *result);

/* The client's address as text, into out[64]: the TCP peer, or the client it
 * forwards for when the peer is in listen.trusted_proxies (client_addr.h). */
void http_client_addr(Request *r, char out[64]);

/* Binds and listens on cfg's listen.address and listen.port; writes the bound
 * port to *port. Returns the socket, or -1 with *errmsg set (naming the port
 * and why). `serve` calls it before it touches the database. */
int http_listen(const Config *cfg, int *port, char **errmsg);

/* Starts the daemon on listen_fd (from http_listen; the daemon owns it from
 * here on, also on failure); settings borrowed. Returns the daemon, or NULL
 * with *errmsg set. */
struct MHD_Daemon *http_start_on(const HttpSettings *settings, int listen_fd, char **errmsg);

/* http_listen, then http_start_on. */
struct MHD_Daemon *http_start(const HttpSettings *settings, int *port, char **errmsg);

/* Stops it; NULL is fine. */
void http_stop(struct MHD_Daemon *d);

#endif
