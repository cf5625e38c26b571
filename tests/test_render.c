/* test_render.c: the renderer end to end in one process: tile invariance (bitwise), visible
 * smoke, work left out when the scene does not need it, and extreme inputs, finite and at their
 * known limits (opaque gas, rays exactly through particles, R -> 0, history 64). */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "master/anim.h"
#include "worker/gas.h"
#include "worker/kdtree.h"
#include "common/pset.h"
#include "worker/render.h"
#include "common/errsum.h"
#include "common/rng.h"
#include "common/scene.h"
#include "common/tiles.h"
#include "common/xalloc.h"

/* A small frame of the default teepee scene. */
static void s_small_scene(scene_t *s, int w, int h, int spp)
{
    scene_defaults(s);
    s->width = w;
    s->height = h;
    s->spp = spp;
}

static float *s_render(const scene_t *s, int frame, int tile, render_stats_t *st)
{
    anim_t *a = anim_new(s);
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(anim_frame(a, frame, &ps, NULL, 0), 0);
    render_frame_t *rf = render_frame_new(s, &ps, frame, NULL, 0);
    assert_non_null(rf);
    float *rgba = xmalloc((size_t)s->width * s->height * 4 * sizeof(float));
    assert_int_equal(render_frame_tiled(rf, tile, rgba, st, NULL, NULL), 0);
    render_frame_free(rf);
    pset_free(&ps);
    anim_free(a);
    return rgba;
}

static void s_assert_finite(const float *rgba, size_t n, float hi)
{
    for (size_t i = 0; i < n; i++) {
        assert_true(isfinite(rgba[i]));
        assert_true(rgba[i] >= 0.0f && rgba[i] <= hi);
    }
}

/* Every mode and shortcut: a whole-frame tile, 7-pixel tiles and tiles traced in reverse
 * order into their own buffers give the same bits; another seed gives other bits. */
static void test_tile_invariance(void **state)
{
    (void)state;
    for (int mode = 0; mode < 8; mode++) {
        scene_t s;
        s_small_scene(&s, 61, 45, 3);
        s.transmittance = mode & 1 ? SCENE_TRANS_CYLINDER : SCENE_TRANS_ANALYTIC;
        s.light_cache = mode & 2 ? SCENE_CACHE_OFF : SCENE_CACHE_ON;
        s.knn_cutoff = !(mode & 4);
        size_t bytes = (size_t)s.width * s.height * 4 * sizeof(float);
        render_stats_t a = {0}, b = {0};
        /* One tile for the whole frame, at the largest --tile: its buffer fits the image. */
        float *whole = s_render(&s, 40, 16384, &a);
        float *sevens = s_render(&s, 40, 7, &b);
        assert_true(a.gas_rays > 0);
        assert_memory_equal(whole, sevens, bytes);

        /* Tiles traced in reverse order, each into its own buffer, stitch to the same bits. */
        anim_t *an = anim_new(&s);
        pset_t ps;
        pset_init(&ps);
        anim_frame(an, 40, &ps, NULL, 0);
        render_frame_t *rf = render_frame_new(&s, &ps, 40, NULL, 0);
        float *rev = xcalloc((size_t)s.width * s.height * 4, sizeof(float));
        int n = tiles_count(s.width, s.height, 13);
        for (int i = n - 1; i >= 0; i--) {
            tile_rect_t r = tiles_rect(s.width, s.height, 13, i);
            float *buf = xmalloc((size_t)r.w * r.h * 4 * sizeof(float));
            assert_int_equal(render_tile(rf, r.x0, r.y0, r.w, r.h, buf, NULL), 0);
            tiles_blit(rev, s.width, buf, r);
            free(buf);
        }
        assert_memory_equal(whole, rev, bytes);
        /* A rectangle outside the image is refused. */
        float px[4];
        assert_int_equal(render_tile(rf, s.width, 0, 1, 1, px, NULL), -1);
        render_frame_free(rf);
        /* The negative control: another seed changes the pixels. */
        s.seed = 2;
        float *other = s_render(&s, 40, 16, NULL);
        assert_true(memcmp(whole, other, bytes) != 0);
        pset_free(&ps);
        anim_free(an);
        free(rev);
        free(whole);
        free(sevens);
        free(other);
    }
}

/* The light cache's grids stay within a frame's budget whatever the scene: 64 time steps, four
 * lights and a kernel so narrow that half-width nodes would need billions (this took 4.4 GB and
 * 10 s for an 8x8 frame before the budget). With on the grids are made coarser; auto leaves
 * the cache off rather than change its spacing; the frame still renders. */
static void test_light_cache_budget(void **state)
{
    (void)state;
    for (int on = 0; on < 2; on++) {
        scene_t s;
        s_small_scene(&s, 8, 8, 1);
        s.history = 64;
        s.k2 = 1e6;
        s.rp = 1e-4;
        s.light_cache = on ? SCENE_CACHE_ON : SCENE_CACHE_AUTO;
        for (int i = 1; i < SCENE_MAX_LIGHTS; i++) {
            s.light[i] = s.light[0];
            s.light[i].pos.x += i;
        }
        anim_t *a = anim_new(&s);
        pset_t ps;
        pset_init(&ps);
        assert_int_equal(anim_frame(a, 64, &ps, NULL, 0), 0);
        assert_int_equal(ps.nsteps, 64);
        render_frame_t *rf = render_frame_new(&s, &ps, 64, NULL, 0);
        assert_non_null(rf);
        size_t nodes = render_frame_light_nodes(rf);
        if (on) assert_true(nodes > 0 && nodes <= (size_t)1 << 23);
        else assert_true(nodes == 0);
        float *rgba = xmalloc((size_t)s.width * s.height * 4 * sizeof(float));
        assert_int_equal(render_tile(rf, 0, 0, s.width, s.height, rgba, NULL), 0);
        s_assert_finite(rgba, (size_t)s.width * s.height * 4, 1e3f);
        free(rgba);
        render_frame_free(rf);
        pset_free(&ps);
        anim_free(a);
    }
    /* The default frame's grid is the half-width one, well inside the budget. */
    scene_t s;
    s_small_scene(&s, 64, 48, 1);
    s.light_cache = SCENE_CACHE_ON;
    anim_t *a = anim_new(&s);
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(anim_frame(a, 48, &ps, NULL, 0), 0);
    render_frame_t *rf = render_frame_new(&s, &ps, 48, NULL, 0);
    assert_non_null(rf);
    size_t nodes = render_frame_light_nodes(rf);
    assert_true(nodes > 1000 && nodes < (size_t)1 << 20);
    render_frame_free(rf);
    pset_free(&ps);
    anim_free(a);
}

