/* sched.h: the master's job queue and the job/frame/tile/worker state machine, with no sockets
 * (the main loop does the I/O), so that it can be unit-tested and later persisted (SQLite). */
#ifndef STF_SCHED_H
#define STF_SCHED_H
#include <stddef.h>
#include <stdint.h>
#include "protocol/proto.h"
#include "common/mesh.h"
#include "common/passes.h"
#include "common/errsum.h"
#include "common/scene.h"
#include "common/tiles.h"

#define SCHED_MAX_FRAMES_IN_FLIGHT 2   /* per running job */
/* Jobs rendered side by side, each with its own dynamics thread in the master. A worker caches
 * the scenes of FRAMES_JOBS jobs and FRAMES_CACHE frames (worker/frames.h): every frame of
 * every running job fits (SCHED_MAX_RUNNING * SCHED_MAX_FRAMES_IN_FLIGHT <= FRAMES_CACHE). */
#define SCHED_MAX_RUNNING 4
#define SCHED_MAX_AFTER PROTO_MAX_AFTER /* jobs one job may wait for (submit --after) */
#define SCHED_NOT_IN_JOB 2          /* sched_job_t.written: a frame the job's list leaves out */
#define SCHED_DEFAULT_TILE 64       /* tile edge in pixels of stf-master and stf render */
#define SCHED_AUTO_MIN_TILE 16      /* the least edge sched_set_auto_tile halves the tile to */
#define SCHED_DEFAULT_TASK_TIMEOUT 300  /* seconds before an unanswered tile counts as failed */
#define SCHED_FAIL_WORKERS 3        /* distinct workers a tile may fail on before its job fails */
#define SCHED_MAX_TILE_FAILURES 9   /* failures in all, on however few workers, before it fails */
#define SCHED_MAX_PASSES 8          /* adaptive sampling's passes of a frame at most */
#define SCHED_KEEP_LOST 32          /* lost workers WORKERS still lists */
#define SCHED_KEEP_FINISHED 1000    /* default number of ended jobs STATUS still knows */
#define SCHED_MAX_KEEP_FINISHED 1000000   /* the most a master may be told to keep */

/* Job states are the wire's, so STATUS needs no translation. */
typedef enum {
    SCHED_JOB_QUEUED = PROTO_JOB_QUEUED,
    SCHED_JOB_RUNNING = PROTO_JOB_RUNNING,
    SCHED_JOB_DONE = PROTO_JOB_DONE,
    SCHED_JOB_FAILED = PROTO_JOB_FAILED,
    SCHED_JOB_CANCELLED = PROTO_JOB_CANCELLED
} sched_job_state_t;

typedef enum { SCHED_TILE_PENDING = 0, SCHED_TILE_ASSIGNED, SCHED_TILE_DONE } sched_tile_state_t;

typedef struct {
    sched_tile_state_t state;
    uint32_t attempt;            /* of the latest assignment; 0 = never assigned */
    uint64_t worker;             /* serial of the worker holding it (ASSIGNED) */
    double t_assigned;
    uint64_t failed_by[SCHED_FAIL_WORKERS]; /* distinct worker serials it failed on */
    int nfailed;
    int failures;                /* failures in all, counting repeats on one worker */
    unsigned char carried_job, carried_frame;  /* its assignment came with the JOB, the FRAME */
    char *last_error;
} sched_tile_t;

/* The workers, by serial, that were sent a message (a FRAME, or the running job's JOB) and may
 * be taken to hold it. */
typedef struct {
    uint64_t *serials;
    size_t n, cap;
} sched_sent_t;

/* A tile's error estimate and counts (its RESULT's), summed over the frame's tiles. */
typedef struct {
    errsum_t err2;               /* the pixels' estimated squared errors, summed over RGB */
    uint64_t samples;
    uint64_t capped;             /* pixels that took render.max_spp above the threshold */
    uint32_t rounds;             /* the most rounds after the first of any pixel (a maximum) */
    uint32_t floor;              /* a tile's plan was at its floor (PROTO_RESULT_FLOOR) */
} sched_tally_t;

