/* proto.c: encoders and bounds-checked decoders of every wire message. Decoders are written to
 * be fuzzed: each length is checked against the bytes left before it is used, and every
 * encoder runs the same consistency checks as its decoder, so what we send is what we accept. */
#include "protocol/proto.h"
#include "common/args.h"
#include "common/xalloc.h"
#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char s_magic[4] = {'S', 'T', 'F', '1'};

/* Byte-exact sizes of the fixed parts of list records; counts are checked against them. */
#define S_JOB_MIN 120
#define S_WORKER_MIN 88
#define S_EVENT_MIN 24

/* ---- errors ---- */

static int s_errf(char *err, size_t errlen, int rc, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static int s_errf(char *err, size_t errlen, int rc, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
    return rc;
}

const char *proto_type_name(int type)
{
    static const char *const names[PROTO_TYPE_END] = {
        [PROTO_HELLO] = "HELLO", [PROTO_READY] = "READY", [PROTO_HEARTBEAT] = "HEARTBEAT",
        [PROTO_BYE] = "BYE", [PROTO_DISCONNECT] = "DISCONNECT", [PROTO_FRAME] = "FRAME",
        [PROTO_TILE] = "TILE", [PROTO_RESULT] = "RESULT", [PROTO_TILE_FAILED] = "TILE_FAILED",
        [PROTO_SUBMIT] = "SUBMIT", [PROTO_SUBMIT_REPLY] = "SUBMIT_REPLY",
        [PROTO_STATUS] = "STATUS", [PROTO_STATUS_REPLY] = "STATUS_REPLY",
        [PROTO_CANCEL] = "CANCEL", [PROTO_CANCEL_REPLY] = "CANCEL_REPLY",
        [PROTO_WORKERS] = "WORKERS", [PROTO_WORKERS_REPLY] = "WORKERS_REPLY",
        [PROTO_ERROR] = "ERROR", [PROTO_WELCOME] = "WELCOME", [PROTO_JOB] = "JOB",
        [PROTO_LOGS] = "LOGS", [PROTO_LOGS_REPLY] = "LOGS_REPLY",
        [PROTO_FRAME_DELTA] = "FRAME_DELTA",
        [PROTO_CONTROL] = "CONTROL", [PROTO_CONTROL_REPLY] = "CONTROL_REPLY",
        [PROTO_LOAD] = "LOAD",
    };
    if (type <= 0 || type >= PROTO_TYPE_END) return "unknown";
    return names[type];
}

const char *proto_strerror(int code)
{
    switch (code) {
    case 0: return "ok";
    case PROTO_ETRUNC: return "truncated message";
    case PROTO_ELONG: return "oversized message or trailing bytes";
    case PROTO_EMAGIC: return "bad magic";
    case PROTO_EVERSION: return "protocol version mismatch";
    case PROTO_ETYPE: return "unexpected message type";
    case PROTO_EINVAL: return "inconsistent message";
    default: return "unknown error";
    }
}

/* ---- little-endian bytes ---- */

static uint16_t s_le16(const unsigned char *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static uint32_t s_le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static uint64_t s_le64(const unsigned char *p)
{
    return (uint64_t)s_le32(p) | (uint64_t)s_le32(p + 4) << 32;
}

static float s_f32_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static void s_store32(unsigned char *p, uint32_t u)
{
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(u >> (8 * i));
}

static uint32_t s_bits_f32(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return u;
}

/* ---- writer ---- */

void proto_buf_init(proto_buf_t *b) { memset(b, 0, sizeof *b); }

void proto_buf_free(proto_buf_t *b)
{
    if (!b) return;
    free(b->data);
    proto_buf_init(b);
}

/* Returns room for n more bytes at b->data + b->len; the caller advances len. */
static unsigned char *s_room(proto_buf_t *b, size_t n)
{
    if (n > b->cap - b->len) {
        size_t cap = b->cap ? b->cap : 256;
        while (cap - b->len < n) cap *= 2;
        b->data = xrealloc(b->data, cap);
        b->cap = cap;
    }
    return b->data + b->len;
}

static void s_put_u16(proto_buf_t *b, uint16_t v)
{
    unsigned char *p = s_room(b, 2);
    p[0] = (unsigned char)v;
    p[1] = (unsigned char)(v >> 8);
    b->len += 2;
}

static void s_put_u32(proto_buf_t *b, uint32_t v)
{
    s_store32(s_room(b, 4), v);
    b->len += 4;
}

static void s_put_i32(proto_buf_t *b, int32_t v) { s_put_u32(b, (uint32_t)v); }

static void s_put_u64(proto_buf_t *b, uint64_t v)
{
    s_put_u32(b, (uint32_t)v);
    s_put_u32(b, (uint32_t)(v >> 32));
}

static void s_put_f64(proto_buf_t *b, double v)
{
    uint64_t u;
    memcpy(&u, &v, 8);
    s_put_u64(b, u);
}

static void s_put_f32s(proto_buf_t *b, const float *v, size_t n)
{
    unsigned char *p = s_room(b, 4 * n);
    for (size_t i = 0; i < n; i++) s_store32(p + 4 * i, s_bits_f32(v[i]));
    b->len += 4 * n;
}

static void s_put_u32s(proto_buf_t *b, const uint32_t *v, size_t n)
{
    unsigned char *p = s_room(b, 4 * n);
    for (size_t i = 0; i < n; i++) s_store32(p + 4 * i, v[i]);
    b->len += 4 * n;
}

static void s_put_str(proto_buf_t *b, const char *s)
{
    size_t n = s ? strlen(s) : 0;
    s_put_u32(b, (uint32_t)n);
    if (n) memcpy(s_room(b, n), s, n);
    b->len += n;
}

static void s_begin(proto_buf_t *b, int type)
{
    b->len = 0;
    memcpy(s_room(b, 4), s_magic, 4);
    b->len = 4;
    s_put_u16(b, PROTO_VERSION);
    s_put_u16(b, (uint16_t)type);
    s_put_u32(b, 0);
}

/* Patches the payload length in. */
static int s_end(proto_buf_t *b)
{
    if (b->len > PROTO_MAX_MSG) {
        b->len = 0;
        return PROTO_ELONG;
    }
    s_store32(b->data + 8, (uint32_t)(b->len - PROTO_HEADER_SIZE));
    return 0;
}

static int s_enc_fail(proto_buf_t *b, int rc)
{
    b->len = 0;
    return rc;
}

/* ---- reader: the first error sticks, later reads return zeros and never touch memory ---- */

typedef struct {
    const unsigned char *p;
    size_t left;
    int rc;
    int type;
    char *err;
    size_t errlen;
    /* Decoded strings, one after the other: a string of n bytes takes n + 4 bytes of payload
     * and n + 1 here, so the payload's length is always room enough. */
    char *store;
    size_t store_used, payload;
} s_rd;

static void s_fail(s_rd *r, int rc, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void s_fail(s_rd *r, int rc, const char *fmt, ...)
{
    if (r->rc) return;
    r->rc = rc;
    int k = snprintf(r->err, r->errlen, "%s: ", proto_type_name(r->type));
    if (k < 0 || (size_t)k >= r->errlen) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err + k, r->errlen - (size_t)k, fmt, ap);
    va_end(ap);
}

static const unsigned char *s_take(s_rd *r, size_t n, const char *what)
{
    if (r->rc) return NULL;
    if (n > r->left) {
        s_fail(r, PROTO_ETRUNC, "truncated in %s (%zu bytes needed, %zu left)", what, n, r->left);
        return NULL;
    }
    const unsigned char *p = r->p;
    r->p += n;
    r->left -= n;
    return p;
}

static uint16_t s_rd_u16(s_rd *r, const char *what)
{
    const unsigned char *p = s_take(r, 2, what);
    return p ? s_le16(p) : 0;
}

static uint32_t s_rd_u32(s_rd *r, const char *what)
{
    const unsigned char *p = s_take(r, 4, what);
    return p ? s_le32(p) : 0;
}

static int32_t s_rd_i32(s_rd *r, const char *what) { return (int32_t)s_rd_u32(r, what); }

static uint64_t s_rd_u64(s_rd *r, const char *what)
{
    const unsigned char *p = s_take(r, 8, what);
    return p ? s_le64(p) : 0;
}

static double s_rd_f64(s_rd *r, const char *what)
{
    uint64_t u = s_rd_u64(r, what);
    double d;
    memcpy(&d, &u, 8);
    return d;
}

/* A NUL-terminated copy in r->store, or NULL after an error. */
static const char *s_rd_str(s_rd *r, const char *what)
{
    uint32_t n = s_rd_u32(r, what);
    if (r->rc) return NULL;
    if (n > PROTO_MAX_STR) {
        s_fail(r, PROTO_ELONG, "%s is %u bytes, limit %u", what, n, PROTO_MAX_STR);
        return NULL;
    }
    const unsigned char *p = s_take(r, n, what);
    if (!p) return NULL;
    if (memchr(p, 0, n)) {
        s_fail(r, PROTO_EINVAL, "%s contains a NUL byte", what);
        return NULL;
    }
    if (!r->store) r->store = xmalloc(r->payload);
    char *s = r->store + r->store_used;
    memcpy(s, p, n);
    s[n] = 0;
    r->store_used += (size_t)n + 1;
    return s;
}

/* Fails unless at least count records of min_size bytes remain: checked before allocating. */
static int s_count_ok(s_rd *r, uint64_t count, size_t min_size, const char *what)
{
    if (r->rc) return 0;
    if (count > r->left / min_size) {
        s_fail(r, PROTO_ETRUNC, "%" PRIu64 " %s need at least %zu bytes each, %zu left",
               count, what, min_size, r->left);
        return 0;
    }
    return 1;
}

int proto_peek_type(const void *data, size_t len, int *type, char *err, size_t errlen)
{
    const unsigned char *p = data;
    if (len > PROTO_MAX_MSG)
        return s_errf(err, errlen, PROTO_ELONG, "message of %zu bytes exceeds %u", len, PROTO_MAX_MSG);
    if (len < PROTO_HEADER_SIZE)
        return s_errf(err, errlen, PROTO_ETRUNC, "message of %zu bytes is shorter than a header", len);
    if (memcmp(p, s_magic, 4) != 0) return s_errf(err, errlen, PROTO_EMAGIC, "bad magic");
    unsigned version = s_le16(p + 4);
    if (version != PROTO_VERSION)
        return s_errf(err, errlen, PROTO_EVERSION, "peer speaks protocol version %u, we speak %u",
                      version, PROTO_VERSION);
    unsigned t = s_le16(p + 6);
    if (t == 0 || t >= PROTO_TYPE_END)
        return s_errf(err, errlen, PROTO_ETYPE, "unknown message type %u", t);
    uint32_t plen = s_le32(p + 8);
    if (plen > len - PROTO_HEADER_SIZE)
        return s_errf(err, errlen, PROTO_ETRUNC, "%s: payload says %u bytes, %zu present",
                      proto_type_name((int)t), plen, len - PROTO_HEADER_SIZE);
    if (plen < len - PROTO_HEADER_SIZE)
        return s_errf(err, errlen, PROTO_ELONG, "%s: payload says %u bytes, %zu present",
                      proto_type_name((int)t), plen, len - PROTO_HEADER_SIZE);
    *type = (int)t;
    return 0;
}

static void s_open(s_rd *r, const void *data, size_t len, int type, char *err, size_t errlen)
{
    int got = 0;
    r->p = (const unsigned char *)data + PROTO_HEADER_SIZE;
    r->left = len >= PROTO_HEADER_SIZE ? len - PROTO_HEADER_SIZE : 0;
    r->payload = r->left;
    r->store = NULL;
    r->store_used = 0;
    r->type = type;
    r->err = err;
    r->errlen = errlen;
    r->rc = proto_peek_type(data, len, &got, err, errlen);
    if (!r->rc && got != type)
        r->rc = s_errf(err, errlen, PROTO_ETYPE, "expected %s, got %s", proto_type_name(type),
                       proto_type_name(got));
}

/* The payload must be used up exactly; then the message's own checks run. */
static int s_close(s_rd *r, int check_rc)
{
    if (!r->rc && r->left)
        s_fail(r, PROTO_ELONG, "%zu trailing bytes after the last field", r->left);
    return r->rc ? r->rc : check_rc;
}

/* ---- shared field checks (used by encoders with err = NULL) ---- */

static int s_str_ok(const char *s)
{
    return !s || strlen(s) <= PROTO_MAX_STR;
}

static int s_check_rect(const proto_rect_t *rc, const char *msg, char *err, size_t errlen)
{
    if (rc->x0 < 0 || rc->y0 < 0 || rc->w < 1 || rc->h < 1 || rc->w > PROTO_MAX_DIM ||
        rc->h > PROTO_MAX_DIM || rc->x0 > PROTO_MAX_DIM - rc->w || rc->y0 > PROTO_MAX_DIM - rc->h ||
        (uint64_t)rc->w * (uint64_t)rc->h > PROTO_MAX_TILE_PIXELS)
        return s_errf(err, errlen, PROTO_EINVAL, "%s: bad rect x0=%d y0=%d w=%d h=%d", msg,
                      (int)rc->x0, (int)rc->y0, (int)rc->w, (int)rc->h);
    return 0;
}

/* ---- empty messages ---- */

static int s_is_empty_type(int type)
{
    return type == PROTO_HEARTBEAT || type == PROTO_BYE || type == PROTO_DISCONNECT ||
           type == PROTO_WORKERS;
}

int proto_encode_empty(proto_buf_t *b, int type)
{
    if (!s_is_empty_type(type)) return s_enc_fail(b, PROTO_ETYPE);
    s_begin(b, type);
    return s_end(b);
}

int proto_decode_empty(const void *data, size_t len, int type, char *err, size_t errlen)
{
    s_rd r;
    if (!s_is_empty_type(type))
        return s_errf(err, errlen, PROTO_ETYPE, "%s is not an empty message", proto_type_name(type));
    s_open(&r, data, len, type, err, errlen);
    return s_close(&r, 0);
}

/* ---- HELLO, READY ---- */

static int s_check_hello(const proto_hello_t *m, char *err, size_t errlen)
{
    if (!m->name || !m->name[0] || !s_str_ok(m->name))
        return s_errf(err, errlen, PROTO_EINVAL, "HELLO: empty or oversized worker name");
    if (m->pid == 0) return s_errf(err, errlen, PROTO_EINVAL, "HELLO: pid 0");
    if (m->cores < 1 || m->cores > PROTO_MAX_CORES)
        return s_errf(err, errlen, PROTO_EINVAL, "HELLO: %u cores", m->cores);
    if (m->threads < 1 || m->threads > PROTO_MAX_CORES)
        return s_errf(err, errlen, PROTO_EINVAL, "HELLO: %u threads", m->threads);
    return 0;
}

int proto_encode_hello(proto_buf_t *b, const proto_hello_t *m)
{
    int rc = s_check_hello(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_HELLO);
    s_put_str(b, m->name);
    s_put_u32(b, m->pid);
    s_put_u32(b, m->cores);
    s_put_u32(b, m->threads);
    return s_end(b);
}

int proto_decode_hello(const void *data, size_t len, proto_hello_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_HELLO, err, errlen);
    m->name = s_rd_str(&r, "name");
    m->pid = s_rd_u32(&r, "pid");
    m->cores = s_rd_u32(&r, "cores");
    m->threads = s_rd_u32(&r, "threads");
    m->store = r.store;
    int rc = s_close(&r, r.rc ? 0 : s_check_hello(m, err, errlen));
    if (rc) proto_hello_free(m);
    return rc;
}

void proto_hello_free(proto_hello_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

static int s_check_ready(const proto_ready_t *m, char *err, size_t errlen)
{
    if (m->credit > PROTO_MAX_CREDIT)
        return s_errf(err, errlen, PROTO_EINVAL, "READY: credit %u over %u", m->credit,
                      PROTO_MAX_CREDIT);
    return 0;
}

int proto_encode_ready(proto_buf_t *b, const proto_ready_t *m)
{
    int rc = s_check_ready(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_READY);
    s_put_u32(b, m->credit);
    return s_end(b);
}

int proto_decode_ready(const void *data, size_t len, proto_ready_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_READY, err, errlen);
    m->credit = s_rd_u32(&r, "credit");
    int rc = s_close(&r, r.rc ? 0 : s_check_ready(m, err, errlen));
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

/* ---- WELCOME ---- */

static int s_check_welcome(const proto_welcome_t *m, char *err, size_t errlen)
{
    if (m->heartbeat_ms < PROTO_MIN_HEARTBEAT_MS || m->heartbeat_ms > PROTO_MAX_HEARTBEAT_MS)
        return s_errf(err, errlen, PROTO_EINVAL, "WELCOME: heartbeat %u ms outside %u .. %u",
                      m->heartbeat_ms, PROTO_MIN_HEARTBEAT_MS, PROTO_MAX_HEARTBEAT_MS);
    return 0;
}

int proto_encode_welcome(proto_buf_t *b, const proto_welcome_t *m)
{
    int rc = s_check_welcome(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_WELCOME);
    s_put_u32(b, m->heartbeat_ms);
    return s_end(b);
}

int proto_decode_welcome(const void *data, size_t len, proto_welcome_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_WELCOME, err, errlen);
    m->heartbeat_ms = s_rd_u32(&r, "heartbeat_ms");
    int rc = s_close(&r, r.rc ? 0 : s_check_welcome(m, err, errlen));
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

/* ---- FRAME ---- */

/* Everything but the grouping of points by step, which the decoder builds itself. */
static int s_check_frame(const proto_frame_t *m, char *err, size_t errlen)
{
    const pset_t *ps = m->pset;
    if (!ps) return s_errf(err, errlen, PROTO_EINVAL, "FRAME: no particle set");
    if (ps->nsteps < 0 || ps->nsteps > PSET_MAX_STEPS)
        return s_errf(err, errlen, PROTO_EINVAL, "FRAME: %d steps, limit %d", ps->nsteps,
                      PSET_MAX_STEPS);
    if (ps->nsteps == 0 && ps->n > 0)
        return s_errf(err, errlen, PROTO_EINVAL, "FRAME: points without steps");
    if (!isfinite(ps->tc) || !isfinite(ps->step_dt) || ps->step_dt < 0)
        return s_errf(err, errlen, PROTO_EINVAL, "FRAME: bad tc %g or step_dt %g", ps->tc,
                      ps->step_dt);
    for (int j = 0; j < ps->nsteps; j++) {
        /* Strictly decreasing also makes the step of a point's t unambiguous. */
        if (!isfinite(ps->step_t[j]) || (j > 0 && !(ps->step_t[j] < ps->step_t[j - 1])))
            return s_errf(err, errlen, PROTO_EINVAL,
                          "FRAME: step_t[%d] = %g is not finite and older than the step before",
                          j, ps->step_t[j]);
    }
    for (size_t i = 0; i < ps->n; i++) {
        if (!isfinite(ps->x[i]) || !isfinite(ps->y[i]) || !isfinite(ps->z[i]))
            return s_errf(err, errlen, PROTO_EINVAL, "FRAME: point %zu is not finite", i);
    }
    return 0;
}

/* Counts the points of each step; fails if they are not grouped newest first. */
static int s_step_counts(const pset_t *ps, uint32_t *counts)
{
    int j = 0;
    memset(counts, 0, sizeof(uint32_t) * PSET_MAX_STEPS);
    for (size_t i = 0; i < ps->n; i++) {
        while (j < ps->nsteps && ps->t[i] != ps->step_t[j]) j++;
        if (j == ps->nsteps || counts[j] == UINT32_MAX) return PROTO_EINVAL;
        counts[j]++;
    }
    return 0;
}

int proto_encode_frame(proto_buf_t *b, const proto_frame_t *m)
{
    const pset_t *ps = m->pset;
    uint32_t counts[PSET_MAX_STEPS];
    int rc = s_check_frame(m, NULL, 0);
    if (!rc) rc = s_step_counts(ps, counts);
    if (!rc && ps->n > UINT32_MAX) rc = PROTO_ELONG;
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_FRAME);
    s_put_u64(b, m->job);
    s_put_i32(b, m->frame);
    s_put_f64(b, ps->tc);
    s_put_f64(b, ps->step_dt);
    s_put_u16(b, (uint16_t)ps->nsteps);
    s_put_f32s(b, ps->step_t, (size_t)ps->nsteps);
    s_put_u32s(b, counts, (size_t)ps->nsteps);
    s_put_u32(b, (uint32_t)ps->n);
    /* A frame's message could be far past the limit: refuse before copying the points. */
    if (ps->n > (PROTO_MAX_MSG - b->len) / 12) return s_enc_fail(b, PROTO_ELONG);
    s_put_f32s(b, ps->x, ps->n);
    s_put_f32s(b, ps->y, ps->n);
    s_put_f32s(b, ps->z, ps->n);
    return s_end(b);
}

static void s_rd_f32s(s_rd *r, float *dst, size_t n, const char *what)
{
    const unsigned char *p = s_take(r, 4 * n, what);
    if (!p) return;
    for (size_t i = 0; i < n; i++) dst[i] = s_f32_bits(s_le32(p + 4 * i));
}

int proto_decode_frame(const void *data, size_t len, proto_frame_t *m, pset_t *ps, char *err,
                       size_t errlen)
{
    s_rd r;
    uint32_t counts[PSET_MAX_STEPS];
    memset(m, 0, sizeof *m);
    pset_init(ps);
    m->pset = ps;
    s_open(&r, data, len, PROTO_FRAME, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->frame = s_rd_i32(&r, "frame");
    ps->tc = s_rd_f64(&r, "tc");
    ps->step_dt = s_rd_f64(&r, "step_dt");
    unsigned nsteps = s_rd_u16(&r, "nsteps");
    if (nsteps > PSET_MAX_STEPS)
        s_fail(&r, PROTO_EINVAL, "%u steps, limit %d", nsteps, PSET_MAX_STEPS);
    if (!r.rc) ps->nsteps = (int)nsteps;
    for (int j = 0; j < ps->nsteps; j++) ps->step_t[j] = s_f32_bits(s_rd_u32(&r, "step_t"));
    uint64_t sum = 0;
    for (int j = 0; j < ps->nsteps; j++) {
        counts[j] = s_rd_u32(&r, "step counts");
        sum += counts[j];
    }
    uint32_t n = s_rd_u32(&r, "point count");
    if (!r.rc && sum != n)
        s_fail(&r, PROTO_EINVAL, "step counts sum to %" PRIu64 ", point count is %u", sum, n);
    if (s_count_ok(&r, n, 12, "points") && n > 0) {
        pset_reserve(ps, n);
        s_rd_f32s(&r, ps->x, n, "x");
        s_rd_f32s(&r, ps->y, n, "y");
        s_rd_f32s(&r, ps->z, n, "z");
        memset(ps->id, 0, sizeof(uint32_t) * n);
        size_t i = 0;
        for (int j = 0; j < ps->nsteps; j++)
            for (uint32_t k = 0; k < counts[j]; k++) ps->t[i++] = ps->step_t[j];
        ps->n = n;
    }
    int rc = s_close(&r, r.rc ? 0 : s_check_frame(m, err, errlen));
    if (rc) {
        pset_free(ps);
        pset_init(ps);
        memset(m, 0, sizeof *m);
    }
    return rc;
}

/* ---- FRAME_DELTA ---- */

/* Point i of a and point k of b have the same bits (positions are finite: no NaN to compare). */
static int s_same_point(const pset_t *a, size_t i, const pset_t *b, size_t k)
{
    return s_bits_f32(a->x[i]) == s_bits_f32(b->x[k]) && s_bits_f32(a->y[i]) == s_bits_f32(b->y[k]) &&
           s_bits_f32(a->z[i]) == s_bits_f32(b->z[k]);
}

/* Where each step's points start, from the step counts. */
static void s_step_starts(const uint32_t *counts, int nsteps, size_t *start)
{
    size_t at = 0;
    for (int j = 0; j < nsteps; j++) {
        start[j] = at;
        at += counts[j];
    }
}

/* The steps of cur that are new against base: all those before the step whose time is base's
 * newest (bit for bit, as the decoder copies the base's times), or all when there is none. */
static int s_delta_new_steps(const pset_t *cur, const pset_t *base)
{
    if (base->nsteps == 0) return cur->nsteps;
    int j = 0;
    while (j < cur->nsteps && s_bits_f32(cur->step_t[j]) != s_bits_f32(base->step_t[0])) j++;
    return j;
}

int proto_encode_frame_delta(proto_buf_t *b, const proto_frame_t *m, const proto_frame_t *base)
{
    uint32_t cc[PSET_MAX_STEPS], bc[PSET_MAX_STEPS];
    size_t cs[PSET_MAX_STEPS], bs[PSET_MAX_STEPS];
    int rc = base ? 0 : PROTO_EINVAL;
    if (!rc) rc = s_check_frame(m, NULL, 0);
    if (!rc) rc = s_check_frame(base, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    const pset_t *cur = m->pset, *old = base->pset;
    if (m->job != base->job || m->frame == base->frame || s_step_counts(cur, cc) ||
        s_step_counts(old, bc))
        return s_enc_fail(b, PROTO_EINVAL);
    if (cur->n > UINT32_MAX || old->n > UINT32_MAX) return s_enc_fail(b, PROTO_ELONG);
    int nnew = s_delta_new_steps(cur, old), kept = cur->nsteps - nnew;
    if (kept > old->nsteps) return s_enc_fail(b, PROTO_EINVAL);
    for (int k = 0; k < kept; k++)
        if (s_bits_f32(cur->step_t[nnew + k]) != s_bits_f32(old->step_t[k]))
            return s_enc_fail(b, PROTO_EINVAL);
    s_step_starts(cc, cur->nsteps, cs);
    s_step_starts(bc, old->nsteps, bs);
    size_t fresh = nnew < cur->nsteps ? cs[nnew] : cur->n;

    s_begin(b, PROTO_FRAME_DELTA);
    s_put_u64(b, m->job);
    s_put_i32(b, m->frame);
    s_put_i32(b, base->frame);
    s_put_f64(b, cur->tc);
    s_put_f64(b, cur->step_dt);
    s_put_u16(b, (uint16_t)cur->nsteps);
    s_put_u16(b, (uint16_t)nnew);
    s_put_f32s(b, cur->step_t, (size_t)nnew);
    s_put_u32s(b, cc, (size_t)nnew);
    size_t at_left = b->len;
    s_room(b, 4 * (size_t)kept);
    b->len += 4 * (size_t)kept;
    /* The points that left each shared step, found by walking it beside the base's: a base
     * point is kept when it is the next one the step needs (the first of equal points). */
    for (int k = 0; k < kept; k++) {
        size_t c = cs[nnew + k], cend = c + cc[nnew + k];
        uint32_t left = 0;
        for (uint32_t o = 0; o < bc[k]; o++) {
            if (c < cend && s_same_point(cur, c, old, bs[k] + o)) {
                c++;
            } else {
                s_put_u32(b, o);
                left++;
            }
            if (b->len > PROTO_MAX_MSG) return s_enc_fail(b, PROTO_ELONG);
        }
        if (c != cend) return s_enc_fail(b, PROTO_EINVAL);   /* a point the base does not hold */
        s_store32(b->data + at_left + 4 * (size_t)k, left);
    }
    s_put_u32(b, (uint32_t)fresh);
    if (fresh > (PROTO_MAX_MSG - b->len) / 12) return s_enc_fail(b, PROTO_ELONG);
    s_put_f32s(b, cur->x, fresh);
    s_put_f32s(b, cur->y, fresh);
    s_put_f32s(b, cur->z, fresh);
    return s_end(b);
}

int proto_peek_frame_delta(const void *data, size_t len, uint64_t *job, int32_t *frame,
                           int32_t *base, char *err, size_t errlen)
{
    s_rd r;
    s_open(&r, data, len, PROTO_FRAME_DELTA, err, errlen);
    uint64_t j = s_rd_u64(&r, "job");
    int32_t f = s_rd_i32(&r, "frame"), bf = s_rd_i32(&r, "base frame");
    if (r.rc) return r.rc;
    *job = j;
    *frame = f;
    *base = bf;
    return 0;
}

/* Appends the base step's points that did not leave, checking that the indices of those that
 * left (nl of them at lp) ascend within the step and are canonical: a point left only where
 * the next kept one differs from it. */
static void s_delta_keep(s_rd *r, pset_t *ps, const pset_t *old, size_t start, uint32_t count,
                         const unsigned char *lp, uint32_t nl, float t, int k)
{
    for (uint32_t i = 0; i < nl && !r->rc; i++) {
        uint32_t idx = s_le32(lp + 4 * (size_t)i);
        if (idx >= count || (i > 0 && idx <= s_le32(lp + 4 * (size_t)(i - 1))))
            s_fail(r, PROTO_EINVAL, "old step %d: left point %u is past the step's %u points or "
                   "not after the one before", k, idx, count);
    }
    uint32_t li = 0;
    for (uint32_t o = 0; o < count && !r->rc; o++) {
        if (li < nl && s_le32(lp + 4 * (size_t)li) == o) {
            /* A run of left points o .. q - 1; q is the next kept one, if any. */
            uint32_t run = li;
            while (run < nl && s_le32(lp + 4 * (size_t)run) == o + (run - li)) run++;
            uint32_t q = o + (run - li);
            for (uint32_t p = o; q < count && p < q; p++)
                if (s_same_point(old, start + p, old, start + q))
                    s_fail(r, PROTO_EINVAL, "old step %d: left point %u equals the kept point "
                           "%u (not canonical)", k, p, q);
            li = run;
            o = q - 1;
            continue;
        }
        size_t i = ps->n++;
        ps->x[i] = old->x[start + o];
        ps->y[i] = old->y[start + o];
        ps->z[i] = old->z[start + o];
        ps->t[i] = t;
        ps->id[i] = 0;
    }
}

int proto_decode_frame_delta(const void *data, size_t len, const proto_frame_t *base,
                             proto_frame_t *m, pset_t *ps, char *err, size_t errlen)
{
    s_rd r;
    uint32_t counts[PSET_MAX_STEPS], bc[PSET_MAX_STEPS], nleft[PSET_MAX_STEPS];
    size_t bs[PSET_MAX_STEPS];
    memset(m, 0, sizeof *m);
    pset_init(ps);
    m->pset = ps;
    s_open(&r, data, len, PROTO_FRAME_DELTA, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->frame = s_rd_i32(&r, "frame");
    int32_t bframe = s_rd_i32(&r, "base frame");
    ps->tc = s_rd_f64(&r, "tc");
    ps->step_dt = s_rd_f64(&r, "step_dt");
    unsigned nsteps = s_rd_u16(&r, "nsteps"), nnew = s_rd_u16(&r, "new steps");
    const pset_t *old = base ? base->pset : NULL;
    if (!r.rc && (!old || base->job != m->job || base->frame != bframe || bframe == m->frame))
        s_fail(&r, PROTO_EINVAL, "frame %d of job %" PRIu64 " on frame %d, but the set held is "
               "frame %d of job %" PRIu64, (int)m->frame, m->job, (int)bframe,
               old ? (int)base->frame : 0, old ? base->job : 0);
    if (!r.rc && (nsteps > PSET_MAX_STEPS || nnew > nsteps))
        s_fail(&r, PROTO_EINVAL, "%u steps, %u of them new, limit %d", nsteps, nnew,
               PSET_MAX_STEPS);
    if (!r.rc && (old->nsteps < 0 || old->nsteps > PSET_MAX_STEPS || s_step_counts(old, bc)))
        s_fail(&r, PROTO_EINVAL, "the set held is not grouped by step");
    int kept = (int)nsteps - (int)nnew;
    if (!r.rc && kept > old->nsteps)
        s_fail(&r, PROTO_EINVAL, "%d old steps, the set held has %d", kept, old->nsteps);
    if (!r.rc) ps->nsteps = (int)nsteps;
    for (int j = 0; j < ps->nsteps && j < (int)nnew; j++)
        ps->step_t[j] = s_f32_bits(s_rd_u32(&r, "step_t"));
    for (int k = 0; !r.rc && k < kept; k++) ps->step_t[(int)nnew + k] = old->step_t[k];
    for (int j = 0; !r.rc && j < (int)nnew && old->nsteps > 0; j++)
        if (s_bits_f32(ps->step_t[j]) == s_bits_f32(old->step_t[0]))
            s_fail(&r, PROTO_EINVAL, "new step %d is the held set's newest (not canonical)", j);
    uint64_t sum = 0, total_left = 0, kept_points = 0;
    for (int j = 0; j < ps->nsteps && j < (int)nnew; j++) {
        counts[j] = s_rd_u32(&r, "step counts");
        sum += counts[j];
    }
    for (int k = 0; !r.rc && k < kept; k++) {
        nleft[k] = s_rd_u32(&r, "left counts");
        if (!r.rc && nleft[k] > bc[k])
            s_fail(&r, PROTO_EINVAL, "%u points left old step %d of %u", nleft[k], k, bc[k]);
        total_left += nleft[k];
        kept_points += bc[k] - nleft[k];
    }
    const unsigned char *left = NULL, *pts = NULL;
    if (s_count_ok(&r, total_left, 4, "left points")) left = s_take(&r, 4 * total_left, "left points");
    uint32_t n = s_rd_u32(&r, "point count");
    if (!r.rc && sum != n)
        s_fail(&r, PROTO_EINVAL, "step counts sum to %" PRIu64 ", point count is %u", sum, n);
    if (!r.rc && n + kept_points > UINT32_MAX)
        s_fail(&r, PROTO_ELONG, "%" PRIu64 " points in all", n + kept_points);
    if (s_count_ok(&r, n, 12, "points")) pts = s_take(&r, 12 * (size_t)n, "points");
    if (!r.rc && r.left) s_fail(&r, PROTO_ELONG, "%zu trailing bytes after the last field", r.left);
    size_t total = (size_t)n + (size_t)kept_points;
    if (!r.rc && total > 0) {
        pset_reserve(ps, total);
        size_t i = 0;
        for (int j = 0; j < (int)nnew; j++)
            for (uint32_t k = 0; k < counts[j]; k++, i++) {
                ps->x[i] = s_f32_bits(s_le32(pts + 4 * i));
                ps->y[i] = s_f32_bits(s_le32(pts + 4 * ((size_t)n + i)));
                ps->z[i] = s_f32_bits(s_le32(pts + 4 * (2 * (size_t)n + i)));
                ps->t[i] = ps->step_t[j];
                ps->id[i] = 0;
            }
        ps->n = n;
        s_step_starts(bc, old->nsteps, bs);
        size_t at = 0;
        for (int k = 0; k < kept && !r.rc; k++) {
            s_delta_keep(&r, ps, old, bs[k], bc[k], left + 4 * at, nleft[k],
                         ps->step_t[(int)nnew + k], k);
            at += nleft[k];
        }
    }
    int rc = s_close(&r, r.rc ? 0 : s_check_frame(m, err, errlen));
    if (rc) {
        pset_free(ps);
        pset_init(ps);
        memset(m, 0, sizeof *m);
    }
    return rc;
}

/* ---- JOB ---- */

static int s_check_job(const proto_job_t *m, char *err, size_t errlen)
{
    if (m->job == 0) return s_errf(err, errlen, PROTO_EINVAL, "JOB: job 0");
    if (!m->scene || !m->scene[0] || !s_str_ok(m->scene))
        return s_errf(err, errlen, PROTO_EINVAL, "JOB: empty or oversized scene");
    char why[256];
    if (m->meshes && mesh_set_check(m->meshes, why, sizeof why))
        return s_errf(err, errlen, PROTO_EINVAL, "JOB: %s", why);
    return 0;
}

int proto_encode_job(proto_buf_t *b, const proto_job_t *m)
{
    int rc = s_check_job(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_JOB);
    s_put_u64(b, m->job);
    s_put_str(b, m->scene);
    uint32_t n = 0;
    for (int i = 0; m->meshes && i < SCENE_MAX_MESHES; i++) n += m->meshes->m[i].nt > 0;
    s_put_u32(b, n);
    for (int i = 0; n && i < SCENE_MAX_MESHES; i++) {
        const mesh_t *me = &m->meshes->m[i];
        if (!me->nt) continue;
        s_put_u32(b, (uint32_t)i);
        s_put_u32(b, me->nv);
        s_put_u32(b, me->nt);
        s_put_f32s(b, me->v, 3 * (size_t)me->nv);
        s_put_u32s(b, me->tri, 3 * (size_t)me->nt);
    }
    return s_end(b);
}

static void s_rd_u32s(s_rd *r, uint32_t *dst, size_t n, const char *what)
{
    const unsigned char *p = s_take(r, 4 * n, what);
    if (!p) return;
    for (size_t i = 0; i < n; i++) dst[i] = s_le32(p + 4 * i);
}

int proto_decode_job(const void *data, size_t len, proto_job_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_JOB, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->scene = s_rd_str(&r, "scene");
    m->store = r.store;
    uint32_t n = s_rd_u32(&r, "mesh count");
    if (!r.rc && n > SCENE_MAX_MESHES) s_fail(&r, PROTO_EINVAL, "%u meshes, at most %d", n, SCENE_MAX_MESHES);
    if (!r.rc && n > 0) {
        m->mesh_store = xmalloc(sizeof *m->mesh_store);
        mesh_set_init(m->mesh_store);
        m->meshes = m->mesh_store;
    }
    uint64_t nv_all = 0, nt_all = 0;
    for (uint32_t k = 0; k < n && !r.rc; k++) {
        uint32_t i = s_rd_u32(&r, "mesh section");
        uint32_t nv = s_rd_u32(&r, "mesh vertices"), nt = s_rd_u32(&r, "mesh triangles");
        if (r.rc) break;
        nv_all += nv;
        nt_all += nt;
        if (i >= SCENE_MAX_MESHES || m->mesh_store->m[i].nt)
            s_fail(&r, PROTO_EINVAL, "mesh section %u given twice or out of range", i);
        else if (nt == 0 || nv_all > MESH_MAX_VERTICES || nt_all > MESH_MAX_TRIANGLES)
            s_fail(&r, PROTO_ELONG, "meshes of %" PRIu64 " vertices and %" PRIu64 " triangles "
                   "(at most %u of each, MESH_MAX_VERTICES and MESH_MAX_TRIANGLES)", nv_all, nt_all,
                   MESH_MAX_TRIANGLES);
        /* Both arrays are there before either is allocated. */
        else if (s_count_ok(&r, (uint64_t)nv * 3 + (uint64_t)nt * 3, 4, "mesh values")) {
            mesh_t *me = &m->mesh_store->m[i];
            me->v = xmalloc(sizeof(float) * 3 * (size_t)(nv ? nv : 1));
            me->tri = xmalloc(sizeof(uint32_t) * 3 * (size_t)nt);
            me->nv = nv;
            me->nt = nt;
            s_rd_f32s(&r, me->v, 3 * (size_t)nv, "mesh vertices");
            s_rd_u32s(&r, me->tri, 3 * (size_t)nt, "mesh triangles");
        }
    }
    int rc = s_close(&r, r.rc ? 0 : s_check_job(m, err, errlen));
    if (rc) proto_job_free(m);
    return rc;
}

void proto_job_free(proto_job_t *m)
{
    if (!m) return;
    free(m->store);
    mesh_set_free(m->mesh_store);
    free(m->mesh_store);
    memset(m, 0, sizeof *m);
}

/* ---- TILE, RESULT, TILE_FAILED ---- */

static void s_put_rect(proto_buf_t *b, const proto_rect_t *rc)
{
    s_put_i32(b, rc->x0);
    s_put_i32(b, rc->y0);
    s_put_i32(b, rc->w);
    s_put_i32(b, rc->h);
}

static void s_rd_rect(s_rd *r, proto_rect_t *rc)
{
    rc->x0 = s_rd_i32(r, "rect");
    rc->y0 = s_rd_i32(r, "rect");
    rc->w = s_rd_i32(r, "rect");
    rc->h = s_rd_i32(r, "rect");
}

static int s_check_tile(const proto_tile_t *m, char *err, size_t errlen)
{
    int rc = s_check_rect(&m->rect, "TILE", err, errlen);
    if (rc) return rc;
    if (!isfinite(m->target) || m->target < 0)
        return s_errf(err, errlen, PROTO_EINVAL, "TILE: error target %g (0, or finite and > 0)",
                      m->target);
    return 0;
}

int proto_encode_tile(proto_buf_t *b, const proto_tile_t *m)
{
    int rc = s_check_tile(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_TILE);
    s_put_u64(b, m->job);
    s_put_i32(b, m->frame);
    s_put_u32(b, m->tile);
    s_put_u32(b, m->attempt);
    s_put_rect(b, &m->rect);
    s_put_f64(b, m->target);
    return s_end(b);
}

int proto_decode_tile(const void *data, size_t len, proto_tile_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_TILE, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->frame = s_rd_i32(&r, "frame");
    m->tile = s_rd_u32(&r, "tile");
    m->attempt = s_rd_u32(&r, "attempt");
    s_rd_rect(&r, &m->rect);
    m->target = s_rd_f64(&r, "target");
    int rc = s_close(&r, r.rc ? 0 : s_check_tile(m, err, errlen));
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

static int s_check_result(const proto_result_t *m, char *err, size_t errlen)
{
    int rc = s_check_rect(&m->rect, "RESULT", err, errlen);
    if (rc) return rc;
    if (!isfinite(m->seconds) || m->seconds < 0)
        return s_errf(err, errlen, PROTO_EINVAL, "RESULT: %g seconds", m->seconds);
    if (m->channels < 4 || m->channels > PASSES_MAX_CHANNELS)
        return s_errf(err, errlen, PROTO_EINVAL, "RESULT: %u channels (4 .. %d)", m->channels,
                      PASSES_MAX_CHANNELS);
    /* The rect is checked, so w * h * channels <= 2^24 * 4096 cannot overflow. */
    if ((uint64_t)m->rect.w * (uint64_t)m->rect.h * m->channels > PROTO_MAX_TILE_FLOATS)
        return s_errf(err, errlen, PROTO_ELONG, "RESULT: a %dx%d tile of %u channels is more than "
                      "PROTO_MAX_TILE_FLOATS (%zu)", (int)m->rect.w, (int)m->rect.h, m->channels,
                      PROTO_MAX_TILE_FLOATS);
    if (m->capped > (uint64_t)m->rect.w * (uint64_t)m->rect.h || m->rounds > PROTO_MAX_ROUNDS)
        return s_errf(err, errlen, PROTO_EINVAL, "RESULT: %" PRIu64 " pixels at max_spp or %" PRIu32
                      " rounds for a %dx%d tile", m->capped, m->rounds, (int)m->rect.w, (int)m->rect.h);
    if (m->flags & ~PROTO_RESULT_FLAGS)
        return s_errf(err, errlen, PROTO_EINVAL, "RESULT: unknown flags 0x%" PRIx32, m->flags);
    return 0;
}

size_t proto_max_to_master(uint32_t tile_pixels)
{
    /* RESULT: job 8, frame/tile/attempt 12, rect 16, seconds 8, samples 8, channels 4, error
     * 16, capped 8, rounds 4, flags 4, count 4, the floats: as many channels as a tile of this size may carry. */
    size_t floats = (size_t)tile_pixels * PASSES_MAX_CHANNELS;
    if (floats > PROTO_MAX_TILE_FLOATS) floats = PROTO_MAX_TILE_FLOATS;
    size_t result = PROTO_HEADER_SIZE + 92 + floats * sizeof(float);
    /* SUBMIT, the longest of the rest: two strings (u32 length each), four 4-byte fields and
     * the frame list and the --after list (a u32 count, u64 ids). */
    size_t submit = PROTO_HEADER_SIZE + 2 * (4 + (size_t)PROTO_MAX_STR) + 16 +
                    (4 + (size_t)ARGS_MAX_FRAME_LIST) + 4 + 8 * PROTO_MAX_AFTER;
    return result > submit ? result : submit;
}

int proto_encode_result(proto_buf_t *b, const proto_result_t *m)
{
    int rc = s_check_result(m, NULL, 0);
    if (!rc && !m->pixels) rc = PROTO_EINVAL;
    if (rc) return s_enc_fail(b, rc);
    size_t nf = (size_t)m->rect.w * (size_t)m->rect.h * m->channels;
    s_begin(b, PROTO_RESULT);
    s_put_u64(b, m->job);
    s_put_i32(b, m->frame);
    s_put_u32(b, m->tile);
    s_put_u32(b, m->attempt);
    s_put_rect(b, &m->rect);
    s_put_f64(b, m->seconds);
    s_put_u64(b, m->samples);
    s_put_u32(b, m->channels);
    s_put_u64(b, m->err2.lo);
    s_put_u64(b, m->err2.hi);
    s_put_u64(b, m->capped);
    s_put_u32(b, m->rounds);
    s_put_u32(b, m->flags);
    s_put_u32(b, (uint32_t)nf);
    s_put_f32s(b, m->pixels, nf);
    return s_end(b);
}

int proto_decode_result(const void *data, size_t len, proto_result_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_RESULT, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->frame = s_rd_i32(&r, "frame");
    m->tile = s_rd_u32(&r, "tile");
    m->attempt = s_rd_u32(&r, "attempt");
    s_rd_rect(&r, &m->rect);
    m->seconds = s_rd_f64(&r, "seconds");
    m->samples = s_rd_u64(&r, "samples");
    m->channels = s_rd_u32(&r, "channels");
    m->err2.lo = s_rd_u64(&r, "error sum");
    m->err2.hi = s_rd_u64(&r, "error sum");
    m->capped = s_rd_u64(&r, "pixels at max_spp");
    m->rounds = s_rd_u32(&r, "rounds");
    m->flags = s_rd_u32(&r, "flags");
    uint32_t nf = s_rd_u32(&r, "pixel count");
    if (!r.rc) r.rc = s_check_result(m, err, errlen);
    /* The rect and channels are checked: w * h * channels <= 2^26. */
    if (!r.rc && nf != (uint64_t)m->rect.w * (uint64_t)m->rect.h * m->channels)
        s_fail(&r, PROTO_EINVAL, "%u floats for a %dx%d tile of %u channels", nf, (int)m->rect.w,
               (int)m->rect.h, m->channels);
    if (s_count_ok(&r, nf, 4, "pixel floats")) {
        m->store = xmalloc(sizeof(float) * nf);
        m->pixels = m->store;
        s_rd_f32s(&r, m->store, nf, "pixels");
    }
    int rc = s_close(&r, 0);
    if (rc) proto_result_free(m);
    return rc;
}

void proto_result_free(proto_result_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

int proto_encode_tile_failed(proto_buf_t *b, const proto_tile_failed_t *m)
{
    if (!s_str_ok(m->message)) return s_enc_fail(b, PROTO_ELONG);
    if (m->missing >= PROTO_MISSING_END) return s_enc_fail(b, PROTO_EINVAL);
    s_begin(b, PROTO_TILE_FAILED);
    s_put_u64(b, m->job);
    s_put_i32(b, m->frame);
    s_put_u32(b, m->tile);
    s_put_u32(b, m->attempt);
    s_put_str(b, m->message);
    s_put_u32(b, m->missing);
    return s_end(b);
}

int proto_decode_tile_failed(const void *data, size_t len, proto_tile_failed_t *m, char *err,
                             size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_TILE_FAILED, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->frame = s_rd_i32(&r, "frame");
    m->tile = s_rd_u32(&r, "tile");
    m->attempt = s_rd_u32(&r, "attempt");
    m->message = s_rd_str(&r, "message");
    m->missing = s_rd_u32(&r, "missing");
    m->store = r.store;
    int rc = s_close(&r, !r.rc && m->missing >= PROTO_MISSING_END
                             ? s_errf(err, errlen, PROTO_EINVAL, "TILE_FAILED: missing %u", m->missing)
                             : 0);
    if (rc) proto_tile_failed_free(m);
    return rc;
}

void proto_tile_failed_free(proto_tile_failed_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

/* ---- SUBMIT and the replies ---- */

static int s_check_submit(const proto_submit_t *m, char *err, size_t errlen)
{
    if (!m->scene || !m->scene[0] || !s_str_ok(m->scene) || !s_str_ok(m->output))
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: empty or oversized scene or output");
    if (!m->output || m->output[0] != '/')
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: output is not an absolute path");
    if (m->first > m->last)
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: first frame %d after last %d",
                      (int)m->first, (int)m->last);
    if (m->flags & ~(uint32_t)PROTO_SUBMIT_ALL)
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: unknown flags 0x%x", m->flags);
    if (m->frames && m->frames[0]) {
        /* A list that holds frames outside first..last, or spans less, is another job. */
        char list[ARGS_MAX_FRAME_LIST + 1], why[256];
        int a, b;
        if (strlen(m->frames) > ARGS_MAX_FRAME_LIST ||
            args_parse_frame_list(m->frames, &a, &b, list, sizeof list, why, sizeof why) ||
            a != m->first || b != m->last)
            return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: a frame list that is not one "
                          "of frames %d-%d", (int)m->first, (int)m->last);
    }
    if (m->nafter > PROTO_MAX_AFTER || (m->nafter && !m->after))
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: %u --after jobs (at most %u)",
                      m->nafter, PROTO_MAX_AFTER);
    for (uint32_t i = 0; i < m->nafter; i++)
        if (m->after[i] == 0) return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: --after job 0");
    return 0;
}

int proto_encode_submit(proto_buf_t *b, const proto_submit_t *m)
{
    int rc = s_check_submit(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_SUBMIT);
    s_put_str(b, m->scene);
    s_put_i32(b, m->first);
    s_put_i32(b, m->last);
    s_put_str(b, m->output);
    s_put_i32(b, m->priority);
    int list = m->frames && m->frames[0];
    s_put_u32(b, (m->flags & ~(uint32_t)PROTO_SUBMIT_FRAME_LIST) |
                     (list ? (uint32_t)PROTO_SUBMIT_FRAME_LIST : 0));
    if (list) s_put_str(b, m->frames);
    s_put_u32(b, m->nafter);
    for (uint32_t i = 0; i < m->nafter; i++) s_put_u64(b, m->after[i]);
    return s_end(b);
}

int proto_decode_submit(const void *data, size_t len, proto_submit_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_SUBMIT, err, errlen);
    m->scene = s_rd_str(&r, "scene");
    m->first = s_rd_i32(&r, "first");
    m->last = s_rd_i32(&r, "last");
    m->output = s_rd_str(&r, "output");
    m->priority = s_rd_i32(&r, "priority");
    m->flags = s_rd_u32(&r, "flags");
    m->frames = m->flags & PROTO_SUBMIT_FRAME_LIST ? s_rd_str(&r, "frames") : "";
    m->nafter = s_rd_u32(&r, "after count");
    if (!r.rc && m->nafter > PROTO_MAX_AFTER)
        r.rc = s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: %u --after jobs (at most %u)",
                      m->nafter, PROTO_MAX_AFTER);
    for (uint32_t i = 0; i < m->nafter && !r.rc; i++) m->after_store[i] = s_rd_u64(&r, "after job");
    m->after = m->after_store;
    m->store = r.store;
    int rc = 0;
    if (!r.rc && (m->flags & PROTO_SUBMIT_FRAME_LIST) && !(m->frames && m->frames[0]))
        rc = s_errf(err, errlen, PROTO_EINVAL, "SUBMIT: an empty frame list");
    rc = s_close(&r, r.rc || rc ? rc : s_check_submit(m, err, errlen));
    if (rc) proto_submit_free(m);
    return rc;
}

void proto_submit_free(proto_submit_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

static int s_is_reply_type(int type)
{
    return type == PROTO_SUBMIT_REPLY || type == PROTO_CANCEL_REPLY ||
           type == PROTO_CONTROL_REPLY || type == PROTO_ERROR;
}

/* ---- CONTROL, LOAD ---- */

static int s_check_control(const proto_control_t *m, char *err, size_t errlen)
{
    if (m->job == 0) return s_errf(err, errlen, PROTO_EINVAL, "CONTROL: job 0");
    if (m->op < PROTO_CTL_PAUSE || m->op >= PROTO_CTL_END)
        return s_errf(err, errlen, PROTO_EINVAL, "CONTROL: unknown operation %u", m->op);
    if (m->all > 1 || (m->op == PROTO_CTL_REQUEUE && !m->all && m->first > m->last))
        return s_errf(err, errlen, PROTO_EINVAL, "CONTROL: frames %d-%d", (int)m->first,
                      (int)m->last);
    return 0;
}

int proto_encode_control(proto_buf_t *b, const proto_control_t *m)
{
    int rc = s_check_control(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_CONTROL);
    s_put_u64(b, m->job);
    s_put_u32(b, m->op);
    s_put_i32(b, m->priority);
    s_put_i32(b, m->first);
    s_put_i32(b, m->last);
    s_put_u32(b, m->all);
    return s_end(b);
}

int proto_decode_control(const void *data, size_t len, proto_control_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_CONTROL, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->op = s_rd_u32(&r, "operation");
    m->priority = s_rd_i32(&r, "priority");
    m->first = s_rd_i32(&r, "first");
    m->last = s_rd_i32(&r, "last");
    m->all = s_rd_u32(&r, "all");
    int rc = s_close(&r, r.rc ? 0 : s_check_control(m, err, errlen));
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

static int s_check_load(const proto_load_t *m, char *err, size_t errlen)
{
    if (!m->host || !m->host[0] || !s_str_ok(m->host))
        return s_errf(err, errlen, PROTO_EINVAL, "LOAD: empty or oversized host name");
    for (int i = 0; i < 3; i++)
        if (!isfinite(m->load[i]) || m->load[i] < 0)
            return s_errf(err, errlen, PROTO_EINVAL, "LOAD: load average %g", m->load[i]);
    if (m->mem_free > m->mem_total)
        return s_errf(err, errlen, PROTO_EINVAL, "LOAD: free memory above the total");
    return 0;
}

int proto_encode_load(proto_buf_t *b, const proto_load_t *m)
{
    int rc = s_check_load(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_LOAD);
    s_put_str(b, m->host);
    for (int i = 0; i < 3; i++) s_put_f64(b, m->load[i]);
    s_put_u64(b, m->mem_free);
    s_put_u64(b, m->mem_total);
    return s_end(b);
}

int proto_decode_load(const void *data, size_t len, proto_load_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_LOAD, err, errlen);
    m->host = s_rd_str(&r, "host");
    for (int i = 0; i < 3; i++) m->load[i] = s_rd_f64(&r, "load average");
    m->mem_free = s_rd_u64(&r, "free memory");
    m->mem_total = s_rd_u64(&r, "total memory");
    m->store = r.store;
    int rc = s_close(&r, r.rc ? 0 : s_check_load(m, err, errlen));
    if (rc) proto_load_free(m);
    return rc;
}

void proto_load_free(proto_load_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

static int s_check_reply(int type, const proto_reply_t *m, char *err, size_t errlen)
{
    const char *name = proto_type_name(type);
    if (!s_str_ok(m->message)) return s_errf(err, errlen, PROTO_ELONG, "%s: message too long", name);
    if (m->status < 0 || m->status >= PROTO_ST_END)
        return s_errf(err, errlen, PROTO_EINVAL, "%s: unknown status %d", name, (int)m->status);
    if (type == PROTO_ERROR && m->status == PROTO_ST_OK)
        return s_errf(err, errlen, PROTO_EINVAL, "ERROR: status OK");
    if (type == PROTO_SUBMIT_REPLY && m->status == PROTO_ST_OK && m->job == 0)
        return s_errf(err, errlen, PROTO_EINVAL, "SUBMIT_REPLY: accepted as job 0");
    return 0;
}

int proto_encode_reply(proto_buf_t *b, int type, const proto_reply_t *m)
{
    if (!s_is_reply_type(type)) return s_enc_fail(b, PROTO_ETYPE);
    int rc = s_check_reply(type, m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, type);
    s_put_i32(b, m->status);
    if (type == PROTO_SUBMIT_REPLY) s_put_u64(b, m->job);
    s_put_str(b, m->message);
    return s_end(b);
}

int proto_decode_reply(const void *data, size_t len, int type, proto_reply_t *m, char *err,
                       size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    if (!s_is_reply_type(type))
        return s_errf(err, errlen, PROTO_ETYPE, "%s is not a reply", proto_type_name(type));
    s_open(&r, data, len, type, err, errlen);
    m->status = s_rd_i32(&r, "status");
    if (type == PROTO_SUBMIT_REPLY) m->job = s_rd_u64(&r, "job");
    m->message = s_rd_str(&r, "message");
    m->store = r.store;
    int rc = s_close(&r, r.rc ? 0 : s_check_reply(type, m, err, errlen));
    if (rc) proto_reply_free(m);
    return rc;
}

void proto_reply_free(proto_reply_t *m)
{
    if (!m) return;
    free(m->store);
    memset(m, 0, sizeof *m);
}

static int s_check_job_req(int type, const proto_job_req_t *m, char *err, size_t errlen)
{
    if (type != PROTO_STATUS && type != PROTO_CANCEL)
        return s_errf(err, errlen, PROTO_ETYPE, "%s is not a job request", proto_type_name(type));
    if (type == PROTO_CANCEL && m->job == 0)
        return s_errf(err, errlen, PROTO_EINVAL, "CANCEL: job 0");
    return 0;
}

int proto_encode_job_req(proto_buf_t *b, int type, const proto_job_req_t *m)
{
    int rc = s_check_job_req(type, m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, type);
    s_put_u64(b, m->job);
    return s_end(b);
}

int proto_decode_job_req(const void *data, size_t len, int type, proto_job_req_t *m, char *err,
                         size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    if (type != PROTO_STATUS && type != PROTO_CANCEL)
        return s_check_job_req(type, m, err, errlen);
    s_open(&r, data, len, type, err, errlen);
    m->job = s_rd_u64(&r, "job");
    int rc = s_close(&r, r.rc ? 0 : s_check_job_req(type, m, err, errlen));
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

/* ---- STATUS_REPLY, WORKERS_REPLY ---- */

static int s_check_job_info(const proto_job_info_t *j, uint32_t i, char *err, size_t errlen)
{
    if (!s_str_ok(j->message) || !s_str_ok(j->output) || !s_str_ok(j->scene))
        return s_errf(err, errlen, PROTO_ELONG, "STATUS_REPLY: job %u: string too long", i);
    if (j->state < 0 || j->state >= PROTO_JOB_END || !isfinite(j->eta) ||
        j->frames_done > j->frames_total || j->tiles_done > j->tiles_total)
        return s_errf(err, errlen, PROTO_EINVAL,
                      "STATUS_REPLY: job %u: bad state %d, eta %g or done > total", i,
                      (int)j->state, j->eta);
    if (j->first > j->last || !isfinite(j->submitted) || !isfinite(j->started) ||
        !isfinite(j->ended) || j->submitted < 0 || j->started < 0 || j->ended < 0 ||
        j->paused > 1 || !isfinite(j->error) || !isfinite(j->paused_s) || j->paused_s < 0 ||
        j->nafter > PROTO_MAX_AFTER)
        return s_errf(err, errlen, PROTO_EINVAL,
                      "STATUS_REPLY: job %u: bad frame range %d-%d, times or --after count", i, (int)j->first,
                      (int)j->last);
    return 0;
}

int proto_encode_status_reply(proto_buf_t *b, const proto_status_reply_t *m)
{
    for (uint32_t i = 0; i < m->count; i++) {
        int rc = s_check_job_info(&m->jobs[i], i, NULL, 0);
        if (rc) return s_enc_fail(b, rc);
    }
    s_begin(b, PROTO_STATUS_REPLY);
    s_put_u32(b, m->count);
    for (uint32_t i = 0; i < m->count; i++) {
        const proto_job_info_t *j = &m->jobs[i];
        s_put_u64(b, j->id);
        s_put_i32(b, j->state);
        s_put_i32(b, j->frame);
        s_put_u32(b, j->frames_done);
        s_put_u32(b, j->frames_total);
        s_put_u32(b, j->tiles_done);
        s_put_u32(b, j->tiles_total);
        s_put_u32(b, j->tiles_inflight);
        s_put_u32(b, j->workers);
        s_put_f64(b, j->eta);
        s_put_i32(b, j->priority);
        s_put_str(b, j->message);
        s_put_str(b, j->output);
        s_put_i32(b, j->first);
        s_put_i32(b, j->last);
        s_put_str(b, j->scene);
        s_put_f64(b, j->submitted);
        s_put_f64(b, j->started);
        s_put_f64(b, j->ended);
        s_put_u32(b, j->paused);
        s_put_f64(b, j->error);
        s_put_f64(b, j->paused_s);
        s_put_u32(b, j->nafter);
        for (uint32_t k = 0; k < j->nafter; k++) s_put_u64(b, j->after[k]);
    }
    return s_end(b);
}

int proto_decode_status_reply(const void *data, size_t len, proto_status_reply_t *m, char *err,
                              size_t errlen)
{
    s_rd r;
    int check = 0;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_STATUS_REPLY, err, errlen);
    uint32_t count = s_rd_u32(&r, "job count");
    if (s_count_ok(&r, count, S_JOB_MIN, "jobs") && count > 0) {
        m->jobs = xcalloc(count, sizeof *m->jobs);
        m->count = count;
    }
    for (uint32_t i = 0; i < m->count && !r.rc && !check; i++) {
        proto_job_info_t *j = &m->jobs[i];
        j->id = s_rd_u64(&r, "id");
        j->state = s_rd_i32(&r, "state");
        j->frame = s_rd_i32(&r, "frame");
        j->frames_done = s_rd_u32(&r, "frames done");
        j->frames_total = s_rd_u32(&r, "frames total");
        j->tiles_done = s_rd_u32(&r, "tiles done");
        j->tiles_total = s_rd_u32(&r, "tiles total");
        j->tiles_inflight = s_rd_u32(&r, "tiles in flight");
        j->workers = s_rd_u32(&r, "workers");
        j->eta = s_rd_f64(&r, "eta");
        j->priority = s_rd_i32(&r, "priority");
        j->message = s_rd_str(&r, "message");
        j->output = s_rd_str(&r, "output");
        j->first = s_rd_i32(&r, "first frame");
        j->last = s_rd_i32(&r, "last frame");
        j->scene = s_rd_str(&r, "scene name");
        j->submitted = s_rd_f64(&r, "submitted");
        j->started = s_rd_f64(&r, "started");
        j->ended = s_rd_f64(&r, "ended");
        j->paused = s_rd_u32(&r, "paused");
        j->error = s_rd_f64(&r, "error");
        j->paused_s = s_rd_f64(&r, "paused seconds");
        j->nafter = s_rd_u32(&r, "after count");
        if (!r.rc && j->nafter > PROTO_MAX_AFTER) check = s_check_job_info(j, i, err, errlen);
        for (uint32_t k = 0; k < j->nafter && !r.rc && !check; k++)
            j->after[k] = s_rd_u64(&r, "after");
        if (!r.rc && !check) check = s_check_job_info(j, i, err, errlen);
    }
    m->store = r.store;
    int rc = check ? check : s_close(&r, 0);
    if (rc) proto_status_reply_free(m);
    return rc;
}

void proto_status_reply_free(proto_status_reply_t *m)
{
    if (!m) return;
    free(m->jobs);
    free(m->store);
    memset(m, 0, sizeof *m);
}

static int s_check_worker_info(const proto_worker_info_t *w, uint32_t i, char *err, size_t errlen)
{
    if (!s_str_ok(w->name) || !s_str_ok(w->host))
        return s_errf(err, errlen, PROTO_ELONG, "WORKERS_REPLY: worker %u: name too long", i);
    for (int k = 0; k < 3; k++)
        if (!isfinite(w->load[k]) || w->load[k] < 0)
            return s_errf(err, errlen, PROTO_EINVAL, "WORKERS_REPLY: worker %u: load %g", i,
                          w->load[k]);
    if (w->state < 0 || w->state >= PROTO_WORKER_END || !isfinite(w->last_seen) ||
        w->last_seen < 0)
        return s_errf(err, errlen, PROTO_EINVAL, "WORKERS_REPLY: worker %u: bad state %d or "
                      "last seen %g", i, (int)w->state, w->last_seen);
    return 0;
}

int proto_encode_workers_reply(proto_buf_t *b, const proto_workers_reply_t *m)
{
    for (uint32_t i = 0; i < m->count; i++) {
        int rc = s_check_worker_info(&m->workers[i], i, NULL, 0);
        if (rc) return s_enc_fail(b, rc);
    }
    s_begin(b, PROTO_WORKERS_REPLY);
    s_put_u32(b, m->count);
    for (uint32_t i = 0; i < m->count; i++) {
        const proto_worker_info_t *w = &m->workers[i];
        s_put_str(b, w->name);
        s_put_u32(b, w->pid);
        s_put_u32(b, w->cores);
        s_put_u32(b, w->threads);
        s_put_i32(b, w->state);
        s_put_u64(b, w->tiles_done);
        s_put_u32(b, w->tiles_inflight);
        s_put_f64(b, w->last_seen);
        s_put_u32(b, w->failures);
        s_put_str(b, w->host);
        for (int k = 0; k < 3; k++) s_put_f64(b, w->load[k]);
        s_put_u64(b, w->mem_free);
        s_put_u64(b, w->mem_total);
    }
    return s_end(b);
}

int proto_decode_workers_reply(const void *data, size_t len, proto_workers_reply_t *m, char *err,
                               size_t errlen)
{
    s_rd r;
    int check = 0;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_WORKERS_REPLY, err, errlen);
    uint32_t count = s_rd_u32(&r, "worker count");
    if (s_count_ok(&r, count, S_WORKER_MIN, "workers") && count > 0) {
        m->workers = xcalloc(count, sizeof *m->workers);
        m->count = count;
    }
    for (uint32_t i = 0; i < m->count && !r.rc && !check; i++) {
        proto_worker_info_t *w = &m->workers[i];
        w->name = s_rd_str(&r, "name");
        w->pid = s_rd_u32(&r, "pid");
        w->cores = s_rd_u32(&r, "cores");
        w->threads = s_rd_u32(&r, "threads");
        w->state = s_rd_i32(&r, "state");
        w->tiles_done = s_rd_u64(&r, "tiles done");
        w->tiles_inflight = s_rd_u32(&r, "tiles in flight");
        w->last_seen = s_rd_f64(&r, "last seen");
        w->failures = s_rd_u32(&r, "failures");
        w->host = s_rd_str(&r, "host");
        for (int k = 0; k < 3; k++) w->load[k] = s_rd_f64(&r, "load average");
        w->mem_free = s_rd_u64(&r, "free memory");
        w->mem_total = s_rd_u64(&r, "total memory");
        if (!r.rc) check = s_check_worker_info(w, i, err, errlen);
    }
    m->store = r.store;
    int rc = check ? check : s_close(&r, 0);
    if (rc) proto_workers_reply_free(m);
    return rc;
}

void proto_workers_reply_free(proto_workers_reply_t *m)
{
    if (!m) return;
    free(m->workers);
    free(m->store);
    memset(m, 0, sizeof *m);
}

/* ---- LOGS, LOGS_REPLY ---- */

int proto_encode_logs_req(proto_buf_t *b, const proto_logs_req_t *m)
{
    if (m->job == 0) return s_enc_fail(b, PROTO_EINVAL);
    s_begin(b, PROTO_LOGS);
    s_put_u64(b, m->job);
    s_put_u64(b, m->after);
    return s_end(b);
}

int proto_decode_logs_req(const void *data, size_t len, proto_logs_req_t *m, char *err, size_t errlen)
{
    s_rd r;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_LOGS, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->after = s_rd_u64(&r, "after");
    if (!r.rc && m->job == 0) s_fail(&r, PROTO_EINVAL, "job 0");
    int rc = s_close(&r, 0);
    if (rc) memset(m, 0, sizeof *m);
    return rc;
}

static int s_check_logs_reply(const proto_logs_reply_t *m, char *err, size_t errlen)
{
    if (m->job == 0 || m->state < 0 || m->state >= PROTO_JOB_END || m->count > PROTO_MAX_EVENTS)
        return s_errf(err, errlen, PROTO_EINVAL, "LOGS_REPLY: job %" PRIu64 ", state %d, %u events",
                      m->job, (int)m->state, m->count);
    for (uint32_t i = 0; i < m->count; i++) {
        const proto_event_t *e = &m->events[i];
        size_t k = e->kind ? strlen(e->kind) : 0;
        if (!s_str_ok(e->text) || k == 0 || k > PROTO_MAX_EVENT_KIND)
            return s_errf(err, errlen, PROTO_EINVAL, "LOGS_REPLY: event %u: kind of %zu "
                          "characters or text too long", i, k);
        if (!isfinite(e->time) || e->time < 0 || (i > 0 && e->seq <= m->events[i - 1].seq))
            return s_errf(err, errlen, PROTO_EINVAL, "LOGS_REPLY: event %u: time %g or seq %"
                          PRIu64 " not after the one before", i, e->time, e->seq);
    }
    return 0;
}

int proto_encode_logs_reply(proto_buf_t *b, const proto_logs_reply_t *m)
{
    int rc = s_check_logs_reply(m, NULL, 0);
    if (rc) return s_enc_fail(b, rc);
    s_begin(b, PROTO_LOGS_REPLY);
    s_put_u64(b, m->job);
    s_put_i32(b, m->state);
    s_put_u32(b, m->count);
    for (uint32_t i = 0; i < m->count; i++) {
        const proto_event_t *e = &m->events[i];
        s_put_u64(b, e->seq);
        s_put_f64(b, e->time);
        s_put_str(b, e->kind);
        s_put_str(b, e->text);
    }
    return s_end(b);
}

int proto_decode_logs_reply(const void *data, size_t len, proto_logs_reply_t *m, char *err,
                            size_t errlen)
{
    s_rd r;
    proto_event_t *events = NULL;
    memset(m, 0, sizeof *m);
    s_open(&r, data, len, PROTO_LOGS_REPLY, err, errlen);
    m->job = s_rd_u64(&r, "job");
    m->state = s_rd_i32(&r, "state");
    uint32_t count = s_rd_u32(&r, "event count");
    if (!r.rc && count > PROTO_MAX_EVENTS)
        s_fail(&r, PROTO_ELONG, "%u events, limit %u", count, PROTO_MAX_EVENTS);
    if (s_count_ok(&r, count, S_EVENT_MIN, "events") && count > 0) {
        events = xcalloc(count, sizeof *events);
        m->count = count;
    }
    for (uint32_t i = 0; i < m->count && !r.rc; i++) {
        proto_event_t *e = &events[i];
        e->seq = s_rd_u64(&r, "seq");
        e->time = s_rd_f64(&r, "time");
        e->kind = s_rd_str(&r, "kind");
        e->text = s_rd_str(&r, "text");
    }
    m->events = events;
    m->store = r.store;
    int rc = s_close(&r, r.rc ? 0 : s_check_logs_reply(m, err, errlen));
    if (rc) proto_logs_reply_free(m);
    return rc;
}

void proto_logs_reply_free(proto_logs_reply_t *m)
{
    if (!m) return;
    free(m->events);
    free(m->store);
    memset(m, 0, sizeof *m);
}

const char *proto_job_state_name(int32_t state)
{
    static const char *const names[PROTO_JOB_END] = {"queued", "running", "done", "failed",
                                                     "cancelled"};
    return state >= 0 && state < PROTO_JOB_END ? names[state] : "unknown";
}

const char *proto_ctl_action(int32_t op)
{
    static const char *const names[PROTO_CTL_END] = {"control", "pause", "resume",
                                                     "change the priority of", "requeue"};
    return op > 0 && op < PROTO_CTL_END ? names[op] : "control";
}

const char *proto_worker_state_name(int32_t state)
{
    static const char *const names[PROTO_WORKER_END] = {"idle", "busy", "lost"};
    return state >= 0 && state < PROTO_WORKER_END ? names[state] : "unknown";
}
