/* proto.h: the farm's wire protocol, pure encode/decode with no sockets. Every zmq frame is one
 * message: a 12-byte header (magic "STF1", version u16, type u16, payload length u32) and an
 * explicit little-endian payload. Nothing is a raw struct dump. */
#ifndef STF_PROTO_H
#define STF_PROTO_H
#include <stddef.h>
#include <stdint.h>
#include "common/mesh.h"
#include "common/passes.h"
#include "common/errsum.h"
#include "common/pset.h"
#include "common/scene.h"

/* 3: JOB carries the scene once per job and worker, FRAME has none; HELLO has no capabilities;
 * LOGS; scenes with gas.source and gas.particles. 4: STATUS_REPLY gives frame range, scene name
 * and times; SUBMIT has flags. 5: HELLO and WORKERS_REPLY carry a worker's render threads next
 * to its cores, which are now the CPUs it may run on (version 4's cores were its threads).
 * 6: FRAME_DELTA, a frame as the new steps and the points that left of a frame the worker holds.
 * 7: RESULT carries its channels per pixel (R G B A, then the scene's extra layers). 8: JOB
 * carries the scene's meshes. 9: SUBMIT has --after job ids; CONTROL (pause, resume, priority,
 * requeue); STATUS_REPLY says paused; LOAD (a worker's host, load average and memory) and
 * WORKERS_REPLY carries it; TILE_FAILED says when the worker lacked the frame or the job. 10: RESULT carries
 * the tile's error estimate and adaptive counts, STATUS_REPLY each job's latest frame error.
 * 11: STATUS_REPLY carries each job's seconds paused and its --after jobs */
#define PROTO_VERSION 12
#define PROTO_HEADER_SIZE 12
#define PROTO_MAX_MSG (512u << 20)  /* whole message; the transport sets ZMQ_MAXMSGSIZE to it */
#define PROTO_MAX_STR (1u << 20)    /* any string: scenes, paths, names, messages */
#define PROTO_MAX_DIM SCENE_MAX_DIM /* image coordinates: x0 + w and y0 + h never exceed it */
#define PROTO_MAX_TILE_EDGE 4096   /* the largest square tile, a master's --tile limit */
#define PROTO_MAX_TILE_PIXELS (1u << 24) /* w * h of one tile (PROTO_MAX_TILE_EDGE squared): its
                                          * RESULT is <= 256 MiB */
/* The floats of one RESULT: a full-size tile of RGBA, or a smaller one with more channels. */
#define PROTO_MAX_TILE_FLOATS ((size_t)PROTO_MAX_TILE_PIXELS * 4)
#define PROTO_MAX_CREDIT 4096
#define PROTO_MAX_ROUNDS 64         /* a RESULT's rounds: doubling from 1 sample past 2^64 */
/* Tiles a master lets one worker hold at most, whatever its credit and cores: well below
 * ZeroMQ's send queue of 1000 messages per peer, which a burst of TILEs must never fill (a
 * full queue fails the send, and the worker is dropped). */
#define PROTO_MAX_HELD 512
#define PROTO_MAX_CORES 65536      /* a worker's cores, and its render threads */
/* A worker keeps the highest-numbered frame of each of the last PROTO_HELD_JOBS jobs it was sent
 * a frame of (last by arrival), for the job's next FRAME_DELTA to build on; the master counts on
 * that and on nothing more. */
#define PROTO_HELD_JOBS 2

/* Paranoid Pirate heartbeats: a peer silent for LIVENESS intervals is taken for dead; anything
 * sent counts as a heartbeat, so HEARTBEAT goes out only after an interval with nothing else.
 * The master's interval rules: it tells each worker in WELCOME. */
#define PROTO_HEARTBEAT_MS 1000     /* default interval (--heartbeat-ms) */
#define PROTO_MIN_HEARTBEAT_MS 10
#define PROTO_MAX_HEARTBEAT_MS 60000
#define PROTO_HEARTBEAT_LIVENESS 3
/* A worker that lost its master reconnects after MIN, doubling up to MAX, back to MIN once the
 * master has answered; libzmq's own connect retries use the same bounds. MAX is low on purpose
 * (the Paranoid Pirate's 32 s left a restarted master without workers for half a minute): a
 * connect attempt a second per worker costs the network nothing, and a worker rejoins a master
 * that comes back within about MAX however long it was away. */
#define PROTO_RECONNECT_MIN_MS 250
#define PROTO_RECONNECT_MAX_MS 1000
#define PROTO_MAX_EVENTS 10000      /* events in one LOGS_REPLY; the client asks again for more */
#define PROTO_MAX_EVENT_KIND 32
#define PROTO_MAX_AFTER 16          /* jobs a SUBMIT may wait for */

/* Decoder (and encoder) results: 0 or one of these. */
enum {
    PROTO_ETRUNC = -1,   /* fewer bytes than the header or a field needs */
    PROTO_ELONG = -2,    /* over a size limit, or bytes left over */
    PROTO_EMAGIC = -3,   /* not "STF1" */
    PROTO_EVERSION = -4, /* a peer speaking another protocol version */
    PROTO_ETYPE = -5,    /* unknown type, or not the type this decoder reads */
    PROTO_EINVAL = -6    /* well-formed but inconsistent: counts, ranges, enums, NaN */
};

typedef enum {
    PROTO_HELLO = 1,      /* worker -> master */
    PROTO_READY,          /* worker -> master */
    PROTO_HEARTBEAT,      /* both ways, empty */
    PROTO_BYE,            /* worker -> master when exiting, empty */
    PROTO_DISCONNECT,     /* master -> worker: reconnect and say HELLO again, empty */
    PROTO_FRAME,          /* master -> worker */
    PROTO_TILE,           /* master -> worker */
    PROTO_RESULT,         /* worker -> master */
    PROTO_TILE_FAILED,    /* worker -> master */
    PROTO_SUBMIT,         /* client -> master */
    PROTO_SUBMIT_REPLY,
    PROTO_STATUS,         /* client -> master */
    PROTO_STATUS_REPLY,
    PROTO_CANCEL,         /* client -> master */
    PROTO_CANCEL_REPLY,
    PROTO_WORKERS,        /* client -> master, empty */
    PROTO_WORKERS_REPLY,
    PROTO_ERROR,          /* master -> anyone, for requests it cannot answer */
    PROTO_WELCOME,        /* master -> worker, the answer to HELLO */
    PROTO_JOB,            /* master -> worker, a job's scene: before the job's first FRAME */
    PROTO_LOGS,           /* client -> master: a job's events */
    PROTO_LOGS_REPLY,
    PROTO_FRAME_DELTA,    /* master -> worker: a FRAME told as a change to one the worker holds */
    PROTO_CONTROL,        /* client -> master: pause, resume, priority, requeue */
    PROTO_CONTROL_REPLY,
    PROTO_LOAD,           /* worker -> master, every heartbeat interval: host, load, memory */
    PROTO_TYPE_END
} proto_type_t;

/* SUBMIT flags. */
enum { PROTO_SUBMIT_SKIP_EXISTING = 1u << 0, /* leave out frames whose file is this scene's */
       PROTO_SUBMIT_CHECK = 1u << 1,  /* stf submit --check: make the checks, make no job; the
                                       * reply's job is the id the job would have had */
       PROTO_SUBMIT_FRAME_LIST = 1u << 2, /* a frame list follows the flags (set by the
                                           * encoder when proto_submit_t.frames is not "") */
       PROTO_SUBMIT_ALL = PROTO_SUBMIT_SKIP_EXISTING | PROTO_SUBMIT_CHECK |
                          PROTO_SUBMIT_FRAME_LIST };

/* Reply status (SUBMIT_REPLY, CANCEL_REPLY, ERROR). */
typedef enum {
    PROTO_ST_OK = 0,
    PROTO_ST_BADREQ,      /* malformed or invalid request */
    PROTO_ST_NOTFOUND,    /* unknown job id */
    PROTO_ST_STATE,       /* not possible in the job's state (e.g. cancelling a done job) */
    PROTO_ST_INTERNAL,
    PROTO_ST_DENIED,      /* the sender's CURVE key is not in the master's allow list */
    PROTO_ST_END
} proto_status_t;