/* The three ways of finding an eye ray's points (the pixel block's candidates, a scan of the
 * whole step, the kd-tree), and eq. 4's neighbours found by brute force instead of the eye
 * list's window, give the same bits in every mode, also for a wide lens and for a
 * camera inside the smoke, where a block's rays diverge most; a block cone that is too narrow
 * (the bug this guards against) would lose points at the block's edges. The default camera
 * also takes k = 3, 8 and 12: the window's k nearest are chosen in vector lanes for k <= 8
 * (k = 8 and k < 8 by different merges) and one by one above, and the brute force always one
 * by one. */
static void test_search_invariance(void **state)
{
    (void)state;
    /* The last moves the whole scene a million units out, where float positions are 1/16
     * apart and the searches' segment ends are rounded by as much. (Points that the rounding
     * moves across a capsule's edge are rare in so small a frame; a targeted check with points
     * placed at the edge found misses there until the candidates' slack grew with the
     * coordinates' magnitude.) */
    static const struct { double fov, pos[3], off; } cams[] = {
        {40, {0, 2.2, 10}, 0}, {150, {0, 2.2, 10}, 0}, {100, {0.1, 2.6, 0.2}, 0},
        {100, {0.1, 2.6, 0.2}, 1e6},
    };
    static const int ks[] = {0, 3, 12};       /* 0: the scene's default */
    for (size_t c = 0; c < sizeof cams / sizeof cams[0]; c++) {
        for (int mode = 0; mode < 4 * (c == 0 ? 3 : 1); mode++) {
            scene_t s;
            s_small_scene(&s, 53, 41, 2);
            if (ks[mode / 4]) s.k = ks[mode / 4];
            s.fov = cams[c].fov;
            vec3_t off = v3(cams[c].off, 0, cams[c].off);
            s.cam_pos = v3_add(v3(cams[c].pos[0], cams[c].pos[1], cams[c].pos[2]), off);
            s.cam_look = v3_add(s.cam_look, off);
            s.emit_pos = v3_add(s.emit_pos, off);
            s.light[0].pos = v3_add(s.light[0].pos, off);
            s.teepee_base = v3_add(s.teepee_base, off);
            s.sphere_center = v3_add(s.sphere_center, off);
            s.transmittance = mode & 1 ? SCENE_TRANS_CYLINDER : SCENE_TRANS_ANALYTIC;
            s.knn_cutoff = !(mode & 2);
            anim_t *an = anim_new(&s);
            pset_t ps;
            pset_init(&ps);
            assert_int_equal(anim_frame(an, 40, &ps, NULL, 0), 0);
            size_t n = (size_t)s.width * s.height * 4;
            float *img[4];
            render_stats_t st = {0};
            for (int how = 0; how < 4; how++) {
                render_frame_t *rf = render_frame_new(&s, &ps, 40, NULL, 0);
                assert_non_null(rf);
                assert_int_equal(render_frame_set_search(rf, (render_search_t)how, NULL, 0), 0);
                img[how] = xmalloc(n * sizeof(float));
                assert_int_equal(render_frame_tiled(rf, 16, img[how], &st, NULL, NULL), 0);
                render_frame_free(rf);
            }
            assert_true(st.gas_rays > 0);
            assert_memory_equal(img[0], img[1], n * sizeof(float));
            assert_memory_equal(img[0], img[2], n * sizeof(float));
            assert_memory_equal(img[0], img[3], n * sizeof(float));     /* eq. 4 by brute force */
            for (int how = 0; how < 4; how++) free(img[how]);
            pset_free(&ps);
            anim_free(an);
        }
    }
}

/* The shortcuts trade little: against the exact path at equal seeds, render.knn_cutoff moves no
 * pixel by more than 1e-3 and render.light_cache (its depth grid) none by more than 0.01 (0.05
 * for eq. 3) and the frame's mean by under 0.5 %, and render.min_transmittance only darkens, by
 * at most its value x the light behind; each one does change the frame (so the switch is
 * live). */
static void test_shortcuts_close(void **state)
{
    (void)state;
    for (int mode = 0; mode < 2; mode++) {
        scene_t s;
        s_small_scene(&s, 48, 36, 4);
        s.transmittance = mode ? SCENE_TRANS_CYLINDER : SCENE_TRANS_ANALYTIC;
        s.light_cache = SCENE_CACHE_OFF;
        s.knn_cutoff = 0;
        float *exact = s_render(&s, 48, 16, NULL);
        s.knn_cutoff = 1;
        float *cut = s_render(&s, 48, 16, NULL);
        s.knn_cutoff = 0;
        s.light_cache = SCENE_CACHE_ON;
        float *cache = s_render(&s, 48, 16, NULL);
        size_t n = (size_t)s.width * s.height * 4;
        double dcut = 0, dcache = 0, sum_e = 0, sum_c = 0;
        int cut_differs = 0, cache_differs = 0;
        for (size_t i = 0; i < n; i++) {
            if (i % 4 == 3) continue;
            double d = fabs((double)cut[i] - exact[i]);
            if (d > dcut) dcut = d;
            if (fabs((double)cache[i] - exact[i]) > dcache) dcache = fabs((double)cache[i] - exact[i]);
            cut_differs |= cut[i] != exact[i];
            cache_differs |= cache[i] != exact[i];
            sum_e += exact[i];
            sum_c += cache[i];
        }
        assert_true(dcut < 1e-3);
        /* eq. 3's count is a step function of position, which the grid's interpolation smooths */
        assert_true(dcache < (mode ? 0.05 : 0.01));
        assert_true(fabs(sum_c - sum_e) < 0.005 * sum_e);
        assert_true(cut_differs && cache_differs);
        free(exact);
        free(cut);
        free(cache);
        /* render.min_transmittance's early stop (departure 15): the default smoke never gets
         * that opaque, so with rp = R it is made to; what the stop drops is at most
         * min_transmittance x the radiance behind, and a pixel only ever gets darker. */
        s.light_cache = SCENE_CACHE_OFF;
        s.rp = s.R;
        s.min_transmittance = 0;
        float *full = s_render(&s, 48, 16, NULL);
        s.min_transmittance = 1e-3;
        float *stop = s_render(&s, 48, 16, NULL);
        int stop_differs = 0;
        for (size_t i = 0; i < n; i++) {
            if (i % 4 == 3) continue;
            assert_true(stop[i] <= full[i]);
            assert_true(full[i] - stop[i] <= 2e-3f);
            stop_differs |= stop[i] != full[i];
        }
        assert_true(stop_differs);
        free(full);
        free(stop);
    }
}

