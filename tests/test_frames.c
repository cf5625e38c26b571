/* test_frames.c: the worker's message handler without sockets: a JOB, a FRAME, then TILEs give
 * RESULTs whose pixels equal an in-process render bit for bit; uncached frames, frames of an
 * unknown job, bad scenes, bad rects and garbage fail cleanly; a JOB again replaces the job's
 * scene and frames; the caches evict the least recently used job and frame; a FRAME_DELTA
 * renders as its FRAME does; a TILE of a later adaptive pass plans the frame for its target. */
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
#include "worker/pool.h"
#include "common/xalloc.h"

static void s_scene(scene_t *s)
{
    scene_defaults(s);
    s->width = 40;
    s->height = 30;
    s->spp = 2;
}

/* Hands the worker the JOB of job with scene s, or with scene_text when it is set. */
static void s_job(frames_t *w, uint64_t job, const scene_t *s, const char *scene_text)
{
    proto_buf_t b = {0};
    char err[256];
    char *ini = scene_text ? NULL : scene_to_ini(s);
    proto_job_t m = {.job = job, .scene = scene_text ? scene_text : ini};
    assert_int_equal(proto_encode_job(&b, &m), 0);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    free(ini);
    proto_buf_free(&b);
}

/* Encodes the FRAME of (job, frame) for scene s; also returns the particle set. */
static void s_frame_msg(const scene_t *s, uint64_t job, int frame, proto_buf_t *b, pset_t *ps)
{
    anim_t *a = anim_new(s);
    assert_int_equal(anim_frame(a, frame, ps, NULL, 0), 0);
    anim_free(a);
    proto_frame_t m = {job, frame, ps};
    assert_int_equal(proto_encode_frame(b, &m), 0);
}

/* The message of the TILE_FAILED in reply. */
static void s_expect_failed(const proto_buf_t *reply, const char *part)
{
    char err[256];
    proto_tile_failed_t tf;
    assert_int_equal(proto_decode_tile_failed(reply->data, reply->len, &tf, err, sizeof err), 0);
    if (!strstr(tf.message, part)) fail_msg("TILE_FAILED says '%s', not '%s'", tf.message, part);
    proto_tile_failed_free(&tf);
}

static int s_tile(frames_t *w, uint64_t job, int frame, uint32_t tile, tile_rect_t r, proto_buf_t *reply,
                  char *err, size_t errlen)
{
    proto_buf_t b = {0};
    proto_tile_t t = {job, frame, tile, 1, {r.x0, r.y0, r.w, r.h}};
    assert_int_equal(proto_encode_tile(&b, &t), 0);
    int rc = frames_handle(w, b.data, b.len, 0, err, errlen);
    proto_buf_free(&b);
    if (rc) return rc;
    frames_finish(w);     /* no tile stays in flight: its answer, or a TILE_FAILED, is due */
    return frames_reply(w, reply, NULL);
}