typedef enum {
    PROTO_JOB_QUEUED = 0, PROTO_JOB_RUNNING, PROTO_JOB_DONE, PROTO_JOB_FAILED,
    PROTO_JOB_CANCELLED, PROTO_JOB_END
} proto_job_state_t;

typedef enum { PROTO_WORKER_IDLE = 0, PROTO_WORKER_BUSY, PROTO_WORKER_LOST, PROTO_WORKER_END } proto_worker_state_t;

/* The growable output buffer of every encoder. Zero-initialise or proto_buf_init. */
typedef struct {
    unsigned char *data;
    size_t len, cap;
} proto_buf_t;

void proto_buf_init(proto_buf_t *b);
void proto_buf_free(proto_buf_t *b);  /* NULL-safe; leaves b empty and reusable */

/* The message structs are views: their strings and arrays are const pointers that an encoder
 * only reads, so a caller fills them with whatever it has (NULL strings are sent as ""). A
 * decoder points them into storage of its own, held in the struct's `store` (NULL when
 * encoding) and released by proto_X_free (NULL-safe, leaves the struct zeroed). Decoded
 * strings are NUL-terminated and never contain NUL.
 *
 * Every encoder replaces b's contents with one message and returns 0, or a PROTO_E* code
 * with b->len = 0 when the struct breaks a rule its decoder enforces (so nothing is sent
 * that the peer would reject). Every decoder returns 0, or a PROTO_E* code with a one-line
 * message in err and *m zeroed (nothing to free). */

typedef struct {
    const char *name;    /* non-empty, e.g. "host:pid" */
    uint32_t pid;        /* > 0 */
    uint32_t cores;      /* the CPUs it may run on (sched_getaffinity), 1 .. PROTO_MAX_CORES */
    uint32_t threads;    /* its render threads (--threads, which may differ), 1 .. PROTO_MAX_CORES:
                          * the master scales its credit with them */
    char *store;
} proto_hello_t;

typedef struct {
    uint32_t credit;     /* tiles it can take on top of those it holds, 0 .. PROTO_MAX_CREDIT */
} proto_ready_t;

/* The master's heartbeat interval, which the worker adopts, so that the two judge each other's
 * silence by the same clock even when only one of them was given --heartbeat-ms. */
typedef struct {
    uint32_t heartbeat_ms;  /* PROTO_MIN_HEARTBEAT_MS .. PROTO_MAX_HEARTBEAT_MS */
} proto_welcome_t;

/* A job's scene, sent to a worker once, before the first FRAME of the job it gets, and again
 * after it reconnects or reports a tile it could not render (it may have evicted the job). A
 * worker keeps the parsed and validated scene for the job's frames; a JOB with a known id
 * replaces it (and the frames it had of that id: a restarted master reuses ids). */
typedef struct {
    uint64_t job;        /* > 0 */
    const char *scene;   /* INI text (scene_to_ini), non-empty */
    /* The meshes of the scene's [mesh] sections (NULL when encoding: none), so that workers,
     * which share no file system, never read a file: per section with triangles, its index,
     * vertex and triangle counts, the vertices (f32 x, y, z) and the triangles (u32 a, b, c),
     * within mesh_set_check's rules and limits (MESH_MAX_TRIANGLES, MESH_MAX_VERTICES). */
    const mesh_set_t *meshes;
    char *store;
    mesh_set_t *mesh_store;      /* decoded: the meshes (meshes points at it), or NULL */
} proto_job_t;

/* One frame of a job: its number and 4D particle set, and nothing the JOB already said.
 * pset: points grouped by step, newest first, with t[i] == step_t[step of i] exactly and
 * step_t strictly decreasing; nsteps <= PSET_MAX_STEPS, x, y, z, tc, step_t finite, step_dt
 * finite and >= 0. Neither t nor the ids are sent: the decoder rebuilds t from the grouping
 * and sets every id to 0. */
