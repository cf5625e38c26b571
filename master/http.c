/* http.c: the dashboard and JSON API on libmicrohttpd. A small pool of epoll threads parses
 * requests, refuses what it must before any body is read, and hands queries to the main loop
 * (http_serve); the latest frames sit here, shrunk and encoded by the requests.
 *
 * The rules every request meets, in this order, on the call that announces it (before a byte of
 * its body is read):
 *   1. Without a token, Host must be this master's own address with its port: the bound
 *      address, localhost, 127.0.0.1 or [::1] (else 421). A DNS-rebinding page reaches the port
 *      under its own name, so it is refused here.
 *   2. With a token, "Authorization: Bearer TOKEN", exactly (else 401).
 *   3. No route takes a body: Content-Length above 0 or a chunked body is 413, whatever the
 *      method.
 *   4. A POST must carry the header "X-STF-Request: 1", which a cross-site page cannot send
 *      without a CORS preflight (and OPTIONS is 405 here, so no preflight ever succeeds); one
 *      whose Origin is not this Host, or whose Sec-Fetch-Site is other than same-origin or none,
 *      is refused too (403). The dashboard's own POSTs (master/dash/dash.js, apiPost) add the
 *      header; any new button must go through apiPost, and any new POST route gets rule 4 for
 *      free by being a POST. */
#include "master/http.h"

#include <arpa/inet.h>
#include <errno.h>
#include <limits.h>
#include <microhttpd.h>
#include <netdb.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include "common/args.h"
#include "common/image.h"
#include "common/thread.h"
#include "common/wake.h"
#include "common/xalloc.h"

/* The page's files, compiled in by the Makefile (xxd -i master/dash/...). */
extern unsigned char master_dash_index_html[], master_dash_dash_js[], master_dash_dash_css[];
extern unsigned int master_dash_index_html_len, master_dash_dash_js_len, master_dash_dash_css_len;

#define S_TOKEN_MIN 16
#define S_TOKEN_MAX 256
/* Connections wait in epoll, not in threads, so that held-open ones cost a descriptor each and
 * block no one; a request's thread waits only for the main loop's answer. Every user of a
 * loopback bind shares 127.0.0.1, so the per-address limit is well above what one dashboard
 * needs rather than tight. */
#define S_THREADS 4
#define S_MAX_CONNECTIONS 512
#define S_MAX_PER_IP 128
#define S_CONNECTION_TIMEOUT 10   /* seconds a connection may send nothing */
#define S_CSRF_HEADER "X-STF-Request"
#define S_HOSTS 8                 /* 4 names, with the port and (port 80) without */

typedef struct s_pending {
    http_query_t q;
    int done;
    struct s_pending *next;
} s_pending;

/* A job's latest frame: the stitched pixels as the main loop handed them over, until the first
 * request shrinks and encodes them (in that request's thread), then the PNG. */
typedef struct {
    uint64_t job;               /* 0 = empty */
    int frame, w, h;
    float *rgba;                /* full size, or NULL once encoded (or while being encoded) */
    unsigned char *png;
    size_t png_len;
    int encoding;               /* a request thread is making the PNG of this frame */
    uint64_t stamp;             /* set for each frame handed over: which one a PNG is of, and
                                 * the least recently updated slot is the one replaced */
} s_preview;

struct http {
    struct MHD_Daemon *daemon;
    char token[S_TOKEN_MAX + 1];  /* "" = no token */
    char address[300];
    char hosts[S_HOSTS][300];   /* without a token, the Host values answered (rule 1) */
    int nhosts;
    pthread_mutex_t mu;
    pthread_cond_t cv;
    s_pending *queue;           /* waiting for the main loop, newest first */
    int quit;
    wake_t wake;                /* wakes the main loop's poll when queries wait */
    /* The previews have their own lock, which no one holds for long: the main loop only swaps
     * a pointer in, and encoding happens outside it. */
    pthread_mutex_t pmu;
    pthread_cond_t pcv;
    s_preview previews[HTTP_PREVIEW_JOBS];
    uint64_t stamp;
};

