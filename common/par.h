/* par.h: a fork-join pool for loops over independent items (the dynamics' particles). par_for
 * hands chunk numbers out from one atomic counter to the pool's threads and its caller, so what
 * a chunk computes never depends on which thread ran it or on how many there are. */
#ifndef STF_PAR_H
#define STF_PAR_H
#include <stddef.h>

#define PAR_MAX_THREADS 1024

typedef struct par par_t;

/* The number of CPUs this process may run on (sched_getaffinity: a taskset, cgroup cpuset or
 * Slurm binding counts, not the machine's), at least 1. */
int par_cpus(void);

/* Starts nthreads - 1 helper threads (1 <= nthreads <= PAR_MAX_THREADS); the caller of par_for
 * is the last one. The helpers block SIGINT and SIGTERM (thread_start). Returns NULL with a
 * one-line message naming what (e.g. "dynamics") could not start. */
par_t *par_new(int nthreads, const char *what, char *err, size_t errlen);

/* Stops and joins the helpers. NULL-safe. */
void par_free(par_t *p);

/* The threads of p, counting the caller; 1 for NULL. */
int par_threads(const par_t *p);

/* Calls fn(ctx, chunk) once for every chunk in [0, nchunks) and returns when all have returned.
 * p may be NULL (the caller runs every chunk, in order). fn must not call back into p; one
 * par_for at a time per pool. */
void par_for(par_t *p, size_t nchunks, void (*fn)(void *ctx, size_t chunk), void *ctx);

#endif
