/* pset.h: a frame's 4D particle set (x, y, z, t), the data the master sends to workers.
 * Structure of arrays; points are grouped by stored time step, newest step first. */
#ifndef STF_PSET_H
#define STF_PSET_H
#include <stddef.h>
#include <stdint.h>

#define PSET_MAX_STEPS 64

typedef struct {
    size_t n, cap;
    float *x, *y, *z, *t;   /* positions and the time at which the particle was there */
    uint32_t *id;           /* particle id: stable across frames, for debugging and export */
    int has_id;             /* the ids are the source's own (0: a file without ids, numbered
                             * in file order) */
    int nsteps;             /* stored time steps in this set (<= gas.history) */
    float step_t[PSET_MAX_STEPS];  /* exact float time of step j; j = 0 is the current time tc */
    double tc;              /* current (frame) time in seconds */
    double step_dt;         /* spacing between stored steps in seconds */
} pset_t;

void pset_init(pset_t *ps);
void pset_clear(pset_t *ps);               /* n = 0, keeps the arrays */
void pset_reserve(pset_t *ps, size_t cap);
/* As pset_reserve, without aborting: returns 0, or -1 when the memory cannot be had (ps keeps
 * its points and its capacity). */
int pset_try_reserve(pset_t *ps, size_t cap);
/* The bytes a point takes in a set (x, y, z, t and id). */
#define PSET_POINT_BYTES (4 * sizeof(float) + sizeof(uint32_t))
/* The most points a reader allocates for one file before it reads them: as many as half this
 * machine's physical memory holds (sysconf; 16 GiB when it does not say), at most UINT32_MAX. */
size_t pset_points_max(void);
void pset_push(pset_t *ps, uint32_t id, float x, float y, float z, float t);
void pset_free(pset_t *ps);                /* NULL-safe on a zeroed pset */

/* Keeps only the newest n stored steps (the points are grouped by step, newest first). */
void pset_keep_steps(pset_t *ps, int n);

/* Axis-aligned bounds of all points of all steps; returns 0 if empty. */
int pset_bounds(const pset_t *ps, float lo[3], float hi[3]);

#endif
