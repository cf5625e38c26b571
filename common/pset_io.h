/* pset_io.h: a frame's 4D particle set as a CSV or PLY file: `stf particles` writes them, and
 * a scene can render them (or what Blender, Houdini and other tools export in the same shape)
 * instead of its own dynamics (gas.source = files). */
#ifndef STF_PSET_IO_H
#define STF_PSET_IO_H
#include <stddef.h>
#include "common/pset.h"

/* Reads path (.csv, .ply or .vdb, by its extension) into ps, replacing its points. A .vdb is
 * OpenVDB points, one step at t = 0 (vdb_read_points); ps->has_id says whether the file gave
 * ids.
 *
 * Each point has x, y, z, t and an optional id. CSV: an optional header naming the columns
 * "x,y,z,t" or "id,x,y,z,t", else 4 columns are x,y,z,t and 5 are id,x,y,z,t. PLY: ascii or
 * binary_little_endian, a first element "vertex" with properties x, y, z, t (any numeric
 * type) and optionally id; other properties and later elements are ignored. Without ids the
 * points are numbered 0, 1, ... in file order.
 *
 * Points must be grouped by time, newest first, as stf particles writes them: each distinct t
 * starts a stored step (step_t), and t may never increase. At most max_steps steps (<=
 * PSET_MAX_STEPS). ps->tc and ps->step_dt are left to the caller, who knows the frame clock.
 *
 * Returns 0, or -1 with "FILE:LINE: message" (binary PLY: "FILE: vertex N: message") in err for
 * a bad row (NaN or infinity, a wrong column count, t out of order, too many steps), or
 * "FILE: why" when the file cannot be opened or read, or "FILE: duplicate particle id N (rows A
 * and B)" when a file with ids (any format) holds an id twice within one time step (rows from 1
 * in file order). ps is then emptied. */
int pset_io_read(const char *path, int max_steps, pset_t *ps, char *err, size_t errlen);

/* Writes the set as CSV (id,x,y,z,t) or binary little-endian PLY, chosen by the path's
 * extension. Returns 0 if OK, -1 with a message in err. */
int pset_io_write(const pset_t *ps, const char *path, char *err, size_t errlen);

#endif