/* A frame in flight: its tiles, the stitched pixels and the encoded FRAME message. */
typedef struct {
    uint64_t job;
    int frame;
    int width, height, tile, ntiles;      /* tile: its tile edge (sched_set_auto_tile) */
    sched_tile_t *tiles;
    int tiles_done, tiles_assigned;
    int next_pending;            /* no PENDING tile has a lower index */
    float *rgba;                 /* stitched; the caller may take it (and set NULL) before
                                  * sched_frame_finish */
    passes_t layout;             /* the job's channels per pixel (common/passes.h) */
    float *extra;                /* stitched channels 4 .. layout.channels of every pixel, or
                                  * NULL when the scene asks for none */
    double t_start;
    sched_tally_t tally;         /* of the tiles done in this pass */
    int pass;                    /* adaptive sampling's pass of the frame, from 0 */
    double pass_target;          /* the error target its pass plans for; 0 = the scene's */
    uint64_t seq;                /* activation order within its job's run (sched_job_t.activated) */
    unsigned char *msg;          /* FRAME bytes, owned */
    size_t msg_len;
    unsigned char *delta_msg;    /* FRAME_DELTA on frame - 1, owned, or NULL */
    size_t delta_len;
    sched_sent_t sent;           /* the workers that have the FRAME */
} sched_frame_t;

typedef struct {
    uint64_t id;
    sched_job_state_t state;
    scene_t scene;
    int first, last;
    int next_frame;              /* next frame to activate */
    int32_t priority;
    uint32_t flags;              /* PROTO_SUBMIT_*, set by the caller after sched_submit */
    int resume_probe;            /* restored unended from the state file: its frames on disk
                                  * (output_frame_current) count as written, up to the first
                                  * that is not, since a frame written just before a crash may
                                  * not have reached the store; set by the caller */
    char *output;
    mesh_set_t meshes;           /* the scene's meshes, sent in its JOB (sched_job_take_meshes) */
    char message[512];
    uint32_t frames_done;        /* written, or skipped (--skip-existing) */
    uint32_t nframes;            /* the job's frames: first..last, or those its list holds */
    char *frames;                /* the frame list (args_parse_frame_list), NULL = all */
    unsigned char *written;      /* written[f - first]: frame f is written (restored or done),
                                  * or SCHED_NOT_IN_JOB, left out by the frame list */
    int last_frame;              /* latest frame activated (for STATUS) */
    int changed;                 /* queued for sched_next_change */
    double t_submit, t_start;    /* the scheduler's clock (sched_clock); 0 = not known */
    double t_end;                /* when it ended, once it has */
    int paused;                  /* sched_pause: not started (a running one went back to queued) */
    double t_paused;             /* when its current pause began (0: not paused, or paused
                                  * before it first started: that wait is no part of its run) */
    double paused_s;             /* seconds paused after it first started, ended pauses only */
    double t_waiting;            /* when it last went back to queued unpaused after it started
                                  * (pre-empted, requeued, or resumed into a full queue): 0 when not
                                  * so waiting */
    double waited_s;             /* seconds it so waited, ended waits only: like the pauses, no
                                  * part of the rate its ETA comes from (not kept in the state file) */
    uint64_t after[SCHED_MAX_AFTER]; /* the jobs it still waits for to end done */
    size_t nafter;
    uint64_t parents[SCHED_MAX_AFTER]; /* every job its --after named, for STATUS */
    size_t nparents;
    uint32_t starts;             /* times it went running: the main loop restarts its dynamics */
    uint64_t activated;          /* frames activated in this run (sched_frame_t.seq) */
    unsigned char *job_msg;      /* its JOB message while it runs */
    size_t job_len;
    sched_sent_t job_sent;       /* the workers that have it */
    double last_error;           /* stf:error of the latest frame written; negative = none */
} sched_job_t;

/* Jobs per worker whose newest frame the scheduler remembers sending: as many as a worker keeps
 * the newest frame of, for FRAME_DELTA to build on. */
