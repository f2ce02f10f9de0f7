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

/* Bodies above this are refused with 413 (API bodies are a few hundred bytes). */
#define HTTP_MAX_BODY 16384

/* What handlers share; all borrowed from cmd_serve. */
typedef struct {
    const Config *cfg;
    Store *store;
    Scheduler *scheduler;
    const char *admin_token; /* from the environment */
    const char *static_root; /* realpath of cfg->static_dir */
    const char *study_root;  /* realpath of cfg->stimuli_dir, served at /study/; NULL if none */
    int64_t started_at;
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
} Request;

typedef enum MHD_Result (*Handler)(Request *r);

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
