/* pool.h: a process's render threads, started once and shared by every tile. pool_render cuts
 * a rectangle of a frame into row spans that the threads take, as they free up, from one atomic
 * counter; the frame is shared read-only, and every span lands in its own pixels. */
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
 * calls pool_run or pool_render is the last one, so a pool of 1 starts none. The helpers block
 * SIGINT and SIGTERM (thread_start). Returns NULL with a one-line message in err. */
pool_t *pool_new(int nthreads, char *err, size_t errlen);

/* Stops and joins the helpers. NULL-safe. */
void pool_free(pool_t *p);

int pool_threads(const pool_t *p);     /* test-only: the number of threads */

/* Calls fn(ctx, unit, thread) once for every unit in [0, nunits), spread over the pool's
 * threads (thread in [0, pool_threads)), and returns when all have returned. Units are handed
 * out in increasing order as threads free up; fn must not call back into the pool. One call at
 * a time per pool (the pool is not reentrant). */
void pool_run(pool_t *p, size_t nunits, void (*fn)(void *ctx, size_t unit, int thread), void *ctx);

/* render_tile of the rectangle r of rf on every thread of the pool: rgba gets r.w x r.h pixels
 * of render_frame_channels floats whose rows are stride pixels apart (stride >= r.w; r.w for a tile buffer, the image
 * width to write straight into a frame). The pixels are those of render_tile, bit for bit,
 * whatever the number of threads. stats (may be NULL) gets the sum of every thread's counters.
 * Returns 0, or -1 when render_tile refuses the rectangle (rgba is then unspecified). */
int pool_render(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride,
                render_stats_t *stats);

#endif
