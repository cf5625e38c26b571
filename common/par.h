/* par.h: the process's thread pools, one implementation for the dynamics' loops over particles
 * (par_for, fork-join) and the render's tiles (par_start / par_wait, up to PAR_MAX_RUNS runs
 * queued, so that the threads go from one tile to the next without waiting in between). Units
 * are handed out in order from the oldest run that has some left, so what a unit computes never
 * depends on which thread ran it or on how many there are. */
#ifndef STF_PAR_H
#define STF_PAR_H
#include <stddef.h>

#define PAR_MAX_THREADS 1024
#define PAR_MAX_RUNS 4      /* runs started and not yet waited for */

typedef struct par par_t;

/* The number of CPUs this process may run on (sched_getaffinity: a taskset, cgroup cpuset or
 * Slurm binding counts, not the machine's), at least 1. */
int par_cpus(void);

/* Starts nthreads - 1 helper threads (1 <= nthreads <= PAR_MAX_THREADS); the caller of par_for
 * or par_wait is the last one. The helpers block SIGINT and SIGTERM (thread_start). Returns NULL
 * with a one-line message naming what (e.g. "dynamics") could not start. */
par_t *par_new(int nthreads, const char *what, char *err, size_t errlen);

/* Waits for the runs started, then stops and joins the helpers. NULL-safe. */
void par_free(par_t *p);

/* The threads of p, counting the caller; 1 for NULL. */
int par_threads(const par_t *p);

/* Calls fn(ctx, chunk) once for every chunk in [0, nchunks) and returns when all have returned.
 * p may be NULL (the caller runs every chunk, in order). fn must not call back into p; no run
 * may be started and not waited for (par_start). */
void par_for(par_t *p, size_t nchunks, void (*fn)(void *ctx, size_t chunk), void *ctx);

/* Starts a run: fn(ctx, unit, thread) once for every unit in [0, nunits), thread in
 * [0, par_threads) naming the thread that runs it (0: the caller of par_wait), so that fn may
 * keep per-thread scratch. Returns at once when helpers can take the units (they take them as
 * they free up, after those of the runs started before); a pool of one thread (or p NULL) runs
 * them all before it returns. At most PAR_MAX_RUNS runs may be started and not waited for
 * (par_started); fn must not call back into p. */
void par_start(par_t *p, size_t nunits, void (*fn)(void *ctx, size_t unit, int thread), void *ctx);

/* Waits until every unit of the oldest run started is done, running units meanwhile (of that
 * run, or of a later one when that one has none left to hand out). Returns 0, or -1 when no
 * run is started. What the units wrote is visible to the caller once it returns. */
int par_wait(par_t *p);

/* Runs started and not yet waited for. */
int par_started(par_t *p);

#endif