static const struct {
    const char *path, *type;
    unsigned char *data;        /* xxd's arrays; MHD's API takes a (never written) void * */
    const unsigned int *len;
} s_assets[] = {
    {"/", "text/html; charset=utf-8", master_dash_index_html, &master_dash_index_html_len},
    {"/index.html", "text/html; charset=utf-8", master_dash_index_html, &master_dash_index_html_len},
    {"/dash.js", "text/javascript; charset=utf-8", master_dash_dash_js, &master_dash_dash_js_len},
    {"/dash.css", "text/css; charset=utf-8", master_dash_dash_css, &master_dash_dash_css_len},
};

/* ---- responses ---- */

static enum MHD_Result s_respond(struct MHD_Connection *c, unsigned status, const char *type,
                                 void *body, size_t len, enum MHD_ResponseMemoryMode mode)
{
    struct MHD_Response *r = MHD_create_response_from_buffer(len, body, mode);
    if (!r) {
        if (mode == MHD_RESPMEM_MUST_FREE) free(body);
        return MHD_NO;
    }
    int bad = MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, type) != MHD_YES ||
              MHD_add_response_header(r, "X-Content-Type-Options", "nosniff") != MHD_YES ||
              MHD_add_response_header(r, MHD_HTTP_HEADER_CACHE_CONTROL, "no-store") != MHD_YES ||
              MHD_add_response_header(r, "Content-Security-Policy",
                                      "default-src 'self'; img-src 'self'; frame-ancestors 'none'") != MHD_YES;
    if (status == MHD_HTTP_UNAUTHORIZED)
        bad |= MHD_add_response_header(r, MHD_HTTP_HEADER_WWW_AUTHENTICATE, "Bearer") != MHD_YES;
    if (status == MHD_HTTP_METHOD_NOT_ALLOWED)
        bad |= MHD_add_response_header(r, MHD_HTTP_HEADER_ALLOW, "GET, HEAD, POST") != MHD_YES;
    enum MHD_Result rc = bad ? MHD_NO : MHD_queue_response(c, status, r);
    MHD_destroy_response(r);
    return rc;
}

/* {"error":"..."} with the given status; msg is plain ASCII from this file. */
static enum MHD_Result s_error(struct MHD_Connection *c, unsigned status, const char *msg)
{
    char *body = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f) return MHD_NO;
    fprintf(f, "{\"error\":\"%s\"}\n", msg);
    if (fclose(f)) {
        free(body);
        return MHD_NO;
    }
    return s_respond(c, status, "application/json", body, len, MHD_RESPMEM_MUST_FREE);
}

/* ---- the main loop's side ---- */

int http_fd(const http_t *h)
{
    return wake_fd(&h->wake);
}

void http_serve(http_t *h, void (*answer)(void *ctx, http_query_t *q), void *ctx)
{
    wake_drain(&h->wake);
    pthread_mutex_lock(&h->mu);
    s_pending *list = h->queue;
    h->queue = NULL;
    pthread_mutex_unlock(&h->mu);
    if (!list) return;
    /* Answered without the lock: the waiting threads only look at q once done is set. */
    for (s_pending *p = list; p; p = p->next) answer(ctx, &p->q);
    pthread_mutex_lock(&h->mu);
    for (s_pending *p = list, *next; p; p = next) {
        next = p->next;
        p->done = 1;
    }
    pthread_cond_broadcast(&h->cv);
    pthread_mutex_unlock(&h->mu);
}

/* Hands q to the main loop and waits for its answer. Returns 0, or -1 if the server stops. */
static int s_ask(http_t *h, http_query_t *q)
{
    s_pending p = {*q, 0, NULL};
    pthread_mutex_lock(&h->mu);
    if (h->quit) {
        pthread_mutex_unlock(&h->mu);
        return -1;
    }
    p.next = h->queue;
    h->queue = &p;
    /* A failed wake costs only latency: the main loop also serves queries on every turn, at
     * least twice a heartbeat interval. */
    wake_signal(&h->wake, "http");
    while (!p.done && !h->quit) pthread_cond_wait(&h->cv, &h->mu);
    if (!p.done) {
        /* Stopping: take it out of the queue if the main loop never saw it. */
        for (s_pending **pp = &h->queue; *pp; pp = &(*pp)->next)
            if (*pp == &p) {
                *pp = p.next;
                break;
            }
    }
    pthread_mutex_unlock(&h->mu);
    *q = p.q;
    return p.done ? 0 : -1;
}

