/* handlers_admin.c: the admin endpoints (Bearer token checked by the router):
 * status, participants, and the responses CSV export. */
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

enum MHD_Result handle_admin_export_responses(Request *r)
{
    const char *c = MHD_lookup_connection_value(r->conn, MHD_GET_ARGUMENT_KIND, "cleaned");
    int cleaned = c && (!strcmp(c, "1") || !strcmp(c, "true") || !strcmp(c, "yes"));
    if (c && !cleaned && strcmp(c, "0") && strcmp(c, "false") && strcmp(c, "no"))
        return http_reply_error(r, ERR_BAD_REQUEST, "cleaned must be 1 or 0");
    char *csv = NULL, *err = NULL;
    size_t len = 0;
    if (store_export_csv(r->app->store, cleaned, &csv, &len, &err) < 0) {
        enum MHD_Result ret = http_reply_error(r, ERR_INTERNAL, err);
        free(err);
        return ret;
    }
    enum MHD_Result ret =
        http_reply_bytes(r, MHD_HTTP_OK, "text/csv; charset=utf-8", csv, len,
                         cleaned ? "responses-cleaned.csv" : "responses-raw.csv");
    free(csv);
    return ret;
}
