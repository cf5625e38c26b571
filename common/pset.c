/* pset.c: the 4D particle set container and its bounds. */
#include "common/pset.h"
#include "common/xalloc.h"
#include <stdlib.h>
#include <string.h>

void pset_init(pset_t *ps) { memset(ps, 0, sizeof *ps); }

void pset_clear(pset_t *ps) { ps->n = 0; }

void pset_reserve(pset_t *ps, size_t cap)
{
    if (cap <= ps->cap) return;
    ps->x = xrealloc(ps->x, cap * sizeof(float));
    ps->y = xrealloc(ps->y, cap * sizeof(float));
    ps->z = xrealloc(ps->z, cap * sizeof(float));
    ps->t = xrealloc(ps->t, cap * sizeof(float));
    ps->id = xrealloc(ps->id, cap * sizeof(uint32_t));
    ps->cap = cap;
}

int pset_try_reserve(pset_t *ps, size_t cap)
{
    if (cap <= ps->cap) return 0;
    if (cap > SIZE_MAX / sizeof(float)) return -1;
    float **f[4] = {&ps->x, &ps->y, &ps->z, &ps->t};
    for (int k = 0; k < 4; k++) {
        float *p = realloc(*f[k], cap * sizeof(float));
        if (!p) return -1;
        *f[k] = p;
    }
    uint32_t *id = realloc(ps->id, cap * sizeof(uint32_t));
    if (!id) return -1;
    ps->id = id;
    ps->cap = cap;
    return 0;
}

size_t pset_points_max(void)
{
    unsigned long long m = xalloc_machine_bytes();
    uint64_t mem = m > 0 ? (uint64_t)m : (uint64_t)32 << 30;
    uint64_t n = mem / 2 / PSET_POINT_BYTES;
    return n < UINT32_MAX ? (size_t)n : (size_t)UINT32_MAX;
}

void pset_push(pset_t *ps, uint32_t id, float x, float y, float z, float t)
{
    if (ps->n == ps->cap) pset_reserve(ps, ps->cap ? 2 * ps->cap : 256);
    size_t i = ps->n++;
    ps->x[i] = x;
    ps->y[i] = y;
    ps->z[i] = z;
    ps->t[i] = t;
    ps->id[i] = id;
}

void pset_free(pset_t *ps)
{
    if (!ps) return;
    free(ps->x);
    free(ps->y);
    free(ps->z);
    free(ps->t);
    free(ps->id);
    pset_init(ps);
}

void pset_keep_steps(pset_t *ps, int n)
{
    if (n < 0) n = 0;
    if (n >= ps->nsteps) return;
    /* Step times decrease with j, so the kept points are those not older than step n - 1. */
    size_t i = 0;
    while (n > 0 && i < ps->n && ps->t[i] >= ps->step_t[n - 1]) i++;
    ps->n = i;
    ps->nsteps = n;
}

int pset_bounds(const pset_t *ps, float lo[3], float hi[3])
{
    if (ps->n == 0) return 0;
    lo[0] = hi[0] = ps->x[0];
    lo[1] = hi[1] = ps->y[0];
    lo[2] = hi[2] = ps->z[0];
    for (size_t i = 0; i < ps->n; i++) {
        if (ps->x[i] < lo[0]) lo[0] = ps->x[i];
        if (ps->x[i] > hi[0]) hi[0] = ps->x[i];
        if (ps->y[i] < lo[1]) lo[1] = ps->y[i];
        if (ps->y[i] > hi[1]) hi[1] = ps->y[i];
        if (ps->z[i] < lo[2]) lo[2] = ps->z[i];
        if (ps->z[i] > hi[2]) hi[2] = ps->z[i];
    }
    return 1;
}
