/* test_dyn.c: the dynamics against closed forms (exact drag step, ballistic emission, birth
 * counts, lifetimes), the divergence of the curl noise, determinism, history export, the
 * observed convergence order of the operator split, extreme parameters, the vectorised
 * turbulence against the scalar functions and libm's cos, and the same bits on any threads. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "master/dyn.h"
#include "common/par.h"
#include "common/rng.h"

/* A scene filled by hand with only the fields dyn reads (scene_defaults lives elsewhere). */
static void s_scene(scene_t *s)
{
    memset(s, 0, sizeof *s);
    s->fps = 24;
    s->history = 4;
    s->rate = 20;
    s->lifetime = 5;
    s->emit_pos = v3(0, 1, 0);
    s->emit_radius = 0.2;
    s->emit_vel = v3(0, 1, 0);
    s->emit_jitter = 0.3;
    s->dt = 0.01;
    s->dyn_seed = 7;
    s->buoyancy = 1;
    s->drag = 1;
    s->wind = v3(0.2, 0, 0);
    s->turbulence = 0.5;
    s->turb_scale = 1;
    s->turb_speed = 0.3;
    s->world_radius = 50;
}

/* Only particle 0 is born within any time the tests run to. */
static void s_single(scene_t *s)
{
    s_scene(s);
    s->rate = 1e-9;
    s->emit_radius = 0;
    s->emit_jitter = 0;
    s->world_radius = INFINITY;
    s->lifetime = INFINITY;
}

static double s_vdist(vec3_t a, vec3_t b) { return v3_len(v3_sub(a, b)); }
static int s_finite(vec3_t a) { return isfinite(a.x) && isfinite(a.y) && isfinite(a.z); }

/* ---- dyn_drag_step ---------------------------------------------------------------------- */

typedef struct { long double x, y, z; } s_lv3;

/* The textbook form with w = u + a/k, in long double: v = w + (v0 - w) e^{-kh},
 * x = x0 + w h + (v0 - w)(1 - e^{-kh})/k. Independent of the code under test's phi form. */
static void s_closed(vec3_t x0, vec3_t v0, vec3_t u, vec3_t a, double k, double h, vec3_t *x, vec3_t *v)
{
    long double K = k, H = h, E = expl(-K * H), P = -expm1l(-K * H) / K;
    long double w[3] = {u.x + a.x / K, u.y + a.y / K, u.z + a.z / K};
    long double X[3] = {x0.x, x0.y, x0.z}, V[3] = {v0.x, v0.y, v0.z}, xo[3], vo[3];
    for (int i = 0; i < 3; i++) {
        vo[i] = w[i] + (V[i] - w[i]) * E;
        xo[i] = X[i] + w[i] * H + (V[i] - w[i]) * P;
    }
    *x = v3((double)xo[0], (double)xo[1], (double)xo[2]);
    *v = v3((double)vo[0], (double)vo[1], (double)vo[2]);
}

static void test_drag_closed_form(void **state)
{
    (void)state;
    const vec3_t x0 = v3(0.3, -1, 2), v0 = v3(1, 2, -3), u = v3(0.5, -0.2, 0.1), a = v3(0.4, 9.8, 0);
    const double kh[] = {1e-6, 1, 1e3, 1e4}, h = 0.1;
    for (size_t c = 0; c < sizeof kh / sizeof kh[0]; c++) {
        double k = kh[c] / h;
        vec3_t xr, vr;
        s_closed(x0, v0, u, a, k, h, &xr, &vr);

        vec3_t x = x0, v = v0;
        dyn_drag_step(&x, &v, u, a, k, h);
        assert_true(s_finite(x) && s_finite(v));
        assert_true(s_vdist(x, xr) <= 1e-12 * v3_len(xr));
        assert_true(s_vdist(v, vr) <= 1e-12 * v3_len(vr));

        /* Exact steps compose: 1000 sub-steps land on the same closed form. */
        x = x0;
        v = v0;
        for (int i = 0; i < 1000; i++) dyn_drag_step(&x, &v, u, a, k, h / 1000);
        assert_true(s_vdist(x, xr) <= 1e-12 * v3_len(xr));
        assert_true(s_vdist(v, vr) <= 1e-12 * v3_len(vr));
    }
}

static void test_drag_stiff_bounded(void **state)
{
    (void)state;
    const vec3_t u = v3(1, 0, -1), a = v3(0, 3, 0);
    const double h = 0.01, k = 1000 / h;
    vec3_t w = v3_madd(u, a, 1 / k);

    /* Explicit Euler multiplies v - w by (1 - kh) = -999 per step. */
    vec3_t ve = v3(5, 5, 5);
    vec3_t fe = v3_madd(v3_scale(v3_sub(ve, u), -k), a, 1);
    vec3_t ve1 = v3_madd(ve, fe, h);
    assert_true(s_vdist(ve1, w) > 900 * s_vdist(ve, w));

    vec3_t x = v3(0, 0, 0), v = v3(5, 5, 5);
    double prev = s_vdist(v, w);
    for (int i = 0; i < 100; i++) {
        dyn_drag_step(&x, &v, u, a, k, h);
        double d = s_vdist(v, w);
        assert_true(s_finite(x) && s_finite(v));
        assert_true(d < prev || d <= 1e-15 * v3_len(w));
        prev = d;
    }
    assert_true(prev <= 1e-12 * v3_len(w));
}

