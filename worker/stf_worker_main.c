/* stf_worker_main.c: bin/stf-worker, a render node. The main thread owns the DEALER to the
 * master (HELLO/READY, Paranoid Pirate heartbeats, reconnect with backoff, BYE on a signal);
 * a render thread owns the frame cache and renders each tile on every thread of the process's
 * pool (worker/pool.c), the next tile queued behind it, so heartbeats never wait on a tile. */
#include "common/args.h"
#include "common/auth.h"
#include "common/clock.h"
#include "common/endpoint.h"
#include "common/log.h"
#include "common/thread.h"
#include "protocol/proto.h"
#include "common/transport.h"
#include "worker/frames.h"
#include "worker/pool.h"
#include "common/xalloc.h"
#include <errno.h>
#include <inttypes.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>
#include <zmq.h>

#define S_PIPE_EP "inproc://stf-worker-render"
#define S_DEFAULT_CREDIT 2
#define S_MAX_NAME 255
#define S_DRAIN_MAX 64      /* messages taken from one socket per wake-up, so neither starves */
#define S_BYE_LINGER_MS 1000
#define S_MAX_GIVE_UP 2592000   /* --give-up's largest value, 30 days in seconds */

static const char s_usage[] =
    "usage: stf-worker [--connect EP] [--threads N] [--credit N] [--heartbeat-ms MS] [--name NAME]\n"
    "                  [--give-up S] [--curve-key FILE --curve-server FILE.pub] [--verbose]\n"
    "\n"
    "Connects to an stf-master, caches the scenes and frames it sends (the last "
    ARGS_STR(FRAMES_JOBS) " jobs and the\n"
    "last " ARGS_STR(FRAMES_CACHE) " frames, one copy shared by all threads) and renders the tiles it hands out one at a\n"
    "time, every render thread taking rows of the tile as it frees up. Reconnects with backoff\n"
    "(" ARGS_STR(PROTO_RECONNECT_MIN_MS) " ms .. " ARGS_STR(PROTO_RECONNECT_MAX_MS)
    " ms, so that it rejoins a master that comes back within about a second\n"
    "however long it was away) when the master goes silent; SIGINT or SIGTERM tells the\n"
    "master BYE and exits.\n"
    "\n"
    "options:\n"
    "  --connect EP        master endpoint (default " TRANSPORT_DEFAULT_ENDPOINT ")\n"
    "  --threads N         render threads, 1.." ARGS_STR(POOL_MAX_THREADS)
    " (default: the CPUs this process may run on,\n"
    "                      as taskset, cgroups or Slurm allow); the master is told both\n"
    "                      (stf workers: threads=N, cores=those CPUs)\n"
    "  --credit N          tiles per thread the master may keep in flight here, 1.."
    ARGS_STR(PROTO_MAX_CREDIT) "\n"
    "                      (default " ARGS_STR(S_DEFAULT_CREDIT)
    "; the master keeps credit x threads, at most " ARGS_STR(PROTO_MAX_HELD) ")\n"
    "  --heartbeat-ms MS   heartbeat interval until the master's WELCOME gives its own (which\n"
    "                      is then used), " ARGS_STR(PROTO_MIN_HEARTBEAT_MS) ".."
    ARGS_STR(PROTO_MAX_HEARTBEAT_MS) " (default " ARGS_STR(PROTO_HEARTBEAT_MS) "); the master is taken for\n"
    "                      gone after " ARGS_STR(PROTO_HEARTBEAT_LIVENESS) " intervals of silence\n"
    "  --name NAME         worker name shown by `stf workers` (default HOST:PID)\n"
    "  --give-up S         exit 1 if no master has answered S seconds after the start, 0.."
    ARGS_STR(S_MAX_GIVE_UP) "\n"
    "                      (default 0: wait for ever); once one has, a silent master is\n"
    "                      waited for as ever (a batch job's workers free their nodes when\n"
    "                      the master is unreachable instead of idling to the time limit)\n"
    "  --curve-key FILE    CURVE: this worker's key pair (stf keygen FILE), whose FILE.pub\n"
    "                      the master's --curve-allow must list\n"
    "  --curve-server FILE the master's public key file (its --curve-key's .pub)\n"
    "  --verbose           debug messages on stderr\n"
    "  --help              this text\n"
    "\n"
    "exit codes: 0 stopped by SIGINT/SIGTERM, 1 transport or internal failure, refused\n"
    "            by a CURVE master (the message says what to check), or --give-up's time\n"
    "            passed without a master, 2 bad command line,\n"
    "            also a --connect host that does not resolve at start (\"host H does not\n"
    "            resolve\"; a resolver that cannot answer, or a host that stops resolving\n"
    "            after the worker joined, is retried every " ARGS_STR(PROTO_RECONNECT_MAX_MS) " ms, saying so)\n";

