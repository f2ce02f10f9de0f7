/* test_client_addr.c: trusted-proxy list parsing and the X-Forwarded-For walk
 * (only a trusted peer's header counts; the rightmost untrusted hop wins). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <cmocka.h>

#include "client_addr.h"

static struct sockaddr_storage v4(const char *ip)
{
    struct sockaddr_storage ss;
    memset(&ss, 0, sizeof ss);
    struct sockaddr_in *a = (struct sockaddr_in *)&ss;
    a->sin_family = AF_INET;
    assert_int_equal(inet_pton(AF_INET, ip, &a->sin_addr), 1);
    return ss;
}

static struct sockaddr_storage v6(const char *ip)
{
    struct sockaddr_storage ss;
    memset(&ss, 0, sizeof ss);
    struct sockaddr_in6 *a = (struct sockaddr_in6 *)&ss;
    a->sin6_family = AF_INET6;
    assert_int_equal(inet_pton(AF_INET6, ip, &a->sin6_addr), 1);
    return ss;
}

static void parses_lists(void **state)
{
    (void)state;
    ProxyList *pl = NULL;
    char *err = NULL;
    assert_int_equal(proxy_list_parse("127.0.0.1, ::1 10.0.0.0/8,,fd00::/8", &pl, &err), 0);
    assert_int_equal(proxy_list_count(pl), 4);
    assert_true(proxy_list_contains_text(pl, "10.200.3.4"));
    assert_false(proxy_list_contains_text(pl, "11.0.0.1"));
    assert_true(proxy_list_contains_text(pl, "fd12::5"));
    assert_true(proxy_list_contains_text(pl, "::ffff:127.0.0.1")); /* mapped IPv4 */
    assert_false(proxy_list_contains_text(pl, "not-an-ip"));
    proxy_list_free(pl);
    assert_int_equal(proxy_list_parse("", &pl, &err), 0);
    assert_int_equal(proxy_list_count(pl), 0);
    proxy_list_free(pl);
    assert_int_equal(proxy_list_parse(NULL, &pl, &err), 0);
    proxy_list_free(pl);
    const char *bad[] = {"localhost", "10.0.0.0/33", "::1/129", "10.0.0.0/", "1.2.3.4/x", "1.2.3"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        err = NULL;
        assert_int_equal(proxy_list_parse(bad[i], &pl, &err), -1);
        assert_null(pl);
        assert_non_null(err);
        assert_non_null(strstr(err, bad[i]));
        free(err);
    }
}

static void prefixes_are_bitwise(void **state)
{
    (void)state;
    ProxyList *pl = NULL;
    char *err = NULL;
    assert_int_equal(proxy_list_parse("192.168.4.0/22 0.0.0.0/0x", &pl, &err), -1);
    free(err);
    assert_int_equal(proxy_list_parse("192.168.4.0/22", &pl, &err), 0);
    assert_true(proxy_list_contains_text(pl, "192.168.7.255"));
    assert_false(proxy_list_contains_text(pl, "192.168.8.0"));
    assert_false(proxy_list_contains_text(pl, "192.168.3.255"));
    proxy_list_free(pl);
}

static void header_only_from_trusted_peer(void **state)
{
    (void)state;
    ProxyList *pl = NULL;
    char *err = NULL, out[64];
    assert_int_equal(proxy_list_parse("127.0.0.1 10.0.0.0/8", &pl, &err), 0);
    struct sockaddr_storage proxy = v4("127.0.0.1"), other = v4("203.0.113.9");
    /* An untrusted peer's header is ignored. */
    assert_int_equal(client_addr_resolve(pl, (struct sockaddr *)&other, "1.2.3.4", out, sizeof out), 0);
    assert_string_equal(out, "203.0.113.9");
    /* A trusted peer: the rightmost untrusted entry (the client may prepend lies). */
    assert_int_equal(client_addr_resolve(pl, (struct sockaddr *)&proxy, "6.6.6.6, 198.51.100.7",
                                         out, sizeof out), 1);
    assert_string_equal(out, "198.51.100.7");
    /* Chained trusted proxies are skipped. */
    assert_int_equal(client_addr_resolve(pl, (struct sockaddr *)&proxy,
                                         "6.6.6.6,198.51.100.7 , 10.1.1.1,10.2.2.2", out, sizeof out), 1);
    assert_string_equal(out, "198.51.100.7");
    /* No header from a trusted peer: the peer itself. */
    assert_int_equal(client_addr_resolve(pl, (struct sockaddr *)&proxy, NULL, out, sizeof out), 0);
    assert_string_equal(out, "127.0.0.1");
    /* Garbage stops the walk at the last trusted hop. */
    client_addr_resolve(pl, (struct sockaddr *)&proxy, "198.51.100.7, junk", out, sizeof out);
    assert_string_equal(out, "127.0.0.1");
    client_addr_resolve(pl, (struct sockaddr *)&proxy, "198.51.100.7, junk, 10.3.3.3", out, sizeof out);
    assert_string_equal(out, "10.3.3.3");
    client_addr_resolve(pl, (struct sockaddr *)&proxy, "", out, sizeof out);
    assert_string_equal(out, "127.0.0.1");
    client_addr_resolve(pl, (struct sockaddr *)&proxy, " , ", out, sizeof out);
    assert_string_equal(out, "127.0.0.1");
    /* All entries trusted: the leftmost. */
    client_addr_resolve(pl, (struct sockaddr *)&proxy, "10.9.9.9, 10.1.1.1", out, sizeof out);
    assert_string_equal(out, "10.9.9.9");
    /* IPv6 client, canonical form. */
    client_addr_resolve(pl, (struct sockaddr *)&proxy, "2001:DB8:0:0::1", out, sizeof out);
    assert_string_equal(out, "2001:db8::1");
    /* No list: nobody is trusted. */
    assert_int_equal(client_addr_resolve(NULL, (struct sockaddr *)&proxy, "1.2.3.4", out, sizeof out), 0);
    assert_string_equal(out, "127.0.0.1");
    /* No peer. */
    client_addr_resolve(pl, NULL, "1.2.3.4", out, sizeof out);
    assert_string_equal(out, "?");
    proxy_list_free(pl);
}

static void mapped_ipv6_peer(void **state)
{
    (void)state;
    ProxyList *pl = NULL;
    char *err = NULL, out[64];
    assert_int_equal(proxy_list_parse("127.0.0.1", &pl, &err), 0);
    struct sockaddr_storage peer = v6("::ffff:127.0.0.1");
    assert_true(proxy_list_contains(pl, (struct sockaddr *)&peer));
    assert_int_equal(client_addr_resolve(pl, (struct sockaddr *)&peer, "198.51.100.1", out, sizeof out), 1);
    assert_string_equal(out, "198.51.100.1");
    struct sockaddr_storage p6 = v6("::1");
    client_addr_resolve(pl, (struct sockaddr *)&p6, "198.51.100.1", out, sizeof out);
    assert_string_equal(out, "::1");
    proxy_list_free(pl);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(parses_lists),
        cmocka_unit_test(prefixes_are_bitwise),
        cmocka_unit_test(header_only_from_trusted_peer),
        cmocka_unit_test(mapped_ipv6_peer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