#define SCHED_HELD_JOBS PROTO_HELD_JOBS

/* Job `job`'s frame with the highest number that the worker was sent since the job's JOB, which
 * the worker keeps while it keeps the job; job 0 = an empty slot. */
typedef struct {
    uint64_t job;
    int frame;
    uint64_t stamp;              /* last sent, to replace the oldest slot */
} sched_held_t;

typedef struct {
    uint64_t serial;             /* unique for the master's life; failures are counted by it */
    unsigned char ident[256];    /* transport identity, opaque here */
    size_t ident_len;
    char *name;
    uint32_t pid, cores, threads;  /* from HELLO: the CPUs it may use, its render threads */
    int capacity;                /* tiles it may hold (scaled READY credit on top of those it held) */
    int inflight;
    uint64_t tiles_done;
    uint32_t failures;
    double last_seen, last_sent;
    sched_held_t held[SCHED_HELD_JOBS];   /* per job: what a FRAME_DELTA may build on */
    char host[256];              /* from its latest LOAD ("" before one came) */
    double load[3];              /* load averages */
    uint64_t mem_free, mem_total;  /* bytes */
} sched_worker_t;

typedef struct sched sched_t;

/* The scheduler's listener, for the job logs: told what only the scheduler sees happen to a
 * running job, as it happens: "tile_failed" ("frame F tile T on WORKER: ERROR", for a failure
 * the worker reported, a task timeout or a wrong rectangle), "worker_lost" ("WORKER: WHY; N
 * tile(s) requeued") and "frame_pass" ("frame F: error E above its target T: pass P plans for
 * T'", adaptive sampling's next pass of a frame). Job states and written frames reach the log through the change feed. */
typedef struct {
    void (*on_event)(void *ctx, uint64_t job, const char *kind, const char *text);
    void *ctx;
} sched_listener_t;

/* Result of sched_result / sched_tile_failed. */
enum {
    SCHED_R_DROPPED = 0,     /* not the tile's current assignment: late or duplicate */
    SCHED_R_ACCEPTED,        /* stored (result) or requeued (failure) */
    SCHED_R_FRAME_DONE,      /* result completed its frame: write it, then sched_frame_finish */
    SCHED_R_REJECTED,        /* result with the wrong rectangle: counted as a failure */
    SCHED_R_JOB_FAILED     /* the failure made the job fail (message in the job) */
};

/* One assignment to send, in this order: the JOB when job_msg is set (the worker does not
 * have the job's scene), gap_msg when set (the FRAME_DELTA of frame - 1, for a worker that
 * holds frame - 2), the FRAME when frame_msg is set (a FRAME_DELTA when frame_delta: the worker
 * holds frame - 1, or will once gap_msg is in), then the TILE. */
typedef struct {
    sched_worker_t *worker;
    uint64_t job;
    int frame;
    uint32_t tile, attempt;
    tile_rect_t rect;
    double target;               /* the TILE's error target (sched_frame_t.pass_target) */
    const unsigned char *job_msg;
    size_t job_len;
    const unsigned char *gap_msg;
    size_t gap_len;
    const unsigned char *frame_msg;
    size_t frame_len;
    int frame_delta;
} sched_assign_t;

/* tile: tile edge in pixels (>= 1); task_timeout: seconds before an assigned tile counts as
 * failed on its worker. */
sched_t *sched_new(int tile, double task_timeout);

/* With on, each frame's tile edge is chosen when the frame is activated: sched_new's edge,
 * halved (down to SCHED_AUTO_MIN_TILE) while the frame would have fewer than two tiles for
 * each connected worker, so that a farm of many workers still has a tile for each (at most
 * SCHED_MAX_FRAMES_IN_FLIGHT frames of a job are out). Large tiles cost fewer round trips;
 * the pixels do not depend on the tiling. Off (sched_new's default): every frame has
 * sched_new's edge. */
void sched_set_auto_tile(sched_t *s, int on);
void sched_free(sched_t *s);