static volatile sig_atomic_t s_stop;

static void s_on_signal(int sig)
{
    (void)sig;
    s_stop = 1;
}

/* The render thread and its end of the pipe. Messages on the pipe are two frames,
 * [u32 epoch][proto message]; a single empty frame tells the thread to quit. epoch numbers
 * the connection to the master, so tiles queued before a reconnect are skipped and their
 * results dropped: the master requeued them when the worker said HELLO again. */
typedef struct {
    void *pipe;
    pool_t *pool;           /* renders every tile */
    atomic_uint epoch;
    atomic_int quit;
    atomic_int failed;      /* the thread stopped on a pipe error */
} s_render;

static int s_pipe_recv(void *pipe, zmq_msg_t *msg, int flags, const char *who)
{
    if (zmq_msg_recv(msg, pipe, flags) >= 0) return 0;
    if (zmq_errno() == EAGAIN) return TRANSPORT_EAGAIN;
    log_error("%s: render pipe receive: %s", who, zmq_strerror(zmq_errno()));
    return -1;
}

/* Reads one pipe message: returns 0 with *epoch and payload, 1 for the quit frame, 2 for
 * something malformed (drained), TRANSPORT_EAGAIN or -1. */
static int s_pipe_take(void *pipe, int flags, unsigned *epoch, zmq_msg_t *payload, const char *who)
{
    zmq_msg_t head;
    transport_msg_init(&head);
    int rc = s_pipe_recv(pipe, &head, flags, who);
    if (rc) {
        transport_msg_close(&head);
        return rc;
    }
    int more = zmq_msg_more(&head);
    size_t hlen = zmq_msg_size(&head);
    if (hlen == sizeof(uint32_t)) {
        uint32_t e;
        memcpy(&e, zmq_msg_data(&head), sizeof e);
        *epoch = e;
    }
    transport_msg_close(&head);
    if (!more) return hlen == 0 ? 1 : 2;
    rc = s_pipe_recv(pipe, payload, 0, who);
    if (rc) return -1;
    if (zmq_msg_more(payload) || hlen != sizeof(uint32_t)) {
        while (zmq_msg_more(payload))
            if (s_pipe_recv(pipe, payload, 0, who)) return -1;
        return 2;
    }
    return 0;
}

/* Sends [epoch][data]; flags may be ZMQ_DONTWAIT. Returns 0, TRANSPORT_EAGAIN or -1. The
 * payload goes as a zmq_msg_t when msg is not NULL (moved, not copied), else as data. */
static int s_pipe_send(void *pipe, unsigned epoch, zmq_msg_t *msg, const void *data, size_t len,
                       int flags, const char *who)
{
    uint32_t e = epoch;
    int rc = zmq_send(pipe, &e, sizeof e, flags | ZMQ_SNDMORE);
    if (rc >= 0) rc = msg ? zmq_msg_send(msg, pipe, flags) : zmq_send(pipe, data, len, flags);
    if (rc >= 0) return 0;
    if (zmq_errno() == EAGAIN) return TRANSPORT_EAGAIN;
    log_error("%s: render pipe send: %s", who, zmq_strerror(zmq_errno()));
    return -1;
}

/* Sends every reply the frame handler has, each on the epoch of the message it answers.
 * Returns 0, or -1 on a pipe failure. */
static int s_replies(s_render *r, frames_t *w, proto_buf_t *reply)
{
    uint64_t tag;
    while (frames_reply(w, reply, &tag))
        if (s_pipe_send(r->pipe, (unsigned)tag, NULL, reply->data, reply->len, 0, "render thread"))
            return -1;
    return 0;
}

/* Takes messages as they come while tiles render: with a tile in flight it does not wait for
 * the next message but for that tile, so the pool always has the next tile's spans when the
 * master has sent it, and a frame's FRAME is decoded and its particle map built while the
 * last tiles of the frame before render. */
