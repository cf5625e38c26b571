/* dyn.c: the master's particle dynamics (step 5 of the paper's algorithm, "update particle
 * locations using dynamics equations"): emitter, buoyancy, exact linear drag towards a wind plus
 * curl-noise turbulence, and the ring of past positions that becomes the 4D particle map. */
#include "master/dyn.h"
#include "common/args.h"
#include "common/rng.h"
#include "common/xalloc.h"
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* The paper gives no dynamics equations, so everything below is our model (a departure by
 * omission, chosen to be cheap, deterministic and unconditionally stable):
 *
 *   v' = -k (v - u(x, t)) + a,    x' = v,
 *   a = (0, buoyancy, 0),   u = wind + turbulence * curl_noise(x, t).
 *
 * Each step of h freezes u at the particle's position at the start of the step (operator
 * split, first order in h) and then solves the remaining linear ODE exactly, so the step is
 * stable for any k*h; dyn_drag_step is that exact solve.
 *
 * Emission is deterministic: particle i is born at t_i = i / rate with state drawn from the
 * counter RNG keyed on (dyn_seed, i), so births do not depend on dt or on frame times. A
 * particle is born at the end of the sub-step containing t_i and integrated from t_i only.
 * Deaths (age >= lifetime, or farther than world_radius from the emitter) are tested at
 * sub-step ends, which are the only times anyone observes the particles. The first-order
 * split converges with order ~1 in dt (tests/test_dyn.c measures it). */

/* Plane shear waves in the curl-noise potential: few enough to stay cheap per step, enough
 * that the field does not look like a single wave. */
#define S_MODES 8

/* psi_m(x, t) = (amp / |k_m|) b_m sin(theta_m), theta_m = k_m . x + omega_m t + phase_m, with
 * b_m a unit vector perpendicular to k_m. Its curl is amp cos(theta_m) (khat_m x b_m) = c_m
 * cos(theta_m), whose divergence -sin(theta_m) k_m . c_m is zero exactly because c_m is
 * perpendicular to k_m. */
typedef struct {
    vec3_t k;         /* wave vector, |k| = 2 pi f / scale with f in [0.5, 2) */
    vec3_t c;         /* amp * (khat x b) */
    double omega;   /* 2 pi * speed * g, g in [0.5, 1.5) */
    double phase;
} s_mode_t;

/* The positions of one history sample, stored as floats because that is what is exported. */
typedef struct {
    double t;
    size_t n, cap;
    uint32_t *id;
    float *x, *y, *z;
} s_snap_t;

struct dyn {
    scene_t s;          /* copy: the caller's scene may change or go away */
    double t;
    uint64_t next_id;   /* first particle not yet emitted */
    size_t n, cap;      /* living particles, ordered by id */
    uint32_t *id;
    double *birth;
    vec3_t *x, *v;
    s_mode_t modes[S_MODES];
    int nrec;           /* stored samples, <= s.history */
    int head;           /* ring index of the newest sample */
    s_snap_t snap[PSET_MAX_STEPS];
};

/* The curl-noise stream is keyed on a particle index no uint32 id can take, so it never
 * shares numbers with an emission stream. */
#define S_NOISE_KEY (1ull << 32)

static void s_modes_init(s_mode_t *m, double scale, double speed, unsigned seed)
{
    rng_t r;
    rng_init(&r, seed, S_NOISE_KEY, 0, 0);
    double amp = sqrt(2.0 / S_MODES);   /* E|u|^2 = 1 over space: each cos^2 averages 1/2 */
    for (int i = 0; i < S_MODES; i++) {
        double cz = 2.0 * rng_uniform(&r) - 1.0, ph = 2.0 * M_PI * rng_uniform(&r);
        double sz = sqrt(1.0 - cz * cz);
        vec3_t kh = v3(sz * cos(ph), cz, sz * sin(ph));
        /* Orthonormal pair perpendicular to kh, from whichever axis is least parallel. */
        vec3_t ref = fabs(kh.y) < 0.9 ? v3(0, 1, 0) : v3(1, 0, 0);
        vec3_t e1 = v3_norm(v3_cross(kh, ref)), e2 = v3_cross(kh, e1);
        double al = 2.0 * M_PI * rng_uniform(&r);
        vec3_t b = v3_add(v3_scale(e1, cos(al)), v3_scale(e2, sin(al)));
        double f = exp2(2.0 * rng_uniform(&r) - 1.0);
        m[i].k = v3_scale(kh, 2.0 * M_PI * f / scale);
        m[i].c = v3_scale(v3_cross(kh, b), amp);
        m[i].omega = 2.0 * M_PI * speed * (0.5 + rng_uniform(&r));
        m[i].phase = 2.0 * M_PI * rng_uniform(&r);
    }
}

