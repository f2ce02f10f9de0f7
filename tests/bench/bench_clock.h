/* bench_clock.h: the clocks and the memory figure the benchmarks print.
 * Wall time depends on what else runs on a shared machine; CPU time much less. */
#ifndef TRIAD_BENCH_CLOCK_H
#define TRIAD_BENCH_CLOCK_H

#include <sys/resource.h>
#include <time.h>

static inline double clock_seconds(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Monotonic wall seconds. */
static inline double now_s(void) { return clock_seconds(CLOCK_MONOTONIC); }

/* CPU seconds of the whole process (all threads). */
static inline double cpu_s(void) { return clock_seconds(CLOCK_PROCESS_CPUTIME_ID); }

/* CPU seconds of the calling thread. */
static inline double thread_cpu_s(void) { return clock_seconds(CLOCK_THREAD_CPUTIME_ID); }

/* Peak resident set of this process so far, MB. */
static inline long peak_rss_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss / 1024;
}

#endif
