/* dyn.c: the master's particle dynamics (step 5 of the paper's algorithm, "update particle
 * locations using dynamics equations"): emitter, buoyancy, exact linear drag towards a wind plus
 * curl-noise turbulence, and the ring of past positions that becomes the 4D particle map. */
#include "master/dyn.h"
#include "common/args.h"
#include "common/par.h"
#include "common/rng.h"
#include "common/xalloc.h"
#include <assert.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* psi_m(x, t) = (amp / |k_m|) b_m sin(theta_m), theta_m = 2 pi (k_m . x + omega_m t + phase_m),
 * with b_m a unit vector perpendicular to k_m. Its curl is amp cos(theta_m) (khat_m x b_m) =
 * c_m cos(theta_m), whose divergence -sin(theta_m) 2 pi k_m . c_m is zero exactly because c_m is
 * perpendicular to k_m. The phases are kept in turns (k in cycles per unit length, omega in
 * cycles per second, phase in cycles), so that the cosine's reduction is a rounding to the
 * nearest whole turn (s_vcos). Stored as structure of arrays for the vector loop. */
typedef struct {
    int n;                  /* S_MODES, or 0 when there is no turbulence */
    double kx[S_MODES], ky[S_MODES], kz[S_MODES];   /* |k| = f / scale, f in [0.5, 2) */
    double cx[S_MODES], cy[S_MODES], cz[S_MODES];   /* amp * (khat x b) */
    double omega[S_MODES];  /* speed * g, g in [0.5, 1.5) */
    double phase[S_MODES];  /* in [0, 1) */
} s_modes_t;

/* The positions of one history sample, stored as floats because that is what is exported. */
typedef struct {
    double t;
    size_t n, cap;
    uint32_t *id;
    float *x, *y, *z;
} s_snap_t;

struct dyn {
    scene_t s;          /* copy: the caller's scene may change or go away */
    par_t *par;         /* borrowed; NULL runs on the caller's thread */
    double t;
    uint64_t next_id;   /* first particle not yet emitted */
    size_t n, cap;      /* living particles, ordered by id (structure of arrays) */
    uint32_t *id;
    unsigned char *gone;    /* died during the current dyn_advance_to */
    double *birth;
    double *px, *py, *pz, *vx, *vy, *vz;
    /* The spare arrays the survivors of a dyn_advance_to are moved into, in parallel, before
     * they are swapped with the ones above; and each chunk's survivors, then its offset. */
    uint32_t *sid;
    double *sbirth, *spx, *spy, *spz, *svx, *svy, *svz;
    size_t *off, off_cap;
    s_modes_t modes;
    int nrec;           /* stored samples, <= s.history */
    int head;           /* ring index of the newest sample */
    s_snap_t snap[PSET_MAX_STEPS];
};

/* The curl-noise stream is keyed on a particle index no uint32 id can take, so it never
 * shares numbers with an emission stream. */
#define S_NOISE_KEY (1ull << 32)

static void s_modes_init(s_modes_t *m, double scale, double speed, unsigned seed)
{
    rng_t r;
    rng_init(&r, seed, S_NOISE_KEY, 0, 0);
    double amp = sqrt(2.0 / S_MODES);   /* E|u|^2 = 1 over space: each cos^2 averages 1/2 */
    m->n = S_MODES;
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
        vec3_t k = v3_scale(kh, f / scale), c = v3_scale(v3_cross(kh, b), amp);
        m->kx[i] = k.x;
        m->ky[i] = k.y;
        m->kz[i] = k.z;
        m->cx[i] = c.x;
        m->cy[i] = c.y;
        m->cz[i] = c.z;
        m->omega[i] = speed * (0.5 + rng_uniform(&r));
        m->phase[i] = rng_uniform(&r);
    }
}

