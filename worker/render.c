/* render.c: spacetime ray tracing of the 4D particle map (the paper's sections 4 and 5) in a
 * static 3D scene of a ground plane, a cone and a sphere. The static scene is traced in 3D;
 * spacetime searches happen only for rays that enter the gas's bounds. */
#include "worker/render.h"
#include "worker/gas.h"
#include "worker/kdtree.h"
#include "common/rng.h"
#include "common/tiles.h"
#include "common/vec.h"
#include "common/xalloc.h"
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define KNN_MAX 64
#define RAY_EPS 1e-6
/* Particles farther than this many kernel widths (1/sqrt(k2)) from a point contribute less than
 * exp(-9) to eq. 4 or to the analytic integral, so the eye search reaches at least that far. */
#define KERNEL_REACH 3.0
/* Sky light reaching the static surfaces (a constant ambient term; the paper has none). */
#define STATIC_AMBIENT 0.35
/* At most this many march points per ray: a very wide kernel (tiny k2) makes the gas bounds
 * huge, and the step then grows with the ray's length instead of stalling the render. */
#define MAX_MARCH_STEPS 2048

struct render_frame {
    scene_t s;
    const pset_t *ps;
    kdtree_t *kd;
    int frame;
    int has_gas, analytic;
    int nlights;                /* the lights that are on, first nlights of lights */
    scene_light_t lights[SCENE_MAX_LIGHTS];
    double glo[3], ghi[3];      /* gas bounds, widened by search_r */
    double search_r;            /* radius of the eye-side list search */
    double march_h;             /* step inside the gas near particles */
    double depth_per_hit;       /* eq. 3: (rp/R)^2 */
    vec3_t gas_ambient;           /* gas.ambient x the mean sky colour */
    double min_depth;           /* optical depth past which the march stops */
    vec3_t eye, cu, cv, cw;
    double tan_half, aspect;
    int gx0, gy0, gx1, gy1;     /* screen rectangle that can see the gas, [gx0,gx1) x [gy0,gy1) */
};

typedef struct {
    double t;
    vec3_t n;
    vec3_t albedo;
} hit_t;

/* Per-tile scratch, allocated once per tile and never per ray. The eye ray's sorted hits stay
 * live during its march, so the light-side list searches need a buffer of their own. */
typedef struct {
    kdtree_hit_t *hits;       /* the eye ray's search */
    kdtree_hit_t *lhits;      /* light-side and shadow searches (analytic mode) */
    size_t cap;
} scratch_t;

/* ---- Static scene (3D) -------------------------------------------------------------------- */

static int s_hit_sphere(vec3_t o, vec3_t d, vec3_t c, double r, double tmax, double *t_out)
{
    vec3_t oc = v3_sub(o, c);
    double b = v3_dot(oc, d), cc = v3_dot(oc, oc) - r * r;
    double disc = b * b - cc;
    if (disc < 0) return 0;
    double sq = sqrt(disc);
    double t = -b - sq;
    if (t <= RAY_EPS) t = -b + sq;
    if (t <= RAY_EPS || t >= tmax) return 0;
    *t_out = t;
    return 1;
}

/* The teepee: a cone with its apex up, plus its base disc. */
static int s_hit_cone(const scene_t *s, vec3_t o, vec3_t d, double tmax, double *t_out, vec3_t *n_out)
{
    double H = s->teepee_height, r = s->teepee_radius;
    vec3_t apex = v3_add(s->teepee_base, v3(0, H, 0));
    vec3_t axis = v3(0, -1, 0);
    double c2 = H * H / (H * H + r * r);
    vec3_t co = v3_sub(o, apex);
    double dv = v3_dot(d, axis), cov = v3_dot(co, axis);
    double A = dv * dv - c2, B = 2.0 * (dv * cov - c2 * v3_dot(d, co)), C = cov * cov - c2 * v3_dot(co, co);
    int found = 0;
    double best = tmax;
    if (fabs(A) > 1e-12) {
        double disc = B * B - 4 * A * C;
        if (disc >= 0) {
            double sq = sqrt(disc);
            double roots[2] = {(-B - sq) / (2 * A), (-B + sq) / (2 * A)};
            for (int i = 0; i < 2; i++) {
                double t = roots[i];
                if (t <= RAY_EPS || t >= best) continue;
                vec3_t q = v3_madd(co, d, t);
                double h = v3_dot(q, axis);
                if (h < 0 || h > H) continue;
                best = t;
                found = 1;
                *n_out = v3_norm(v3_sub(v3_scale(q, c2), v3_scale(axis, h)));
            }
        }
    }
    if (fabs(d.y) > 1e-12) {            /* the base disc */
        double t = (s->teepee_base.y - o.y) / d.y;
        if (t > RAY_EPS && t < best) {
            vec3_t p = v3_sub(v3_madd(o, d, t), s->teepee_base);
            if (p.x * p.x + p.z * p.z <= r * r) {
                best = t;
                found = 1;
                *n_out = v3(0, -1, 0);
            }
        }
    }
    if (found) *t_out = best;
    return found;
}

