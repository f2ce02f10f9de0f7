/* handlers.h: every HTTP handler, by resource family (one handlers_*.c
 * each), for the route table (routes.c). A handler has three outcomes
 * (http.h): a success reply, a client error reply, or an internal error. */
#ifndef TRIAD_HANDLERS_H
#define TRIAD_HANDLERS_H

#include <jansson.h>

#include "app.h"
#include "http.h"

/* The routing table (routes.c): one row per endpoint, the static files
 * last, then the 404 row. */
extern const HttpRoute api_routes[];

/* Platform fields of a session start (handlers_session.c), shared by the
 * triplet and the matching study: worker_id (required),
 * assignment_id, hit_id, turk_submit_to, checked as for triplet studies; the
 * MTurk preview is refused; then the entry key and the per-address limit
 * (access.h), whose reservation the caller gives back with
 * access_session_release(r->app->access, buf->addr_key) unless a new session was created.
 * *in points into body and *buf. Returns 0, or -1 after queueing the error
 * reply (*ret). */
typedef struct {
    char submit[520];
    char ua[256];
    char ids[3][132]; /* worker, assignment and HIT id in the platform's form */
    char addr_key[64]; /* the start's reservation in the per-address limit (access.h) */
} SessionStartBuf;
int session_start_parse(Request *r, json_t *body, SessionStart *in, SessionStartBuf *buf,
                        enum MHD_Result *ret);
/* Whether t can be a session token (48 lowercase hex digits). */
int plausible_token(const char *t);

/* The participant side (handlers_session.c) and the pages (handlers_static.c). */
enum MHD_Result handle_session_start(Request *r);
enum MHD_Result handle_session_trial(Request *r);
enum MHD_Result handle_session_answer(Request *r);
enum MHD_Result handle_health(Request *r);
enum MHD_Result handle_admin_batches(Request *r);   /* handlers_adaptive.c */
enum MHD_Result handle_admin_embedding(Request *r); /* handlers_adaptive.c */
enum MHD_Result handle_static(Request *r);
/* Opaque stimulus images and the admin-side trial truth: handlers_wire.c. */
enum MHD_Result handle_trial_image(Request *r);
enum MHD_Result handle_admin_trial(Request *r);
/* Monitoring and exports: handlers_monitor.c, handlers_export.c. */
enum MHD_Result handle_admin_export_responses(Request *r);
enum MHD_Result handle_monitor_status(Request *r);
enum MHD_Result handle_monitor_participants(Request *r);
enum MHD_Result handle_monitor_convergence(Request *r);
enum MHD_Result handle_export_responses_json(Request *r);
enum MHD_Result handle_export_participants(Request *r);
enum MHD_Result handle_export_assignments(Request *r);
enum MHD_Result handle_export_embedding(Request *r);
enum MHD_Result handle_export_backup(Request *r);
enum MHD_Result handle_export_imported(Request *r);
/* The matching study: handlers_match.c. */
/* GET /api/v1/study when the server runs a matching study (handlers_study.c asks). */
enum MHD_Result handle_match_study_info(Request *r, const char *worker, const char *assignment);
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
/* A researcher's own study: handlers_study.c. */
enum MHD_Result handle_study_info(Request *r);
enum MHD_Result handle_session_questions(Request *r);
enum MHD_Result handle_export_questions(Request *r);
enum MHD_Result handle_export_prolific(Request *r);
/* handlers_figures.c: GET /api/v1/admin/figures/KIND.FMT */
enum MHD_Result handle_admin_figure(Request *r);
/* The perceptual space: handlers_space.c. */
enum MHD_Result handle_space(Request *r);
enum MHD_Result handle_space_image(Request *r);
enum MHD_Result handle_space_brdf(Request *r);

#endif