static void test_drag_ballistic_limit(void **state)
{
    (void)state;
    const vec3_t x0 = v3(1, 2, 3), v0 = v3(-1, 0.5, 2), u = v3(7, 7, 7), a = v3(0, -9.81, 0.5);
    const double h = 0.37;
    vec3_t x = x0, v = v0;
    dyn_drag_step(&x, &v, u, a, 0, h);
    vec3_t xr = v3_add(v3_madd(x0, v0, h), v3_scale(a, h * h / 2)), vr = v3_madd(v0, a, h);
    assert_true(s_vdist(x, xr) <= 1e-15 * v3_len(xr));
    assert_true(s_vdist(v, vr) <= 1e-15 * v3_len(vr));

    /* k = 1e-12 differs from ballistic by O(k h) only: no 1/k blow-up. */
    vec3_t x2 = x0, v2 = v0;
    dyn_drag_step(&x2, &v2, u, a, 1e-12, h);
    assert_true(s_vdist(x2, xr) <= 1e-11 * v3_len(xr));
    assert_true(s_vdist(v2, vr) <= 1e-11 * v3_len(vr));

    /* h = 0 leaves the state untouched. */
    vec3_t x3 = x0, v3v = v0;
    dyn_drag_step(&x3, &v3v, u, a, 5, 0);
    assert_memory_equal(&x3, &x0, sizeof x0);
    assert_memory_equal(&v3v, &v0, sizeof v0);
}

/* ---- curl noise ---------------------------------------------------------------------------- */

static void test_curl_noise_divergence_free(void **state)
{
    (void)state;
    const double scale = 0.7, speed = 0.3, e = 1e-5;
    const unsigned seed = 42;
    rng_t r;
    rng_init(&r, 99, 0, 0, 0);
    double worst = 0, diag_sum = 0, u2 = 0;
    const int npts = 400;
    for (int n = 0; n < npts; n++) {
        vec3_t p = v3(10 * rng_uniform(&r) - 5, 10 * rng_uniform(&r) - 5, 10 * rng_uniform(&r) - 5);
        double t = 10 * rng_uniform(&r);
        double J[3][3], fro = 0;
        for (int j = 0; j < 3; j++) {
            vec3_t dp = v3(j == 0 ? e : 0, j == 1 ? e : 0, j == 2 ? e : 0);
            vec3_t up = dyn_curl_noise(v3_add(p, dp), t, scale, speed, seed);
            vec3_t um = dyn_curl_noise(v3_sub(p, dp), t, scale, speed, seed);
            J[0][j] = (up.x - um.x) / (2 * e);
            J[1][j] = (up.y - um.y) / (2 * e);
            J[2][j] = (up.z - um.z) / (2 * e);
        }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) fro += J[i][j] * J[i][j];
        fro = sqrt(fro);
        double div = J[0][0] + J[1][1] + J[2][2];
        diag_sum += fabs(J[0][0]) + fabs(J[1][1]) + fabs(J[2][2]);
        assert_true(fro > 0);
        if (fabs(div) / fro > worst) worst = fabs(div) / fro;
        vec3_t u = dyn_curl_noise(p, t, scale, speed, seed);
        u2 += v3_dot(u, u);
    }
    print_message("curl noise: worst |div|/|J| = %.3g, mean |J_ii| sum = %.3g, RMS |u| = %.3f\n",
                  worst, diag_sum / npts, sqrt(u2 / npts));
    assert_true(worst < 1e-7);
    assert_true(diag_sum / npts > 1.0);     /* the diagonal terms do cancel, not vanish */
    assert_true(sqrt(u2 / npts) > 0.7 && sqrt(u2 / npts) < 1.3);

    /* The field evolves in time and depends on the seed. */
    vec3_t p = v3(0.1, 0.2, 0.3);
    assert_true(s_vdist(dyn_curl_noise(p, 0, scale, speed, seed), dyn_curl_noise(p, 1, scale, speed, seed)) > 1e-3);
    assert_true(s_vdist(dyn_curl_noise(p, 0, scale, speed, seed), dyn_curl_noise(p, 0, scale, speed, seed + 1)) > 1e-3);
}

/* With a huge drag the particle's velocity after one step is the flow it was pulled into,
 * which ties the simulation's turbulence to dyn_curl_noise and dynamics.seed. */
static void test_sim_uses_curl_noise(void **state)
{
    (void)state;
    scene_t s;
    s_single(&s);
    s.drag = 1e9;
    s.buoyancy = 0;
    s.turbulence = 2;
    dyn_t *d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    dyn_advance_to(d, s.dt);
    vec3_t v;
    assert_int_equal(dyn_positions(d, NULL, NULL, &v, 1), 1);
    vec3_t ur = v3_madd(s.wind, dyn_curl_noise(s.emit_pos, 0, s.turb_scale, s.turb_speed, s.dyn_seed), 2);
    assert_true(s_vdist(v, ur) <= 1e-12 * v3_len(ur));
    dyn_free(d);
}