/* Nearest static hit before tmax; 0 if none. */
static int s_trace_static(const scene_t *s, vec3_t o, vec3_t d, double tmax, hit_t *hit)
{
    int found = 0;
    double t;
    vec3_t n;
    if (s->ground_enabled && fabs(d.y) > 1e-12) {
        t = (s->ground_height - o.y) / d.y;
        if (t > RAY_EPS && t < tmax) {
            tmax = t;
            hit->t = t;
            hit->n = v3(0, d.y < 0 ? 1 : -1, 0);
            hit->albedo = s->ground_color;
            found = 1;
        }
    }
    if (s->sphere_enabled && s_hit_sphere(o, d, s->sphere_center, s->sphere_radius, tmax, &t)) {
        tmax = t;
        hit->t = t;
        hit->n = v3_norm(v3_sub(v3_madd(o, d, t), s->sphere_center));
        hit->albedo = s->sphere_color;
        found = 1;
    }
    if (s->teepee_enabled && s_hit_cone(s, o, d, tmax, &t, &n)) {
        hit->t = t;
        hit->n = n;
        hit->albedo = s->teepee_color;
        found = 1;
    }
    return found;
}

static int s_occluded(const scene_t *s, vec3_t o, vec3_t d, double dist)
{
    hit_t h;
    return s_trace_static(s, o, d, dist, &h);
}

static vec3_t s_sky(const render_frame_t *rf, vec3_t d)
{
    double t = d.y < 0 ? 0 : d.y;
    return v3_add(v3_scale(rf->s.sky_horizon, 1 - t), v3_scale(rf->s.sky_zenith, t));
}

/* Slab test of the ray against the gas bounds; [*t0, *t1] is the overlap with [0, tmax]. */
static int s_gas_interval(const render_frame_t *rf, vec3_t o, vec3_t d, double tmax, double *t0,
                          double *t1)
{
    double lo = 0, hi = tmax;
    double oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    for (int a = 0; a < 3; a++) {
        if (fabs(dd[a]) < 1e-15) {
            if (oo[a] < rf->glo[a] || oo[a] > rf->ghi[a]) return 0;
            continue;
        }
        double inv = 1.0 / dd[a];
        double ta = (rf->glo[a] - oo[a]) * inv, tb = (rf->ghi[a] - oo[a]) * inv;
        if (ta > tb) { double x = ta; ta = tb; tb = x; }
        if (ta > lo) lo = ta;
        if (tb < hi) hi = tb;
        if (lo > hi) return 0;
    }
    *t0 = lo;
    *t1 = hi;
    return hi > lo;
}

/* ---- Gas ---------------------------------------------------------------------------------- */

static void s_to_f3(vec3_t v, float f[3])
{
    f[0] = (float)v.x;
    f[1] = (float)v.y;
    f[2] = (float)v.z;
}

/* The analytic kernel integral of one hit over [s0, s1] of a segment of length len. The tree
 * reports the distance to the clamped segment; the integral needs the distance to the line. */
static double s_hit_integral(const render_frame_t *rf, const kdtree_hit_t *h, double len, double s0,
                             double s1)
{
    double s = h->s, c = s < 0 ? 0 : (s > len ? len : s), ds = s - c;
    double h2 = (double)h->d2 - ds * ds;
    return gas_kernel_line_integral(h2 > 0 ? h2 : 0, s, s0, s1, rf->s.k2);
}

