/* log.h: level-checked logging to stderr.
 * A disabled level does not even format its arguments (Redis serverLog). */
#ifndef TRIAD_LOG_H
#define TRIAD_LOG_H

enum { LOG_DEBUG = 0, LOG_INFO = 1, LOG_WARN = 2, LOG_ERROR = 3 };

extern int log_level; /* messages below this level are skipped; default LOG_INFO */

void log_write(int level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#define LOG(level, ...)                         \
    do {                                        \
        if ((level) >= log_level)               \
            log_write((level), __VA_ARGS__);    \
    } while (0)

#endif
