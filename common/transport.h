/* transport.h: the ZeroMQ plumbing shared by bin/stf-master, bin/stf-worker and the client:
 * ROUTER (master, binds) and DEALER (worker/client, connects) sockets with the farm's options,
 * checked single-frame send/receive, a poll wrapper and the CURVE hook. The protocol's
 * timing and size limits come in as options (transport_opts_t). */
#ifndef STF_TRANSPORT_H
#define STF_TRANSPORT_H
#include <stddef.h>
#include <zmq.h>

#define TRANSPORT_DEFAULT_ENDPOINT "tcp://127.0.0.1:5555"
#define TRANSPORT_MAX_IDENTITY 255  /* libzmq's limit on a ROUTER peer identity */

/* Results besides 0 (OK) and -1 (error, message filled). */
enum {
    TRANSPORT_EAGAIN = -2,  /* nothing to receive now (non-blocking), or interrupted by a signal */
    TRANSPORT_EGONE = -3,   /* ROUTER send: peer unknown (EHOSTUNREACH) or full (EAGAIN); dropped */
    TRANSPORT_EFRAMING = -4 /* received something other than the expected frames; drained */
};

/* Socket options. Zero-initialise or transport_opts_init. The CURVE keys are Z85 strings
 * (40 characters, zmq_curve_keypair makes them); NULL leaves CURVE off.
 * - ROUTER: curve_secret set → CURVE server (clients must know curve_server_public).
 *   Without a ZAP handler (auth_zap_start) a CURVE server encrypts but accepts any client
 *   key.
 * - DEALER: curve_server_public set → CURVE client; curve_public/curve_secret are its own
 *   keypair (both required then). */
typedef struct {
    const char *curve_server_public;
    const char *curve_public;
    const char *curve_secret;
    int linger_ms;          /* ZMQ_LINGER on close: 0 for clients, ~1000 for a worker's BYE */
    int reconnect_min_ms;   /* > 0: libzmq's reconnect interval, doubled on each failed try ... */
    int reconnect_max_ms;   /* ... up to this (ZMQ_RECONNECT_IVL and ZMQ_RECONNECT_IVL_MAX) */
    size_t max_msg;         /* ZMQ_MAXMSGSIZE, required: longer messages drop their peer (the
                             * protocol layer knows the bound, e.g. PROTO_MAX_MSG) */
    void **monitor;         /* DEALER: if set, gets a transport_monitor_open socket, started
                             * before the connect so that no handshake event is missed */
} transport_opts_t;

/* ROUTER peer identity (the first frame of everything a ROUTER receives). */
typedef struct {
    unsigned char data[TRANSPORT_MAX_IDENTITY];
    size_t len;
} transport_peer_t;

void transport_opts_init(transport_opts_t *o);

/* Creates a ROUTER with ZMQ_ROUTER_MANDATORY, ZMQ_MAXMSGSIZE (o->max_msg) and the options,
 * and binds it to endpoint (which must pass endpoint_check first: nothing is made otherwise).
 * Returns the socket, or NULL with a message. */
void *transport_router_bind(void *ctx, const char *endpoint, const transport_opts_t *o, char *err,
                            size_t errlen);

/* Creates a DEALER with ZMQ_MAXMSGSIZE (o->max_msg) and the options, and connects it (the
 * endpoint must pass endpoint_check first). Returns the socket, or NULL with a message. */
void *transport_dealer_connect(void *ctx, const char *endpoint, const transport_opts_t *o,
                               char *err, size_t errlen);

/* zmq_msg_init and zmq_msg_close, checked. They can only fail on an invalid message (EFAULT),
 * a programming error with nothing to recover, so they abort with a message. */
void transport_msg_init(zmq_msg_t *m);
void transport_msg_close(zmq_msg_t *m);

/* Closes *sock (NULL-safe) and clears the pointer. */
void transport_close(void **sock);

/* DEALER: sends one single-frame message (copied). flags may be ZMQ_DONTWAIT. Returns 0,
 * TRANSPORT_EAGAIN (DONTWAIT and the queue is full) or -1 with a message. */
int transport_send(void *sock, const void *data, size_t len, int flags, char *err, size_t errlen);

/* DEALER: receives one message into msg (the caller transport_msg_init's it before and
 * transport_msg_close's it after). flags may be ZMQ_DONTWAIT. Returns 0, TRANSPORT_EAGAIN,
 * TRANSPORT_EFRAMING (a multipart message: drained, msg holds the first part) or -1. */
int transport_recv(void *sock, zmq_msg_t *msg, int flags, char *err, size_t errlen);

/* ROUTER: sends [peer][data] without blocking. Returns 0, TRANSPORT_EGONE (the peer is
 * unreachable or its queue is full: nothing was sent, the caller treats it as lost) or -1. */
int transport_router_send(void *sock, const transport_peer_t *peer, const void *data, size_t len,
                          char *err, size_t errlen);

/* ROUTER: receives [peer][payload] into *peer and msg (initialised by the caller as above).
 * flags may be ZMQ_DONTWAIT. Returns 0, TRANSPORT_EAGAIN, TRANSPORT_EFRAMING (not exactly two
 * frames: the rest is drained; *peer is valid when peer->len > 0) or -1. */
int transport_router_recv(void *sock, transport_peer_t *peer, zmq_msg_t *msg, int flags, char *err,
                          size_t errlen);

/* Socket monitor (zmq_socket_monitor): how a connection and its handshake went, which is the
 * only place libzmq says that a CURVE handshake failed. The events watched are CONNECTED,
 * DISCONNECTED, HANDSHAKE_SUCCEEDED and the HANDSHAKE_FAILED_* ones (stable API in 4.3). */
typedef struct {
    int event;              /* ZMQ_EVENT_* */
    unsigned value;         /* HANDSHAKE_FAILED_PROTOCOL: ZMQ_PROTOCOL_ERROR_*; _AUTH: the ZAP
                             * status code */
    char address[256];      /* the endpoint it concerns */
} transport_event_t;

/* Starts monitoring sock (before it connects or binds, so that no event is missed); returns
 * the PAIR socket to poll for events, or NULL with a message. */
void *transport_monitor_open(void *ctx, void *sock, char *err, size_t errlen);

/* Reads one event without blocking. Returns 1 (*ev filled), 0 (none waiting) or -1 with a
 * message. */
int transport_monitor_read(void *mon, transport_event_t *ev, char *err, size_t errlen);

/* Stops monitoring sock and closes *mon (NULL-safe; clears it). Call before closing sock. */
void transport_monitor_close(void *sock, void **mon);

/* zmq_poll with a millisecond timeout (-1 = forever). Returns the number of ready items, 0 on
 * timeout or a signal (EINTR), -1 with a message. */
int transport_poll(zmq_pollitem_t *items, int nitems, long timeout_ms, char *err, size_t errlen);

#endif
