/* transport.c: ROUTER/DEALER socket setup and checked single-frame send/receive over libzmq.
 * Every zmq_* result is checked: run-time failures are reported with zmq_strerror, and the
 * calls that can only fail on a programming error (zmq_msg_init/close, zmq_close) abort. */
#include "common/transport.h"
#include "common/endpoint.h"

#include <errno.h>
#include <stdint.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void transport_opts_init(transport_opts_t *o)
{
    memset(o, 0, sizeof *o);
}

static int s_setint(void *sock, int opt, int value, const char *name, char *err, size_t errlen)
{
    if (zmq_setsockopt(sock, opt, &value, sizeof value) == 0) return 0;
    snprintf(err, errlen, "zmq_setsockopt(%s): %s", name, zmq_strerror(zmq_errno()));
    return -1;
}

/* Sets a CURVE key given in Z85, passing the 32 decoded bytes so that no length convention
 * of libzmq's string form matters. */
static int s_setkey(void *sock, int opt, const char *z85, const char *name, char *err,
                    size_t errlen)
{
    uint8_t key[32];
    if (strlen(z85) != 40 || !zmq_z85_decode(key, z85)) {
        snprintf(err, errlen, "%s: not a 40-character Z85 CURVE key", name);
        return -1;
    }
    if (zmq_setsockopt(sock, opt, key, sizeof key) == 0) return 0;
    snprintf(err, errlen, "zmq_setsockopt(%s): %s", name, zmq_strerror(zmq_errno()));
    return -1;
}

