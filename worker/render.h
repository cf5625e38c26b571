/* render.h: the spacetime ray tracer. A render_frame holds one frame's particle map and
 * everything derived from the scene; render_tile traces a rectangle of it into float RGBA.
 * A frame is the stitch of its tiles, bit for bit, whatever the tiling. */
#ifndef STF_RENDER_H
#define STF_RENDER_H
#include <stddef.h>
#include <stdint.h>
#include "common/errsum.h"
#include "common/par.h"
#include "common/pset.h"
#include "common/scene.h"

typedef struct render_frame render_frame_t;
typedef struct meshes meshes_t;

/* Counters for one or more tiles; summed by the caller (render_stats_add). */
typedef struct {
    /* The error estimate: the sum over pixels of each pixel's estimated squared error against
     * its converged value, summed over RGB (render_stats_error). */
    errsum_t err2;
    uint64_t pixels;         /* pixels rendered */
    uint64_t capped;         /* adaptive: pixels that took render.max_spp still above the threshold */
    uint64_t rounds;         /* adaptive: the most rounds after the first any pixel took (not a sum) */
    uint64_t samples;        /* camera samples traced */
    uint64_t gas_rays;       /* samples whose ray entered the gas bounds */
    uint64_t knn_queries;    /* eq. 4 density estimates */
    uint64_t capsule_queries;/* range searches, eye, light and shadow (capsules and cylinders) */
    uint64_t march_steps;    /* points P along rays inside the gas */
} render_stats_t;

/* Builds the frame: the 4D particle map over ps (which must outlive the frame), the gas bounds,
 * the camera. frame is the frame number that keys the random numbers. Returns NULL with a
 * one-line message when the particle map cannot hold ps (err may be NULL when errlen is 0). */
render_frame_t *render_frame_new(const scene_t *s, const pset_t *ps, int frame, char *err,
                                 size_t errlen);
/* The same, with adaptive sampling's plan (its pilot blocks) rendered on threads threads, as
 * many as the tiles will take (a pool made for the plan and gone when it is made): the same
 * frame, the same bits, for any number. */
render_frame_t *render_frame_new_threads(const scene_t *s, const pset_t *ps, int frame,
                                         int threads, char *err, size_t errlen);
/* The same, with the plan on plan's threads (borrowed, at most RENDER_PLAN_THREADS of them;
 * NULL: this thread): a pool that lives as long as its caller's frames, so that a frame starts
 * no thread. Starting one waits for the dynamic loader's lock, which a process that loads
 * OpenImageIO meanwhile holds for a fifth of a second. */
#define RENDER_PLAN_THREADS 64
render_frame_t *render_frame_new_par(const scene_t *s, const pset_t *ps, int frame, par_t *plan,
                                     char *err, size_t errlen);
void render_frame_free(render_frame_t *rf);

/* The job's meshes (worker/meshes.h, borrowed: they must outlive the frame), traced as static
 * surfaces beside the built-in ones; NULL (the default) for none. */
void render_frame_use_meshes(render_frame_t *rf, const meshes_t *ms);

/* The floats per pixel that render_tile writes: the scene's passes_layout (common/passes.h),
 * R G B A first (premultiplied; A is the coverage), then the extra layers. */
int render_frame_channels(const render_frame_t *rf);

/* Traces the pixels [x0, x0 + w) x [y0, y0 + h) into rgba (w * h * render_frame_channels
 * floats, row-major, top row first). The rectangle must lie inside the image. stats may be
 * NULL. Returns 0, or -1 on a bad rectangle. */
int render_tile(const render_frame_t *rf, int x0, int y0, int w, int h, float *rgba,
                render_stats_t *stats);

/* A pixel block is this many pixels of a row: its eye rays share one candidate list per time
 * step, so spans of a row (worker/pool.c) are at least this long where the row allows. */
#define RENDER_PIXEL_BLOCK 8