static void test_frame_then_tiles(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    char err[256];
    /* Three threads share the cached frame; each RESULT must still be render_tile's bits. */
    pool_t *pool = pool_new(3, err, sizeof err);
    assert_non_null(pool);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    s_job(w, 7, &s, NULL);
    s_frame_msg(&s, 7, 30, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_true(frames_cached(w, 7, 30));

    render_frame_t *rf = render_frame_new(&s, &ps, 30, NULL, 0);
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
    s_expect_failed(&reply, "frame data missing");

    /* Garbage is refused and leaves the cache alone. */
    unsigned char junk[40];
    for (size_t i = 0; i < sizeof junk; i++) junk[i] = (unsigned char)(i * 37 + 11);
    assert_int_equal(frames_handle(w, junk, sizeof junk, 0, err, sizeof err), -1);
    assert_true(strlen(err) > 0);
    assert_int_equal(frames_handle(w, junk, 0, 0, err, sizeof err), -1);
    assert_true(frames_cached(w, 7, 30));

    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
    pool_free(pool);
}

static void test_bad_scene_and_eviction(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    char perr[128];
    pool_t *pool = pool_new(1, perr, sizeof perr);
    assert_non_null(pool);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    char err[256];
    tile_rect_t r0 = {0, 0, 4, 4};
    /* A FRAME of a job whose JOB never came: its tiles say so. */
    s_frame_msg(&s, 5, 10, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_false(frames_cached(w, 5, 10));
    assert_int_equal(s_tile(w, 5, 10, 0, r0, &reply, err, sizeof err), 1);
    s_expect_failed(&reply, "no scene for job 5");

    /* A JOB whose scene does not parse: its frames' tiles fail with the scene's error. */
    s_job(w, 1, &s, "[gas]\nk2 = -1\n");
    s_frame_msg(&s, 1, 10, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_false(frames_cached(w, 1, 10));
    assert_int_equal(s_tile(w, 1, 10, 0, r0, &reply, err, sizeof err), 1);
    s_expect_failed(&reply, "k2");

    /* A JOB again for an id replaces its scene and drops its frames (a restarted master
     * reuses ids): the good scene now serves the job's next FRAME. */
    s_job(w, 1, &s, NULL);
    assert_int_equal(s_tile(w, 1, 10, 0, r0, &reply, err, sizeof err), 1);
    s_expect_failed(&reply, "frame data missing");
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_true(frames_cached(w, 1, 10));
    s_job(w, 1, &s, NULL);
    assert_false(frames_cached(w, 1, 10));

    /* FRAMES_CACHE + 1 frames of one job: the first one is evicted, the newest are kept. */
    s_job(w, 2, &s, NULL);
    for (int f = 1; f <= FRAMES_CACHE + 1; f++) {
        s_frame_msg(&s, 2, f, &b, &ps);
        assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    }
    assert_false(frames_cached(w, 2, 1));
    for (int f = 2; f <= FRAMES_CACHE + 1; f++) assert_true(frames_cached(w, 2, f));

    /* FRAMES_JOBS more jobs: job 2, used least recently, is evicted, and a new FRAME of it
     * fails for want of its scene; the frames it had stay renderable. */
    for (uint64_t j = 10; j < 10 + FRAMES_JOBS; j++) s_job(w, j, &s, NULL);
    s_frame_msg(&s, 2, 20, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_false(frames_cached(w, 2, 20));
    assert_true(frames_cached(w, 2, FRAMES_CACHE + 1));
    assert_int_equal(s_tile(w, 2, 20, 0, r0, &reply, err, sizeof err), 1);
    s_expect_failed(&reply, "no scene for job 2");
    assert_int_equal(s_tile(w, 2, FRAMES_CACHE + 1, 0, r0, &reply, err, sizeof err), 1);
    int type;
    assert_int_equal(proto_peek_type(reply.data, reply.len, &type, err, sizeof err), 0);
    assert_int_equal(type, PROTO_RESULT);

    /* A malformed JOB is refused. */
    proto_job_t bad = {.job = 3, .scene = "x"};
    assert_int_equal(proto_encode_job(&b, &bad), 0);
    b.data[12] = b.data[13] = b.data[14] = b.data[15] = b.data[16] = b.data[17] = b.data[18] =
        b.data[19] = 0;   /* job 0 */
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "JOB"));
    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
    pool_free(pool);
}

/* A FRAME_DELTA on a cached frame renders bit for bit as the FRAME of the same set would; one on
 * a frame that is not cached is refused; the newest frame of a job outlives the frames of
 * another job that fill the cache, so that the job's next delta still finds its base. */
static void test_frame_delta(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.history = 5;
    char err[256];
    pool_t *pool = pool_new(2, err, sizeof err);
    assert_non_null(pool);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0}, reply = {0};
    pset_t ps[4];
    anim_t *a = anim_new(&s);
    for (int i = 0; i < 4; i++) {
        pset_init(&ps[i]);
        assert_int_equal(anim_frame(a, 30 + i, &ps[i], NULL, 0), 0);
    }
    anim_free(a);
    s_job(w, 7, &s, NULL);
    proto_frame_t f30 = {7, 30, &ps[0]}, f31 = {7, 31, &ps[1]}, f32 = {7, 32, &ps[2]};
    assert_int_equal(proto_encode_frame(&b, &f30), 0);
    size_t full = b.len;
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_int_equal(proto_encode_frame_delta(&b, &f31, &f30), 0);
    /* history 5: the newest step of five, and no point leaves an old step */
    assert_true(b.len < full / 3);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_true(frames_cached(w, 7, 31));
    render_frame_t *rf = render_frame_new(&s, &ps[1], 31, NULL, 0);
    int n = tiles_count(s.width, s.height, 16);
    for (int i = 0; i < n; i++) {
        tile_rect_t r = tiles_rect(s.width, s.height, 16, i);
        assert_int_equal(s_tile(w, 7, 31, (uint32_t)i, r, &reply, err, sizeof err), 1);
        proto_result_t res;
        assert_int_equal(proto_decode_result(reply.data, reply.len, &res, err, sizeof err), 0);
        float *local = xmalloc((size_t)r.w * r.h * 4 * sizeof(float));
        assert_int_equal(render_tile(rf, r.x0, r.y0, r.w, r.h, local, NULL), 0);
        assert_memory_equal(local, res.pixels, (size_t)r.w * r.h * 4 * sizeof(float));
        free(local);
        proto_result_free(&res);
    }
    render_frame_free(rf);

    /* Frame 33 on 32, which never came: refused, nothing cached. */
    proto_frame_t f33 = {7, 33, &ps[3]};
    assert_int_equal(proto_encode_frame_delta(&b, &f33, &f32), 0);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "on frame 32, which is not cached"));
    assert_false(frames_cached(w, 7, 33));

    /* Another job's FRAMEs fill the cache: job 7's newest, frame 31, stays; 30 goes. */
    s_job(w, 8, &s, NULL);
    for (int f = 1; f <= FRAMES_CACHE; f++) {
        proto_frame_t o = {8, f, &ps[0]};
        assert_int_equal(proto_encode_frame(&b, &o), 0);
        assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    }
    assert_true(frames_cached(w, 7, 31));
    assert_false(frames_cached(w, 7, 30));
    assert_true(frames_cached(w, 8, FRAMES_CACHE));
    assert_int_equal(proto_encode_frame_delta(&b, &f32, &f31), 0);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_true(frames_cached(w, 7, 32));
    /* A third job's FRAMEs: only the newest frames of the last PROTO_HELD_JOBS jobs to get one
     * (job 9 and job 7) are kept for deltas; job 8's goes like any other. */
    s_job(w, 9, &s, NULL);
    for (int f = 1; f <= FRAMES_CACHE; f++) {
        proto_frame_t o = {9, f, &ps[0]};
        assert_int_equal(proto_encode_frame(&b, &o), 0);
        assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    }
    assert_true(frames_cached(w, 7, 32));
    assert_false(frames_cached(w, 8, FRAMES_CACHE));
    assert_true(frames_cached(w, 9, FRAMES_CACHE));
    /* A delta that its base cannot decode (more new steps than steps) is refused. */
    assert_int_equal(proto_encode_frame_delta(&b, &f33, &f32), 0);
    b.data[12 + 34] = 9;
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), -1);
    assert_non_null(strstr(err, "malformed FRAME_DELTA"));
    assert_false(frames_cached(w, 7, 33));

    for (int i = 0; i < 4; i++) pset_free(&ps[i]);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
    pool_free(pool);
}