/* Options common to both socket kinds. */
static int s_common(void *sock, const transport_opts_t *o, char *err, size_t errlen)
{
    if (!o || o->max_msg == 0) {
        snprintf(err, errlen, "transport: no maximum message size given");
        return -1;
    }
    int64_t maxmsg = (int64_t)o->max_msg;
    if (zmq_setsockopt(sock, ZMQ_MAXMSGSIZE, &maxmsg, sizeof maxmsg)) {
        snprintf(err, errlen, "zmq_setsockopt(ZMQ_MAXMSGSIZE): %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    if (s_setint(sock, ZMQ_LINGER, o->linger_ms, "ZMQ_LINGER", err, errlen)) return -1;
    if (o->reconnect_min_ms > 0 &&
        (s_setint(sock, ZMQ_RECONNECT_IVL, o->reconnect_min_ms, "ZMQ_RECONNECT_IVL", err, errlen) ||
         s_setint(sock, ZMQ_RECONNECT_IVL_MAX, o->reconnect_max_ms, "ZMQ_RECONNECT_IVL_MAX", err,
                  errlen)))
        return -1;
    return 0;
}

static int s_need_curve(char *err, size_t errlen)
{
    if (zmq_has("curve")) return 0;
    snprintf(err, errlen, "CURVE keys given but this libzmq has no CURVE support");
    return -1;
}

/* 1 if a process listens on the ipc:// endpoint's socket file. libzmq's bind removes whatever
 * file is at the path first, so a second master on a path in use would take it over, and the
 * first would be left unreachable with no message; tcp's bind says EADDRINUSE instead. A file
 * nobody listens on (a crashed master's) refuses a connection and may be replaced. Abstract
 * names (ipc://@name) cannot be replaced: their bind fails by itself. */
static int s_ipc_in_use(const char *endpoint)
{
    const char *path = endpoint + 6;
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    if (strncmp(endpoint, "ipc://", 6) || path[0] == '@' || strlen(path) >= sizeof a.sun_path) return 0;
    memcpy(a.sun_path, path, strlen(path) + 1);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return 0;       /* cannot tell: bind decides */
    int used = connect(fd, (const struct sockaddr *)&a, sizeof a) == 0;
    close(fd);
    return used;
}

void *transport_router_bind(void *ctx, const char *endpoint, const transport_opts_t *o, char *err,
                            size_t errlen)
{
    if (endpoint_check(endpoint, 1, err, errlen)) return NULL;
    if (s_ipc_in_use(endpoint)) {
        snprintf(err, errlen, "bind %s: %s (another process listens on it)", endpoint, strerror(EADDRINUSE));
        return NULL;
    }
    void *sock = zmq_socket(ctx, ZMQ_ROUTER);
    if (!sock) {
        snprintf(err, errlen, "zmq_socket(ROUTER): %s", zmq_strerror(zmq_errno()));
        return NULL;
    }
    if (s_common(sock, o, err, errlen) ||
        s_setint(sock, ZMQ_ROUTER_MANDATORY, 1, "ZMQ_ROUTER_MANDATORY", err, errlen))
        goto fail;
    if (o->curve_secret) {
        if (s_need_curve(err, errlen) ||
            s_setint(sock, ZMQ_CURVE_SERVER, 1, "ZMQ_CURVE_SERVER", err, errlen) ||
            s_setkey(sock, ZMQ_CURVE_SECRETKEY, o->curve_secret, "ZMQ_CURVE_SECRETKEY", err, errlen))
            goto fail;
    }
    if (zmq_bind(sock, endpoint)) {
        snprintf(err, errlen, "bind %s: %s", endpoint, zmq_strerror(zmq_errno()));
        goto fail;
    }
    return sock;
fail:
    transport_close(&sock);
    return NULL;
}

void *transport_dealer_connect(void *ctx, const char *endpoint, const transport_opts_t *o,
                               char *err, size_t errlen)
{
    if (endpoint_check(endpoint, 0, err, errlen)) return NULL;
    void *sock = zmq_socket(ctx, ZMQ_DEALER);
    if (!sock) {
        snprintf(err, errlen, "zmq_socket(DEALER): %s", zmq_strerror(zmq_errno()));
        return NULL;
    }
    if (s_common(sock, o, err, errlen)) goto fail;
    if (o->curve_server_public) {
        if (!o->curve_public || !o->curve_secret) {
            snprintf(err, errlen, "CURVE client needs its own public and secret keys");
            goto fail;
        }
        if (s_need_curve(err, errlen) ||
            s_setkey(sock, ZMQ_CURVE_SERVERKEY, o->curve_server_public, "ZMQ_CURVE_SERVERKEY", err,
                     errlen) ||
            s_setkey(sock, ZMQ_CURVE_PUBLICKEY, o->curve_public, "ZMQ_CURVE_PUBLICKEY", err, errlen) ||
            s_setkey(sock, ZMQ_CURVE_SECRETKEY, o->curve_secret, "ZMQ_CURVE_SECRETKEY", err, errlen))
            goto fail;
    }
    if (o->monitor && !(*o->monitor = transport_monitor_open(ctx, sock, err, errlen))) goto fail;
    if (zmq_connect(sock, endpoint)) {
        snprintf(err, errlen, "connect %s: %s", endpoint, zmq_strerror(zmq_errno()));
        goto fail;
    }
    return sock;
fail:
    if (o->monitor) transport_monitor_close(sock, o->monitor);
    transport_close(&sock);
    return NULL;
}

static void s_bug(const char *call)
{
    fprintf(stderr, "stf: bug: %s: %s\n", call, zmq_strerror(zmq_errno()));
    abort();
}

void transport_msg_init(zmq_msg_t *m)
{
    if (zmq_msg_init(m)) s_bug("zmq_msg_init");
}

void transport_msg_close(zmq_msg_t *m)
{
    if (zmq_msg_close(m)) s_bug("zmq_msg_close");
}

void transport_close(void **sock)
{
    if (!sock || !*sock) return;
    if (zmq_close(*sock)) s_bug("zmq_close");   /* only fails on a non-socket */
    *sock = NULL;
}

int transport_send(void *sock, const void *data, size_t len, int flags, char *err, size_t errlen)
{
    for (;;) {
        if (zmq_send(sock, data, len, flags) >= 0) return 0;
        if (zmq_errno() == EINTR && !(flags & ZMQ_DONTWAIT)) continue;
        if (zmq_errno() == EAGAIN || zmq_errno() == EINTR) return TRANSPORT_EAGAIN;
        snprintf(err, errlen, "zmq_send: %s", zmq_strerror(zmq_errno()));
        return -1;
    }
}

static int s_more(void *sock)
{
    int more = 0;
    size_t sz = sizeof more;
    if (zmq_getsockopt(sock, ZMQ_RCVMORE, &more, &sz)) return 0;
    return more;
}

/* Discards the remaining parts of a multipart message (they are already queued whole). */
static void s_drain(void *sock)
{
    while (s_more(sock)) {
        zmq_msg_t m;
        transport_msg_init(&m);
        int r = zmq_msg_recv(&m, sock, ZMQ_DONTWAIT);
        transport_msg_close(&m);
        if (r < 0) break;
    }
}

/* A later part of a message (in_message) is already queued: a signal then must not lose the
 * message, so EINTR retries; on the first part it returns, so the caller sees the signal. */
static int s_recv_part(void *sock, zmq_msg_t *msg, int flags, int in_message, char *err,
                       size_t errlen)
{
    for (;;) {
        if (zmq_msg_recv(msg, sock, flags) >= 0) return 0;
        if (zmq_errno() == EINTR && in_message) continue;
        if (zmq_errno() == EAGAIN || zmq_errno() == EINTR) return TRANSPORT_EAGAIN;
        snprintf(err, errlen, "zmq_msg_recv: %s", zmq_strerror(zmq_errno()));
        return -1;
    }
}

int transport_recv(void *sock, zmq_msg_t *msg, int flags, char *err, size_t errlen)
{
    int r = s_recv_part(sock, msg, flags, 0, err, errlen);
    if (r) return r;
    if (s_more(sock)) {
        s_drain(sock);
        snprintf(err, errlen, "multipart message (expected one frame)");
        return TRANSPORT_EFRAMING;
    }
    return 0;
}

int transport_router_send(void *sock, const transport_peer_t *peer, const void *data, size_t len,
                          char *err, size_t errlen)
{
    /* With ROUTER_MANDATORY an unroutable or full peer fails on the identity frame, before
     * anything is queued, so a failed send never leaves half a message behind. */
    if (zmq_send(sock, peer->data, peer->len, ZMQ_SNDMORE | ZMQ_DONTWAIT) < 0) {
        if (zmq_errno() == EHOSTUNREACH || zmq_errno() == EAGAIN) {
            snprintf(err, errlen, "peer unreachable or full: %s", zmq_strerror(zmq_errno()));
            return TRANSPORT_EGONE;
        }
        snprintf(err, errlen, "zmq_send(identity): %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    if (zmq_send(sock, data, len, ZMQ_DONTWAIT) < 0) {
        if (zmq_errno() == EHOSTUNREACH || zmq_errno() == EAGAIN) {
            snprintf(err, errlen, "peer unreachable or full: %s", zmq_strerror(zmq_errno()));
            return TRANSPORT_EGONE;
        }
        snprintf(err, errlen, "zmq_send(payload): %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    return 0;
}

int transport_router_recv(void *sock, transport_peer_t *peer, zmq_msg_t *msg, int flags, char *err,
                          size_t errlen)
{
    peer->len = 0;
    int r = s_recv_part(sock, msg, flags, 0, err, errlen);
    if (r) return r;
    size_t n = zmq_msg_size(msg);
    if (n == 0 || n > sizeof peer->data || !s_more(sock)) {
        s_drain(sock);
        snprintf(err, errlen, "ROUTER message without identity and payload frames");
        return TRANSPORT_EFRAMING;
    }
    memcpy(peer->data, zmq_msg_data(msg), n);
    peer->len = n;
    transport_msg_close(msg);
    transport_msg_init(msg);
    /* The rest of a multipart message is already here, so this cannot block. */
    r = s_recv_part(sock, msg, 0, 1, err, errlen);
    if (r) return r == TRANSPORT_EAGAIN ? TRANSPORT_EFRAMING : r;
    if (s_more(sock)) {
        s_drain(sock);
        snprintf(err, errlen, "multipart message (expected one payload frame)");
        return TRANSPORT_EFRAMING;
    }
    return 0;
}

void *transport_monitor_open(void *ctx, void *sock, char *err, size_t errlen)
{
    char ep[64];
    snprintf(ep, sizeof ep, "inproc://stf-monitor-%p", sock);
    int events = ZMQ_EVENT_CONNECTED | ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_SUCCEEDED |
                 ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                 ZMQ_EVENT_HANDSHAKE_FAILED_AUTH;
    if (zmq_socket_monitor(sock, ep, events)) {
        snprintf(err, errlen, "zmq_socket_monitor: %s", zmq_strerror(zmq_errno()));
        return NULL;
    }
    void *mon = zmq_socket(ctx, ZMQ_PAIR);
    if (!mon) {
        snprintf(err, errlen, "zmq_socket(PAIR): %s", zmq_strerror(zmq_errno()));
        goto fail;
    }
    int zero = 0;
    if (zmq_setsockopt(mon, ZMQ_LINGER, &zero, sizeof zero) || zmq_connect(mon, ep)) {
        snprintf(err, errlen, "monitor connect %s: %s", ep, zmq_strerror(zmq_errno()));
        goto fail;
    }
    return mon;
fail:
    transport_close(&mon);
    if (zmq_socket_monitor(sock, NULL, 0)) {}   /* stopping cannot fail on a live socket */
    return NULL;
}

int transport_monitor_read(void *mon, transport_event_t *ev, char *err, size_t errlen)
{
    /* Two frames: u16 event and u32 value (host order), then the endpoint. */
    unsigned char head[6];
    int n = zmq_recv(mon, head, sizeof head, ZMQ_DONTWAIT);
    if (n < 0) {
        if (zmq_errno() == EAGAIN || zmq_errno() == EINTR) return 0;
        snprintf(err, errlen, "socket monitor: %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    uint16_t e;
    uint32_t v;
    memcpy(&e, head, 2);
    memcpy(&v, head + 2, 4);
    ev->event = e;
    ev->value = v;
    ev->address[0] = '\0';
    if (s_more(mon)) {
        int a = zmq_recv(mon, ev->address, sizeof ev->address - 1, 0);
        ev->address[a < 0 ? 0 : (size_t)a < sizeof ev->address - 1 ? (size_t)a : sizeof ev->address - 1] = '\0';
        s_drain(mon);
    }
    return n == (int)sizeof head ? 1 : 0;
}

void transport_monitor_close(void *sock, void **mon)
{
    if (!mon || !*mon) return;
    if (sock && zmq_socket_monitor(sock, NULL, 0)) {}   /* a closed socket has no monitor left */
    transport_close(mon);
}

int transport_poll(zmq_pollitem_t *items, int nitems, long timeout_ms, char *err, size_t errlen)
{
    int r = zmq_poll(items, nitems, timeout_ms);
    if (r >= 0) return r;
    if (zmq_errno() == EINTR) return 0;
    snprintf(err, errlen, "zmq_poll: %s", zmq_strerror(zmq_errno()));
    return -1;
}
