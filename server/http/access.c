/* access.c: the entry key, session starts per address, and the admin lock-out. */
#include "access.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "log.h"
#include "ratelimit.h"
#include "util.h"

#define LOG_LINES_PER_MIN 10

struct Access {
    const AccessConfig *cfg;
    RateLimit *starts;        /* session starts per address */
    RateLimit *admin_fail;    /* failed admin logins per address */
    pthread_mutex_t log_mu;   /* the bounded log below */
    int64_t log_minute;       /* minute of the lines counted in log_lines */
    int log_lines;
    long log_suppressed;      /* lines not written since the last one */
};

Access *access_new(const AccessConfig *cfg)
{
    Access *a = calloc(1, sizeof *a);
    if (!a)
        return NULL;
    a->cfg = cfg;
    a->starts = ratelimit_new(cfg->session_starts_per_ip, (int64_t)cfg->session_start_window_s * 1000);
    a->admin_fail = ratelimit_new(cfg->admin_failures_per_ip, (int64_t)cfg->admin_failure_window_s * 1000);
    pthread_mutex_init(&a->log_mu, NULL);
    if (!a->starts || !a->admin_fail) {
        access_free(a);
        return NULL;
    }
    return a;
}

void access_free(Access *a)
{
    if (!a)
        return;
    ratelimit_free(a->starts);
    ratelimit_free(a->admin_fail);
    pthread_mutex_destroy(&a->log_mu);
    free(a);
}

/* The counting key of r's client: its address, IPv6 cut to its /64. */
static void addr_key_of(Request *r, char out[64])
{
    http_client_addr(r, out);
    struct in6_addr a6;
    if (!strchr(out, ':') || inet_pton(AF_INET6, out, &a6) != 1)
        return;
    memset(a6.s6_addr + 8, 0, 8);
    char text[INET6_ADDRSTRLEN];
    if (inet_ntop(AF_INET6, &a6, text, sizeof text))
        snprintf(out, 64, "%s/64", text);
}

static int same_secret(const char *given, const char *want)
{
    size_t glen = strlen(given), wlen = strlen(want);
    volatile unsigned char diff = (unsigned char)(glen != wlen);
    for (size_t i = 0; i < wlen; i++)
        diff |= (unsigned char)want[i] ^ (unsigned char)(i < glen ? given[i] : 0);
    return diff == 0;
}

enum MHD_Result access_reply_rate_limited(Request *r, int retry_s, const char *message)
{
    json_t *body = json_pack("{s:{s:s, s:s}}", "error", "code", err_name(ERR_RATE_LIMITED),
                             "message", message ? message : err_message(ERR_RATE_LIMITED));
    char *text = body ? json_dumps(body, JSON_COMPACT) : NULL;
    json_decref(body);
    struct MHD_Response *resp =
        text ? MHD_create_response_from_buffer(strlen(text), text, MHD_RESPMEM_MUST_FREE) : NULL;
    if (!resp) {
        free(text);
        return MHD_NO;
    }
    char retry[24];
    snprintf(retry, sizeof retry, "%d", retry_s);
    MHD_add_response_header(resp, "Content-Type", "application/json");
    MHD_add_response_header(resp, "Retry-After", retry);
    MHD_add_response_header(resp, "Cache-Control", "no-store");
    MHD_add_response_header(resp, "X-Content-Type-Options", "nosniff");
    enum MHD_Result ret = MHD_queue_response(r->conn, (unsigned)err_status(ERR_RATE_LIMITED), resp);
    MHD_destroy_response(resp);
    return ret;
}

int access_session_gate(Request *r, json_t *body, char addr_key[64], enum MHD_Result *ret)
{
    Access *a = r->app->access;
    addr_key[0] = '\0';
    if (!a)
        return 0;
    if (a->cfg->entry_key[0]) {
        json_t *k = json_object_get(body, "entry_key");
        const char *given = json_is_string(k) ? json_string_value(k) : "";
        if (!same_secret(given, a->cfg->entry_key)) {
            *ret = http_reply_error(r, ERR_ENTRY_KEY, given[0] ? "the entry key is wrong" : NULL);
            return -1;
        }
    }
    addr_key_of(r, addr_key);
    int retry = 0;
    if (!ratelimit_hit(a->starts, addr_key, now_ms(), &retry, NULL)) {
        char msg[160];
        snprintf(msg, sizeof msg, "too many sessions started from this address; try again in %d s", retry);
        *ret = access_reply_rate_limited(r, retry, msg);
        addr_key[0] = '\0';
        return -1;
    }
    return 0;
}

void access_session_release(Request *r, const char *addr_key)
{
    if (r->app->access && addr_key && addr_key[0])
        ratelimit_refund(r->app->access->starts, addr_key);
}

int access_admin_gate(Request *r, enum MHD_Result *ret)
{
    Access *a = r->app->access;
    if (!a)
        return 0;
    char key[64];
    addr_key_of(r, key);
    int retry = 0;
    if (!ratelimit_blocked(a->admin_fail, key, now_ms(), &retry))
        return 0;
    *ret = access_reply_rate_limited(r, retry, "too many failed admin logins from this address");
    return -1;
}

/* Whether one more line may be logged this minute; *suppressed gets (and
 * clears) the count of lines not written before it. */
static int may_log(Access *a, long *suppressed)
{
    pthread_mutex_lock(&a->log_mu);
    int64_t minute = now_ms() / 60000;
    if (minute != a->log_minute) {
        a->log_minute = minute;
        a->log_lines = 0;
    }
    int ok = a->log_lines < LOG_LINES_PER_MIN;
    if (ok) {
        a->log_lines++;
        *suppressed = a->log_suppressed;
        a->log_suppressed = 0;
    } else {
        a->log_suppressed++;
    }
    pthread_mutex_unlock(&a->log_mu);
    return ok;
}

void access_admin_failed(Request *r, const char *why)
{
    Access *a = r->app->access;
    char key[64], addr[64];
    http_client_addr(r, addr);
    if (!a) {
        LOG(LOG_WARN, "admin auth failed: %s %s from %s (%s)", r->method, r->url, addr, why);
        return;
    }
    addr_key_of(r, key);
    int count = 0;
    ratelimit_hit(a->admin_fail, key, now_ms(), NULL, &count);
    int limit = a->cfg->admin_failures_per_ip;
    long suppressed = 0;
    if (count != 1 && count != limit)
        return; /* counted, not logged */
    if (!may_log(a, &suppressed))
        return;
    char more[64] = "";
    if (suppressed)
        snprintf(more, sizeof more, " (%ld similar lines suppressed)", suppressed);
    if (count == 1)
        LOG(LOG_WARN, "admin auth failed: %s %s from %s (%s); further failures from it in the next"
            " %d s are counted, not logged%s", r->method, r->url, addr, why,
            a->cfg->admin_failure_window_s, more);
    else
        LOG(LOG_WARN, "admin auth: %s locked out after %d failures in %d s%s", addr, count,
            a->cfg->admin_failure_window_s, more);
}
