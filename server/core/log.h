/* log.h: level-checked logging to stderr.
 * A disabled level does not even format its arguments (Redis serverLog).
 * The last LOG_RING warnings and errors are also kept in memory, for the
 * dashboard's panel of recent server problems (log_recent). */
#ifndef TRIAD_LOG_H
#define TRIAD_LOG_H

#include <stdint.h>

enum { LOG_DEBUG = 0, LOG_INFO = 1, LOG_WARN = 2, LOG_ERROR = 3 };

extern int log_level; /* messages below this level are skipped; default LOG_INFO */

void log_write(int level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#define LOG_RING 64

typedef struct {
    int64_t at_ms;     /* ms since the epoch */
    int level;         /* LOG_WARN or LOG_ERROR */
    char message[256]; /* the line, truncated */
} LogEntry;

/* Copies up to max of the kept warnings and errors, newest first, to out[]
 * (the caller's); *n_warn and *n_error (may be NULL) get how many of each
 * were logged since the start.  Returns the number copied.  Thread-safe. */
int log_recent(LogEntry *out, int max, long *n_warn, long *n_error);

#define LOG(level, ...)                         \
    do {                                        \
        if ((level) >= log_level)               \
            log_write((level), __VA_ARGS__);    \
    } while (0)

#endif
