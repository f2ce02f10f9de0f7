/* http_deadline.h: a deadline per request for the MHD daemon.
 *
 * libmicrohttpd's connection timeout is an idle timeout: every byte resets
 * it, so a client that trickles one header byte a second holds its
 * connection forever. This module gives each request a deadline instead: its
 * headers and body must have arrived within limit_s of the moment the
 * connection opened or its previous request ended (so an idle keep-alive
 * connection also ends after limit_s). A sweep thread closes the sockets of
 * connections past their deadline with shutdown(2); MHD then sees the end of
 * the stream and cleans the connection up itself (it closes the descriptor
 * only after telling us, so the descriptor we shut down is always still the
 * connection's). Once a request is complete its clock stops, so the time a
 * handler takes and the time the reply takes to send never count.
 */
#ifndef TRIAD_HTTP_DEADLINE_H
#define TRIAD_HTTP_DEADLINE_H

#include <microhttpd.h>
#include <stdint.h>

typedef struct Deadlines Deadlines;

/* Starts the sweep thread: requests get limit_s seconds (>= 1).
 * NULL + *errmsg on failure. */
Deadlines *deadlines_start(int limit_s, char **errmsg);

/* Stops the thread and frees everything; call after MHD_stop_daemon. NULL is fine. */
void deadlines_stop(Deadlines *d);

/* The MHD_OPTION_NOTIFY_CONNECTION callback (cls = the Deadlines). */
void deadlines_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                      enum MHD_ConnectionNotificationCode code);

/* The request on conn has fully arrived: its clock stops. */
void deadlines_request_in(struct MHD_Connection *conn);

/* The request on conn has ended: the next one's clock starts now. */
void deadlines_request_end(struct MHD_Connection *conn);

/* Connections closed for missing their deadline, since start. Only those
 * whose request had begun (bytes arrived after the clock started) are logged,
 * as a warning: an idle keep-alive connection closed at its deadline is
 * routine. */
uint64_t deadlines_closed(Deadlines *d);

#endif
