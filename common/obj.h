/* obj.h: Wavefront OBJ files read as triangle meshes, through tinyobjloader (common/obj_tinyobj.cpp,
 * a thin C++ shim that catches every exception). Only what a renderer of diffuse surfaces needs
 * is kept: the vertices and the faces, fan-triangulated; normals, texture coordinates,
 * materials and groups are read over and left out. */
#ifndef STF_OBJ_H
#define STF_OBJ_H
#include <stddef.h>
#include "common/mesh.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The largest OBJ file read: 4M vertices, normals and texture coordinates and 4M faces (the
 * mesh limits) of about 60 bytes a line are under 1 GiB. */
#define OBJ_MAX_FILE (1ull << 30)

/* Reads path into *m (freed with mesh_set_free's rules: m->v and m->tri are malloc'd). A
 * malformed or non-finite vertex, a face with fewer than 3 vertices or an index outside the
 * vertices, or more than MESH_MAX_VERTICES / MESH_MAX_TRIANGLES, is an error "PATH:LINE:
 * message"; a file that cannot be read, is not a regular file, is larger than OBJ_MAX_FILE or
 * has no triangle, "PATH: message". Numbers are tinyobjloader's: no hex, inf or nan. Returns
 * 0, or -1 with *m zeroed. */
int obj_read(const char *path, mesh_t *m, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
