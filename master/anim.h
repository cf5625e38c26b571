/* anim.h: frames of the animation: maps frame numbers to simulation times and runs the dynamics
 * so that frame f's 4D particle set is the same however the frames are requested. */
#ifndef STF_ANIM_H
#define STF_ANIM_H
#include <stddef.h>
#include "master/dyn.h"
#include "common/pset.h"
#include "common/scene.h"

typedef struct anim anim_t;

#define ANIM_STOPPED (-2)

/* Frame f is at t = anim.start_time + (f - 1) / anim.fps. */
double anim_frame_time(const scene_t *s, int frame);

anim_t *anim_new(const scene_t *s);
void anim_free(anim_t *a);

/* gas.source = files: keeps every file anim_frame reads while the sets held stay within budget
 * bytes (0, the default: only the gas.history frames a later frame can still use), so that a
 * check that reads a job's files before it renders serves the render too, and a file is read
 * once. Beyond the budget the older files go, and a later anim_frame reads them again. */
void anim_keep_files(anim_t *a, size_t budget);

/* Frame intervals longer than this many dynamics.dt steps are simulated in pieces of it, each
 * a stop point (anim_set_stop) whose particles that died are freed. */
#define ANIM_PIECE_STEPS 4096

/* Makes anim_frame ask stop(ctx) before each frame interval it simulates, and after each piece
 * of a long one (ANIM_PIECE_STEPS), and give up when it returns non-zero, so that a master can
 * cancel or quit a job whose first frame lies hours of simulation away. stop may be NULL (never
 * stop); it is called from anim_frame's thread. */
void anim_set_stop(anim_t *a, int (*stop)(void *ctx), void *ctx);

/* Runs the dynamics on par's threads (borrowed, may be NULL: the caller's thread); the sets are
 * the same bits either way. */
void anim_set_par(anim_t *a, par_t *par);

/* Fills ps with frame's 4D particle set. With gas.source = dynamics the dynamics always record
 * a history sample at every frame time from t = 0, so the set does not depend on which frames
 * were asked before; asking for an earlier frame than the last one restarts the simulation.
 * With gas.source = files the set is read from gas.particles formatted with the frame
 * (anim_read_file), its steps taken one frame interval apart as the dynamics' are; a file of
 * one step gets the previous frames' files as its older steps (up to gas.history), each read
 * once while a in frame order. Returns 0,
 * -1 with a message in err (the frame time is negative; the file is missing or bad, named in
 * the message), or ANIM_STOPPED if the stop callback ended it (the simulation is then kept
 * where it stopped, and a later call resumes it). err may be NULL when errlen
 * is 0. */
int anim_frame(anim_t *a, int frame, pset_t *ps, char *err, size_t errlen);

/* gas.source = files: checks, without reading it, that frame's file (gas.particles formatted
 * as anim_frame formats it) is a regular file that opens for reading. Returns 0, or -1 with
 * "PATH: cannot open: why" (pset_io_read's wording) or "PATH: not a regular file". */
int anim_frame_file_check(const scene_t *s, int frame, char *err, size_t errlen);

/* gas.source = files: reads and checks frame's own file (gas.particles formatted with the
 * frame; .csv, .ply or .vdb) into ps, without the history of earlier frames. A file of one
 * step (or none) becomes one step at the frame's time. Returns 0, or -1 with "FILE: message"
 * (FILE:LINE for a text row) in err. */
int anim_read_file(const scene_t *s, int frame, pset_t *ps, char *err, size_t errlen);

#endif