/* Optical depth along the segment o + [0, len] d inside the gas at time slice tq: eq. 3 over a
 * cylinder count, or the analytic kernel integral. Used for the light side and for shadows. */
static double s_segment_depth(const render_frame_t *rf, scratch_t *sc, vec3_t o, vec3_t d, double len,
                              float tq, render_stats_t *st)
{
    float a[3], b[3];
    s_to_f3(o, a);
    s_to_f3(v3_madd(o, d, len), b);
    st->capsule_queries++;
    if (!rf->analytic) {
        size_t n = kdtree_cylinder_count(rf->kd, a, b, (float)rf->s.R, tq, tq);
        return gas_eq3_depth((double)n, rf->s.rp, rf->s.R);
    }
    size_t n = kdtree_capsule_list(rf->kd, a, b, (float)rf->search_r, tq, tq, sc->lhits, sc->cap);
    double sum = 0;
    for (size_t i = 0; i < n; i++)
        sum += s_hit_integral(rf, &sc->lhits[i], len, 0.0, len);
    return rf->s.k2 * rf->s.rp * rf->s.rp * sum;
}

/* Eq. 4 at P in time slice tq. */
static double s_density(const render_frame_t *rf, vec3_t p, float tq, render_stats_t *st)
{
    float q[3], d2[KNN_MAX];
    uint32_t idx[KNN_MAX];
    s_to_f3(p, q);
    st->knn_queries++;
    int n = kdtree_knn(rf->kd, q, tq, tq, rf->s.k, idx, d2);
    return gas_eq4_density(d2, n, rf->s.k2);
}

/* A sample's time, mapped to its stored step only when a ray of the sample reaches the gas, so
 * that samples which never meet the gas pay nothing for time. */
typedef struct {
    double u;           /* the sample's time stratum in [0, 1) */
    float tq;           /* the step's time, once ready */
    int ready;
} s_time;

static float s_time_of(const render_frame_t *rf, s_time *tm)
{
    if (!tm->ready) {
        tm->tq = rf->ps->step_t[gas_time_sample(tm->u, rf->ps->step_dt, rf->ps->nsteps, NULL)];
        tm->ready = 1;
    }
    return tm->tq;
}

/* The unit direction *l and distance *dl from p to a light at lp; 0 when the light sits on p
 * and has no direction from it. */
static int s_light_dir(vec3_t lp, vec3_t p, vec3_t *l, double *dl)
{
    vec3_t L = v3_sub(lp, p);
    *dl = v3_len(L);
    if (!(*dl > 1e-12)) return 0;
    *l = v3_scale(L, 1.0 / *dl);
    return 1;
}

/* Transmittance from p along l to the light at distance dl through the gas (eq. 2 via eq. 3),
 * 0 if a static object blocks it. */
static double s_light_transmittance(const render_frame_t *rf, scratch_t *sc, vec3_t p, vec3_t l,
                                    double dl, s_time *tm, render_stats_t *st)
{
    if (s_occluded(&rf->s, p, l, dl)) return 0.0;
    double g0, g1;
    if (!rf->has_gas || !s_gas_interval(rf, p, l, dl, &g0, &g1)) return 1.0;
    double depth = s_segment_depth(rf, sc, v3_madd(p, l, g0), l, g1 - g0, s_time_of(rf, tm), st);
    return exp(-depth);
}

/* The point light's 1/d^2, with d kept at least one march step: a light inside the gas would
 * otherwise give march points next to it unbounded weight (fireflies). */
static double s_falloff(const render_frame_t *rf, double dl)
{
    double d = dl > rf->march_h ? dl : rf->march_h;
    return 1.0 / (d * d);
}

static int s_cmp_hit(const void *a, const void *b)
{
    const kdtree_hit_t *x = a, *y = b;
    if (x->s != y->s) return x->s < y->s ? -1 : 1;
    return x->idx < y->idx ? -1 : (x->idx > y->idx);
}

/* Eye-side optical depth of the sorted hits between march points t_prev and t (eq. 3: a running
 * count of the cylinder's particles by their projection; analytic: the kernel integrals). The
 * cursor *c advances monotonically, so a whole ray costs one pass over its hits. */
