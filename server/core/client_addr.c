/* client_addr.c: the trusted-proxy list and the client address behind it. */
#include "client_addr.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

typedef struct {
    int family;            /* AF_INET or AF_INET6 */
    unsigned char addr[16]; /* network order; 4 bytes used for AF_INET */
    int prefix;            /* bits */
} Net;

struct ProxyList {
    Net *nets;
    int n;
};

/* A textual address into family and 16 bytes; IPv4-mapped IPv6 becomes IPv4.
 * Returns 0 or -1. */
static int parse_ip(const char *s, int *family, unsigned char out[16])
{
    struct in_addr a4;
    struct in6_addr a6;
    if (inet_pton(AF_INET, s, &a4) == 1) {
        *family = AF_INET;
        memcpy(out, &a4, 4);
        return 0;
    }
    if (inet_pton(AF_INET6, s, &a6) == 1) {
        static const unsigned char mapped[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff};
        if (!memcmp(a6.s6_addr, mapped, 12)) {
            *family = AF_INET;
            memcpy(out, a6.s6_addr + 12, 4);
        } else {
            *family = AF_INET6;
            memcpy(out, a6.s6_addr, 16);
        }
        return 0;
    }
    return -1;
}

static int sockaddr_ip(const struct sockaddr *sa, int *family, unsigned char out[16])
{
    if (!sa)
        return -1;
    if (sa->sa_family == AF_INET) {
        *family = AF_INET;
        memcpy(out, &((const struct sockaddr_in *)(const void *)sa)->sin_addr, 4);
        return 0;
    }
    if (sa->sa_family == AF_INET6) {
        char text[INET6_ADDRSTRLEN];
        const struct in6_addr *a6 = &((const struct sockaddr_in6 *)(const void *)sa)->sin6_addr;
        if (!inet_ntop(AF_INET6, a6, text, sizeof text))
            return -1;
        return parse_ip(text, family, out); /* unmaps ::ffff:a.b.c.d */
    }
    return -1;
}

static void ip_text(int family, const unsigned char ip[16], char *out, size_t out_size)
{
    char text[INET6_ADDRSTRLEN] = "?";
    inet_ntop(family, ip, text, sizeof text);
    snprintf(out, out_size, "%s", text);
}

static int in_net(const Net *n, int family, const unsigned char ip[16])
{
    if (n->family != family)
        return 0;
    int full = n->prefix / 8, rest = n->prefix % 8;
    if (memcmp(n->addr, ip, (size_t)full))
        return 0;
    if (rest) {
        unsigned char mask = (unsigned char)(0xff << (8 - rest));
        if ((n->addr[full] & mask) != (ip[full] & mask))
            return 0;
    }
    return 1;
}

static int contains(const ProxyList *pl, int family, const unsigned char ip[16])
{
    if (!pl)
        return 0;
    for (int i = 0; i < pl->n; i++)
        if (in_net(&pl->nets[i], family, ip))
            return 1;
    return 0;
}

static int is_sep(char c) { return c == ',' || c == ' ' || c == '\t'; }

int proxy_list_parse(const char *spec, ProxyList **out, char **errmsg)
{
    *out = NULL;
    ProxyList *pl = calloc(1, sizeof *pl);
    if (!pl) {
        set_err(errmsg, "out of memory");
        return -1;
    }
    const char *p = spec ? spec : "";
    while (*p) {
        while (is_sep(*p))
            p++;
        if (!*p)
            break;
        const char *start = p;
        while (*p && !is_sep(*p))
            p++;
        size_t len = (size_t)(p - start);
        char tok[80];
        if (len >= sizeof tok) {
            set_err(errmsg, "'%.*s...' is not an IP address or CIDR prefix", 40, start);
            goto fail;
        }
        memcpy(tok, start, len);
        tok[len] = '\0';
        Net net = {0};
        char *slash = strchr(tok, '/');
        if (slash)
            *slash = '\0';
        if (parse_ip(tok, &net.family, net.addr) < 0) {
            if (slash)
                *slash = '/';
            set_err(errmsg, "'%s' is not an IP address or CIDR prefix", tok);
            goto fail;
        }
        int max = net.family == AF_INET ? 32 : 128;
        net.prefix = max;
        if (slash) {
            char *end;
            long bits = strtol(slash + 1, &end, 10);
            if (!slash[1] || *end || bits < 0 || bits > max) {
                *slash = '/';
                set_err(errmsg, "'%s': the prefix length must be 0-%d", tok, max);
                goto fail;
            }
            net.prefix = (int)bits;
        }
        Net *nn = realloc(pl->nets, (size_t)(pl->n + 1) * sizeof *nn);
        if (!nn) {
            set_err(errmsg, "out of memory");
            goto fail;
        }
        pl->nets = nn;
        pl->nets[pl->n++] = net;
    }
    *out = pl;
    return 0;
fail:
    proxy_list_free(pl);
    return -1;
}

void proxy_list_free(ProxyList *pl)
{
    if (!pl)
        return;
    free(pl->nets);
    free(pl);
}

int proxy_list_count(const ProxyList *pl) { return pl ? pl->n : 0; }

int proxy_list_contains(const ProxyList *pl, const struct sockaddr *sa)
{
    int family;
    unsigned char ip[16];
    return sockaddr_ip(sa, &family, ip) == 0 && contains(pl, family, ip);
}

int proxy_list_contains_text(const ProxyList *pl, const char *ip_s)
{
    int family;
    unsigned char ip[16];
    return ip_s && parse_ip(ip_s, &family, ip) == 0 && contains(pl, family, ip);
}

int client_addr_resolve(const ProxyList *pl, const struct sockaddr *peer, const char *xff,
                        char *out, size_t out_size)
{
    int family;
    unsigned char ip[16];
    if (sockaddr_ip(peer, &family, ip) < 0) {
        snprintf(out, out_size, "?");
        return 0;
    }
    ip_text(family, ip, out, out_size);
    if (!xff || !contains(pl, family, ip))
        return 0;
    /* Walk X-Forwarded-For from the right: each entry was appended by the hop
     * to its right, which we trust as long as it is a trusted proxy. */
    int from_header = 0;
    const char *end = xff + strlen(xff);
    while (end > xff) {
        const char *q = end;
        while (q > xff && q[-1] != ',')
            q--;
        const char *a = q, *b = end;
        while (a < b && (*a == ' ' || *a == '\t'))
            a++;
        while (b > a && (b[-1] == ' ' || b[-1] == '\t'))
            b--;
        char tok[80];
        size_t len = (size_t)(b - a);
        int f2;
        unsigned char ip2[16];
        if (len == 0 || len >= sizeof tok)
            break;
        memcpy(tok, a, len);
        tok[len] = '\0';
        if (parse_ip(tok, &f2, ip2) < 0)
            break; /* garbage: stop at the last trusted hop */
        family = f2;
        memcpy(ip, ip2, sizeof ip);
        ip_text(family, ip, out, out_size);
        from_header = 1;
        if (!contains(pl, family, ip))
            break; /* the first untrusted address is the client */
        end = q > xff ? q - 1 : xff;
    }
    return from_header;
}