/* ---- previews ---- */

void http_set_preview(http_t *h, uint64_t job, int frame, int w, int hgt, float *rgba)
{
    pthread_mutex_lock(&h->pmu);
    s_preview *slot = NULL;
    for (int i = 0; i < HTTP_PREVIEW_JOBS && !slot; i++)
        if (h->previews[i].job == job) slot = &h->previews[i];
    for (int i = 0; i < HTTP_PREVIEW_JOBS && !slot; i++)
        if (!h->previews[i].job) slot = &h->previews[i];
    if (!slot) {
        slot = &h->previews[0];
        for (int i = 1; i < HTTP_PREVIEW_JOBS; i++)
            if (h->previews[i].stamp < slot->stamp) slot = &h->previews[i];
    }
    free(slot->rgba);
    free(slot->png);
    /* A thread still encoding the old frame finds another stamp here and keeps its PNG to
     * itself. */
    *slot = (s_preview){job, frame, w, hgt, rgba, NULL, 0, 0, ++h->stamp};
    pthread_mutex_unlock(&h->pmu);
}

/* Shrinks and encodes a frame; frees rgba. Returns 0 or -1. */
static int s_encode(int w, int hgt, float *rgba, unsigned char **png, size_t *len)
{
    char err[256];
    int sw, sh;
    float *small;
    int rc = image_downscale(w, hgt, rgba, HTTP_PREVIEW_EDGE, &sw, &sh, &small, err, sizeof err);
    free(rgba);
    if (rc) return -1;
    rc = image_png_memory(sw, sh, small, png, len, err, sizeof err);
    free(small);
    return rc;
}

/* The PNG of job's latest frame, made by the first request that wants it. */
static enum MHD_Result s_preview_png(http_t *h, struct MHD_Connection *c, uint64_t job)
{
    unsigned char *png = NULL;
    size_t len = 0;
    pthread_mutex_lock(&h->pmu);
    for (;;) {
        s_preview *p = NULL;
        for (int i = 0; i < HTTP_PREVIEW_JOBS; i++)
            if (h->previews[i].job == job) p = &h->previews[i];
        if (!p) {
            pthread_mutex_unlock(&h->pmu);
            return s_error(c, MHD_HTTP_NOT_FOUND, "no frame of this job to show");
        }
        if (p->png) {
            png = xmalloc(p->png_len);
            memcpy(png, p->png, p->png_len);
            len = p->png_len;
            break;
        }
        if (p->encoding) {
            pthread_cond_wait(&h->pcv, &h->pmu);
            continue;
        }
        int w = p->w, hgt = p->h;
        uint64_t stamp = p->stamp;
        float *rgba = p->rgba;
        p->rgba = NULL;
        p->encoding = 1;
        pthread_mutex_unlock(&h->pmu);
        int rc = s_encode(w, hgt, rgba, &png, &len);
        pthread_mutex_lock(&h->pmu);
        for (int i = 0; i < HTTP_PREVIEW_JOBS; i++) {
            s_preview *q = &h->previews[i];
            if (q->stamp != stamp) continue;    /* not replaced meanwhile */
            q->encoding = 0;
            if (!rc) {
                q->png = xmalloc(len);
                memcpy(q->png, png, len);
                q->png_len = len;
            }
        }
        pthread_cond_broadcast(&h->pcv);
        if (rc) {
            pthread_mutex_unlock(&h->pmu);
            return s_error(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "cannot encode the frame as PNG");
        }
        break;
    }
    pthread_mutex_unlock(&h->pmu);
    return s_respond(c, MHD_HTTP_OK, "image/png", png, len, MHD_RESPMEM_MUST_FREE);
}

/* ---- requests ---- */

/* Compares the Authorization header with "Bearer TOKEN" in time that does not depend on where
 * they first differ. */
