/* errors.c: the one table from error code to HTTP status, name and message. */
#include "errors.h"

#include <assert.h>

typedef struct {
    ErrCode code;
    int status;
    const char *name;
    const char *message;
} ErrRow;

static const ErrRow rows[] = {
    {ERR_NONE, 200, "ok", "ok"},
    {ERR_BAD_JSON, 400, "bad_json", "the request body must be a JSON object"},
    {ERR_BAD_REQUEST, 400, "bad_request", "a field is missing or invalid"},
    {ERR_PREVIEW, 400, "preview", "this is an MTurk preview: accept the HIT to start"},
    {ERR_UNAUTHORIZED, 401, "unauthorized", "a valid 'Authorization: Bearer <token>' header is required"},
    {ERR_ENTRY_KEY, 403, "entry_key", "this study needs the entry key of its participant link"},
    {ERR_NOT_FOUND, 404, "not_found", "no such resource"},
    {ERR_UNKNOWN_SESSION, 404, "unknown_session", "no such session"},
    {ERR_UNKNOWN_TRIAL, 404, "unknown_trial", "no such trial in this session"},
    {ERR_METHOD, 405, "method_not_allowed", "method not allowed on this resource"},
    {ERR_REPEAT_WORKER, 409, "repeat_worker", "this worker has already taken part in the experiment"},
    {ERR_NOT_CURRENT, 409, "not_current_trial", "this trial is not the current one"},
    {ERR_ALREADY_ANSWERED, 409, "already_answered", "this trial was already answered differently"},
    {ERR_SESSION_DONE, 409, "session_done", "this session is over"},
    {ERR_FINISHED, 410, "experiment_finished", "the experiment is complete and needs no more participants"},
    {ERR_TOO_LARGE, 413, "payload_too_large", "the request body is too large"},
    {ERR_UNSUPPORTED_TYPE, 415, "unsupported_media_type", "the request body must be application/json"},
    {ERR_TOO_EARLY, 425, "too_early", "the answer came before the minimum viewing time"},
    {ERR_RATE_LIMITED, 429, "rate_limited", "too many requests from this address; try again later"},
    {ERR_INTERNAL, 500, "internal", "internal server error"},
    {ERR_UNAVAILABLE, 503, "unavailable", "the service is not ready"},
};

static const ErrRow *row(ErrCode code)
{
    _Static_assert(sizeof rows / sizeof rows[0] == ERR_COUNT_, "one row per error code");
    if ((int)code < 0 || code >= ERR_COUNT_)
        code = ERR_INTERNAL;
    assert(rows[code].code == code);
    return &rows[code];
}

int err_status(ErrCode code) { return row(code)->status; }
const char *err_name(ErrCode code) { return row(code)->name; }
const char *err_message(ErrCode code) { return row(code)->message; }
