/* dyn.h: the particle dynamics run by the master: an emitter, buoyancy, linear drag towards
 * a wind velocity (integrated exactly, so any k*dt is stable) and divergence-free curl-noise
 * turbulence. It keeps each particle's last gas.history frame positions as 4D points. */
#ifndef STF_DYN_H
#define STF_DYN_H
#include <stddef.h>
#include <stdint.h>
#include "common/par.h"
#include "common/pset.h"
#include "common/scene.h"
#include "common/vec.h"

typedef struct dyn dyn_t;

/* Creates the simulation at time 0 with no particles. Returns NULL with a one-line message
 * naming the first parameter the model cannot run (err may be NULL when errlen is 0). */
dyn_t *dyn_new(const scene_t *s, char *err, size_t errlen);
void dyn_free(dyn_t *d);

/* Runs the steps on par's threads (borrowed; NULL, the default, runs them on the caller's).
 * The particles are the same bits for any number of threads. */
void dyn_set_par(dyn_t *d, par_t *par);

/* Advances the simulation to absolute time t_end (>= current) in steps of at most
 * dynamics.dt, and records a history sample of every living particle at t_end. */
void dyn_advance_to(dyn_t *d, double t_end);

/* dyn_advance_to without the history sample: for the steps before a frame's history, whose
 * samples would leave the ring before anyone exports it. The particles are the same bits. */
void dyn_skip_to(dyn_t *d, double t_end);

/* The current simulation time (anim_frame's pieces start from it); test-only, the number of
 * living particles. */
double dyn_time(const dyn_t *d);
size_t dyn_alive(const dyn_t *d);

/* Fills ps with the 4D set of the last min(history, recorded) samples: every particle that
 * was alive at that sample, with t = the sample time. Dead particles and steps outside the
 * window are left out. Step j = 0 is the newest. */
void dyn_export(const dyn_t *d, pset_t *ps);

/* Test-only (the tests and the study): positions of the living particles; returns the count
 * written. */
size_t dyn_positions(const dyn_t *d, uint32_t *id, vec3_t *pos, vec3_t *vel, size_t cap);

/* One exact step of v' = -k (v - u) + a over h, with position update, where u is the wind and
 * a a constant acceleration. Stable and exact for any k*h >= 0 (k = 0 is the ballistic limit).
 * Exposed for the stiffness tests. */
void dyn_drag_step(vec3_t *x, vec3_t *v, vec3_t u, vec3_t a, double k, double h);

/* Test-only: cos(2 pi f) of a phase f in turns, as the turbulence computes it in place of
 * libm's cos (vectorised; within 2.2e-10 of cos, measured by tests/test_dyn.c), with f in all
 * eight modes of a lane (so libm's takes over past |f| = 2^47). */
double dyn_cos_turns(double f);

/* Test-only (the divergence test): the divergence-free turbulence velocity at p and time t
 * (the curl of a noise potential), as dyn_advance_to evaluates it. */
vec3_t dyn_curl_noise(vec3_t p, double t, double scale, double speed, unsigned seed);

#endif
