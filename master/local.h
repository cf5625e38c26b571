/* local.h: one frame rendered inside this process, without a farm: the dynamics, the
 * particle map and every tile (stf render, stf-study). */
#ifndef STF_LOCAL_H
#define STF_LOCAL_H
#include "common/pset.h"
#include "common/scene.h"
#include "master/anim.h"
#include "worker/render.h"

/* One frame in this process: the dynamics up to frame (an keeps them for the next), its
 * particle map, and every tile of tile pixels into rgba (width x height RGBA). st (may be
 * NULL) gets the searches; progress as for render_frame_tiled. Returns 0, or -1 with a
 * message. */
int local_render_frame(anim_t *an, const scene_t *s, int frame, int tile, pset_t *ps, float *rgba,
                       render_stats_t *st, void (*progress)(void *ctx, double fraction), void *ctx,
                       char *err, size_t errlen);

#endif