static void test_smoke_visible(void **state)
{
    (void)state;
    scene_t s;
    s_small_scene(&s, 64, 48, 4);
    render_stats_t with = {0}, without = {0};
    float *gas = s_render(&s, 48, 16, &with);
    s.rate = 0;
    float *none = s_render(&s, 48, 16, &without);
    size_t n = (size_t)s.width * s.height * 4;
    s_assert_finite(gas, n, 100.0f);
    s_assert_finite(none, n, 100.0f);
    assert_true(with.gas_rays > 0);
    /* No gas: no spacetime work at all. */
    assert_true(without.gas_rays == 0 && without.knn_queries == 0 && without.capsule_queries == 0);
    /* The plume, above the teepee's apex in the image centre, differs clearly. */
    double diff = 0;
    int count = 0;
    for (int y = 5; y < 22; y++)
        for (int x = 24; x < 40; x++, count++)
            for (int c = 0; c < 3; c++) {
                size_t i = 4 * ((size_t)y * s.width + x) + c;
                diff += fabs(gas[i] - none[i]);
            }
    assert_true(diff / count > 0.02);
    /* The sky in the top-left corner never sees the gas: identical bits. */
    for (int y = 0; y < 3; y++)
        assert_memory_equal(gas + 4 * (size_t)y * s.width, none + 4 * (size_t)y * s.width, 3 * 4 * sizeof(float));
    free(gas);
    free(none);
}

static void test_left_out(void **state)
{
    (void)state;
    scene_t s;
    s_small_scene(&s, 48, 36, 2);
    s.light[0].intensity = 0;          /* no lights: the only searches are the eye rays' */
    render_stats_t st = {0};
    float *img = s_render(&s, 48, 16, &st);
    assert_true(st.gas_rays > 0);
    assert_true(st.capsule_queries == st.gas_rays);
    free(img);

    /* A camera looking away from the gas traces no gas rays at all. */
    s_small_scene(&s, 48, 36, 2);
    s.cam_look = v3(0, 2.2, 20);
    render_stats_t away = {0};
    img = s_render(&s, 48, 16, &away);
    assert_true(away.samples > 0 && away.gas_rays == 0 && away.knn_queries == 0);
    free(img);
}

/* Renders a 24x18 frame of a hand-made particle set; every pixel must be finite and bounded.
 * Returns the image (the caller frees it). */
static float *s_render_pset(const scene_t *s, const pset_t *ps, render_stats_t *st)
{
    render_frame_t *rf = render_frame_new(s, ps, 1, NULL, 0);
    assert_non_null(rf);
    float *rgba = xmalloc((size_t)s->width * s->height * 4 * sizeof(float));
    assert_int_equal(render_frame_tiled(rf, 8, rgba, st, NULL, NULL), 0);
    s_assert_finite(rgba, (size_t)s->width * s->height * 4, 1e6f);
    render_frame_free(rf);
    return rgba;
}

static void s_one_step_pset(pset_t *ps, double tc)
{
    pset_init(ps);
    ps->nsteps = 1;
    ps->tc = tc;
    ps->step_dt = 1.0 / 24;
    ps->step_t[0] = (float)tc;
}

/* One pixel looking down -z from the origin at a white sky, with no objects, no light, no
 * ambient and no scattering: the pixel is the eye transmittance. fov = 1e-30 degrees puts
 * every sample direction within 1e-32 of -z, so the float distance from the ray to a particle
 * on the z axis is exactly 0 (the ray passes exactly through it). */
static void s_axis_scene(scene_t *s, double fov, int spp)
{
    scene_defaults(s);
    s->width = s->height = 1;
    s->spp = spp;
    s->fov = fov;
    s->cam_pos = v3(0, 0, 0);
    s->cam_look = v3(0, 0, -1);
    s->ground_enabled = s->teepee_enabled = s->sphere_enabled = 0;
    s->sky_zenith = s->sky_horizon = v3(1, 1, 1);
    s->light[0].intensity = 0;
    s->ambient = 0;
    s->tau = 0;
    s->transmittance = SCENE_TRANS_CYLINDER;    /* the tests below switch modes themselves */
}

static void s_axis_pixel(const scene_t *s, const pset_t *ps, float px[4])
{
    render_frame_t *rf = render_frame_new(s, ps, 1, NULL, 0);
    assert_non_null(rf);
    assert_int_equal(render_tile(rf, 0, 0, 1, 1, px, NULL), 0);
    for (int c = 0; c < 3; c++) assert_true(isfinite(px[c]) && px[c] >= 0.0f);
    render_frame_free(rf);
}

/* Largest |a - f b| / (1 + b) over the colour channels of two images. */
static double s_max_rel_diff(const float *a, const float *b, size_t npix, double f)
{
    double m = 0;
    for (size_t i = 0; i < npix; i++)
        for (int c = 0; c < 3; c++) {
            double d = fabs(a[4 * i + c] - f * b[4 * i + c]) / (1.0 + b[4 * i + c]);
            if (d > m) m = d;
        }
    return m;
}

