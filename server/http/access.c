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

void access_addr_key(const char *addr, char out[64])
{
    snprintf(out, 64, "%s", addr);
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

int access_entry_key_ok(const Access *a, const char *given)
{
    return !a || !a->cfg->entry_key[0] || same_secret(given ? given : "", a->cfg->entry_key);
}

int access_session_reserve(Access *a, const char *addr_key, int *retry_s)
{
    *retry_s = 0;
    if (!a)
        return 0;
    return ratelimit_hit(a->starts, addr_key, now_ms(), retry_s, NULL) ? 0 : -1;
}

void access_session_release(Access *a, const char *addr_key)
{
    if (a && addr_key && addr_key[0])
        ratelimit_refund(a->starts, addr_key);
}

int access_admin_locked(Access *a, const char *addr, int *retry_s)
{
    *retry_s = 0;
    if (!a)
        return 0;
    char key[64];
    access_addr_key(addr, key);
    return ratelimit_blocked(a->admin_fail, key, now_ms(), retry_s);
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

void access_admin_failed(Access *a, const char *addr, const char *method, const char *url,
                         const char *why)
{
    char key[64];
    if (!a) {
        LOG(LOG_WARN, "admin auth failed: %s %s from %s (%s)", method, url, addr, why);
        return;
    }
    access_addr_key(addr, key);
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
            " %d s are counted, not logged%s", method, url, addr, why,
            a->cfg->admin_failure_window_s, more);
    else
        LOG(LOG_WARN, "admin auth: %s locked out after %d failures in %d s%s", addr, count,
            a->cfg->admin_failure_window_s, more);
}
