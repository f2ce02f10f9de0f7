/* handlers_monitor.c: the admin monitoring endpoints (Bearer token checked
 * by the router): status with progress and ETA, convergence, participants
 * with reasons. Shapes: server/README.md, "Admin endpoints". */
#include <stdlib.h>

#include "config_ready.h"
#include "handlers.h"
#include "monitor.h"
#include "util.h"

enum MHD_Result handle_monitor_status(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    int64_t now = now_ms();
    if (monitor_status_json(r->app->store, now, &out, &err) < 0)
        return http_reply_internal(r, err);
    char started[32], at[32];
    format_iso_ms(r->app->started_at, started);
    format_iso_ms(now, at);
    json_object_set_new(out, "kind", json_string(r->app->cfg->kind)); /* the dashboard's panels */
    json_object_set_new(out, "server",
                        json_pack("{s:s, s:s, s:I}", "time", at, "started_at", started, "uptime_s",
                                  (json_int_t)((now - r->app->started_at) / 1000)));
    /* What real participants still need (config_ready.h), for as long as it holds. */
    json_t *nr = json_array();
    char **missing = NULL;
    int n = config_not_ready(r->app->cfg, &missing);
    for (int i = 0; i < n; i++) {
        json_array_append_new(nr, json_string(missing[i]));
        free(missing[i]);
    }
    free(missing);
    json_object_set_new(out, "not_ready", nr);
    return http_reply_json(r, MHD_HTTP_OK, out);
}

enum MHD_Result handle_monitor_convergence(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    if (monitor_convergence_json(r->app->store, &out, &err) < 0)
        return http_reply_internal(r, err);
    return http_reply_json(r, MHD_HTTP_OK, out);
}

enum MHD_Result handle_monitor_participants(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    if (monitor_participants_json(r->app->store, now_ms(), &out, &err) < 0)
        return http_reply_internal(r, err);
    return http_reply_json(r, MHD_HTTP_OK, out);
}
