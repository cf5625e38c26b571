/* render.c: the spacetime integrator (the paper's sections 4 and 5): camera samples with their
 * times, the march of eq. 1 through the 4D particle map, eq. 2's light and shadow searches, and
 * the tile loop. The static scene (worker/geom.c) is traced in 3D; spacetime work happens only
 * for rays that enter the gas's bounds. Every formula of the method (the paper's equations, the
 * kernel integrals, the time weights, the transmittance) is in worker/gas.c; this file does the
 * searches' geometry and the bookkeeping. */
#include "worker/render.h"
#include "worker/gas.h"
#include "worker/geom.h"
#include "worker/kdtree.h"
#include "worker/meshes.h"
#include "common/par.h"
#include "common/passes.h"
#include "common/rng.h"
#include "common/sobol.h"
#include "common/tiles.h"
#include "common/vec.h"
#include "common/xalloc.h"
#include <assert.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Particles farther than this many kernel widths (1/sqrt(k2)) from a point contribute less than
 * exp(-9) to eq. 4 or to the analytic integral, so the eye search reaches at least that far. */
#define KERNEL_REACH 3.0
/* At most this many march points per ray: a very wide kernel (tiny k2) makes the gas bounds
 * huge, and the step then grows with the ray's length instead of stalling the render. */
#define MAX_MARCH_STEPS 2048
/* A time step with at most this many particles is searched by a plain scan of its points (the
 * same per-point tests as the kd-tree's, so the same hits): for a small cloud a scan beats the
 * tree's descent. Larger steps use the tree. */
#define SCAN_MAX 2048
/* Slack, in world units, for the float rounding of positions and projections when the eye
 * list's window stands in for a kNN search (s_window_knn); the frame adds cand_slack, which
 * grows with the coordinates' magnitude (render_frame_t.win_eps). */
#define WIN_EPS 1e-4

/* The scans below work in blocks of this many points, a loop the compiler turns into vector
 * code; the step arrays and the scratch carry this much padding past their ends. */
#define BLOCK 8

/* One time step's particles, gathered into flat arrays in step order. */
typedef struct {
    size_t off, n;              /* positions [off, off + n) of the frame's step arrays */
    double lo[3], hi[3];        /* the step's bounds, widened by search_r (empty: lo > hi) */
} s_step;

/* One light's depth grid over one step's bounds: nodes lo + h (i, j, k), filled on first use.
 * A node's value is a pure function of its position, so whichever thread fills it first
 * stores the same bits; the atomics only make the sharing well defined. */
typedef struct {
    double lo[3], h, inv_h;
    int n[3];
    _Atomic uint32_t *v;        /* float bits of each node's depth; S_UNSET until computed */
} s_lgrid;
#define S_UNSET 0xFFFFFFFFu     /* a NaN pattern: never a depth */

struct render_frame {
    scene_t s;
    const pset_t *ps;
    kdtree_t *kd;
    int frame;
    int has_gas, analytic, light_cache, knn_cutoff;
    passes_t pl;                /* the pixel's channels: beauty and the extra layers */
    const meshes_t *ms;         /* the job's meshes (render_frame_use_meshes), or NULL */
    int want_gas;               /* the gas layer is accumulated (image.passes has gas) */
    size_t scan_max;            /* steps of at most this many points are scanned (SCAN_MAX) */
    double cand_slack;          /* 4 x 2^-24 x the largest |coordinate| of the eye and the gas */
    double win_eps;             /* WIN_EPS + cand_slack */
    float knn_cut2;             /* knn_cutoff's squared radius, as s_window_knn's last pass has it */
    int brute_knn;              /* test-only: eq. 4's neighbours by a scan of the whole step */
    int blocks;                 /* scanned eye searches go through the block's candidates */
    int nlights;                /* the lights that are on, first nlights of lights */
    scene_light_t lights[SCENE_MAX_LIGHTS];
    geom_camera_t cam;
    double glo[3], ghi[3];      /* gas bounds, widened by search_r */
    double search_r;            /* radius of the eye-side list search */
    double march_h;             /* step inside the gas near particles */
    double depth_per_hit;       /* eq. 3: (rp/R)^2 */
    vec3_t gas_ambient;         /* gas.ambient x the mean sky colour */
    double min_depth;           /* optical depth past which the march stops */
    int gx0, gy0, gx1, gy1;     /* screen rectangle that can see the gas, [gx0,gx1) x [gy0,gy1) */
    int adaptive;               /* render.target_error > 0: s_adaptive_block samples in rounds */
    double tau2;                /* adaptive: a block's statistic at which it stops (s_plan) */
    double plan_spp;            /* adaptive: the samples per pixel s_plan predicts */
    /* adaptive: the plan's pilot blocks (s_plan), nx a band of `rows` rows, the row offset of
     * each band; a tile takes a block that `keep`s its final state from here rather than
     * render it again. NULL when the plan kept none. */
    struct s_pilot *pilot;
    int pilot_rows, pilot_nx;
    uint32_t *pilot_off;
    /* The particles by time step: px/py/pz[pos], their index in ps (porig), and each step's
     * range; pos_of maps an index of ps to its position (UINT32_MAX if in no step). */
    int nsteps;
    double time_bounds[PSET_MAX_STEPS + 1];     /* gas_time_bounds of ps->nsteps */
    s_step step[PSET_MAX_STEPS];
    size_t max_step_n;
    float *px, *py, *pz;
    uint32_t *porig, *pos_of;
    /* For the block candidates of scanned steps (s_block_candidates), per position: w = the
     * point minus the eye, |w|^2, |w| + r and CAND_SLACK (1 + |w|), r the eye search's radius
     * as a float; the same every block, so computed once a frame. NULL when no step is scanned. */
    double *ewx, *ewy, *ewz, *eww, *ewr, *esl;
    /* The light cache (render.light_cache): per light and time step, a grid over the step's
     * bounds of the gas's optical depth towards the light; v is NULL when off. */
    s_lgrid lgrid[SCENE_MAX_LIGHTS][PSET_MAX_STEPS];
};

/* image.deep: a pixel's bins of the gas along its eye rays (common/passes.h), summed over its
 * samples, and the sample being marched. Bin b holds the distances [e0 + b w, e0 + (b + 1) w)
 * from the eye, the first and last bins also what lies before and after. */
typedef struct {
    int nb;
    double e0, inv_w;
    double L[SCENE_MAX_DEEP][3], T[SCENE_MAX_DEEP];
    float z0[SCENE_MAX_DEEP], z1[SCENE_MAX_DEEP];
    int nclear;                 /* samples that saw no gas: T = 1 in every bin */
    /* the sample: the transmittance at its last point in each bin (has: it has one) */
    double sT[SCENE_MAX_DEEP];
    int has[SCENE_MAX_DEEP], last;
} s_deep;

/* Per-thread scratch (in render_scratch_t), allocated when a frame needs more and never per ray.
 * The eye ray's sorted hits stay live during its march, so the light-side list searches need a
 * buffer of their own. */
typedef struct {
    kdtree_hit_t *hits;         /* the eye ray's search, idx = position in the step arrays */
    kdtree_hit_t *lhits;        /* light-side and shadow searches */
    float *hx, *hy, *hz;        /* the eye hits' points, in order of projection */
    uint32_t *hid;              /* their index in ps (ties of eq. 4 break on it, as the tree's) */
    double *hc, *ha, *he0;      /* analytic: 1/2 exp(-k2 h^2), sqrt(k2) s, erf(-sqrt(k2) s) */
    float *fs, *fd;             /* a block scan's projections and squared distances */
    uint64_t *fkey;             /* the window kNN's packed keys (s_knn_key) */
    size_t cap;
    /* The pixel block's eye candidates (s_block_candidates): per scanned step, the points
     * that can lie within search_r of any eye ray of the block, in step order, packed for
     * the block scans; cvalid[j] once built for the current block. */
    float *cx, *cy, *cz;        /* nsteps x ccap */
    uint32_t *cpos;             /* their positions in the step arrays */
    size_t cn[PSET_MAX_STEPS];
    int cvalid[PSET_MAX_STEPS];
    size_t ccap;                /* room per step: the largest scanned step + BLOCK */
    double cslack;              /* the candidates' slack for coordinates far from the origin */
    s_deep *deep;               /* image.deep: the pixel's bins */
    vec3_t bdir;                /* the block's central eye direction */
    double bsin;                /* the sine of the widest angle from bdir to a ray of the block */
} s_scratch;

/* A sample's time, mapped to its stored step only when a ray of the sample reaches the gas, so
 * that samples which never meet the gas pay nothing for time. */
typedef struct {
    double u;           /* the sample's time stratum in [0, 1) */
    int j;              /* the step, once ready */
    int ready;
} s_time;

static int s_step_of(const render_frame_t *rf, s_time *tm)
{
    if (!tm->ready) {
        tm->j = gas_time_step(tm->u, rf->time_bounds, rf->ps->nsteps);
        tm->ready = 1;
    }
    return tm->j;
}

static void s_to_f3(vec3_t v, float f[3])
{
    f[0] = (float)v.x;
    f[1] = (float)v.y;
    f[2] = (float)v.z;
}

/* Slab test of the ray against the box [glo, ghi]; [*t0, *t1] is the overlap with [0, tmax]. */
static int s_box_interval(const double *glo, const double *ghi, vec3_t o, vec3_t d, double tmax,
                          double *t0, double *t1)
{
    double lo = 0, hi = tmax;
    double oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z};
    for (int a = 0; a < 3; a++) {
        if (fabs(dd[a]) < 1e-15) {
            if (oo[a] < glo[a] || oo[a] > ghi[a]) return 0;
            continue;
        }
        double inv = 1.0 / dd[a];
        double ta = (glo[a] - oo[a]) * inv, tb = (ghi[a] - oo[a]) * inv;
        if (ta > tb) { double x = ta; ta = tb; tb = x; }
        if (ta > lo) lo = ta;
        if (tb < hi) hi = tb;
        if (lo > hi) return 0;
    }
    *t0 = lo;
    *t1 = hi;
    return hi > lo;
}

/* The ray's overlap with step j's bounds: no particle of the step is within reach outside it. */
static int s_gas_interval(const render_frame_t *rf, int j, vec3_t o, vec3_t d, double tmax,
                          double *t0, double *t1)
{
    return rf->step[j].n > 0 && s_box_interval(rf->step[j].lo, rf->step[j].hi, o, d, tmax, t0, t1);
}

/* ---- Searches within one time step ------------------------------------------------------- */

/* The scans are compiled for x86-64-v4 (AVX-512), AVX2 and the baseline, and the loader picks
 * one (GCC's target_clones): wider lanes, the same IEEE single-precision operations, so the same
 * bits on any. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define S_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#define S_FLATTEN __attribute__((flatten))
#else
#define S_CLONES
#define S_FLATTEN
#endif

/* Squared distances from q to points [0, n) of x, y, z into d2, as kdtree_dist2 computes them
 * (so bit for bit the tree's). Reads and writes up to BLOCK - 1 entries past n. */
S_CLONES static void s_dist2_scan(const float *restrict x, const float *restrict y, const float *restrict z,
                         size_t n, const float q[3], float *restrict d2)
{
    const float q0 = q[0], q1 = q[1], q2 = q[2];
    for (size_t b = 0; b < n; b += BLOCK) {
        for (int k = 0; k < BLOCK; k++) {
            float d0 = x[b + k] - q0, d1 = y[b + k] - q1, e2 = z[b + k] - q2;
            d2[b + k] = d0 * d0 + d1 * d1 + e2 * e2;
        }
    }
}

/* Projections s and squared distances to the segment a + [0, len] dir of points [0, n), as
 * kdtree_seg_dist2 computes them. Reads and writes up to BLOCK - 1 entries past n. */
S_CLONES static void s_seg_scan(const float *restrict x, const float *restrict y, const float *restrict z,
                       size_t n, const float a[3], const float dir[3], float len,
                       float *restrict so, float *restrict d2)
{
    const float a0 = a[0], a1 = a[1], a2 = a[2], u0 = dir[0], u1 = dir[1], u2 = dir[2];
    for (size_t b = 0; b < n; b += BLOCK) {
        for (int k = 0; k < BLOCK; k++) {
            float w0 = x[b + k] - a0, w1 = y[b + k] - a1, w2 = z[b + k] - a2;
            float sv = w0 * u0 + w1 * u1 + w2 * u2;
            float c = sv < 0.0f ? 0.0f : (sv > len ? len : sv);
            float d0 = w0 - c * u0, d1 = w1 - c * u1, e2 = w2 - c * u2;
            so[b + k] = sv;
            d2[b + k] = d0 * d0 + d1 * d1 + e2 * e2;
        }
    }
}

/* The hits among points [0, n) of x, y, z (scanned by s_seg_scan into fs, fd): within r2 of
 * the segment a + [0, len] dir, and with cylinder only those projecting onto [0, len]. A hit's
 * idx is pos[i], or first + i when pos is NULL. Branch-free: each entry is written either way
 * and kept when it is a hit, so out needs room for n. */
static size_t s_scan_hits(const float *x, const float *y, const float *z, const uint32_t *pos,
                          uint32_t first, size_t n, const float a[3], const float dir[3], float len,
                          float r2, int cylinder, kdtree_hit_t *out, float *fs, float *fd)
{
    s_seg_scan(x, y, z, n, a, dir, len, fs, fd);
    size_t m = 0;
    for (size_t i = 0; i < n; i++) {
        out[m].idx = pos ? pos[i] : first + (uint32_t)i;
        out[m].s = fs[i];
        out[m].d2 = fd[i];
        m += (fd[i] <= r2) & ((cylinder == 0) | ((fs[i] >= 0.0f) & (fs[i] <= len)));
    }
    return m;
}

/* The points of step j within r of the segment a-b (a capsule), with idx their position in the
 * step arrays; cylinder keeps only those projecting onto [0, |b - a|]. A scan of the step or
 * the kd-tree, whichever is cheaper; both compute kdtree_seg_dist2's values and keep
 * d2 <= r*r, so the hits are the same. fs, fd are scan scratch of the largest step + BLOCK.
 * Returns the number of hits (all of them fit: out holds the largest step). */
