/* errors.h: the API's error codes, each with its HTTP status and message.
 * Every error reply has one shape: {"error": {"code": "...", "message": "..."}}. */
#ifndef TRIAD_ERRORS_H
#define TRIAD_ERRORS_H

typedef enum {
    ERR_NONE = 0,
    ERR_BAD_JSON,           /* 400 body is not a JSON object */
    ERR_BAD_REQUEST,        /* 400 a field is missing or has the wrong type/range */
    ERR_PREVIEW,            /* 400 MTurk preview (ASSIGNMENT_ID_NOT_AVAILABLE) starts no session */
    ERR_UNAUTHORIZED,       /* 401 admin endpoint without a valid Bearer token */
    ERR_ENTRY_KEY,          /* 403 the study's entry key is missing or wrong */
    ERR_NOT_FOUND,          /* 404 no such path */
    ERR_UNKNOWN_SESSION,    /* 404 no such session token */
    ERR_UNKNOWN_TRIAL,      /* 404 no such trial in this session */
    ERR_METHOD,             /* 405 path exists, method does not */
    ERR_REPEAT_WORKER,      /* 409 worker_id already took part */
    ERR_NOT_CURRENT,        /* 409 answer to a trial that is not the current one */
    ERR_ALREADY_ANSWERED,   /* 409 a different answer to an answered trial */
    ERR_SESSION_DONE,       /* 409 the session is over */
    ERR_FINISHED,           /* 410 the experiment needs no more participants */
    ERR_TOO_LARGE,          /* 413 request body over the cap */
    ERR_UNSUPPORTED_TYPE,   /* 415 body is not application/json */
    ERR_TOO_EARLY,          /* 425 answer sooner than delay_ms after serving */
    ERR_RATE_LIMITED,       /* 429 too many requests of this kind from this address */
    ERR_INTERNAL,           /* 500 */
    ERR_UNAVAILABLE,        /* 503 e.g. no batch yet */
    ERR_COUNT_
} ErrCode;

/* HTTP status of code. */
int err_status(ErrCode code);
/* The stable machine-readable name, e.g. "too_early" (static string). */
const char *err_name(ErrCode code);
/* The default human-readable message (static string). */
const char *err_message(ErrCode code);

#endif