static int s_authorized(const http_t *h, struct MHD_Connection *c)
{
    if (!h->token[0]) return 1;
    const char *got = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_AUTHORIZATION);
    if (!got || strncmp(got, "Bearer ", 7)) return 0;
    got += 7;
    size_t n = strlen(h->token), m = strlen(got);
    unsigned diff = (unsigned)(n ^ m);
    for (size_t i = 0; i < n; i++) diff |= (unsigned char)h->token[i] ^ (unsigned char)(i < m ? got[i] : 0);
    return diff == 0;
}

/* A job id in the path: digits only, 1 .. 2^63 - 1, and what follows it in *rest. */
static int s_parse_id(const char *s, uint64_t *id, const char **rest)
{
    if (*s < '1' || *s > '9') return -1;
    uint64_t v = 0;
    for (; *s >= '0' && *s <= '9'; s++) {
        if (v > (UINT64_MAX / 2 - 9) / 10) return -1;
        v = v * 10 + (uint64_t)(*s - '0');
    }
    *id = v;
    *rest = s;
    return 0;
}

static enum MHD_Result s_api(http_t *h, struct MHD_Connection *c, const char *url, int post)
{
    http_query_t q = {.kind = HTTP_Q_JOBS, .first = -1, .last = -1};
    const char *rest = "";
    int png = 0;
    if (!strcmp(url, "/api/jobs")) {
        q.kind = HTTP_Q_JOBS;
    } else if (!strcmp(url, "/api/workers")) {
        q.kind = HTTP_Q_WORKERS;
    } else if (!strncmp(url, "/api/jobs/", 10) && s_parse_id(url + 10, &q.job, &rest) == 0) {
        if (!*rest) q.kind = HTTP_Q_JOB;
        else if (!strcmp(rest, "/log")) q.kind = HTTP_Q_LOG;
        else if (!strcmp(rest, "/cancel")) q.kind = HTTP_Q_CANCEL;
        else if (!strcmp(rest, "/pause")) q.kind = HTTP_Q_PAUSE;
        else if (!strcmp(rest, "/resume")) q.kind = HTTP_Q_RESUME;
        else if (!strcmp(rest, "/priority")) q.kind = HTTP_Q_PRIORITY;
        else if (!strcmp(rest, "/requeue")) q.kind = HTTP_Q_REQUEUE;
        else if (!strcmp(rest, "/latest.png")) png = 1;
        else return s_error(c, MHD_HTTP_NOT_FOUND, "not found");
    } else {
        return s_error(c, MHD_HTTP_NOT_FOUND, "not found");
    }
    int action = !png && (q.kind == HTTP_Q_CANCEL || q.kind == HTTP_Q_PAUSE ||
                          q.kind == HTTP_Q_RESUME || q.kind == HTTP_Q_PRIORITY ||
                          q.kind == HTTP_Q_REQUEUE);
    if (post != action)
        return s_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, post ? "read-only" : "job control needs POST");
    if (q.kind == HTTP_Q_PRIORITY) {
        const char *v = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "value");
        if (!v || args_parse_int(v, INT32_MIN, INT32_MAX, &q.value))
            return s_error(c, MHD_HTTP_BAD_REQUEST, "value: expected a whole-number priority");
    }
    if (q.kind == HTTP_Q_REQUEUE) {
        const char *v = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "frames");
        if (v && args_parse_frames(v, &q.first, &q.last))
            return s_error(c, MHD_HTTP_BAD_REQUEST, "frames: expected A-B or N");
    }
    if (png) return s_preview_png(h, c, q.job);
    if (q.kind == HTTP_Q_LOG) {
        const char *after = MHD_lookup_connection_value(c, MHD_GET_ARGUMENT_KIND, "after");
        if (after) {
            char *end;
            errno = 0;
            unsigned long long v = strtoull(after, &end, 10);
            if (!*after || *end || errno || after[0] == '-' || after[0] == '+')
                return s_error(c, MHD_HTTP_BAD_REQUEST, "after: expected an event number");
            q.after = (uint64_t)v;
        }
    }
    if (s_ask(h, &q)) return s_error(c, MHD_HTTP_SERVICE_UNAVAILABLE, "the master is stopping");
    if (!q.body) {
        /* "unknown job N", as stf says it */
        char unknown[48];
        snprintf(unknown, sizeof unknown, "unknown job %llu", (unsigned long long)q.job);
        const char *why = q.status == MHD_HTTP_NOT_FOUND ? unknown
                          : q.status == MHD_HTTP_CONFLICT ? "the job already ended"
                                                          : "cannot answer";
        return s_error(c, (unsigned)(q.status ? q.status : MHD_HTTP_INTERNAL_SERVER_ERROR), why);
    }
    return s_respond(c, (unsigned)q.status, "application/json", q.body, q.len, MHD_RESPMEM_MUST_FREE);
}