/* The turbulence's cosine, cos(2 pi f) of a phase f in turns, S_LANES at a time (a departure
 * from libm, for speed: 8 cosines a particle a sub-step are most of the dynamics' time). GCC's
 * and Clang's vector extensions give elementwise IEEE operations, so a lane's result never
 * depends on the other lanes, on the vector width the compiler picks, or on the thread;
 * -ffp-contract=off (Makefile) keeps every product rounded. f = n + s with n the nearest whole
 * turn (the 1.5 * 2^52 trick, exact for |f| <= 2^50) and s = f - n exact, |s| <= 1/2; then
 * cos 2 pi s = 2 cos^2(pi s) - 1 with cos(pi s) from a polynomial of degree 5 in s^2 whose
 * coefficients minimise the largest error of the result (Lawson's iteration on a fine grid):
 * within 2.2e-10 of cos (absolute), tests/test_dyn.c measures it. That is three orders below
 * the float rounding of the positions the master exports (1.2e-7 of a unit), and it costs 13
 * operations a vector against libm's call per lane. A block with any |f| past 2^50, an
 * infinity or a NaN takes libm's cos(2 pi remainder(f, 1)) in its lanes (remainder is exact). */
#define S_LANES 4
typedef double s_vd __attribute__((vector_size(S_LANES * sizeof(double))));
typedef long long s_vl __attribute__((vector_size(S_LANES * sizeof(long long))));
#define S_VCOS_MAX 0x1p50

/* cos of S_MODES vectors at once: the Horner steps of independent vectors interleave, where
 * one vector's would wait on each other's latency. */
static inline __attribute__((always_inline)) void s_vcos(s_vd y[S_MODES], const s_vd f[S_MODES])
{
    const double round = 0x1.8p52;
    s_vd z[S_MODES], c[S_MODES], mag = {0};
    const s_vl nosign = (s_vl){0} + LLONG_MAX;
#pragma GCC unroll 8
    for (int m = 0; m < S_MODES; m++) {
        s_vd s = f[m] - ((f[m] + round) - round);
        z[m] = s * s;
        s_vl bits;
        memcpy(&bits, &f[m], sizeof bits);
        bits &= nosign;
        s_vd a;
        memcpy(&a, &bits, sizeof a);
        mag = mag + a;  /* >= every |f| of the lane; NaN or infinity stays so */
    }
    static const double co[6] = {
        -0.024620038266828032, 0.23505767741923922, -1.3352343374629272,
        4.058710820396526, -4.934802179294503, 0.9999999999461175
    };
#pragma GCC unroll 8
    for (int m = 0; m < S_MODES; m++) c[m] = z[m] * co[0] + co[1];
#pragma GCC unroll 4
    for (int k = 2; k < 6; k++) {
#pragma GCC unroll 8
        for (int m = 0; m < S_MODES; m++) c[m] = c[m] * z[m] + co[k];
    }
#pragma GCC unroll 8
    for (int m = 0; m < S_MODES; m++) y[m] = 2.0 * c[m] * c[m] - 1.0;
    /* The lanes' sum, once: past the limit (or NaN) when any lane is. */
    double all = 0;
    for (int l = 0; l < S_LANES; l++) all += mag[l];
    if (!(all <= S_VCOS_MAX)) {
        s_vl good = mag <= S_VCOS_MAX;   /* false for a NaN */
        for (int l = 0; l < S_LANES; l++)
            if (!good[l])
                for (int m = 0; m < S_MODES; m++) y[m][l] = cos(2.0 * M_PI * remainder(f[m][l], 1.0));
    }
}

double dyn_cos_turns(double f)
{
    s_vd th[S_MODES], c[S_MODES];
    for (int m = 0; m < S_MODES; m++) th[m] = (s_vd){f, f, f, f};
    s_vcos(c, th);
    return c[0][0];
}

/* Whether any lane of m is nonzero: the halves OR'ed, then the quarters (cheaper than a test a
 * lane, which the compiler turns into a shuffle each). */
