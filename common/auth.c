/* auth.c: CURVE key files and the ZAP handler (ZeroMQ RFC 27) that authenticates the clients
 * of a CURVE master against an allow list. Without a handler libzmq's CURVE server encrypts
 * but accepts any client key. */
#include "common/auth.h"

#include <errno.h>
#include <fcntl.h>
#include <ini.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zmq.h>

#include "common/log.h"
#include "common/thread.h"
#include "common/xalloc.h"

#define S_ZAP_ENDPOINT "inproc://zeromq.zap.01"
#define S_POLL_MS 100           /* how soon the handler notices auth_zap_stop */

/* ---- key files ---- */

static int s_key_ok(const char *z85)
{
    uint8_t raw[32];
    return strlen(z85) == AUTH_KEY_LEN && zmq_z85_decode(raw, z85) != NULL;
}

static int s_write_file(const char *path, mode_t mode, const char *text, char *err, size_t errlen)
{
    int fd = open(path, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot create: %s", path, strerror(errno));
        return -1;
    }
    size_t len = strlen(text);
    ssize_t n = write(fd, text, len);
    int e = errno;
    if (close(fd) || n != (ssize_t)len) {
        snprintf(err, errlen, "%s: cannot write: %s", path, strerror(n < 0 ? e : errno));
        unlink(path);
        return -1;
    }
    return 0;
}

int auth_keygen(const char *path, char *err, size_t errlen)
{
    char pub[AUTH_KEY_LEN + 1], sec[AUTH_KEY_LEN + 1], text[256], pubpath[4096];
    if (zmq_curve_keypair(pub, sec)) {
        snprintf(err, errlen, "zmq_curve_keypair: %s", zmq_strerror(zmq_errno()));
        return -1;
    }
    if ((size_t)snprintf(pubpath, sizeof pubpath, "%s.pub", path) >= sizeof pubpath) {
        snprintf(err, errlen, "%s: path too long", path);
        return -1;
    }
    snprintf(text, sizeof text, "# spacetime-farm CURVE key pair: keep it secret\n[curve]\n"
             "public = %s\nsecret = %s\n", pub, sec);
    if (s_write_file(path, 0600, text, err, errlen)) return -1;
    snprintf(text, sizeof text, "# spacetime-farm CURVE public key\n[curve]\npublic = %s\n", pub);
    if (s_write_file(pubpath, 0644, text, err, errlen)) {
        unlink(path);
        return -1;
    }
    return 0;
}

typedef struct {
    FILE *f;
    int line;                   /* physical line last handed to libinih */
    auth_keys_t *one;             /* auth_read_keys: the file's keys */
    char (*list)[AUTH_KEY_LEN + 1]; /* the allow list: every public key */
    size_t n;
    int fail_line;              /* our first complaint, at this line (0 = none) */
    char msg[160];
} s_parse;

static void s_complain(s_parse *p, const char *fmt, const char *arg)
{
    if (p->fail_line) return;   /* the first one is the one reported */
    snprintf(p->msg, sizeof p->msg, fmt, arg);
    p->fail_line = p->line;
}

/* libinih's reader, one whole physical line per call, so that our line count is libinih's:
 * a line too long for its buffer is refused rather than split into lines that do not exist. */
static char *s_reader(char *str, int num, void *user)
{
    s_parse *p = user;
    if (p->fail_line || !fgets(str, num, p->f)) return NULL;
    p->line++;
    size_t len = strlen(str);
    if (len == (size_t)num - 1 && str[len - 1] != '\n' && !feof(p->f)) {
        s_complain(p, "line longer than %s characters", "198");
        return NULL;
    }
    return str;
}

