/* pool.h: a process's render threads (a common/par.c pool), started once and shared by every
 * tile. A tile is cut into row spans that the threads take as they free up, the next tile's
 * after the current one's; the frame is shared read-only, and every span lands in its own
 * pixels. */
#ifndef STF_POOL_H
#define STF_POOL_H
#include <stddef.h>
#include "common/tiles.h"
#include "worker/render.h"

/* --threads accepts 1..POOL_MAX_THREADS. */
#define POOL_MAX_THREADS 1024

typedef struct pool pool_t;

/* The number of CPUs this process may run on (sched_getaffinity: a taskset, cgroup cpuset or
 * Slurm binding counts, not the machine's), at least 1: the cores a worker says it has. */
int pool_cpus(void);

/* pool_cpus() clamped to 1..POOL_MAX_THREADS: the default --threads. */
int pool_default_threads(void);

/* Starts nthreads - 1 helper threads (1 <= nthreads <= POOL_MAX_THREADS); the thread that
 * calls pool_finish or pool_render is the last one, so a pool of 1 starts none. The helpers block
 * SIGINT and SIGTERM (thread_start). Returns NULL with a one-line message in err. */
pool_t *pool_new(int nthreads, char *err, size_t errlen);

/* Stops and joins the helpers. NULL-safe. */
void pool_free(pool_t *p);

int pool_threads(const pool_t *p);     /* the number of threads (frames.c gives them to the plan) */

/* Tiles started and not yet finished, at most: the next tile's spans are taken as soon as the
 * current one's run out, so the threads do not wait for the slowest span of every tile, nor
 * for the caller's work between tiles (decoding the next TILE, encoding a RESULT, a frame's
 * particle map). */
#define POOL_MAX_STARTED 2

/* Starts render_tile of the rectangle r of rf on every thread of the pool: rgba gets r.w x r.h
 * pixels of render_frame_channels floats whose rows are stride pixels apart (stride >= r.w;
 * r.w for a tile buffer, the image width to write straight into a frame). rf and rgba must
 * stay as they are until pool_finish has returned it. At most POOL_MAX_STARTED tiles may be
 * started and not finished; a pool of one thread renders it before it returns. Returns 0, or
 * -1 for an empty rectangle or a stride below r.w (nothing is started). */
int pool_start(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride);

/* Waits for the oldest tile started (working on spans meanwhile): its pixels are those of
 * render_tile, bit for bit, whatever the number of threads. stats (may be NULL) gets the sum of
 * every thread's counters for it. Returns 0, or -1 when render_tile refused the rectangle (rgba
 * is then unspecified); -1 too when no tile is started. */
int pool_finish(pool_t *p, render_stats_t *stats);

/* Tiles started and not yet finished. */
int pool_started(const pool_t *p);

/* pool_start and pool_finish of one tile, with none started before. */
int pool_render(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride,
                render_stats_t *stats);

#endif