/* Sets (or, with NULL, clears) the listener; l is copied. */
void sched_set_listener(sched_t *s, const sched_listener_t *l);

/* How many ended (done, failed, cancelled) jobs to keep for STATUS and wait; older ones are
 * forgotten, oldest id first, as others end (>= 1; default SCHED_KEEP_FINISHED), so that a
 * long-running master does not grow without bound. A forgotten id is then unknown. */
void sched_set_keep_finished(sched_t *s, size_t keep);

/* Queues a job (the scene is copied, output duplicated). Returns its id (1, 2, ...; never
 * reused). */
/* Gives job j the meshes of its scene (moved out of *ms, which is left empty), to be sent in its
 * JOB message: call before the job starts (sched_current). */
void sched_job_take_meshes(sched_job_t *j, mesh_set_t *ms);

uint64_t sched_submit(sched_t *s, const scene_t *scene, int first, int last, const char *output,
                      int32_t priority);

/* Restricts job id (just submitted or restored, before it runs) to the frames of its frame
 * list (canonical, from args_parse_frame_list; NULL or "" = every frame of first..last): the
 * others are never activated and do not count in frames_total. A job left with every frame
 * written is done. Returns 0, or -1 for an unknown job or a list that holds none of its
 * frames. */
int sched_job_set_frames(sched_t *s, uint64_t id, const char *frames);

/* Puts back a job read from the master's state file (ids ascending, above every id known so
 * far). written lists the frames already written; they are never activated again. A running
 * job runs again while fewer than SCHED_MAX_RUNNING do (its frames in flight are gone: it
 * resumes at its first unwritten frame), else it is queued; a queued one is queued; an ended
 * one is kept as the latest ended. Its pause flag and --after list are set by the caller
 * (sched_pause, sched_set_after) after this call.
 * Returns 0, or -1 with a message for an id that is not above the known ones or a state that
 * is not a job state. */
int sched_restore(sched_t *s, uint64_t id, const scene_t *scene, int first, int last,
                  const char *output, int32_t priority, sched_job_state_t state,
                  const char *message, const int *written, size_t nwritten, double now,
                  char *err, size_t errlen);

/* The id the next sched_submit returns; sched_set_next_id raises it (never lowers it), so that
 * ids stay unique across restarts even after jobs are forgotten. */
uint64_t sched_next_id(const sched_t *s);
void sched_set_next_id(sched_t *s, uint64_t next);

/* Jobs whose state, message or written frames changed since they were last returned here, one
 * id per call, oldest change first, so that the main loop can record them. Returns 1 with *id,
 * 0 when there is none. A returned id with no job (sched_job_get NULL) was forgotten. */
int sched_next_change(sched_t *s, uint64_t *id);
int sched_has_changes(const sched_t *s);

/* The job looked up by id, or NULL. */
sched_job_t *sched_job_get(sched_t *s, uint64_t id);

/* Starts jobs and returns the running ones, best first (highest priority, then oldest id).
 * A queued job may start when it is not paused and every job it runs --after ended done; up
 * to SCHED_MAX_RUNNING run side by side. A job that may start and is better than the worst
 * running one when SCHED_MAX_RUNNING run takes its place: the worst goes back to queued, its
 * frames in flight dropped (it resumes at its first unwritten frame). Starting a job encodes
 * its JOB message (a job whose scene cannot be encoded fails). *jobs stays valid until the
 * next call that changes the scheduler. */
size_t sched_running(sched_t *s, double now, sched_job_t *const **jobs);

/* The best running job after sched_running, or NULL when nothing runs. */
sched_job_t *sched_current(sched_t *s, double now);

/* Returns 1 and the next frame when running job j can activate one (fewer than
 * SCHED_MAX_FRAMES_IN_FLIGHT of its frames activated since its oldest one still in flight, and
 * every tile of its newest one assigned), else 0. */
int sched_job_wants_frame(const sched_t *s, const sched_job_t *j, int *frame);