static int s_on_key(void *user, const char *section, const char *name, const char *value)
{
    s_parse *p = user;
    if (strcmp(section, "curve") != 0) {
        s_complain(p, "unknown section [%s] (expected [curve])", section);
        return 0;
    }
    int pub = strcmp(name, "public") == 0, sec = strcmp(name, "secret") == 0;
    if (!pub && !sec) {
        s_complain(p, "unknown key '%s' (expected public, secret)", name);
        return 0;
    }
    if (!s_key_ok(value)) {
        s_complain(p, "%s: not a 40-character Z85 CURVE key", name);
        return 0;
    }
    if (sec && !p->one) {
        /* an allow list is public: a key pair's file would leave a secret with the master */
        s_complain(p, "a %s key in an allow list (concatenate the .pub files)", name);
        return 0;
    }
    if (p->one) {
        snprintf(pub ? p->one->public_key : p->one->secret_key, AUTH_KEY_LEN + 1, "%s", value);
    } else {
        if (p->n == AUTH_MAX_ALLOWED) {
            s_complain(p, "more than %s keys", "4096");
            return 0;
        }
        snprintf(p->list[p->n++], AUTH_KEY_LEN + 1, "%s", value);
    }
    return 1;
}

/* Parses the open file f (named path in messages) into p; returns 0 or -1 with the message. */
static int s_parse_stream(FILE *f, const char *path, s_parse *p, char *err, size_t errlen)
{
    p->f = f;
    int rc = ini_parse_stream(s_reader, p, s_on_key, p);
    int bad = ferror(p->f);
    p->f = NULL;
    if (bad) snprintf(err, errlen, "%s: read error", path);
    else if (p->fail_line && (rc <= 0 || rc >= p->fail_line))
        snprintf(err, errlen, "%s:%d: %s", path, p->fail_line, p->msg);
    else if (rc > 0) snprintf(err, errlen, "%s:%d: syntax error", path, rc);
    else if (rc < 0) snprintf(err, errlen, "%s: out of memory in the INI parser", path);
    else return 0;
    return -1;
}


int auth_read_keys(const char *path, int need_secret, auth_keys_t *k, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        memset(k, 0, sizeof *k);
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    int rc = auth_read_keys_stream(f, path, need_secret, k, err, errlen);
    fclose(f);
    return rc;
}

int auth_read_keys_stream(FILE *f, const char *path, int need_secret, auth_keys_t *k, char *err,
                          size_t errlen)
{
    memset(k, 0, sizeof *k);
    s_parse p = {.one = k};
    if (s_parse_stream(f, path, &p, err, errlen)) return -1;
    if (!k->public_key[0] || (need_secret && !k->secret_key[0])) {
        snprintf(err, errlen, "%s: no %s key under [curve]%s", path,
                 k->public_key[0] ? "secret" : "public",
                 need_secret ? " (a key pair from `stf keygen FILE` is needed)" : "");
        return -1;
    }
    if (!need_secret && k->secret_key[0]) {
        snprintf(err, errlen, "%s: holds a secret key; give the public key file (FILE.pub)", path);
        return -1;
    }
    char derived[AUTH_KEY_LEN + 1];
    if (k->secret_key[0] &&
        (zmq_curve_public(derived, k->secret_key) || strcmp(derived, k->public_key) != 0)) {
        snprintf(err, errlen, "%s: the public key is not the secret key's", path);
        return -1;
    }
    return 0;
}

int auth_read_allowed_stream(FILE *f, const char *path, char (*list)[AUTH_KEY_LEN + 1],
                             size_t *n, char *err, size_t errlen)
{
    s_parse p = {.list = list};
    *n = 0;
    if (s_parse_stream(f, path, &p, err, errlen)) return -1;
    if (!p.n) {
        snprintf(err, errlen, "%s: no public keys under [curve]", path);
        return -1;
    }
    *n = p.n;
    return 0;
}

/* ---- the ZAP handler ---- */

struct auth_zap {
    void *sock;                 /* REP on S_ZAP_ENDPOINT, used by the thread only */
    pthread_t thread;
    atomic_int stop;
    atomic_int failed;          /* the handler thread gave up */
    char (*allowed)[AUTH_KEY_LEN + 1];
    size_t nallowed;
};

size_t auth_zap_count(const auth_zap_t *z)
{
    return z->nallowed;
}

int auth_zap_failed(auth_zap_t *z)
{
    return z && atomic_load(&z->failed);
}