typedef struct {
    size_t next;        /* eq. 3: first hit not yet counted; analytic: first hit in reach */
    double depth;
} eye_acc;

static void s_eye_advance(const render_frame_t *rf, const kdtree_hit_t *h, size_t n, double len,
                          eye_acc *acc, double t_prev, double t)
{
    if (!rf->analytic) {
        /* The cylinder of eq. 3: within R of the ray and projecting after its start. */
        double R2 = (double)((float)rf->s.R * (float)rf->s.R);
        while (acc->next < n && h[acc->next].s <= t) {
            if (h[acc->next].d2 <= R2 && h[acc->next].s >= 0) acc->depth += rf->depth_per_hit;
            acc->next++;
        }
        return;
    }
    double reach = rf->search_r;
    while (acc->next < n && h[acc->next].s < t_prev - reach) acc->next++;
    double sum = 0;
    for (size_t i = acc->next; i < n && h[i].s <= t + reach; i++)
        sum += s_hit_integral(rf, &h[i], len, t_prev, t);
    acc->depth += rf->s.k2 * rf->s.rp * rf->s.rp * sum;
}

/* Eq. 1 along o + [g0, g1] d at time slice tq, by an adaptive jittered march: the step is
 * march_h where particles are within reach of the ray and whole empty stretches are skipped.
 * Returns the in-scattered radiance and the transmittance through the whole interval. */
static vec3_t s_march(const render_frame_t *rf, scratch_t *sc, vec3_t o, vec3_t d, double g0, double g1,
                    s_time *tm, double jitter, double *T_out, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    vec3_t A = v3_madd(o, d, g0);
    double len = g1 - g0;
    float a[3], b[3], tq = s_time_of(rf, tm);
    s_to_f3(A, a);
    s_to_f3(v3_madd(o, d, g1), b);
    st->capsule_queries++;
    size_t n = kdtree_capsule_list(rf->kd, a, b, (float)rf->search_r, tq, tq, sc->hits, sc->cap);
    kdtree_hit_t *h = sc->hits;
    if (n > 1) qsort(h, n, sizeof *h, s_cmp_hit);

    vec3_t L = v3(0, 0, 0);
    eye_acc acc = {0, 0.0};
    double step = rf->march_h, reach = rf->search_r;
    if (len > step * MAX_MARCH_STEPS) step = len / MAX_MARCH_STEPS;
    double t = jitter * step, t_prev = 0.0;
    size_t ahead = 0;                   /* first hit whose reach is not yet behind t */
    const double min_depth = rf->min_depth;
    while (t < len) {
        while (ahead < n && h[ahead].s < t - reach) ahead++;
        if (ahead == n) break;          /* nothing within reach of the rest of the ray */
        if (h[ahead].s - reach > t)     /* skip the empty stretch, staying on the jittered grid */
            t += step * ceil((h[ahead].s - reach - t) / step);
        if (t >= len) break;
        s_eye_advance(rf, h, n, len, &acc, t_prev, t);
        t_prev = t;
        if (acc.depth > min_depth) break;   /* early termination: negligible transmittance */
        st->march_steps++;
        vec3_t P = v3_madd(A, d, t);
        double rho = s_density(rf, P, tq, st);
        if (rho > 0) {
            double Te = exp(-acc.depth);
            /* Departure: a constant sky term besides eq. 1's lights, so that the unlit side of
             * the smoke is not black. */
            vec3_t in = rf->gas_ambient;
            for (int i = 0; i < rf->nlights; i++) {
                const scene_light_t *lt = &rf->lights[i];
                vec3_t l;
                double dl, Tl;
                if (s_light_dir(lt->pos, P, &l, &dl) &&
                    (Tl = s_light_transmittance(rf, sc, P, l, dl, tm, st)) > 0) {
                    double E = lt->intensity * Tl * s_falloff(rf, dl) * gas_phase_hg(v3_dot(l, d), s->g);
                    in = v3_madd(in, lt->color, E);
                }
            }
            /* Eq. 1's integrand: eye transmittance x light term x density; tau scales the
             * density here because eq. 3 has replaced the exponent it scales in the paper. */
            L = v3_madd(L, v3_mul(in, s->gas_color), Te * s->tau * rho * step);
        }
        t += step;
    }
    if (acc.depth <= min_depth) s_eye_advance(rf, h, n, len, &acc, t_prev, len);
    *T_out = acc.depth > min_depth ? 0.0 : exp(-acc.depth);
    return L;
}