/* A render thread's scratch, kept across calls and frames so that a thread that renders many
 * small spans allocates only when a frame needs more room than any before. One per thread. */
typedef struct render_scratch render_scratch_t;
render_scratch_t *render_scratch_new(void);
void render_scratch_free(render_scratch_t *r);     /* NULL is fine */

/* render_tile with the thread's scratch r: the same pixels and counters. */
int render_tile_scratch(const render_frame_t *rf, render_scratch_t *r, int x0, int y0, int w, int h,
                        float *rgba, render_stats_t *stats);

/* Test-only (the tiling tests; the programs render frames through worker/frames.c): renders
 * the whole frame as tiles of tile x tile pixels into rgba (width * height *
 * render_frame_channels). progress (may
 * be NULL) is called after each tile with the fraction done. */
int render_frame_tiled(const render_frame_t *rf, int tile, float *rgba, render_stats_t *stats,
                       void (*progress)(void *ctx, double fraction), void *ctx);

void render_stats_add(render_stats_t *into, const render_stats_t *s);

/* The estimated RMSE, per channel over all pixels, of the frame (or tiles) st counts against the
 * converged image: sqrt(err2 / (3 pixels)); 0 for no pixels. Each fixed group of 4 pixels of a
 * row gives the less of two estimates: its pixels' halves (the two nets of each one's samples)
 * and their scatter about a line through their means (independent scrambles), so that it
 * tracks the stratified samples' real error (docs/method.md, departure 19). */
double render_stats_error(const render_stats_t *st);

/* Adaptive sampling (render.target_error > 0): the RMSE per channel at which a pixel stops
 * taking rounds, chosen by render_frame_new from a lattice of pilot pixels; 0 when off. Infinite
 * when the first round meets the target. */
double render_frame_threshold(const render_frame_t *rf);

/* Adaptive sampling: 1 when the plan found that even render.max_spp misses the target (the
 * threshold is 0: every pixel whose estimate is above 0 takes max_spp), else 0. */
int render_frame_floor(const render_frame_t *rf);

/* The error target rf's plan is for: render.target_error, or the one render_frame_retarget
 * gave it. */
double render_frame_target(const render_frame_t *rf);

/* Adaptive sampling's later pass of a frame that ended above its target: a new render frame
 * of rf's scene, particle set, frame and meshes, planned for `target` (> 0) in place of
 * render.target_error, the same as render_frame_new_par would make of a scene with that
 * target. rf is left as it was (its particle set must outlive both). Returns NULL with a
 * message. */
render_frame_t *render_frame_retarget(const render_frame_t *rf, double target, par_t *plan,
                                      char *err, size_t errlen);

/* Adaptive sampling: the tiles render every block of the plan's pilot again rather than take
 * the plan's own (which holds the same bits); for the tests. Returns how many blocks they
 * would have taken. */
size_t render_frame_drop_pilot(render_frame_t *rf);

/* Test-only: how the searches of steps small enough to scan find their points. Every way finds
 * the same points and orders them alike, so the pixels are the same bits; the tests check it.
 * BLOCKS (the default) scans each pixel block's candidates, SCAN the whole step per ray, TREE
 * uses the kd-tree for every step; BRUTE is SCAN with eq. 4's neighbours found by a scan of
 * the whole step instead of the eye list's window (and render.knn_cutoff's radius applied to
 * them). Returns 0, or -1 with a message if the tree cannot be built. */
typedef enum { RENDER_SEARCH_BLOCKS, RENDER_SEARCH_SCAN, RENDER_SEARCH_TREE, RENDER_SEARCH_BRUTE } render_search_t;
int render_frame_set_search(render_frame_t *rf, render_search_t how, char *err, size_t errlen);

/* Test-only: the nodes of the frame's light-cache grids together (0 when the cache is off). */
size_t render_frame_light_nodes(const render_frame_t *rf);

#endif