/* ---- emission, deaths ---------------------------------------------------------------------- */

static size_t s_alive_after(scene_t *s, double T)
{
    dyn_t *d = dyn_new(s, NULL, 0);
    assert_non_null(d);
    dyn_advance_to(d, T);
    size_t n = dyn_alive(d);
    dyn_free(d);
    return n;
}

/* Particle i is born at i / rate, and one born at or before t exists at t: after T with no
 * deaths, alive = #{i >= 0 : i / rate <= T} = floor(rate T) + 1. */
static void test_emission_count(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.lifetime = INFINITY;
    s.world_radius = INFINITY;
    s.rate = 10;
    assert_int_equal(s_alive_after(&s, 2.35), 24);
    s.rate = 4;
    assert_int_equal(s_alive_after(&s, 0.5), 3);    /* birth exactly at T counts */
    assert_int_equal(s_alive_after(&s, 0), 1);      /* particle 0 at time 0 */
    s.rate = 0;
    assert_int_equal(s_alive_after(&s, 10), 0);

    /* Frames that do not fall on dt, ids 0..n-1 ascending. */
    s.rate = 7.3;
    dyn_t *d = dyn_new(&s, NULL, 0);
    for (int f = 1; f <= 48; f++) dyn_advance_to(d, f / 24.0);
    assert_int_equal(dyn_alive(d), 15);     /* floor(14.6) + 1 */
    uint32_t id[32];
    assert_int_equal(dyn_positions(d, id, NULL, NULL, 32), 15);
    for (uint32_t i = 0; i < 15; i++) assert_int_equal(id[i], i);
    assert_int_equal(dyn_positions(d, id, NULL, NULL, 4), 4);
    dyn_free(d);

    s.rate = 0;
    d = dyn_new(&s, NULL, 0);
    dyn_advance_to(d, 1);
    pset_t ps;
    pset_init(&ps);
    dyn_export(d, &ps);
    assert_int_equal(ps.n, 0);
    assert_int_equal(ps.nsteps, 1);
    pset_free(&ps);
    dyn_free(d);
}

/* No forces: x = emit_pos + emit_vel (T - i / rate) exactly, whatever dt, so a particle born
 * inside a step is integrated from its birth time only. */
static void test_emission_ballistic(void **state)
{
    (void)state;
    const double dts[] = {0.01, 0.003, 0.7};
    for (size_t c = 0; c < 3; c++) {
        scene_t s;
        s_scene(&s);
        s.dt = dts[c];
        s.drag = s.buoyancy = s.turbulence = 0;
        s.emit_radius = s.emit_jitter = 0;
        s.emit_vel = v3(0.5, 2, -1);
        s.rate = 9;
        s.world_radius = s.lifetime = INFINITY;
        dyn_t *d = dyn_new(&s, NULL, 0);
        for (int f = 1; f <= 30; f++) dyn_advance_to(d, f / 24.0);
        uint32_t id[64];
        vec3_t x[64];
        size_t n = dyn_positions(d, id, x, NULL, 64);
        assert_int_equal(n, (size_t)floor(9 * 30 / 24.0) + 1);
        for (size_t i = 0; i < n; i++) {
            vec3_t xr = v3_madd(s.emit_pos, s.emit_vel, 30 / 24.0 - id[i] / 9.0);
            assert_true(s_vdist(x[i], xr) <= 1e-12 * v3_len(xr));
        }
        dyn_free(d);
    }
}

static void test_deaths(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.world_radius = INFINITY;
    s.rate = 10;
    s.lifetime = 0.35;
    /* alive iff 2 - i/10 < 0.35, i <= 20: i = 17..20 */
    dyn_t *d = dyn_new(&s, NULL, 0);
    dyn_advance_to(d, 2);
    uint32_t id[8];
    assert_int_equal(dyn_positions(d, id, NULL, NULL, 8), 4);
    for (uint32_t i = 0; i < 4; i++) assert_int_equal(id[i], 17 + i);
    dyn_free(d);

    /* Straight out at 10 units/s with world_radius 1.05: at T = 5 only ages 0 and 0.1 remain. */
    s_scene(&s);
    s.drag = s.buoyancy = s.turbulence = 0;
    s.emit_radius = s.emit_jitter = 0;
    s.emit_vel = v3(10, 0, 0);
    s.rate = 10;
    s.lifetime = INFINITY;
    s.world_radius = 1.05;
    d = dyn_new(&s, NULL, 0);
    for (int f = 1; f <= 50; f++) dyn_advance_to(d, f / 10.0);
    vec3_t x[8];
    assert_int_equal(dyn_positions(d, id, x, NULL, 8), 2);
    assert_int_equal(id[0], 49);
    assert_int_equal(id[1], 50);
    for (int i = 0; i < 2; i++) assert_true(s_vdist(x[i], s.emit_pos) <= s.world_radius);
    dyn_free(d);
}