/* The RESULT in reply is tile i of frame 30 of rf, render_tile's bits. */
static void s_expect_tile(const proto_buf_t *reply, const render_frame_t *rf, const scene_t *s,
                          uint32_t i)
{
    char err[256];
    proto_result_t res;
    assert_int_equal(proto_decode_result(reply->data, reply->len, &res, err, sizeof err), 0);
    assert_int_equal(res.tile, i);
    tile_rect_t r = tiles_rect(s->width, s->height, 16, (int)i);
    float *local = xmalloc((size_t)r.w * r.h * 4 * sizeof(float));
    assert_int_equal(render_tile(rf, r.x0, r.y0, r.w, r.h, local, NULL), 0);
    assert_memory_equal(local, res.pixels, (size_t)r.w * r.h * 4 * sizeof(float));
    free(local);
    proto_result_free(&res);
}

/* Tiles in flight: POOL_MAX_STARTED of them render while the handler takes more messages; their
 * RESULTs come out in order, one when a further tile needs its place, the others at
 * frames_finish or when a JOB must wait for them; a frame with tiles in flight is not evicted
 * by FRAMEs that fill the cache meanwhile (the sanitizer build would see its freed memory
 * read), and every RESULT is render_tile's bits. */
static void test_tiles_in_flight(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    char err[256];
    pool_t *pool = pool_new(2, err, sizeof err);
    assert_non_null(pool);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0}, t = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    s_job(w, 7, &s, NULL);
    s_frame_msg(&s, 7, 30, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    render_frame_t *rf = render_frame_new(&s, &ps, 30, NULL, 0);
    for (uint32_t i = 0; i < 3; i++) {
        tile_rect_t r = tiles_rect(s.width, s.height, 16, (int)i);
        proto_tile_t tm = {7, 30, i, 1, {r.x0, r.y0, r.w, r.h}};
        assert_int_equal(proto_encode_tile(&t, &tm), 0);
        assert_int_equal(frames_handle(w, t.data, t.len, 100 + i, err, sizeof err), 0);
        assert_int_equal(frames_in_flight(w), i < POOL_MAX_STARTED ? (int)i + 1 : POOL_MAX_STARTED);
        if (i < POOL_MAX_STARTED) {
            assert_int_equal(frames_reply(w, &reply, NULL), 0);
        } else {
            uint64_t tag = 0;
            assert_int_equal(frames_reply(w, &reply, &tag), 1);
            assert_int_equal(tag, 100);
            s_expect_tile(&reply, rf, &s, 0);
            assert_int_equal(frames_reply(w, &reply, NULL), 0);
        }
    }
    /* More frames than the cache holds, frame 30's tiles still in flight. */
    pset_t other;
    pset_init(&other);
    for (int f = 31; f <= 31 + FRAMES_CACHE; f++) {
        s_frame_msg(&s, 7, f, &b, &other);
        assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
        assert_int_equal(frames_reply(w, &reply, NULL), 0);
    }
    assert_true(frames_cached(w, 7, 30));
    assert_int_equal(frames_finish(w), 1);
    uint64_t tag = 0;
    assert_int_equal(frames_reply(w, &reply, &tag), 1);
    assert_int_equal(tag, 101);
    s_expect_tile(&reply, rf, &s, 1);
    /* Tile 2 still renders on frame 30: one more FRAME leaves it cached too. */
    s_frame_msg(&s, 7, 32 + FRAMES_CACHE, &b, &other);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_true(frames_cached(w, 7, 30));
    /* A JOB waits for the tiles in flight: tile 2's RESULT comes out with it. */
    s_job(w, 8, &s, NULL);
    assert_int_equal(frames_in_flight(w), 0);
    assert_int_equal(frames_reply(w, &reply, &tag), 1);
    assert_int_equal(tag, 102);
    s_expect_tile(&reply, rf, &s, 2);
    assert_int_equal(frames_finish(w), 0);
    render_frame_free(rf);
    pset_free(&other);
    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&t);
    proto_buf_free(&reply);
    frames_free(w);
    pool_free(pool);
}