static vec3_t s_modes_eval(const s_mode_t *m, vec3_t p, double t)
{
    vec3_t u = v3(0, 0, 0);
    for (int i = 0; i < S_MODES; i++)
        u = v3_madd(u, m[i].c, cos(v3_dot(m[i].k, p) + m[i].omega * t + m[i].phase));
    return u;
}

/* Unit-amplitude field (RMS speed 1 over space); wavelengths scale/2 .. 2*scale, each mode's
 * phase turning at speed * [0.5, 1.5) cycles per second. scale > 0. */
vec3_t dyn_curl_noise(vec3_t p, double t, double scale, double speed, unsigned seed)
{
    assert(scale > 0);
    s_mode_t m[S_MODES];
    s_modes_init(m, scale, speed, seed);
    return s_modes_eval(m, p, t);
}

/* Solution of x' = v, v' = -k (v - u) + a with u, a constant, written with
 *   E = e^{-kh},  phi1 = (1 - E)/k = h sum (-z)^n/(n+1)!,  phi2 = (h - phi1)/k = h^2 sum (-z)^n/(n+2)!
 * (z = kh) as v = u + (v0 - u) E + a phi1 and x = x0 + u h + (v0 - u) phi1 + a phi2. This equals
 * the w = u + a/k form but never divides by a small k, so k = 0 gives the ballistic limit and
 * tiny k keeps full precision. The series is used for z < 0.5, where the direct formulas would
 * cancel; 16 terms leave a truncation below 1e-18. */
/* 1/n! for n = 0..18 */
static const double s_rfact[19] = {
    1.0 / 1.0, 1.0 / 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0,
    1.0 / 5040.0, 1.0 / 40320.0, 1.0 / 362880.0, 1.0 / 3628800.0, 1.0 / 39916800.0,
    1.0 / 479001600.0, 1.0 / 6227020800.0, 1.0 / 87178291200.0, 1.0 / 1307674368000.0,
    1.0 / 20922789888000.0, 1.0 / 355687428096000.0, 1.0 / 6402373705728000.0
};

void dyn_drag_step(vec3_t *x, vec3_t *v, vec3_t u, vec3_t a, double k, double h)
{
    assert(k >= 0 && h >= 0);
    double z = k * h, E = exp(-z), phi1, phi2;
    if (z < 0.5) {
        double s1 = 0, s2 = 0;
        for (int n = 16; n >= 0; n--) {
            s1 = s1 * -z + s_rfact[n + 1];
            s2 = s2 * -z + s_rfact[n + 2];
        }
        phi1 = h * s1;
        phi2 = h * h * s2;
    } else {
        phi1 = -expm1(-z) / k;
        phi2 = (h - phi1) / k;
    }
    vec3_t d = v3_sub(*v, u);
    *x = v3_add(*x, v3_add(v3_add(v3_scale(u, h), v3_scale(d, phi1)), v3_scale(a, phi2)));
    *v = v3_add(u, v3_add(v3_scale(d, E), v3_scale(a, phi1)));
}

static int s_finite3(vec3_t a) { return isfinite(a.x) && isfinite(a.y) && isfinite(a.z); }

/* The first parameter the model cannot run, or NULL: lifetime and world_radius may be +inf
 * (never die). scene_validate already holds every key to its range; this guards callers that
 * fill a scene_t by hand. */