static int s_render_main(void *arg)
{
    s_render *r = arg;
    frames_t *w = frames_new(r->pool);
    proto_buf_t reply;
    proto_buf_init(&reply);
    zmq_msg_t msg;
    char err[256];
    for (;;) {
        transport_msg_init(&msg);
        unsigned epoch = 0;
        int rc = s_pipe_take(r->pipe, frames_in_flight(w) ? ZMQ_DONTWAIT : 0, &epoch, &msg,
                             "render thread");
        if (rc == TRANSPORT_EAGAIN) {
            transport_msg_close(&msg);
            frames_finish(w);
            if (s_replies(r, w, &reply)) {
                atomic_store(&r->failed, 1);
                break;
            }
            continue;
        }
        if (rc == 1 || rc < 0) {
            transport_msg_close(&msg);
            if (rc < 0) atomic_store(&r->failed, 1);
            break;
        }
        int type = 0;
        const void *data = zmq_msg_data(&msg);
        size_t len = zmq_msg_size(&msg);
        if (rc == 2 || atomic_load(&r->quit)) {
            transport_msg_close(&msg);
            continue;
        }
        /* JOBs and FRAMEs from an old connection still fill the caches; only tiles go stale */
        if (proto_peek_type(data, len, &type, err, sizeof err) == 0 && type == PROTO_TILE &&
            epoch != atomic_load(&r->epoch)) {
            log_debug("skipping a tile from before the reconnect");
            transport_msg_close(&msg);
            continue;
        }
        rc = frames_handle(w, data, len, epoch, err, sizeof err);
        transport_msg_close(&msg);
        if (rc < 0) log_warn("dropped a message from the master: %s", err);
        if (s_replies(r, w, &reply)) {
            atomic_store(&r->failed, 1);
            break;
        }
    }
    proto_buf_free(&reply);
    frames_free(w);
    return 0;
}

typedef struct {
    const char *endpoint;
    long credit, hb_ms, threads;
    long give_up_s;         /* --give-up: 0 waits for a first master for ever */
    char name[S_MAX_NAME + 1];
    auth_keys_t keys, server;     /* CURVE, when server.public_key is set */
} s_opts;

/* One connection's state in the main thread. */
typedef struct {
    void *sock;
    void *mon;              /* sock's monitor: a failed CURVE handshake shows only there */
    auth_watch_t watch;
    void *pipe;             /* main thread's end */
    s_render *render;
    unsigned epoch;
    double last_recv, last_send;
    double last_load;       /* when the latest LOAD went */
    long hb_ms;             /* heartbeat interval: ours until the master's WELCOME gives its own */
    int got_any;            /* the master said something on this connection */
    int ever;               /* a master said something since the start */
    const char *endpoint;   /* --connect's */
    long give_up_s;         /* --give-up: how long to wait for a first master; 0 for ever */
    double started;         /* when the worker started connecting */
    int waiting_logged;     /* "waiting for the master" was said on this connection */
    int queue_full_logged;  /* the send queue was full at the last send */
} s_conn;

enum { S_OUT_STOP, S_OUT_LOST, S_OUT_RESET, S_OUT_FAIL };

/* Sends a message to the master without blocking: a full queue drops it (the master's
 * heartbeat and task timeouts recover whatever was lost). Returns 0 or -1 on a socket error. */
static int s_send(s_conn *c, const void *data, size_t len, const char *what)
{
    char err[256];
    int rc = transport_send(c->sock, data, len, ZMQ_DONTWAIT, err, sizeof err);
    if (rc == TRANSPORT_EAGAIN) {
        /* Counted as sent, so that a full queue (a master that is not up yet) does not turn the
         * heartbeat wait into a busy loop. */
        if (!c->queue_full_logged) log_warn("send queue to the master is full: dropping a %s", what);
        c->queue_full_logged = 1;
        c->last_send = clock_now();
        return 0;
    }
    c->queue_full_logged = 0;
    if (rc) {
        log_error("sending %s: %s", what, err);
        return -1;
    }
    c->last_send = clock_now();
    return 0;
}

static int s_send_empty(s_conn *c, int type)
{
    proto_buf_t b;
    proto_buf_init(&b);
    int rc = proto_encode_empty(&b, type) ? -1 : s_send(c, b.data, b.len, proto_type_name(type));
    proto_buf_free(&b);
    return rc;
}

/* LOAD: this machine's name, load averages and memory (MemAvailable and MemTotal from
 * /proc/meminfo), for stf workers. What cannot be read is sent as 0. Returns 0 or -1 on a
 * socket error. */