static void test_extremes(void **state)
{
    (void)state;
    scene_t s, def;
    scene_defaults(&def);
    s_small_scene(&s, 24, 18, 2);
    pset_t ps;
    render_stats_t st = {0};

    /* Every particle at one point, which is on the view axis. */
    s_one_step_pset(&ps, 1.0);
    for (uint32_t i = 0; i < 500; i++) pset_push(&ps, i, 0.0f, 2.6f, 0.0f, 1.0f);
    free(s_render_pset(&s, &ps, &st));
    /* ... and the camera sitting inside it, with the light inside too. */
    s.cam_pos = v3(0, 2.6, 0.01);
    s.cam_look = v3(0, 2.6, -5);
    s.light[0].pos = v3(0.01, 2.6, 0);
    free(s_render_pset(&s, &ps, &st));
    pset_free(&ps);

    /* The gas-free frame, for the limits below. */
    s_small_scene(&s, 24, 18, 2);
    pset_t none;
    s_one_step_pset(&none, 1.0);
    float *free_img = s_render_pset(&s, &none, &st);
    pset_free(&none);
    const size_t npix = 24 * 18;

    /* One particle exactly at the camera and one on the view axis; huge and tiny k2; R -> 0
     * with rp = R / 10 < R, and huge R. Finite with the default tau; with tau = 0 the frame is
     * the gas-free one times the eye transmittance, which has a known limit. Every eye ray
     * starts at the camera particle (s = 0, distance 0), so eq. 3 counts it on every ray:
     * exp(-(rp/R)^2) = e^-0.01 at R -> 0, where nothing else is within R of any jittered ray
     * or shadow ray; e^-(<= 2e-14) = 1 at R = 1e6. The analytic depth is
     * k2 rp^2 x (at most 2) <= 2e-6 at R -> 0: transmittance 1. */
    double k2s[] = {1e-8, 1e8};
    double Rs[] = {1e-6, 1e6};
    for (int a = 0; a < 2; a++) {
        for (int b = 0; b < 2; b++) {
            s_small_scene(&s, 24, 18, 2);
            s.k2 = k2s[a];
            s.R = Rs[b];
            s.rp = s.R < 0.1 ? s.R / 10 : 0.1;
            s_one_step_pset(&ps, 1.0);
            pset_push(&ps, 0, (float)s.cam_pos.x, (float)s.cam_pos.y, (float)s.cam_pos.z, 1.0f);
            pset_push(&ps, 1, 0.0f, 2.6f, 0.0f, 1.0f);
            for (int mode = 0; mode < 2; mode++) {
                s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
                s.tau = def.tau;
                free(s_render_pset(&s, &ps, &st));
                s.tau = 0;
                float *img = s_render_pset(&s, &ps, &st);
                if (mode == 0) {
                    double f = s.R < 0.1 ? exp(-(s.rp / s.R) * (s.rp / s.R)) : 1.0;
                    assert_true(s_max_rel_diff(img, free_img, npix, f) < 1e-6);
                } else if (s.R < 0.1) {
                    assert_true(s_max_rel_diff(img, free_img, npix, 1.0) < 1e-5);
                }
                free(img);
            }
            pset_free(&ps);
        }
    }
    free(free_img);

    /* An optical depth of 1e4: transmittance exactly 0 behind the gas, never NaN. */
    s_small_scene(&s, 24, 18, 1);
    s.rp = s.R;
    s_one_step_pset(&ps, 1.0);
    for (uint32_t i = 0; i < 10000; i++) pset_push(&ps, i, 0.0f, 2.6f, (float)(i * 1e-5), 1.0f);
    free(s_render_pset(&s, &ps, &st));
    pset_free(&ps);
    /* The same depth on one pixel whose rays all pass within 2e-4 of the column (R = rp =
     * 0.25: (rp/R)^2 = 1 per particle, 10,000 of them): the white sky behind is gone, exactly,
     * in both modes (analytic: k2 rp^2 = 0.75 per particle). */
    s_axis_scene(&s, 0.01, 4);
    s.rp = s.R;
    s_one_step_pset(&ps, 1.0);
    for (uint32_t i = 0; i < 10000; i++) pset_push(&ps, i, 0.0f, 0.0f, (float)(-1.0 - i * 1e-5), 1.0f);
    float px[4], dark[4];
    for (int mode = 0; mode < 2; mode++) {
        s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
        s_axis_pixel(&s, &ps, px);
        assert_true(px[0] == 0.0f && px[1] == 0.0f && px[2] == 0.0f);
    }
    /* Lit and scattering, the pixel is the gas's own light only: a black sky gives the same
     * bits as a white one. */
    s.transmittance = SCENE_TRANS_CYLINDER;
    s.tau = def.tau;
    s.light[0].intensity = 40;
    s.light[0].pos = v3(0, 3, 0);
    s_axis_pixel(&s, &ps, px);
    s.sky_zenith = s.sky_horizon = v3(0, 0, 0);
    s_axis_pixel(&s, &ps, dark);
    assert_true(px[0] > 0.0f);
    assert_memory_equal(px, dark, sizeof px);
    pset_free(&ps);
}

/* Adaptive sampling's extremes stay finite and end: a target no spp reaches stops every block
 * that has any error at render.max_spp (and says so), 1e-12 likewise, and a frame without gas
 * whose first round meets the target takes that one round. */
static void test_adaptive_extremes(void **state)
{
    (void)state;
    scene_t s;
    render_stats_t st;
    const uint64_t npix = 24 * 18;
    double targets[] = {1e-9, 1e-12};
    for (int t = 0; t < 2; t++) {
        s_small_scene(&s, 24, 18, 2);
        s.target_error = targets[t];
        s.max_spp = t == 0 ? 16 : 64;
        memset(&st, 0, sizeof st);
        free(s_render(&s, 40, 7, &st));
        assert_true(st.capped > npix / 2 && st.capped <= npix);
        assert_true(st.samples <= npix * (uint64_t)s.max_spp && st.samples > npix * (uint64_t)s.min_spp);
        assert_true(isfinite(render_stats_error(&st)) && render_stats_error(&st) > targets[t]);
    }
    /* No gas: the static scene's first round already meets 0.05. */
    s_small_scene(&s, 24, 18, 2);
    s.target_error = 0.05;
    pset_t none;
    s_one_step_pset(&none, 1.0);
    memset(&st, 0, sizeof st);
    free(s_render_pset(&s, &none, &st));
    assert_true(st.rounds == 0 && st.capped == 0 && st.samples == npix * (uint64_t)s.min_spp);
    assert_true(render_stats_error(&st) <= 0.05);
    /* ... and with a target it does not meet, its edges take rounds, which end. */
    s.target_error = 1e-4;
    memset(&st, 0, sizeof st);
    free(s_render_pset(&s, &none, &st));
    assert_true(st.rounds > 0 && st.samples > npix * (uint64_t)s.min_spp);
    pset_free(&none);
}