static inline __attribute__((always_inline)) int s_any(s_vl m)
{
    typedef long long s_half __attribute__((vector_size(S_LANES / 2 * sizeof(long long))));
    s_half lo, hi;
    memcpy(&lo, &m, sizeof lo);
    memcpy(&hi, (const char *)&m + sizeof lo, sizeof hi);
    lo |= hi;
    return (lo[0] | lo[1]) != 0;
}

/* A block of S_LANES particles: x, y, z, vx, vy, vz, each S_LANES contiguous doubles (in the
 * particle arrays themselves, or in a gathered copy), and for each lane the step h, the drag
 * step's coefficients (s_drag_coef) and each mode's omega t + phase at the time t the wind is
 * taken at (s_wave_phase: once a sub-step for a block of lanes that share t). */
typedef struct {
    double *p[6];
    const double *h, *E, *phi1, *phi2;
    const s_vd *w;
} s_block_t;

/* w_m = omega_m t + phase_m for each lane's t. */
static inline __attribute__((always_inline)) void s_wave_phase(const s_modes_t *m, s_vd T,
                                                                s_vd w[S_MODES])
{
#pragma GCC unroll 8
    for (int i = 0; i < S_MODES; i++) w[i] = T * m->omega[i] + m->phase[i];
}

/* The turbulence of S_LANES particles at positions X, Y, Z, each mode's time term in w, added
 * to u: sum_m c_m cos 2 pi ((k_m . x) + w_m), the modes in order. */
static inline __attribute__((always_inline)) void s_turbulence(const s_modes_t *m, s_vd X, s_vd Y,
                                                                s_vd Z, const s_vd w[S_MODES],
                                                                s_vd u[3])
{
    s_vd f[S_MODES], c[S_MODES];
#pragma GCC unroll 8
    for (int i = 0; i < S_MODES; i++) f[i] = ((X * m->kx[i] + Y * m->ky[i]) + Z * m->kz[i]) + w[i];
    s_vcos(c, f);
#pragma GCC unroll 8
    for (int i = 0; i < S_MODES; i++) {
        u[0] = u[0] + c[i] * m->cx[i];
        u[1] = u[1] + c[i] * m->cy[i];
        u[2] = u[2] + c[i] * m->cz[i];
    }
}

/* u = wind + turbulence * sum_m c_m cos(...), then dyn_drag_step's update, for every lane of
 * b: the operations, in order, of dyn_curl_noise and dyn_drag_step. */
static inline __attribute__((always_inline)) void s_block_step(const dyn_t *d, const s_block_t *b)
{
    s_vd P[6], U[3] = {{0}, {0}, {0}};
#pragma GCC unroll 6
    for (int a = 0; a < 6; a++) memcpy(&P[a], b->p[a], sizeof P[a]);
    const s_modes_t *m = &d->modes;
    if (m->n) {
        s_turbulence(m, P[0], P[1], P[2], b->w, U);
        const double tu = d->s.turbulence;
        U[0] = d->s.wind.x + U[0] * tu;
        U[1] = d->s.wind.y + U[1] * tu;
        U[2] = d->s.wind.z + U[2] * tu;
    } else {
        U[0] = U[0] + d->s.wind.x;
        U[1] = U[1] + d->s.wind.y;
        U[2] = U[2] + d->s.wind.z;
    }
    s_vd H, E, P1, P2, zero = {0}, A[3] = {zero, zero + d->s.buoyancy, zero};
    memcpy(&H, b->h, sizeof H);
    memcpy(&E, b->E, sizeof E);
    memcpy(&P1, b->phi1, sizeof P1);
    memcpy(&P2, b->phi2, sizeof P2);
#pragma GCC unroll 3
    for (int a = 0; a < 3; a++) {
        s_vd dv = P[3 + a] - U[a];
        P[a] = P[a] + ((U[a] * H + dv * P1) + A[a] * P2);
        P[3 + a] = U[a] + (dv * E + A[a] * P1);
    }
#pragma GCC unroll 6
    for (int a = 0; a < 6; a++) memcpy(b->p[a], &P[a], sizeof P[a]);
}

