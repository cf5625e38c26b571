/* test_composite.c: the frames a compositor uses. The transparent frame laid over the sky alone
 * gives the opaque frame; A is coverage; the gas layer is the gas alone; Z on the ground is the
 * closed-form ray-plane distance; the extra channels leave the beauty's bits alone and tile
 * like it. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "common/passes.h"
#include "common/pset.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include "master/anim.h"
#include "worker/geom.h"
#include "worker/render.h"

#define W 96
#define H 72
#define FRAME 48

/* The default scene at W x H, frame FRAME, with tile edge tile; *nch gets the channels. */
static float *s_render(const scene_t *s, int tile, int *nch)
{
    anim_t *a = anim_new(s);
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(anim_frame(a, FRAME, &ps, NULL, 0), 0);
    render_frame_t *rf = render_frame_new(s, &ps, FRAME, NULL, 0);
    assert_non_null(rf);
    *nch = render_frame_channels(rf);
    float *px = xmalloc((size_t)s->width * s->height * (size_t)*nch * sizeof(float));
    assert_int_equal(render_frame_tiled(rf, tile, px, NULL, NULL, NULL), 0);
    render_frame_free(rf);
    pset_free(&ps);
    anim_free(a);
    return px;
}

static void s_scene(scene_t *s)
{
    scene_defaults(s);
    s->width = W;
    s->height = H;
    s->spp = 4;
}

/* 1 if every ray through pixel (x, y) points above the horizon (d.y > 0 at its corners). */
static int s_above_horizon(const geom_camera_t *c, int x, int y)
{
    for (int k = 0; k < 4; k++)
        if (geom_camera_dir(c, x + (k & 1), y + (k >> 1)).y <= 0) return 0;
    return 1;
}

/* Over the sky: transparent RGB + (1 - A) sky gives the opaque frame above the horizon. */
static void test_over_identity(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    int n1, n2, n3;
    float *opaque = s_render(&s, 16, &n1);
    s.transparent = 1;
    s.passes = SCENE_PASS_BEAUTY | SCENE_PASS_GAS | SCENE_PASS_Z;
    float *trans = s_render(&s, 16, &n2);
    scene_t sky;
    s_scene(&sky);
    sky.rate = 0;
    sky.ground_enabled = sky.teepee_enabled = sky.sphere_enabled = 0;
    float *k = s_render(&sky, 16, &n3);
    assert_int_equal(n1, 4);
    assert_int_equal(n3, 4);
    assert_int_equal(n2, 9);
    passes_t pl;
    passes_layout(&s, &pl);
    assert_int_equal(pl.gas, 4);
    assert_int_equal(pl.z, 8);
    geom_camera_t cam;
    geom_camera_init(&cam, &s);
    double se = 0, amin = 1, amax = 0;
    size_t m = 0, gas_px = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            size_t i = (size_t)y * W + x;
            const float *o = opaque + 4 * i, *t = trans + 9 * i, *b = k + 4 * i;
            assert_float_equal(o[3], 1.0f, 0);      /* opaque: A = 1 everywhere */
            assert_true(t[3] >= 0 && t[3] <= 1);
            /* The gas alone: never more than the beauty's alpha, and with the sky not drawn,
             * the whole beauty wherever no surface is in the pixel (Z infinite). */
            assert_true(t[7] <= t[3] + 1e-6f);
            if (isinf(t[8])) {
                for (int c = 0; c < 4; c++) assert_float_equal(t[4 + c], t[c], 1e-6);
                gas_px += t[7] > 0.01f;
            }
            int below = 1;
            for (int c = 0; c < 4; c++) below &= geom_camera_dir(&cam, x + (c & 1), y + (c >> 1)).y < 0;
            if (below) assert_float_equal(t[3], 1.0f, 1e-6);   /* every ray meets the ground */
            if (!s_above_horizon(&cam, x, y)) continue;
            if (t[3] < amin) amin = t[3];
            if (t[3] > amax) amax = t[3];
            for (int c = 0; c < 3; c++) {
                double e = t[c] + (1 - t[3]) * b[c] - o[c];
                se += e * e;
            }
            m += 3;
        }
    double rmse = sqrt(se / (double)m);
    print_message("over identity RMSE %.3g over %zu values above the horizon\n", rmse, m);
    assert_true(m > 1000);
    assert_true(rmse <= 2e-3);
    assert_true(amin == 0);                     /* open sky */
    assert_true(amax > 0.05);                   /* the gas covers part of the sky */
    assert_true(gas_px > 20);
    free(opaque);
    free(trans);
    free(k);
}

/* Z on the ground: between the ray-plane distances of the pixel's corner rays (Z is the nearest
 * of the pixel's samples, so inside that range); infinite where only sky is seen. */