/* ---- determinism, export ------------------------------------------------------------------- */

static void s_run_export(const scene_t *s, pset_t *ps)
{
    dyn_t *d = dyn_new(s, NULL, 0);
    assert_non_null(d);
    for (int f = 1; f <= 20; f++) dyn_advance_to(d, f / s->fps);
    dyn_export(d, ps);
    dyn_free(d);
}

static void test_determinism(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.rate = 50;
    pset_t a, b, c;
    pset_init(&a);
    pset_init(&b);
    pset_init(&c);
    s_run_export(&s, &a);
    s_run_export(&s, &b);
    assert_true(a.n > 100);
    assert_int_equal(a.n, b.n);
    assert_int_equal(a.nsteps, b.nsteps);
    assert_memory_equal(a.x, b.x, a.n * sizeof(float));
    assert_memory_equal(a.y, b.y, a.n * sizeof(float));
    assert_memory_equal(a.z, b.z, a.n * sizeof(float));
    assert_memory_equal(a.t, b.t, a.n * sizeof(float));
    assert_memory_equal(a.id, b.id, a.n * sizeof(uint32_t));
    assert_memory_equal(a.step_t, b.step_t, sizeof a.step_t);
    assert_memory_equal(&a.tc, &b.tc, sizeof a.tc);
    assert_memory_equal(&a.step_dt, &b.step_dt, sizeof a.step_dt);

    s.dyn_seed++;
    s_run_export(&s, &c);
    assert_int_equal(a.n, c.n);     /* births depend on rate only */
    assert_memory_equal(a.id, c.id, a.n * sizeof(uint32_t));
    assert_memory_not_equal(a.x, c.x, a.n * sizeof(float));
    pset_free(&a);
    pset_free(&b);
    pset_free(&c);
}

#define S_FRAMES 7

static void test_export_history(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.fps = 10;
    s.rate = 10;
    s.lifetime = 0.35;
    s.history = 3;
    dyn_t *d = dyn_new(&s, NULL, 0);
    uint32_t id[S_FRAMES][16];
    vec3_t x[S_FRAMES][16];
    size_t n[S_FRAMES];
    double T[S_FRAMES];
    for (int f = 0; f < S_FRAMES; f++) {
        T[f] = (f + 1) / s.fps;
        dyn_advance_to(d, T[f]);
        assert_true(dyn_time(d) == T[f]);
        n[f] = dyn_positions(d, id[f], x[f], NULL, 16);
        /* alive at T: i / rate <= T and T - i / rate < lifetime */
        size_t want = 0;
        for (uint32_t i = 0; i <= 100; i++)
            if (i / s.rate <= T[f] && T[f] - i / s.rate < s.lifetime) assert_int_equal(id[f][want++], i);
        assert_int_equal(n[f], want);
    }
    pset_t ps;
    pset_init(&ps);
    dyn_export(d, &ps);
    assert_int_equal(ps.nsteps, 3);
    assert_true(ps.tc == T[S_FRAMES - 1]);
    assert_true(ps.step_dt == T[S_FRAMES - 1] - T[S_FRAMES - 2]);
    size_t k = 0;
    for (int j = 0; j < ps.nsteps; j++) {
        int f = S_FRAMES - 1 - j;
        assert_true(ps.step_t[j] == (float)T[f]);
        for (size_t i = 0; i < n[f]; i++, k++) {
            assert_true(k < ps.n);
            assert_true(ps.t[k] == ps.step_t[j]);
            assert_int_equal(ps.id[k], id[f][i]);
            assert_true(ps.x[k] == (float)x[f][i].x);
            assert_true(ps.y[k] == (float)x[f][i].y);
            assert_true(ps.z[k] == (float)x[f][i].z);
        }
    }
    assert_int_equal(k, ps.n);

    /* Advancing to the current time records another sample at the same time. */
    dyn_advance_to(d, T[S_FRAMES - 1]);
    dyn_export(d, &ps);
    assert_int_equal(ps.nsteps, 3);
    assert_true(ps.step_dt == 0);
    assert_int_equal(ps.n, 2 * n[S_FRAMES - 1] + n[S_FRAMES - 2]);
    dyn_free(d);

    /* Fewer samples than history; one sample gives step_dt = 1/fps. */
    s.history = 64;
    d = dyn_new(&s, NULL, 0);
    dyn_export(d, &ps);
    assert_int_equal(ps.nsteps, 0);
    assert_int_equal(ps.n, 0);
    dyn_advance_to(d, 0.1);
    dyn_export(d, &ps);
    assert_int_equal(ps.nsteps, 1);
    assert_true(ps.step_dt == 1 / s.fps);
    for (int f = 2; f <= 5; f++) dyn_advance_to(d, f / 10.0);
    dyn_export(d, &ps);
    assert_int_equal(ps.nsteps, 5);
    pset_free(&ps);
    dyn_free(d);
}

static void test_bad_params(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    dyn_t *d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    dyn_free(d);
    dyn_free(NULL);
    char err[256];
    s.dt = 0;
    assert_null(dyn_new(&s, err, sizeof err));
    assert_non_null(strstr(err, "dynamics.dt"));
    s.dt = NAN;
    assert_null(dyn_new(&s, NULL, 0));
    s_scene(&s);
    s.history = 0;
    assert_null(dyn_new(&s, err, sizeof err));
    assert_non_null(strstr(err, "gas.history must be 1..64"));
    s.history = PSET_MAX_STEPS + 1;
    assert_null(dyn_new(&s, NULL, 0));
    s.history = PSET_MAX_STEPS;
    d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    dyn_free(d);
    s_scene(&s);
    s.rate = -1;
    assert_null(dyn_new(&s, NULL, 0));
    s_scene(&s);
    s.turb_scale = 0;
    assert_null(dyn_new(&s, err, sizeof err));
    assert_non_null(strstr(err, "dynamics.turb_scale"));
    s.turbulence = 0;   /* no turbulence: the scale is unused */
    d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    dyn_free(d);
}

/* ---- convergence, extremes ----------------------------------------------------------------- */

static vec3_t s_track(const scene_t *s0, double dt, double T)
{
    scene_t s = *s0;
    s.dt = dt;
    dyn_t *d = dyn_new(&s, NULL, 0);
    dyn_advance_to(d, T);
    vec3_t x;
    assert_int_equal(dyn_positions(d, NULL, &x, NULL, 1), 1);
    dyn_free(d);
    return x;
}

static void test_convergence(void **state)
{
    (void)state;
    scene_t s;
    s_single(&s);
    s.drag = 2;
    s.buoyancy = 1;
    s.turbulence = 1.5;
    s.turb_speed = 0.5;
    s.wind = v3(0.3, 0, 0);
    const double T = 2, dts[] = {0.01, 0.005, 0.0025, 0.00125, 0.000625};
    const int m = 5;
    vec3_t ref = s_track(&s, 1e-6, T);
    double le[5], sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (int i = 0; i < m; i++) {
        double e = s_vdist(s_track(&s, dts[i], T), ref);
        le[i] = log(e);
        double lx = log(dts[i]);
        sx += lx;
        sy += le[i];
        sxx += lx * lx;
        sxy += lx * le[i];
        if (i > 0) {
            print_message("dt %.4g  error %.3e  order %.3f\n", dts[i], e, (le[i - 1] - le[i]) / log(2.0));
            assert_true(le[i] < le[i - 1]);
        } else {
            print_message("dt %.4g  error %.3e\n", dts[i], e);
        }
    }
    double order = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    print_message("fitted convergence order %.3f\n", order);
    assert_true(order > 0.8);
}

static void test_extremes(void **state)
{
    (void)state;
    scene_t s;
    s_single(&s);
    s.buoyancy = 1e6;
    s.drag = 0.5;
    dyn_t *d;
    vec3_t x, v;

    /* 1e6 steps of 1e-6 s, then 100 steps of 1 s. The exact steps compose, so without
     * turbulence both land on the closed form from birth (particle 0: t = 0, x0 = emit_pos,
     * v0 = emit_vel) and reach the terminal velocity w = wind + (b / k) up. With turbulence the
     * flow is wind + turbulence * curl, and |curl| <= 8 sqrt(2/8) = 4 (eight modes of
     * amplitude sqrt(2/8)): v stays within 4 turbulence of the turbulence-free v, and x within
     * 4 turbulence t. */
    const double dts[] = {1e-6, 1};
    const double t_end[] = {1, 100};
    for (int c = 0; c < 2; c++) {
        for (int turb = 0; turb <= 1; turb++) {
            s.dt = dts[c];
            s.turbulence = turb;
            d = dyn_new(&s, NULL, 0);
            if (c == 0) dyn_advance_to(d, t_end[c]);
            else for (int f = 1; f <= 100; f++) dyn_advance_to(d, f);
            assert_int_equal(dyn_positions(d, NULL, &x, &v, 1), 1);
            assert_true(s_finite(x) && s_finite(v));
            vec3_t xr, vr, a = v3(0, s.buoyancy, 0);
            s_closed(s.emit_pos, s.emit_vel, s.wind, a, s.drag, t_end[c], &xr, &vr);
            if (turb == 0) {
                assert_true(s_vdist(x, xr) <= 1e-9 * v3_len(xr));
                assert_true(s_vdist(v, vr) <= 1e-9 * v3_len(vr));
            } else {
                assert_true(s_vdist(v, vr) <= 4 * s.turbulence);
                assert_true(s_vdist(x, xr) <= 4 * s.turbulence * t_end[c]);
            }
            if (c == 1) {   /* k t = 50: e^-50 of the start is left, so v is terminal */
                vec3_t term = v3_madd(s.wind, v3(0, 1, 0), s.buoyancy / s.drag);
                assert_true(s_vdist(v, term) <= (turb ? 4 * s.turbulence : 1e-12 * v3_len(term)));
            }
            dyn_free(d);
        }
    }

    /* k*dt from 1e-6 to 1e4: finite, and the stiff ones sit at the terminal velocity. */
    s_single(&s);
    s.turbulence = 0;
    s.buoyancy = 1e6;
    s.dt = 0.01;
    for (double kdt = 1e-6; kdt <= 1e4 * 1.001; kdt *= 10) {
        s.drag = kdt / s.dt;
        d = dyn_new(&s, NULL, 0);
        dyn_advance_to(d, 1);
        assert_int_equal(dyn_positions(d, NULL, &x, &v, 1), 1);
        assert_true(s_finite(x) && s_finite(v));
        if (kdt >= 10) {
            vec3_t term = v3_madd(s.wind, v3(0, s.buoyancy, 0), 1 / s.drag);
            assert_true(s_vdist(v, term) <= 1e-9 * v3_len(term));
        }
        dyn_free(d);
    }

    /* Everything leaves a small world at once: survivors are inside it and finite. */
    s_scene(&s);
    s.rate = 1000;
    s.buoyancy = 1e6;
    s.emit_vel = v3(1e3, 0, 0);
    s.world_radius = 1;
    s.dt = 1;
    d = dyn_new(&s, NULL, 0);
    for (int f = 1; f <= 10; f++) dyn_advance_to(d, f * 0.5);
    vec3_t xs[8];
    size_t n = dyn_positions(d, NULL, xs, NULL, 8);
    assert_true(n <= 1);    /* only one born exactly at the step end */
    for (size_t i = 0; i < n; i++) assert_true(s_finite(xs[i]) && s_vdist(xs[i], s.emit_pos) <= 1);
    pset_t ps;
    pset_init(&ps);
    dyn_export(d, &ps);
    for (size_t i = 0; i < ps.n; i++) assert_true(isfinite(ps.x[i]) && isfinite(ps.y[i]) && isfinite(ps.z[i]));
    pset_free(&ps);
    dyn_free(d);
}