static size_t s_seg_list(const render_frame_t *rf, int j, const float a[3], const float b[3], float r,
                         int cylinder, kdtree_hit_t *out, float *fs, float *fd)
{
    const s_step *st = &rf->step[j];
    float dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    if (st->n <= rf->scan_max)
        return s_scan_hits(rf->px + st->off, rf->py + st->off, rf->pz + st->off, NULL,
                           (uint32_t)st->off, st->n, a, dir, len, r * r, cylinder, out, fs, fd);
    float tq = rf->ps->step_t[j];
    size_t n = kdtree_capsule_list(rf->kd, a, b, r, tq, tq, out, rf->max_step_n);
    if (n > rf->max_step_n) n = rf->max_step_n;     /* cannot happen: the hits are one step's */
    size_t m = 0;
    for (size_t i = 0; i < n; i++) {
        if (cylinder && (out[i].s < 0.0f || out[i].s > len)) continue;
        out[m] = out[i];
        out[m].idx = rf->pos_of[out[i].idx];
        m++;
    }
    return m;
}

/* Eq. 3's N: the number of points of step j in the cylinder of radius r around a-b, as
 * s_seg_list(..., cylinder = 1, ...) counts them; a scanned step is counted without a list. */
static size_t s_cylinder_count(const render_frame_t *rf, int j, const float a[3], const float b[3],
                               float r, kdtree_hit_t *buf, float *fs, float *fd)
{
    const s_step *st = &rf->step[j];
    if (st->n > rf->scan_max) return s_seg_list(rf, j, a, b, r, 1, buf, fs, fd);
    float r2 = r * r, dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    s_seg_scan(rf->px + st->off, rf->py + st->off, rf->pz + st->off, st->n, a, dir, len, fs, fd);
    size_t n = 0;
    for (size_t i = 0; i < st->n; i++) n += (fd[i] <= r2) & (fs[i] >= 0.0f) & (fs[i] <= len);
    return n;
}

/* The block's candidates in step j: every point p with
 *   dist(p, eye + [0, inf) bdir) <= r + (|p - eye| + r) bsin + slack,
 * a superset of the points within r of any eye ray whose direction is within the block's angle
 * of bdir (the nearest point q of such a ray to p is at most |p - eye| + r from the eye, and
 * q is within that distance x bsin of the central ray). The slack covers the float rounding of
 * the searches' own arithmetic: a part that grows with the distance from the eye, and cslack,
 * which grows with the coordinates' magnitude (the segment's ends are rounded to float, off by
 * up to 2^-24 of the largest coordinate per axis). */
#define CAND_SLACK 1e-3
static void s_block_candidates(const render_frame_t *rf, s_scratch *sc, int j, double r)
{
    const s_step *st = &rf->step[j];
    const vec3_t c = sc->bdir;
    size_t base = (size_t)j * sc->ccap, m = 0;
    for (size_t i = 0; i < st->n; i++) {
        size_t p = st->off + i;
        /* w, ww, wl + r and the slack from s_eye_geometry: what
         *   w = p - eye, ww = w.w, wl = sqrt(ww), lim = r + (wl + r) bsin + CAND_SLACK (1 + wl) + cslack
         * computes, in the same order. */
        double ww = rf->eww[p], along = rf->ewx[p] * c.x + rf->ewy[p] * c.y + rf->ewz[p] * c.z;
        double perp2 = along > 0 ? ww - along * along : ww;
        double lim = r + rf->ewr[p] * sc->bsin + rf->esl[p] + sc->cslack;
        if (perp2 <= lim * lim) {
            sc->cx[base + m] = rf->px[p];
            sc->cy[base + m] = rf->py[p];
            sc->cz[base + m] = rf->pz[p];
            sc->cpos[base + m] = (uint32_t)p;
            m++;
        }
    }
    sc->cn[j] = m;
    sc->cvalid[j] = 1;
}

/* The eye ray's capsule a-b of radius r in step j, as s_seg_list finds it (the same hits, in
 * the same order), from the block's candidates when the step is scanned. */
static size_t s_eye_list(const render_frame_t *rf, s_scratch *sc, int j, const float a[3],
                         const float b[3], float r, kdtree_hit_t *out)
{
    if (rf->step[j].n > rf->scan_max || !rf->blocks) return s_seg_list(rf, j, a, b, r, 0, out, sc->fs, sc->fd);
    if (!sc->cvalid[j]) s_block_candidates(rf, sc, j, r);
    size_t base = (size_t)j * sc->ccap;
    float dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    return s_scan_hits(sc->cx + base, sc->cy + base, sc->cz + base, sc->cpos + base, 0, sc->cn[j], a,
                       dir, len, r * r, 0, out, sc->fs, sc->fd);
}

/* Optical depth along the segment o + [0, len] d inside the gas in step j: eq. 3 over a
 * cylinder count, or the analytic kernel integral. Used for the light side and for shadows. */
static double s_segment_depth(const render_frame_t *rf, kdtree_hit_t *buf, float *fs, float *fd,
                              vec3_t o, vec3_t d, double len, int j, render_stats_t *st)
{
    float a[3], b[3];
    s_to_f3(o, a);
    s_to_f3(v3_madd(o, d, len), b);
    if (st) st->capsule_queries++;
    if (!rf->analytic) {
        size_t n = s_cylinder_count(rf, j, a, b, (float)rf->s.R, buf, fs, fd);
        return gas_eq3_depth((double)n, rf->s.rp, rf->s.R);
    }
    const s_step *sp = &rf->step[j];
    const float r = (float)rf->search_r;
    double sum;
    if (sp->n <= rf->scan_max) {
        /* A scanned step: only the hits' positions are kept (branch-free), and their integrals
         * are summed from the scan's arrays in scan order, which is s_seg_list's order: the
         * same sum, bit for bit, without a hit record per point. */
        float dir[3], flen, r2 = r * r;
        kdtree_segment_setup(a, b, dir, &flen);
        s_seg_scan(rf->px + sp->off, rf->py + sp->off, rf->pz + sp->off, sp->n, a, dir, flen, fs, fd);
        uint32_t *pos = &buf[0].idx, m = 0;     /* buf holds a hit per point: room to spare */
        _Static_assert(sizeof(kdtree_hit_t) >= sizeof(uint32_t), "one position per hit");
        for (size_t i = 0; i < sp->n; i++) {
            pos[m] = (uint32_t)i;
            m += fd[i] <= r2;
        }
        sum = gas_kernel_segment_sum(fs, fd, pos, m, len, rf->s.k2);
    } else {
        size_t n = s_seg_list(rf, j, a, b, r, 0, buf, fs, fd);
        for (size_t i = 0; i < n; i++) {
            fs[i] = buf[i].s;
            fd[i] = buf[i].d2;
        }
        sum = gas_kernel_segment_sum(fs, fd, NULL, n, len, rf->s.k2);
    }
    return gas_analytic_depth(sum, rf->s.k2, rf->s.rp);
}

/* The gas's transmittance from p along l towards a light at distance dl (eq. 2 via eq. 3 or the
 * analytic integral), in step j; static objects are not looked at. */
static double s_gas_transmittance(const render_frame_t *rf, kdtree_hit_t *buf, float *fs, float *fd,
                                  vec3_t p, vec3_t l, double dl, int j, render_stats_t *st)
{
    double g0, g1;
    if (!s_gas_interval(rf, j, p, l, dl, &g0, &g1)) return 1.0;
    return gas_transmittance(s_segment_depth(rf, buf, fs, fd, v3_madd(p, l, g0), l, g1 - g0, j, st));
}

/* The nearest static hit: the built-in objects (geom.c), then the meshes in front of it. */
static int s_trace(const render_frame_t *rf, vec3_t o, vec3_t d, double tmax, geom_hit_t *h)
{
    int hit = geom_trace(&rf->s, o, d, tmax, h);
    if (rf->ms && meshes_intersect(rf->ms, o, d, hit ? h->t : tmax, h)) hit = 1;
    return hit;
}

/* 1 if a static object, built-in or mesh (a holdout too: it casts shadows), lies on
 * o + (0, dist) d. */
static int s_occluded(const render_frame_t *rf, vec3_t o, vec3_t d, double dist)
{
    return geom_occluded(&rf->s, o, d, dist) || (rf->ms && meshes_occluded(rf->ms, o, d, dist));
}

/* Transmittance from p along l to the light at distance dl: 0 if a static object blocks it,
 * else the gas's (departure: eq. 2 only has the gas). */
static double s_light_transmittance(const render_frame_t *rf, s_scratch *sc, vec3_t p, vec3_t l,
                                    double dl, s_time *tm, render_stats_t *st)
{
    if (s_occluded(rf, p, l, dl)) return 0.0;
    double g0, g1;
    /* The frame's bounds first: a ray that misses them needs no time step. */
    if (!rf->has_gas || !s_box_interval(rf->glo, rf->ghi, p, l, dl, &g0, &g1)) return 1.0;
    return s_gas_transmittance(rf, sc->lhits, sc->fs, sc->fd, p, l, dl, s_step_of(rf, tm), st);
}

/* ---- Eq. 4: the k nearest neighbours of a march point ------------------------------------- */

/* The k nearest found so far, as keys (float bits of d2 << 32) | index in ps: for d2 >= 0 the
 * keys order as (d2, index), the order kdtree_knn breaks ties in, so every search keeps the
 * same set. The set is not kept sorted (eq. 4's sum does not depend on the order,
 * gas_eq4_density); worst is the entry with the largest key once the set is full. */
typedef struct {
    int n, k, worst;
    uint64_t key[GAS_MAX_K];
} s_knn;

static inline uint64_t s_knn_key(float d2, uint32_t id)
{
    uint32_t bits;
    memcpy(&bits, &d2, sizeof bits);
    return (uint64_t)bits << 32 | id;
}

static inline float s_knn_d2(uint64_t key)
{
    uint32_t bits = (uint32_t)(key >> 32);
    float f;
    memcpy(&f, &bits, sizeof f);
    return f;
}

static inline void s_knn_find_worst(s_knn *kn)
{
    int w = 0;
    uint64_t wk = kn->key[0];
    for (int i = 1; i < kn->n; i++) {
        int more = kn->key[i] > wk;
        w = more ? i : w;
        wk = more ? kn->key[i] : wk;
    }
    kn->worst = w;
}

/* Offers a point: kept while the set is not full, else in place of the worst if nearer. */
static inline void s_knn_offer(s_knn *kn, uint64_t key)
{
    if (kn->n < kn->k) {
        kn->key[kn->n++] = key;
        if (kn->n == kn->k) s_knn_find_worst(kn);
    } else if (key < kn->key[kn->worst]) {
        kn->key[kn->worst] = key;
        s_knn_find_worst(kn);
    }
}

/* Sets kn to the k nearest of the m packed keys ck (distinct, none of them LLONG_MAX), the set
 * that offering them one by one (s_knn_offer) keeps, for k <= S_KNN_LANES; eq. 4 sums the set
 * in fixed point, so the order of its keys does not matter. Offering branches on each key's
 * comparison with the worst so far, which a predictor guesses badly; here the keys go, without
 * a branch, into two sorted vectors of the 8 least so far, the even keys into one and the odd
 * into the other (two chains that do not wait on each other): each lane takes the least of its
 * own key and the larger of its left neighbour's and the new one. The 8 least of all are then
 * the lane-wise least of one vector and the other reversed (the first step of a bitonic merge);
 * for k < 8 the odd keys' vector is inserted into the even keys' one, and its first k kept.
 * Inlined into s_pixel_round's clones (flatten), so it runs on their vector registers. */
#define S_KNN_LANES 8
#define S_INLINE_KNN static inline __attribute__((always_inline))
typedef long long s_v4q __attribute__((vector_size(4 * sizeof(long long))));
S_INLINE_KNN void s_v4q_min(s_v4q *r, const s_v4q *a, const s_v4q *b)
{
    s_v4q m = *a < *b;
    *r = (*a & m) | (*b & ~m);
}

/* Inserts x into the sorted 8 least (lo: lanes 0-3, hi: 4-7), dropping the largest. */
S_INLINE_KNN void s_knn_insert(s_v4q *lo, s_v4q *hi, long long key)
{
    const s_v4q none = (s_v4q){0} + LLONG_MIN, x = (s_v4q){0} + key;
    s_v4q llo = __builtin_shufflevector(none, *lo, 0, 4, 5, 6);
    s_v4q lhi = __builtin_shufflevector(*lo, *hi, 3, 4, 5, 6);
    s_v4q mlo = llo > x, mhi = lhi > x;
    llo = (llo & mlo) | (x & ~mlo);             /* max(left, x) */
    lhi = (lhi & mhi) | (x & ~mhi);
    s_v4q_min(lo, lo, &llo);                    /* min(lane, max(left, x)) */
    s_v4q_min(hi, hi, &lhi);
}

static void s_knn_least(s_knn *kn, const uint64_t *ck, size_t m)
{
    /* keys have the float bits of a d2 >= 0 on top: below 2^63, so signed order is theirs */
    s_v4q alo = (s_v4q){0} + LLONG_MAX, ahi = alo, blo = alo, bhi = alo;
    size_t i = 0;
    for (; i + 2 <= m; i += 2) {
        s_knn_insert(&alo, &ahi, (long long)ck[i]);
        s_knn_insert(&blo, &bhi, (long long)ck[i + 1]);
    }
    if (i < m) s_knn_insert(&alo, &ahi, (long long)ck[i]);
    int n = m < (size_t)kn->k ? (int)m : kn->k;
    if (kn->k == S_KNN_LANES) {
        /* the 8 least of both: lane j of a against lane 7 - j of b */
        s_v4q rhi = __builtin_shufflevector(blo, blo, 3, 2, 1, 0), rlo = __builtin_shufflevector(bhi, bhi, 3, 2, 1, 0);
        s_v4q_min(&alo, &alo, &rlo);
        s_v4q_min(&ahi, &ahi, &rhi);
        /* fewer than 8 keys leave lanes at LLONG_MAX, which are not kept (worst is then
         * not used: the set is not full) */
        int w = 0, worst = 0;
        long long wk = LLONG_MIN;
        for (int l = 0; l < S_KNN_LANES; l++) {
            long long v = l < 4 ? alo[l] : ahi[l - 4];
            kn->key[w] = (uint64_t)v;
            worst = v > wk ? w : worst;
            wk = v > wk ? v : wk;
            w += v != LLONG_MAX;
        }
        kn->n = w;
        kn->worst = worst;
        return;
    }
    for (int l = 0; l < S_KNN_LANES; l++) {
        long long v = l < 4 ? blo[l] : bhi[l - 4];
        if (v != LLONG_MAX) s_knn_insert(&alo, &ahi, v);
    }
    for (int l = 0; l < n; l++) kn->key[l] = (uint64_t)(l < 4 ? alo[l] : ahi[l - 4]);
    kn->n = n;
    kn->worst = n > 0 ? n - 1 : 0;
}