typedef struct {
    uint64_t job;
    int32_t frame;
    const pset_t *pset;
} proto_frame_t;

typedef struct {
    int32_t x0, y0, w, h;   /* x0, y0 >= 0; w, h >= 1; x0 + w, y0 + h <= PROTO_MAX_DIM;
                             * w * h <= PROTO_MAX_TILE_PIXELS */
} proto_rect_t;

typedef struct {
    uint64_t job;
    int32_t frame;
    uint32_t tile;
    uint32_t attempt;    /* the master drops results whose attempt is not the current one */
    proto_rect_t rect;
    /* Adaptive sampling: the error target this pass of the frame plans for, in place of the
     * scene's render.target_error; 0 = the scene's own (the first pass), else finite and > 0
     * (a later pass, after the frame ended above its target: master/sched.c). */
    double target;
} proto_tile_t;

typedef struct {
    uint64_t job;
    int32_t frame;
    uint32_t tile, attempt;
    proto_rect_t rect;
    double seconds;      /* render time, finite and >= 0 */
    uint64_t samples;
    uint32_t channels;   /* floats per pixel, 4 .. PASSES_MAX_CHANNELS: R G B A, then the
                          * extra layers of the job's scene (common/passes.h) in its order;
                          * w * h * channels <= PROTO_MAX_TILE_FLOATS */
    /* The tile's error estimate, added up by the master over the frame's tiles: the sum over
     * its pixels of each one's estimated squared error (summed over RGB); the pixels that took
     * render.max_spp above the threshold (<= rect.w * rect.h); the most rounds after the first
     * any pixel took (<= PROTO_MAX_ROUNDS). */
    errsum_t err2;
    uint64_t capped;
    uint32_t rounds;
    uint32_t flags;      /* PROTO_RESULT_*; no other bit set */
    const float *pixels; /* rect.w * rect.h * channels floats, row-major; any values */
    float *store;
} proto_result_t;

/* RESULT's flags. FLOOR: adaptive sampling's plan found that even render.max_spp misses the
 * target, so every pixel whose estimate is above 0 took max_spp: no later pass can do better. */
#define PROTO_RESULT_FLOOR 1u
#define PROTO_RESULT_FLAGS PROTO_RESULT_FLOOR

typedef struct {
    uint64_t job;
    int32_t frame;
    uint32_t tile, attempt;
    const char *message;
    uint32_t missing;    /* PROTO_MISSING_*: why the worker could not even start the tile */
    char *store;
} proto_tile_failed_t;

/* TILE_FAILED's missing: the worker did not have the frame, or the frame's job (it evicted
 * it): no fault of the tile's when the master had not sent it with this assignment. */
enum { PROTO_MISSING_NONE = 0, PROTO_MISSING_FRAME, PROTO_MISSING_JOB, PROTO_MISSING_END };

typedef struct {
    const char *scene;   /* INI text */
    int32_t first, last; /* first <= last */
    const char *output;  /* absolute path pattern, starts with '/' */
    int32_t priority;    /* higher runs first */
    uint32_t flags;      /* PROTO_SUBMIT_* */
    const char *frames;  /* the frames of first..last to render: a canonical frame list
                          * (args_parse_frame_list) spanning exactly first..last, or NULL / ""
                          * for all of them; sent after the flags only when not "" */
    uint32_t nafter;     /* 0 .. PROTO_MAX_AFTER */
    const uint64_t *after;   /* job ids (> 0) that must end done before this one starts */
    uint64_t after_store[PROTO_MAX_AFTER];
    char *store;
} proto_submit_t;

/* CONTROL operations. */
typedef enum {
    PROTO_CTL_PAUSE = 1, PROTO_CTL_RESUME, PROTO_CTL_PRIORITY, PROTO_CTL_REQUEUE, PROTO_CTL_END
} proto_ctl_op_t;

