/* meshes.h: a job's triangle meshes intersected through Embree 3. One Embree device per worker
 * process (meshes_device_new, made only when a job has meshes), and one Embree scene per job,
 * built once from the JOB's mesh set and shared read-only by every render thread, as a frame's
 * particle map is. The renderer (render.c) asks for the nearest hit and for occlusion. */
#ifndef STF_MESHES_H
#define STF_MESHES_H
#include <stddef.h>
#include "common/mesh.h"
#include "common/scene.h"
#include "worker/geom.h"

typedef struct meshes_device meshes_device_t;
typedef struct meshes meshes_t;

/* The process's Embree device. Returns NULL with a one-line message. */
meshes_device_t *meshes_device_new(char *err, size_t errlen);
void meshes_device_free(meshes_device_t *d);       /* NULL-safe; after every meshes_free */

/* The Embree scene of s's meshes: each section's mesh of ms scaled, rotated (x, then y, then
 * z, degrees) and placed as its keys say, every section with a file having its mesh in ms.
 * Returns NULL with a one-line message. */
meshes_t *meshes_new(meshes_device_t *d, const scene_t *s, const mesh_set_t *ms, char *err,
                     size_t errlen);
void meshes_free(meshes_t *m);                     /* NULL-safe */

/* The nearest mesh hit of o + t d (d unit) with MESHES_EPS < t < tmax into *hit (its normal
 * facing the ray's origin, the mesh's colour and holdout flag). Returns 1, or 0 if none. Safe
 * from any number of threads. */
int meshes_intersect(const meshes_t *m, vec3_t o, vec3_t d, double tmax, geom_hit_t *hit);

/* 1 if a mesh lies on o + (MESHES_EPS, dist) d. */
int meshes_occluded(const meshes_t *m, vec3_t o, vec3_t d, double dist);

/* Rays start this far from their origin: a float triangle and a hit point rebuilt from a float
 * distance are off by about 1e-6 at the default scene's scale, and a shadow ray must not hit
 * its own triangle. */
#define MESHES_EPS 1e-4

#endif