/* The exact k nearest of q in step j, by a scan of the step or the kd-tree. fd is scan scratch
 * of the largest step + BLOCK. */
/* The k nearest of step j to q by a scan of all its points (fd: scratch of the step + BLOCK). */
static void s_scan_knn(const render_frame_t *rf, const float q[3], int j, s_knn *kn, float *fd)
{
    const s_step *st = &rf->step[j];
    kn->n = 0;
    s_dist2_scan(rf->px + st->off, rf->py + st->off, rf->pz + st->off, st->n, q, fd);
    for (size_t i = 0; i < st->n; i++) s_knn_offer(kn, s_knn_key(fd[i], rf->porig[st->off + i]));
}

static void s_full_knn(const render_frame_t *rf, const float q[3], int j, s_knn *kn, float *fd)
{
    const s_step *st = &rf->step[j];
    if (st->n <= rf->scan_max) {
        s_scan_knn(rf, q, j, kn, fd);
        return;
    }
    float tq = rf->ps->step_t[j], d2[GAS_MAX_K];
    uint32_t idx[GAS_MAX_K];
    kn->n = kdtree_knn(rf->kd, q, tq, tq, kn->k, idx, d2);
    for (int i = 0; i < kn->n; i++) kn->key[i] = s_knn_key(d2[i], idx[i]);
    kn->worst = kn->n > 0 ? kn->n - 1 : 0;  /* the tree's list is sorted */
}

/* Test-only (render_frame_set_search's BRUTE): eq. 4's neighbours without the eye list, by a
 * scan of the whole step, with knn_cutoff's radius applied to the result; the window search
 * must find exactly these. */
static void s_brute_knn(const render_frame_t *rf, const float q[3], int j, s_knn *kn, float *fd)
{
    s_scan_knn(rf, q, j, kn, fd);
    if (!rf->knn_cutoff || !(rf->knn_cut2 > 0)) return;
    int w = 0;
    for (int i = 0; i < kn->n; i++) {
        kn->key[w] = kn->key[i];
        w += s_knn_d2(kn->key[i]) <= rf->knn_cut2;
    }
    kn->n = w;
    if (kn->n == kn->k) s_knn_find_worst(kn);
}

/* The first index in [lo, n) of the hits (sorted by s) with s >= v (past = 0) or s > v
 * (past = 1), else n: a binary search. */
static size_t s_first_after(const kdtree_hit_t *h, size_t lo, size_t n, double v, int past)
{
    size_t hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (past ? h[mid].s <= v : h[mid].s < v) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* The k nearest of march point q at t from the eye list alone, when that is provably exact:
 * every point within rs of q lies within rs of the ray (so in the list, whose radius exceeds
 * rs) and projects within rs of t (so in the window scanned). If k of them lie within rs, they
 * are the k nearest. rs is the previous point's k-th distance plus the distance moved, which
 * holds k points by the triangle inequality; the whole list radius is tried next. Returns 1
 * if the list sufficed; else the caller searches the whole step. With render.knn_cutoff the
 * second pass is the answer: the (up to k) nearest within the list radius. tau (or -1) is a
 * guess at the k-th distance that narrows what is offered. */
static int s_window_knn(const render_frame_t *rf, s_scratch *sc, size_t lo, size_t n,
                        const kdtree_hit_t *h, const float q[3], double t, double rs, double tau,
                        s_knn *kn)
{
    const double eps = rf->win_eps, cap = rf->search_r - 2 * eps;
    if (!(cap > eps)) return 0;         /* coordinates too large for the window to be exact */
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1) {
            if (rs >= cap) return rf->knn_cutoff;
            rs = cap;
        } else if (!(rs < cap)) {
            rs = cap;
        }
        kn->n = 0;
        double w0 = t - rs - eps, w1 = t + rs + eps, acc = rs - eps;
        float acc2 = (float)(acc * acc);
        size_t i0 = s_first_after(h, lo, n, w0, 0), i1 = s_first_after(h, i0, n, w1, 1);
        s_dist2_scan(sc->hx + i0, sc->hy + i0, sc->hz + i0, i1 - i0, q, sc->fd);
        /* The points within acc, packed as keys without a branch per point. */
        uint64_t *ck = sc->fkey;
        size_t m = 0;
        for (size_t i = i0; i < i1; i++) {
            float d2 = sc->fd[i - i0];
            ck[m] = s_knn_key(d2, sc->hid[i]);
            m += d2 <= acc2;
        }
        if (pass == 0 && m < (size_t)kn->k && rs < cap) continue;  /* too few: widen */
        /* A guess tau (< acc) at the k-th distance: if k packed points lie within it, the k
         * nearest are among them (every point within tau is packed), and only they are offered. */
        float tau2 = (float)(tau * tau);
        if (m > (size_t)kn->k && tau > 0 && tau2 < acc2) {
            uint64_t lim = s_knn_key(tau2, UINT32_MAX);
            size_t c = 0;
            for (size_t i = 0; i < m; i++) c += ck[i] <= lim;
            if (c >= (size_t)kn->k) {
                size_t w = 0;
                for (size_t i = 0; i < m; i++) {
                    ck[w] = ck[i];
                    w += ck[i] <= lim;
                }
                m = w;
            }
        }
        if (kn->k <= S_KNN_LANES) {
            s_knn_least(kn, ck, m);
        } else {
            for (size_t i = 0; i < m; i++) s_knn_offer(kn, ck[i]);
        }
        if (kn->n == kn->k) return 1;
    }
    return rf->knn_cutoff;
}

/* ---- Eq. 1 along an eye ray --------------------------------------------------------------- */

static inline int s_hit_before(const kdtree_hit_t *x, const kdtree_hit_t *y)
{
    return x->s < y->s || (x->s == y->s && x->idx < y->idx);
}

/* s as an unsigned key in the same order (-0 is taken as +0, which compares equal to it). */
static inline uint32_t s_hit_key(float s)
{
    float f = s + 0.0f;
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u >> 31 ? ~u : u | 0x80000000u;
}

/* Sorts the hits by (s, idx): insertion sort for short lists and for nearly sorted ones (a
 * scan of a step, whose points are in order of distance from the eye: an eye ray's hits then
 * come almost in order of projection), else a stable radix sort of s's bits through tmp (room
 * for n), four passes of a byte (a pass whose byte is the same for every hit is skipped), and
 * runs of equal s put in idx order. The order is a total one, so any method gives the same
 * list; the radix sort replaced a merge sort whose unpredictable compares were 70 % of
 * render_tile's own time at 600k particles. */
static void s_sort_hits(kdtree_hit_t *h, size_t n, kdtree_hit_t *tmp, int nearly_sorted)
{
    if (n <= 24 || nearly_sorted) {
        for (size_t i = 1; i < n; i++) {
            kdtree_hit_t x = h[i];
            size_t k = i;
            while (k > 0 && s_hit_before(&x, &h[k - 1])) {
                h[k] = h[k - 1];
                k--;
            }
            h[k] = x;
        }
        return;
    }
    size_t cnt[4][256];
    memset(cnt, 0, sizeof cnt);
    for (size_t i = 0; i < n; i++) {
        uint32_t k = s_hit_key(h[i].s);
        for (int b = 0; b < 4; b++) cnt[b][k >> (8 * b) & 0xff]++;
    }
    kdtree_hit_t *src = h, *dst = tmp;
    for (int b = 0; b < 4; b++) {
        size_t *c = cnt[b], sum = 0;
        if (c[s_hit_key(src[0].s) >> (8 * b) & 0xff] == n) continue;
        for (int v = 0; v < 256; v++) {
            size_t x = c[v];
            c[v] = sum;
            sum += x;
        }
        for (size_t i = 0; i < n; i++) dst[c[s_hit_key(src[i].s) >> (8 * b) & 0xff]++] = src[i];
        kdtree_hit_t *x = src;
        src = dst;
        dst = x;
    }
    if (src != h) memcpy(h, src, n * sizeof *h);
    for (size_t i = 1; i < n; i++) {
        if (!(h[i].s == h[i - 1].s)) continue;
        kdtree_hit_t x = h[i];
        size_t k = i;
        while (k > 0 && s_hit_before(&x, &h[k - 1])) {
            h[k] = h[k - 1];
            k--;
        }
        h[k] = x;
    }
}

/* ---- The light cache: a depth grid per light and step ------------------------------------ */

/* The exact depth at node (x, y, z) of light li's grid for step j, computing it on first use. */
static float s_lgrid_node(const render_frame_t *rf, s_scratch *sc, int li, int j, int x, int y, int z)
{
    const s_lgrid *g = &rf->lgrid[li][j];
    _Atomic uint32_t *slot = &g->v[((size_t)z * g->n[1] + y) * g->n[0] + x];
    uint32_t bits = atomic_load_explicit(slot, memory_order_relaxed);
    float f;
    if (bits == S_UNSET) {
        vec3_t P = v3(g->lo[0] + x * g->h, g->lo[1] + y * g->h, g->lo[2] + z * g->h), l;
        double dl, g0, g1, D = 0;
        if (geom_light_dir(rf->lights[li].pos, P, &l, &dl) && s_gas_interval(rf, j, P, l, dl, &g0, &g1))
            D = s_segment_depth(rf, sc->lhits, sc->fs, sc->fd, v3_madd(P, l, g0), l, g1 - g0, j, NULL);
        f = (float)D;
        memcpy(&bits, &f, sizeof bits);
        atomic_store_explicit(slot, bits, memory_order_relaxed);
        return f;
    }
    memcpy(&f, &bits, sizeof f);
    return f;
}

/* The depth towards light li at P (inside step j's bounds), trilinear in the grid. */
static double s_lgrid_depth(const render_frame_t *rf, s_scratch *sc, int li, int j, vec3_t P)
{
    const s_lgrid *g = &rf->lgrid[li][j];
    double c[3] = {P.x, P.y, P.z}, f[3];
    int i0[3];
    for (int a = 0; a < 3; a++) {
        double u = (c[a] - g->lo[a]) * g->inv_h;
        int i = u > 0 ? (int)u : 0;
        if (i > g->n[a] - 2) i = g->n[a] - 2;
        double fr = u - i;
        f[a] = fr < 0 ? 0 : (fr > 1 ? 1 : fr);
        i0[a] = i;
    }
    /* The 8 corners in the order x fastest; a node is read (and filled) only where its weight
     * is positive. */
    const double wx[2] = {1 - f[0], f[0]}, wy[2] = {1 - f[1], f[1]}, wz[2] = {1 - f[2], f[2]};
    const size_t sy = (size_t)g->n[0], sz = sy * (size_t)g->n[1];
    const size_t base = (size_t)i0[2] * sz + (size_t)i0[1] * sy + (size_t)i0[0];
    double D = 0;
    for (int k = 0; k < 8; k++) {
        int dx = k & 1, dy = (k >> 1) & 1, dz = k >> 2;
        double wgt = wx[dx] * wy[dy] * wz[dz];
        if (!(wgt > 0)) continue;
        uint32_t bits = atomic_load_explicit(&g->v[base + dz * sz + dy * sy + dx], memory_order_relaxed);
        float v;
        if (bits == S_UNSET) v = s_lgrid_node(rf, sc, li, j, i0[0] + dx, i0[1] + dy, i0[2] + dz);
        else memcpy(&v, &bits, sizeof v);
        D += wgt * v;
    }
    return D;
}

/* The light that reaches march point P, scattered towards the eye before the albedo: the
 * ambient term and, for each light, eq. 1's lit term with eq. 2's transmittance, either
 * searched (exact) or interpolated trilinearly in the light cache's depth grid. */
static vec3_t s_inscatter(const render_frame_t *rf, s_scratch *sc, vec3_t P, vec3_t d,
                          s_time *tm, render_stats_t *st)
{
    /* Departure: a constant sky term besides eq. 1's lights, so that the unlit side of the
     * smoke is not black. */
    vec3_t in = rf->gas_ambient;
    for (int i = 0; i < rf->nlights; i++) {
        const scene_light_t *lt = &rf->lights[i];
        vec3_t l;
        double dl, Tl;
        if (!geom_light_dir(lt->pos, P, &l, &dl)) continue;
        if (rf->light_cache) {
            /* Shortcut: the optical depth towards the light interpolated trilinearly in the
             * step's depth grid; static occlusion is still traced at P itself. */
            if (s_occluded(rf, P, l, dl)) continue;
            Tl = gas_transmittance(s_lgrid_depth(rf, sc, i, s_step_of(rf, tm), P));
        } else {
            Tl = s_light_transmittance(rf, sc, P, l, dl, tm, st);
        }
        if (Tl > 0)
            in = v3_madd(in, lt->color,
                         gas_eq1_lit(lt->intensity, Tl, gas_falloff(dl, rf->march_h), v3_dot(l, d), rf->s.g));
    }
    return in;
}

static int s_deep_bin(const s_deep *dp, double z)
{
    double b = floor((z - dp->e0) * dp->inv_w);
    return b < 0 ? 0 : b >= dp->nb ? dp->nb - 1 : (int)b;
}

/* A march point at distance z with transmittance T from the eye adds dl, as it reaches the eye. */
static void s_deep_point(s_deep *dp, double z, vec3_t dl, double T)
{
    int b = s_deep_bin(dp, z);
    dp->L[b][0] += dl.x;
    dp->L[b][1] += dl.y;
    dp->L[b][2] += dl.z;
    dp->sT[b] = T;
    dp->has[b] = 1;
    if (b > dp->last) dp->last = b;
    if ((float)z < dp->z0[b]) dp->z0[b] = (float)z;
    if ((float)z > dp->z1[b]) dp->z1[b] = (float)z;
}

