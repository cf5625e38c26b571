/* meshload.h: a scene's [mesh] sections read from their OBJ files (common/obj.h) into the mesh
 * set that its job sends to the workers, once, before anything renders. */
#ifndef STF_MESHLOAD_H
#define STF_MESHLOAD_H
#include <stddef.h>
#include "common/mesh.h"
#include "common/scene.h"

/* Reads every mesh.file of s into *ms (overwritten; mesh_set_free it). A bad file gives its
 * "PATH:LINE: message" (or "PATH: message") prefixed by the key, a job over the limits says
 * which (MESH_MAX_TRIANGLES); *ms is then empty. Returns 0 or -1. */
int meshload_scene(const scene_t *s, mesh_set_t *ms, char *err, size_t errlen);

#endif