/* Unit-amplitude field (RMS speed 1 over space); wavelengths scale/2 .. 2*scale, each mode's
 * phase turning at speed * [0.5, 1.5) cycles per second. scale > 0. One particle in every lane
 * of the vector loop's functions. */
vec3_t dyn_curl_noise(vec3_t p, double t, double scale, double speed, unsigned seed)
{
    assert(scale > 0);
    s_modes_t m;
    s_modes_init(&m, scale, speed, seed);
    s_vd w[S_MODES], u[3] = {{0}, {0}, {0}}, zero = {0};
    s_wave_phase(&m, zero + t, w);
    s_turbulence(&m, zero + p.x, zero + p.y, zero + p.z, w, u);
    return v3(u[0][0], u[1][0], u[2][0]);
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

/* E, phi1 and phi2 above for rate k over h: the same for every particle of a step, so the
 * vector loop computes them once a step. */
static void s_drag_coef(double k, double h, double *E, double *phi1, double *phi2)
{
    double z = k * h;
    *E = exp(-z);
    if (z < 0.5) {
        double s1 = 0, s2 = 0;
        for (int n = 16; n >= 0; n--) {
            s1 = s1 * -z + s_rfact[n + 1];
            s2 = s2 * -z + s_rfact[n + 2];
        }
        *phi1 = h * s1;
        *phi2 = h * h * s2;
    } else {
        *phi1 = -expm1(-z) / k;
        *phi2 = (h - *phi1) / k;
    }
}

void dyn_drag_step(vec3_t *x, vec3_t *v, vec3_t u, vec3_t a, double k, double h)
{
    assert(k >= 0 && h >= 0);
    double E, phi1, phi2;
    s_drag_coef(k, h, &E, &phi1, &phi2);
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
    if (s->turbulence != 0) s_modes_init(&d->modes, s->turb_scale, s->turb_speed, s->dyn_seed);
    return d;
}

void dyn_set_par(dyn_t *d, par_t *par)
{
    d->par = par;
}

void dyn_free(dyn_t *d)
{
    if (!d) return;
    free(d->id);
    free(d->gone);
    free(d->birth);
    free(d->px);
    free(d->py);
    free(d->pz);
    free(d->vx);
    free(d->vy);
    free(d->vz);
    free(d->sid);
    free(d->sbirth);
    free(d->spx);
    free(d->spy);
    free(d->spz);
    free(d->svx);
    free(d->svy);
    free(d->svz);
    free(d->off);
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

static void s_grow(dyn_t *d)
{
    size_t cap = d->cap ? 2 * d->cap : 256;
    d->id = xrealloc(d->id, cap * sizeof *d->id);
    d->gone = xrealloc(d->gone, cap * sizeof *d->gone);
    d->birth = xrealloc(d->birth, cap * sizeof *d->birth);
    d->px = xrealloc(d->px, cap * sizeof *d->px);
    d->py = xrealloc(d->py, cap * sizeof *d->py);
    d->pz = xrealloc(d->pz, cap * sizeof *d->pz);
    d->vx = xrealloc(d->vx, cap * sizeof *d->vx);
    d->vy = xrealloc(d->vy, cap * sizeof *d->vy);
    d->vz = xrealloc(d->vz, cap * sizeof *d->vz);
    d->sid = xrealloc(d->sid, cap * sizeof *d->sid);
    d->sbirth = xrealloc(d->sbirth, cap * sizeof *d->sbirth);
    d->spx = xrealloc(d->spx, cap * sizeof *d->spx);
    d->spy = xrealloc(d->spy, cap * sizeof *d->spy);
    d->spz = xrealloc(d->spz, cap * sizeof *d->spz);
    d->svx = xrealloc(d->svx, cap * sizeof *d->svx);
    d->svy = xrealloc(d->svy, cap * sizeof *d->svy);
    d->svz = xrealloc(d->svz, cap * sizeof *d->svz);
    d->cap = cap;
}

/* Appends every particle born at or before t1 in its birth state; dyn_advance_to's steps then
 * integrate it from its birth. Its draws come from the stream (dyn_seed, id, 0, 0): a point in
 * the horizontal emitter disc, then a point of the unit ball by rejection. Ids stop at
 * UINT32_MAX (emission then ends). */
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
        vec3_t x = v3_add(s->emit_pos, v3(rad * cos(th), 0, rad * sin(th)));
        vec3_t v = v3_madd(s->emit_vel, b, s->emit_jitter);
        d->id[i] = (uint32_t)d->next_id;
        d->gone[i] = 0;
        d->birth[i] = tb;
        d->px[i] = x.x;
        d->py[i] = x.y;
        d->pz[i] = x.z;
        d->vx[i] = v.x;
        d->vy[i] = v.y;
        d->vz[i] = v.z;
        d->next_id++;
    }
}

