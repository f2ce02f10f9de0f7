/* handlers_wire.c: the opaque stimulus images of a trial,
 * GET /api/v1/sessions/{s}/trials/{t}/images/{p}, and the admin-side truth of
 * a trial, GET /api/v1/admin/sessions/{s}/trials/{t}.
 *
 * The image URL names the session, the trial (its random public id) and the
 * position, never the stimulus, so a URL shows neither what is shown nor
 * whether it was shown before. The bytes are one of the stimulus's variants
 * (wire_images.h). Only a served trial's images exist: a client cannot
 * fetch a future trial's. Both endpoints only read. */
#include <stdlib.h>
#include <string.h>

#include "handlers.h"
#include "store_wire.h"
#include "wire_images.h"

/* Trial public ids are 16 hex digits (store_session.c). */
static int plausible_trial(const char *t)
{
    size_t n = strlen(t);
    if (n < 1 || n > 32)
        return 0;
    for (const char *p = t; *p; p++)
        if (!((*p >= '0' && *p <= '9') || (*p >= 'a' && *p <= 'f')))
            return 0;
    return 1;
}

static ErrCode lookup(Request *r, WireTrial *wt, char **err)
{
    if (!plausible_token(r->param))
        return ERR_UNKNOWN_SESSION;
    if (!plausible_trial(r->params[0]))
        return ERR_UNKNOWN_TRIAL;
    return store_wire_trial(r->app->store, r->param, r->params[0], wt, err);
}

enum MHD_Result handle_trial_image(Request *r)
{
    const char *pos = r->params[1];
    int hi = pos[0] && !strcmp(pos + 1, "@2x"); /* the double-resolution image (srcset) */
    if (!(pos[0] >= '0' && pos[0] <= '2' && (pos[1] == '\0' || hi)))
        return http_reply_error(r, ERR_NOT_FOUND, "image positions are 0, 1 and 2 (or 0@2x, 1@2x, 2@2x)");
    WireTrial wt;
    char *err = NULL;
    ErrCode code = lookup(r, &wt, &err);
    if (code != ERR_NONE) {
        enum MHD_Result ret = http_reply_error(r, code, err);
        free(err);
        return ret;
    }
    const WireImages *w = r->app->wire;
    if (!w) /* a matching study serves no triplet images */
        return http_reply_error(r, ERR_NOT_FOUND, NULL);
    int variants[3];
    wire_trial_variants(wire_images_variants(w), wt.salt, wt.trial, wt.shown, wt.orig_trial,
                        wt.orig_trial ? wt.orig_shown : NULL, variants);
    int p = pos[0] - '0';
    size_t len = 0;
    const char *type = NULL;
    const unsigned char *data = hi ? wire_images_get_2x(w, wt.shown[p], variants[p], &len, &type)
                                   : wire_images_get(w, wt.shown[p], variants[p], &len, &type);
    if (!data)
        return http_reply_error(r, ERR_INTERNAL, "a trial shows a stimulus that is not loaded");
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(len, (void *)data, MHD_RESPMEM_PERSISTENT);
    if (!resp)
        return MHD_NO;
    MHD_add_response_header(resp, "Content-Type", type);
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    MHD_add_response_header(resp, "Referrer-Policy", "no-referrer");
    /* The URL is this trial's alone: a private cache saves a reload's refetch
     * and can never show the bytes for another trial. */
    MHD_add_response_header(resp, "Cache-Control", "private, max-age=86400");
    enum MHD_Result ret = MHD_queue_response(r->conn, MHD_HTTP_OK, resp);
    MHD_destroy_response(resp);
    return ret;
}

enum MHD_Result handle_admin_trial(Request *r)
{
    WireTrial wt;
    char *err = NULL;
    ErrCode code = lookup(r, &wt, &err);
    if (code != ERR_NONE) {
        enum MHD_Result ret = http_reply_error(r, code, err);
        free(err);
        return ret;
    }
    const Config *cfg = r->app->cfg;
    json_t *ids = json_array();
    for (int k = 0; k < 3 && ids; k++) {
        int i = wt.shown[k];
        json_array_append_new(ids, json_string(i >= 0 && i < cfg->n_stimuli ? cfg->stimuli[i].id : ""));
    }
    json_t *body = json_pack("{s:s, s:s, s:o, s:o}", "trial_id", r->params[0], "kind", wt.kind,
                             "stimuli", ids, "repeat_of",
                             wt.orig_public[0] ? json_string(wt.orig_public) : json_null());
    return body ? http_reply_json(r, MHD_HTTP_OK, body) : http_reply_error(r, ERR_INTERNAL, "out of memory");
}