/* CONTROL: an operation on one job; the master answers with CONTROL_REPLY (proto_reply_t). */
typedef struct {
    uint64_t job;        /* > 0 */
    uint32_t op;         /* proto_ctl_op_t */
    int32_t priority;    /* PRIORITY */
    int32_t first, last; /* REQUEUE: first <= last */
    uint32_t all;        /* REQUEUE: 1 = the job's whole range (first, last unused) */
} proto_control_t;

/* LOAD: what a worker's machine looks like, sent on the heartbeat clock. */
typedef struct {
    const char *host;    /* gethostname, non-empty */
    double load[3];      /* 1, 5 and 15 minute load averages, finite, >= 0 */
    uint64_t mem_free;   /* bytes available (MemAvailable) */
    uint64_t mem_total;  /* bytes */
    char *store;
} proto_load_t;

/* SUBMIT_REPLY, CANCEL_REPLY, CONTROL_REPLY and ERROR. job is only sent in SUBMIT_REPLY; ERROR needs a
 * status other than PROTO_ST_OK. */
typedef struct {
    int32_t status;      /* proto_status_t */
    uint64_t job;
    const char *message;
    char *store;
} proto_reply_t;

/* proto_job_info_t's eta of a running job while no worker is connected: nothing renders, so
 * there is no time left to estimate. Old readers take it as unknown (negative). */
#define PROTO_ETA_NO_WORKERS (-2.0)

/* STATUS and CANCEL: one job id (STATUS: 0 = all jobs). */
typedef struct {
    uint64_t job;
} proto_job_req_t;

typedef struct {
    uint64_t id;
    int32_t state;       /* proto_job_state_t */
    int32_t frame;       /* frame being rendered (or last rendered) */
    uint32_t frames_done, frames_total;
    uint32_t tiles_done, tiles_total;   /* of the current frame */
    uint32_t tiles_inflight, workers;
    double eta;          /* seconds, finite; negative = unknown (PROTO_ETA_NO_WORKERS: a
                          * running job that no worker can render, none being connected) */
    int32_t priority;
    const char *message; /* error reason, may be "" */
    const char *output;
    int32_t first, last; /* the job's frame range */
    const char *scene;   /* the scene's name (scene.name), may be "" */
    double submitted, started, ended;   /* UNIX seconds, finite; 0 = not yet */
    uint32_t paused;     /* 0 or 1: stf pause holds it */
    double error;        /* stf:error of the latest frame written, finite; negative = none yet */
    double paused_s;     /* seconds paused since it started (the pause it is in included),
                          * finite, >= 0: elapsed less this is the time it could render */
    uint32_t nafter;     /* 0 .. PROTO_MAX_AFTER: the jobs its submit --after named */
    uint64_t after[PROTO_MAX_AFTER];
} proto_job_info_t;

typedef struct {
    uint32_t count;
    proto_job_info_t *jobs;  /* decoded: malloc'd, freed by proto_status_reply_free */
    char *store;             /* the jobs' strings */
} proto_status_reply_t;

typedef struct {
    const char *name;
    uint32_t pid, cores, threads;   /* as its HELLO said */
    int32_t state;       /* proto_worker_state_t */
    uint64_t tiles_done;
    uint32_t tiles_inflight;
    double last_seen;    /* seconds since last message, finite and >= 0 */
    uint32_t failures;
    const char *host;    /* its latest LOAD ("" before the first) */
    double load[3];      /* load averages, finite, >= 0 */
    uint64_t mem_free, mem_total;
} proto_worker_info_t;

typedef struct {
    uint32_t count;
    proto_worker_info_t *workers;  /* decoded: malloc'd, freed by proto_workers_reply_free */
    char *store;                   /* the workers' names */
} proto_workers_reply_t;

/* LOGS: the events of job with seq greater than `after` (0 = from the first). */
typedef struct {
    uint64_t job;        /* > 0 */
    uint64_t after;
} proto_logs_req_t;