/* The end of a sample that marched the gas from distance g0 with transmittance T through it all:
 * each bin gets the transmittance at its far end (the last point's, carried on through bins
 * without points), and the whole's from the last bin with a point on, so that the bins' last T
 * is the sample's. A sample with no point puts its drop at g0. */
static void s_deep_end(s_deep *dp, double g0, double T)
{
    if (dp->last < 0) {
        int b = s_deep_bin(dp, g0);
        dp->has[b] = 1;
        dp->sT[b] = T;
        dp->last = b;
        if ((float)g0 < dp->z0[b]) dp->z0[b] = (float)g0;
        if ((float)g0 > dp->z1[b]) dp->z1[b] = (float)g0;
    }
    double run = 1;
    for (int b = 0; b < dp->nb; b++) {
        if (dp->has[b] && dp->sT[b] < run) run = dp->sT[b];
        if (b >= dp->last && T < run) run = T;
        dp->T[b] += run;
        dp->has[b] = 0;
    }
    dp->last = -1;
}

/* Eq. 1 along o + [g0, g1] d in the sample's time step, by an adaptive jittered march: the step
 * is march_h where particles are within reach of the ray, and whole empty stretches are
 * skipped. The eye-side optical depth comes from one list search of the ray, sorted by
 * projection: eq. 3 counts the hits in the cylinder up to P; the analytic mode sums each hit's
 * kernel integral from the ray's start to P in closed form (one erf per hit within reach of P).
 * Returns the in-scattered radiance and the transmittance through the whole interval. */
static vec3_t s_march(const render_frame_t *rf, s_scratch *sc, vec3_t o, vec3_t d, double g0, double g1,
                      s_time *tm, double jitter, double *T_out, s_deep *dp, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    vec3_t A = v3_madd(o, d, g0);
    double len = g1 - g0;
    int j = s_step_of(rf, tm);
    float a[3], b[3];
    s_to_f3(A, a);
    s_to_f3(v3_madd(o, d, g1), b);
    st->capsule_queries++;
    kdtree_hit_t *h = sc->hits;
    size_t n = s_eye_list(rf, sc, j, a, b, (float)rf->search_r, h);
    s_sort_hits(h, n, sc->lhits, rf->step[j].n <= rf->scan_max);

    const double sk = sqrt(s->k2), reach = rf->search_r;
    const float R2 = (float)s->R * (float)s->R;
    double total = 0;                   /* the optical depth through the whole interval */
    for (size_t i = 0; i < n; i++) {
        uint32_t p = h[i].idx;
        sc->hx[i] = rf->px[p];
        sc->hy[i] = rf->py[p];
        sc->hz[i] = rf->pz[p];
        sc->hid[i] = rf->porig[p];
        if (rf->analytic) {
            sc->hc[i] = h[i].d2;        /* made the pieces below */
            sc->ha[i] = h[i].s;
        } else if (h[i].d2 <= R2 && h[i].s >= 0 && h[i].s <= len) {
            total += 1.0;
        }
    }
    /* gas_kernel_line_integral in pieces (gas.h): per hit the amplitude and the term of the
     * ray's start, per march point erf at P. */
    if (rf->analytic) gas_kernel_pieces(sc->hc, sc->ha, sc->he0, n, len, s->k2);
    total *= rf->depth_per_hit;         /* eq. 3; the analytic total is taken after the march */

    vec3_t L = v3(0, 0, 0);
    double step = rf->march_h;
    if (len > step * MAX_MARCH_STEPS) step = len / MAX_MARCH_STEPS;
    double t = jitter * step;
    size_t ahead = 0;                   /* first hit whose reach is not yet behind t */
    size_t counted = 0;                 /* eq. 3: first hit not yet counted */
    size_t end = 0;                     /* analytic: first hit beyond reach ahead of t */
    double passed = 0, count = 0;       /* analytic: integrals of hits left behind; eq. 3: count */
    double knn_r = -1, knn_t = 0;       /* the last point's k-th distance (-1: none) and its t */
    const double min_depth = rf->min_depth;
    int stopped = 0;
    s_knn kn;                           /* its keys are written before they are read */
    kn.k = s->k;
    kn.n = kn.worst = 0;
    while (t < len) {
        while (ahead < n && h[ahead].s < t - reach) {
            if (rf->analytic) passed += gas_kernel_passed(sc->hc[ahead], sc->he0[ahead]);
            ahead++;
        }
        if (ahead == n) break;          /* nothing within reach of the rest of the ray */
        if (h[ahead].s - reach > t) {   /* skip the empty stretch, staying on the jittered grid */
            t += step * ceil((h[ahead].s - reach - t) / step);
            continue;                   /* t moved: re-check what is behind and the end */
        }
        double depth = 0;
        if (!rf->analytic) {
            /* The cylinder of eq. 3: within R of the ray and projecting after its start. */
            while (counted < n && h[counted].s <= t) {
                if (h[counted].d2 <= R2 && h[counted].s >= 0) count += 1.0;
                counted++;
            }
            depth = count * rf->depth_per_hit;
            /* Early termination. Departure: a bias, not a shortcut of eq. 1: what lies beyond
             * (gas and background) is dropped, at most min_transmittance of it, never added. */
            if (depth > min_depth) {
                stopped = 1;
                break;
            }
        }
        st->march_steps++;
        st->knn_queries++;
        vec3_t P = v3_madd(A, d, t);
        float q[3];
        s_to_f3(P, q);
        double rs = knn_r >= 0 ? knn_r + (t - knn_t) + 2 * rf->win_eps : reach;
        /* The k-th distance moves by at most the step; half of it is the guess. */
        double tau = knn_r >= 0 ? knn_r + 0.5 * (t - knn_t) : -1;
        if (rf->brute_knn) s_brute_knn(rf, q, j, &kn, sc->fd);
        else if (!s_window_knn(rf, sc, ahead, n, h, q, t, rs, tau, &kn)) s_full_knn(rf, q, j, &kn, sc->fd);
        float kd2[GAS_MAX_K];
        for (int i = 0; i < kn.n; i++) kd2[i] = s_knn_d2(kn.key[i]);
        if (kn.n == kn.k) {
            knn_r = sqrt((double)s_knn_d2(kn.key[kn.worst]));
            knn_t = t;
        } else {
            knn_r = -1;
        }
        /* Eq. 4 divides by the neighbours asked for; with the cut-off, those beyond the list
         * radius add nothing (less than exp(-9) each). */
        int nk = (size_t)kn.k < rf->step[j].n ? kn.k : (int)rf->step[j].n;
        double rho = gas_eq4_density(kd2, kn.n, nk, s->k2);
        if (rho > 0) {
            if (rf->analytic) {
                /* The eye-side depth is needed only where there is density to attenuate. */
                if (end < ahead) end = ahead;   /* end only moves on: t grows */
                while (end < n && h[end].s <= t + reach) end++;
                double D = passed + gas_erf_sum(sc->hc + ahead, sc->ha + ahead, sc->he0 + ahead,
                                                end - ahead, sk * t);
                depth = gas_analytic_depth(D, s->k2, s->rp);
                if (depth > min_depth) {
                    stopped = 1;
                    break;
                }
            }
            vec3_t in = s_inscatter(rf, sc, P, d, tm, st);
            /* Departure: gas.color is a per-channel albedo on the scattered light; the paper's
             * low-albedo medium has one scalar. */
            double Tp = gas_transmittance(depth), wgt = gas_eq1_weight(Tp, s->tau, rho, step);
            vec3_t lit = v3_mul(in, s->gas_color);
            L = v3_madd(L, lit, wgt);
            if (dp) s_deep_point(dp, g0 + t, v3_scale(lit, wgt), Tp);
        }
        t += step;
    }
    if (rf->analytic && !stopped) {     /* the depth at len, as at a march point */
        while (ahead < n && h[ahead].s < len - reach) {
            passed += gas_kernel_passed(sc->hc[ahead], sc->he0[ahead]);
            ahead++;
        }
        double D = passed + gas_erf_sum(sc->hc + ahead, sc->ha + ahead, sc->he0 + ahead, n - ahead, sk * len);
        total = gas_analytic_depth(D, s->k2, s->rp);
    }
    *T_out = stopped || total > min_depth ? 0.0 : gas_transmittance(total);
    if (dp) s_deep_end(dp, g0, *T_out);
    return L;
}

/* The transmittance from static surface point p towards light li (unit direction l, distance
 * dl): 0 if a static object blocks it; else the gas's, exact, or with the light cache from the
 * depth grid at the point where the ray enters the step's bounds (no gas lies before it). */
static double s_shadow_transmittance(const render_frame_t *rf, s_scratch *sc, int li, vec3_t p,
                                     vec3_t l, double dl, s_time *tm, render_stats_t *st)
{
    if (!rf->light_cache) return s_light_transmittance(rf, sc, p, l, dl, tm, st);
    if (s_occluded(rf, p, l, dl)) return 0.0;
    double g0, g1;
    if (!s_box_interval(rf->glo, rf->ghi, p, l, dl, &g0, &g1)) return 1.0;
    int j = s_step_of(rf, tm);
    if (!s_gas_interval(rf, j, p, l, dl, &g0, &g1)) return 1.0;
    return gas_transmittance(s_lgrid_depth(rf, sc, li, j, v3_madd(p, l, g0)));
}

/* Lambert shading of a static hit, with shadows from static objects and from the gas. */
static vec3_t s_shade_static(const render_frame_t *rf, s_scratch *sc, vec3_t o, vec3_t d,
                             const geom_hit_t *h, s_time *tm, render_stats_t *st)
{
    vec3_t p = v3_madd(o, d, h->t);
    vec3_t c = geom_ambient(&rf->s, h->albedo);
    for (int i = 0; i < rf->nlights; i++) {
        const scene_light_t *lt = &rf->lights[i];
        vec3_t l;
        double dl, cosl;
        if (geom_light_dir(lt->pos, p, &l, &dl) && (cosl = v3_dot(l, h->n)) > 0) {
            double T = s_shadow_transmittance(rf, sc, i, p, l, dl, tm, st);
            c = v3_add(c, geom_lambert(h->albedo, lt->color,
                                       lt->intensity * T * cosl * gas_falloff(dl, rf->march_h)));
        }
    }
    return c;
}

/* ---- Sampling ----------------------------------------------------------------------------- */

/* What one camera sample gives its pixel: the beauty's colour (premultiplied) and coverage,
 * the gas alone (its radiance and transmittance up to the first surface) and the distance to
 * the first surface (INFINITY when there is none). */
typedef struct {
    vec3_t c;
    double a;
    vec3_t gas;
    double gas_T;
    double z;
    vec3_t behind;      /* the gas's transmittance x what lies behind it, and x its coverage */
    double cover;
} s_out;

/* One camera sample: point k of the pixel's scrambled Sobol sequence (keyed on seed, frame and
 * pixel: s_pixel_round) gives the area position, the time and the march's jitter, so that the
 * value is independent of tiling and process. Departure from the Latin hypercube of
 * render.spp strata the renderer took before: the sequence's first 2^m points are stratified
 * in x-y, x-time and y-time besides each axis, and stay so as rounds add samples. */
static void s_sample(const render_frame_t *rf, s_scratch *sc, int px, int py, uint32_t k,
                     const uint32_t key[SOBOL_DIMS], s_out *out, s_deep *dp, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    double q[SOBOL_DIMS];
    sobol_owen(k, key, q);
    double sx = q[0], sy = q[1], u = q[2], jm = q[3];

    vec3_t d = geom_camera_dir(&rf->cam, px + sx, py + sy);
    vec3_t o = rf->cam.eye;
    st->samples++;

    /* Section 5 weights densities by 1/(tc - te); here that (regularized) weight is the density
     * of the sample's time instead, and the whole ray lives in that one stored step. Departure
     * from the paper: it averages the steps' images rather than weighting densities (README). */
    s_time tm = {u, 0, 0};

    geom_hit_t h;
    int hit = s_trace(rf, o, d, DBL_MAX, &h);
    double tmax = hit ? h.t : 1e30;
    /* What lies behind the gas and how much of the pixel it covers: a surface covers it, the
     * sky only when it is drawn (image.transparent = 0). */
    vec3_t behind;
    double cover;
    if (hit && h.holdout) {
        /* A holdout, as Blender's Holdout shader: black and A = 0, hiding what is behind. */
        behind = v3(0, 0, 0);
        cover = 0;
    } else if (hit) {
        behind = s_shade_static(rf, sc, o, d, &h, &tm, st);
        cover = 1;
    } else if (s->transparent) {
        behind = v3(0, 0, 0);
        cover = 0;
    } else {
        behind = geom_sky(s, d);
        cover = 1;
    }
    out->z = hit ? h.t : INFINITY;

    double g0, g1;
    int in_rect = px >= rf->gx0 && px < rf->gx1 && py >= rf->gy0 && py < rf->gy1;
    if (!rf->has_gas || !in_rect || !s_box_interval(rf->glo, rf->ghi, o, d, tmax, &g0, &g1) ||
        !s_gas_interval(rf, s_step_of(rf, &tm), o, d, tmax, &g0, &g1)) {
        out->c = behind;
        out->a = cover;
        out->gas = v3(0, 0, 0);
        out->gas_T = 1;
        out->behind = behind;
        out->cover = cover;
        if (dp) dp->nclear++;
        return;
    }
    st->gas_rays++;
    double T;
    vec3_t Lg = s_march(rf, sc, o, d, g0, g1, &tm, jm, &T, dp, st);
    out->c = v3_madd(Lg, behind, T);
    out->a = 1 - T + T * cover;
    out->behind = v3_scale(behind, T);
    out->cover = T * cover;
    out->gas = Lg;
    out->gas_T = T;
}

/* ---- A pixel's samples and its error estimate ------------------------------------------------ */

/* A pixel's samples so far, the start of one scrambled Sobol sequence, as its two halves: the
 * first n[0] points and the n[1] after them, their sums. Each half of a 2^m prefix is a net of
 * its own, so their difference tells the error (s_pix_err2), but the halves are not independent:
 * together they are stratified better than either, and the difference overstates the error of
 * the whole (s_group_err2 bounds it with the pixel's neighbours). */
