/* mesh.h: the triangle meshes of a scene's [mesh] ... [mesh8] sections as they travel from the
 * master, which reads their files (common/obj.h), to every worker, which intersects them with
 * Embree (worker/meshes.h): per section, object-space vertices and triangles. */
#ifndef STF_MESH_H
#define STF_MESH_H
#include <stddef.h>
#include <stdint.h>
#include "common/scene.h"

/* What the meshes of one job may hold together: they go to every worker in the job's JOB
 * message, and each worker keeps them and their Embree scene for the job. 4M triangles and 4M
 * vertices are 96 MiB on the wire. */
#define MESH_MAX_TRIANGLES (1u << 22)
#define MESH_MAX_VERTICES (1u << 22)

typedef struct {
    uint32_t nv, nt;        /* vertices and triangles; 0 and 0 for a section without a file */
    float *v;               /* nv x (x, y, z) */
    uint32_t *tri;          /* nt x (a, b, c), each < nv */
} mesh_t;

typedef struct {
    mesh_t m[SCENE_MAX_MESHES];     /* by section: [mesh] is 0, [mesh2] is 1, ... */
} mesh_set_t;

void mesh_set_init(mesh_set_t *ms);
void mesh_set_free(mesh_set_t *ms);         /* NULL-safe; leaves it empty */

/* A deep copy of src into *dst (which it overwrites: free it first). */
void mesh_set_copy(mesh_set_t *dst, const mesh_set_t *src);

/* Moves src's meshes into *dst (which it overwrites), leaving src empty. */
void mesh_set_move(mesh_set_t *dst, mesh_set_t *src);

/* The triangles of every mesh of ms. */
uint64_t mesh_set_triangles(const mesh_set_t *ms);

/* 0 if every vertex is finite and every index < nv, and the counts are within the limits
 * (MESH_MAX_*, also together), else -1 with a one-line message naming the mesh's section. */
int mesh_set_check(const mesh_set_t *ms, char *err, size_t errlen);

/* The largest |coordinate| of a placed vertex: Embree takes a vertex beyond about 1.844e18 as
 * invalid and drops its triangles without a word, so such a mesh is refused instead. */
#define MESH_MAX_COORD 1.8e18

/* Places m's vertices by section sm (p -> pos + Rz Ry Rx (scale * p)), in float as Embree
 * takes them, into out (3 nv floats; NULL only checks). Returns 0 when every placed vertex is
 * within MESH_MAX_COORD, else -1 with "vertex K lies at (x, y, z) once placed, beyond ..." in
 * err. */
int mesh_place(const scene_mesh_t *sm, const mesh_t *m, float *out, char *err, size_t errlen);

#endif