static int s_send_load(s_conn *c)
{
    char host[256] = "";
    if (gethostname(host, sizeof host - 1) || !host[0]) snprintf(host, sizeof host, "unknown");
    proto_load_t m = {.host = host};
    double la[3];
    if (getloadavg(la, 3) == 3)
        for (int i = 0; i < 3; i++) m.load[i] = la[i] >= 0 ? la[i] : 0;
    FILE *f = fopen("/proc/meminfo", "r");
    if (f) {
        char line[256];
        unsigned long long kb;
        while (fgets(line, sizeof line, f)) {
            if (sscanf(line, "MemTotal: %llu kB", &kb) == 1) m.mem_total = kb * 1024;
            else if (sscanf(line, "MemAvailable: %llu kB", &kb) == 1) m.mem_free = kb * 1024;
        }
        fclose(f);
    }
    if (m.mem_free > m.mem_total) m.mem_free = m.mem_total;
    c->last_load = clock_now();
    proto_buf_t b;
    proto_buf_init(&b);
    int rc = proto_encode_load(&b, &m) ? -1 : s_send(c, b.data, b.len, "LOAD");
    proto_buf_free(&b);
    return rc;
}

static int s_greet(s_conn *c, const s_opts *o)
{
    proto_buf_t b;
    proto_buf_init(&b);
    int cpus = pool_cpus();   /* asked at every HELLO: `taskset -p` may have changed it */
    proto_hello_t h = {o->name, (uint32_t)getpid(),
                       (uint32_t)(cpus > PROTO_MAX_CORES ? PROTO_MAX_CORES : cpus),
                       (uint32_t)o->threads, NULL};
    proto_ready_t rd = {(uint32_t)o->credit};
    int rc = proto_encode_hello(&b, &h);
    if (rc == 0) rc = s_send(c, b.data, b.len, "HELLO");
    if (rc == 0) rc = proto_encode_ready(&b, &rd);
    if (rc == 0) rc = s_send(c, b.data, b.len, "READY");
    if (rc) log_error("cannot greet the master (%s)", rc < -1 ? proto_strerror(rc) : "send");
    proto_buf_free(&b);
    return rc ? -1 : 0;
}

/* Passes the render thread's results to the master; results of an older connection are
 * dropped. Returns 0 or -1. */
static int s_from_render(s_conn *c)
{
    for (int i = 0; i < S_DRAIN_MAX; i++) {
        zmq_msg_t msg;
        transport_msg_init(&msg);
        unsigned epoch = 0;
        int rc = s_pipe_take(c->pipe, ZMQ_DONTWAIT, &epoch, &msg, "main thread");
        if (rc == 0 && c->sock && epoch == c->epoch)
            rc = s_send(c, zmq_msg_data(&msg), zmq_msg_size(&msg), "RESULT");
        transport_msg_close(&msg);
        if (rc == TRANSPORT_EAGAIN) return 0;
        if (rc < 0) return -1;
    }
    return 0;
}

/* Handles one message from the master. Returns 0, 1 for DISCONNECT, or -1. */
static int s_from_master(s_conn *c, zmq_msg_t *msg)
{
    const void *data = zmq_msg_data(msg);
    size_t len = zmq_msg_size(msg);
    char err[256];
    int type;
    if (proto_peek_type(data, len, &type, err, sizeof err)) {
        log_warn("dropped a malformed message from the master: %s", err);
        return 0;
    }
    switch (type) {
    case PROTO_HEARTBEAT:
        return 0;
    case PROTO_WELCOME: {
        proto_welcome_t wm;
        if (proto_decode_welcome(data, len, &wm, err, sizeof err)) {
            log_warn("dropped a malformed WELCOME from the master: %s", err);
        } else if ((long)wm.heartbeat_ms != c->hb_ms) {
            log_info("the master's heartbeat is %u ms (ours %ld ms): using the master's",
                     wm.heartbeat_ms, c->hb_ms);
            c->hb_ms = (long)wm.heartbeat_ms;
        }
        return 0;
    }
    case PROTO_DISCONNECT:
        return 1;
    case PROTO_JOB:
    case PROTO_FRAME:
    case PROTO_FRAME_DELTA:
    case PROTO_TILE: {
        int rc = s_pipe_send(c->pipe, c->epoch, msg, NULL, 0, ZMQ_DONTWAIT, "main thread");
        if (rc == TRANSPORT_EAGAIN) {
            log_warn("render queue full: dropped a %s", proto_type_name(type));
            return 0;
        }
        return rc;
    }
    case PROTO_ERROR: {
        proto_reply_t r;
        if (proto_decode_reply(data, len, PROTO_ERROR, &r, err, sizeof err)) {
            log_warn("dropped a malformed ERROR from the master: %s", err);
        } else if (r.status == PROTO_ST_DENIED) {
            /* Our key is not let in: retrying cannot help until the master's list changes. */
            log_error("%s", r.message);
            proto_reply_free(&r);
            return -1;
        } else {
            log_warn("master says: %s", r.message);
            proto_reply_free(&r);
        }
        return 0;
    }
    default:
        log_warn("dropped an unexpected %s from the master", proto_type_name(type));
        return 0;
    }
}

