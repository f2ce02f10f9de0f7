/* handlers_session.c: the participant endpoints:
 * POST /api/v1/sessions, GET /api/v1/sessions/{s}/trial,
 * POST /api/v1/sessions/{s}/answer, and the public GET /api/v1/health.
 * Input is checked here; the protocol decisions are in store_session.c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "access.h"
#include "handlers.h"
#include "log.h"
#include "platform_id.h"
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

/* A participant call on its way through the store writer (http_defer): the
 * operation and everything its inputs point to. */
typedef struct {
    WriterOp op;        /* first member: a WriterOp * is a Call * */
    json_t *body;       /* the request body; op's strings point into it */
    char token[sizeof ((Request *)0)->param]; /* r->param, never truncated */
    SessionStartBuf buf;
} Call;

static Call *call_new(WriterOpKind kind, json_t *body)
{
    Call *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->op.kind = kind;
    c->body = body;
    return c;
}

static void call_release(WriterOp *op)
{
    Call *c = (Call *)op;
    json_decref(c->body);
    json_decref(op->reply);
    free(op->err);
    free(c);
}

static enum MHD_Result finish_start(Request *r, WriterOp *op)
{
    int resumed = op->code == ERR_NONE && json_is_true(json_object_get(op->reply, "resumed"));
    if (op->code != ERR_NONE || resumed) /* only new sessions count (access.h) */
        access_session_release(r->app->access, ((Call *)op)->buf.addr_key);
    if (op->code != ERR_NONE)
        return http_reply_error(r, op->code, op->err);
    LOG(LOG_INFO, "session %s for worker %s", resumed ? "resumed" : "started", op->start.worker_id);
    json_t *reply = op->reply;
    op->reply = NULL;
    return http_reply_json(r, resumed ? MHD_HTTP_OK : MHD_HTTP_CREATED, reply);
}

static enum MHD_Result finish_trial(Request *r, WriterOp *op)
{
    if (op->code != ERR_NONE)
        return http_reply_error(r, op->code, op->err);
    if (op->batch_completed)
        scheduler_notify(r->app->scheduler); /* never waits for the next batch */
    json_t *reply = op->reply;
    op->reply = NULL;
    return http_reply_json(r, MHD_HTTP_OK, reply);
}

/* The entry key and one start of the client's address (access.h); the
 * reservation's key goes to addr_key[64]. 0, or -1 after queueing the error
 * reply (*ret). */
static int session_gate(Request *r, json_t *body, char addr_key[64], enum MHD_Result *ret)
{
    Access *a = r->app->access;
    addr_key[0] = '\0';
    if (!a)
        return 0;
    json_t *k = json_object_get(body, "entry_key");
    const char *given = json_is_string(k) ? json_string_value(k) : "";
    if (!access_entry_key_ok(a, given)) {
        *ret = http_reply_error(r, ERR_ENTRY_KEY, given[0] ? "the entry key is wrong" : NULL);
        return -1;
    }
    char addr[64];
    http_client_addr(r, addr);
    access_addr_key(addr, addr_key);
    int retry = 0;
    if (access_session_reserve(a, addr_key, &retry) < 0) {
        char msg[160];
        snprintf(msg, sizeof msg, "too many sessions started from this address; try again in %d s",
                 retry);
        *ret = http_reply_rate_limited(r, retry, msg);
        addr_key[0] = '\0';
        return -1;
    }
    return 0;
}
int session_start_parse(Request *r, json_t *body, SessionStart *in, SessionStartBuf *buf,
                        enum MHD_Result *ret)
{
    char msg[160];
    const char *worker = NULL, *assignment = NULL, *hit = NULL, *submit = NULL, *platform = NULL;
    static const char *const keys[] = {"worker_id", "assignment_id", "hit_id", "turk_submit_to",
                                       "platform"};
    const char **vals[] = {&worker, &assignment, &hit, &submit, &platform};
    for (int i = 0; i < 5; i++)
        if (opt_string(body, keys[i], vals[i]) < 0) {
            snprintf(msg, sizeof msg, "%s must be a string", keys[i]);
            *ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            return -1;
        }
    if (assignment && !strcasecmp(assignment, MTURK_PREVIEW)) {
        *ret = http_reply_error(r, ERR_PREVIEW, NULL);
        return -1;
    }
    if (platform && strcmp(platform, "mturk") && strcmp(platform, "prolific") &&
        strcmp(platform, "kiosk") && strcmp(platform, "none")) {
        *ret = http_reply_error(r, ERR_BAD_REQUEST, "platform must be mturk, prolific, kiosk or none");
        return -1;
    }
    if (!worker) {
        *ret = http_reply_error(r, ERR_BAD_REQUEST, "worker_id is required");
        return -1;
    }
    for (int i = 0; i < 3; i++)
        if (*vals[i] && !valid_platform_id(*vals[i])) {
            snprintf(msg, sizeof msg, "%s must be 1-128 characters of [A-Za-z0-9._:@-]", keys[i]);
            *ret = http_reply_error(r, ERR_BAD_REQUEST, msg);
            return -1;
        }
    for (int i = 0; i < 3; i++) /* one person, one id, however the link spells it */
        if (*vals[i])
            *vals[i] = platform_id_normalise(platform, *vals[i], buf->ids[i], sizeof buf->ids[i]);
    if (submit && !valid_submit_url(submit)) {
        *ret = http_reply_error(r, ERR_BAD_REQUEST, "turk_submit_to must be an http(s) URL");
        return -1;
    }
    if (submit) { /* the page appends "/mturk/externalSubmit" */
        snprintf(buf->submit, sizeof buf->submit, "%s", submit);
        size_t n = strlen(buf->submit);
        while (n > 0 && buf->submit[n - 1] == '/')
            buf->submit[--n] = '\0';
        submit = buf->submit;
    }
    buf->ua[0] = '\0';
    const char *h = MHD_lookup_connection_value(r->conn, MHD_HEADER_KIND, "User-Agent");
    if (h) {
        size_t k = 0;
        for (const unsigned char *p = (const unsigned char *)h; *p && k + 1 < sizeof buf->ua; p++)
            buf->ua[k++] = (*p >= 0x20 && *p < 0x7f) ? (char)*p : '?';
        buf->ua[k] = '\0';
    }
    *in = (SessionStart){worker, assignment, hit, submit, h ? buf->ua : NULL, platform};
    /* The entry key and the starts per address, once the body is valid; the
     * caller gives the reservation back unless a new session was created. */
    return session_gate(r, body, buf->addr_key, ret);
}