typedef struct {
    vec3_t sum[2];
    uint32_t n[2];
    vec3_t lo, hi;              /* the least and the largest sample value, per channel */
    /* The other layers' sums (s_out): coverage, the gas alone, what lies behind it, and the
     * nearest surface. */
    double asum, tsum, csum, zmin;
    vec3_t gsum, bsum;
} s_pix;
#define S_PIX_EMPTY ((s_pix){{{0, 0, 0}, {0, 0, 0}}, {0, 0}, {DBL_MAX, DBL_MAX, DBL_MAX}, \
                             {-DBL_MAX, -DBL_MAX, -DBL_MAX}, 0, 0, 0, INFINITY, {0, 0, 0}, \
                             {0, 0, 0}})

static void s_pix_write(const render_frame_t *rf, const s_pix *p, s_deep *dp, float *px);

/* Adds count samples to p, the next points of the pixel's sequence, keyed on (seed, frame,
 * pixel). The halves: a first round puts its first ceil(count / 2) points in half 0 and the rest
 * in half 1; a round that doubles the samples makes the old ones half 0 and its own half 1 (so
 * that a 2^m prefix is always split in its two nets, however many rounds took it); a smaller
 * (last, capped) round joins half 1.
 *
 * Every sample's work is in this file's functions, which are all inlined here (flatten), and
 * this function is compiled for x86-64-v4, AVX2 and the baseline like the scans (S_CLONES):
 * the whole march then uses the wider ISA's registers and three-operand instructions. The
 * arithmetic is the same IEEE double and single operations in the same order on each (no
 * fused multiply-add: -ffp-contract=off; no reassociation), so the same bits: the default
 * frame at 640x480 and 16 spp is bit-identical to the baseline-only build's, and so is the
 * AVX2 clone's (valgrind, which hides AVX-512), measurements.md. */
S_FLATTEN S_CLONES static void s_pixel_round(const render_frame_t *rf, s_scratch *sc, int x, int y,
                                             uint32_t count, s_pix *p, s_deep *dp, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    uint64_t pixel = (uint64_t)y * (uint64_t)s->width + (uint64_t)x;
    uint32_t have = p->n[0] + p->n[1];
    uint32_t m[2] = {0, count};
    if (have == 0) {
        m[0] = (count + 1) / 2;
        m[1] = count / 2;
    } else if (count >= have) {
        p->sum[0] = v3_add(p->sum[0], p->sum[1]);
        p->n[0] = have;
        p->sum[1] = v3(0, 0, 0);
        p->n[1] = 0;
    }
    rng_t r;
    rng_init(&r, s->seed, (uint64_t)rf->frame, pixel, UINT64_MAX);
    uint32_t key[SOBOL_DIMS];
    for (int i = 0; i < SOBOL_DIMS; i++) key[i] = (uint32_t)(rng_u64(&r) >> 32);
    for (int h = 0; h < 2; h++) {
        for (uint32_t i = 0; i < m[h]; i++) {
            s_out o;
            s_sample(rf, sc, x, y, p->n[0] + p->n[1] + i, key, &o, dp, st);
            vec3_t v = o.c;
            p->sum[h] = v3_add(p->sum[h], v);
            p->asum += o.a;
            if (dp) {
                p->bsum = v3_add(p->bsum, o.behind);
                p->csum += o.cover;
            }
            if (rf->want_gas) {
                p->gsum = v3_add(p->gsum, o.gas);
                p->tsum += o.gas_T;
            }
            if (o.z < p->zmin) p->zmin = o.z;
            if (!rf->adaptive) continue;   /* only adaptive sampling's blocks read the range */
            p->lo = v3(fmin(p->lo.x, v.x), fmin(p->lo.y, v.y), fmin(p->lo.z, v.z));
            p->hi = v3(fmax(p->hi.x, v.x), fmax(p->hi.y, v.y), fmax(p->hi.z, v.z));
        }
        p->n[h] += m[h];
    }
}

/* The halves' estimate of the pixel's squared error, summed over RGB: |d|^2 n0 n1 / n^2 for the
 * difference d of the halves' means, what it would be for independent halves. Of halves of one
 * net it has the expectation V(n / 2) - V(n) (V(k): the variance of a k-point mean), which is
 * V(n) where stratification gains nothing (V(n / 2) = 2 V(n)) and more where it gains: 3 V(n) at
 * a rate of 1 / n^2. 0 with one sample. */
static double s_pix_err2(const s_pix *p)
{
    if (p->n[1] == 0) return 0;
    vec3_t d = v3_sub(v3_scale(p->sum[0], 1.0 / p->n[0]), v3_scale(p->sum[1], 1.0 / p->n[1]));
    double n = (double)p->n[0] + p->n[1];
    return v3_dot(d, d) * ((double)p->n[0] * p->n[1] / (n * n));
}

static vec3_t s_pix_mean(const s_pix *p)
{
    return v3_scale(v3_add(p->sum[0], p->sum[1]), 1.0 / ((double)p->n[0] + p->n[1]));
}

/* The estimated squared error (summed over RGB) of the g <= S_GROUP consecutive pixels p of a
 * row, which have as many samples each: the less of two estimates that overstate it in
 * different places. One is the halves' (s_pix_err2), high where stratification gains most;
 * the other the pixels' scatter about a straight line through their means, g RSS / (g - 2)
 * (for g = 2 the squared difference), whose expectation is the pixels' error where the image
 * is linear across them (their scrambles are independent) and more where it bends: at an edge
 * seen alike by every pixel of the group (a horizon) it sees that the strata resolve it where
 * the halves cannot. With one sample a pixel the scatter alone; with g = 1 the halves alone. */
#define S_GROUP 4
_Static_assert(RENDER_PIXEL_BLOCK % S_GROUP == 0, "an adaptive block holds whole groups");
static double s_group_err2(const s_pix *p, int g)
{
    double halves = 0, fit = INFINITY;
    for (int i = 0; i < g; i++) halves += s_pix_err2(&p[i]);
    if (g >= 2) {
        double tm = (g - 1) / 2.0, stt = 0, rss = 0;
        for (int i = 0; i < g; i++) stt += (i - tm) * (i - tm);
        vec3_t mean = v3(0, 0, 0), slope = v3(0, 0, 0);
        for (int i = 0; i < g; i++) {
            vec3_t v = s_pix_mean(&p[i]);
            mean = v3_add(mean, v3_scale(v, 1.0 / g));
            slope = v3_add(slope, v3_scale(v, (i - tm) / stt));
        }
        for (int i = 0; i < g; i++) {
            vec3_t r = v3_sub(s_pix_mean(&p[i]), v3_madd(mean, slope, i - tm));
            rss += v3_dot(r, r);
        }
        vec3_t d = v3_sub(s_pix_mean(&p[0]), s_pix_mean(&p[1]));
        fit = g == 2 ? v3_dot(d, d) : rss * g / (g - 2);
    }
    if (p[0].n[1] == 0) return isfinite(fit) ? fit : 0;
    return fmin(fit, halves);
}

/* Adaptive sampling: the first round's size and the per-pixel threshold, from the frame's pilot
 * (render_frame_new). */
static uint32_t s_first_round(const scene_t *s)
{
    return (uint32_t)s->min_spp;
}

static void s_block_cone(const render_frame_t *rf, s_scratch *sc, int x0, int x1, int y);
static void s_deep_write(const s_deep *dp, int spp, vec3_t bsum, double csum, double zmin, float *out);

/* Renders one pixel with render.spp samples in one round (no adaptive sampling); dp (may be
 * NULL) takes its deep bins. */
static s_pix s_pixel(const render_frame_t *rf, s_scratch *sc, int x, int y, s_deep *dp,
                     render_stats_t *st)
{
    s_pix p = S_PIX_EMPTY;
    s_pixel_round(rf, sc, x, y, (uint32_t)rf->s.spp, &p, dp, st);
    return p;
}

/* The statistic a block's rounds stop on: the larger of the mean of its pixels' estimates
 * (s_group_err2 over its groups) and the largest of its pixels' samples' range squared over
 * n^2 (summed over RGB). With few samples, an edge that the strata split alike in every pixel
 * can give estimates of 0 where the error is not, and a block that stopped on that would keep
 * its error unseen; an edge of contrast R, which the strata place to within about 1/n of the
 * pixel, errs by about R / n, so the range bounds what the estimates may miss. Where samples
 * are noise, the range over n falls faster than their error and the estimate decides. p holds
 * the block's nb pixels from a multiple of S_GROUP. */
static void s_block_stats(const s_pix *p, int nb, double *err, double *edge)
{
    *err = *edge = 0;
    for (int i = 0; i < nb; i += S_GROUP)
        *err += s_group_err2(&p[i], nb - i < S_GROUP ? nb - i : S_GROUP) / nb;
    for (int i = 0; i < nb; i++) {
        vec3_t r = v3_sub(p[i].hi, p[i].lo);
        double n = (double)p[i].n[0] + p[i].n[1];
        *edge = fmax(*edge, v3_dot(r, r) / (n * n));
    }
}

static double s_block_err2(const s_pix *p, int nb)
{
    double err, edge;
    s_block_stats(p, nb, &err, &edge);
    return fmax(err, edge);
}

/* One round of adaptive sampling for the nb pixels of a block from bx on row y, which have n
 * samples each (0: none yet): the first round of s_first_round, or as many again as they
 * have, up to cap. Returns their samples after it. */
static uint32_t s_block_round(const render_frame_t *rf, s_scratch *sc, int bx, int y, s_pix *p,
                              int nb, uint32_t n, uint32_t cap, render_stats_t *st)
{
    uint32_t add = n == 0 ? s_first_round(&rf->s) : n < cap - n ? n : cap - n;
    for (int i = 0; i < nb; i++) {
        if (n == 0) p[i] = S_PIX_EMPTY;
        s_pixel_round(rf, sc, bx + i, y, add, &p[i], NULL, st);
    }
    return n + add;
}

/* Adaptive sampling of the pixel block [bx, bx + RENDER_PIXEL_BLOCK) of row y (bx a multiple of
 * it, clipped to the image): the first round, then rounds that double every pixel's samples
 * while the block's statistic (s_block_err2) is above the frame's threshold and the pixels
 * have fewer than render.max_spp. The decision sees this block's samples only, so a tile that
 * holds part of a block renders all of it, and tiling cannot change a bit. A block, not a
 * pixel, because one pixel's estimate is too noisy to stop on: pixels that stop when their
 * estimate happens to be low keep their real error and understate it. A block of the plan's
 * pilot that the plan rendered to its end is taken from there (the same bits). Writes the pixels in [x0, x0 + w) to out (out[0] is pixel x0) and their squared
 * errors to st. */
static const struct s_pilot *s_pilot_kept(const render_frame_t *rf, int bx, int y);
static int s_pilot_take(const struct s_pilot *b, s_pix *p, int nb, uint32_t *n, double *stat,
                        render_stats_t *st);

static void s_adaptive_block(const render_frame_t *rf, s_scratch *sc, int bx, int y, int x0, int w,
                             float *out, int nch, render_stats_t *st)
{
    const scene_t *s = &rf->s;
    int be = bx + RENDER_PIXEL_BLOCK < s->width ? bx + RENDER_PIXEL_BLOCK : s->width, nb = be - bx;
    s_pix p[RENDER_PIXEL_BLOCK];
    render_stats_t own = {0}, *cnt = bx >= x0 && be <= x0 + w ? st : &own;
    if (sc->cap) s_block_cone(rf, sc, bx, be, y);
    uint32_t cap = (uint32_t)s->max_spp, n;
    double mean;
    int round = 1;
    const struct s_pilot *kept = s_pilot_kept(rf, bx, y);
    if (kept) {
        round = s_pilot_take(kept, p, nb, &n, &mean, cnt);
    } else {
        n = s_block_round(rf, sc, bx, y, p, nb, 0, cap, cnt);
        mean = s_block_err2(p, nb);
    }
    for (; n < cap && mean > rf->tau2; round++) {
        n = s_block_round(rf, sc, bx, y, p, nb, n, cap, cnt);
        mean = s_block_err2(p, nb);
        if ((uint64_t)round > cnt->rounds) cnt->rounds = (uint64_t)round;
    }
    /* Counted where the block is whole in the span; a block cut by the span's ends counts its
     * pixels in the span, and the estimates of the groups that start in the span. */
    for (int i = 0; i < nb; i++) {
        int x = bx + i;
        if (x < x0 || x >= x0 + w) continue;
        s_pix_write(rf, &p[i], NULL, out + (size_t)nch * (size_t)(x - x0));
        if (i % S_GROUP == 0)
            errsum_add_value(&st->err2, s_group_err2(&p[i], nb - i < S_GROUP ? nb - i : S_GROUP));
        if (mean > rf->tau2) st->capped++;
        if (cnt == &own) st->samples += (uint64_t)n;
    }
    if (cnt == &own && own.rounds > st->rounds) st->rounds = own.rounds;
}

/* Writes pixel p's layers (rf->pl) into px: the beauty, and the gas, Z and deep channels the
 * scene asks for. */