/* Runs one connection until a signal (S_OUT_STOP), master silence (S_OUT_LOST), a DISCONNECT
 * (S_OUT_RESET) or a socket failure (S_OUT_FAIL). */
static int s_session(s_conn *c)
{
    char err[512]; /* room for the longest "authentication failed: ..." */
    for (;;) {
        const double hb = (double)c->hb_ms / 1000.0;
        const double dead = hb * PROTO_HEARTBEAT_LIVENESS;
        if (s_stop) return S_OUT_STOP;
        if (atomic_load(&c->render->failed)) return S_OUT_FAIL;
        double now = clock_now();
        if (now - c->last_recv > dead) {
            /* Silence only means a dead master once it has spoken on this connection. Before
             * that the master may not be up yet: libzmq keeps connecting and delivers the queued
             * HELLO, and a new socket would only leave the master a stale registration. */
            if (c->got_any) return S_OUT_LOST;
            if (!c->ever && c->give_up_s > 0 && now - c->started >= (double)c->give_up_s) {
                log_error("no master answered at %s in %ld s (--give-up); giving up",
                          c->endpoint, c->give_up_s);
                return S_OUT_FAIL;
            }
            if (!c->waiting_logged) log_info("no answer from the master yet; waiting for it");
            c->waiting_logged = 1;
            c->last_recv = now;
        }
        /* LOAD goes on the heartbeat clock, busy or not, once the master has answered; it
         * counts as a heartbeat too. */
        if (c->got_any && now - c->last_load >= hb && s_send_load(c)) return S_OUT_FAIL;
        if (now - c->last_send >= hb && s_send_empty(c, PROTO_HEARTBEAT)) return S_OUT_FAIL;
        double next = c->last_send + hb;
        if (c->got_any && c->last_load + hb < next) next = c->last_load + hb;
        if (c->last_recv + dead < next) next = c->last_recv + dead;
        long wait_ms = (long)((next - clock_now()) * 1000.0) + 1;
        if (wait_ms < 0) wait_ms = 0;

        zmq_pollitem_t items[3] = {{c->sock, 0, ZMQ_POLLIN, 0}, {c->pipe, 0, ZMQ_POLLIN, 0},
                                   {c->mon, 0, ZMQ_POLLIN, 0}};
        int n = transport_poll(items, c->mon ? 3 : 2, wait_ms, err, sizeof err);
        if (n < 0) {
            log_error("%s", err);
            return S_OUT_FAIL;
        }
        if (n == 0) continue;
        transport_event_t ev;
        int mr = 0;
        while (c->mon && (items[2].revents & ZMQ_POLLIN) &&
               (mr = transport_monitor_read(c->mon, &ev, err, sizeof err)) == 1)
            if (auth_watch_event(&c->watch, ev.event, ev.value, err, sizeof err)) {
                /* A key or mechanism mismatch does not fix itself: say so once, and stop. */
                log_error("%s", err);
                return S_OUT_FAIL;
            }
        if (mr < 0) log_warn("%s", err);
        if ((items[1].revents & ZMQ_POLLIN) && s_from_render(c)) return S_OUT_FAIL;
        if (!(items[0].revents & ZMQ_POLLIN)) continue;
        for (int i = 0; i < S_DRAIN_MAX; i++) {
            zmq_msg_t msg;
            transport_msg_init(&msg);
            int rc = transport_recv(c->sock, &msg, ZMQ_DONTWAIT, err, sizeof err);
            if (rc == 0 || rc == TRANSPORT_EFRAMING) {
                /* any message, even a bad one, shows that the master is alive */
                c->last_recv = clock_now();
                if (!c->got_any && c->waiting_logged) log_info("the master answered; joined");
                c->got_any = 1;
                c->ever = 1;
            }
            if (rc == 0) rc = s_from_master(c, &msg);
            else if (rc == TRANSPORT_EFRAMING) log_warn("dropped a multipart message: %s", err);
            else if (rc == -1) log_error("%s", err);
            transport_msg_close(&msg);
            if (rc == TRANSPORT_EAGAIN) break;
            if (rc == 1) return S_OUT_RESET;
            if (rc == -1) return S_OUT_FAIL;
        }
    }
}