/* One event of a job's log, as the master's state keeps it. */
typedef struct {
    uint64_t seq;        /* increasing: the next LOGS asks for those after the last one seen */
    double time;         /* seconds since the Unix epoch, finite and >= 0 */
    const char *kind;    /* 1 .. PROTO_MAX_EVENT_KIND characters: "submitted", "frame", ... */
    const char *text;    /* may be "" */
} proto_event_t;

/* The job's state and at most PROTO_MAX_EVENTS of its events, oldest first (fewer than that:
 * there are no more for now). */
typedef struct {
    uint64_t job;
    int32_t state;       /* proto_job_state_t */
    uint32_t count;
    proto_event_t *events;        /* decoded: malloc'd, freed by proto_logs_reply_free */
    char *store;                  /* the events' strings */
} proto_logs_reply_t;

/* Checks the header (size limit, magic, version, known type, payload length == the bytes
 * after the header) and stores the type. Returns 0 or a PROTO_E* code with err filled. */
int proto_peek_type(const void *data, size_t len, int *type, char *err, size_t errlen);

/* The longest message a master whose tiles hold at most tile_pixels may legitimately receive
 * (a RESULT of that size, or a SUBMIT with the longest strings): its ZMQ_MAXMSGSIZE, so that
 * a peer cannot make it buffer PROTO_MAX_MSG. */
size_t proto_max_to_master(uint32_t tile_pixels);

/* A short name for a type ("FRAME") or code ("truncated"). */
const char *proto_type_name(int type);
const char *proto_strerror(int code);

/* HEARTBEAT, BYE, DISCONNECT and WORKERS carry nothing. The decoder accepts exactly type. */
int proto_encode_empty(proto_buf_t *b, int type);
int proto_decode_empty(const void *data, size_t len, int type, char *err, size_t errlen);

int proto_encode_hello(proto_buf_t *b, const proto_hello_t *m);
int proto_decode_hello(const void *data, size_t len, proto_hello_t *m, char *err, size_t errlen);
void proto_hello_free(proto_hello_t *m);

int proto_encode_ready(proto_buf_t *b, const proto_ready_t *m);
int proto_encode_welcome(proto_buf_t *b, const proto_welcome_t *m);
int proto_decode_welcome(const void *data, size_t len, proto_welcome_t *m, char *err, size_t errlen);
int proto_decode_ready(const void *data, size_t len, proto_ready_t *m, char *err, size_t errlen);

int proto_encode_job(proto_buf_t *b, const proto_job_t *m);
int proto_decode_job(const void *data, size_t len, proto_job_t *m, char *err, size_t errlen);
void proto_job_free(proto_job_t *m);

/* The decoder fills ps (which it initialises: on success the caller pset_free's it, on
 * failure it is left empty) and points m->pset at it. */
int proto_encode_frame(proto_buf_t *b, const proto_frame_t *m);
int proto_decode_frame(const void *data, size_t len, proto_frame_t *m, pset_t *ps, char *err,
                       size_t errlen);

/* FRAME_DELTA: frame m->frame of job m->job told to a worker that holds frame `base` of the
 * same job: the set is some new steps (sent whole, newest first), then the base's steps from
 * its newest, in order, each less the points that left it (their indices in the base's step,
 * ascending). What it decodes to is bit for bit what the FRAME of the same set decodes to.
 * The form is canonical: a step is shared exactly when its time is the base's newest step's
 * or older, and a point is counted as left only where keeping it would not give the same set
 * (the first of equal points is the one kept).
 *
 * The encoder takes both whole sets (base as the worker holds it, or as it was sent) and runs
 * every check of the decoder; it returns PROTO_EINVAL when m's set is not of that form against
 * base's (an old step that is not in the base, or holds a point it does not), and the caller
 * sends a FRAME. */
int proto_encode_frame_delta(proto_buf_t *b, const proto_frame_t *m, const proto_frame_t *base);

/* Checks the header and reads the job, frame and base frame a FRAME_DELTA names, so that the
 * receiver can look up the base before decoding. Returns 0 or a PROTO_E* code with err. */
int proto_peek_frame_delta(const void *data, size_t len, uint64_t *job, int32_t *frame,
                           int32_t *base, char *err, size_t errlen);

