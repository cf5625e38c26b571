/* frames.h: the worker's task handler, free of sockets: a cache of the scenes of the last
 * FRAMES_JOBS jobs (parsed and validated once per job) and of the last FRAMES_CACHE frames
 * (decoded particle set, render_frame built once), and the turn of a JOB, FRAME, FRAME_DELTA or
 * TILE message from the master into the RESULT or TILE_FAILED to send back. Tiles are rendered by the
 * threads of a pool, up to POOL_MAX_STARTED at once so that the threads go on from one to the
 * next while this thread decodes, encodes and builds particle maps; the caches belong to the
 * one thread that calls frames_handle. */
#ifndef STF_FRAMES_H
#define STF_FRAMES_H
#include <stddef.h>
#include <stdint.h>
#include "protocol/proto.h"
#include "worker/pool.h"
#include "worker/render.h"

#define FRAMES_CACHE 8     /* master/sched.h: 4 running jobs x 2 frames in flight */
#define FRAMES_JOBS 4

typedef struct frames frames_t;

/* pool renders the tiles (borrowed: it must outlive the frames). */
frames_t *frames_new(pool_t *pool);
void frames_free(frames_t *w);    /* NULL-safe */

/* Starts the threads of adaptive sampling's plan now (else at the first adaptive frame), for
 * a process that is about to load a library meanwhile: starting a thread waits for the
 * dynamic loader's lock (render_frame_new_par). Once; a failure leaves the plans on one. */
void frames_plan_start(frames_t *w);

/* Handles one message from the master (the whole proto message: header and payload); its
 * replies, and those of tiles that end meanwhile, wait in an outbox for frames_reply, each with
 * the tag of the message it answers. Take every reply after each call of frames_handle or
 * frames_finish: the outbox holds what one call can make, no more.
 * - JOB: decodes it, loads the scene over scene_defaults and validates it, builds the Embree
 *   scene of its meshes (the process's Embree device is made for the first job that has any),
 *   replacing any entry
 *   for the same job (and dropping that job's cached frames: a restarted master reuses ids) and
 *   evicting the least recently used job when the cache is full. A scene that fails is kept
 *   as an error entry, so that the job's frames fail with that reason. No reply; the tiles in
 *   flight are finished first.
 * - FRAME: decodes it and builds the render frame over its job's scene, replacing any entry
 *   for the same (job, frame) (once that entry's tiles in flight are finished) and evicting
 *   the least recently used one with no tile in flight when the cache is full. A frame whose
 *   job is not cached, whose job's scene failed or whose particle map fails is kept as an error
 *   entry, so that its tiles fail with that reason. No reply. The highest-numbered frame of
 *   each of the PROTO_HELD_JOBS cached jobs whose frames came last is evicted last (only when
 *   every entry is such a frame): the master sends the job's next frame as a FRAME_DELTA on it.
 * - FRAME_DELTA: decoded on the cached frame it names and then kept as a FRAME is. A base that
 *   is not cached is an error (-1, as undecodable): the tiles then fail as "frame data
 *   missing", and the master sends the JOB and the whole FRAME again.
 * - TILE: starts it on the pool (its RESULT comes once it is finished: by frames_finish, or
 *   when a later TILE needs its place, POOL_MAX_STARTED being in flight; on a pool of one
 *   thread, which renders it in pool_start, at once), or replies
 *   TILE_FAILED at once (frame not cached, bad scene, rectangle outside the image). A TILE
 *   whose error target is not the one its frame is planned for (a later pass of adaptive
 *   sampling, or a first one after it) plans the frame again for it (render_frame_retarget),
 *   once the frame's tiles in flight are finished.
 * Returns 0, or -1 for anything else or undecodable, with a one-line reason in err (the caller
 * logs and drops it); the caches are then unchanged. */
int frames_handle(frames_t *w, const void *data, size_t len, uint64_t tag, char *err,
                  size_t errlen);

/* Tiles started and not finished. */
int frames_in_flight(const frames_t *w);

/* Waits for the oldest tile in flight and puts its RESULT (or TILE_FAILED) in the outbox.
 * Returns 1, or 0 when no tile is in flight. */
int frames_finish(frames_t *w);

/* Moves the oldest reply of the outbox into *reply (whose old buffer the outbox keeps for
 * reuse) and its tag into *tag (may be NULL). Returns 1, or 0 when the outbox is empty. */
int frames_reply(frames_t *w, proto_buf_t *reply, uint64_t *tag);

/* The samples and searches of the tiles rendered since the last call (or frames_new) into
 * *st, and starts the count again. */
void frames_take_stats(frames_t *w, render_stats_t *st);

/* Test-only: 1 once a job with meshes has made the process's Embree device, else 0. */
int frames_embree_started(const frames_t *w);

/* Test-only: 1 if a usable (not error) entry for (job, frame) is cached, else 0. */
int frames_cached(const frames_t *w, uint64_t job, int32_t frame);

#endif
