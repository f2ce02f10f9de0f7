/* handlers_session.c: the participant endpoints (issue 2 §5):
 * POST /api/v1/sessions, GET /api/v1/sessions/{s}/trial,
 * POST /api/v1/sessions/{s}/answer, and the public GET /api/v1/health.
 * Input is checked here; the protocol decisions are in store_session.c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "access.h"
#include "http.h"
#include "log.h"
#include "protocol.h"
#include "util.h"

#define MTURK_PREVIEW "ASSIGNMENT_ID_NOT_AVAILABLE"

/* Platform ids: 1-128 characters of [A-Za-z0-9._:@-] (MTurk and Prolific ids
 * fit; nothing that needs quoting in a CSV or HTML). */
static int valid_platform_id(const char *s)
{
    size_t n = strlen(s);
    if (n < 1 || n > 128)
        return 0;
    for (const char *p = s; *p; p++)
        if (!((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
              strchr("._:@-", *p)))
            return 0;
    return 1;
}

static int valid_submit_url(const char *s)
{
    size_t n = strlen(s);
    if (n > 512 || (strncmp(s, "https://", 8) && strncmp(s, "http://", 7)))
        return 0;
    for (const unsigned char *p = (const unsigned char *)s; *p; p++)
        if (*p <= 0x20 || *p >= 0x7f || strchr("\"'<>\\`", *p))
            return 0;
    return 1;
}

/* An optional string field: absent, null or "" give NULL; a non-string is an error. */
static int opt_string(json_t *body, const char *key, const char **out)
{
    json_t *v = json_object_get(body, key);
    *out = NULL;
    if (!v || json_is_null(v))
        return 0;
    if (!json_is_string(v) || strlen(json_string_value(v)) != json_string_length(v))
        return -1;
    if (json_string_value(v)[0])
        *out = json_string_value(v);
    return 0;
}

enum MHD_Result handle_session_start(Request *r)
{
    enum MHD_Result ret;
    json_t *body = http_json_body(r, &ret), *reply = NULL;
    if (!body)
        return ret;
    char msg[160];
    const char *worker = NULL, *assignment = NULL, *hit = NULL, *submit = NULL, *platform = NULL;
    static const char *const keys[] = {"worker_id", "assignment_id", "hit_id", "turk_submit_to",
                                       "platform"};
    const char **vals[] = {&worker, &assignment, &hit, &submit, &platform};
    for (int i = 0; i < 5; i++)
        if (opt_string(body, keys[i], vals[i]) < 0) {
            snprintf(msg, sizeof msg, "%s must be a string", keys[i]);
            ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            goto cleanup;
        }
    if (assignment && !strcmp(assignment, MTURK_PREVIEW)) {
        ret = http_reply_error(r, ERR_PREVIEW, NULL);
        goto cleanup;
    }
    if (platform && strcmp(platform, "mturk") && strcmp(platform, "prolific") &&
        strcmp(platform, "kiosk") && strcmp(platform, "none")) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, "platform must be mturk, prolific, kiosk or none");
        goto cleanup;
    }
    if (!worker) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, "worker_id is required");
        goto cleanup;
    }
    char addr_key[64] = ""; /* issue 11: entry key, starts per address */
    if (access_session_gate(r, body, addr_key, &ret) < 0)
        goto cleanup;
    for (int i = 0; i < 3; i++)
        if (*vals[i] && !valid_platform_id(*vals[i])) {
            snprintf(msg, sizeof msg, "%s must be 1-128 characters of [A-Za-z0-9._:@-]", keys[i]);
            ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            access_session_release(r, addr_key);
            goto cleanup;
        }
    if (submit && !valid_submit_url(submit)) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, "turk_submit_to must be an http(s) URL");
        access_session_release(r, addr_key);
        goto cleanup;
    }
    char submit_buf[520];
    if (submit) { /* the page appends "/mturk/externalSubmit" */
        snprintf(submit_buf, sizeof submit_buf, "%s", submit);
        size_t n = strlen(submit_buf);
        while (n > 0 && submit_buf[n - 1] == '/')
            submit_buf[--n] = '\0';
        submit = submit_buf;
    }
    char ua[256] = "";
    const char *h = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "User-Agent");
    if (h) {
        size_t k = 0;
        for (const unsigned char *p = (const unsigned char *)h; *p && k + 1 < sizeof ua; p++)
            ua[k++] = (*p >= 0x20 && *p < 0x7f) ? (char)*p : '?';
        ua[k] = '\0';
    }
    SessionStart in = {worker, assignment, hit, submit, h ? ua : NULL, platform};
    char *err = NULL;
    ErrCode code = store_session_start(r->app->store, &in, now_ms(), &reply, &err);
    if (code != ERR_NONE || json_is_true(json_object_get(reply, "resumed")))
        access_session_release(r, addr_key); /* only new sessions count */
    if (code == ERR_NONE) {
        int resumed = json_is_true(json_object_get(reply, "resumed"));
        LOG(LOG_INFO, "session %s for worker %s", resumed ? "resumed" : "started", worker);
        ret = http_reply_json(r, resumed ? MHD_HTTP_OK : MHD_HTTP_CREATED, reply);
        reply = NULL;
    } else {
        ret = http_reply_error(r, code, err);
    }
    free(err);