/* Lambert shading of a static hit, with shadows from static objects and from the gas. */
static vec3_t s_shade_static(const render_frame_t *rf, scratch_t *sc, vec3_t o, vec3_t d, const hit_t *h,
                           s_time *tm, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    vec3_t p = v3_madd(o, d, h->t);
    vec3_t c = v3_scale(v3_mul(h->albedo, s->sky_horizon), STATIC_AMBIENT);
    for (int i = 0; i < rf->nlights; i++) {
        const scene_light_t *lt = &rf->lights[i];
        vec3_t l;
        double dl, cosl;
        if (s_light_dir(lt->pos, p, &l, &dl) && (cosl = v3_dot(l, h->n)) > 0) {
            double T = s_light_transmittance(rf, sc, p, l, dl, tm, st);
            double E = lt->intensity * T * cosl * s_falloff(rf, dl) / M_PI;
            c = v3_madd(c, v3_mul(h->albedo, lt->color), E);
        }
    }
    return c;
}

/* ---- Sampling ----------------------------------------------------------------------------- */

/* A keyed pseudo-random permutation of [0, n) (cycle walking over a bijective hash of the next
 * power of two), so that the strata of x, y and time are shuffled independently per pixel. */
static uint32_t s_permute(uint32_t i, uint32_t n, uint32_t key)
{
    if (n <= 1) return 0;
    uint32_t w = n - 1;
    w |= w >> 1; w |= w >> 2; w |= w >> 4; w |= w >> 8; w |= w >> 16;
    do {
        i ^= key & w;
        i = (i * 0x9e3779b1u) & w;
        i ^= i >> 3;
        i ^= (key >> 8) & w;
        i = (i * 0x85ebca6bu) & w;
        i ^= i >> 5;
        i ^= (key >> 16) & w;
        i = (i * 0xc2b2ae35u) & w;
        i ^= i >> 7;
    } while (i >= n);
    return i;
}

/* One camera sample: area jitter, time stratum and march jitter all come from the stream keyed
 * on (seed, frame, pixel, sample), so the value is independent of tiling and process. */
static vec3_t s_sample(const render_frame_t *rf, scratch_t *sc, int px, int py, int si,
                     uint64_t perm_key, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    rng_t r;
    uint64_t pixel = (uint64_t)py * (uint64_t)s->width + (uint64_t)px;
    rng_init(&r, s->seed, (uint64_t)rf->frame, pixel, (uint64_t)si);
    uint32_t n = (uint32_t)s->spp;
    double jx = rng_uniform(&r), jy = rng_uniform(&r), jt = rng_uniform(&r), jm = rng_uniform(&r);
    /* Latin-hypercube strata: x uses stratum si, y and time shuffled ones. */
    double sx = (si + jx) / n;
    double sy = (s_permute((uint32_t)si, n, (uint32_t)perm_key) + jy) / n;
    double u = (s_permute((uint32_t)si, n, (uint32_t)(perm_key >> 32)) + jt) / n;

    double ndx = (2.0 * (px + sx) / s->width - 1.0) * rf->tan_half * rf->aspect;
    double ndy = (1.0 - 2.0 * (py + sy) / s->height) * rf->tan_half;
    vec3_t d = v3_norm(v3_add(rf->cw, v3_add(v3_scale(rf->cu, ndx), v3_scale(rf->cv, ndy))));
    vec3_t o = rf->eye;
    st->samples++;

    /* Section 5 weights densities by 1/(tc - te); here that (regularized) weight is the density
     * of the sample's time instead, and the whole ray lives in that one stored step. Departure
     * from the paper: it averages the steps' images rather than weighting densities (README). */
    s_time tm = {u, 0.0f, 0};

    hit_t h;
    int hit = s_trace_static(s, o, d, DBL_MAX, &h);
    double tmax = hit ? h.t : 1e30;
    vec3_t behind = hit ? s_shade_static(rf, sc, o, d, &h, &tm, st) : s_sky(rf, d);

    double g0, g1;
    int in_rect = px >= rf->gx0 && px < rf->gx1 && py >= rf->gy0 && py < rf->gy1;
    if (!rf->has_gas || !in_rect || !s_gas_interval(rf, o, d, tmax, &g0, &g1)) return behind;
    st->gas_rays++;
    double T;
    vec3_t Lg = s_march(rf, sc, o, d, g0, g1, &tm, jm, &T, st);
    return v3_madd(Lg, behind, T);
}