/* Rule 1 (see the top of the file): the Host of a request to a master without a token. */
static int s_host_ok(http_t *h, struct MHD_Connection *c)
{
    if (h->token[0]) return 1;
    const char *host = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_HOST);
    int ok = 0;
    pthread_mutex_lock(&h->mu);       /* the names are set once the port is known */
    for (int i = 0; host && i < h->nhosts && !ok; i++) ok = !strcasecmp(host, h->hosts[i]);
    pthread_mutex_unlock(&h->mu);
    return ok;
}

/* Rule 3: 1 if the request announces a body (a Content-Length other than 0, or chunks). */
static int s_has_body(struct MHD_Connection *c)
{
    const char *len = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_CONTENT_LENGTH);
    const char *te = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_TRANSFER_ENCODING);
    return te != NULL || (len && strspn(len, "0") != strlen(len));
}

/* Rule 4: NULL if a POST may go on, else why not. */
static const char *s_post_refused(struct MHD_Connection *c)
{
    const char *mark = MHD_lookup_connection_value(c, MHD_HEADER_KIND, S_CSRF_HEADER);
    const char *site = MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Sec-Fetch-Site");
    const char *origin = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_ORIGIN);
    const char *host = MHD_lookup_connection_value(c, MHD_HEADER_KIND, MHD_HTTP_HEADER_HOST);
    if (site && strcasecmp(site, "same-origin") && strcasecmp(site, "none"))
        return "a cross-site POST is refused (Sec-Fetch-Site)";
    if (origin && (!host || strncasecmp(origin, "http://", 7) || strcasecmp(origin + 7, host)))
        return "a cross-origin POST is refused (Origin is not this Host)";
    if (!mark || strcmp(mark, "1"))
        return "a POST needs the header " S_CSRF_HEADER ": 1";
    return NULL;
}

static enum MHD_Result s_handler(void *cls, struct MHD_Connection *c, const char *url,
                                 const char *method, const char *version, const char *upload,
                                 size_t *upload_size, void **con_cls)
{
    static int s_seen;
    http_t *h = cls;
    (void)version;
    (void)upload;
    int post = !strcmp(method, MHD_HTTP_METHOD_POST);
    /* The first call announces the request with its headers only: every refusal is queued
     * here, so that MHD sends it and closes the connection without reading a body. */
    if (!*con_cls) {
        *con_cls = &s_seen;
        const char *why;
        if (!s_host_ok(h, c))
            return s_error(c, MHD_HTTP_MISDIRECTED_REQUEST, "this Host is not the master's address");
        if (!s_authorized(h, c)) return s_error(c, MHD_HTTP_UNAUTHORIZED, "a valid bearer token is needed");
        if (s_has_body(c)) return s_error(c, MHD_HTTP_CONTENT_TOO_LARGE, "no request takes a body");
        if (!post && strcmp(method, MHD_HTTP_METHOD_GET) && strcmp(method, MHD_HTTP_METHOD_HEAD))
            return s_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, "method not allowed");
        if (post && (why = s_post_refused(c))) return s_error(c, MHD_HTTP_FORBIDDEN, why);
        return MHD_YES;
    }
    /* Announced without a body, so none comes. */
    if (*upload_size) return MHD_NO;
    if (!strncmp(url, "/api/", 5)) return s_api(h, c, url, post);
    for (size_t i = 0; i < sizeof s_assets / sizeof s_assets[0]; i++) {
        if (strcmp(url, s_assets[i].path)) continue;
        if (post) return s_error(c, MHD_HTTP_METHOD_NOT_ALLOWED, "read-only");
        return s_respond(c, MHD_HTTP_OK, s_assets[i].type, s_assets[i].data,
                         *s_assets[i].len, MHD_RESPMEM_PERSISTENT);
    }
    return s_error(c, MHD_HTTP_NOT_FOUND, "not found");
}