/* One dyn_advance_to: nsub equal sub-steps from t0 (tb_j = t0 + j h, the last exactly t_end),
 * or none (nsub 0: only the particles born at t_end, at t = 0). Particles [0, first) lived
 * before it; [first, n) were born in it. */
typedef struct {
    dyn_t *d;
    double t0, t_end, h;
    uint64_t nsub;
    size_t first;
    s_snap_t *sn;       /* the history sample the survivors are recorded in */
    int compact;        /* some particle died: the survivors move to the spare arrays */
} s_adv_t;

/* Particles are independent between frames: each one's steps, birth and death depend only on
 * its own state. So a chunk of them runs all of the sub-steps on its own, and chunks need no
 * barrier between sub-steps; the order of the operations on a particle is the serial one's
 * (step the living, then the newborn from their birth, then the deaths at the sub-step's end). */
#define S_CHUNK 1024

/* Lanes gathered from the particle arrays, for a block whose lanes do not all take the same
 * step. */
typedef struct {
    double p[6][S_LANES];
    double t[S_LANES], h[S_LANES], E[S_LANES], phi1[S_LANES], phi2[S_LANES];
} s_lanes_t;

static double *s_arr(dyn_t *d, int a)
{
    double *arr[6] = {d->px, d->py, d->pz, d->vx, d->vy, d->vz};
    return arr[a];
}

/* Steps the lanes of mask (bit l: particle i + l) of the block at i, each with its own time
 * and coefficients in g (the other lanes of g are copies of a stepped one, and are dropped). */
static inline __attribute__((always_inline)) void s_step_lanes(dyn_t *d, size_t i, unsigned mask,
                                                                s_lanes_t *g)
{
    int first = __builtin_ctz(mask);
    for (int l = 0; l < S_LANES; l++) {
        int src = mask >> l & 1 ? l : first;
        for (int a = 0; a < 6; a++) g->p[a][l] = s_arr(d, a)[i + (size_t)src];
        if (src != l) {
            g->t[l] = g->t[src];
            g->h[l] = g->h[src];
            g->E[l] = g->E[src];
            g->phi1[l] = g->phi1[src];
            g->phi2[l] = g->phi2[src];
        }
    }
    s_vd T, w[S_MODES];
    memcpy(&T, g->t, sizeof T);
    s_wave_phase(&d->modes, T, w);
    s_block_t b = {{g->p[0], g->p[1], g->p[2], g->p[3], g->p[4], g->p[5]},
                   g->h, g->E, g->phi1, g->phi2, w};
    s_block_step(d, &b);
    for (int l = 0; l < S_LANES; l++)
        if (mask >> l & 1)
            for (int a = 0; a < 6; a++) s_arr(d, a)[i + (size_t)l] = g->p[a][l];
}

/* Alive at t means t - birth < lifetime and within world_radius of the emitter; both are
 * checked only at sub-step ends, which are the only times anyone observes the particles. */