static const char *s_bad_param(const scene_t *s)
{
    if (!(s->dt > 0) || !isfinite(s->dt)) return "dynamics.dt must be finite and > 0";
    if (s->history < 1 || s->history > PSET_MAX_STEPS) return "gas.history must be 1.." ARGS_STR(PSET_MAX_STEPS);
    if (!(s->rate >= 0) || !isfinite(s->rate)) return "gas.rate must be finite and >= 0";
    if (!(s->lifetime > 0)) return "gas.lifetime must be > 0";
    if (!(s->world_radius > 0)) return "dynamics.world_radius must be > 0";
    if (!(s->fps > 0) || !isfinite(s->fps)) return "anim.fps must be finite and > 0";
    if (!(s->drag >= 0) || !isfinite(s->drag)) return "dynamics.drag must be finite and >= 0";
    if (!isfinite(s->buoyancy)) return "dynamics.buoyancy must be finite";
    if (!(s->emit_radius >= 0) || !isfinite(s->emit_radius))
        return "emitter.radius must be finite and >= 0";
    if (!(s->emit_jitter >= 0) || !isfinite(s->emit_jitter))
        return "emitter.jitter must be finite and >= 0";
    if (!isfinite(s->turbulence)) return "dynamics.turbulence must be finite";
    if (!isfinite(s->turb_speed)) return "dynamics.turb_speed must be finite";
    if (s->turbulence != 0 && (!(s->turb_scale > 0) || !isfinite(s->turb_scale)))
        return "dynamics.turb_scale must be finite and > 0 when there is turbulence";
    if (!s_finite3(s->emit_pos)) return "emitter.position must be finite";
    if (!s_finite3(s->emit_vel)) return "emitter.velocity must be finite";
    if (!s_finite3(s->wind)) return "dynamics.wind must be finite";
    return NULL;
}

dyn_t *dyn_new(const scene_t *s, char *err, size_t errlen)
{
    const char *bad = s_bad_param(s);
    if (bad) {
        snprintf(err, errlen, "the dynamics cannot run this scene: %s", bad);
        return NULL;
    }
    dyn_t *d = xcalloc(1, sizeof *d);
    d->s = *s;
    if (s->turbulence != 0) s_modes_init(d->modes, s->turb_scale, s->turb_speed, s->dyn_seed);
    return d;
}

void dyn_free(dyn_t *d)
{
    if (!d) return;
    free(d->id);
    free(d->birth);
    free(d->x);
    free(d->v);
    for (int i = 0; i < PSET_MAX_STEPS; i++) {
        free(d->snap[i].id);
        free(d->snap[i].x);
        free(d->snap[i].y);
        free(d->snap[i].z);
    }
    free(d);
}

double dyn_time(const dyn_t *d) { return d->t; }
size_t dyn_alive(const dyn_t *d) { return d->n; }

/* The flow velocity u(x, t) the drag pulls towards. */
static vec3_t s_wind(const dyn_t *d, vec3_t p, double t)
{
    if (d->s.turbulence == 0) return d->s.wind;
    return v3_madd(d->s.wind, s_modes_eval(d->modes, p, t), d->s.turbulence);
}

static void s_step_particle(const dyn_t *d, size_t i, double t0, double h)
{
    vec3_t a = v3(0, d->s.buoyancy, 0);
    dyn_drag_step(&d->x[i], &d->v[i], s_wind(d, d->x[i], t0), a, d->s.drag, h);
}

static void s_grow(dyn_t *d)
{
    size_t cap = d->cap ? 2 * d->cap : 256;
    d->id = xrealloc(d->id, cap * sizeof *d->id);
    d->birth = xrealloc(d->birth, cap * sizeof *d->birth);
    d->x = xrealloc(d->x, cap * sizeof *d->x);
    d->v = xrealloc(d->v, cap * sizeof *d->v);
    d->cap = cap;
}

/* Emits every particle born at or before t1 and integrates it from its birth to t1. Its draws
 * come from the stream (dyn_seed, id, 0, 0): a point in the horizontal emitter disc, then a
 * point of the unit ball by rejection. Ids stop at UINT32_MAX (emission then ends). */
static void s_emit(dyn_t *d, double t1)
{
    const scene_t *s = &d->s;
    if (s->rate == 0) return;
    while (d->next_id <= UINT32_MAX) {
        double tb = (double)d->next_id / s->rate;
        if (tb > t1) break;
        if (d->n == d->cap) s_grow(d);
        size_t i = d->n++;
        rng_t r;
        rng_init(&r, s->dyn_seed, d->next_id, 0, 0);
        double rad = s->emit_radius * sqrt(rng_uniform(&r)), th = 2.0 * M_PI * rng_uniform(&r);
        vec3_t b;
        do {
            b = v3(2.0 * rng_uniform(&r) - 1.0, 2.0 * rng_uniform(&r) - 1.0,
                   2.0 * rng_uniform(&r) - 1.0);
        } while (v3_dot(b, b) > 1.0);
        d->id[i] = (uint32_t)d->next_id;
        d->birth[i] = tb;
        d->x[i] = v3_add(s->emit_pos, v3(rad * cos(th), 0, rad * sin(th)));
        d->v[i] = v3_madd(s->emit_vel, b, s->emit_jitter);
        s_step_particle(d, i, tb, t1 - tb);
        d->next_id++;
    }
}