/* A frame's summed error is exact: each value adds floor(v 2^64) units of 2^-64 (checked against
 * floor and ldexp), whatever the order; NaN and values past the cap add the cap, <= 0 nothing. */
static void test_errsum_exact(void **state)
{
    (void)state;
    rng_t r;
    rng_init(&r, 7, 0, 0, 0);
    double v[500];
    errsum_t fwd = {0, 0}, back = {0, 0}, want = {0, 0};
    for (int i = 0; i < 500; i++) {
        v[i] = ldexp(rng_u64(&r) >> 11, -53) * ldexp(1, (int)(rng_u64(&r) % 80) - 40);
        double whole = floor(v[i]);
        errsum_t b = {(uint64_t)ldexp(v[i] - whole, 64), (uint64_t)whole};
        errsum_add(&want, b);
        errsum_add_value(&fwd, v[i]);
    }
    for (int i = 499; i >= 0; i--) errsum_add_value(&back, v[i]);
    assert_true(fwd.lo == want.lo && fwd.hi == want.hi && back.lo == fwd.lo && back.hi == fwd.hi);
    errsum_t e = {0, 0};
    errsum_add_value(&e, -1);
    errsum_add_value(&e, 0);
    assert_true(e.lo == 0 && e.hi == 0);
    errsum_add_value(&e, NAN);
    errsum_add_value(&e, 1e300);
    assert_true(e.lo == 0 && e.hi == 2 * (uint64_t)ERRSUM_VALUE_MAX);
}

/* The error estimate is honest: on the default frame (frame 48 at 80x60), in both
 * transmittance modes at 1, 2, 4, 8 and 16 spp, stf:error is within 1.5x of the RMSE against a
 * 256-spp render of another seed (whose own error, about 1/8 of spp 16's, is in the measure:
 * it makes the measure larger, so the bound is checked against the measure less it). */
static void test_error_honest(void **state)
{
    (void)state;
    const int spps[] = {1, 2, 4, 8, 16};
    for (int mode = 0; mode < 2; mode++) {
        scene_t s;
        s_small_scene(&s, 80, 60, 256);
        s.transmittance = mode ? SCENE_TRANS_CYLINDER : SCENE_TRANS_ANALYTIC;
        s.seed = 1001;
        render_stats_t rst = {0};
        float *ref = s_render(&s, 48, 16, &rst);
        double ref_err = render_stats_error(&rst);
        for (int k = 0; k < (int)(sizeof spps / sizeof spps[0]); k++) {
            s.seed = 1;
            s.spp = spps[k];
            render_stats_t st = {0};
            float *img = s_render(&s, 48, 16, &st);
            double sum = 0;
            for (size_t i = 0; i < (size_t)s.width * s.height; i++)
                for (int c = 0; c < 3; c++) {
                    double d = (double)img[4 * i + c] - ref[4 * i + c];
                    sum += d * d;
                }
            double measured = sqrt(sum / (3.0 * s.width * s.height));
            double own = sqrt(fmax(measured * measured - ref_err * ref_err, 0));
            double est = render_stats_error(&st);
            print_message("mode %d spp %d: stf:error %.5g, measured %.5g (less the reference's "
                          "%.5g: %.5g), ratio %.3f\n", mode, spps[k], est, measured, ref_err, own,
                          est / own);
            assert_true(est <= 1.5 * own && est >= own / 1.5);
            free(img);
        }
        free(ref);
    }
}

/* Particles exactly on a segment, at its start and at its end: the kd-tree's capsule and
 * cylinder searches include them at distance 0, eq. 4 at a particle's position has the closed
 * form, and eye rays that pass exactly through particles (one at the camera) have the closed
 * eq. 3 and analytic transmittances. R -> 0 with rp < R keeps exactly those on the ray. */