/* Sleeps ms while still draining (and dropping) render results, so the render thread never
 * blocks on the pipe. Returns 0, or -1 on a pipe failure. A signal ends the wait early. */
static int s_backoff(s_conn *c, long ms)
{
    char err[256];
    double end = clock_now() + (double)ms / 1000.0;
    while (!s_stop && !atomic_load(&c->render->failed)) {
        long left = (long)((end - clock_now()) * 1000.0);
        if (left <= 0) return 0;
        zmq_pollitem_t items[1] = {{c->pipe, 0, ZMQ_POLLIN, 0}};
        int n = transport_poll(items, 1, left, err, sizeof err);
        if (n < 0) {
            log_error("%s", err);
            return -1;
        }
        if (n > 0 && s_from_render(c)) return -1;
    }
    return 0;
}

static void s_close_now(s_conn *c)
{
    int zero = 0;
    /* HELLOs queued for a master that never answered must not reach a later one */
    if (c->sock && zmq_setsockopt(c->sock, ZMQ_LINGER, &zero, sizeof zero))
        log_warn("ZMQ_LINGER: %s", zmq_strerror(zmq_errno()));
    transport_monitor_close(c->sock, &c->mon);
    transport_close(&c->sock);
}

/* Connects, greets and serves until a signal; reconnects after silence. Returns an exit code. */
static int s_run(void *ctx, s_conn *c, const s_opts *o)
{
    transport_opts_t to;
    transport_opts_init(&to);
    to.linger_ms = S_BYE_LINGER_MS;
    to.max_msg = PROTO_MAX_MSG;
    /* While the master is away libzmq keeps trying to connect, backing off from MIN to MAX. */
    to.reconnect_min_ms = PROTO_RECONNECT_MIN_MS;
    to.reconnect_max_ms = PROTO_RECONNECT_MAX_MS;
    if (o->server.public_key[0]) {
        to.curve_server_public = o->server.public_key;
        to.curve_public = o->keys.public_key;
        to.curve_secret = o->keys.secret_key;
    }
    to.monitor = &c->mon;
    c->watch.curve = o->server.public_key[0] != 0;
    c->give_up_s = o->give_up_s;
    c->started = clock_now();
    c->endpoint = o->endpoint;
    long backoff = PROTO_RECONNECT_MIN_MS;
    char err[256];
    for (int first = 1;; first = 0) {
        /* libzmq would retry a name that does not resolve for ever, without a word. At start
         * that is a typo or a host that does not exist: exit 2, naming it. A resolver that
         * cannot answer now, or a name that stops resolving after it did (the master was
         * there), is retried, saying so at once and then once a minute. */
        for (long tries = 0;; tries++) {
            int r = endpoint_resolve(o->endpoint, err, sizeof err);
            if (r == 0) break;
            if (r < 0 && first) {
                log_error("--connect %s", err);
                return STF_EXIT_USAGE;
            }
            if (tries % (60000 / PROTO_RECONNECT_MAX_MS) == 0)
                log_warn("--connect %s; trying again every %d ms", err, PROTO_RECONNECT_MAX_MS);
            if (s_backoff(c, PROTO_RECONNECT_MAX_MS)) return STF_EXIT_FAIL;
            if (s_stop) return STF_EXIT_OK;
        }
        c->watch.connected = 0;
        c->sock = transport_dealer_connect(ctx, o->endpoint, &to, err, sizeof err);
        if (!c->sock) {
            log_error("--connect %s: %s", o->endpoint, err);
            return first ? STF_EXIT_USAGE : STF_EXIT_FAIL;
        }
        c->epoch++;
        atomic_store(&c->render->epoch, c->epoch);
        c->last_recv = c->last_send = clock_now();
        c->got_any = 0;
        c->waiting_logged = 0;
        c->hb_ms = o->hb_ms;
        log_info("connecting to %s as %s (cores=%d threads=%ld)", o->endpoint, o->name, pool_cpus(),
                 o->threads);
        int out = s_greet(c, o) ? S_OUT_FAIL : s_session(c);
        if (out == S_OUT_STOP) {
            log_info("stopping: telling the master BYE");
            int rc = s_send_empty(c, PROTO_BYE);
            transport_monitor_close(c->sock, &c->mon);
            transport_close(&c->sock);  /* lingers so that the BYE gets out */
            return rc ? STF_EXIT_FAIL : STF_EXIT_OK;
        }
        s_close_now(c);
        if (out == S_OUT_FAIL) return STF_EXIT_FAIL;
        if (out == S_OUT_RESET) {
            log_info("master asked for a reconnect");
            continue;
        }
        if (c->got_any) backoff = PROTO_RECONNECT_MIN_MS;
        log_warn("master silent for %ld ms; reconnecting in %ld ms",
                 c->hb_ms * PROTO_HEARTBEAT_LIVENESS, backoff);
        if (s_backoff(c, backoff)) return STF_EXIT_FAIL;
        if (s_stop) return STF_EXIT_OK;   /* nobody is listening for a BYE */
        backoff = backoff * 2 > PROTO_RECONNECT_MAX_MS ? PROTO_RECONNECT_MAX_MS
                                                            : backoff * 2;
    }
}