/* Receives one part into buf (NUL-terminated, truncated to cap - 1); returns its size or -1. */
static int s_part(void *sock, char *buf, size_t cap, int *more)
{
    int n = zmq_recv(sock, buf, cap - 1, 0);
    if (n < 0) return -1;
    buf[(size_t)n < cap - 1 ? (size_t)n : cap - 1] = '\0';
    int m = 0;
    size_t sz = sizeof m;
    if (zmq_getsockopt(sock, ZMQ_RCVMORE, &m, &sz)) return -1;
    *more = m;
    return n;
}

/* Answers one ZAP request. Returns -1 if the socket failed. */
static int s_answer(auth_zap_t *z)
{
    /* version, request id, domain, address, routing id, mechanism, then the credentials; any
     * further parts are drained (the request is then malformed, but its id is still echoed). */
    char part[7][256], junk[64];
    int len[7], more = 1, n = 0;
    while (more) {
        int got = s_part(z->sock, n < 7 ? part[n] : junk, n < 7 ? sizeof part[0] : sizeof junk, &more);
        if (got < 0) return -1;
        if (n < 7) len[n] = got;
        n++;
    }
    const char *status = "500", *text = "malformed ZAP request";
    char key[AUTH_KEY_LEN + 1] = "", user[AUTH_KEY_LEN + 16] = "";
    if (n == 7 && strcmp(part[0], "1.0") == 0 && strcmp(part[5], "CURVE") == 0 && len[6] == 32) {
        zmq_z85_encode(key, (const uint8_t *)part[6], 32);
        /* A key that is not listed still completes the handshake, marked in its User-Id, so
         * that the master sees its first message and can log whether a worker or a client
         * was refused (ZAP cannot tell: its identity frame is the master's own), and tell it
         * why. The master acts on nothing such a peer sends (auth_refused_key). */
        status = "200", text = "OK";
        snprintf(user, sizeof user, "%s%s", AUTH_REFUSED_PREFIX, key);
        for (size_t i = 0; i < z->nallowed; i++)
            if (strcmp(z->allowed[i], key) == 0) snprintf(user, sizeof user, "allowed");
    }
    if (status[0] != '2')
        log_warn("refused a CURVE handshake (%s): %s", n >= 4 ? part[3] : "?", text);
    size_t idlen = n >= 2 ? (size_t)len[1] : 0;
    if (idlen > sizeof part[1] - 1) idlen = sizeof part[1] - 1;
    const char *reply[6] = {"1.0", n >= 2 ? part[1] : "", status, text, user, ""};
    size_t rlen[6] = {3, idlen, 3, strlen(text), strlen(user), 0};
    for (int i = 0; i < 6; i++)
        if (zmq_send(z->sock, reply[i], rlen[i], i < 5 ? ZMQ_SNDMORE : 0) < 0) return -1;
    return 0;
}

static void *s_zap_run(void *arg)
{
    auth_zap_t *z = arg;
    while (!atomic_load(&z->stop)) {
        zmq_pollitem_t it = {z->sock, 0, ZMQ_POLLIN, 0};
        int r = zmq_poll(&it, 1, S_POLL_MS);
        if (r < 0 && zmq_errno() != EINTR) break;
        if (r > 0 && s_answer(z)) {
            log_error("ZAP handler: %s", zmq_strerror(zmq_errno()));
            break;
        }
    }
    /* Without the handler no CURVE client can get in: the master must notice and stop. */
    if (!atomic_load(&z->stop)) atomic_store(&z->failed, 1);
    return NULL;
}

