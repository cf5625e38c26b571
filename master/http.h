/* http.h: the master's dashboard and JSON API (stf-master --http ADDR:PORT) over libmicrohttpd.
 * libmicrohttpd answers connections on its own threads, but the farm's state belongs to the
 * main loop: a request is handed to the main loop as a query and its thread waits for the
 * answer, so nothing here reads the scheduler. The page's files are compiled in (master/dash/)
 * and served from memory by exact name: no URL reaches the file system. */
#ifndef STF_HTTP_H
#define STF_HTTP_H
#include <stddef.h>
#include <stdint.h>

typedef enum {
    HTTP_Q_JOBS,        /* GET /api/jobs: the JSON array of stf status --json */
    HTTP_Q_JOB,         /* GET /api/jobs/ID: one job's object */
    HTTP_Q_WORKERS,     /* GET /api/workers: the array of stf workers --json */
    HTTP_Q_LOG,         /* GET /api/jobs/ID/log[?after=SEQ]: the array of stf logs --json */
    HTTP_Q_CANCEL,      /* POST /api/jobs/ID/cancel */
    HTTP_Q_PAUSE,       /* POST /api/jobs/ID/pause */
    HTTP_Q_RESUME,      /* POST /api/jobs/ID/resume */
    HTTP_Q_PRIORITY,    /* POST /api/jobs/ID/priority?value=N */
    HTTP_Q_REQUEUE      /* POST /api/jobs/ID/requeue[?frames=A-B] */
} http_kind_t;

/* One request for the main loop to answer: it sets status (an HTTP code) and body (malloc'd
 * JSON: the answer, or an {"error":...} object that says why for another status; NULL for a
 * small error object made from status). */
typedef struct {
    http_kind_t kind;
    uint64_t job;
    uint64_t after;      /* HTTP_Q_LOG: events with seq greater than this */
    long value;          /* HTTP_Q_PRIORITY: the new priority */
    int first, last;     /* HTTP_Q_REQUEUE: the frames (first -1: all of them) */
    int status;
    char *body;
    size_t len;
} http_query_t;

typedef struct http http_t;

/* Starts serving on bind ("ADDR:PORT": an IPv4 address, [IPv6] or a host name; PORT 0 picks a
 * free one, see http_address). A bind that is not loopback needs token_file (the file holds the
 * bearer token on its first line: 16 to 256 printable characters, no blanks, and the file must
 * not be readable by group or others); with a token every request needs
 * "Authorization: Bearer TOKEN". Returns NULL with a message, and *bad_usage 1 when the
 * command line is at fault (bad address, missing or bad token file) rather than the system. */
http_t *http_start(const char *bind, const char *token_file, int *bad_usage, char *err,
                   size_t errlen);

/* Answers every waiting request with 503 and stops the server's threads (NULL-safe). */
void http_stop(http_t *h);

/* "ADDR:PORT" as bound (with the port picked for PORT 0). */
const char *http_address(const http_t *h);

/* A file descriptor that becomes readable when queries wait (for zmq_poll). */
int http_fd(const http_t *h);

/* From the main loop: answers every waiting query with answer(ctx, q). */
void http_serve(http_t *h, void (*answer)(void *ctx, http_query_t *q), void *ctx);

/* From the main loop: takes job's latest stitched frame (w x h linear RGBA, malloc'd; freed
 * here) for GET /api/jobs/ID/latest.png, which shrinks it to at most HTTP_PREVIEW_EDGE pixels
 * and encodes it on its own thread the first time it is asked for, so that the main loop pays
 * nothing but a pointer. The latest HTTP_PREVIEW_JOBS jobs keep theirs. */
#define HTTP_PREVIEW_EDGE 480
#define HTTP_PREVIEW_JOBS 4
void http_set_preview(http_t *h, uint64_t job, int frame, int w, int hgt, float *rgba);

#endif