/* The same for the best running job that wants one. */
int sched_wants_frame(const sched_t *s, uint64_t *job, int *frame);

/* Counts the frame sched_wants_frame asked for as done without rendering it (--skip-existing:
 * its file is already there); the job is DONE if that was its last frame. Returns 0, or -1 if
 * the frame was not wanted. */
int sched_frame_skip(sched_t *s, uint64_t job, int frame, double now);

/* Activates the frame sched_wants_frame asked for, taking ownership of its FRAME message
 * (msg from malloc). Returns 0, or -1 if the frame was not wanted or its frame buffer could
 * not be allocated, which fails the job (msg is then left to the caller). */
int sched_frame_ready(sched_t *s, uint64_t job, int frame, unsigned char *msg, size_t len,
                      double now);

/* The frame `frame` of job `job` while it is in flight (activated, not yet finished), or NULL:
 * a caller that holds on to a frame between calls (a write to retry) looks it up again. */
sched_frame_t *sched_frame_get(sched_t *s, uint64_t job, int frame);

/* Gives the frame just activated by sched_frame_ready its FRAME_DELTA on frame - 1 (msg from
 * malloc, owned from then on), sent instead of the FRAME to the workers that hold frame - 1.
 * Returns 0, or -1 if (job, frame) is not in flight (msg is then left to the caller). */
int sched_frame_delta(sched_t *s, uint64_t job, int frame, unsigned char *msg, size_t len);

/* Frames in flight (activated, not yet finished): of job, or of every job for 0. */
int sched_frames_in_flight(const sched_t *s, uint64_t job);

/* Fails job `job` (e.g. the dynamics failed), if it is queued or running. */
void sched_job_fail(sched_t *s, uint64_t job, const char *message);

/* The jobs that must end done before job starts (submit --after), kept as its parents for
 * STATUS whatever its state: for a queued job, known ones still queued or running are waited
 * for (the job's message says so); forgotten ones and ones done count as done; one that failed
 * or was cancelled fails the job at once, with a message naming it, as it does when one of
 * them fails or is cancelled later. At most SCHED_MAX_AFTER. Returns 0, or -1 for an unknown
 * job or too many ids. */
int sched_set_after(sched_t *s, uint64_t job, const uint64_t *after, size_t n);

/* The first of after[0..n) that the scheduler knows as failed or cancelled: its id, with
 * "job N, which it runs after, failed" (or "was cancelled") in why; 0 when none is. */
uint64_t sched_after_failed(sched_t *s, const uint64_t *after, size_t n, char *why,
                            size_t whylen);

/* Job control; each returns PROTO_ST_OK, PROTO_ST_NOTFOUND, PROTO_ST_STATE (the job ended) or
 * PROTO_ST_BADREQ (frames outside the job's range, or none that its frame list holds).
 * - sched_pause: paused = 1 keeps a queued job from starting and sends a running one back to
 *   queued (its tiles in flight finish and are dropped, its frames in flight are rendered
 *   again after sched_pause with paused = 0).
 * - sched_set_priority: the job's place in the queue and among the running jobs.
 * - sched_requeue: frames first..last are rendered again (no longer written); an ended job is
 *   queued again (its message cleared) for those frames only: its frames outside them that
 *   were never written leave its frame list (j->frames, for the caller to record); a running
 *   one starts over at its first unwritten frame. Works on any job the scheduler still knows.
 *   why (whylen > 0) says what is wrong when PROTO_ST_BADREQ has a reason of its own, else "". */
int sched_pause(sched_t *s, uint64_t job, int paused);
int sched_set_priority(sched_t *s, uint64_t job, int32_t priority);
int sched_requeue(sched_t *s, uint64_t job, int first, int last, char *why, size_t whylen);

/* Cancels a job. Returns PROTO_ST_OK, PROTO_ST_NOTFOUND or PROTO_ST_STATE (done, failed or
 * already cancelled). Tiles in flight are forgotten: their results will be dropped. */
int sched_cancel(sched_t *s, uint64_t id);