/* ---- Frame set-up and tiles --------------------------------------------------------------- */

/* The pixel rectangle that contains every ray able to reach the gas bounds (the projection of
 * the box's corners, widened by a pixel); the whole image when the camera is inside or beside. */
static void s_gas_screen_rect(render_frame_t *rf)
{
    const scene_t *s = &rf->s;
    double x0 = DBL_MAX, y0 = DBL_MAX, x1 = -DBL_MAX, y1 = -DBL_MAX;
    for (int c = 0; c < 8; c++) {
        vec3_t p = v3(c & 1 ? rf->ghi[0] : rf->glo[0], c & 2 ? rf->ghi[1] : rf->glo[1],
                    c & 4 ? rf->ghi[2] : rf->glo[2]);
        vec3_t q = v3_sub(p, rf->eye);
        double z = v3_dot(q, rf->cw);
        if (z <= 1e-9) {
            rf->gx0 = rf->gy0 = 0;
            rf->gx1 = s->width;
            rf->gy1 = s->height;
            return;
        }
        double sx = (v3_dot(q, rf->cu) / z / (rf->tan_half * rf->aspect) + 1.0) * 0.5 * s->width;
        double sy = (1.0 - v3_dot(q, rf->cv) / z / rf->tan_half) * 0.5 * s->height;
        if (sx < x0) x0 = sx;
        if (sx > x1) x1 = sx;
        if (sy < y0) y0 = sy;
        if (sy > y1) y1 = sy;
    }
    double cx0 = floor(x0) - 1, cy0 = floor(y0) - 1, cx1 = ceil(x1) + 1, cy1 = ceil(y1) + 1;
    rf->gx0 = cx0 < 0 ? 0 : cx0 > s->width ? s->width : (int)cx0;
    rf->gy0 = cy0 < 0 ? 0 : cy0 > s->height ? s->height : (int)cy0;
    rf->gx1 = cx1 < 0 ? 0 : cx1 > s->width ? s->width : (int)cx1;
    rf->gy1 = cy1 < 0 ? 0 : cy1 > s->height ? s->height : (int)cy1;
}

render_frame_t *render_frame_new(const scene_t *s, const pset_t *ps, int frame, char *err,
                                 size_t errlen)
{
    render_frame_t *rf = xcalloc(1, sizeof *rf);
    rf->s = *s;
    rf->ps = ps;
    rf->frame = frame;
    rf->analytic = s->transmittance == SCENE_TRANS_ANALYTIC;
    /* Lights that add nothing are left out, so they cost no searches. */
    for (int i = 0; i < SCENE_MAX_LIGHTS; i++) {
        const scene_light_t *lt = &s->light[i];
        if (lt->intensity > 0 && (lt->color.x > 0 || lt->color.y > 0 || lt->color.z > 0))
            rf->lights[rf->nlights++] = *lt;
    }
    double kw = KERNEL_REACH / sqrt(s->k2);
    rf->search_r = s->R > kw ? s->R : kw;
    /* Tie the step to the kernel width so that a sharp kernel is not stepped over, within
     * a factor 8 of render.step so that a huge k2 cannot stall the march. */
    double kstep = 0.5 / sqrt(s->k2);
    rf->march_h = kstep < s->step ? (kstep > s->step / 8 ? kstep : s->step / 8) : s->step;
    rf->depth_per_hit = gas_eq3_depth(1.0, s->rp, s->R);
    rf->gas_ambient = v3_scale(v3_add(s->sky_zenith, s->sky_horizon), 0.5 * s->ambient);
    rf->min_depth = -log(s->min_transmittance > 0 ? s->min_transmittance : 1e-300);

    rf->eye = s->cam_pos;
    rf->cw = v3_norm(v3_sub(s->cam_look, s->cam_pos));
    rf->cu = v3_norm(v3_cross(rf->cw, s->cam_up));
    rf->cv = v3_cross(rf->cu, rf->cw);
    rf->tan_half = tan(0.5 * s->fov * M_PI / 180.0);
    rf->aspect = (double)s->width / s->height;

    float lo[3], hi[3];
    rf->has_gas = ps && ps->n > 0 && ps->nsteps > 0 && pset_bounds(ps, lo, hi);
    if (rf->has_gas) {
        rf->kd = kdtree_new(ps->x, ps->y, ps->z, ps->t, ps->n);
        if (!rf->kd) {
            /* kdtree_new's only failure: its indices are 32 bits */
            snprintf(err, errlen, "frame %d: %zu particles, more than the particle map's %u",
                     frame, ps->n, (unsigned)UINT32_MAX);
            free(rf);
            return NULL;
        }
        for (int a = 0; a < 3; a++) {
            rf->glo[a] = lo[a] - rf->search_r;
            rf->ghi[a] = hi[a] + rf->search_r;
        }
        s_gas_screen_rect(rf);
    }
    return rf;
}