static void test_on_ray(void **state)
{
    (void)state;
    float x[4] = {0, 0, 0, 0.3f}, y[4] = {0, 0, 0, 0}, z[4] = {0, -1, -2, -1}, t[4] = {1, 1, 1, 1};
    kdtree_t *kd = kdtree_new(x, y, z, t, 4);
    const float a[3] = {0, 0, 0}, b[3] = {0, 0, -2};
    assert_int_equal(kdtree_capsule_count(kd, a, b, 0.25f, 1, 1), 3);
    assert_int_equal(kdtree_cylinder_count(kd, a, b, 0.25f, 1, 1), 3);
    kdtree_hit_t hits[4];
    assert_int_equal(kdtree_capsule_list(kd, a, b, 0.25f, 1, 1, hits, 4), 3);
    int seen = 0;
    for (int i = 0; i < 3; i++) {
        assert_true(hits[i].idx < 3 && hits[i].d2 == 0.0f);
        assert_true(hits[i].s == (float)hits[i].idx);   /* at 0, 1 and 2 from the start */
        seen |= 1 << hits[i].idx;
    }
    assert_int_equal(seen, 7);
    /* Eq. 4 at the middle particle, k = 4: distances 0, 1, 1, 0.3. */
    uint32_t idx[4];
    float d2[4];
    const float q[3] = {0, 0, -1};
    assert_int_equal(kdtree_knn(kd, q, 1, 1, 4, idx, d2), 4);
    assert_true(d2[0] == 0.0f && idx[0] == 1);
    double k2 = 12;
    double rho = sqrt(k2 / M_PI) * (1 + exp(-k2 * (double)(0.3f * 0.3f)) + 2 * exp(-k2)) / 4;
    assert_float_equal(gas_eq4_density(d2, 4, 4, k2), rho, 1e-12 * rho);
    kdtree_free(kd);

    /* The renderer: a particle at the camera (projection 0, counted: the cylinder is closed)
     * and one at z = -2, both exactly on every ray. */
    scene_t s;
    s_axis_scene(&s, 1e-30, 4);
    pset_t ps;
    s_one_step_pset(&ps, 1.0);
    pset_push(&ps, 0, 0.0f, 0.0f, 0.0f, 1.0f);
    pset_push(&ps, 1, 0.0f, 0.0f, -2.0f, 1.0f);
    float px[4];
    const double q2 = (s.rp / s.R) * (s.rp / s.R);
    s_axis_pixel(&s, &ps, px);
    assert_float_equal(px[0], exp(-2 * q2), 1e-6);
    /* Analytic: the ray runs from the camera to the box's end at 2 + 3/sqrt(k2); each
     * particle's kernel integral is 1/2 [erf(sk (len - s)) + erf(sk s)]. */
    s.transmittance = SCENE_TRANS_ANALYTIC;
    double sk = sqrt(s.k2), len = 2 + 3 / sk;
    double I = 0.5 * erf(sk * len) + 0.5 * (erf(sk * (len - 2)) + erf(sk * 2));
    s_axis_pixel(&s, &ps, px);
    assert_float_equal(px[0], exp(-s.k2 * s.rp * s.rp * I), 1e-6);

    /* R -> 0 with rp = R / 10: the three particles exactly on the ray still count (rp/R)^2 =
     * 0.01 each, while a cloud 0.01 off the axis no longer counts at all: transmittance 1,
     * where at the default R = 0.25, rp = 0.1 it is exp(-100 x 0.16). */
    s.transmittance = SCENE_TRANS_CYLINDER;
    pset_push(&ps, 2, 0.0f, 0.0f, -3.0f, 1.0f);
    for (uint32_t i = 0; i < 100; i++) {
        double th = 2 * M_PI * i / 100;
        pset_push(&ps, 3 + i, (float)(0.01 * cos(th)), (float)(0.01 * sin(th)), (float)(-1.0 - 0.01 * i), 1.0f);
    }
    s.R = 1e-6;
    s.rp = 1e-7;
    s_axis_pixel(&s, &ps, px);
    assert_float_equal(px[0], exp(-3 * 0.01), 1e-6);
    pset_free(&ps);
    s_one_step_pset(&ps, 1.0);
    for (uint32_t i = 0; i < 100; i++) {
        double th = 2 * M_PI * i / 100;
        pset_push(&ps, i, (float)(0.01 * cos(th)), (float)(0.01 * sin(th)), (float)(-1.0 - 0.01 * i), 1.0f);
    }
    s_axis_pixel(&s, &ps, px);
    assert_true(px[0] == 1.0f);
    s.R = 0.25;
    s.rp = 0.1;
    s_axis_pixel(&s, &ps, px);
    assert_float_equal(px[0], exp(-100 * 0.16), 1e-6);
    pset_free(&ps);
}

static void test_time_extremes(void **state)
{
    (void)state;
    scene_t s;
    render_stats_t st = {0};
    /* gas.history 64 and 1, gas.rate 1e5 (short-lived so the test stays quick). */
    int hist[] = {1, 64};
    for (int i = 0; i < 2; i++) {
        s_small_scene(&s, 20, 15, 2);
        s.history = hist[i];
        float *img = s_render(&s, 10, 8, &st);
        s_assert_finite(img, (size_t)20 * 15 * 4, 100.0f);
        free(img);
    }
    s_small_scene(&s, 16, 12, 1);
    s.rate = 1e5;
    s.lifetime = 0.05;
    s.history = 2;
    s.start_time = 0.1;
    float *img = s_render(&s, 1, 8, &st);
    s_assert_finite(img, (size_t)16 * 12 * 4, 1e6f);
    free(img);

    /* A static cloud: 64 stored steps holding the same positions render the same frame as
     * one step, whichever step each sample draws (up to the order of float sums). */
    s_small_scene(&s, 24, 18, 2);
    pset_t one, many;
    s_one_step_pset(&one, 1.0);
    pset_init(&many);
    many.nsteps = 64;
    many.tc = 1.0;
    many.step_dt = 1.0 / 24;
    rng_t r;
    rng_init(&r, 5, 6, 7, 8);
    float cx[200], cy[200], cz[200];
    for (int i = 0; i < 200; i++) {
        cx[i] = (float)(0.4 * rng_uniform(&r) - 0.2);
        cy[i] = (float)(2.4 + 0.8 * rng_uniform(&r));
        cz[i] = (float)(0.4 * rng_uniform(&r) - 0.2);
        pset_push(&one, (uint32_t)i, cx[i], cy[i], cz[i], 1.0f);
    }
    for (int j = 0; j < 64; j++) {
        many.step_t[j] = (float)(1.0 - j / 24.0);
        for (int i = 0; i < 200; i++) pset_push(&many, (uint32_t)i, cx[i], cy[i], cz[i], many.step_t[j]);
    }
    for (int mode = 0; mode < 2; mode++) {
        s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
        float *a = s_render_pset(&s, &one, &st), *b = s_render_pset(&s, &many, &st);
        assert_true(s_max_rel_diff(b, a, 24 * 18, 1.0) < 1e-5);
        free(a);
        free(b);
    }
    pset_free(&one);
    pset_free(&many);

    /* History 64 with an opaque column (depth 200 x 0.16 = 32) in steps 8..63 and nothing in
     * steps 0..7: the pixel is the fraction of samples that draw a step below 8, whose
     * probability is ln 9 / ln 65 = 0.526. The time strata put one sample in each 1/spp of
     * u, so the fraction is within 1/spp of it. */
    s_axis_scene(&s, 0.01, 256);
    pset_init(&many);
    many.nsteps = 64;
    many.tc = 1.0;
    many.step_dt = 1.0 / 24;
    for (int j = 0; j < 64; j++) {
        many.step_t[j] = (float)(1.0 - j / 24.0);
        if (j >= 8)
            for (uint32_t i = 0; i < 200; i++) pset_push(&many, i, 0.0f, 0.0f, -2.0f, many.step_t[j]);
    }
    float px[4];
    s_axis_pixel(&s, &many, px);
    assert_float_equal(px[0], log(9.0) / log(65.0), 1.0 / 256);
    pset_free(&many);
}

