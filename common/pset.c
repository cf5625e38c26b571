/* pset.c: the 4D particle set container, its bounds, and CSV/PLY export for other tools. */
#include "common/pset.h"
#include "common/xalloc.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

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

static int s_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), m = strlen(ext);
    return n >= m && strcasecmp(path + n - m, ext) == 0;
}

static void s_put_f32(FILE *f, float v)
{
    unsigned char b[4];
    uint32_t u;
    memcpy(&u, &v, 4);
    for (int i = 0; i < 4; i++) b[i] = (unsigned char)(u >> (8 * i));
    fwrite(b, 1, 4, f);
}

static void s_put_u32(FILE *f, uint32_t u)
{
    unsigned char b[4];
    for (int i = 0; i < 4; i++) b[i] = (unsigned char)(u >> (8 * i));
    fwrite(b, 1, 4, f);
}

int pset_write_file(const pset_t *ps, const char *path, char *err, size_t errlen)
{
    int ply = s_has_ext(path, ".ply");
    if (!ply && !s_has_ext(path, ".csv")) {
        snprintf(err, errlen, "%s: particle output must end in .csv or .ply", path);
        return -1;
    }
    FILE *f = fopen(path, ply ? "wb" : "w");
    if (!f) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    if (ply) {
        fprintf(f, "ply\nformat binary_little_endian 1.0\n"
                   "comment spacetime-farm 4D particle set, t in seconds\n"
                   "element vertex %zu\nproperty uint id\nproperty float x\nproperty float y\n"
                   "property float z\nproperty float t\nend_header\n", ps->n);
        for (size_t i = 0; i < ps->n; i++) {
            s_put_u32(f, ps->id[i]);
            s_put_f32(f, ps->x[i]);
            s_put_f32(f, ps->y[i]);
            s_put_f32(f, ps->z[i]);
            s_put_f32(f, ps->t[i]);
        }
    } else {
        fprintf(f, "id,x,y,z,t\n");
        for (size_t i = 0; i < ps->n; i++)
            fprintf(f, "%u,%.9g,%.9g,%.9g,%.9g\n", ps->id[i], ps->x[i], ps->y[i], ps->z[i], ps->t[i]);
    }
    int bad = ferror(f);
    if (fclose(f) != 0) bad = 1;
    if (bad) {
        snprintf(err, errlen, "%s: write failed: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}
