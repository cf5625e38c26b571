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

#endif