/* Registers a worker on HELLO, or resets a known identity: its tiles are requeued (not as
 * failures) and its job and frames must be sent again. Returns the worker. */
sched_worker_t *sched_worker_hello(sched_t *s, const void *ident, size_t ident_len, const char *name,
                                 uint32_t pid, uint32_t cores, uint32_t threads, double now);

/* The worker with this identity, or NULL. */
sched_worker_t *sched_worker_find(sched_t *s, const void *ident, size_t ident_len);

/* The tiles a READY of `credit` lets a worker of `threads` render threads hold: credit x
 * threads, at most PROTO_MAX_HELD (threads 0 counts as 1). A worker renders one tile at a time
 * on all its threads, so a tile takes 1/threads of a one-thread worker's time; credit per
 * thread keeps the same seconds of work queued on every worker (enough to cover the master's
 * round trip and a slow frame write) and hands a wide worker proportionally more tiles,
 * without letting it hoard more of a frame's end than a narrow one. Threads, not cores: they
 * are what renders, whether --threads leaves CPUs idle or oversubscribes them. */
uint32_t sched_credit(uint32_t credit, uint32_t threads);

/* READY: the worker may hold sched_credit(credit, w->threads) tiles on top of those it holds now
 * (in all at most PROTO_MAX_HELD). */
void sched_worker_ready(sched_t *s, sched_worker_t *w, uint32_t credit);

/* Removes a worker (BYE, heartbeat death, failed send); its tiles go back to the queue, and
 * when as_failure they count as failed on it (which may fail the job). w is then no longer
 * usable: a worker lost as_failure is listed as lost by sched_worker_infos (the latest
 * SCHED_KEEP_LOST of them, until a worker of that name says HELLO), one that left is freed.
 * Returns the number of tiles requeued. */
int sched_worker_lost(sched_t *s, sched_worker_t *w, int as_failure, const char *why, double now);

/* The assignment a could not be sent (its worker's send failed before the TILE went out): the
 * tile goes back to the queue without counting as failed on a->worker, since that worker never
 * had it. Call it before sched_worker_lost for the same worker, whose other tiles, delivered
 * earlier, still count. No-op when a is no longer the tile's assignment. */
void sched_undelivered(sched_t *s, const sched_assign_t *a);

/* Removes every worker silent since before now - dead_after. Returns how many. */
int sched_expire_workers(sched_t *s, double now, double dead_after);

/* Requeues, as failures, tiles assigned longer than the task timeout. Returns how many. */
int sched_check_timeouts(sched_t *s, double now);

/* Picks the next tile from the best running job that has a tile pending (sched_running's
 * order), its oldest frame first, lowest tile first, so that a better job gets the next tile
 * that goes out once its frame is ready, and the worker with free credit that sched_prefer
 * ranks first. Returns 1 with *a filled (the tile is then ASSIGNED and the JOB and FRAME
 * marked as sent), 0 if no tile or no credit. */
int sched_assign_next(sched_t *s, double now, sched_assign_t *a);

/* What a worker needs to be sent before a tile of frame f (sched_affinity), best first. */
enum {
    SCHED_NEEDS_FRAME = 0,      /* the whole FRAME */
    SCHED_NEEDS_TWO_DELTAS,     /* it holds f - 2: the FRAME_DELTAs of f - 1 and of f */
    SCHED_NEEDS_DELTA,          /* it holds f - 1: f's FRAME_DELTA */
    SCHED_NEEDS_NOTHING         /* it was sent f (and keeps it, as far as the scheduler knows) */
};

/* The SCHED_NEEDS_* of worker w for frame f. The deltas count only when the scheduler has them:
 * f's, and for SCHED_NEEDS_TWO_DELTAS f - 1's (in flight, or the job's latest finished frame). */
int sched_affinity(const sched_t *s, const sched_worker_t *w, const sched_frame_t *f);

