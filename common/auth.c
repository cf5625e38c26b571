/* auth.c: CURVE key files and the ZAP handler (ZeroMQ RFC 27) that authenticates the clients
 * of a CURVE master against an allow list. Without a handler libzmq's CURVE server encrypts
 * but accepts any client key. */
#include "auth.h"

#include <errno.h>
#include <fcntl.h>
#include <ini.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zmq.h>

#include "log.h"
#include "xalloc.h"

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
    auth_keys *one;             /* auth_read_keys: the file's keys */
    char (*list)[AUTH_KEY_LEN + 1]; /* the allow list: every public key */
    size_t n;
    char msg[160];
} s_parse;

static int s_on_key(void *user, const char *section, const char *name, const char *value)
{
    s_parse *p = user;
    if (strcmp(section, "curve") != 0) {
        snprintf(p->msg, sizeof p->msg, "unknown section [%s] (expected [curve])", section);
        return 0;
    }
    int pub = strcmp(name, "public") == 0, sec = strcmp(name, "secret") == 0;
    if (!pub && !sec) {
        snprintf(p->msg, sizeof p->msg, "unknown key '%s' (expected public, secret)", name);
        return 0;
    }
    if (!s_key_ok(value)) {
        snprintf(p->msg, sizeof p->msg, "%s: not a 40-character Z85 CURVE key", name);
        return 0;
    }
    if (p->one) {
        snprintf(pub ? p->one->public_key : p->one->secret_key, AUTH_KEY_LEN + 1, "%s", value);
    } else if (pub) {
        if (p->n == AUTH_MAX_ALLOWED) {
            snprintf(p->msg, sizeof p->msg, "more than %d keys", AUTH_MAX_ALLOWED);
            return 0;
        }
        snprintf(p->list[p->n++], AUTH_KEY_LEN + 1, "%s", value);
    }
    return 1;
}

/* Parses path into p; returns 0 or -1 with the message. */
static int s_parse_file(const char *path, s_parse *p, char *err, size_t errlen)
{
    int rc = ini_parse(path, s_on_key, p);
    if (rc == -1) snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
    else if (rc == -2) snprintf(err, errlen, "%s: out of memory in the INI parser", path);
    else if (rc > 0) snprintf(err, errlen, "%s:%d: %s", path, rc, p->msg[0] ? p->msg : "syntax error");
    return rc ? -1 : 0;
}

int auth_read_keys(const char *path, int need_secret, auth_keys *k, char *err, size_t errlen)
{
    memset(k, 0, sizeof *k);
    s_parse p = {.one = k};
    if (s_parse_file(path, &p, err, errlen)) return -1;
    if (!k->public_key[0] || (need_secret && !k->secret_key[0])) {
        snprintf(err, errlen, "%s: no %s key under [curve]%s", path,
                 k->public_key[0] ? "secret" : "public",
                 need_secret ? " (a key pair from `stf keygen FILE` is needed)" : "");
        return -1;
    }
    return 0;
}

/* ---- the ZAP handler ---- */

struct auth_zap {
    void *sock;                 /* REP on S_ZAP_ENDPOINT, used by the thread only */
    pthread_t thread;
    atomic_int stop;
    char (*allowed)[AUTH_KEY_LEN + 1];
    size_t nallowed;
};

size_t auth_zap_count(const auth_zap *z)
{
    return z->nallowed;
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
static int s_answer(auth_zap *z)
{
    /* version, request id, domain, address, routing id, mechanism, then the credentials. */
    char part[7][256];
    int len[7], more = 1, n = 0;
    while (more && n < 7) {
        if ((len[n] = s_part(z->sock, part[n], sizeof part[n], &more)) < 0) return -1;
        n++;
    }
    while (more) {              /* a malformed request: drain it, then refuse it */
        char junk[64];
        if (s_part(z->sock, junk, sizeof junk, &more) < 0) return -1;
        n = 0;
    }
    const char *status = "400", *text = "unknown client key";
    char key[AUTH_KEY_LEN + 1] = "";
    if (n == 7 && strcmp(part[0], "1.0") == 0 && strcmp(part[5], "CURVE") == 0 && len[6] == 32) {
        zmq_z85_encode(key, (const uint8_t *)part[6], 32);
        for (size_t i = 0; i < z->nallowed; i++)
            if (strcmp(z->allowed[i], key) == 0) status = "200", text = "OK";
    } else {
        text = "malformed ZAP request or not CURVE";
    }
    if (status[0] != '2') log_warn("refused a client (%s): %s", n >= 4 ? part[3] : "?", key[0] ? key : text);
    const char *reply[6] = {"1.0", n >= 2 ? part[1] : "", status, text, "", ""};
    size_t rlen[6] = {3, n >= 2 ? (size_t)len[1] : 0, 3, strlen(text), 0, 0};
    if (n >= 2 && rlen[1] > sizeof part[1] - 1) rlen[1] = sizeof part[1] - 1;
    for (int i = 0; i < 6; i++)
        if (zmq_send(z->sock, reply[i], rlen[i], i < 5 ? ZMQ_SNDMORE : 0) < 0) return -1;
    return 0;
}

static void *s_zap_run(void *arg)
{
    auth_zap *z = arg;
    while (!atomic_load(&z->stop)) {
        zmq_pollitem_t it = {z->sock, 0, ZMQ_POLLIN, 0};
        int r = zmq_poll(&it, 1, S_POLL_MS);
        if (r < 0 && zmq_errno() != EINTR) break;
        if (r > 0 && s_answer(z)) {
            if (zmq_errno() == ETERM) break;
            log_error("ZAP handler: %s", zmq_strerror(zmq_errno()));
            break;
        }
    }
    return NULL;
}

auth_zap *auth_zap_start(void *ctx, const char *allow_path, char *err, size_t errlen)
{
    auth_zap *z = xcalloc(1, sizeof *z);
    z->allowed = xcalloc(AUTH_MAX_ALLOWED, sizeof *z->allowed);
    s_parse p = {.list = z->allowed};
    if (s_parse_file(allow_path, &p, err, errlen)) goto fail;
    z->nallowed = p.n;
    if (!z->nallowed) {
        snprintf(err, errlen, "%s: no public keys under [curve]", allow_path);
        goto fail;
    }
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
    /* The handler never takes SIGINT/SIGTERM: the main loop's poll must see them. */
    sigset_t block, old;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &block, &old);
    int rc = pthread_create(&z->thread, NULL, s_zap_run, z);
    pthread_sigmask(SIG_SETMASK, &old, NULL);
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

void auth_zap_stop(auth_zap *z)
{
    if (!z) return;
    atomic_store(&z->stop, 1);
    pthread_join(z->thread, NULL);
    if (zmq_close(z->sock)) log_error("zmq_close: %s", zmq_strerror(zmq_errno()));
    free(z->allowed);
    free(z);
}
