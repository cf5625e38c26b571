/* anim.h: frames of the animation: maps frame numbers to simulation times and runs the dynamics
 * so that frame f's 4D particle set is the same however the frames are requested. */
#ifndef STF_ANIM_H
#define STF_ANIM_H
#include "dyn.h"
#include "pset.h"
#include "scene.h"

typedef struct anim anim_t;

/* Frame f is at t = anim.start_time + (f - 1) / anim.fps. */
double anim_frame_time(const scene_t *s, int frame);

anim_t *anim_new(const scene_t *s);
void anim_free(anim_t *a);

/* Fills ps with frame's 4D particle set. The dynamics always record a history sample at every
 * frame time from t = 0, so the set does not depend on which frames were asked before; asking
 * for an earlier frame than the last one restarts the simulation. Returns 0, or -1 if the frame
 * time is negative. */
int anim_frame(anim_t *a, int frame, pset_t *ps);

#endif