cleanup:
    json_decref(body);
    json_decref(reply);
    return ret;
}

/* Session tokens are 48 hex digits; anything else cannot be one. */
static int plausible_token(const char *t)
{
    size_t n = strlen(t);
    if (n != 48)
        return 0;
    for (const char *p = t; *p; p++)
        if (!((*p >= '0' && *p <= '9') || (*p >= 'a' && *p <= 'f')))
            return 0;
    return 1;
}

enum MHD_Result handle_session_trial(Request *r)
{
    if (!plausible_token(r->param))
        return http_reply_error(r, ERR_UNKNOWN_SESSION, NULL);
    json_t *reply = NULL;
    char *err = NULL;
    ErrCode code = store_session_trial(r->app->store, r->param, now_ms(), &reply, &err);
    enum MHD_Result ret =
        code == ERR_NONE ? http_reply_json(r, MHD_HTTP_OK, reply) : http_reply_error(r, code, err);
    free(err);
    return ret;
}

enum MHD_Result handle_session_answer(Request *r)
{
    if (!plausible_token(r->param))
        return http_reply_error(r, ERR_UNKNOWN_SESSION, NULL);
    enum MHD_Result ret;
    json_t *body = http_json_body(r, &ret), *reply = NULL;
    if (!body)
        return ret;
    json_t *tid = json_object_get(body, "trial_id"), *pair = json_object_get(body, "pair");
    json_t *rt = json_object_get(body, "rt_ms");
    json_t *p0 = json_array_get(pair, 0), *p1 = json_array_get(pair, 1);
    if (!json_is_string(tid) || json_string_length(tid) == 0 || json_string_length(tid) > 64) {
        ret = http_reply_error(r, ERR_BAD_REQUEST, "trial_id must be the trial's id (a string)");
        goto cleanup;
    }
    if (!json_is_array(pair) || json_array_size(pair) != 2 || !json_is_integer(p0) ||
        !json_is_integer(p1) ||
        protocol_check_pair((long)json_integer_value(p0), (long)json_integer_value(p1)) < 0) {
        ret = http_reply_error(r, ERR_BAD_REQUEST,
                               "pair must be two distinct positions 0-2, e.g. [0, 2]");
        goto cleanup;
    }
    double rt_ms = json_is_number(rt) ? json_number_value(rt) : -1;
    if (!(rt_ms >= 1 && rt_ms <= 86400000.0)) { /* 0 is no human's time (issue 11) */
        ret = http_reply_error(r, ERR_BAD_REQUEST,
                               "rt_ms must be the response time in milliseconds (1 to 86400000)");
        goto cleanup;
    }
    int completed = 0;
    char *err = NULL;
    ErrCode code = store_session_answer(
        r->app->store, r->param, json_string_value(tid), (int)json_integer_value(p0),
        (int)json_integer_value(p1), (int64_t)llround(rt_ms), now_ms(), &reply, &completed, &err);
    if (code == ERR_NONE) {
        if (completed)
            scheduler_notify(r->app->scheduler); /* never waits for the next batch */
        ret = http_reply_json(r, MHD_HTTP_OK, reply);
        reply = NULL;
    } else {
        ret = http_reply_error(r, code, err);
    }
    free(err);
cleanup:
    json_decref(body);
    json_decref(reply);
    return ret;
}

enum MHD_Result handle_health(Request *r)
{
    int ok = store_ping(r->app->store) == 0;
    if (!ok)
        return http_reply_error(r, ERR_UNAVAILABLE, "the database does not answer");
    return http_reply_json(r, MHD_HTTP_OK,
                           json_pack("{s:s, s:s, s:I}", "status", "ok", "database", "ok",
                                     "uptime_s", (json_int_t)((now_ms() - r->app->started_at) / 1000)));
}