static void s_pix_write(const render_frame_t *rf, const s_pix *p, s_deep *dp, float *px)
{
    double n = (double)p->n[0] + p->n[1];
    vec3_t v = s_pix_mean(p);
    px[0] = (float)v.x;
    px[1] = (float)v.y;
    px[2] = (float)v.z;
    px[3] = (float)(p->asum / n);
    if (rf->want_gas) {
        float *g = px + rf->pl.gas;
        g[0] = (float)(p->gsum.x / n);
        g[1] = (float)(p->gsum.y / n);
        g[2] = (float)(p->gsum.z / n);
        g[3] = (float)(1 - p->tsum / n);
    }
    /* Departure from a filtered Z: the nearest surface any sample of the pixel saw, so that Z
     * never blends a near edge with what lies behind it. */
    if (rf->pl.z >= 0) px[rf->pl.z] = (float)p->zmin;
    if (dp) s_deep_write(dp, (int)n, p->bsum, p->csum, p->zmin, px + rf->pl.deep);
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
        double sx, sy;
        if (!geom_camera_project(&rf->cam, p, &sx, &sy)) {
            rf->gx0 = rf->gy0 = 0;
            rf->gx1 = s->width;
            rf->gy1 = s->height;
            return;
        }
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

/* A point's place in s_gather_steps' order: its step, then its squared distance from the eye,
 * then its index. */
typedef struct {
    uint32_t step, i;
    double d2;
} s_eye_key;

/* Sorts k (in index order) by (step, d2, i) through tmp (room for m): a stable radix sort of
 * d2's bits, a byte a pass (d2 >= 0, so its bits order as the numbers do; a byte that is the
 * same for every key costs no pass), then a stable counting pass by step; stability keeps
 * ties in index order. It replaced qsort, whose compares were the frame's largest serial part
 * at 600k particles. */
static void s_eye_sort(s_eye_key *k, s_eye_key *tmp, size_t m, int nsteps)
{
    if (m < 2) return;
    s_eye_key *src = k, *dst = tmp;
    for (int b = 0; b < 8; b++) {
        size_t cnt[256] = {0};
        for (size_t i = 0; i < m; i++) {
            uint64_t u;
            memcpy(&u, &src[i].d2, sizeof u);
            cnt[u >> (8 * b) & 0xff]++;
        }
        uint64_t u0;
        memcpy(&u0, &src[0].d2, sizeof u0);
        if (cnt[u0 >> (8 * b) & 0xff] == m) continue;
        size_t sum = 0;
        for (int v = 0; v < 256; v++) {
            size_t x = cnt[v];
            cnt[v] = sum;
            sum += x;
        }
        for (size_t i = 0; i < m; i++) {
            uint64_t u;
            memcpy(&u, &src[i].d2, sizeof u);
            dst[cnt[u >> (8 * b) & 0xff]++] = src[i];
        }
        s_eye_key *x = src;
        src = dst;
        dst = x;
    }
    size_t cnt[PSET_MAX_STEPS + 1] = {0}, sum = 0;
    for (size_t i = 0; i < m; i++) cnt[src[i].step]++;
    for (int j = 0; j < nsteps; j++) {
        size_t x = cnt[j];
        cnt[j] = sum;
        sum += x;
    }
    for (size_t i = 0; i < m; i++) dst[cnt[src[i].step]++] = src[i];
    if (dst != k) memcpy(k, dst, m * sizeof *k);
}

/* Gathers the particles by time step (a point belongs to step j when its t is step_t[j], the
 * only times any search asks for). */
/* The block candidates' per-point terms (render_frame_t.ewx ...) for the steps a scan serves. */
static void s_eye_geometry(render_frame_t *rf)
{
    size_t n = 0;
    for (int j = 0; j < rf->nsteps; j++) n += rf->step[j].n <= SCAN_MAX ? rf->step[j].n : 0;
    if (n == 0) return;
    size_t all = rf->step[rf->nsteps - 1].off + rf->step[rf->nsteps - 1].n;
    double **arr[6] = {&rf->ewx, &rf->ewy, &rf->ewz, &rf->eww, &rf->ewr, &rf->esl};
    for (int a = 0; a < 6; a++) *arr[a] = xmalloc(all * sizeof **arr[a]);
    const vec3_t e = rf->cam.eye;
    const double r = (float)rf->search_r;   /* as s_eye_list passes it */
    for (int j = 0; j < rf->nsteps; j++) {
        const s_step *st = &rf->step[j];
        if (st->n > SCAN_MAX) continue;
        for (size_t p = st->off; p < st->off + st->n; p++) {
            vec3_t w = v3(rf->px[p] - e.x, rf->py[p] - e.y, rf->pz[p] - e.z);
            double ww = v3_dot(w, w), wl = sqrt(ww);
            rf->ewx[p] = w.x;
            rf->ewy[p] = w.y;
            rf->ewz[p] = w.z;
            rf->eww[p] = ww;
            rf->ewr[p] = wl + r;
            rf->esl[p] = CAND_SLACK * (1.0 + wl);
        }
    }
}

static void s_gather_steps(render_frame_t *rf)
{
    const pset_t *ps = rf->ps;
    rf->nsteps = ps->nsteps;
    rf->px = xcalloc(ps->n + BLOCK, sizeof *rf->px);      /* padded for the block scans */
    rf->py = xcalloc(ps->n + BLOCK, sizeof *rf->py);
    rf->pz = xcalloc(ps->n + BLOCK, sizeof *rf->pz);
    rf->porig = xmalloc(ps->n * sizeof *rf->porig);
    rf->pos_of = xmalloc(ps->n * sizeof *rf->pos_of);
    size_t count[PSET_MAX_STEPS] = {0};
    for (size_t i = 0; i < ps->n; i++) {        /* pos_of holds the step for now */
        int j = 0;
        while (j < rf->nsteps && ps->t[i] != ps->step_t[j]) j++;
        rf->pos_of[i] = j < rf->nsteps ? (uint32_t)j : UINT32_MAX;
        if (j < rf->nsteps) count[j]++;
    }
    size_t fill[PSET_MAX_STEPS], pos = 0;
    for (int j = 0; j < rf->nsteps; j++) {
        rf->step[j].off = fill[j] = pos;
        rf->step[j].n = count[j];
        pos += count[j];
        if (count[j] > rf->max_step_n) rf->max_step_n = count[j];
        for (int a = 0; a < 3; a++) {
            rf->step[j].lo[a] = DBL_MAX;
            rf->step[j].hi[a] = -DBL_MAX;
        }
    }
    /* Within a step, points go in order of distance from the eye (ties by index), so that an
     * eye ray's hits come nearly in order of projection (s_sort_hits). */
    s_eye_key *order = xmalloc((ps->n ? ps->n : 1) * sizeof *order);
    size_t m = 0;
    for (size_t i = 0; i < ps->n; i++) {
        if (rf->pos_of[i] == UINT32_MAX) continue;
        double dx = ps->x[i] - rf->cam.eye.x, dy = ps->y[i] - rf->cam.eye.y, dz = ps->z[i] - rf->cam.eye.z;
        order[m].step = rf->pos_of[i];
        order[m].d2 = dx * dx + dy * dy + dz * dz;
        order[m].i = (uint32_t)i;
        m++;
    }
    s_eye_key *tmp = xmalloc((m ? m : 1) * sizeof *tmp);
    s_eye_sort(order, tmp, m, rf->nsteps);
    free(tmp);
    for (size_t k = 0; k < m; k++) {
        size_t i = order[k].i;
        size_t p = fill[rf->pos_of[i]]++;
        rf->px[p] = ps->x[i];
        rf->py[p] = ps->y[i];
        rf->pz[p] = ps->z[i];
        rf->porig[p] = (uint32_t)i;
        s_step *st = &rf->step[rf->pos_of[i]];
        double c[3] = {ps->x[i], ps->y[i], ps->z[i]};
        for (int a = 0; a < 3; a++) {
            if (c[a] - rf->search_r < st->lo[a]) st->lo[a] = c[a] - rf->search_r;
            if (c[a] + rf->search_r > st->hi[a]) st->hi[a] = c[a] + rf->search_r;
        }
        rf->pos_of[i] = (uint32_t)p;
    }
    free(order);
    s_eye_geometry(rf);
}

/* The light cache's grids: nodes every half kernel width over each step's bounds, all unset.
 * A grid holds at most S_LGRID_MAX nodes and a frame's grids together S_LGRID_FRAME_MAX (a
 * worker keeps a few frames, and a scene may have 64 steps and 4 lights): with
 * render.light_cache = on a grid that would exceed its share is made coarser. With auto, the
 * grids are made only if every one fits at the half-width spacing (so auto's bias is the one
 * the study measures) and the samples that can see the gas number at least S_AUTO_SAMPLES per
 * node: a node costs about what one march point's search does, so a small frame is cheaper
 * exact. Nodes are filled only where march points reach, a fraction of the grid, so the grid
 * already pays at a fifth of a sample per node (64x48, 16 spp, history 5: 0.06 CPU s on
 * against 0.07 off); 1 keeps it off for the quick study's sweeps, and on for the default
 * 320x240 at 8 spp and history 5 (2.1 a node), which the old 4 left exact at 1.9x the time of
 * history 1. */
#define S_LGRID_MAX (1 << 22)
#define S_LGRID_FRAME_MAX (1 << 23)     /* 32 MiB of nodes a frame */
#define S_LGRID_H 0.5           /* node spacing in kernel widths 1/sqrt(k2) */
#define S_AUTO_SAMPLES 1

/* The nodes of a grid with spacing h over extent ext, and its node counts n. */
static double s_lgrid_dims(const double ext[3], double h, int n[3])
{
    double total = 1;
    for (int a = 0; a < 3; a++) {
        double c = ceil(ext[a] / h) + 2;
        n[a] = c < INT_MAX ? (int)c : INT_MAX;
        total *= c;
    }
    return total;
}

static void s_alloc_light_cache(render_frame_t *rf)
{
    int grids = 0;
    for (int j = 0; j < rf->nsteps; j++) grids += rf->step[j].n > 0;
    grids *= rf->nlights;
    if (grids == 0) return;
    const double cap = fmin(S_LGRID_MAX, (double)S_LGRID_FRAME_MAX / grids);
    const double h0 = S_LGRID_H / sqrt(rf->s.k2);
    if (rf->s.light_cache == SCENE_CACHE_AUTO) {
        double nodes = 0;
        for (int j = 0; j < rf->nsteps; j++) {
            const s_step *st = &rf->step[j];
            if (st->n == 0) continue;
            double ext[3] = {st->hi[0] - st->lo[0], st->hi[1] - st->lo[1], st->hi[2] - st->lo[2]};
            int n[3];
            if (!(s_lgrid_dims(ext, h0, n) <= cap)) {
                rf->light_cache = 0;
                return;
            }
            double c = 1;       /* about the grid's nodes (the same estimate since auto began) */
            for (int a = 0; a < 3; a++) c *= ext[a] / h0 + 2;
            nodes += c * rf->nlights;
        }
        double spp = rf->adaptive ? rf->plan_spp : rf->s.spp;
        double samples = (double)(rf->gx1 - rf->gx0) * (rf->gy1 - rf->gy0) * spp;
        if (samples < S_AUTO_SAMPLES * nodes) {
            rf->light_cache = 0;
            return;
        }
    }
    for (int j = 0; j < rf->nsteps; j++) {
        const s_step *st = &rf->step[j];
        if (st->n == 0) continue;
        double ext[3] = {st->hi[0] - st->lo[0], st->hi[1] - st->lo[1], st->hi[2] - st->lo[2]};
        double h = h0;
        int n[3];
        double total = s_lgrid_dims(ext, h, n);
        if (total > cap) h *= cbrt(total / cap);
        while ((total = s_lgrid_dims(ext, h, n)) > cap) h *= 1.05;     /* the +2 nodes an axis */
        for (int i = 0; i < rf->nlights; i++) {
            s_lgrid *g = &rf->lgrid[i][j];
            g->h = h;
            g->inv_h = 1.0 / h;
            for (int a = 0; a < 3; a++) {
                g->lo[a] = st->lo[a];
                g->n[a] = n[a];
            }
            g->v = xmalloc((size_t)total * sizeof *g->v);
            for (size_t k = 0; k < (size_t)total; k++) atomic_init(&g->v[k], S_UNSET);
        }
    }
}

static void s_plan(render_frame_t *rf, par_t *par);

render_frame_t *render_frame_new(const scene_t *s, const pset_t *ps, int frame, char *err,
                                 size_t errlen)
{
    return render_frame_new_par(s, ps, frame, NULL, err, errlen);
}

render_frame_t *render_frame_new_threads(const scene_t *s, const pset_t *ps, int frame,
                                         int threads, char *err, size_t errlen)
{
    /* A pool for the plan only; one that cannot start leaves it on this thread (the same
     * plan). */
    int nth = threads < RENDER_PLAN_THREADS ? threads : RENDER_PLAN_THREADS;
    par_t *par = nth > 1 && s->target_error > 0 ? par_new(nth, "plan", NULL, 0) : NULL;
    render_frame_t *rf = render_frame_new_par(s, ps, frame, par, err, errlen);
    par_free(par);
    return rf;
}

render_frame_t *render_frame_new_par(const scene_t *s, const pset_t *ps, int frame, par_t *plan,
                                     char *err, size_t errlen)
{
    render_frame_t *rf = xcalloc(1, sizeof *rf);
    rf->s = *s;
    rf->ps = ps;
    rf->frame = frame;
    rf->analytic = s->transmittance == SCENE_TRANS_ANALYTIC;
    rf->light_cache = s->light_cache != SCENE_CACHE_OFF;
    rf->knn_cutoff = s->knn_cutoff;
    rf->scan_max = SCAN_MAX;
    rf->blocks = 1;
    rf->nlights = geom_lights_on(s, rf->lights);
    passes_layout(s, &rf->pl);
    rf->want_gas = rf->pl.gas >= 0;
    double kw = KERNEL_REACH / sqrt(s->k2);
    rf->search_r = s->R > kw ? s->R : kw;
    /* Tie the step to the kernel width so that a sharp kernel is not stepped over, within
     * a factor 8 of render.step so that a huge k2 cannot stall the march. */
    double kstep = 1.0 / sqrt(s->k2);
    rf->march_h = kstep < s->step ? (kstep > s->step / 8 ? kstep : s->step / 8) : s->step;
    rf->depth_per_hit = gas_eq3_depth(1.0, s->rp, s->R);
    rf->gas_ambient = gas_ambient_light(s->sky_zenith, s->sky_horizon, s->ambient);
    rf->min_depth = -log(s->min_transmittance > 0 ? s->min_transmittance : 1e-300);
    geom_camera_init(&rf->cam, s);

    float lo[3], hi[3];
    rf->has_gas = ps && ps->n > 0 && ps->nsteps > 0 && pset_bounds(ps, lo, hi);
    if (rf->has_gas) {
        if (ps->n > UINT32_MAX) {
            /* the particle map's indices are 32 bits */
            snprintf(err, errlen, "frame %d: %zu particles, more than the particle map's %u",
                     frame, ps->n, (unsigned)UINT32_MAX);
            free(rf);
            return NULL;
        }
        s_gather_steps(rf);
        gas_time_bounds(ps->nsteps, rf->time_bounds);
        /* The kd-tree only serves steps too large to scan. */
        if (rf->max_step_n > rf->scan_max && !(rf->kd = kdtree_new(ps->x, ps->y, ps->z, ps->t, ps->n))) {
            snprintf(err, errlen, "frame %d: the particle map cannot hold %zu particles", frame, ps->n);
            render_frame_free(rf);
            return NULL;
        }
        for (int a = 0; a < 3; a++) {
            rf->glo[a] = lo[a] - rf->search_r;
            rf->ghi[a] = hi[a] + rf->search_r;
        }
        s_gas_screen_rect(rf);
        double mag = fmax(fabs(rf->cam.eye.x), fmax(fabs(rf->cam.eye.y), fabs(rf->cam.eye.z)));
        for (int a = 0; a < 3; a++) mag = fmax(mag, fmax(fabs(rf->glo[a]), fabs(rf->ghi[a])));
        rf->cand_slack = 4 * 0x1p-24 * mag;
        rf->win_eps = WIN_EPS + rf->cand_slack;
        /* s_window_knn's last pass: rs = cap = search_r - 2 eps, acc = rs - eps. */
        double acc = rf->search_r - 3 * rf->win_eps;
        rf->knn_cut2 = acc > 0 ? (float)(acc * acc) : 0.0f;
    }
    /* The light cache's auto choice counts the samples: with adaptive sampling, first the
     * render.min_spp every pixel takes, and the pilot renders with the cache that makes (its
     * nodes are filled as any tile's would be, the same bits); when that is too few, the pilot
     * renders without it and the choice counts the samples the plan predicts. */
    int cache = rf->has_gas && rf->light_cache;
    rf->adaptive = s->target_error > 0;
    rf->plan_spp = s->min_spp;
    rf->light_cache = 0;
    if (cache) {
        rf->light_cache = 1;
        s_alloc_light_cache(rf);
    }
    if (rf->adaptive) s_plan(rf, plan);
    if (cache && !rf->light_cache && rf->adaptive) {
        rf->light_cache = 1;
        s_alloc_light_cache(rf);
        /* The pilot's samples were exact, the tiles' are now not: they render it again. */
        if (rf->light_cache) {
            free(rf->pilot);
            rf->pilot = NULL;
        }
    }
    return rf;
}

int render_frame_set_search(render_frame_t *rf, render_search_t how, char *err, size_t errlen)
{
    rf->blocks = how == RENDER_SEARCH_BLOCKS;
    rf->scan_max = how == RENDER_SEARCH_TREE ? 0 : SCAN_MAX;
    rf->brute_knn = how == RENDER_SEARCH_BRUTE;
    if (rf->has_gas && rf->max_step_n > rf->scan_max && !rf->kd &&
        !(rf->kd = kdtree_new(rf->ps->x, rf->ps->y, rf->ps->z, rf->ps->t, rf->ps->n))) {
        snprintf(err, errlen, "the particle map cannot hold %zu particles", rf->ps->n);
        return -1;
    }
    return 0;
}

void render_frame_use_meshes(render_frame_t *rf, const meshes_t *ms)
{
    rf->ms = ms;
}

int render_frame_channels(const render_frame_t *rf)
{
    return rf->pl.channels;
}

size_t render_frame_light_nodes(const render_frame_t *rf)
{
    size_t total = 0;
    for (int i = 0; i < rf->nlights; i++)
        for (int j = 0; j < rf->nsteps; j++) {
            const s_lgrid *g = &rf->lgrid[i][j];
            if (g->v) total += (size_t)g->n[0] * g->n[1] * g->n[2];
        }
    return total;
}

void render_frame_free(render_frame_t *rf)
{
    if (!rf) return;
    free(rf->pilot);
    free(rf->pilot_off);
    kdtree_free(rf->kd);
    free(rf->px);
    free(rf->py);
    free(rf->pz);
    free(rf->porig);
    free(rf->pos_of);
    free(rf->ewx);
    free(rf->ewy);
    free(rf->ewz);
    free(rf->eww);
    free(rf->ewr);
    free(rf->esl);
    for (int i = 0; i < SCENE_MAX_LIGHTS; i++)
        for (int j = 0; j < PSET_MAX_STEPS; j++) free((void *)rf->lgrid[i][j].v);   /* drops _Atomic */
    free(rf);
}


/* The cone of the eye rays through pixels [x0, x1) of row y: the central direction and the sine
 * of the widest angle to it, which a pinhole attains at a corner of the block (the directions
 * within an angle of bdir meet the image plane in a convex set). The candidates are reset. */
static void s_block_cone(const render_frame_t *rf, s_scratch *sc, int x0, int x1, int y)
{
    const geom_camera_t *c = &rf->cam;
    vec3_t d[4] = {geom_camera_dir(c, x0, y), geom_camera_dir(c, x1, y),
                   geom_camera_dir(c, x0, y + 1), geom_camera_dir(c, x1, y + 1)};
    sc->bdir = geom_camera_dir(c, 0.5 * (x0 + x1), y + 0.5);
    double cmin = 1;
    for (int i = 0; i < 4; i++) {
        double cs = v3_dot(d[i], sc->bdir);
        if (cs < cmin) cmin = cs;
    }
    double s2 = 1 - cmin * cmin;
    sc->bsin = s2 > 0 ? sqrt(s2) * 1.01 + 1e-9 : 1e-9;
    memset(sc->cvalid, 0, sizeof sc->cvalid);
}

struct render_scratch {
    s_scratch sc;
    size_t cap, cn;             /* what the arrays hold: hits, and candidates of all steps */
    int analytic;               /* hc, ha, he0 are allocated */
};

render_scratch_t *render_scratch_new(void)
{
    return xcalloc(1, sizeof(render_scratch_t));
}

static void s_scratch_release(render_scratch_t *r)
{
    s_scratch *sc = &r->sc;
    free(sc->hits);
    free(sc->lhits);
    free(sc->hx);
    free(sc->hy);
    free(sc->hz);
    free(sc->hid);
    free(sc->fkey);
    free(sc->fs);
    free(sc->fd);
    free(sc->hc);
    free(sc->ha);
    free(sc->he0);
    free(sc->cx);
    free(sc->cy);
    free(sc->cz);
    free(sc->cpos);
    free(sc->deep);
    memset(r, 0, sizeof *r);
}

void render_scratch_free(render_scratch_t *r)
{
    if (!r) return;
    s_scratch_release(r);
    free(r);
}

/* Makes r's arrays large enough for rf's rays (allocating only when they grow) and sets the
 * frame's values in its scratch. */
static s_scratch *s_scratch_fit(render_scratch_t *r, const render_frame_t *rf)
{
    /* Every search lies inside one time step, so the largest step bounds its hits. Candidates
     * are built only for scanned steps. */
    size_t cap = rf->has_gas ? rf->max_step_n : 0, scanned = 0;
    for (int j = 0; j < rf->nsteps; j++)
        if (rf->step[j].n <= rf->scan_max && rf->step[j].n > scanned) scanned = rf->step[j].n;
    size_t ccap = scanned + BLOCK, cn = (size_t)rf->nsteps * ccap;
    if (cap > r->cap || cn > r->cn || (rf->analytic && !r->analytic)) {
        size_t c = cap > r->cap ? cap : r->cap, ncn = cn > r->cn ? cn : r->cn;
        int an = rf->analytic || r->analytic;
        s_scratch_release(r);
        s_scratch *sc = &r->sc;
        sc->hits = xmalloc(c * sizeof *sc->hits);
        sc->lhits = xmalloc(c * sizeof *sc->lhits);
        sc->hx = xcalloc(c + BLOCK, sizeof *sc->hx);      /* padded for the block scans */
        sc->hy = xcalloc(c + BLOCK, sizeof *sc->hy);
        sc->hz = xcalloc(c + BLOCK, sizeof *sc->hz);
        sc->fs = xcalloc(c + BLOCK, sizeof *sc->fs);
        sc->fd = xcalloc(c + BLOCK, sizeof *sc->fd);
        sc->hid = xmalloc(c * sizeof *sc->hid);
        sc->fkey = xmalloc((c + BLOCK) * sizeof *sc->fkey);
        sc->cx = xcalloc(ncn, sizeof *sc->cx);
        sc->cy = xcalloc(ncn, sizeof *sc->cy);
        sc->cz = xcalloc(ncn, sizeof *sc->cz);
        sc->cpos = xmalloc(ncn * sizeof *sc->cpos);
        if (an) {
            sc->hc = xmalloc(c * sizeof *sc->hc);
            sc->ha = xmalloc(c * sizeof *sc->ha);
            sc->he0 = xmalloc(c * sizeof *sc->he0);
        }
        r->cap = c;
        r->cn = ncn;
        r->analytic = an;
    }
    s_scratch *sc = &r->sc;
    if (rf->pl.deep >= 0 && !sc->deep) sc->deep = xmalloc(sizeof *sc->deep);
    sc->cap = cap;
    sc->ccap = ccap;            /* the candidates' layout: a step every ccap entries */
    sc->cslack = rf->cand_slack;
    memset(sc->cvalid, 0, sizeof sc->cvalid);
    return sc;
}

/* The deep bins of pixel (x, y), emptied: they span the gas bounds along the rays through the
 * pixel's corners and centre (the whole bounds' reach if the camera is inside them). */
static s_deep *s_deep_begin(const render_frame_t *rf, s_scratch *sc, int x, int y)
{
    s_deep *dp = sc->deep;
    dp->nb = rf->pl.deep_bins;
    double lo = DBL_MAX, hi = 0;
    for (int k = 0; k < 5 && rf->has_gas; k++) {
        double fx = k < 4 ? x + (k & 1) : x + 0.5, fy = k < 4 ? y + (k >> 1) : y + 0.5;
        double t0, t1;
        if (s_box_interval(rf->glo, rf->ghi, rf->cam.eye, geom_camera_dir(&rf->cam, fx, fy), 1e30, &t0, &t1)) {
            if (t0 < lo) lo = t0;
            if (t1 > hi) hi = t1;
        }
    }
    if (!(hi > lo)) lo = 0, hi = 1;
    dp->e0 = lo;
    dp->inv_w = dp->nb / (hi - lo);
    memset(dp->L, 0, sizeof dp->L);
    memset(dp->T, 0, sizeof dp->T);
    memset(dp->has, 0, sizeof dp->has);
    for (int b = 0; b < dp->nb; b++) {
        dp->z0[b] = INFINITY;
        dp->z1[b] = -INFINITY;
    }
    dp->nclear = 0;
    dp->last = -1;
    return dp;
}

/* The pixel's deep channels (common/passes.h) from its bins and its samples' sums of what lies
 * behind the gas (bsum, csum) and their nearest surface. */
static void s_deep_write(const s_deep *dp, int spp, vec3_t bsum, double csum, double zmin, float *out)
{
    for (int b = 0; b < dp->nb; b++) {
        float *q = out + b * PASSES_BIN;
        q[0] = (float)(dp->L[b][0] / spp);
        q[1] = (float)(dp->L[b][1] / spp);
        q[2] = (float)(dp->L[b][2] / spp);
        q[3] = (float)((dp->T[b] + dp->nclear) / spp);
        q[4] = dp->z0[b];
        q[5] = dp->z1[b];
    }
    float *sf = out + dp->nb * PASSES_BIN;
    sf[0] = (float)(bsum.x / spp);
    sf[1] = (float)(bsum.y / spp);
    sf[2] = (float)(bsum.z / spp);
    sf[3] = (float)(csum / spp);
    sf[4] = (float)zmin;
}

/* The estimate of the group of pixels [gx, gx + S_GROUP) of row y (clipped to the image) whose
 * pixels from gx to x the span rendered into g: the rest, past the span's end, are rendered again
 * (the same bits, found through a cone of their own; not counted), so that the group's estimate,
 * which the span holding gx adds, does not depend on the tiling. */
static double s_group_tail(const render_frame_t *rf, s_scratch *sc, s_pix *g, int gx, int x, int y)
{
    int ge = gx + S_GROUP < rf->s.width ? gx + S_GROUP : rf->s.width;
    if (x + 1 < ge) {
        if (sc->cap) s_block_cone(rf, sc, x + 1, ge, y);
        render_stats_t scrap = {0};
        for (int i = x + 1; i < ge; i++) g[i - gx] = s_pixel(rf, sc, i, y, NULL, &scrap);
    }
    return s_group_err2(g, ge - gx);
}

/* Adaptive sampling's plan, the same on every worker. Its pilot is one pixel block of every
 * cell of `rows` rows and one block's width (the cells of a band take its rows in turn from an
 * offset keyed on the seed, frame and band, so that every row, a horizon's too, is met about
 * width / (8 rows) times), each rendered by the very rounds s_adaptive_block would give it, as
 * far as the threshold being tried asks. So the plan predicts the frame's error under a
 * threshold from the blocks' own estimates at the rounds where they would stop, with no model
 * of how errors fall: the 1 / n model of the first round's estimates it had before is far too
 * conservative for these scrambled sequences, whose error falls faster (at 640x480 it made
 * the frame take max_spp everywhere for uniform spp 16's error). The threshold tau2 is the one
 * under which the predicted mean squared error per channel is render.target_error^2: infinite
 * when the first round meets it, 0 when even max_spp does not. The blocks' rounds then depend
 * on tau2 and their own samples only, whatever the tiling. */
/* rows is PLAN_ROWS (a pilot of 1/8 of the blocks), more when the frame has more than
 * PLAN_MAX x PLAN_ROWS blocks (the pilot's memory), fewer when a band has fewer blocks than
 * rows (so that each row is met) or the frame fewer than PLAN_ROWS x PLAN_MIN blocks (so that
 * the pilot holds at least PLAN_MIN of them, all of a small frame's). */
#define PLAN_ROWS 8
#define PLAN_MIN 128
#define PLAN_MAX 4096
#define PLAN_ROUNDS 17          /* min_spp >= 2 doubled up to max_spp <= 65536 */
/* The plan aims below the target, at PLAN_MARGIN of it: the pilot's prediction of a frame's
 * error is noisy (on the default frames, the frame's error came to up to 1.6 times it), and a
 * frame that ends above its target takes another pass, which renders every pixel again
 * (master/sched.c). Aimed at the target itself, 24 of the default frames 8-48 to 0.001 took a
 * second pass; at 0.85 of it, 5 did, for 0.3-0.4 more samples a pixel on average
 * (docs/measurements.md). */
#define PLAN_MARGIN 0.85

/* A pilot block and its rounds so far: after round r, its samples per pixel n[r], statistic
 * stat[r] (s_block_err2) and its estimate over its pixels err[r] (s_block_stats); keep once its last
 * round is the one it stops at under the frame's threshold (its pixels p are then the block's
 * final ones). */
typedef struct s_pilot {
    int x0, x1, y, nr, keep;
    uint32_t n[PLAN_ROUNDS];
    double stat[PLAN_ROUNDS], err[PLAN_ROUNDS];
    s_pix p[RENDER_PIXEL_BLOCK];
} s_pilot;

static const s_pilot *s_pilot_kept(const render_frame_t *rf, int bx, int y)
{
    if (!rf->pilot) return NULL;
    const scene_t *s = &rf->s;
    int rows = rf->pilot_rows, i = bx / RENDER_PIXEL_BLOCK, j = y / rows;
    int ch = s->height - j * rows < rows ? s->height - j * rows : rows;
    if (y != j * rows + (int)(((uint32_t)i + rf->pilot_off[j]) % (uint32_t)ch)) return NULL;
    const s_pilot *b = &rf->pilot[(size_t)j * (size_t)rf->pilot_nx + (size_t)i];
    return b->keep ? b : NULL;
}

/* A kept pilot block's pixels, samples and statistic into a tile's block, its samples counted
 * in st; returns the rounds it took after the first, plus one. */
static int s_pilot_take(const s_pilot *b, s_pix *p, int nb, uint32_t *n, double *stat,
                        render_stats_t *st)
{
    int r = b->nr - 1;
    memcpy(p, b->p, (size_t)nb * sizeof *p);
    *n = b->n[r];
    *stat = b->stat[r];
    st->samples += (uint64_t)b->n[r] * (uint64_t)nb;
    if ((uint64_t)r > st->rounds) st->rounds = (uint64_t)r;
    return r + 1;
}

#define PLAN_THREADS RENDER_PLAN_THREADS     /* the pilot's threads at most */
#define PLAN_CHUNK 16       /* pilot blocks a unit of its runs */

/* The pilot's blocks render on par's threads (each its own scratch), a run of units of
 * PLAN_CHUNK blocks at a time: a block's rounds depend on its own samples only, and the light
 * cache's nodes are the same bits whichever thread fills them, so the plan is the same for
 * any number of threads. */
typedef struct {
    const render_frame_t *rf;
    par_t *par;
    render_scratch_t r[PLAN_THREADS];
    s_scratch *sc[PLAN_THREADS];
    render_stats_t scrap[PLAN_THREADS];
    s_pilot *b;
    size_t nb;
    uint32_t cap;
    double t;                   /* the threshold the run's blocks render to */
} s_plan_ctx;

static void s_pilot_round(s_plan_ctx *c, int th, s_pilot *b)
{
    int nb = b->x1 - b->x0, r = b->nr;
    s_scratch *sc = c->sc[th];
    if (sc->cap) s_block_cone(c->rf, sc, b->x0, b->x1, b->y);
    b->n[r] = s_block_round(c->rf, sc, b->x0, b->y, b->p, nb, r ? b->n[r - 1] : 0, c->cap,
                            &c->scrap[th]);
    double edge;
    s_block_stats(b->p, nb, &b->err[r], &edge);
    b->stat[r] = fmax(b->err[r], edge);
    b->nr = r + 1;
}

/* The round at which block b stops under threshold t, of those rendered. */
static int s_pilot_stop(const s_pilot *b, double t)
{
    int r = 0;
    while (r + 1 < b->nr && b->stat[r] > t) r++;
    return r;
}

/* A unit of the pilot's run: its blocks' first round, or the rounds threshold c->t asks. */
static void s_pilot_unit(void *ctx, size_t unit, int thread)
{
    s_plan_ctx *c = ctx;
    size_t i1 = (unit + 1) * PLAN_CHUNK < c->nb ? (unit + 1) * PLAN_CHUNK : c->nb;
    for (size_t i = unit * PLAN_CHUNK; i < i1; i++) {
        s_pilot *b = &c->b[i];
        if (b->nr == 0) s_pilot_round(c, thread, b);
        else
            while (b->n[b->nr - 1] < c->cap && b->stat[b->nr - 1] > c->t) s_pilot_round(c, thread, b);
    }
}

/* Renders the rounds that threshold t asks of every pilot block (the first round of those that
 * have none). */
static void s_pilot_ensure(s_plan_ctx *c, double t)
{
    c->t = t;
    size_t units = (c->nb + PLAN_CHUNK - 1) / PLAN_CHUNK;
    if (!c->par) {
        for (size_t u = 0; u < units; u++) s_pilot_unit(c, u, 0);
        return;
    }
    par_start(c->par, units, s_pilot_unit, c);
    par_wait(c->par);
}

/* The pilot's predicted sum of its blocks' mean squared errors under t (every round it asks
 * rendered): their estimates where they stop. */
static double s_pilot_err2(const s_plan_ctx *c, double t)
{
    double sum = 0;
    for (size_t i = 0; i < c->nb; i++) sum += c->b[i].err[s_pilot_stop(&c->b[i], t)];
    return sum;
}

/* The threshold under which the pilot's prediction is goal: INFINITY when the first round meets
 * it, 0 when max_spp does not; at or above hi every block stops at its first round. */
static double s_plan_tau2(s_plan_ctx *c, double goal, double hi)
{
    if (s_pilot_err2(c, INFINITY) <= goal) return INFINITY;
    if (!(hi > 0)) return 0;
    /* Down from hi by sqrt(2) until the prediction meets goal: each step renders only the
     * rounds its threshold asks. */
    const double top = hi;
    double lo = hi;
    do {
        hi = lo;
        lo = hi * 0.70710678118654752;
        if (lo < 1e-30 * top) return 0;
        s_pilot_ensure(c, lo);
    } while (s_pilot_err2(c, lo) > goal);
    /* Then bisection in log t between lo (meets goal) and hi (does not): no new rounds. */
    for (int it = 0; it < 40 && lo < hi * 0.999; it++) {
        double mid = sqrt(lo * hi);
        if (s_pilot_err2(c, mid) <= goal) lo = mid;
        else hi = mid;
    }
    return lo;
}

static void s_plan(render_frame_t *rf, par_t *par)
{
    const scene_t *s = &rf->s;
    int nx = (s->width + RENDER_PIXEL_BLOCK - 1) / RENDER_PIXEL_BLOCK;
    long blocks = (long)nx * s->height, cap = blocks / PLAN_MIN;
    int rows = PLAN_ROWS;
    if (blocks / rows > PLAN_MAX) rows = (int)((blocks + PLAN_MAX - 1) / PLAN_MAX);
    if (nx < rows) rows = nx;
    if (cap < rows) rows = cap > 1 ? (int)cap : 1;
    int ny = (s->height + rows - 1) / rows;
    s_plan_ctx *c = xcalloc(1, sizeof *c);    /* its scratch per thread is too large for a stack */
    c->rf = rf;
    c->nb = (size_t)nx * (size_t)ny;
    c->cap = (uint32_t)s->max_spp;
    c->b = xmalloc(c->nb * sizeof *c->b);
    rf->pilot_off = xmalloc((size_t)ny * sizeof *rf->pilot_off);
    /* Threads for the pilot only when it has blocks enough to share. */
    assert(par_threads(par) <= PLAN_THREADS);
    if (par_threads(par) > 1 && c->nb >= 4 * PLAN_CHUNK) c->par = par;
    int nth = par_threads(c->par);
    for (int t = 0; t < nth; t++) c->sc[t] = s_scratch_fit(&c->r[t], rf);
    size_t k = 0;
    double hi = 0;
    for (int j = 0; j < ny; j++) {
        rng_t pr;
        rng_init(&pr, s->seed, (uint64_t)rf->frame, (uint64_t)j, UINT64_MAX - 2);
        uint64_t off = rng_u64(&pr) % (uint64_t)rows;
        rf->pilot_off[j] = (uint32_t)off;
        for (int i = 0; i < nx; i++) {
            int ch = s->height - j * rows < rows ? s->height - j * rows : rows;
            s_pilot *b = &c->b[k++];
            b->y = j * rows + (int)(((uint64_t)i + off) % (uint64_t)ch);
            b->x0 = i * RENDER_PIXEL_BLOCK;
            b->x1 = b->x0 + RENDER_PIXEL_BLOCK < s->width ? b->x0 + RENDER_PIXEL_BLOCK : s->width;
            b->nr = 0;
        }
    }
    s_pilot_ensure(c, INFINITY);       /* every block's first round */
    for (size_t i = 0; i < c->nb; i++) hi = fmax(hi, c->b[i].stat[0]);
    double aim = PLAN_MARGIN * s->target_error;
    rf->tau2 = s_plan_tau2(c, 3.0 * (double)c->nb * aim * aim, hi);
    for (int t = 0; t < nth; t++) s_scratch_release(&c->r[t]);
    double spp = 0;
    size_t kept = 0;
    for (size_t i = 0; i < c->nb; i++) {
        s_pilot *b = &c->b[i];
        int stop = s_pilot_stop(b, rf->tau2);
        spp += b->n[stop];
        b->keep = stop == b->nr - 1;
        kept += (size_t)b->keep;
    }
    rf->plan_spp = spp / (double)c->nb;
    if (kept) {
        rf->pilot = c->b;
        rf->pilot_rows = rows;
        rf->pilot_nx = nx;
    } else {
        free(c->b);
    }
    free(c);
}

int render_tile_scratch(const render_frame_t *rf, render_scratch_t *r, int x0, int y0, int w, int h,
                        float *rgba, render_stats_t *stats)
{
    const scene_t *s = &rf->s;
    if (x0 < 0 || y0 < 0 || w <= 0 || h <= 0 || x0 > s->width - w || y0 > s->height - h) return -1;
    render_stats_t st = {0};
    const int nch = rf->pl.channels;
    s_scratch *sc = s_scratch_fit(r, rf);
    for (int y = y0; y < y0 + h; y++) {
        float *row = rgba + (size_t)nch * (size_t)(y - y0) * (size_t)w;
        if (rf->adaptive) {
            for (int bx = x0 - x0 % RENDER_PIXEL_BLOCK; bx < x0 + w; bx += RENDER_PIXEL_BLOCK)
                s_adaptive_block(rf, sc, bx, y, x0, w, row, nch, &st);
            continue;
        }
        s_pix g[S_GROUP];
        for (int x = x0; x < x0 + w; x++) {
            if ((x - x0) % RENDER_PIXEL_BLOCK == 0 && sc->cap) {
                int xe = x + RENDER_PIXEL_BLOCK < x0 + w ? x + RENDER_PIXEL_BLOCK : x0 + w;
                s_block_cone(rf, sc, x, xe, y);
            }
            s_deep *dp = rf->pl.deep >= 0 ? s_deep_begin(rf, sc, x, y) : NULL;
            s_pix *p = &g[x % S_GROUP];
            *p = s_pixel(rf, sc, x, y, dp, &st);
            s_pix_write(rf, p, dp, row + (size_t)nch * (size_t)(x - x0));
            /* A group's estimate once its last pixel or the span's is in; a group that began
             * before the span is the previous span's. */
            int gx = x - x % S_GROUP;
            if (gx >= x0 && (x % S_GROUP == S_GROUP - 1 || x + 1 == s->width || x + 1 == x0 + w))
                errsum_add_value(&st.err2, s_group_tail(rf, sc, g, gx, x, y));
        }
    }
    st.pixels += (uint64_t)w * (uint64_t)h;
    if (stats) render_stats_add(stats, &st);
    return 0;
}

int render_tile(const render_frame_t *rf, int x0, int y0, int w, int h, float *rgba,
                render_stats_t *stats)
{
    render_scratch_t r = {0};
    int rc = render_tile_scratch(rf, &r, x0, y0, w, h, rgba, stats);
    s_scratch_release(&r);
    return rc;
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
    size_t nch = (size_t)rf->pl.channels;
    float *buf = xmalloc(tw * th * nch * sizeof(float));
    for (int i = 0; i < n; i++) {
        tile_rect_t r = tiles_rect(s->width, s->height, tile, i);
        render_tile(rf, r.x0, r.y0, r.w, r.h, buf, stats);
        tiles_blit_channels(rgba, s->width, (int)nch, buf, (int)nch, 0, r);
        if (progress) progress(ctx, (double)(i + 1) / n);
    }
    free(buf);
    return 0;
}

void render_stats_add(render_stats_t *into, const render_stats_t *s)
{
    errsum_add(&into->err2, s->err2);
    into->pixels += s->pixels;
    into->capped += s->capped;
    if (s->rounds > into->rounds) into->rounds = s->rounds;
    into->samples += s->samples;
    into->gas_rays += s->gas_rays;
    into->knn_queries += s->knn_queries;
    into->capsule_queries += s->capsule_queries;
    into->march_steps += s->march_steps;
}

double render_stats_error(const render_stats_t *st)
{
    if (st->pixels == 0) return 0;
    return sqrt(errsum_value(st->err2) / (3.0 * (double)st->pixels));
}

size_t render_frame_drop_pilot(render_frame_t *rf)
{
    size_t n = 0;
    if (rf->pilot) {
        int nx = rf->pilot_nx, ny = (rf->s.height + rf->pilot_rows - 1) / rf->pilot_rows;
        for (size_t i = 0; i < (size_t)nx * (size_t)ny; i++) n += (size_t)rf->pilot[i].keep;
    }
    free(rf->pilot);
    rf->pilot = NULL;
    return n;
}

double render_frame_threshold(const render_frame_t *rf)
{
    return rf->adaptive ? sqrt(rf->tau2 / 3.0) : 0;
}

int render_frame_floor(const render_frame_t *rf)
{
    return rf->adaptive && rf->tau2 == 0;
}

double render_frame_target(const render_frame_t *rf)
{
    return rf->s.target_error;
}

render_frame_t *render_frame_retarget(const render_frame_t *rf, double target, par_t *plan,
                                      char *err, size_t errlen)
{
    scene_t s = rf->s;
    s.target_error = target;
    /* Built as a first pass is, so that it is the same bits on every worker: nothing of rf's
     * plan or light cache carries over. */
    render_frame_t *n = render_frame_new_par(&s, rf->ps, rf->frame, plan, err, errlen);
    if (n) n->ms = rf->ms;
    return n;
}