static void test_z_ground(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.teepee_enabled = s.sphere_enabled = 0;
    s.passes = SCENE_PASS_BEAUTY | SCENE_PASS_Z;
    int nch;
    float *px = s_render(&s, 32, &nch);
    assert_int_equal(nch, 5);
    geom_camera_t cam;
    geom_camera_init(&cam, &s);
    size_t ground = 0, sky = 0;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            float z = px[5 * ((size_t)y * W + x) + 4];
            double lo = INFINITY, hi = 0;
            int all = 1;
            for (int k = 0; k < 4; k++) {
                vec3_t d = geom_camera_dir(&cam, x + (k & 1), y + (k >> 1));
                if (d.y >= 0) {
                    all = 0;
                    continue;
                }
                double t = (s.ground_height - cam.eye.y) / d.y;     /* ray-plane distance */
                if (t < lo) lo = t;
                if (t > hi) hi = t;
            }
            if (all) {
                assert_true(z >= lo * (1 - 1e-6) && z <= hi * (1 + 1e-6));
                ground++;
            } else if (s_above_horizon(&cam, x, y)) {
                assert_true(isinf(z) && z > 0);
                sky++;
            }
        }
    assert_true(ground > 1000 && sky > 1000);
    free(px);
}

/* The extra channels change no bit of the beauty's colour (opaque), and tile as it does. */
static void test_extra_channels_tile(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    int n1, n2, n3;
    float *plain = s_render(&s, 16, &n1);
    s.passes = SCENE_PASS_BEAUTY | SCENE_PASS_GAS | SCENE_PASS_Z;
    float *a = s_render(&s, 7, &n2);
    float *b = s_render(&s, 64, &n3);
    assert_int_equal(n2, 9);
    assert_memory_equal(a, b, (size_t)W * H * 9 * sizeof(float));
    for (size_t i = 0; i < (size_t)W * H; i++) assert_memory_equal(plain + 4 * i, a + 9 * i, 4 * sizeof(float));
    free(plain);
    free(a);
    free(b);
}

/* image.deep: each pixel's samples are sorted, non-overlapping, at most deep_samples of gas and
 * one surface, and composited front to back (over) they give the flat frame's pixel, in the
 * opaque and the transparent frame, in both transmittance modes. */
static void test_deep_flattens(void **state)
{
    (void)state;
    for (int mode = 0; mode < 4; mode++) {
        scene_t s;
        s_scene(&s);
        s.transparent = mode & 1;
        s.transmittance = mode & 2 ? SCENE_TRANS_CYLINDER : SCENE_TRANS_ANALYTIC;
        int nf, nd;
        float *flat = s_render(&s, 16, &nf);
        s.deep = 1;
        s.deep_samples = 5;
        float *deep = s_render(&s, 16, &nd);
        passes_t pl;
        passes_layout(&s, &pl);
        assert_int_equal(nd, 4 + 5 * PASSES_BIN + PASSES_SURFACE);
        assert_int_equal(pl.deep, 4);
        float smp[(5 + 1) * 6];
        double se = 0;
        size_t many = 0;
        for (size_t i = 0; i < (size_t)W * H; i++) {
            const float *px = deep + (size_t)nd * i;
            assert_memory_equal(px, flat + 4 * i, 4 * sizeof(float));   /* the beauty is unchanged */
            int n = passes_deep_samples(&pl, px + pl.deep, smp);
            assert_true(n >= 0 && n <= 6);
            many += n > 2;
            double c[4] = {0, 0, 0, 0};
            for (int k = 0; k < n; k++) {
                const float *q = smp + 6 * k;
                assert_true(q[4] <= q[5]);                      /* Z <= ZBack */
                if (k > 0) assert_true(q[4] >= smp[6 * (k - 1) + 5]);  /* not before the last one's back */
                assert_true(q[3] >= 0 && q[3] <= 1);
                double T = 1 - c[3];
                for (int ch = 0; ch < 4; ch++) c[ch] += T * q[ch];
            }
            for (int ch = 0; ch < 4; ch++) {
                double e = c[ch] - flat[4 * i + ch];
                se += e * e;
            }
        }
        double rmse = sqrt(se / ((double)W * H * 4));
        print_message("deep (mode %d) over-composited against flat: RMSE %.3g\n", mode, rmse);
        assert_true(rmse < 1e-5);
        assert_true(many > 100);                /* the gas is cut into several samples */
        free(flat);
        free(deep);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_over_identity),
        cmocka_unit_test(test_z_ground),
        cmocka_unit_test(test_extra_channels_tile),
        cmocka_unit_test(test_deep_flattens),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
