/* test_frames.c: the worker's message handler without sockets: a FRAME then TILEs give RESULTs
 * whose pixels equal an in-process render bit for bit; uncached frames, bad scenes, bad rects
 * and garbage fail cleanly; the cache evicts the least recently used frame. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include "master/anim.h"
#include "protocol/proto.h"
#include "worker/render.h"
#include "common/scene.h"
#include "common/tiles.h"
#include "worker/frames.h"
#include "common/xalloc.h"

static void s_scene(scene_t *s)
{
    scene_defaults(s);
    s->width = 40;
    s->height = 30;
    s->spp = 2;
}

/* Encodes the FRAME of (job, frame) for scene s; also returns the particle set. */
static void s_frame_msg(const scene_t *s, uint64_t job, int frame, const char *scene_text,
                        proto_buf_t *b, pset_t *ps)
{
    anim_t *a = anim_new(s);
    assert_int_equal(anim_frame(a, frame, ps), 0);
    anim_free(a);
    char *ini = scene_text ? NULL : scene_to_ini(s);
    proto_frame_t m = {job, frame, (char *)(scene_text ? scene_text : ini), 0, *ps};
    assert_int_equal(proto_encode_frame(b, &m), 0);
    free(ini);
}

static int s_tile(frames_t *w, uint64_t job, int frame, uint32_t tile, tile_rect_t r, proto_buf_t *reply,
                  char *err, size_t errlen)
{
    proto_buf_t b = {0};
    proto_tile_t t = {job, frame, tile, 1, {r.x0, r.y0, r.w, r.h}};
    assert_int_equal(proto_encode_tile(&b, &t), 0);
    int rc = frames_handle(w, b.data, b.len, reply, err, errlen);
    proto_buf_free(&b);
    return rc;
}

static void test_frame_then_tiles(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    frames_t *w = frames_new();
    proto_buf_t b = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    char err[256];
    s_frame_msg(&s, 7, 30, NULL, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, &reply, err, sizeof err), 0);
    assert_true(frames_cached(w, 7, 30));

    render_frame_t *rf = render_frame_new(&s, &ps, 30);
    int n = tiles_count(s.width, s.height, 16);
    for (int i = 0; i < n; i++) {
        tile_rect_t r = tiles_rect(s.width, s.height, 16, i);
        assert_int_equal(s_tile(w, 7, 30, (uint32_t)i, r, &reply, err, sizeof err), 1);
        int type;
        assert_int_equal(proto_peek_type(reply.data, reply.len, &type, err, sizeof err), 0);
        assert_int_equal(type, PROTO_RESULT);
        proto_result_t res;
        assert_int_equal(proto_decode_result(reply.data, reply.len, &res, err, sizeof err), 0);
        assert_true(res.job == 7 && res.frame == 30 && res.tile == (uint32_t)i && res.attempt == 1);
        assert_true(res.samples == (uint64_t)r.w * r.h * s.spp);
        float *local = xmalloc((size_t)r.w * r.h * 4 * sizeof(float));
        assert_int_equal(render_tile(rf, r.x0, r.y0, r.w, r.h, local, NULL), 0);
        assert_memory_equal(local, res.pixels, (size_t)r.w * r.h * 4 * sizeof(float));
        free(local);
        proto_result_free(&res);
    }
    render_frame_free(rf);

    /* A rectangle outside the image and a tile of an uncached frame fail with a reason. */
    tile_rect_t out = {s.width - 2, 0, 4, 4};
    assert_int_equal(s_tile(w, 7, 30, 99, out, &reply, err, sizeof err), 1);
    proto_tile_failed_t tf;
    assert_int_equal(proto_decode_tile_failed(reply.data, reply.len, &tf, err, sizeof err), 0);
    assert_true(tf.tile == 99 && strlen(tf.message) > 0);
    proto_tile_failed_free(&tf);
    tile_rect_t r0 = {0, 0, 4, 4};
    assert_int_equal(s_tile(w, 7, 31, 0, r0, &reply, err, sizeof err), 1);
    assert_int_equal(proto_decode_tile_failed(reply.data, reply.len, &tf, err, sizeof err), 0);
    assert_string_equal(tf.message, "frame data missing");
    proto_tile_failed_free(&tf);

    /* Garbage is refused and leaves the cache alone. */
    unsigned char junk[40];
    for (size_t i = 0; i < sizeof junk; i++) junk[i] = (unsigned char)(i * 37 + 11);
    assert_int_equal(frames_handle(w, junk, sizeof junk, &reply, err, sizeof err), -1);
    assert_true(strlen(err) > 0);
    assert_int_equal(frames_handle(w, junk, 0, &reply, err, sizeof err), -1);
    assert_true(frames_cached(w, 7, 30));

    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
}

static void test_bad_scene_and_eviction(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    frames_t *w = frames_new();
    proto_buf_t b = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    char err[256];
    /* A FRAME whose scene does not parse: its tiles fail with the scene's error. */
    s_frame_msg(&s, 1, 10, "[gas]\nk2 = -1\n", &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, &reply, err, sizeof err), 0);
    assert_false(frames_cached(w, 1, 10));
    tile_rect_t r0 = {0, 0, 4, 4};
    assert_int_equal(s_tile(w, 1, 10, 0, r0, &reply, err, sizeof err), 1);
    proto_tile_failed_t tf;
    assert_int_equal(proto_decode_tile_failed(reply.data, reply.len, &tf, err, sizeof err), 0);
    assert_non_null(strstr(tf.message, "k2"));
    proto_tile_failed_free(&tf);

    /* FRAMES_CACHE + 1 frames: the first one is evicted, the newest are kept. */
    for (int f = 1; f <= FRAMES_CACHE + 1; f++) {
        s_frame_msg(&s, 2, f, NULL, &b, &ps);
        assert_int_equal(frames_handle(w, b.data, b.len, &reply, err, sizeof err), 0);
    }
    assert_false(frames_cached(w, 2, 1));
    for (int f = 2; f <= FRAMES_CACHE + 1; f++) assert_true(frames_cached(w, 2, f));
    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_then_tiles),
        cmocka_unit_test(test_bad_scene_and_eviction),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
