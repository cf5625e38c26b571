/* endpoint.c: ZeroMQ endpoint syntax checks (scheme, host, port) done before bind/connect. */
#include "common/endpoint.h"
#include <netdb.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>

static int s_fail(const char *ep, char *err, size_t errlen, const char *why)
{
    snprintf(err, errlen, "endpoint '%s': %s", ep, why);
    return -1;
}

/* A whole decimal number 1..65535, nothing else (no sign, no blanks, no "*"). */
static int s_port_ok(const char *p)
{
    size_t n = strlen(p);
    if (n == 0 || n > 5 || strspn(p, "0123456789") != n || p[0] == '0') return 0;
    long v = 0;
    for (const char *c = p; *c; c++) v = v * 10 + (*c - '0');
    return v >= 1 && v <= 65535;
}

/* A host name or interface name: labels of letters, digits, '-' and '_' separated by dots. This
 * also admits dotted IPv4 addresses, which the resolver checks further. */
static int s_name_ok(const char *h, size_t n)
{
    if (n == 0 || n > 253 || h[0] == '.' || h[n - 1] == '.' || h[0] == '-') return 0;
    for (size_t i = 0; i < n; i++) {
        char c = h[i];
        int ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                 c == '-' || c == '_' || (c == '.' && h[i + 1] != '.');
        if (!ok) return 0;
    }
    return 1;
}

static int s_ipv6_ok(const char *h, size_t n)
{
    if (n < 2) return 0;
    for (size_t i = 0; i < n; i++) {
        char c = h[i];
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F') ||
              c == ':' || c == '.'))
            return 0;
    }
    return memchr(h, ':', n) != NULL;
}

static int s_tcp(const char *ep, const char *rest, int for_bind, char *err, size_t errlen)
{
    const char *colon;
    size_t hlen;
    const char *host = rest;
    if (rest[0] == '[') {
        const char *close = strchr(rest, ']');
        if (!close || close[1] != ':')
            return s_fail(ep, err, errlen, "expected tcp://[IPv6]:PORT");
        host = rest + 1;
        hlen = (size_t)(close - host);
        if (!s_ipv6_ok(host, hlen)) return s_fail(ep, err, errlen, "malformed IPv6 address");
        colon = close + 1;
    } else {
        colon = strrchr(rest, ':');
        if (!colon) return s_fail(ep, err, errlen, "expected tcp://HOST:PORT (no port)");
        hlen = (size_t)(colon - rest);
        if (hlen == 0) return s_fail(ep, err, errlen, "expected tcp://HOST:PORT (no host)");
        if (hlen == 1 && host[0] == '*') {
            if (!for_bind)
                return s_fail(ep, err, errlen, "'*' (every interface) is only for binding; "
                                               "name the master's host");
        } else if (memchr(host, ':', hlen)) {
            return s_fail(ep, err, errlen, "an IPv6 address goes in brackets: tcp://[::1]:PORT");
        } else if (!s_name_ok(host, hlen)) {
            return s_fail(ep, err, errlen, "malformed host (letters, digits, '-', '_', '.')");
        }
    }
    if (!s_port_ok(colon + 1))
        return s_fail(ep, err, errlen, "the port must be a whole number 1..65535");
    return 0;
}

int endpoint_check(const char *ep, int for_bind, char *err, size_t errlen)
{
    if (!ep || !*ep) return s_fail(ep ? ep : "", err, errlen, "empty");
    const char *sep = strstr(ep, "://");
    if (!sep) return s_fail(ep, err, errlen, "expected SCHEME://ADDRESS (tcp, ipc or inproc)");
    size_t slen = (size_t)(sep - ep);
    const char *rest = sep + 3;
    if (slen == 3 && !strncmp(ep, "tcp", 3)) return s_tcp(ep, rest, for_bind, err, errlen);
    if (slen == 3 && !strncmp(ep, "ipc", 3)) {
        if (!*rest) return s_fail(ep, err, errlen, "empty ipc path");
        if (strlen(rest) > ENDPOINT_IPC_MAX)
            return s_fail(ep, err, errlen, "ipc path longer than 107 bytes (the socket address limit)");
        return 0;
    }
    if (slen == 6 && !strncmp(ep, "inproc", 6)) {
        if (!*rest) return s_fail(ep, err, errlen, "empty inproc name");
        return 0;
    }
    return s_fail(ep, err, errlen, "unsupported scheme (tcp, ipc or inproc)");
}

int endpoint_resolve(const char *ep, char *err, size_t errlen)
{
    if (strncmp(ep, "tcp://", 6) != 0 || ep[6] == '[') return 0;
    const char *host = ep + 6, *colon = strrchr(host, ':');
    if (!colon || colon == host || (colon - host == 1 && host[0] == '*')) return 0;
    char name[256];
    snprintf(name, sizeof name, "%.*s", (int)(colon - host), host);
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_socktype = SOCK_STREAM;
    int rc = getaddrinfo(name, NULL, &hints, &res);
    if (rc == 0) {
        freeaddrinfo(res);
        return 0;
    }
    snprintf(err, errlen, "%s: host %s does not resolve: %s", ep, name, gai_strerror(rc));
    /* A server that could not answer may answer later; a name it says does not exist will
     * not come into being by itself. */
    return rc == EAI_AGAIN ? ENDPOINT_RESOLVE_LATER : -1;
}
