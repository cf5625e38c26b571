/* test_endpoint.c: endpoint_check accepts what libzmq can bind or connect to as meant, and
 * refuses the rest with its reason (a port libzmq would misread, a missing host, ...). */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdio.h>
#include <string.h>
#include "common/endpoint.h"

static void s_ok(const char *ep, int for_bind)
{
    char err[256] = "";
    if (endpoint_check(ep, for_bind, err, sizeof err)) fail_msg("%s refused: %s", ep, err);
}

static void s_bad(const char *ep, int for_bind, const char *why)
{
    char err[256] = "", want[512];
    if (endpoint_check(ep, for_bind, err, sizeof err) == 0) fail_msg("%s accepted", ep);
    snprintf(want, sizeof want, "endpoint '%s': %s", ep, why);
    assert_string_equal(err, want);
}

static void test_accepts(void **state)
{
    (void)state;
    s_ok("tcp://127.0.0.1:5555", 0);
    s_ok("tcp://127.0.0.1:1", 1);
    s_ok("tcp://127.0.0.1:65535", 0);
    s_ok("tcp://*:5555", 1);
    s_ok("tcp://master-01.farm.example:5555", 0);
    s_ok("tcp://eth0:5555", 1);
    s_ok("tcp://[::1]:5555", 0);
    s_ok("tcp://[fe80::1:2]:80", 1);
    s_ok("ipc:///tmp/stf.sock", 1);
    s_ok("ipc://relative.sock", 0);
    s_ok("inproc://master", 1);
    char path[ENDPOINT_IPC_MAX + 16];
    snprintf(path, sizeof path, "ipc://%0*d", ENDPOINT_IPC_MAX, 0);
    s_ok(path, 1);
}

static void test_refuses(void **state)
{
    (void)state;
    const char *port = "the port must be a whole number 1..65535";
    s_bad("tcp://127.0.0.1:80x", 1, port);      /* libzmq binds this to port 80 */
    s_bad("tcp://127.0.0.1:0", 1, port);
    s_bad("tcp://127.0.0.1:65536", 0, port);
    s_bad("tcp://127.0.0.1:99999999", 0, port);
    s_bad("tcp://127.0.0.1:-1", 0, port);
    s_bad("tcp://127.0.0.1:+80", 0, port);
    s_bad("tcp://127.0.0.1: 80", 0, port);
    s_bad("tcp://127.0.0.1:080", 0, port);
    s_bad("tcp://127.0.0.1:", 0, port);
    s_bad("tcp://*:*", 1, port);
    s_bad("tcp://127.0.0.1", 0, "expected tcp://HOST:PORT (no port)");
    s_bad("tcp://:5555", 0, "expected tcp://HOST:PORT (no host)");
    s_bad("tcp://*:5555", 0, "'*' (every interface) is only for binding; name the master's host");
    s_bad("tcp://ho st:5555", 0, "malformed host (letters, digits, '-', '_', '.')");
    s_bad("tcp://a..b:5555", 0, "malformed host (letters, digits, '-', '_', '.')");
    s_bad("tcp://src;dst:5555", 0, "malformed host (letters, digits, '-', '_', '.')");
    s_bad("tcp://::1:5555", 0, "an IPv6 address goes in brackets: tcp://[::1]:PORT");
    s_bad("tcp://[::1]5555", 0, "expected tcp://[IPv6]:PORT");
    s_bad("tcp://[zz::1]:5555", 0, "malformed IPv6 address");
    s_bad("udp://127.0.0.1:5555", 0, "unsupported scheme (tcp, ipc or inproc)");
    s_bad("TCP://127.0.0.1:5555", 0, "unsupported scheme (tcp, ipc or inproc)");
    s_bad("127.0.0.1:5555", 0, "expected SCHEME://ADDRESS (tcp, ipc or inproc)");
    s_bad("", 0, "empty");
    s_bad("ipc://", 1, "empty ipc path");
    s_bad("inproc://", 1, "empty inproc name");
    char path[ENDPOINT_IPC_MAX + 16];
    snprintf(path, sizeof path, "ipc://%0*d", ENDPOINT_IPC_MAX + 1, 0);
    s_bad(path, 1, "ipc path longer than 107 bytes (the socket address limit)");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_accepts),
        cmocka_unit_test(test_refuses),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