/* Sends TILE i (16-pixel tiles) of job 9's frame 30 with error target `target`. */
static void s_send_tile(frames_t *w, const scene_t *s, uint32_t i, double target)
{
    char err[256];
    proto_buf_t t = {0};
    tile_rect_t r = tiles_rect(s->width, s->height, 16, (int)i);
    proto_tile_t tm = {9, 30, i, 1, {r.x0, r.y0, r.w, r.h}, target};
    assert_int_equal(proto_encode_tile(&t, &tm), 0);
    assert_int_equal(frames_handle(w, t.data, t.len, 0, err, sizeof err), 0);
    proto_buf_free(&t);
}

/* The next RESULT's flags, after checking its pixels are rf's tile i. */
static uint32_t s_expect_flags(frames_t *w, const render_frame_t *rf, const scene_t *s, uint32_t i)
{
    char err[256];
    proto_buf_t reply = {0};
    if (!frames_reply(w, &reply, NULL)) {
        assert_int_equal(frames_finish(w), 1);
        assert_int_equal(frames_reply(w, &reply, NULL), 1);
    }
    s_expect_tile(&reply, rf, s, i);
    proto_result_t res;
    assert_int_equal(proto_decode_result(reply.data, reply.len, &res, err, sizeof err), 0);
    uint32_t flags = res.flags;
    proto_result_free(&res);
    proto_buf_free(&reply);
    return flags;
}