/* The order in which workers get a frame's tile: > 0 when a is the better choice, < 0 when b
 * is, 0 when they are equal. Keys, most important first:
 * - failed_a / failed_b: 1 when the tile already failed on it (a retry goes elsewhere);
 * - idle (nothing in flight): a tile given to an idle worker starts at once, one queued behind
 *   another waits, so spreading over idle workers keeps the job time;
 * - affinity (sched_affinity), highest first: this keeps consecutive frames on the same
 *   workers, so that fewer of them need each frame's whole set and most get only a delta;
 * - free credit, most first. */
int sched_prefer(const sched_t *s, const sched_worker_t *a, int failed_a, const sched_worker_t *b,
                 int failed_b, const sched_frame_t *f);

/* A RESULT from w. pixels holds r.w * r.h pixels of channels floats, which must be the job's
 * layout.channels (else the tile is rejected as a failure of w); tally (may be NULL: nothing) is
 * added to the frame's when the result is accepted. With adaptive sampling, a frame whose last
 * tile leaves it above render.target_error takes another pass instead of being done: every
 * tile again, planned for a lower target, until its error meets the target, its plan is at
 * the floor (max_spp wherever there is error), or SCHED_MAX_PASSES. That target depends on
 * the frame's exact error sum only, so the passes are the same for any tiling and workers. Returns SCHED_R_DROPPED, SCHED_R_ACCEPTED,
 * SCHED_R_FRAME_DONE (with *done set), SCHED_R_REJECTED or SCHED_R_JOB_FAILED. */
int sched_result(sched_t *s, sched_worker_t *w, uint64_t job, int frame, uint32_t tile,
                 uint32_t attempt, tile_rect_t r, uint32_t channels, const float *pixels,
                 const sched_tally_t *tally, double now, sched_frame_t **done);

/* The frame's estimated RMSE per channel against the converged image, over all its pixels
 * (stf:error): from its tiles' tallies, the same bits for any tiling and order. */
double sched_frame_error(const sched_frame_t *f);

/* The tally a RESULT carries. */
sched_tally_t sched_tally_of(const proto_result_t *r);

/* A TILE_FAILED from w: the job and the frame are also marked as not sent to w, so that the
 * retry resends them (the worker may have evicted them). missing (PROTO_MISSING_*) says the
 * worker lacked the frame or the job: when that assignment did not carry it, the worker's cache
 * let it go (as a starved job's frames may, while better jobs' frames stream through) and the
 * tile is requeued without counting as a failure; when it did, it counts as one. Returns
 * SCHED_R_DROPPED, SCHED_R_ACCEPTED or SCHED_R_JOB_FAILED. */
int sched_tile_failed(sched_t *s, sched_worker_t *w, uint64_t job, int frame, uint32_t tile,
                      uint32_t attempt, uint32_t missing, const char *message, double now);

/* After SCHED_R_FRAME_DONE: write_err NULL = the frame was written (frames_done++, marked
 * written, the job is DONE after its last frame), else the job FAILED with that message. The
 * frame is freed. */
void sched_frame_finish(sched_t *s, sched_frame_t *f, const char *write_err);

/* Tells the scheduler the time before a call that takes none (sched_cancel, sched_job_fail,
 * sched_frame_finish): a job that ends is stamped with the latest time any call gave. */
void sched_clock(sched_t *s, double now);

/* STATUS and WORKERS replies (WORKERS: the connected workers, then the lost ones). Strings point into the scheduler: valid until the next call
 * that changes it. info arrays are malloc'd; the caller frees them (not their strings). The
 * job's submitted, started and ended times are in the scheduler's clock (0 = not yet); the
 * caller turns them into UNIX seconds. */
void sched_job_info(const sched_t *s, const sched_job_t *j, double now, proto_job_info_t *info);
size_t sched_jobs(const sched_t *s, sched_job_t ***jobs);  /* in id order; NULL = forgotten */
proto_worker_info_t *sched_worker_infos(const sched_t *s, double now, uint32_t *count);

/* Workers, for heartbeats: the array stays valid until a worker is added or removed. */
size_t sched_workers(const sched_t *s, sched_worker_t ***workers);

#endif
