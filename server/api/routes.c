/* routes.c: the one routing table of the HTTP API (server/README.md, HTTP API). */
#include "handlers.h"

/* The one routing table. The static row matches every path not under /api/;
 * the final row (NULL handler) is the 404. */
const HttpRoute api_routes[] = {
    {"POST", "/api/v1/sessions", handle_session_start, 0},
    /* GET serves the trial (assigns a triplet, starts the delay clock): a
     * HEAD must not, so it gets 405. */
    {"GET", "/api/v1/sessions/*/trial", handle_session_trial, HTTP_ROUTE_NO_HEAD},
    {"POST", "/api/v1/sessions/*/answer", handle_session_answer, 0},
    {"GET", "/api/v1/sessions/*/trials/*/images/*", handle_trial_image, 0},
    {"GET", "/api/v1/health", handle_health, 0},
    {"GET", "/api/v1/study", handle_study_info, 0},
    {"POST", "/api/v1/sessions/*/questions", handle_session_questions, 0},
    {"GET", "/api/v1/admin/status", handle_monitor_status, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/participants", handle_monitor_participants, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/convergence", handle_monitor_convergence, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/responses.csv", handle_admin_export_responses, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/responses.json", handle_export_responses_json, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/participants.csv", handle_export_participants, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/assignments.csv", handle_export_assignments, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/embedding.csv", handle_export_embedding, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/backup.db", handle_export_backup, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/imported.csv", handle_export_imported, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/questions.csv", handle_export_questions, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/prolific.csv", handle_export_prolific, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/batches", handle_admin_batches, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/embedding", handle_admin_embedding, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/sessions/*/trials/*", handle_admin_trial, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/figures/*", handle_admin_figure, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/space", handle_space, HTTP_ROUTE_OFFLINE},
    {"GET", "/api/v1/space/image", handle_space_image, HTTP_ROUTE_OFFLINE},
    {"GET", "/api/v1/space/brdf", handle_space_brdf, HTTP_ROUTE_OFFLINE},
    /* The matching study (§7.2): handlers_match.c. */
    {"POST", "/api/v1/match/sessions", handle_match_start, 0},
    {"GET", "/api/v1/match/sessions/*", handle_match_state, 0},
    {"POST", "/api/v1/match/sessions/*/intro", handle_match_intro, 0},
    {"POST", "/api/v1/match/sessions/*/ops", handle_match_ops, 0},
    {"POST", "/api/v1/match/sessions/*/finish", handle_match_finish, 0},
    {"POST", "/api/v1/match/sessions/*/rating", handle_match_rating, 0},
    {"GET", "/api/v1/admin/match/analysis", handle_match_analysis, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/match.json", handle_match_export_json, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/match_trials.csv", handle_match_export_trials, HTTP_ROUTE_ADMIN},
    {"GET", "/api/v1/admin/export/match_ops.csv", handle_match_export_ops, HTTP_ROUTE_ADMIN},
    {"GET", "/", handle_static, HTTP_ROUTE_PREFIX | HTTP_ROUTE_OFFLINE},
    {NULL, NULL, NULL, 0},
};