/* Parses argv into o. Returns -1 to exit 0 (--help), 0 to run, or STF_EXIT_USAGE. */
static int s_parse(int argc, char **argv, s_opts *o)
{
    o->endpoint = TRANSPORT_DEFAULT_ENDPOINT;
    o->credit = S_DEFAULT_CREDIT;
    o->threads = pool_default_threads();
    o->hb_ms = PROTO_HEARTBEAT_MS;
    o->give_up_s = 0;
    o->name[0] = '\0';
    memset(&o->keys, 0, sizeof o->keys);
    memset(&o->server, 0, sizeof o->server);
    const char *key_path = NULL, *server_path = NULL;
    char err[512];
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            fputs(s_usage, stdout);
            return -1;
        } else if (strcmp(a, "--verbose") == 0) {
            log_set_verbose(1);
        } else if (strcmp(a, "--connect") == 0 && v) {
            o->endpoint = v;
            i++;
        } else if (strcmp(a, "--credit") == 0 && v) {
            if (args_option_int(a, v, 1, PROTO_MAX_CREDIT, &o->credit, err, sizeof err)) {
                log_error("%s", err);
                return STF_EXIT_USAGE;
            }
            i++;
        } else if (strcmp(a, "--threads") == 0 && v) {
            if (args_option_int(a, v, 1, POOL_MAX_THREADS, &o->threads, err, sizeof err)) {
                log_error("%s", err);
                return STF_EXIT_USAGE;
            }
            i++;
        } else if (strcmp(a, "--heartbeat-ms") == 0 && v) {
            if (args_option_int(a, v, PROTO_MIN_HEARTBEAT_MS, PROTO_MAX_HEARTBEAT_MS, &o->hb_ms, err,
                                sizeof err)) {
                log_error("%s", err);
                return STF_EXIT_USAGE;
            }
            i++;
        } else if (strcmp(a, "--give-up") == 0 && v) {
            if (args_option_int(a, v, 0, S_MAX_GIVE_UP, &o->give_up_s, err, sizeof err)) {
                log_error("%s", err);
                return STF_EXIT_USAGE;
            }
            i++;
        } else if (strcmp(a, "--name") == 0 && v) {
            if (!*v || strlen(v) > S_MAX_NAME) {
                log_error("--name: expected 1..%d characters", S_MAX_NAME);
                return STF_EXIT_USAGE;
            }
            snprintf(o->name, sizeof o->name, "%s", v);
            i++;
        } else if (strcmp(a, "--curve-key") == 0 && v) {
            key_path = argv[++i];
        } else if (strcmp(a, "--curve-server") == 0 && v) {
            server_path = argv[++i];
        } else {
            static const char *const with_value[] = {"--connect", "--credit", "--threads",
                                                     "--heartbeat-ms", "--name", "--curve-key",
                                                     "--curve-server", "--give-up"};
            for (size_t k = 0; k < sizeof with_value / sizeof with_value[0]; k++)
                if (!strcmp(a, with_value[k])) {
                    log_error("%s needs a value (see stf-worker --help)", a);
                    return STF_EXIT_USAGE;
                }
            static const char *const known[] = {"--connect", "--credit", "--threads",
                "--heartbeat-ms", "--name", "--curve-key", "--curve-server", "--verbose",
                "--give-up", "--help", NULL};
            args_unknown_option(a, known, err, sizeof err);
            log_error("%s (see stf-worker --help)", err);
            return STF_EXIT_USAGE;
        }
    }
    if (endpoint_check(o->endpoint, 0, err, sizeof err)) {
        log_error("--connect: %s", err);
        return STF_EXIT_USAGE;
    }
    if (!key_path != !server_path) {
        log_error("--curve-key and --curve-server go together (see stf-worker --help)");
        return STF_EXIT_USAGE;
    }
    if (key_path && (auth_read_keys(key_path, 1, &o->keys, err, sizeof err) ||
                     auth_read_keys(server_path, 0, &o->server, err, sizeof err))) {
        log_error("%s", err);
        return STF_EXIT_USAGE;
    }
    if (!o->name[0]) {
        char host[128];
        if (gethostname(host, sizeof host)) snprintf(host, sizeof host, "localhost");
        host[sizeof host - 1] = '\0';
        snprintf(o->name, sizeof o->name, "%s:%ld", host, (long)getpid());
    }
    return 0;
}

