/* vdb.h: OpenVDB point data (the open particle format Houdini writes) behind a C interface.
 * The C++ is vdb_openvdb.cpp, built as the module bin/stf-vdb.so that vdb.c loads on first use,
 * so that only a process that reads a .vdb pays for OpenVDB, TBB and Blosc. */
#ifndef STF_VDB_H
#define STF_VDB_H
#include <stddef.h>
#include "common/pset.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Reads every PointDataGrid of the .vdb file path into ps (replacing its points), in the order
 * of the grids and their leaves. Each point's world position is P (vec3s or vec3d, stored
 * relative to its voxel) through its grid's transform; its id is the int32 or int64 attribute
 * "id" when every grid has one (ps->has_id = 1), else the points are numbered in read order.
 * Other attributes are ignored. t is 0 and ps->nsteps 1: a VDB file is one time step.
 *
 * Returns 0, or -1 with "FILE: why" in err (ps then empty): the module cannot be loaded, the
 * file cannot be read or is not a complete VDB file, it has no point grid, a grid has no P or
 * an id of another type, an id is outside 0..4294967295, a position is not finite, a leaf's
 * point offsets do not match its attribute arrays, or the points would take more than
 * pset_points_max. */
int vdb_read_points(const char *path, pset_t *ps, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif
