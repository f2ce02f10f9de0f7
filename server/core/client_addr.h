/* client_addr.h: who the client is, behind an optional trusted reverse proxy.
 *
 * The TCP peer is the client unless the peer is one of the configured trusted
 * proxies (config key listen.trusted_proxies). Only then is X-Forwarded-For
 * read: its entries are walked from the right (the one the nearest proxy
 * appended) past every address that is itself a trusted proxy, and the first
 * other address is the client. A header from any other peer is ignored, so a
 * client cannot choose its own address. An entry that is not an IP address
 * ends the walk at the last trusted hop (the proxy that appended it is then
 * taken as the client: what a forged or garbled header earns).
 *
 * The list is a text of IPv4/IPv6 addresses or CIDR prefixes separated by
 * commas and/or spaces, e.g. "127.0.0.1, ::1, 10.0.0.0/8". IPv4-mapped IPv6
 * peers (::ffff:a.b.c.d) match IPv4 entries.
 */
#ifndef TRIAD_CLIENT_ADDR_H
#define TRIAD_CLIENT_ADDR_H

#include <stddef.h>
#include <sys/socket.h>

typedef struct ProxyList ProxyList;

/* Parses spec (borrowed; NULL or "" = no trusted proxies). Returns 0 and a new
 * list in *out (free with proxy_list_free), or -1 with *errmsg set (the
 * caller frees it), naming the bad entry. */
int proxy_list_parse(const char *spec, ProxyList **out, char **errmsg);

/* Frees pl; NULL is fine. */
void proxy_list_free(ProxyList *pl);

/* Number of entries (0 for NULL). */
int proxy_list_count(const ProxyList *pl);

/* Whether the address sa (borrowed; AF_INET or AF_INET6) is in pl. */
int proxy_list_contains(const ProxyList *pl, const struct sockaddr *sa);

/* Whether the textual address ip is in pl (0 when ip is not an address). */
int proxy_list_contains_text(const ProxyList *pl, const char *ip);

/* The client address as text into out[out_size] (>= 64 fits any address).
 * peer (borrowed; may be NULL: then "?") is the TCP peer, xff (borrowed, may
 * be NULL) the X-Forwarded-For header value; pl may be NULL (trust nobody).
 * Returns 1 when the address came from X-Forwarded-For, 0 when it is the
 * peer. The output is canonical (inet_ntop), IPv4-mapped IPv6 shown as IPv4. */
int client_addr_resolve(const ProxyList *pl, const struct sockaddr *peer, const char *xff,
                        char *out, size_t out_size);

#endif