/* The march is jittered, so the step changes the noise but not the mean: with the same random
 * numbers, two step sizes give nearly the same image in both transmittance modes. (A light-side
 * search that overwrote the eye ray's hit list once made analytic mode depend on the step.) */
static void test_step_invariance(void **state)
{
    (void)state;
    for (int mode = 0; mode < 2; mode++) {
        scene_t s;
        s_small_scene(&s, 40, 30, 8);
        s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
        s.step = 0.08;
        float *coarse = s_render(&s, 48, 16, NULL);
        s.step = 0.02;
        float *fine = s_render(&s, 48, 16, NULL);
        double se = 0;
        size_t n = (size_t)s.width * s.height;
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) {
                double d = coarse[4 * i + c] - fine[4 * i + c];
                se += d * d;
            }
        double rmse = sqrt(se / (3.0 * n));
        assert_true(rmse < 1e-3);
        free(coarse);
        free(fine);
    }
}

/* One pixel looking down -z from inside the gas at a white sky, with no light and no scattering:
 * the pixel is the eye transmittance, which has closed forms for one particle. */
static double s_one_particle_T(int analytic, float z)
{
    scene_t s;
    scene_defaults(&s);
    s.width = s.height = 1;
    s.spp = 4;
    s.fov = 0.01;            /* every sample within 2e-4 of the axis */
    s.cam_pos = v3(0, 0, 0);
    s.cam_look = v3(0, 0, -1);
    s.ground_enabled = s.teepee_enabled = s.sphere_enabled = 0;
    s.sky_zenith = s.sky_horizon = v3(1, 1, 1);
    s.light[0].intensity = 0;
    s.ambient = 0;
    s.tau = 0;
    s.transmittance = analytic ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
    pset_t ps;
    s_one_step_pset(&ps, 1.0);
    pset_push(&ps, 0, 0.0f, 0.0f, z, 1.0f);
    render_frame_t *rf = render_frame_new(&s, &ps, 1, NULL, 0);
    float px[4];
    assert_int_equal(render_tile(rf, 0, 0, 1, 1, px, NULL), 0);
    render_frame_free(rf);
    pset_free(&ps);
    return px[0];
}

static void test_closed_form_transmittance(void **state)
{
    (void)state;
    const double k2 = 12, rp = 0.1, R = 0.25;   /* the defaults */
    /* Eq. 3: a particle on the ray ahead counts once; one behind the eye is outside the cylinder. */
    assert_float_equal(s_one_particle_T(0, -2.0f), exp(-(rp / R) * (rp / R)), 1e-6);
    assert_float_equal(s_one_particle_T(0, 0.1f), 1.0, 1e-7);
    /* Analytic: the kernel's whole line integral ahead is ~1 (the box reaches 3 kernel widths
     * past it, erf(3) = 0.99998); behind the eye at 0.1, the half line from the eye is
     * 1/2 erfc(sqrt(k2) 0.1), with the distance to the line (0), not to the ray's start. */
    assert_float_equal(s_one_particle_T(1, -2.0f), exp(-k2 * rp * rp), 2e-5);
    assert_float_equal(s_one_particle_T(1, 0.1f), exp(-k2 * rp * rp * 0.5 * erfc(sqrt(k2) * 0.1)), 1e-5);
}

/* One pixel of lit ground at the origin, seen from the side, with the light straight above at
 * height 2: the pixel with the light off, with it on and no gas, and with it on and npart
 * particles on the shadow segment at height 1 (tau 0, so the gas only casts the shadow). */
static double s_shadow_T(int analytic, int npart)
{
    scene_t s;
    scene_defaults(&s);
    s.width = s.height = 1;
    s.spp = 4;
    s.fov = 0.01;
    s.cam_pos = v3(4, 0.5, 0);          /* the eye ray passes 0.99 from the particles */
    s.cam_look = v3(0, 0, 0);
    s.teepee_enabled = s.sphere_enabled = 0;
    s.ground_enabled = 1;
    s.ground_height = 0;
    s.light[0].pos = v3(0, 2, 0);
    s.ambient = 0;
    s.tau = 0;
    s.transmittance = analytic ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
    double px[3];
    for (int run = 0; run < 3; run++) {
        scene_t r = s;
        if (run == 0) r.light[0].intensity = 0;
        pset_t ps;
        s_one_step_pset(&ps, 1.0);
        if (run == 2)
            for (int i = 0; i < npart; i++) pset_push(&ps, (uint32_t)i, 0.0f, 1.0f, 0.0f, 1.0f);
        render_frame_t *rf = render_frame_new(&r, &ps, 1, NULL, 0);
        float out[4];
        assert_int_equal(render_tile(rf, 0, 0, 1, 1, out, NULL), 0);
        px[run] = out[1];
        render_frame_free(rf);
        pset_free(&ps);
    }
    assert_true(px[1] - px[0] > 0.01);  /* the light does reach the ground */
    return (px[2] - px[0]) / (px[1] - px[0]);
}

/* Shadows through the gas (eq. 2 via eq. 3, or the kernel integral) against closed forms: the
 * ground's direct light is scaled by exp(-N (rp/R)^2) for N particles on the shadow segment,
 * and by exp(-N k2 rp^2) (the kernel's whole line integral, 1) in analytic mode. */
static void test_shadow_closed_form(void **state)
{
    (void)state;
    const double k2 = 12, rp = 0.1, R = 0.25;   /* the defaults */
    for (int n = 1; n <= 3; n += 2) {
        assert_float_equal(s_shadow_T(0, n), exp(-n * (rp / R) * (rp / R)), 1e-4);
        assert_float_equal(s_shadow_T(1, n), exp(-n * k2 * rp * rp), 1e-4);
    }
}

