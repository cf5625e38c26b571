/* output.h: a stitched frame written to its file, the same for bin/stf-master's farm jobs and
 * bin/stf's one-process jobs. */
#ifndef STF_OUTPUT_H
#define STF_OUTPUT_H
#include <stddef.h>
#include "master/sched.h"

/* Writes frame f (its stitched RGBA and the layers or deep samples its scene s asks for), with
 * seconds as the render time in the image's metadata: by handle when dirfd >= 0, the file name
 * in the directory dirfd (which outroot_open_parent opened beneath the output root), else to
 * path; path names the file in messages either way. The frame's pixels are only read, so a
 * copy of its values whose pointers are the pixels' alone will do (master/writer.c). Returns 0,
 * or -1 with a one-line message. */
int output_write_frame(const scene_t *s, const sched_frame_t *f, double seconds, int dirfd,
                       const char *name, const char *path, char *err, size_t errlen);

/* The frame's error for its log line and event: "error E", and with adaptive sampling its
 * target, the mean samples per pixel, the rounds and, when pixels reached render.max_spp above
 * the threshold, how many ("stopped at max_spp N for P pixels"), and ", above its target" when
 * the frame's estimate ends above it. */
void output_error_text(const sched_job_t *j, const sched_frame_t *f, char *buf, size_t len);

/* --skip-existing: 1 if frame's file (pattern formatted into path) exists and was written for
 * this scene: its metadata has this frame, the scene's name (stf:scene), spp (stf:spp) and
 * scene_hash (stf:scene_hash, since names are not unique). 0 otherwise, also for a file that
 * cannot be read as an image (it is then rendered again, and replaced). */
int output_frame_current(const scene_t *s, const char *pattern, int frame, char *path,
                         size_t pathlen);

#endif