static int s_dies(const dyn_t *d, size_t i, double t)
{
    const scene_t *s = &d->s;
    if (!(t - d->birth[i] < s->lifetime)) return 1;
    double x = d->px[i] - s->emit_pos.x, y = d->py[i] - s->emit_pos.y, z = d->pz[i] - s->emit_pos.z;
    return !(x * x + y * y + z * z <= s->world_radius * s->world_radius);
}

/* The vector loop is compiled three times on x86-64, for x86-64-v4 (AVX-512: its 32 vector
 * registers hold the eight modes' Horner steps without spilling, 22 % less time than AVX2's 16
 * on the 600k frame's dynamics), for AVX2 and for the baseline, and the loader picks one (GCC's
 * target_clones): the lanes' operations are the same IEEE ones in all (-ffp-contract=off: no
 * fused multiply-add, though v4 and the AVX2 machines have it), so the particles are the same
 * bits on any (test_dyn's test_block_matches_scalar holds the machine's clone to the scalar
 * functions, which are built for the baseline). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define S_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define S_CLONES
#endif

S_CLONES static void s_adv_chunk(void *ctx, size_t c)
{
    const s_adv_t *a = ctx;
    dyn_t *d = a->d;
    size_t i0 = c * S_CHUNK, i1 = i0 + S_CHUNK < d->n ? i0 + S_CHUNK : d->n;
    uint64_t nsub = a->nsub ? a->nsub : 1;
    double ta = a->t0, H[S_LANES], E[S_LANES], P1[S_LANES], P2[S_LANES];
    s_vd W[S_MODES];    /* the modes' time terms at ta, for the lanes that step from ta */
    const unsigned all = (1u << S_LANES) - 1;
    const double R2 = d->s.world_radius * d->s.world_radius;
    s_lanes_t g;
    for (uint64_t j = 1; j <= nsub; j++) {
        double tb = j == a->nsub || !a->nsub ? a->t_end : a->t0 + (double)j * a->h, h = tb - ta;
        s_drag_coef(d->s.drag, h, &E[0], &P1[0], &P2[0]);
        s_wave_phase(&d->modes, (s_vd){0} + ta, W);
        for (int l = 0; l < S_LANES; l++) {
            H[l] = h;
            E[l] = E[0];
            P1[l] = P1[0];
            P2[l] = P2[0];
        }
        for (size_t i = i0; i < i1; i += S_LANES) {
            int nl = i1 - i < S_LANES ? (int)(i1 - i) : S_LANES;
            unsigned old = 0, born = 0;
            uint32_t gone4 = 1;       /* the four lanes' gone bytes at once */
            _Static_assert(S_LANES == sizeof gone4, "one gone byte a lane");
            if (nl == S_LANES && i + S_LANES <= a->first && a->nsub) memcpy(&gone4, d->gone + i, 4);
            if (gone4 == 0) {
                /* The common block: four particles that lived before this call, none dead. */
                s_block_t b = {{d->px + i, d->py + i, d->pz + i, d->vx + i, d->vy + i, d->vz + i},
                               H, E, P1, P2, W};
                s_block_step(d, &b);
                s_vd B, X = {0}, Y = {0}, Z = {0};
                memcpy(&B, d->birth + i, sizeof B);
                memcpy(&X, d->px + i, sizeof X);
                memcpy(&Y, d->py + i, sizeof Y);
                memcpy(&Z, d->pz + i, sizeof Z);
                X = X - d->s.emit_pos.x;
                Y = Y - d->s.emit_pos.y;
                Z = Z - d->s.emit_pos.z;
                s_vl live = (tb - B < d->s.lifetime) & (X * X + Y * Y + Z * Z <= R2);
                /* The gone bytes are 0 (gone4): written only when one dies. */
                if (s_any(~live))
                    for (int l = 0; l < S_LANES; l++) d->gone[i + (size_t)l] = live[l] == 0;
                continue;
            }
            for (int l = 0; l < nl; l++) {
                size_t k = i + (size_t)l;
                if (d->gone[k]) continue;
                int fresh = k >= a->first;
                if (fresh && d->birth[k] <= tb && (j == 1 || d->birth[k] > ta))
                    born |= 1u << l;
                else if (a->nsub && (!fresh || d->birth[k] <= ta))
                    old |= 1u << l;
            }
            if (old == all) {
                s_block_t b = {{d->px + i, d->py + i, d->pz + i, d->vx + i, d->vy + i, d->vz + i},
                               H, E, P1, P2, W};
                s_block_step(d, &b);
            } else if (old) {
                for (int l = 0; l < S_LANES; l++) {
                    g.t[l] = ta;
                    g.h[l] = h;
                    g.E[l] = E[0];
                    g.phi1[l] = P1[0];
                    g.phi2[l] = P2[0];
                }
                s_step_lanes(d, i, old, &g);
            }
            if (born) {
                for (int l = 0; l < nl; l++) {
                    if (!(born >> l & 1)) continue;
                    g.t[l] = d->birth[i + (size_t)l];
                    g.h[l] = tb - g.t[l];
                    s_drag_coef(d->s.drag, g.h[l], &g.E[l], &g.phi1[l], &g.phi2[l]);
                }
                s_step_lanes(d, i, born, &g);
            }
            for (int l = 0; l < nl; l++)
                if ((old | born) >> l & 1 && s_dies(d, i + (size_t)l, tb)) d->gone[i + (size_t)l] = 1;
        }
        ta = tb;
    }
    size_t live = 0;
    for (size_t i = i0; i < i1; i++) live += !d->gone[i];
    d->off[c] = live;
}