/* ---- start and stop ---- */

/* Decodes %HH as libmicrohttpd does, except that a decoded NUL empties the whole string: the
 * routes are compared as C strings, which would stop at it and take "/dash.js%00.png" for
 * "/dash.js". An emptied path matches nothing (404), an emptied argument is malformed (400). */
static size_t s_unescape(void *cls, struct MHD_Connection *c, char *s)
{
    (void)cls;
    (void)c;
    size_t n = MHD_http_unescape(s);
    if (memchr(s, 0, n)) {
        s[0] = 0;
        return 0;
    }
    return n;
}

static int s_read_token(const char *path, char *token, char *err, size_t errlen)
{
    struct stat st;
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "--http-token %s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    if (fstat(fileno(f), &st) || (st.st_mode & 077)) {
        snprintf(err, errlen, "--http-token %s: readable by others (chmod 600 it)", path);
        fclose(f);
        return -1;
    }
    char line[S_TOKEN_MAX + 3];
    int got = fgets(line, sizeof line, f) != NULL;
    fclose(f);
    size_t n = got ? strcspn(line, "\r\n") : 0;
    line[n] = 0;
    int ok = n >= S_TOKEN_MIN && n <= S_TOKEN_MAX;
    for (size_t i = 0; ok && i < n; i++) ok = line[i] > 0x20 && line[i] < 0x7f;
    if (!ok) {
        snprintf(err, errlen, "--http-token %s: the first line must be a token of %d to %d "
                 "printable characters without blanks", path, S_TOKEN_MIN, S_TOKEN_MAX);
        return -1;
    }
    memcpy(token, line, n + 1);
    return 0;
}

static int s_is_loopback(const struct sockaddr *sa)
{
    if (sa->sa_family == AF_INET)
        return (ntohl(((const struct sockaddr_in *)(const void *)sa)->sin_addr.s_addr) >> 24) == 127;
    if (sa->sa_family == AF_INET6) {
        const struct in6_addr *a = &((const struct sockaddr_in6 *)(const void *)sa)->sin6_addr;
        return IN6_IS_ADDR_LOOPBACK(a) ||
               (IN6_IS_ADDR_V4MAPPED(a) && a->s6_addr[12] == 127);
    }
    return 0;
}