/* ---- the vector loop: against the scalar functions, libm, and any number of threads --------- */

/* One particle stepped by hand with the scalar dyn_curl_noise and dyn_drag_step, sub-step by
 * sub-step as dyn_advance_to splits a frame, gives the simulation's bits. */
static void test_block_matches_scalar(void **state)
{
    (void)state;
    scene_t s;
    s_single(&s);
    s.emit_jitter = 0.4;
    dyn_t *d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    dyn_advance_to(d, 0);
    vec3_t x, v, a = v3(0, s.buoyancy, 0);
    assert_int_equal(dyn_positions(d, NULL, &x, &v, 1), 1);
    double t = 0;
    for (int f = 1; f <= 30; f++) {
        double t_end = f / s.fps, span = t_end - t, nd = ceil(span / s.dt - 1e-9), h = span / nd;
        double ta = t;
        for (int j = 1; j <= (int)nd; j++) {
            double tb = j == (int)nd ? t_end : t + j * h;
            vec3_t u = v3_madd(s.wind, dyn_curl_noise(x, ta, s.turb_scale, s.turb_speed, s.dyn_seed),
                               s.turbulence);
            dyn_drag_step(&x, &v, u, a, s.drag, tb - ta);
            ta = tb;
        }
        t = t_end;
        dyn_advance_to(d, t_end);
    }
    vec3_t xs, vs;
    assert_int_equal(dyn_positions(d, NULL, &xs, &vs, 1), 1);
    assert_memory_equal(&xs, &x, sizeof x);
    assert_memory_equal(&vs, &v, sizeof v);
    dyn_free(d);
}

/* Blocks of four particles that all lived before a frame take the vector loop's whole-block
 * path (the machine's widest clone): the first 64 particles, born in the first sub-step,
 * stepped by hand with the scalar dyn_curl_noise and dyn_drag_step from frame 1 on, give the
 * simulation's bits in every frame, through the frames where nobody dies (the arrays stay in
 * place: no particle is older than the lifetime before frame 20) and those with deaths (the
 * survivors move), and they die in the simulation's frame. */
