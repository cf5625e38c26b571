/* mesh.c: a job's mesh set (mesh.h). */
#include "common/mesh.h"
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "common/xalloc.h"

void mesh_set_init(mesh_set_t *ms)
{
    memset(ms, 0, sizeof *ms);
}

void mesh_set_free(mesh_set_t *ms)
{
    if (!ms) return;
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        free(ms->m[i].v);
        free(ms->m[i].tri);
    }
    memset(ms, 0, sizeof *ms);
}

void mesh_set_copy(mesh_set_t *dst, const mesh_set_t *src)
{
    mesh_set_init(dst);
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        const mesh_t *a = &src->m[i];
        mesh_t *b = &dst->m[i];
        if (!a->nt) continue;
        b->nv = a->nv;
        b->nt = a->nt;
        b->v = xmalloc(3 * sizeof(float) * (a->nv ? a->nv : 1));
        b->tri = xmalloc(3 * sizeof(uint32_t) * a->nt);
        if (a->nv) memcpy(b->v, a->v, 3 * sizeof(float) * a->nv);
        memcpy(b->tri, a->tri, 3 * sizeof(uint32_t) * a->nt);
    }
}

void mesh_set_move(mesh_set_t *dst, mesh_set_t *src)
{
    *dst = *src;
    mesh_set_init(src);
}

uint64_t mesh_set_triangles(const mesh_set_t *ms)
{
    uint64_t n = 0;
    for (int i = 0; i < SCENE_MAX_MESHES; i++) n += ms->m[i].nt;
    return n;
}

int mesh_set_check(const mesh_set_t *ms, char *err, size_t errlen)
{
    uint64_t nv = 0, nt = 0;
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        const mesh_t *m = &ms->m[i];
        char sec[16];
        scene_mesh_section(i, sec, sizeof sec);
        nv += m->nv;
        nt += m->nt;
        if (nt > MESH_MAX_TRIANGLES || nv > MESH_MAX_VERTICES) {
            snprintf(err, errlen, "[%s]: the job's meshes have %" PRIu64 " triangles and %" PRIu64
                     " vertices so far, more than the %u of each (MESH_MAX_TRIANGLES, "
                     "MESH_MAX_VERTICES) that a job may send to its workers", sec, nt, nv,
                     MESH_MAX_TRIANGLES);
            return -1;
        }
        if ((m->nv && !m->v) || (m->nt && !m->tri)) {
            snprintf(err, errlen, "[%s]: no vertex or triangle data", sec);
            return -1;
        }
        for (size_t k = 0; k < 3 * (size_t)m->nv; k++)
            if (!isfinite(m->v[k])) {
                snprintf(err, errlen, "[%s]: vertex %zu is not finite", sec, k / 3 + 1);
                return -1;
            }
        for (size_t k = 0; k < 3 * (size_t)m->nt; k++)
            if (m->tri[k] >= m->nv) {
                snprintf(err, errlen, "[%s]: triangle %zu uses vertex %u of %u", sec, k / 3 + 1,
                         m->tri[k] + 1, m->nv);
                return -1;
            }
    }
    return 0;
}

/* Section sm's placement as the matrix M (its position apart). */
static void s_placement(const scene_mesh_t *sm, double M[3][3])
{
    double a = sm->rotate.x * M_PI / 180, b = sm->rotate.y * M_PI / 180, c = sm->rotate.z * M_PI / 180;
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    double Rx[3][3] = {{1, 0, 0}, {0, ca, -sa}, {0, sa, ca}};
    double Ry[3][3] = {{cb, 0, sb}, {0, 1, 0}, {-sb, 0, cb}};
    double Rz[3][3] = {{cc, -sc, 0}, {sc, cc, 0}, {0, 0, 1}};
    double T[3][3], R[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            T[i][j] = 0;
            for (int k = 0; k < 3; k++) T[i][j] += Ry[i][k] * Rx[k][j];
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            R[i][j] = 0;
            for (int k = 0; k < 3; k++) R[i][j] += Rz[i][k] * T[k][j];
        }
    double sv[3] = {sm->scale.x, sm->scale.y, sm->scale.z};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) M[i][j] = R[i][j] * sv[j];
}

int mesh_place(const scene_mesh_t *sm, const mesh_t *m, float *out, char *err, size_t errlen)
{
    double M[3][3];
    s_placement(sm, M);
    const double p[3] = {sm->pos.x, sm->pos.y, sm->pos.z};
    for (size_t k = 0; k < m->nv; k++) {
        const float *q = m->v + 3 * k;
        float v[3];
        for (int r = 0; r < 3; r++)
            v[r] = (float)(p[r] + M[r][0] * q[0] + M[r][1] * q[1] + M[r][2] * q[2]);
        if (!(fabsf(v[0]) <= MESH_MAX_COORD && fabsf(v[1]) <= MESH_MAX_COORD &&
              fabsf(v[2]) <= MESH_MAX_COORD)) {
            snprintf(err, errlen, "vertex %zu lies at (%g, %g, %g) once placed, beyond the %g that "
                     "Embree takes (MESH_MAX_COORD)", k + 1, v[0], v[1], v[2], MESH_MAX_COORD);
            return -1;
        }
        if (out) memcpy(out + 3 * k, v, sizeof v);
    }
    return 0;
}
