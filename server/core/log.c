/* log.c: timestamped, thread-safe log lines on stderr, and a ring of the most
 * recent warnings and errors for the dashboard. */
#include "log.h"

#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/time.h>
#include <time.h>

int log_level = LOG_INFO;

static pthread_mutex_t ring_mu = PTHREAD_MUTEX_INITIALIZER;
static LogEntry ring[LOG_RING];
static long ring_total;    /* entries ever written; ring[(total - 1) % LOG_RING] is the newest */
static long level_count[4];

void log_write(int level, const char *fmt, ...)
{
    static const char *names[] = {"debug", "info", "warn", "error"};
    char line[1024], stamp[32];
    struct timeval tv;
    gettimeofday(&tv, NULL);
    time_t now = tv.tv_sec;
    struct tm tm;
    gmtime_r(&now, &tm);
    strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", &tm);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    int lv = level < 0 ? 0 : level > 3 ? 3 : level;
    /* One fprintf per line, so lines from MHD threads do not interleave. */
    fprintf(stderr, "%s %s %s\n", stamp, names[lv], line);
    if (lv >= LOG_WARN) {
        pthread_mutex_lock(&ring_mu);
        LogEntry *e = &ring[ring_total % LOG_RING];
        e->at_ms = (int64_t)tv.tv_sec * 1000 + tv.tv_usec / 1000;
        e->level = lv;
        size_t len = strlen(line); /* truncated to the entry's size */
        if (len >= sizeof e->message)
            len = sizeof e->message - 1;
        memcpy(e->message, line, len);
        e->message[len] = '\0';
        ring_total++;
        level_count[lv]++;
        pthread_mutex_unlock(&ring_mu);
    }
}

int log_recent(LogEntry *out, int max, long *n_warn, long *n_error)
{
    pthread_mutex_lock(&ring_mu);
    long have = ring_total < LOG_RING ? ring_total : LOG_RING;
    int n = 0;
    for (long k = 0; k < have && n < max; k++)
        out[n++] = ring[(ring_total - 1 - k) % LOG_RING];
    if (n_warn)
        *n_warn = level_count[LOG_WARN];
    if (n_error)
        *n_error = level_count[LOG_ERROR];
    pthread_mutex_unlock(&ring_mu);
    return n;
}
