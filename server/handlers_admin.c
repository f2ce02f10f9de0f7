/* handlers_admin.c: the admin endpoints (Bearer token checked by the router):
 * status and participants. The exports are handlers_export.c. */
#include <stdlib.h>
#include <string.h>

#include "http.h"
#include "util.h"

enum MHD_Result handle_admin_status(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    if (store_status_json(r->app->store, now_ms(), &out, &err) < 0) {
        enum MHD_Result ret = http_reply_error(r, ERR_INTERNAL, err);
        free(err);
        return ret;
    }
    char started[32];
    format_iso_ms(r->app->started_at, started);
    json_object_set_new(out, "server", json_pack("{s:s, s:I}", "started_at", started, "uptime_s",
                                                 (json_int_t)((now_ms() - r->app->started_at) / 1000)));
    return http_reply_json(r, MHD_HTTP_OK, out);
}

enum MHD_Result handle_admin_participants(Request *r)
{
    json_t *out = NULL;
    char *err = NULL;
    if (store_participants_json(r->app->store, &out, &err) < 0) {
        enum MHD_Result ret = http_reply_error(r, ERR_INTERNAL, err);
        free(err);
        return ret;
    }
    return http_reply_json(r, MHD_HTTP_OK, out);
}