/* Decodes a FRAME_DELTA on base (whose job and frame must be those the message names; base's
 * set grouped as a decoded FRAME's is) into ps, as proto_decode_frame does: ps initialised,
 * m->pset = ps, t rebuilt from the steps and every id 0. Every count, index and step time is
 * checked against the message's bytes and the base before it is used. */
int proto_decode_frame_delta(const void *data, size_t len, const proto_frame_t *base,
                             proto_frame_t *m, pset_t *ps, char *err, size_t errlen);

int proto_encode_tile(proto_buf_t *b, const proto_tile_t *m);
int proto_decode_tile(const void *data, size_t len, proto_tile_t *m, char *err, size_t errlen);

int proto_encode_result(proto_buf_t *b, const proto_result_t *m);
int proto_decode_result(const void *data, size_t len, proto_result_t *m, char *err, size_t errlen);
void proto_result_free(proto_result_t *m);

int proto_encode_tile_failed(proto_buf_t *b, const proto_tile_failed_t *m);
int proto_decode_tile_failed(const void *data, size_t len, proto_tile_failed_t *m, char *err,
                             size_t errlen);
void proto_tile_failed_free(proto_tile_failed_t *m);

int proto_encode_submit(proto_buf_t *b, const proto_submit_t *m);
int proto_decode_submit(const void *data, size_t len, proto_submit_t *m, char *err, size_t errlen);
void proto_submit_free(proto_submit_t *m);

int proto_encode_control(proto_buf_t *b, const proto_control_t *m);
int proto_decode_control(const void *data, size_t len, proto_control_t *m, char *err, size_t errlen);

int proto_encode_load(proto_buf_t *b, const proto_load_t *m);
int proto_decode_load(const void *data, size_t len, proto_load_t *m, char *err, size_t errlen);
void proto_load_free(proto_load_t *m);

/* type is PROTO_SUBMIT_REPLY, PROTO_CANCEL_REPLY, PROTO_CONTROL_REPLY or PROTO_ERROR. */
int proto_encode_reply(proto_buf_t *b, int type, const proto_reply_t *m);
int proto_decode_reply(const void *data, size_t len, int type, proto_reply_t *m, char *err,
                       size_t errlen);
void proto_reply_free(proto_reply_t *m);

/* type is PROTO_STATUS or PROTO_CANCEL. */
int proto_encode_job_req(proto_buf_t *b, int type, const proto_job_req_t *m);
int proto_decode_job_req(const void *data, size_t len, int type, proto_job_req_t *m, char *err,
                         size_t errlen);

int proto_encode_status_reply(proto_buf_t *b, const proto_status_reply_t *m);
int proto_decode_status_reply(const void *data, size_t len, proto_status_reply_t *m, char *err,
                              size_t errlen);
void proto_status_reply_free(proto_status_reply_t *m);

int proto_encode_workers_reply(proto_buf_t *b, const proto_workers_reply_t *m);
int proto_decode_workers_reply(const void *data, size_t len, proto_workers_reply_t *m, char *err,
                               size_t errlen);
void proto_workers_reply_free(proto_workers_reply_t *m);

int proto_encode_logs_req(proto_buf_t *b, const proto_logs_req_t *m);
int proto_decode_logs_req(const void *data, size_t len, proto_logs_req_t *m, char *err, size_t errlen);

int proto_encode_logs_reply(proto_buf_t *b, const proto_logs_reply_t *m);
int proto_decode_logs_reply(const void *data, size_t len, proto_logs_reply_t *m, char *err,
                            size_t errlen);
void proto_logs_reply_free(proto_logs_reply_t *m);

/* Short names of job states ("running") and worker states ("busy"), as clients print them;
 * "unknown" when out of range. */
const char *proto_job_state_name(int32_t state);
/* What a CONTROL op does, worded as the object of "cannot ... job N": "pause", "resume",
 * "change the priority of", "requeue"; "control" for any other op. */
const char *proto_ctl_action(int32_t op);
const char *proto_worker_state_name(int32_t state);

#endif