/* Alive at t means t - birth < lifetime and within world_radius of the emitter; both are
 * checked only at step ends. Stable compaction keeps the ids ascending. */
static void s_cull(dyn_t *d, double t)
{
    const scene_t *s = &d->s;
    size_t j = 0;
    for (size_t i = 0; i < d->n; i++) {
        if (!(t - d->birth[i] < s->lifetime)) continue;
        if (!(v3_len(v3_sub(d->x[i], s->emit_pos)) <= s->world_radius)) continue;
        d->id[j] = d->id[i];
        d->birth[j] = d->birth[i];
        d->x[j] = d->x[i];
        d->v[j] = d->v[i];
        j++;
    }
    d->n = j;
}

static void s_record(dyn_t *d)
{
    int H = d->s.history;
    d->head = d->nrec == 0 ? 0 : (d->head + 1) % H;
    if (d->nrec < H) d->nrec++;
    s_snap_t *sn = &d->snap[d->head];
    if (d->n > sn->cap) {
        sn->cap = d->n;
        sn->id = xrealloc(sn->id, sn->cap * sizeof *sn->id);
        sn->x = xrealloc(sn->x, sn->cap * sizeof *sn->x);
        sn->y = xrealloc(sn->y, sn->cap * sizeof *sn->y);
        sn->z = xrealloc(sn->z, sn->cap * sizeof *sn->z);
    }
    sn->t = d->t;
    sn->n = d->n;
    for (size_t i = 0; i < d->n; i++) {
        sn->id[i] = d->id[i];
        sn->x[i] = (float)d->x[i].x;
        sn->y[i] = (float)d->x[i].y;
        sn->z[i] = (float)d->x[i].z;
    }
}

/* n = max(1, ceil(span/dt - 1e-9)) equal sub-steps, so frames land exactly on t_end and a
 * span that is a whole number of dt (up to rounding) is not split into one extra sliver. */
void dyn_advance_to(dyn_t *d, double t_end)
{
    assert(t_end >= d->t);
    double t0 = d->t, span = t_end - t0;
    if (span > 0) {
        double nd = ceil(span / d->s.dt - 1e-9);
        assert(nd < 0x1p63);
        uint64_t n = nd < 1 ? 1 : (uint64_t)nd;
        double h = span / (double)n, ta = t0;
        for (uint64_t j = 1; j <= n; j++) {
            double tb = j == n ? t_end : t0 + (double)j * h;
            for (size_t i = 0; i < d->n; i++) s_step_particle(d, i, ta, tb - ta);
            s_emit(d, tb);
            s_cull(d, tb);
            ta = tb;
        }
    } else {
        /* Only matters at t = 0, where particle 0 is born: later times were emitted up to. */
        s_emit(d, t_end);
        s_cull(d, t_end);
    }
    d->t = t_end;
    s_record(d);
}

/* Sample j of the ring, j = 0 the newest; j < nrec. */
static const s_snap_t *s_snap_at(const dyn_t *d, int j)
{
    return &d->snap[(d->head - j + d->s.history) % d->s.history];
}

void dyn_export(const dyn_t *d, pset_t *ps)
{
    pset_clear(ps);
    size_t total = 0;
    for (int j = 0; j < d->nrec; j++) total += s_snap_at(d, j)->n;
    pset_reserve(ps, total);
    for (int j = 0; j < d->nrec; j++) {
        const s_snap_t *sn = s_snap_at(d, j);
        float t = (float)sn->t;
        ps->step_t[j] = t;
        for (size_t i = 0; i < sn->n; i++) pset_push(ps, sn->id[i], sn->x[i], sn->y[i], sn->z[i], t);
    }
    ps->nsteps = d->nrec;
    ps->tc = d->nrec ? s_snap_at(d, 0)->t : d->t;
    ps->step_dt = d->nrec >= 2 ? s_snap_at(d, 0)->t - s_snap_at(d, 1)->t : 1.0 / d->s.fps;
}

size_t dyn_positions(const dyn_t *d, uint32_t *id, vec3_t *pos, vec3_t *vel, size_t cap)
{
    size_t n = d->n < cap ? d->n : cap;
    for (size_t i = 0; i < n; i++) {
        if (id) id[i] = d->id[i];
        if (pos) pos[i] = d->x[i];
        if (vel) vel[i] = d->v[i];
    }
    return n;
}
