/* output.h: a stitched frame written to its file, the same for bin/stf-master's farm jobs and
 * bin/stf's one-process jobs. */
#ifndef STF_OUTPUT_H
#define STF_OUTPUT_H
#include <stddef.h>
#include <stdint.h>
#include "master/sched.h"

/* Writes frame f (its stitched RGBA and the layers or deep samples its scene s asks for), with
 * seconds as the render time in the image's metadata: by handle when dirfd >= 0, the file name
 * in the directory dirfd (which outroot_open_parent opened beneath the output root), else to
 * path; path names the file in messages either way. The frame's pixels are only read, so a
 * copy of its values whose pointers are the pixels' alone will do (master/writer.c). Returns 0,
 * or -1 with a one-line message. */
int output_write_frame(const scene_t *s, const sched_frame_t *f, double seconds, int dirfd,
                       const char *name, const char *path, char *err, size_t errlen);

/* The bytes one frame of scene s takes in the process that stitches and writes it: the
 * stitched buffers (width x height x the channels of passes_layout: beauty, image.passes,
 * image.deep's bins, 4 bytes each), plus what output_write_frame allocates to write them (with
 * image.deep the samples, (image.deep_samples + 1) x IMAGE_DEEP_CHANNELS floats and a count
 * a pixel; with flat layers their interleaved copy). Computed in 64 bits with every product
 * checked: returns 0, or -1 (and *bytes = UINT64_MAX) if it would overflow. */
int output_frame_bytes(const scene_t *s, uint64_t *bytes);

/* The ceiling on output_frame_bytes: half this machine's physical memory (sysconf), so that a
 * frame that passes can be held beside the process's other work; OUTPUT_FRAME_BYTES_FALLBACK
 * when sysconf does not say. */
#define OUTPUT_FRAME_BYTES_FALLBACK (16ull << 30)
uint64_t output_frame_bytes_max(void);

/* Refuses a scene whose frame needs more than output_frame_bytes_max: returns 0, or -1 with
 * a one-line message naming the keys and both byte counts. The master's SUBMIT and stf render
 * make this check, each on its own machine; stf submit does not (the master's memory counts). */
int output_check_frame_bytes(const scene_t *s, char *err, size_t errlen);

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
