/* local.c: one frame rendered inside this process (stf render, stf-study): the dynamics, the
 * particle map and every tile, without a farm. */
#include "master/local.h"

#include <stdio.h>

int local_render_frame(anim_t *an, const scene_t *s, int frame, int tile, pset_t *ps, float *rgba,
                       render_stats_t *st, void (*progress)(void *ctx, double fraction), void *ctx,
                       char *err, size_t errlen)
{
    if (anim_frame(an, frame, ps)) {
        snprintf(err, errlen, "frame %d: the dynamics cannot run this scene", frame);
        return -1;
    }
    render_frame_t *rf = render_frame_new(s, ps, frame);
    if (!rf) {
        snprintf(err, errlen, "frame %d: cannot build the particle map of %zu points", frame, ps->n);
        return -1;
    }
    render_frame_tiled(rf, tile, rgba, st, progress, ctx);
    render_frame_free(rf);
    return 0;
}