/* Moves chunk c's survivors to the spare arrays at the chunk's offset (stable: the ids stay
 * ascending) and records them, as floats, in the history sample (none: a->sn NULL); without a
 * death (a->compact 0) the particles stay where they are and are only recorded. */
static void s_move_chunk(void *ctx, size_t c)
{
    const s_adv_t *a = ctx;
    dyn_t *d = a->d;
    s_snap_t *sn = a->sn;
    size_t i0 = c * S_CHUNK, i1 = i0 + S_CHUNK < d->n ? i0 + S_CHUNK : d->n, o = d->off[c];
    if (!a->compact) {   /* then sn is set */
        for (size_t i = i0; i < i1; i++) {
            sn->id[i] = d->id[i];
            sn->x[i] = (float)d->px[i];
            sn->y[i] = (float)d->py[i];
            sn->z[i] = (float)d->pz[i];
        }
        return;
    }
    for (size_t i = i0; i < i1; i++) {
        if (d->gone[i]) continue;
        d->sid[o] = d->id[i];
        d->sbirth[o] = d->birth[i];
        d->spx[o] = d->px[i];
        d->spy[o] = d->py[i];
        d->spz[o] = d->pz[i];
        d->svx[o] = d->vx[i];
        d->svy[o] = d->vy[i];
        d->svz[o] = d->vz[i];
        if (sn) {
            sn->id[o] = d->id[i];
            sn->x[o] = (float)d->px[i];
            sn->y[o] = (float)d->py[i];
            sn->z[o] = (float)d->pz[i];
        }
        o++;
    }
}

/* The ring's next history sample, at time t with room for n particles. */
static s_snap_t *s_record(dyn_t *d, double t, size_t n)
{
    int H = d->s.history;
    d->head = d->nrec == 0 ? 0 : (d->head + 1) % H;
    if (d->nrec < H) d->nrec++;
    s_snap_t *sn = &d->snap[d->head];
    if (n > sn->cap) {
        sn->cap = n;
        sn->id = xrealloc(sn->id, sn->cap * sizeof *sn->id);
        sn->x = xrealloc(sn->x, sn->cap * sizeof *sn->x);
        sn->y = xrealloc(sn->y, sn->cap * sizeof *sn->y);
        sn->z = xrealloc(sn->z, sn->cap * sizeof *sn->z);
    }
    sn->t = t;
    sn->n = n;
    return sn;
}