static void test_blocks_match_scalar(void **state)
{
    (void)state;
    enum { N = 64 };
    scene_t s;
    s_single(&s);
    s.rate = 1e4;                       /* births 1e-4 s apart: the first 64 in the first sub-step */
    s.emit_radius = 0.3;
    s.emit_jitter = 0.4;
    s.lifetime = 0.8;                   /* they die in frame 20, (0.79, 0.83] */
    dyn_t *d = dyn_new(&s, NULL, 0);
    assert_non_null(d);
    double t = 1 / s.fps;
    dyn_advance_to(d, 0);
    dyn_advance_to(d, t);
    uint32_t id[N];
    vec3_t x[N], v[N], a = v3(0, s.buoyancy, 0);
    assert_int_equal(dyn_positions(d, id, x, v, N), N);
    int dead[N] = {0}, ndead = 0;
    for (int f = 2; f <= 24; f++) {
        double t_end = f / s.fps, span = t_end - t, nd = ceil(span / s.dt - 1e-9), h = span / nd;
        for (int i = 0; i < N; i++) {
            double ta = t;
            for (int j = 1; j <= (int)nd && !dead[i]; j++) {
                double tb = j == (int)nd ? t_end : t + j * h;
                vec3_t u = v3_madd(s.wind, dyn_curl_noise(x[i], ta, s.turb_scale, s.turb_speed, s.dyn_seed),
                                   s.turbulence);
                dyn_drag_step(&x[i], &v[i], u, a, s.drag, tb - ta);
                ta = tb;
                if (!(tb - id[i] / s.rate < s.lifetime)) {
                    dead[i] = f;
                    ndead++;
                }
            }
        }
        dyn_advance_to(d, t_end);
        t = t_end;
        uint32_t gid[N];
        vec3_t gx[N], gv[N];
        size_t m = dyn_positions(d, gid, gx, gv, N), k = 0;
        for (int i = 0; i < N; i++) {
            if (dead[i]) continue;
            assert_true(k < m);
            assert_int_equal(gid[k], id[i]);
            assert_memory_equal(&gx[k], &x[i], sizeof x[i]);
            assert_memory_equal(&gv[k], &v[i], sizeof v[i]);
            k++;
        }
        if (ndead == N) assert_true(m == 0 || gid[0] >= N);   /* the dead are gone from the simulation */
    }
    assert_int_equal(ndead, N);
    for (int i = 0; i < N; i++) assert_int_equal(dead[i], 20);
    dyn_free(d);
}

/* cos(2 pi x) in long double, the reference: x reduced to [-1/2, 1/2] exactly first. */
static long double s_cos_turns_ref(double f)
{
    return cosl(2.0L * 3.14159265358979323846264338327950288L * remainderl(f, 1.0L));
}

/* dyn_cos_turns against cos(2 pi f) in long double: within 2.5e-10 (the polynomial's 2.2e-10)
 * where the vector code computes (8 |f| <= 2^50, all eight modes at f), at the turns' halves
 * and quarters, and libm's cos(2 pi remainder(f, 1)) beyond; NaN for NaN and infinities. A
 * coefficient off in its 10th digit fails it. */
static void test_cos_accuracy(void **state)
{
    (void)state;
    rng_t r;
    rng_init(&r, 3, 0, 0, 0);
    double worst = 0;
    const double range[] = {0.5, 16, 1e4, 1e9, 0x1p46};
    for (int k = 0; k < 5; k++)
        for (int i = 0; i < 200000; i++) {
            double f = (2 * rng_uniform(&r) - 1) * range[k];
            double e = (double)fabsl((long double)dyn_cos_turns(f) - s_cos_turns_ref(f));
            if (e > worst) worst = e;
        }
    for (int i = -8; i <= 8; i++) {     /* multiples of a quarter turn, where the reduction ties */
        double e = (double)fabsl((long double)dyn_cos_turns(i / 4.0) - s_cos_turns_ref(i / 4.0));
        if (e > worst) worst = e;
    }
    printf("dyn_cos_turns: largest error against cos(2 pi f) %.3g\n", worst);
    assert_true(worst < 2.5e-10);
    assert_true(worst > 1e-10);   /* the polynomial's error, not a cosine that stopped computing */
    for (double f = 0x1p48 + 0.25; f < 1e300; f *= 1000) {
        double c = cos(2.0 * M_PI * remainder(f, 1.0)), m = cos(2.0 * M_PI * remainder(-f, 1.0));
        assert_memory_equal(&(double){dyn_cos_turns(f)}, &c, sizeof c);
        assert_memory_equal(&(double){dyn_cos_turns(-f)}, &m, sizeof m);
    }
    assert_true(isnan(dyn_cos_turns(NAN)));
    assert_true(isnan(dyn_cos_turns(INFINITY)));
}

/* Runs s for frames 1..nf on par (NULL: the caller's thread), the first skip of them through
 * dyn_skip_to, exports the last frame's set into ps and returns the number alive; with id
 * non-NULL, every living particle's id, position and velocity (fewer than cap) too. */
static size_t s_run_on(const scene_t *s, par_t *par, int nf, int skip, uint32_t *id, vec3_t *x,
                       vec3_t *v, size_t cap, pset_t *ps)
{
    dyn_t *d = dyn_new(s, NULL, 0);
    assert_non_null(d);
    dyn_set_par(d, par);
    dyn_advance_to(d, 0);
    for (int f = 1; f <= nf; f++) (f <= skip ? dyn_skip_to : dyn_advance_to)(d, f / s->fps);
    size_t n = dyn_alive(d);
    if (id) {
        assert_true(n < cap);
        assert_int_equal(dyn_positions(d, id, x, v, cap), n);
    }
    dyn_export(d, ps);
    dyn_free(d);
    return n;
}

/* Thousands of particles a frame, born inside the frames, dying by age and by distance (far
 * fewer live than rate * lifetime). */
static void s_churn(scene_t *s)
{
    s_scene(s);
    s->rate = 12000;
    s->lifetime = 0.4;
    s->world_radius = 0.6;
    s->emit_jitter = 2;
}

/* The steps before a frame's history may skip their samples (anim_frame's pre-roll): with
 * births, deaths by age and by distance on the way (so the survivors move without a sample
 * too), the frame's set is the same bits; a frame of the history skipped shows. */