/* Light is additive: a frame lit by two lights is the sum of the frames lit by each, less the
 * unlit frame (the sky terms counted twice), in both transmittance modes; and a light that is
 * on adds light-side searches while one with intensity 0 adds none. */
static void test_lights_add(void **state)
{
    (void)state;
    for (int mode = 0; mode < 2; mode++) {
        scene_t s;
        s_small_scene(&s, 32, 24, 2);
        s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
        s.light[1].pos = v3(-4, 6, 3);
        s.light[1].color = v3(0.3, 0.5, 1.0);
        s.light[1].intensity = 200;
        size_t n = (size_t)s.width * s.height * 4;
        render_stats_t st_both = {0}, st_a = {0}, st_b = {0}, st_none = {0};
        float *both = s_render(&s, 40, 16, &st_both);
        scene_t a = s, b = s, none = s;
        a.light[1].intensity = 0;
        b.light[0].intensity = 0;
        none.light[0].intensity = none.light[1].intensity = 0;
        float *fa = s_render(&a, 40, 16, &st_a);
        float *fb = s_render(&b, 40, 16, &st_b);
        float *f0 = s_render(&none, 40, 16, &st_none);
        double maxdiff = 0, maxlight = 0;
        for (size_t i = 0; i < n; i++) {
            if (i % 4 == 3) continue;
            double sum = (double)fa[i] + fb[i] - f0[i];
            double d = fabs(both[i] - sum);
            if (d > maxdiff) maxdiff = d;
            if (fabs(fb[i] - f0[i]) > maxlight) maxlight = fabs(fb[i] - f0[i]);
        }
        assert_true(maxdiff < 1e-4);
        assert_true(maxlight > 0.01);            /* the second light does light the frame */
        /* Searches: each light that is on adds its own light-side work (the eye side does not
         * depend on the lights), and lights that are off add none. */
        assert_true(st_both.capsule_queries - st_none.capsule_queries ==
                    (st_a.capsule_queries - st_none.capsule_queries) +
                    (st_b.capsule_queries - st_none.capsule_queries));
        assert_true(st_a.capsule_queries > st_none.capsule_queries);
        assert_true(st_b.capsule_queries > st_none.capsule_queries);
        assert_true(st_a.gas_rays == st_none.gas_rays && st_both.gas_rays == st_none.gas_rays);
        free(both);
        free(fa);
        free(fb);
        free(f0);
    }
}

/* Eq. 1's lit term in closed form: one particle on the axis of a one-pixel camera, k = 1, no
 * extinction (rp = 0, so every transmittance is 1), a black sky, no ambient, and one light far
 * away (distance D, intensity D^2: irradiance 1) in direction l from the particle. The pixel is
 * then albedo x tau x p_HG(l . d, g) x the kernel's integral along the ray inside the gas,
 * erf(3) (the bounds reach 3 kernel widths). Flipping the phase function's argument or leaving
 * out gas.color moves the pixel by far more than the tolerance. */
static void s_lit_pixel(int mode, int cache, double cos_theta, float px[4], double *want)
{
    scene_t s;
    s_axis_scene(&s, 1e-30, 1);
    s.transmittance = mode ? SCENE_TRANS_ANALYTIC : SCENE_TRANS_CYLINDER;
    s.light_cache = cache ? SCENE_CACHE_ON : SCENE_CACHE_OFF;
    s.sky_zenith = s.sky_horizon = v3(0, 0, 0);
    s.k = 1;
    s.rp = 0;
    s.tau = 0.5;
    s.g = 0.5;
    s.step = 0.002;             /* a fine march: the jitter moves the integral by < 1e-6 */
    s.gas_color = v3(0.9, 0.5, 0.2);
    const double D = 1e4, sin_theta = sqrt(1 - cos_theta * cos_theta);
    /* The eye ray runs along d = -z; the light sits at the particle + D l, l . d = cos theta. */
    s.light[0].pos = v3(D * sin_theta, 0, -2 - D * cos_theta);
    s.light[0].color = v3(1, 1, 1);
    s.light[0].intensity = D * D;
    pset_t ps;
    s_one_step_pset(&ps, 1.0);
    pset_push(&ps, 0, 0.0f, 0.0f, -2.0f, 1.0f);
    s_axis_pixel(&s, &ps, px);
    pset_free(&ps);
    double hg = (1 - s.g * s.g) / (4 * M_PI * pow(1 + s.g * s.g - 2 * s.g * cos_theta, 1.5));
    double c[3] = {s.gas_color.x, s.gas_color.y, s.gas_color.z};
    for (int i = 0; i < 3; i++) want[i] = c[i] * s.tau * hg * erf(3.0);
}

static void test_lit_closed_form(void **state)
{
    (void)state;
    for (int mode = 0; mode < 2; mode++) {
        for (int cache = 0; cache < 2; cache++) {
            const double cosines[] = {0.5, -0.5, 0.9};     /* forward, backward, near-forward */
            for (int i = 0; i < 3; i++) {
                float px[4];
                double want[3];
                s_lit_pixel(mode, cache, cosines[i], px, want);
                for (int c = 0; c < 3; c++) assert_float_equal(px[c], want[c], 2e-4 * want[c]);
            }
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tile_invariance), cmocka_unit_test(test_search_invariance),
        cmocka_unit_test(test_smoke_visible),
        cmocka_unit_test(test_left_out),        cmocka_unit_test(test_extremes),
        cmocka_unit_test(test_adaptive_extremes), cmocka_unit_test(test_error_honest),
        cmocka_unit_test(test_errsum_exact),
        cmocka_unit_test(test_time_extremes),   cmocka_unit_test(test_step_invariance),
        cmocka_unit_test(test_closed_form_transmittance), cmocka_unit_test(test_on_ray),
        cmocka_unit_test(test_lights_add),
        cmocka_unit_test(test_shadow_closed_form),
        cmocka_unit_test(test_shortcuts_close), cmocka_unit_test(test_lit_closed_form), cmocka_unit_test(test_light_cache_budget),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
