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

#include "config.h"
#include "errors.h"
#include "scheduler.h"
#include "store.h"
#include "store_writer.h"
#include "http_deadline.h"

/* Bodies above this are refused with 413 (API bodies are a few hundred bytes). */
#define HTTP_MAX_BODY 16384

/* What handlers share; all borrowed from cmd_serve. */
typedef struct {
    const Config *cfg;
    Store *store;
    Scheduler *scheduler;
    StoreWriter *writer;     /* group commit of participant calls; NULL = call the store directly */
    Deadlines *deadlines;    /* per-request deadlines; NULL = only MHD's idle timeout */
    const char *admin_token; /* from the environment */
    const char *static_root; /* realpath of cfg->static_dir */
    const char *study_root;  /* realpath of cfg->stimuli_dir, served at /study/; NULL if none */
    int64_t started_at;
    struct MatchApp *match;  /* kind "matching" (issue 10, match_app.h), else NULL */
    const struct WireImages *wire; /* the stimuli as served (wire_images.h) */
    struct Access *access;         /* entry key and rate limits (access.h); NULL = none */
    struct SpaceLive *space; /* the perceptual space (server/space_live.h); may be NULL */
} App;

typedef struct {
    struct MHD_Connection *conn;
    App *app;
    const char *method;
    const char *url;
    const char *body; /* NUL-terminated; body_len bytes */
    size_t body_len;
    char param[160];  /* the '*' segment of the route, e.g. the session token */
    char params[2][64]; /* further '*' segments, in order (e.g. trial id, image position) */
    void *state;      /* http.c's per-request state */
} Request;

typedef enum MHD_Result (*Handler)(Request *r);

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

/* Queues len bytes of data (copied) with a content type and optional
 * Content-Disposition filename. */
enum MHD_Result http_reply_bytes(Request *r, unsigned status, const char *content_type,
                                 const char *data, size_t len, const char *filename);

/* Queues resp (destroyed here) with the common headers; for replies the
 * helpers above do not cover (own Cache-Control, a file descriptor). */
enum MHD_Result http_reply_response(Request *r, unsigned status, struct MHD_Response *resp);

/* The request's body as a JSON object, or NULL after queueing the error reply
 * (*result gets the queueing result). */
json_t *http_json_body(Request *r, enum MHD_Result *result);

/* The client's address as text, into out[64]: the TCP peer, or the client it
 * forwards for when the peer is in listen.trusted_proxies (client_addr.h). */
void http_client_addr(Request *r, char out[64]);

/* Starts the daemon on cfg's address and port with app (borrowed). Writes the
 * bound port to *port. Returns the daemon, or NULL with *errmsg set. */
struct MHD_Daemon *http_start(App *app, int *port, char **errmsg);

/* Stops it; NULL is fine. */
void http_stop(struct MHD_Daemon *d);

/* Platform fields of a session start (handlers_session.c), shared by the
 * triplet and the matching study (issue 10): worker_id (required),
 * assignment_id, hit_id, turk_submit_to, checked as for triplet studies; the
 * MTurk preview is refused; then the entry key and the per-address limit
 * (access.h), whose reservation the caller gives back with
 * access_session_release(r, buf->addr_key) unless a new session was created.
 * *in points into body and *buf. Returns 0, or -1 after queueing the error
 * reply (*ret). */
typedef struct {
    char submit[520];
    char ua[256];
    char addr_key[64]; /* the start's reservation in the per-address limit (access.h) */
} SessionStartBuf;
int session_start_parse(Request *r, json_t *body, SessionStart *in, SessionStartBuf *buf,
                        enum MHD_Result *ret);
/* Whether t can be a session token (48 lowercase hex digits). */
int plausible_token(const char *t);

/* Handlers (handlers_session.c, handlers_admin.c, static_files.c). */
enum MHD_Result handle_session_start(Request *r);
enum MHD_Result handle_session_trial(Request *r);
enum MHD_Result handle_session_answer(Request *r);
enum MHD_Result handle_health(Request *r);
enum MHD_Result handle_admin_status(Request *r);
enum MHD_Result handle_admin_participants(Request *r);
enum MHD_Result handle_admin_export_responses(Request *r);
enum MHD_Result handle_admin_batches(Request *r);   /* handlers_adaptive.c */
enum MHD_Result handle_admin_embedding(Request *r); /* handlers_adaptive.c */
enum MHD_Result handle_static(Request *r);
/* Opaque stimulus images and the admin-side trial truth (issue 11): handlers_wire.c. */
enum MHD_Result handle_trial_image(Request *r);
enum MHD_Result handle_admin_trial(Request *r);
/* Monitoring and exports (issue 5): handlers_monitor.c, handlers_export.c.
 * status and participants extend handle_admin_status/_participants. */
enum MHD_Result handle_monitor_status(Request *r);
enum MHD_Result handle_monitor_participants(Request *r);
enum MHD_Result handle_monitor_convergence(Request *r);
enum MHD_Result handle_export_responses_json(Request *r);
enum MHD_Result handle_export_participants(Request *r);
enum MHD_Result handle_export_assignments(Request *r);
enum MHD_Result handle_export_embedding(Request *r);
enum MHD_Result handle_export_backup(Request *r);
enum MHD_Result handle_export_imported(Request *r);
/* The matching study (issue 10): handlers_match.c. */
enum MHD_Result handle_match_start(Request *r);
enum MHD_Result handle_match_state(Request *r);
enum MHD_Result handle_match_intro(Request *r);
enum MHD_Result handle_match_ops(Request *r);
enum MHD_Result handle_match_finish(Request *r);
enum MHD_Result handle_match_rating(Request *r);
enum MHD_Result handle_match_analysis(Request *r);
enum MHD_Result handle_match_export_json(Request *r);
enum MHD_Result handle_match_export_trials(Request *r);
enum MHD_Result handle_match_export_ops(Request *r);
/* A researcher's own study (issue 12): handlers_study.c. */
enum MHD_Result handle_study_info(Request *r);
enum MHD_Result handle_session_questions(Request *r);
enum MHD_Result handle_export_questions(Request *r);
enum MHD_Result handle_export_prolific(Request *r);
/* handlers_figures.c (issue 13): GET /api/v1/admin/figures/KIND.FMT */
enum MHD_Result handle_admin_figure(Request *r);
/* The perceptual space (issue 9): handlers_space.c. */
enum MHD_Result handle_space(Request *r);
enum MHD_Result handle_space_image(Request *r);
enum MHD_Result handle_space_brdf(Request *r);

#endif