static void test_skip_to_same_set(void **state)
{
    (void)state;
    scene_t s;
    s_churn(&s);
    s.history = 4;
    enum { NF = 16 };
    char err[128];
    par_t *par = par_new(2, "test", err, sizeof err);
    assert_non_null(par);
    pset_t all, skip, short_;
    pset_init(&all);
    pset_init(&skip);
    pset_init(&short_);
    size_t n0 = s_run_on(&s, par, NF, 0, NULL, NULL, NULL, 0, &all);
    assert_true(n0 > 2500);
    assert_int_equal(s_run_on(&s, par, NF, NF - s.history, NULL, NULL, NULL, 0, &skip), n0);
    assert_int_equal(skip.n, all.n);
    assert_int_equal(skip.nsteps, s.history);
    assert_int_equal(skip.nsteps, all.nsteps);
    assert_memory_equal(skip.step_t, all.step_t, (size_t)all.nsteps * sizeof *all.step_t);
    assert_true(skip.tc == all.tc && skip.step_dt == all.step_dt);
    assert_memory_equal(skip.id, all.id, all.n * sizeof *all.id);
    assert_memory_equal(skip.x, all.x, all.n * sizeof *all.x);
    assert_memory_equal(skip.y, all.y, all.n * sizeof *all.y);
    assert_memory_equal(skip.z, all.z, all.n * sizeof *all.z);
    assert_memory_equal(skip.t, all.t, all.n * sizeof *all.t);
    assert_int_equal(s_run_on(&s, par, NF, NF - s.history + 1, NULL, NULL, NULL, 0, &short_), n0);
    /* Its oldest sample is the start's (t = 0), not frame NF - history + 1's. */
    assert_int_equal(short_.nsteps, s.history);
    assert_true(short_.step_t[s.history - 1] == 0 && all.step_t[s.history - 1] > 0);
    assert_true(short_.n != all.n);
    pset_free(&all);
    pset_free(&skip);
    pset_free(&short_);
    par_free(par);
}

/* Thousands of particles (several chunks), deaths by age and by distance, births inside the
 * frames: 1, 2, 3 and 7 threads give the same bits, positions and velocities in double. */
static void test_threads_bitwise(void **state)
{
    (void)state;
    scene_t s;
    s_churn(&s);
    enum { CAP = 12000 };
    uint32_t *id0 = malloc(CAP * sizeof *id0), *id = malloc(CAP * sizeof *id);
    vec3_t *x0 = malloc(CAP * sizeof *x0), *v0 = malloc(CAP * sizeof *v0);
    vec3_t *x = malloc(CAP * sizeof *x), *v = malloc(CAP * sizeof *v);
    assert_true(id0 && id && x0 && v0 && x && v);
    pset_t p0, p;
    pset_init(&p0);
    pset_init(&p);
    size_t n0 = s_run_on(&s, NULL, 20, 0, id0, x0, v0, CAP, &p0);
    printf("%zu particles alive\n", n0);
    assert_true(n0 > 2500);
    /* deaths by distance too: far fewer live than rate * lifetime */
    assert_true(n0 < 0.9 * s.rate * s.lifetime);
    const int counts[] = {1, 2, 3, 7};
    for (int k = 0; k < 4; k++) {
        char err[128];
        par_t *par = par_new(counts[k], "test", err, sizeof err);
        assert_non_null(par);
        assert_int_equal(par_threads(par), counts[k]);
        size_t n = s_run_on(&s, par, 20, 0, id, x, v, CAP, &p);
        par_free(par);
        assert_int_equal(n, n0);
        assert_memory_equal(id, id0, n * sizeof *id);
        assert_memory_equal(x, x0, n * sizeof *x);
        assert_memory_equal(v, v0, n * sizeof *v);
        assert_int_equal(p.n, p0.n);
        assert_memory_equal(p.x, p0.x, p.n * sizeof *p.x);
        assert_memory_equal(p.t, p0.t, p.n * sizeof *p.t);
    }
    pset_free(&p0);
    pset_free(&p);
    free(id0);
    free(id);
    free(x0);
    free(v0);
    free(x);
    free(v);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_drag_closed_form),
        cmocka_unit_test(test_drag_stiff_bounded),
        cmocka_unit_test(test_drag_ballistic_limit),
        cmocka_unit_test(test_curl_noise_divergence_free),
        cmocka_unit_test(test_sim_uses_curl_noise),
        cmocka_unit_test(test_emission_count),
        cmocka_unit_test(test_emission_ballistic),
        cmocka_unit_test(test_deaths),
        cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_export_history),
        cmocka_unit_test(test_bad_params),
        cmocka_unit_test(test_convergence),
        cmocka_unit_test(test_extremes),
        cmocka_unit_test(test_block_matches_scalar),
        cmocka_unit_test(test_blocks_match_scalar),
        cmocka_unit_test(test_cos_accuracy),
        cmocka_unit_test(test_threads_bitwise),
        cmocka_unit_test(test_skip_to_same_set),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