auth_zap_t *auth_zap_start(void *ctx, const char *allow_path, int *bad_file, char *err,
                          size_t errlen)
{
    auth_zap_t *z = xcalloc(1, sizeof *z);
    z->allowed = xcalloc(AUTH_MAX_ALLOWED, sizeof *z->allowed);
    *bad_file = 1;
    FILE *f = fopen(allow_path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", allow_path, strerror(errno));
        goto fail;
    }
    int bad = auth_read_allowed_stream(f, allow_path, z->allowed, &z->nallowed, err, errlen);
    fclose(f);
    if (bad) goto fail;
    *bad_file = 0;
    if (!(z->sock = zmq_socket(ctx, ZMQ_REP))) {
        snprintf(err, errlen, "zmq_socket(REP): %s", zmq_strerror(zmq_errno()));
        goto fail;
    }
    int linger = 0;
    if (zmq_setsockopt(z->sock, ZMQ_LINGER, &linger, sizeof linger) ||
        zmq_bind(z->sock, S_ZAP_ENDPOINT)) {
        snprintf(err, errlen, "ZAP handler on %s: %s", S_ZAP_ENDPOINT, zmq_strerror(zmq_errno()));
        goto fail;
    }
    int rc = thread_start(&z->thread, s_zap_run, z);
    if (rc) {
        snprintf(err, errlen, "pthread_create: %s", strerror(rc));
        goto fail;
    }
    return z;
fail:
    if (z->sock && zmq_close(z->sock)) log_error("zmq_close: %s", zmq_strerror(zmq_errno()));
    free(z->allowed);
    free(z);
    return NULL;
}

void auth_zap_stop(auth_zap_t *z)
{
    if (!z) return;
    atomic_store(&z->stop, 1);
    pthread_join(z->thread, NULL);
    if (zmq_close(z->sock)) log_error("zmq_close: %s", zmq_strerror(zmq_errno()));
    free(z->allowed);
    free(z);
}

int auth_watch_event(auth_watch_t *w, int event, unsigned value, char *msg, size_t msglen)
{
    switch (event) {
    case ZMQ_EVENT_CONNECTED:
        w->connected = 1;
        return 0;
    case ZMQ_EVENT_HANDSHAKE_SUCCEEDED:
        w->connected = 0;
        w->failures = 0;
        return 0;
    case ZMQ_EVENT_DISCONNECTED:
    case ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL:
        /* A CURVE server that cannot open our HELLO (we hold another server key) just closes
         * the connection, and a mechanism mismatch may show as a broken pipe before its own
         * event: only a repeated failure of the handshake is taken as one. */
        if (event == ZMQ_EVENT_DISCONNECTED && !w->connected) return 0;
        w->connected = 0;
        if (++w->failures < AUTH_WATCH_TRIES) return 0;
        if (w->curve)
            snprintf(msg, msglen, "authentication failed: the master closed the connection during "
                     "the CURVE handshake %d times; check that --curve-server is this master's "
                     "public key (the .pub of its --curve-key), or whether it runs without CURVE "
                     "(then leave out --curve-key and --curve-server)", w->failures);
        else
            snprintf(msg, msglen, "authentication failed: the master closed the connection during "
                     "the handshake %d times; it may require CURVE: give --curve-key FILE and "
                     "--curve-server FILE.pub",
                     w->failures);
        return 1;
    case ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL:
        w->connected = 0;
        if (value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH && w->curve)
            snprintf(msg, msglen, "authentication failed: the master does not use CURVE; leave "
                     "out --curve-key and --curve-server ($STF_CURVE_KEY, $STF_CURVE_SERVER)");
        else if (value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH)
            snprintf(msg, msglen, "authentication failed: the master requires CURVE; give "
                     "--curve-key FILE (a key pair whose .pub the master's --curve-allow lists) "
                     "and --curve-server FILE.pub (the master's public key)");
        else
            snprintf(msg, msglen, "authentication failed: CURVE handshake error 0x%x; check "
                     "that --curve-server is this master's public key and --curve-key a key pair",
                     value);
        return 1;
    case ZMQ_EVENT_HANDSHAKE_FAILED_AUTH:
        w->connected = 0;
        snprintf(msg, msglen, "authentication failed: the master refused this key (ZAP status "
                 "%u); its --curve-allow must list the .pub of --curve-key", value);
        return 1;
    default:
        return 0;
    }
}

const char *auth_refused_key(void *msg)
{
    const char *user = zmq_msg_gets((zmq_msg_t *)msg, "User-Id");
    if (!user || strncmp(user, AUTH_REFUSED_PREFIX, strlen(AUTH_REFUSED_PREFIX))) return NULL;
    return user + strlen(AUTH_REFUSED_PREFIX);
}