static void s_swap(double **a, double **b)
{
    double *x = *a;
    *a = *b;
    *b = x;
}

/* n = max(1, ceil(span/dt - 1e-9)) equal sub-steps, so frames land exactly on t_end and a
 * span that is a whole number of dt (up to rounding) is not split into one extra sliver. With
 * span 0 (only at t = 0, where particle 0 is born: later times were emitted up to) nothing is
 * stepped but the newborn. */
static void s_advance(dyn_t *d, double t_end, int record)
{
    assert(t_end >= d->t);
    s_adv_t a = {d, d->t, t_end, 0, 0, d->n, NULL, 0};
    double span = t_end - d->t;
    if (span > 0) {
        double nd = ceil(span / d->s.dt - 1e-9);
        assert(nd < 0x1p63);
        a.nsub = nd < 1 ? 1 : (uint64_t)nd;
        a.h = span / (double)a.nsub;
    }
    s_emit(d, t_end);
    size_t nch = (d->n + S_CHUNK - 1) / S_CHUNK, live = 0;
    if (nch > d->off_cap) {
        d->off_cap = 2 * nch;
        d->off = xrealloc(d->off, d->off_cap * sizeof *d->off);
    }
    par_for(d->par, nch, s_adv_chunk, &a);
    for (size_t c = 0; c < nch; c++) {   /* survivors per chunk -> the chunk's offset */
        size_t k = d->off[c];
        d->off[c] = live;
        live += k;
    }
    a.sn = record ? s_record(d, t_end, live) : NULL;
    a.compact = live < d->n;
    if (a.sn || a.compact) par_for(d->par, nch, s_move_chunk, &a);
    if (!a.compact) {   /* nobody died: the arrays are the survivors, and gone is all 0 */
        d->t = t_end;
        return;
    }
    uint32_t *id = d->id;
    d->id = d->sid;
    d->sid = id;
    s_swap(&d->birth, &d->sbirth);
    s_swap(&d->px, &d->spx);
    s_swap(&d->py, &d->spy);
    s_swap(&d->pz, &d->spz);
    s_swap(&d->vx, &d->svx);
    s_swap(&d->vy, &d->svy);
    s_swap(&d->vz, &d->svz);
    d->n = live;
    if (live) memset(d->gone, 0, live * sizeof *d->gone);
    d->t = t_end;
}

void dyn_advance_to(dyn_t *d, double t_end) { s_advance(d, t_end, 1); }
void dyn_skip_to(dyn_t *d, double t_end) { s_advance(d, t_end, 0); }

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
        if (sn->n == 0) continue;
        memcpy(ps->id + ps->n, sn->id, sn->n * sizeof *ps->id);
        memcpy(ps->x + ps->n, sn->x, sn->n * sizeof *ps->x);
        memcpy(ps->y + ps->n, sn->y, sn->n * sizeof *ps->y);
        memcpy(ps->z + ps->n, sn->z, sn->n * sizeof *ps->z);
        for (size_t i = 0; i < sn->n; i++) ps->t[ps->n + i] = t;
        ps->n += sn->n;
    }
    ps->nsteps = d->nrec;
    ps->has_id = 1;
    ps->tc = d->nrec ? s_snap_at(d, 0)->t : d->t;
    ps->step_dt = d->nrec >= 2 ? s_snap_at(d, 0)->t - s_snap_at(d, 1)->t : 1.0 / d->s.fps;
}

size_t dyn_positions(const dyn_t *d, uint32_t *id, vec3_t *pos, vec3_t *vel, size_t cap)
{
    size_t n = d->n < cap ? d->n : cap;
    for (size_t i = 0; i < n; i++) {
        if (id) id[i] = d->id[i];
        if (pos) pos[i] = v3(d->px[i], d->py[i], d->pz[i]);
        if (vel) vel[i] = v3(d->vx[i], d->vy[i], d->vz[i]);
    }
    return n;
}