/* Adaptive sampling's passes: a TILE with an error target of its own is rendered by the frame
 * planned for that target (a scene with that render.target_error, bit for bit), even while
 * the last pass's tiles are in flight; a TILE with none goes back to the scene's; a plan at
 * its floor says so in its RESULT's flags; and a scene without adaptive sampling refuses a
 * target. */
static void test_pass_targets(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s);
    s.spp = 4;
    s.target_error = 0.02;
    s.max_spp = 64;
    char err[256];
    pool_t *pool = pool_new(2, err, sizeof err);
    assert_non_null(pool);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0}, reply = {0};
    pset_t ps;
    pset_init(&ps);
    s_job(w, 9, &s, NULL);
    s_frame_msg(&s, 9, 30, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    scene_t s2 = s, s3 = s;
    s2.target_error = 0.004;
    s3.target_error = 1e-12;
    render_frame_t *rf = render_frame_new(&s, &ps, 30, err, sizeof err);
    render_frame_t *rf2 = render_frame_new(&s2, &ps, 30, err, sizeof err);
    render_frame_t *rf3 = render_frame_new(&s3, &ps, 30, err, sizeof err);
    assert_true(rf && rf2 && rf3);
    assert_true(render_frame_threshold(rf2) < render_frame_threshold(rf));
    assert_true(render_frame_floor(rf3) && !render_frame_floor(rf) && !render_frame_floor(rf2));

    s_send_tile(w, &s, 0, 0);       /* in flight while the next pass's tile comes */
    s_send_tile(w, &s, 1, 0.004);
    assert_int_equal(s_expect_flags(w, rf, &s, 0), 0);
    assert_int_equal(s_expect_flags(w, rf2, &s, 1), 0);
    s_send_tile(w, &s, 2, 0);
    assert_int_equal(s_expect_flags(w, rf, &s, 2), 0);
    s_send_tile(w, &s, 3, 1e-12);
    assert_int_equal(s_expect_flags(w, rf3, &s, 3), PROTO_RESULT_FLOOR);

    /* No target for a scene that has none. */
    scene_t plain;
    s_scene(&plain);
    s_job(w, 10, &plain, NULL);
    s_frame_msg(&plain, 10, 30, &b, &ps);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    proto_tile_t tm = {10, 30, 0, 1, {0, 0, 4, 4}, 0.01};
    assert_int_equal(proto_encode_tile(&b, &tm), 0);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    frames_finish(w);
    assert_int_equal(frames_reply(w, &reply, NULL), 1);
    s_expect_failed(&reply, "without render.target_error");

    render_frame_free(rf);
    render_frame_free(rf2);
    render_frame_free(rf3);
    pset_free(&ps);
    proto_buf_free(&b);
    proto_buf_free(&reply);
    frames_free(w);
    pool_free(pool);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_then_tiles),
        cmocka_unit_test(test_tiles_in_flight),
        cmocka_unit_test(test_bad_scene_and_eviction),
        cmocka_unit_test(test_frame_delta),
        cmocka_unit_test(test_pass_targets),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