/* Both ends of the render pipe, bound and connected in this thread before the render
 * thread starts (thrd_create is the memory barrier that lets it take its socket). No
 * high-water mark: the master's credit already bounds the tiles in flight, and with credit
 * scaled by the threads it may exceed ZeroMQ's default of 1000 messages, past which the
 * main thread would drop tiles. */
static int s_pipe_open(void *ctx, void **mine, void **theirs)
{
    int zero = 0;
    *mine = zmq_socket(ctx, ZMQ_PAIR);
    *theirs = zmq_socket(ctx, ZMQ_PAIR);
    if (!*mine || !*theirs || zmq_setsockopt(*mine, ZMQ_SNDHWM, &zero, sizeof zero) ||
        zmq_setsockopt(*mine, ZMQ_RCVHWM, &zero, sizeof zero) ||
        zmq_setsockopt(*theirs, ZMQ_SNDHWM, &zero, sizeof zero) ||
        zmq_setsockopt(*theirs, ZMQ_RCVHWM, &zero, sizeof zero) || zmq_bind(*mine, S_PIPE_EP) ||
        zmq_connect(*theirs, S_PIPE_EP)) {
        log_error("render pipe: %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    log_set_program("stf-worker");
    log_set_timestamps(1);
    s_opts o;
    int rc = s_parse(argc, argv, &o);
    if (rc) return rc < 0 ? STF_EXIT_OK : rc;

    /* No SA_RESTART: a signal must interrupt zmq_poll (EINTR) for the loop to see the flag. */
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = s_on_signal;
    sigemptyset(&sa.sa_mask);
    if (sigaction(SIGINT, &sa, NULL) || sigaction(SIGTERM, &sa, NULL)) {
        log_error("sigaction: %s", strerror(errno));
        return STF_EXIT_FAIL;
    }
    /* Threads inherit the mask: blocked while libzmq's and the render thread start, so the
     * signals go to the main thread, the one that polls. */
    sigset_t old;
    thread_block_signals(&old);

    rc = STF_EXIT_FAIL;
    char err[256];
    s_render render = {.pool = pool_new((int)o.threads, err, sizeof err)};
    if (!render.pool) {
        log_error("%s", err);
        return STF_EXIT_FAIL;
    }
    atomic_init(&render.epoch, 0);
    atomic_init(&render.quit, 0);
    atomic_init(&render.failed, 0);
    s_conn c = {.render = &render};
    thrd_t th;
    int started = 0;
    void *ctx = zmq_ctx_new();
    if (!ctx) {
        log_error("zmq_ctx_new: %s", zmq_strerror(zmq_errno()));
        pool_free(render.pool);
        return STF_EXIT_FAIL;
    }
    if (s_pipe_open(ctx, &c.pipe, &render.pipe) == 0) {
        started = thrd_create(&th, s_render_main, &render) == thrd_success;
        if (!started) log_error("cannot start the render thread");
    }
    thread_unblock_signals(&old);
    if (started) rc = s_run(ctx, &c, &o);

    if (started) {
        /* a tile being rendered is abandoned, but render_tile cannot be interrupted */
        atomic_store(&render.quit, 1);
        if (zmq_send(c.pipe, "", 0, 0) < 0) {
            /* the thread still holds its socket, so zmq_ctx_term would wait forever */
            log_error("render pipe send: %s", zmq_strerror(zmq_errno()));
            return STF_EXIT_FAIL;
        }
        thrd_join(th, NULL);
    }
    transport_monitor_close(c.sock, &c.mon);
    transport_close(&c.sock);
    transport_close(&c.pipe);
    transport_close(&render.pipe);
    if (zmq_ctx_term(ctx)) log_error("zmq_ctx_term: %s", zmq_strerror(zmq_errno()));
    pool_free(render.pool);
    return rc;
}