http_t *http_start(const char *bind, const char *token_file, int *bad_usage, char *err,
                   size_t errlen)
{
    *bad_usage = 1;
    char host[256], port[16];
    const char *colon = strrchr(bind, ':');
    const char *h0 = bind, *h1 = colon;
    if (bind[0] == '[') {
        const char *close = strchr(bind, ']');
        if (!close || close[1] != ':') colon = NULL;
        h0 = bind + 1;
        h1 = close;
    }
    if (!colon || h1 <= h0 || (size_t)(h1 - h0) >= sizeof host || strlen(colon + 1) >= sizeof port ||
        !colon[1] || strspn(colon + 1, "0123456789") != strlen(colon + 1) || atol(colon + 1) > 65535) {
        snprintf(err, errlen, "--http %s: expected ADDR:PORT (e.g. 127.0.0.1:8080, [::1]:8080)", bind);
        return NULL;
    }
    snprintf(host, sizeof host, "%.*s", (int)(h1 - h0), h0);
    snprintf(port, sizeof port, "%s", colon + 1);
    struct addrinfo hints, *ai = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_NUMERICSERV | AI_PASSIVE;
    int gai = getaddrinfo(host, port, &hints, &ai);
    if (gai) {
        snprintf(err, errlen, "--http %s: %s", bind, gai_strerror(gai));
        return NULL;
    }
    http_t *h = xcalloc(1, sizeof *h);
    wake_init(&h->wake);
    if (!s_is_loopback(ai->ai_addr) && !token_file) {
        snprintf(err, errlen, "--http %s is not a loopback address: it needs --http-token FILE", bind);
        goto fail;
    }
    if (token_file && s_read_token(token_file, h->token, err, errlen)) goto fail;
    *bad_usage = 0;
    if (wake_open(&h->wake, err, errlen)) goto fail;
    pthread_mutex_init(&h->mu, NULL);
    pthread_cond_init(&h->cv, NULL);
    pthread_mutex_init(&h->pmu, NULL);
    pthread_cond_init(&h->pcv, NULL);
    /* Its threads inherit this mask: SIGINT and SIGTERM stay with the main thread. */
    sigset_t old;
    thread_block_signals(&old);
    unsigned flags = MHD_USE_EPOLL_INTERNAL_THREAD | (ai->ai_family == AF_INET6 ? MHD_USE_IPv6 : 0);
    h->daemon = MHD_start_daemon(flags, 0, NULL, NULL, s_handler, h,
                                 MHD_OPTION_SOCK_ADDR, ai->ai_addr,
                                 MHD_OPTION_THREAD_POOL_SIZE, (unsigned)S_THREADS,
                                 MHD_OPTION_CONNECTION_LIMIT, (unsigned)S_MAX_CONNECTIONS,
                                 MHD_OPTION_PER_IP_CONNECTION_LIMIT, (unsigned)S_MAX_PER_IP,
                                 MHD_OPTION_CONNECTION_TIMEOUT, (unsigned)S_CONNECTION_TIMEOUT,
                                 MHD_OPTION_UNESCAPE_CALLBACK, s_unescape, NULL,
                                 MHD_OPTION_END);
    int e = errno;
    thread_unblock_signals(&old);
    if (!h->daemon) {
        snprintf(err, errlen, "--http %s: cannot listen: %s", bind, e ? strerror(e) : "libmicrohttpd failed");
        pthread_mutex_destroy(&h->mu);
        pthread_cond_destroy(&h->cv);
        pthread_mutex_destroy(&h->pmu);
        pthread_cond_destroy(&h->pcv);
        goto fail;
    }
    const union MHD_DaemonInfo *info = MHD_get_daemon_info(h->daemon, MHD_DAEMON_INFO_BIND_PORT);
    int bound = info ? (int)info->port : atoi(port);
    snprintf(h->address, sizeof h->address, "%s%s%s:%d", ai->ai_family == AF_INET6 ? "[" : "", host,
             ai->ai_family == AF_INET6 ? "]" : "", bound);
    /* Rule 1's names; a browser leaves out the port only when it is 80. */
    const char *names[4] = {NULL, "localhost", "127.0.0.1", "[::1]"};
    pthread_mutex_lock(&h->mu);
    for (int i = 0; i < 4; i++) {
        char *name = h->hosts[h->nhosts++];
        if (names[i]) snprintf(name, sizeof h->hosts[0], "%s:%d", names[i], bound);
        else memcpy(name, h->address, sizeof h->address);
        if (bound == 80) {
            memcpy(h->hosts[h->nhosts], name, sizeof h->hosts[0]);
            h->hosts[h->nhosts++][strlen(name) - 3] = 0;
        }
    }
    pthread_mutex_unlock(&h->mu);
    freeaddrinfo(ai);
    return h;
fail:
    freeaddrinfo(ai);
    wake_close(&h->wake);
    free(h);
    return NULL;
}

void http_stop(http_t *h)
{
    if (!h) return;
    pthread_mutex_lock(&h->mu);
    h->quit = 1;
    pthread_cond_broadcast(&h->cv);
    pthread_mutex_unlock(&h->mu);
    MHD_stop_daemon(h->daemon);
    for (int i = 0; i < HTTP_PREVIEW_JOBS; i++) {
        free(h->previews[i].rgba);
        free(h->previews[i].png);
    }
    pthread_mutex_destroy(&h->mu);
    pthread_cond_destroy(&h->cv);
    pthread_mutex_destroy(&h->pmu);
    pthread_cond_destroy(&h->pcv);
    wake_close(&h->wake);
    free(h);
}

const char *http_address(const http_t *h)
{
    return h->address;
}