enum MHD_Result handle_session_start(Request *r)
{
    if (r->app->match) /* a matching server has its own session endpoints */
        return http_reply_error(r, ERR_NOT_FOUND, "this server runs a matching study: see /api/v1/match/sessions");
    enum MHD_Result ret;
    json_t *body = http_json_body(r, &ret);
    if (!body)
        return ret;
    Call *c = call_new(WOP_SESSION_START, body);
    if (!c) {
        json_decref(body);
        return http_reply_error(r, ERR_INTERNAL, "out of memory");
    }
    if (session_start_parse(r, body, &c->op.start, &c->buf, &ret) < 0) {
        call_release(&c->op);
        return ret;
    }
    return http_defer(r, &c->op, finish_start, call_release);
}

/* Session tokens are 48 hex digits; anything else cannot be one. */
int plausible_token(const char *t)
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
    if (r->app->match) /* a matching server has its own session endpoints */
        return http_reply_error(r, ERR_NOT_FOUND, "this server runs a matching study: see /api/v1/match/sessions");
    if (!plausible_token(r->param))
        return http_reply_error(r, ERR_UNKNOWN_SESSION, NULL);
    Call *c = call_new(WOP_TRIAL, NULL);
    if (!c)
        return http_reply_error(r, ERR_INTERNAL, "out of memory");
    snprintf(c->token, sizeof c->token, "%s", r->param);
    c->op.token = c->token;
    return http_defer(r, &c->op, finish_trial, call_release);
}

enum MHD_Result handle_session_answer(Request *r)
{
    if (r->app->match) /* a matching server has its own session endpoints */
        return http_reply_error(r, ERR_NOT_FOUND, "this server runs a matching study: see /api/v1/match/sessions");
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
    if (!(rt_ms >= 1 && rt_ms <= 86400000.0)) { /* 0 is no human's time */
        ret = http_reply_error(r, ERR_BAD_REQUEST,
                               "rt_ms must be the response time in milliseconds (1 to 86400000)");
        goto cleanup;
    }
    Call *c = call_new(WOP_ANSWER, body);
    if (!c) {
        ret = http_reply_error(r, ERR_INTERNAL, "out of memory");
        goto cleanup;
    }
    snprintf(c->token, sizeof c->token, "%s", r->param);
    c->op.token = c->token;
    c->op.trial_id = json_string_value(tid);
    c->op.pa = (int)json_integer_value(p0);
    c->op.pb = (int)json_integer_value(p1);
    c->op.rt_ms = (int64_t)llround(rt_ms);
    return http_defer(r, &c->op, finish_trial, call_release);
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