void render_frame_free(render_frame_t *rf)
{
    if (!rf) return;
    kdtree_free(rf->kd);
    free(rf);
}

int render_tile(const render_frame_t *rf, int x0, int y0, int w, int h, float *rgba,
                render_stats_t *stats)
{
    const scene_t *s = &rf->s;
    if (x0 < 0 || y0 < 0 || w <= 0 || h <= 0 || x0 > s->width - w || y0 > s->height - h) return -1;
    render_stats_t st = {0};
    scratch_t sc = {0};
    /* The list searches can return at most every particle. */
    sc.cap = rf->has_gas ? rf->ps->n : 0;
    sc.hits = sc.cap ? xmalloc(sc.cap * sizeof *sc.hits) : NULL;
    sc.lhits = sc.cap && rf->analytic ? xmalloc(sc.cap * sizeof *sc.lhits) : NULL;
    for (int y = y0; y < y0 + h; y++) {
        for (int x = x0; x < x0 + w; x++) {
            rng_t pr;
            rng_init(&pr, s->seed, (uint64_t)rf->frame,
                     (uint64_t)y * (uint64_t)s->width + (uint64_t)x, UINT64_MAX);
            uint64_t perm_key = rng_u64(&pr);
            vec3_t sum = v3(0, 0, 0);
            for (int i = 0; i < s->spp; i++) sum = v3_add(sum, s_sample(rf, &sc, x, y, i, perm_key, &st));
            float *px = rgba + 4 * ((size_t)(y - y0) * (size_t)w + (size_t)(x - x0));
            px[0] = (float)(sum.x / s->spp);
            px[1] = (float)(sum.y / s->spp);
            px[2] = (float)(sum.z / s->spp);
            px[3] = 1.0f;
        }
    }
    free(sc.hits);
    free(sc.lhits);
    if (stats) render_stats_add(stats, &st);
    return 0;
}

int render_frame_tiled(const render_frame_t *rf, int tile, float *rgba, render_stats_t *stats,
                       void (*progress)(void *ctx, double fraction), void *ctx)
{
    const scene_t *s = &rf->s;
    int n = tiles_count(s->width, s->height, tile);
    if (n <= 0) return -1;
    /* No tile is larger than the image, however large `tile` is. */
    size_t tw = (size_t)(tile < s->width ? tile : s->width);
    size_t th = (size_t)(tile < s->height ? tile : s->height);
    float *buf = xmalloc(tw * th * 4 * sizeof(float));
    for (int i = 0; i < n; i++) {
        tile_rect_t r = tiles_rect(s->width, s->height, tile, i);
        render_tile(rf, r.x0, r.y0, r.w, r.h, buf, stats);
        tiles_blit(rgba, s->width, buf, r);
        if (progress) progress(ctx, (double)(i + 1) / n);
    }
    free(buf);
    return 0;
}

void render_stats_add(render_stats_t *into, const render_stats_t *s)
{
    into->samples += s->samples;
    into->gas_rays += s->gas_rays;
    into->knn_queries += s->knn_queries;
    into->capsule_queries += s->capsule_queries;
    into->march_steps += s->march_steps;
}
