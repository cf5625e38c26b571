/* endpoint.h: checks a ZeroMQ endpoint string before anything binds or connects to it, so that
 * a typo is an error rather than a socket somewhere else (libzmq reads "tcp://h:80x" as port 80). */
#ifndef STF_ENDPOINT_H
#define STF_ENDPOINT_H
#include <stddef.h>

#define ENDPOINT_IPC_MAX 107    /* an ipc:// path must fit sockaddr_un.sun_path with its NUL */

/* Checks endpoint. Accepted:
 *   tcp://HOST:PORT    HOST a name or interface (letters, digits, '-', '.', '_'), an IPv4
 *                      address, or [IPv6]; "*" (every interface) only when binding; PORT a
 *                      whole number 1..65535 in decimal
 *   ipc://PATH         PATH non-empty, at most ENDPOINT_IPC_MAX bytes
 *   inproc://NAME      NAME non-empty
 * for_bind: the endpoint is to be bound (allows "*" as the host).
 * Returns 0, or -1 with "endpoint 'EP': why" in err. */
int endpoint_check(const char *endpoint, int for_bind, char *err, size_t errlen);

#define ENDPOINT_RESOLVE_LATER 1

/* For a checked tcp:// endpoint to connect to: resolves its host name (getaddrinfo; an address
 * or an ipc/inproc endpoint needs nothing), since libzmq retries an unresolvable name silently
 * for ever. Returns 0, or with "EP: host H does not resolve: why" in err -1 when the name does
 * not exist (EAI_NONAME, EAI_FAIL, ...) or ENDPOINT_RESOLVE_LATER when the resolver could not
 * answer now (EAI_AGAIN). */
int endpoint_resolve(const char *endpoint, char *err, size_t errlen);

#endif
