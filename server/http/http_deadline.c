/* http_deadline.c: per-request deadlines (see http_deadline.h). */
#include "http_deadline.h"

#include <linux/tcp.h> /* struct tcp_info with tcpi_bytes_received (Linux 4.1) */
#include <netinet/in.h>
#include <pthread.h>
#include <stddef.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <time.h>

#include "log.h"
#include "util.h"

typedef struct Conn {
    struct Conn *prev, *next;
    Deadlines *owner;
    int fd;
    int armed;        /* a request is (or may be) arriving */
    int64_t since_ms; /* when its clock started (monotonic) */
    uint64_t rx_at_arm; /* bytes received on fd when the clock started */
} Conn;

struct Deadlines {
    int64_t limit_ms;
    pthread_mutex_t mu; /* the list, every Conn's fields, the counters */
    pthread_cond_t cond;
    Conn *head;
    int stop;
    uint64_t closed, stalled, stalled_logged; /* all closes; those mid-request */
    pthread_t thread;
};

static int64_t mono_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

/* Bytes received on fd so far; UINT64_MAX if the kernel does not say. */
static uint64_t bytes_received(int fd)
{
    struct tcp_info ti;
    socklen_t len = sizeof ti;
    if (getsockopt(fd, IPPROTO_TCP, TCP_INFO, &ti, &len) < 0 ||
        len < offsetof(struct tcp_info, tcpi_bytes_received) + sizeof ti.tcpi_bytes_received)
        return UINT64_MAX;
    return ti.tcpi_bytes_received;
}

/* Whether c's request had begun: bytes arrived since its clock started (when
 * the kernel cannot tell, yes). */
static int began_request(const Conn *c)
{
    uint64_t now = bytes_received(c->fd);
    return now == UINT64_MAX || c->rx_at_arm == UINT64_MAX || now > c->rx_at_arm;
}

static void *sweep(void *arg)
{
    Deadlines *d = arg;
    int64_t last_log = mono_ms();
    pthread_mutex_lock(&d->mu);
    while (!d->stop) {
        int64_t now = mono_ms();
        for (Conn *c = d->head; c; c = c->next) {
            if (c->armed && now - c->since_ms > d->limit_ms) {
                /* Under mu: MHD cannot have closed fd yet (it tells us first). */
                d->stalled += began_request(c);
                shutdown(c->fd, SHUT_RDWR);
                c->armed = 0;
                d->closed++;
            }
        }
        /* A keep-alive connection that stays idle is routine; a request that
         * began and did not finish in time is a slow or hostile client. One
         * summary line at most every 10 s, however many were closed. */
        if (d->stalled != d->stalled_logged && now - last_log >= 10000) {
            LOG(LOG_WARN, "closed %llu connections whose request did not arrive within the %lld s "
                "request deadline (listen.request_timeout_s)",
                (unsigned long long)(d->stalled - d->stalled_logged), (long long)(d->limit_ms / 1000));
            d->stalled_logged = d->stalled;
            last_log = now;
        }
        struct timespec ts;
        clock_gettime(CLOCK_MONOTONIC, &ts);
        ts.tv_nsec += 100 * 1000000L; /* 10 sweeps a second */
        if (ts.tv_nsec >= 1000000000L) {
            ts.tv_sec++;
            ts.tv_nsec -= 1000000000L;
        }
        pthread_cond_timedwait(&d->cond, &d->mu, &ts);
    }
    pthread_mutex_unlock(&d->mu);
    return NULL;
}

Deadlines *deadlines_start(int limit_s, char **errmsg)
{
    Deadlines *d = calloc(1, sizeof *d);
    if (!d) {
        set_err(errmsg, "out of memory");
        return NULL;
    }
    d->limit_ms = (int64_t)(limit_s < 1 ? 1 : limit_s) * 1000;
    pthread_mutex_init(&d->mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&d->cond, &ca);
    pthread_condattr_destroy(&ca);
    if (pthread_create(&d->thread, NULL, sweep, d) != 0) {
        set_err(errmsg, "cannot start the request deadline thread");
        pthread_cond_destroy(&d->cond);
        pthread_mutex_destroy(&d->mu);
        free(d);
        return NULL;
    }
    return d;
}

void deadlines_stop(Deadlines *d)
{
    if (!d)
        return;
    pthread_mutex_lock(&d->mu);
    d->stop = 1;
    pthread_cond_signal(&d->cond);
    pthread_mutex_unlock(&d->mu);
    pthread_join(d->thread, NULL);
    while (d->head) { /* none left after MHD_stop_daemon; just in case */
        Conn *c = d->head;
        d->head = c->next;
        free(c);
    }
    pthread_cond_destroy(&d->cond);
    pthread_mutex_destroy(&d->mu);
    free(d);
}

void deadlines_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                      enum MHD_ConnectionNotificationCode code)
{
    Deadlines *d = cls;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(conn, MHD_CONNECTION_INFO_CONNECTION_FD);
        Conn *c = ci ? calloc(1, sizeof *c) : NULL;
        *socket_context = c;
        if (!c)
            return; /* untracked: only MHD's idle timeout applies */
        c->owner = d;
        c->fd = ci->connect_fd;
        c->armed = 1;
        c->since_ms = mono_ms();
        pthread_mutex_lock(&d->mu);
        c->next = d->head;
        if (d->head)
            d->head->prev = c;
        d->head = c;
        pthread_mutex_unlock(&d->mu);
    } else if (code == MHD_CONNECTION_NOTIFY_CLOSED) {
        Conn *c = *socket_context;
        *socket_context = NULL;
        if (!c)
            return;
        pthread_mutex_lock(&d->mu);
        if (c->prev)
            c->prev->next = c->next;
        else
            d->head = c->next;
        if (c->next)
            c->next->prev = c->prev;
        pthread_mutex_unlock(&d->mu);
        free(c);
    }
}

static Conn *conn_of(struct MHD_Connection *conn)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci ? ci->socket_context : NULL;
}

void deadlines_request_in(struct MHD_Connection *conn)
{
    Conn *c = conn_of(conn);
    if (!c)
        return;
    pthread_mutex_lock(&c->owner->mu);
    c->armed = 0;
    pthread_mutex_unlock(&c->owner->mu);
}

void deadlines_request_end(struct MHD_Connection *conn)
{
    Conn *c = conn_of(conn);
    if (!c)
        return;
    uint64_t rx = bytes_received(c->fd);
    pthread_mutex_lock(&c->owner->mu);
    c->armed = 1;
    c->since_ms = mono_ms();
    c->rx_at_arm = rx;
    pthread_mutex_unlock(&c->owner->mu);
}

uint64_t deadlines_closed(Deadlines *d)
{
    pthread_mutex_lock(&d->mu);
    uint64_t n = d->closed;
    pthread_mutex_unlock(&d->mu);
    return n;
}
