/* test_sched.c: the scheduler without sockets: queue order, credit, JOB and FRAME once per worker,
 * attempts and late results, requeue on loss, the 3-distinct-workers rule, cancel, frames,
 * FRAME_DELTA to the workers that hold the frame before, the order workers are chosen in, jobs
 * side by side with pre-emption, pause, priority, requeue and --after, adaptive passes. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "master/sched.h"
#include "common/xalloc.h"

/* A 64 x 32 image in 32-pixel tiles: 2 tiles per frame. */
static scene_t s_scene(void)
{
    scene_t sc;
    scene_defaults(&sc);
    sc.width = 64;
    sc.height = 32;
    return sc;
}

static sched_t *s_new(int first, int last, uint64_t *job)
{
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    *job = sched_submit(s, &sc, first, last, "/tmp/x_%d.exr", 0);
    return s;
}

static sched_worker_t *s_worker(sched_t *s, const char *name, uint32_t credit)
{
    sched_worker_t *w = sched_worker_hello(s, name, strlen(name), name, 1, 1, 1, 0.0);
    sched_worker_ready(s, w, credit);
    return w;
}

/* Activates the next frame the scheduler wants, with a dummy FRAME message. */
static void s_feed(sched_t *s)
{
    uint64_t job;
    int frame;
    assert_true(sched_current(s, 0.0) != NULL);
    assert_int_equal(sched_wants_frame(s, &job, &frame), 1);
    unsigned char *msg = xmalloc(4);
    memcpy(msg, "FRM", 4);
    assert_int_equal(sched_frame_ready(s, job, frame, msg, 4, 0.0), 0);
}

static float s_px[32 * 32 * 4];

static int s_complete(sched_t *s, const sched_assign_t *a, sched_frame_t **done)
{
    return sched_result(s, a->worker, a->job, a->frame, a->tile, a->attempt, a->rect, 4, s_px, NULL,
                        1.0, done);
}

static void test_fifo_within_priority(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 1, "/tmp/a.exr", 0);
    uint64_t b = sched_submit(s, &sc, 1, 1, "/tmp/b.exr", 5);
    uint64_t c = sched_submit(s, &sc, 1, 1, "/tmp/c.exr", 5);
    uint64_t d = sched_submit(s, &sc, 1, 1, "/tmp/d.exr", 0);
    assert_int_equal(a, 1);
    assert_int_equal(d, 4);
    uint64_t order[4] = {b, c, a, d};
    for (int i = 0; i < 4; i++) {
        sched_job_t *j = sched_current(s, 0.0);
        assert_non_null(j);
        assert_int_equal(j->id, order[i]);
        assert_int_equal(sched_cancel(s, j->id), PROTO_ST_OK);
    }
    assert_null(sched_current(s, 0.0));
    sched_free(s);
}

/* The tile edge of frames on a farm of nw workers, auto or fixed (sched_set_auto_tile): the
 * first tile's rectangle, and that the frame's tiles cover it exactly once. */
static int s_edge_with(int nw, int autotile, int width, int height)
{
    sched_t *s = sched_new(64, 10.0);
    sched_set_auto_tile(s, autotile);
    scene_t sc = s_scene();
    sc.width = width;
    sc.height = height;
    sched_submit(s, &sc, 1, 1, "/tmp/e.exr", 0);
    for (int i = 0; i < nw; i++) {
        char name[16];
        snprintf(name, sizeof name, "w%d", i);
        s_worker(s, name, 1000);
    }
    s_feed(s);
    sched_assign_t a;
    long area = 0;
    int edge = -1, n = 0;
    while (sched_assign_next(s, 0.0, &a) == 1) {
        if (edge < 0) edge = a.rect.w;
        assert_true(a.rect.w <= edge && a.rect.h <= edge);
        area += (long)a.rect.w * a.rect.h;
        n++;
    }
    assert_int_equal(area, (long)width * height);
    assert_int_equal(n, tiles_count(width, height, edge));
    sched_free(s);
    return edge;
}

static void test_auto_tile(void **st)
{
    (void)st;
    /* 160x120: 6 tiles of 64, 20 of 32, 80 of 16; two a worker are wanted */
    assert_int_equal(s_edge_with(1, 1, 160, 120), 64);
    assert_int_equal(s_edge_with(3, 1, 160, 120), 64);
    assert_int_equal(s_edge_with(4, 1, 160, 120), 32);
    assert_int_equal(s_edge_with(10, 1, 160, 120), 32);
    assert_int_equal(s_edge_with(11, 1, 160, 120), 16);
    assert_int_equal(s_edge_with(500, 1, 160, 120), 16);   /* never below SCHED_AUTO_MIN_TILE */
    assert_int_equal(s_edge_with(16, 0, 160, 120), 64);    /* off: the edge given */
    assert_int_equal(s_edge_with(16, 1, 1920, 1080), 64);  /* 510 tiles of 64 */
}

static void test_credit_and_frame_once(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 3, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 1), *w2 = s_worker(s, "w2", 2);
    s_feed(s);
    sched_assign_t a[4];
    /* frame 1's 2 tiles: one each (w2 has the most credit first) */
    assert_int_equal(sched_assign_next(s, 0.0, &a[0]), 1);
    assert_ptr_equal(a[0].worker, w2);
    assert_non_null(a[0].frame_msg);
    assert_int_equal(sched_assign_next(s, 0.0, &a[1]), 1);
    assert_non_null(a[1].frame_msg);
    /* frame 1 fully assigned: nothing more until frame 2 is fed */
    assert_int_equal(sched_assign_next(s, 0.0, &a[2]), 0);
    s_feed(s);
    assert_int_equal(sched_assign_next(s, 0.0, &a[2]), 1);
    assert_int_equal(a[2].frame, 2);
    /* credit: w1 holds 1 of 1, w2 holds 2 of 2 */
    assert_int_equal(w1->inflight + w2->inflight, 3);
    assert_int_equal(sched_assign_next(s, 0.0, &a[3]), 0);
    /* 2 frames in flight: a third is not wanted yet */
    uint64_t jj;
    int ff;
    assert_int_equal(sched_wants_frame(s, &jj, &ff), 0);
    sched_frame_t *done;
    sched_worker_t *holder = a[2].worker;
    assert_int_equal(s_complete(s, &a[2], &done), SCHED_R_ACCEPTED);
    /* the credit came back; frame 2's other tile goes to the same worker without a FRAME */
    assert_int_equal(sched_assign_next(s, 0.0, &a[3]), 1);
    assert_ptr_equal(a[3].worker, holder);
    assert_int_equal(a[3].frame, 2);
    assert_null(a[3].frame_msg);
    sched_free(s);
}

/* The JOB goes to each worker once per job, before its first FRAME, and again after the worker
 * said HELLO again or failed a tile; it carries the job's id and scene. */
static void test_job_once_per_worker(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 3, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 1);
    s_feed(s);
    sched_assign_t a, b;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_non_null(a.job_msg);
    assert_non_null(a.frame_msg);
    proto_job_t m;
    char err[256];
    assert_int_equal(proto_decode_job(a.job_msg, a.job_len, &m, err, sizeof err), 0);
    assert_true(m.job == job);
    scene_t got, want = s_scene();
    scene_defaults(&got);
    assert_int_equal(scene_load_string(&got, m.scene, "JOB", err, sizeof err), 0);
    assert_true(got.width == want.width && got.height == want.height);
    proto_job_free(&m);
    sched_frame_t *done;
    assert_int_equal(s_complete(s, &a, &done), SCHED_R_ACCEPTED);
    /* the second tile of frame 1, then frame 2: neither JOB nor frame 1's FRAME again */
    assert_int_equal(sched_assign_next(s, 0.0, &b), 1);
    assert_null(b.job_msg);
    assert_null(b.frame_msg);
    assert_int_equal(s_complete(s, &b, &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, NULL);
    s_feed(s);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_null(a.job_msg);
    assert_non_null(a.frame_msg);
    /* a failed tile: the retry carries the JOB and the FRAME */
    assert_int_equal(sched_tile_failed(s, w1, job, a.frame, a.tile, a.attempt, 0, "evicted", 1.0),
                     SCHED_R_ACCEPTED);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_non_null(a.job_msg);
    assert_non_null(a.frame_msg);
    /* a second worker gets its own JOB; a HELLO again makes w1 get it once more */
    sched_worker_t *w2 = s_worker(s, "w2", 1);
    assert_int_equal(sched_assign_next(s, 0.0, &b), 1);
    assert_ptr_equal(b.worker, w2);
    assert_non_null(b.job_msg);
    assert_ptr_equal(sched_worker_hello(s, "w1", 2, "w1", 1, 1, 1, 2.0), w1);
    sched_worker_ready(s, w1, 1);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_ptr_equal(a.worker, w1);
    assert_non_null(a.job_msg);
    sched_free(s);
}

/* Credit is per render thread, whatever the cores: a 4-thread worker on 2 CPUs holds 4 times
 * the tiles of a 1-thread one on 16 CPUs with the same --credit, and nobody holds more than
 * PROTO_MAX_HELD. */
static void test_credit_scales_with_threads(void **st)
{
    (void)st;
    assert_int_equal(sched_credit(2, 1), 2);
    assert_int_equal(sched_credit(2, 8), 16);
    assert_int_equal(sched_credit(3, 0), 3);
    assert_int_equal(sched_credit(0, 16), 0);
    assert_int_equal(sched_credit(PROTO_MAX_CREDIT, PROTO_MAX_CORES), PROTO_MAX_HELD);

    /* 256 x 64 in 32-pixel tiles: 16 tiles per frame, more than both workers can hold. */
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    sc.width = 256;
    sc.height = 64;
    sched_submit(s, &sc, 1, 1, "/tmp/x_%d.exr", 0);
    sched_worker_t *wide = sched_worker_hello(s, "wide", 4, "wide", 1, 2, 4, 0.0);
    sched_worker_t *narrow = sched_worker_hello(s, "narrow", 6, "narrow", 2, 16, 1, 0.0);
    sched_worker_t *huge = sched_worker_hello(s, "huge", 4, "huge", 3, 1, 100000, 0.0);
    assert_true(wide->cores == 2 && wide->threads == 4 && narrow->cores == 16 && narrow->threads == 1);
    sched_worker_ready(s, wide, 2);
    sched_worker_ready(s, narrow, 2);
    sched_worker_ready(s, huge, PROTO_MAX_CREDIT);
    assert_int_equal(wide->capacity, 8);
    assert_int_equal(narrow->capacity, 2);
    assert_int_equal(huge->capacity, PROTO_MAX_HELD);
    sched_worker_lost(s, huge, 0, "bye", 0.0);
    s_feed(s);
    sched_assign_t a;
    int first_wide = -1, got = 0;
    while (sched_assign_next(s, 0.0, &a)) {
        if (first_wide < 0) first_wide = a.worker == wide;
        got++;
    }
    assert_int_equal(got, 10);
    assert_int_equal(first_wide, 1);
    assert_int_equal(wide->inflight, 8);
    assert_int_equal(narrow->inflight, 2);
    /* A second READY adds credit on top of the tiles held, within the cap. */
    sched_worker_ready(s, narrow, 1);
    assert_int_equal(narrow->capacity, 3);
    sched_free(s);
}

/* A worker that gets the JOB again drops every frame it had of the job, so the frames in
 * flight go to it again, not only the one of the tile it failed. */
static void test_job_again_resends_every_frame(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 3, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 8);
    s_feed(s);
    sched_assign_t a[4];
    assert_int_equal(sched_assign_next(s, 0.0, &a[0]), 1);       /* JOB + frame 1 */
    assert_int_equal(sched_assign_next(s, 0.0, &a[1]), 1);
    s_feed(s);
    assert_int_equal(sched_assign_next(s, 0.0, &a[2]), 1);       /* frame 2's FRAME */
    assert_int_equal(a[2].frame, 2);
    assert_non_null(a[2].frame_msg);
    assert_int_equal(sched_tile_failed(s, w1, job, 1, a[1].tile, a[1].attempt, 0, "evicted", 1.0),
                     SCHED_R_ACCEPTED);
    assert_int_equal(sched_assign_next(s, 0.0, &a[3]), 1);
    assert_int_equal(a[3].frame, 1);
    assert_non_null(a[3].job_msg);
    assert_non_null(a[3].frame_msg);
    assert_int_equal(sched_assign_next(s, 0.0, &a[3]), 1);
    assert_int_equal(a[3].frame, 2);
    assert_null(a[3].job_msg);
    assert_non_null(a[3].frame_msg);                           /* frame 2 again */
    sched_free(s);
}

static void test_attempts_and_late_results(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 2);
    s_feed(s);
    sched_assign_t a, b;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(a.attempt, 1);
    sched_worker_t *w2 = s_worker(s, "w2", 1);
    /* w1 fails the tile: the retry is attempt 2 */
    assert_int_equal(sched_tile_failed(s, w1, job, a.frame, a.tile, a.attempt, 0, "boom", 1.0),
                     SCHED_R_ACCEPTED);
    assert_int_equal(sched_assign_next(s, 0.0, &b), 1);
    assert_int_equal(b.tile, a.tile);
    assert_int_equal(b.attempt, 2);
    (void)w2;
    sched_frame_t *done;
    /* the late attempt-1 result is dropped, even from the same worker */
    sched_assign_t late = a;
    late.worker = b.worker;
    assert_int_equal(s_complete(s, &late, &done), SCHED_R_DROPPED);
    assert_int_equal(s_complete(s, &b, &done), SCHED_R_ACCEPTED);
    /* a duplicate of an accepted result is dropped */
    assert_int_equal(s_complete(s, &b, &done), SCHED_R_DROPPED);
    /* a wrong rectangle is rejected and requeued */
    sched_assign_t c;
    assert_int_equal(sched_assign_next(s, 0.0, &c), 1);
    sched_assign_t bad = c;
    bad.rect.w -= 1;
    assert_int_equal(s_complete(s, &bad, &done), SCHED_R_REJECTED);
    sched_free(s);
}

static void test_requeue_on_worker_loss(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 4);
    s_feed(s);
    sched_assign_t a, b;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(sched_assign_next(s, 0.0, &b), 1);
    assert_int_equal(sched_worker_lost(s, w1, 1, "gone", 1.0), 2);
    sched_worker_t *w2 = s_worker(s, "w2", 4);
    sched_assign_t c;
    assert_int_equal(sched_assign_next(s, 0.0, &c), 1);
    assert_ptr_equal(c.worker, w2);
    assert_int_equal(c.attempt, 2);
    assert_non_null(c.frame_msg);
    /* silence: expire after dead_after */
    w2->last_seen = 0.0;
    assert_int_equal(sched_expire_workers(s, 0.5, 1.0), 0);
    assert_int_equal(sched_expire_workers(s, 2.0, 1.0), 1);
    sched_worker_t **ws;
    assert_int_equal(sched_workers(s, &ws), 0);
    sched_free(s);
}

static void test_three_distinct_workers_fail_job(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 1);
    s_feed(s);
    sched_assign_t a;
    /* the same worker failing 5 times does not fail the job */
    for (int i = 0; i < 5; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
        assert_int_equal(a.tile, 0);
        assert_int_equal(sched_tile_failed(s, w1, job, a.frame, a.tile, a.attempt, 0, "bad", 1.0),
                         SCHED_R_ACCEPTED);
    }
    assert_int_equal(sched_job_get(s, job)->state, SCHED_JOB_RUNNING);
    sched_worker_lost(s, w1, 0, "bye", 1.0);
    sched_worker_t *w2 = s_worker(s, "w2", 1);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(sched_tile_failed(s, w2, job, a.frame, a.tile, a.attempt, 0, "bad", 1.0),
                     SCHED_R_ACCEPTED);
    sched_worker_lost(s, w2, 0, "bye", 1.0);
    sched_worker_t *w3 = s_worker(s, "w3", 1);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(sched_tile_failed(s, w3, job, a.frame, a.tile, a.attempt, 0, "disk full", 1.0),
                     SCHED_R_JOB_FAILED);
    sched_job_t *j = sched_job_get(s, job);
    assert_int_equal(j->state, SCHED_JOB_FAILED);
    assert_non_null(strstr(j->message, "frame 1 tile 0 failed on 3 workers: disk full"));
    assert_int_equal(w3->inflight, 0);
    assert_null(sched_current(s, 0.0));
    sched_free(s);
}

/* A send that fails before the TILE goes out (every worker reconnecting at once behind a
 * stalled master) blames the worker's delivered tiles, never the one it did not get: the same
 * tile undelivered to 4 workers in turn leaves the job running, and is then rendered. Without
 * sched_undelivered the third loss fails the job (the control). */
static void test_undelivered_not_blamed(void **st)
{
    (void)st;
    for (int control = 0; control <= 1; control++) {
        uint64_t job;
        sched_t *s = s_new(1, 1, &job);
        sched_worker_t *w = s_worker(s, "w0", 2);
        s_feed(s);
        sched_assign_t held, a;
        assert_int_equal(sched_assign_next(s, 0.0, &held), 1);   /* delivered to w0 */
        assert_int_equal(sched_assign_next(s, 0.0, &a), 1);      /* this send fails */
        if (!control) sched_undelivered(s, &a);
        assert_int_equal(sched_worker_lost(s, w, 1, "send to worker failed", 1.0),
                         control ? 2 : 1);
        int failed = 0;
        for (int i = 1; i <= 3 && !failed; i++) {
            char name[8];
            snprintf(name, sizeof name, "w%d", i);
            w = s_worker(s, name, 1);
            assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
            assert_int_equal(a.tile, held.tile);  /* the tile w0 held, blamed on w0 once */
            if (!control) sched_undelivered(s, &a);
            sched_worker_lost(s, w, 1, "send to worker failed", 1.0);
            failed = sched_job_get(s, job)->state == SCHED_JOB_FAILED;
        }
        assert_int_equal(failed, control);
        if (!control) {
            w = s_worker(s, "w4", 1);
            assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
            sched_frame_t *done = NULL;
            assert_int_not_equal(s_complete(s, &a, &done), SCHED_R_DROPPED);
            assert_int_equal(sched_job_get(s, job)->state, SCHED_JOB_RUNNING);
        }
        sched_free(s);
    }
}

static void test_retry_elsewhere_and_failure_cap(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *w1 = s_worker(s, "w1", 2);
    s_feed(s);
    sched_assign_t a;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_ptr_equal(a.worker, w1);
    assert_int_equal(sched_tile_failed(s, w1, job, a.frame, a.tile, a.attempt, 0, "bad", 1.0),
                     SCHED_R_ACCEPTED);
    /* w1 has more free credit than w2, but the retry goes to w2, where the tile has not failed. */
    sched_worker_t *w2 = s_worker(s, "w2", 1);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_ptr_equal(a.worker, w2);
    sched_worker_lost(s, w2, 0, "bye", 1.0);
    /* With only w1 left, a tile that always fails there fails its job after
     * SCHED_MAX_TILE_FAILURES attempts in all instead of bouncing forever. */
    int r = SCHED_R_ACCEPTED, n = 1;
    while (r == SCHED_R_ACCEPTED) {
        assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
        r = sched_tile_failed(s, w1, job, a.frame, a.tile, a.attempt, 0, "bad", 1.0);
        n++;
    }
    assert_int_equal(r, SCHED_R_JOB_FAILED);
    assert_int_equal(n, SCHED_MAX_TILE_FAILURES);
    assert_non_null(strstr(sched_job_get(s, job)->message, "failed 9 times on 1 worker(s): bad"));
    sched_free(s);
}

static void test_eta_within_first_frame(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 2, &job);     /* 2 frames of 2 tiles each */
    sched_worker_t *w = s_worker(s, "w", 1);
    (void)w;
    s_feed(s);
    proto_job_info_t info;
    sched_job_info(s, sched_job_get(s, job), 10.0, &info);
    assert_true(info.eta < 0);          /* nothing done yet: unknown */
    sched_assign_t a;
    sched_frame_t *done;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(s_complete(s, &a, &done), SCHED_R_ACCEPTED);
    /* Half a frame in 10 s: 1.5 frames to go take 30 s. */
    sched_job_info(s, sched_job_get(s, job), 10.0, &info);
    assert_float_equal(info.eta, 30.0, 1e-9);
    assert_int_equal(info.tiles_done, 1);
    assert_int_equal(info.tiles_total, 2);
    sched_free(s);
}

static void test_cancel(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 2, &job);
    sched_worker_t *w = s_worker(s, "w", 2);
    s_feed(s);
    sched_assign_t a;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_int_equal(sched_cancel(s, job), PROTO_ST_OK);
    assert_int_equal(w->inflight, 0);
    assert_int_equal(sched_cancel(s, job), PROTO_ST_STATE);
    assert_int_equal(sched_cancel(s, 99), PROTO_ST_NOTFOUND);
    sched_frame_t *done;
    assert_int_equal(s_complete(s, &a, &done), SCHED_R_DROPPED);
    assert_int_equal(sched_job_get(s, job)->state, SCHED_JOB_CANCELLED);
    sched_free(s);
}

static void test_frame_completion(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(3, 4, &job);
    s_worker(s, "w", 8);
    s_feed(s);
    sched_assign_t a[4];
    for (int i = 0; i < 2; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
    s_feed(s);
    for (int i = 2; i < 4; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
    assert_int_equal(a[0].frame, 3);
    assert_int_equal(a[3].frame, 4);
    sched_frame_t *done;
    /* frame 4 completes first: written first, the job still runs */
    assert_int_equal(s_complete(s, &a[2], &done), SCHED_R_ACCEPTED);
    for (int i = 0; i < 32 * 32 * 4; i++) s_px[i] = 0.5f;
    assert_int_equal(s_complete(s, &a[3], &done), SCHED_R_FRAME_DONE);
    assert_int_equal(done->frame, 4);
    assert_true(done->rgba[(size_t)(16 * 64 + 40) * 4] == 0.5f);
    sched_frame_finish(s, done, NULL);
    assert_int_equal(sched_job_get(s, job)->frames_done, 1);
    assert_int_equal(sched_job_get(s, job)->state, SCHED_JOB_RUNNING);
    assert_int_equal(s_complete(s, &a[0], &done), SCHED_R_ACCEPTED);
    assert_int_equal(s_complete(s, &a[1], &done), SCHED_R_FRAME_DONE);
    assert_int_equal(done->frame, 3);
    sched_frame_finish(s, done, NULL);
    assert_int_equal(sched_job_get(s, job)->state, SCHED_JOB_DONE);
    /* a write error fails the next job */
    scene_t sc = s_scene();
    uint64_t j2 = sched_submit(s, &sc, 1, 1, "/tmp/y.exr", 0);
    s_feed(s);
    for (int i = 0; i < 2; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
    s_complete(s, &a[0], &done);
    assert_int_equal(s_complete(s, &a[1], &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, "/tmp/y.exr: disk full");
    assert_int_equal(sched_job_get(s, j2)->state, SCHED_JOB_FAILED);
    assert_string_equal(sched_job_get(s, j2)->message, "/tmp/y.exr: disk full");
    sched_free(s);
}

/* WORKERS lists lost workers (not ones that left) after the connected ones, at most
 * SCHED_KEEP_LOST of them, and forgets one that says HELLO again. */
static void test_lost_workers_listed(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *a = s_worker(s, "a", 2);
    sched_worker_t *b = s_worker(s, "b", 2);
    sched_worker_t *c = s_worker(s, "c", 2);
    s_feed(s);
    sched_assign_t as;
    assert_int_equal(sched_assign_next(s, 0.0, &as), 1);
    sched_worker_t *holder = as.worker;
    assert_int_equal(sched_worker_lost(s, holder, 1, "silent", 0.5), 1);
    sched_worker_t *gone = holder == a ? b : a;
    assert_int_equal(sched_worker_lost(s, gone, 0, "BYE", 0.5), 0);
    uint32_t n;
    proto_worker_info_t *v = sched_worker_infos(s, 2.0, &n);
    assert_int_equal(n, 2);
    assert_ptr_equal(v[0].name, c->name);
    assert_int_not_equal(v[0].state, PROTO_WORKER_LOST);
    assert_int_equal(v[1].state, PROTO_WORKER_LOST);
    assert_int_equal(v[1].failures, 1);
    assert_int_equal(v[1].tiles_inflight, 0);
    char lost_name[8];
    snprintf(lost_name, sizeof lost_name, "%s", v[1].name);
    free(v);
    /* The lost one comes back under a new identity: listed once, connected. */
    sched_worker_hello(s, "new", 3, lost_name, 1, 1, 1, 3.0);
    v = sched_worker_infos(s, 3.0, &n);
    assert_int_equal(n, 2);
    for (uint32_t i = 0; i < n; i++) assert_int_not_equal(v[i].state, PROTO_WORKER_LOST);
    free(v);
    /* Many losses keep only the latest SCHED_KEEP_LOST. */
    for (int i = 0; i < SCHED_KEEP_LOST + 5; i++) {
        char name[16];
        snprintf(name, sizeof name, "w%d", i);
        sched_worker_t *w = sched_worker_hello(s, name, strlen(name), name, 100 + (uint32_t)i, 1, 1, 4.0);
        sched_worker_lost(s, w, 1, "silent", 5.0);
    }
    v = sched_worker_infos(s, 6.0, &n);
    assert_int_equal(n, 2 + SCHED_KEEP_LOST);
    char last[16];
    snprintf(last, sizeof last, "w%d", SCHED_KEEP_LOST + 4);
    assert_string_equal(v[n - 1].name, last);
    assert_string_equal(v[2].name, "w5");
    free(v);
    sched_free(s);
}

/* Ended jobs beyond the keep limit are forgotten in the order they ended, never a queued or
 * running one, never the one that just ended; ids are not reused. */
static void test_keep_finished(void **state)
{
    (void)state;
    sched_t *s = sched_new(32, 10.0);
    sched_set_keep_finished(s, 2);
    scene_t sc = s_scene();
    uint64_t id[6];
    for (int i = 0; i < 6; i++) id[i] = sched_submit(s, &sc, 1, 1, "/tmp/x.exr", 0);
    /* End 4, 2, 1 in that order: 4 is forgotten when the third ends. */
    assert_int_equal(sched_cancel(s, id[3]), PROTO_ST_OK);
    assert_int_equal(sched_cancel(s, id[1]), PROTO_ST_OK);
    assert_non_null(sched_job_get(s, id[3]));
    assert_int_equal(sched_cancel(s, id[0]), PROTO_ST_OK);
    assert_null(sched_job_get(s, id[3]));
    assert_non_null(sched_job_get(s, id[1]));
    assert_non_null(sched_job_get(s, id[0]));
    /* The running job and the queued ones stay. */
    sched_job_t *run = sched_current(s, 0.0);
    assert_non_null(run);
    assert_int_equal(run->id, id[2]);
    assert_int_equal(sched_cancel(s, id[3]), PROTO_ST_NOTFOUND);
    assert_int_equal(sched_cancel(s, id[2]), PROTO_ST_OK);   /* forgets id[1] */
    assert_null(sched_job_get(s, id[1]));
    assert_int_equal(sched_job_get(s, id[2])->state, SCHED_JOB_CANCELLED);
    sched_job_t **jobs;
    size_t n = sched_jobs(s, &jobs), live = 0;
    for (size_t i = 0; i < n; i++) live += jobs[i] != NULL;
    assert_int_equal(live, 4);                   /* 2 ended + 2 queued */
    assert_int_equal(sched_submit(s, &sc, 1, 1, "/tmp/x.exr", 0), 7);
    sched_free(s);
}

/* Completes every tile of the frames in flight on w; returns the frames finished. */
static int s_finish_all(sched_t *s, sched_worker_t *w)
{
    (void)w;
    int n = 0;
    sched_assign_t a;
    sched_frame_t *done;
    while (sched_assign_next(s, 1.0, &a))
        if (s_complete(s, &a, &done) == SCHED_R_FRAME_DONE) {
            sched_frame_finish(s, done, NULL);
            n++;
        }
    return n;
}

/* A job restored as running resumes at its first unwritten frame and never activates a written
 * one again; it ends done once the rest are written; ids continue above the stored ones. */
static void test_restore_resumes_unwritten(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    char err[256];
    assert_int_equal(sched_restore(s, 3, &sc, 1, 1, "/tmp/q.exr", 5, SCHED_JOB_DONE, "", NULL,
                                   0, 0.0, err, sizeof err), 0);
    int written[] = {1, 2, 4, 7};
    assert_int_equal(sched_restore(s, 5, &sc, 1, 8, "/tmp/x_%d.exr", 0, SCHED_JOB_RUNNING, "",
                                   written, 4, 0.0, err, sizeof err), 0);
    assert_int_equal(sched_restore(s, 6, &sc, 1, 2, "/tmp/y_%d.exr", 9, SCHED_JOB_QUEUED, "",
                                   NULL, 0, 0.0, err, sizeof err), 0);
    assert_int_equal(sched_restore(s, 6, &sc, 1, 2, "/tmp/z.exr", 0, SCHED_JOB_QUEUED, "", NULL,
                                   0, 0.0, err, sizeof err), -1);
    sched_set_next_id(s, 9);
    assert_null(sched_job_get(s, 1));
    assert_null(sched_job_get(s, 4));
    assert_int_equal(sched_job_get(s, 3)->state, SCHED_JOB_DONE);
    /* Both run side by side, the priority-9 job first; without it, job 5's frames. */
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    assert_int_equal(run[0]->id, 6);
    assert_int_equal(run[1]->id, 5);
    assert_int_equal(sched_cancel(s, 6), PROTO_ST_OK);
    sched_job_t *j = sched_current(s, 0.0);
    assert_int_equal(j->id, 5);
    assert_int_equal(j->frames_done, 4);
    sched_worker_t *w = s_worker(s, "w", 8);
    int order[8], n = 0;
    for (;;) {
        uint64_t job;
        int frame;
        if (!sched_wants_frame(s, &job, &frame)) {
            if (!s_finish_all(s, w)) break;
            continue;
        }
        assert_true(n < 8);
        order[n++] = frame;
        unsigned char *msg = xmalloc(4);
        memcpy(msg, "FRM", 4);
        assert_int_equal(sched_frame_ready(s, job, frame, msg, 4, 0.0), 0);
    }
    assert_int_equal(n, 4);
    assert_int_equal(order[0], 3);
    assert_int_equal(order[1], 5);
    assert_int_equal(order[2], 6);
    assert_int_equal(order[3], 8);
    assert_int_equal(sched_job_get(s, 5)->state, SCHED_JOB_DONE);
    assert_int_equal(sched_job_get(s, 5)->frames_done, 8);
    assert_int_equal(sched_submit(s, &sc, 1, 1, "/tmp/n.exr", 0), 9);
    sched_free(s);
}

/* Every state change is reported once for the store, forgotten jobs included. */
static void test_changes_for_the_store(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_set_keep_finished(s, 1);
    uint64_t id;
    assert_int_equal(sched_next_change(s, &id), 0);
    sched_worker_t *w = s_worker(s, "w", 4);
    s_feed(s);
    assert_int_equal(sched_next_change(s, &id), 1);
    assert_int_equal(id, job);
    assert_int_equal(sched_job_get(s, id)->state, SCHED_JOB_RUNNING);
    assert_int_equal(sched_next_change(s, &id), 0);
    assert_int_equal(s_finish_all(s, w), 1);
    assert_int_equal(sched_next_change(s, &id), 1);
    assert_int_equal(sched_job_get(s, id)->state, SCHED_JOB_DONE);
    assert_int_equal(sched_has_changes(s), 0);
    scene_t sc = s_scene();
    uint64_t j2 = sched_submit(s, &sc, 1, 1, "/tmp/b.exr", 0);
    assert_int_equal(sched_cancel(s, j2), PROTO_ST_OK);
    /* The cancel changed job 2 and made job 1 forgotten (keep 1). */
    int seen2 = 0, forgot1 = 0;
    while (sched_next_change(s, &id)) {
        seen2 += id == j2;
        forgot1 += id == job && sched_job_get(s, id) == NULL;
    }
    assert_int_equal(seen2, 1);
    assert_int_equal(forgot1, 1);
    sched_free(s);
}

/* A frame whose last tile hangs on one worker holds the window: the frames after it do not
 * stream past it (a worker's frame cache would drop it before its tile is requeued there). */
static void test_window_from_oldest_frame(void **st)
{
    (void)st;
    uint64_t job, wj;
    int wf;
    sched_t *s = s_new(1, 5, &job);
    sched_worker_t *slow = s_worker(s, "slow", 1);
    s_feed(s);
    sched_assign_t a, b;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);        /* frame 1 tile 0 on slow */
    assert_ptr_equal(a.worker, slow);
    sched_worker_t *fast = s_worker(s, "fast", 8);
    sched_frame_t *done;
    assert_int_equal(sched_assign_next(s, 0.0, &b), 1);        /* frame 1 tile 1 on fast */
    assert_ptr_equal(b.worker, fast);
    assert_int_equal(s_complete(s, &b, &done), SCHED_R_ACCEPTED);
    s_feed(s);                                                   /* frame 2 */
    assert_int_equal(s_finish_all(s, fast), 1);                  /* frame 2 done on fast */
    assert_int_equal(sched_wants_frame(s, &wj, &wf), 0);         /* frame 1 still holds it */
    assert_int_equal(s_complete(s, &a, &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, NULL);
    assert_int_equal(sched_wants_frame(s, &wj, &wf), 1);
    assert_int_equal(wf, 3);
    sched_free(s);
}

/* --skip-existing and STATUS's times: skipped frames count as written, a job whose every frame
 * is skipped ends DONE without a tile, and the times are the clock the calls gave. */
static void test_skip_and_times(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    sched_clock(s, 5.0);
    uint64_t job = sched_submit(s, &sc, 3, 5, "/tmp/x_%d.exr", 0);
    proto_job_info_t info;
    sched_job_info(s, sched_job_get(s, job), 5.0, &info);
    assert_true(info.first == 3 && info.last == 5 && strcmp(info.scene, sc.name) == 0);
    assert_true(info.submitted == 5.0 && info.started == 0 && info.ended == 0);
    assert_non_null(sched_current(s, 7.0));
    uint64_t wj;
    int wf;
    assert_int_equal(sched_wants_frame(s, &wj, &wf), 1);
    assert_int_equal(wf, 3);
    assert_int_equal(sched_frame_skip(s, job, 4, 7.5), -1);   /* not the frame it wants */
    assert_int_equal(sched_frame_skip(s, job, 3, 7.5), 0);
    assert_int_equal(sched_wants_frame(s, &wj, &wf), 1);
    assert_int_equal(wf, 4);
    assert_int_equal(sched_frame_skip(s, job, 4, 8.0), 0);
    sched_job_t *j = sched_job_get(s, job);
    assert_int_equal(j->frames_done, 2);
    assert_int_equal(j->state, SCHED_JOB_RUNNING);
    assert_true(j->written[0] && j->written[1] && !j->written[2]);
    assert_int_equal(sched_frame_skip(s, job, 5, 9.25), 0);
    assert_int_equal(j->state, SCHED_JOB_DONE);
    sched_job_info(s, j, 12.0, &info);
    assert_true(info.started == 7.0 && info.ended == 9.25 && info.frames_done == 3);
    /* a cancel is stamped with the latest clock */
    uint64_t job2 = sched_submit(s, &sc, 1, 1, "/tmp/y_%d.exr", 0);
    sched_clock(s, 20.0);
    assert_int_equal(sched_cancel(s, job2), PROTO_ST_OK);
    sched_job_info(s, sched_job_get(s, job2), 21.0, &info);
    assert_true(info.started == 0 && info.ended == 20.0);
    sched_free(s);
}

/* Activates the next frame with a dummy FRAME ("FRM") and, from the second frame of the job on,
 * a dummy FRAME_DELTA ("DL", the frame number, 0) on the frame before. */
static int s_feed_delta(sched_t *s)
{
    uint64_t job;
    int frame;
    assert_true(sched_current(s, 0.0) != NULL);
    assert_int_equal(sched_wants_frame(s, &job, &frame), 1);
    unsigned char *msg = xmalloc(4), *delta = xmalloc(4);
    memcpy(msg, "FRM", 4);
    memcpy(delta, "DL", 2);
    delta[2] = (unsigned char)frame;
    delta[3] = 0;
    assert_int_equal(sched_frame_ready(s, job, frame, msg, 4, 0.0), 0);
    if (frame > sched_job_get(s, job)->first) {
        assert_int_equal(sched_frame_delta(s, job, frame, delta, 4), 0);
        /* one delta a frame, and none for a frame not in flight */
        assert_int_equal(sched_frame_delta(s, job, frame, delta, 4), -1);
        assert_int_equal(sched_frame_delta(s, job, frame + 1, delta, 4), -1);
    }
    free(frame > sched_job_get(s, job)->first ? NULL : delta);
    return frame;
}

/* What assignment i of the last s_frame_round sent before its TILE: 'J' for the JOB, then 'F'
 * for the FRAME or 'D' for the FRAME_DELTA (the messages are freed with the frame). */
static char s_sent[2][4];

static void s_note(int i, const sched_assign_t *a)
{
    int k = 0;
    memset(s_sent[i], 0, sizeof s_sent[i]);
    if (a->job_msg) s_sent[i][k++] = 'J';
    if (a->gap_msg && a->gap_len == 4 && memcmp(a->gap_msg, "DL", 2) == 0 &&
        a->gap_msg[2] == a->frame - 1)
        s_sent[i][k++] = 'G';
    if (a->frame_msg && a->frame_len == 4 && memcmp(a->frame_msg, "FRM", 4) == 0 && !a->frame_delta)
        s_sent[i][k++] = 'F';
    if (a->frame_msg && a->frame_len == 4 && memcmp(a->frame_msg, "DL", 2) == 0 &&
        a->frame_msg[2] == a->frame && a->frame_delta)
        s_sent[i][k++] = 'D';
}

/* Assigns a frame's 2 tiles and completes them; a[0..1] get the assignments, s_sent what they
 * sent. */
static void s_frame_round(sched_t *s, sched_assign_t *a)
{
    sched_frame_t *done = NULL;
    for (int i = 0; i < 2; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
        s_note(i, &a[i]);
    }
    assert_int_equal(s_complete(s, &a[0], &done), SCHED_R_ACCEPTED);
    assert_int_equal(s_complete(s, &a[1], &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, NULL);
}

/* A worker that holds frame f - 1 of the job gets frame f's FRAME_DELTA, one that does not
 * (it joined later, it failed a tile of the job, its JOB came again) gets the FRAME. Frames stay
 * on the workers that hold the one before: a third idle worker first in the list gets nothing
 * while they can take the tiles. */
static void test_delta_to_holders(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 5, &job);
    sched_worker_t *c = s_worker(s, "c", 0);    /* first in the list, no credit yet */
    sched_worker_t *a = s_worker(s, "a", 1), *b = s_worker(s, "b", 1);
    sched_assign_t as[2];
    assert_int_equal(s_feed_delta(s), 1);
    s_frame_round(s, as);
    assert_true(as[0].worker == a && as[1].worker == b);
    assert_string_equal(s_sent[0], "JF");
    assert_string_equal(s_sent[1], "JF");
    sched_worker_ready(s, a, 1);
    sched_worker_ready(s, b, 1);
    sched_worker_ready(s, c, 1);
    /* Frame 2: a and b hold frame 1 and take the deltas; c, idle too, would need the FRAME. */
    assert_int_equal(s_feed_delta(s), 2);
    s_frame_round(s, as);
    assert_true(as[0].worker == a && as[1].worker == b);
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "D");
    sched_worker_ready(s, a, 1);
    sched_worker_ready(s, b, 1);
    /* Frame 3: a's tile fails; the retry goes to c, which gets the JOB and the FRAME. */
    assert_int_equal(s_feed_delta(s), 3);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &as[i]), 1);
        s_note(i, &as[i]);
    }
    assert_true(as[0].worker == a);
    assert_string_equal(s_sent[0], "D");
    assert_int_equal(sched_tile_failed(s, a, job, 3, as[0].tile, as[0].attempt, 0, "no base", 0.0),
                     SCHED_R_ACCEPTED);
    sched_assign_t r;
    assert_int_equal(sched_assign_next(s, 0.0, &r), 1);
    assert_ptr_equal(r.worker, c);
    s_note(0, &r);
    assert_string_equal(s_sent[0], "JF");
    sched_frame_t *done = NULL;
    assert_int_equal(s_complete(s, &r, &done), SCHED_R_ACCEPTED);
    assert_int_equal(s_complete(s, &as[1], &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, NULL);
    sched_worker_ready(s, a, 1);
    sched_worker_ready(s, b, 1);
    sched_worker_ready(s, c, 1);
    /* Frame 4: b and c hold frame 3 (deltas); a, whose held frames were forgotten, does not. */
    assert_int_equal(s_feed_delta(s), 4);
    s_frame_round(s, as);
    assert_true(as[0].worker == c && as[1].worker == b);
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "D");
    /* A worker that says HELLO again holds nothing: its next frame comes whole, after the JOB. */
    sched_worker_hello(s, "b", 1, "b", 1, 1, 1, 0.0);
    sched_worker_ready(s, b, 1);
    sched_worker_ready(s, c, 1);
    sched_worker_lost(s, a, 0, "bye", 0.0);
    assert_int_equal(s_feed_delta(s), 5);
    s_frame_round(s, as);
    assert_true(as[0].worker == c && as[1].worker == b);
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "JF");
    sched_free(s);
}

/* A worker that missed one frame gets that frame's FRAME_DELTA and then the next one's (even
 * when the frame it missed is finished); one that missed two gets the whole FRAME. */
static void test_delta_after_a_gap(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 6, &job);
    sched_worker_t *a = s_worker(s, "a", 1), *b = s_worker(s, "b", 1);
    sched_assign_t as[2];
    sched_frame_t *done = NULL;
    s_feed_delta(s);
    s_frame_round(s, as);
    assert_string_equal(s_sent[0], "JF");
    assert_string_equal(s_sent[1], "JF");
    /* Frame 2 on a alone (b has no credit). */
    sched_worker_ready(s, a, 1);
    sched_worker_ready(s, b, 0);
    s_feed_delta(s);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &as[i]), 1);
        assert_ptr_equal(as[i].worker, a);
        s_note(i, &as[i]);
        assert_int_equal(s_complete(s, &as[i], &done), i ? SCHED_R_FRAME_DONE : SCHED_R_ACCEPTED);
        sched_worker_ready(s, a, 1);
    }
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "");
    sched_frame_finish(s, done, NULL);
    /* Frame 3: a holds 2 (one delta); b holds 1: frame 2's delta, finished as it is, then 3's. */
    sched_worker_ready(s, b, 1);
    s_feed_delta(s);
    s_frame_round(s, as);
    assert_true(as[0].worker == a && as[1].worker == b);
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "GD");
    /* Frames 4 and 5 on a alone, then frame 6: b holds 3, two behind 5: the whole FRAME. */
    for (int f = 4; f <= 5; f++) {
        sched_worker_ready(s, a, 2);
        sched_worker_ready(s, b, 0);
        s_feed_delta(s);
        s_frame_round(s, as);
        assert_true(as[0].worker == a && as[1].worker == a);
    }
    sched_worker_ready(s, a, 1);
    sched_worker_ready(s, b, 1);
    s_feed_delta(s);
    s_frame_round(s, as);
    assert_true(as[0].worker == a && as[1].worker == b);
    assert_string_equal(s_sent[0], "D");
    assert_string_equal(s_sent[1], "F");
    sched_free(s);
}

/* sched_prefer's keys in order: not failed on the tile, idle, affinity, free credit. */
static void test_prefer_order(void **st)
{
    (void)st;
    sched_frame_t f;
    memset(&f, 0, sizeof f);
    f.job = 7;
    f.frame = 10;
    uint64_t sent[1] = {3};
    f.sent.serials = sent;
    f.sent.n = 1;
    unsigned char dummy = 0;
    f.delta_msg = &dummy;
    sched_t *s = sched_new(32, 10.0);
    sched_worker_t has, prev, none;
    memset(&has, 0, sizeof has);
    memset(&prev, 0, sizeof prev);
    memset(&none, 0, sizeof none);
    has.serial = 3;                 /* was sent frame 10 */
    prev.serial = 4;
    prev.held[1] = (sched_held_t){.job = 7, .frame = 9, .stamp = 1};
    none.serial = 5;
    none.held[0] = (sched_held_t){.job = 8, .frame = 9, .stamp = 1};   /* another job's 9 */
    has.capacity = prev.capacity = none.capacity = 4;
    assert_int_equal(sched_affinity(s, &has, &f), SCHED_NEEDS_NOTHING);
    assert_int_equal(sched_affinity(s, &prev, &f), SCHED_NEEDS_DELTA);
    assert_int_equal(sched_affinity(s, &none, &f), SCHED_NEEDS_FRAME);
    f.delta_msg = NULL;             /* no delta: holding frame 9 is worth nothing */
    assert_int_equal(sched_affinity(s, &prev, &f), SCHED_NEEDS_FRAME);
    /* frame 8 without frame 9's delta (the scheduler has no frame 9) */
    f.delta_msg = &dummy;
    prev.held[1].frame = 8;
    assert_int_equal(sched_affinity(s, &prev, &f), SCHED_NEEDS_FRAME);
    prev.held[1].frame = 9;
    f.delta_msg = &dummy;
    /* all idle: affinity decides, whatever the free credit */
    none.capacity = 8;
    assert_true(sched_prefer(s, &has, 0, &prev, 0, &f) > 0);
    assert_true(sched_prefer(s, &prev, 0, &none, 0, &f) > 0);
    assert_true(sched_prefer(s, &none, 0, &has, 0, &f) < 0);
    /* an idle worker before a busy one that holds the frame */
    has.inflight = 1;
    assert_true(sched_prefer(s, &none, 0, &has, 0, &f) > 0);
    /* a worker the tile failed on last of all */
    assert_true(sched_prefer(s, &none, 1, &has, 0, &f) < 0);
    /* equal keys: free credit; all equal: 0 */
    has.inflight = 0;
    sched_worker_t twin = has;
    twin.capacity = 2;
    assert_true(sched_prefer(s, &has, 0, &twin, 0, &f) > 0);
    twin.capacity = 4;
    assert_int_equal(sched_prefer(s, &has, 0, &twin, 0, &f), 0);
    sched_free(s);
}

/* Feeds job's next frame (it must want one). */
static void s_feed_job(sched_t *s, uint64_t job)
{
    int frame;
    sched_job_t *const *run;
    sched_running(s, 0.0, &run);
    assert_int_equal(sched_job_wants_frame(s, sched_job_get(s, job), &frame), 1);
    unsigned char *msg = xmalloc(4);
    memcpy(msg, "FRM", 4);
    assert_int_equal(sched_frame_ready(s, job, frame, msg, 4, 0.0), 0);
}

/* Issue 23: a priority-5 job submitted while a long priority-0 job runs runs beside it; the
 * tile in flight finishes, and once its frame is ready every next tile is the new job's,
 * until it is done, while the long job still runs. */
static void test_priority_job_beside_long_one(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 100, "/tmp/a_%d.exr", 0);
    sched_worker_t *w = s_worker(s, "w", 2);
    s_feed_job(s, a);
    sched_assign_t t, t1, u;
    sched_frame_t *done;
    assert_int_equal(sched_assign_next(s, 0.0, &t), 1);
    assert_int_equal(sched_assign_next(s, 0.0, &t1), 1);
    assert_int_equal(t1.job, a);
    uint64_t b = sched_submit(s, &sc, 1, 2, "/tmp/b_%d.exr", 5);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    assert_int_equal(run[0]->id, b);
    assert_int_equal(run[1]->id, a);
    /* No credit while a's tiles are out: nothing goes, and b's frame is not ready yet. */
    assert_int_equal(sched_assign_next(s, 0.0, &u), 0);
    s_feed_job(s, b);
    s_feed_job(s, a);       /* a's frame 1 is all assigned: its frame 2 is ready too */
    assert_int_equal(s_complete(s, &t, &done), SCHED_R_ACCEPTED);
    /* The next tiles are b's, its JOB and FRAME with the first, until b is done (its frames
     * ready as soon as it wants them, as a producer that is ahead has them). */
    int b_tiles = 0, frame;
    while (sched_job_get(s, b)->state == SCHED_JOB_RUNNING) {
        if (sched_job_wants_frame(s, sched_job_get(s, b), &frame)) s_feed_job(s, b);
        assert_int_equal(sched_assign_next(s, 0.0, &u), 1);
        assert_int_equal(u.job, b);
        if (b_tiles++ == 0) {
            assert_non_null(u.job_msg);
            assert_non_null(u.frame_msg);
        }
        int rc = s_complete(s, &u, &done);
        if (rc == SCHED_R_FRAME_DONE) sched_frame_finish(s, done, NULL);
    }
    assert_int_equal(b_tiles, 4);
    assert_int_equal(sched_job_get(s, b)->state, SCHED_JOB_DONE);
    assert_int_equal(sched_job_get(s, a)->state, SCHED_JOB_RUNNING);
    /* Then a's tiles again, from its oldest frame with one pending. */
    assert_int_equal(sched_assign_next(s, 0.0, &u), 1);
    assert_int_equal(u.job, a);
    assert_int_equal(u.frame, 2);
    assert_int_equal(w->inflight, 2);
    assert_int_equal(s_complete(s, &t1, &done), SCHED_R_FRAME_DONE);
    sched_free(s);
}

/* Up to SCHED_MAX_RUNNING jobs run; a better one takes the worst one's place, which goes back
 * to queued (its frames dropped, its credit back) and runs again when there is room. */
static void test_preempt_beyond_max_running(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t id[SCHED_MAX_RUNNING];
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) id[i] = sched_submit(s, &sc, 1, 3, "/tmp/p_%d.exr", 0);
    sched_worker_t *w = s_worker(s, "w", 8);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 0.0, &run), SCHED_MAX_RUNNING);
    uint64_t worst = id[SCHED_MAX_RUNNING - 1];
    s_feed_job(s, worst);
    sched_assign_t t;
    assert_int_equal(sched_assign_next(s, 0.0, &t), 1);
    assert_int_equal(t.job, worst);
    uint64_t hi = sched_submit(s, &sc, 1, 1, "/tmp/hi.exr", 5);
    assert_int_equal(sched_running(s, 0.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(run[0]->id, hi);
    assert_int_equal(sched_job_get(s, worst)->state, SCHED_JOB_QUEUED);
    assert_int_equal(sched_frames_in_flight(s, worst), 0);
    assert_int_equal(w->inflight, 0);
    sched_frame_t *done;
    assert_int_equal(s_complete(s, &t, &done), SCHED_R_DROPPED);
    assert_int_equal(sched_cancel(s, hi), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 0.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(run[SCHED_MAX_RUNNING - 1]->id, worst);
    assert_int_equal(sched_job_get(s, worst)->starts, 2);
    sched_free(s);
}

/* The ETA tests' start: SCHED_MAX_RUNNING four-frame jobs run from 1 s; the last of them
 * (returned) has one frame written at 11 s, when a better job (*hi) takes its place. */
static sched_job_t *s_preempted_after_a_frame(sched_t *s, uint64_t *hi)
{
    scene_t sc = s_scene();
    uint64_t id[SCHED_MAX_RUNNING];
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) id[i] = sched_submit(s, &sc, 1, 4, "/tmp/w_%d.exr", 0);
    s_worker(s, "w", 8);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 1.0, &run), SCHED_MAX_RUNNING);
    sched_job_t *j = sched_job_get(s, id[SCHED_MAX_RUNNING - 1]);
    j->written[0] = 1;                          /* one frame of four in its first 10 s */
    j->frames_done = 1;
    *hi = sched_submit(s, &sc, 1, 1, "/tmp/w_hi.exr", 5);
    assert_int_equal(sched_running(s, 11.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_QUEUED);       /* pre-empted at 11 s */
    return j;
}

/* The time a started job waits in the queue (pre-empted by a better one, ended and requeued,
 * or resumed while better ones hold every place) is no part of its ETA's rate, as paused time
 * is not. */
static void test_eta_leaves_out_waits(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t hi;
    sched_job_t *j = s_preempted_after_a_frame(s, &hi);
    sched_job_t *const *run;
    sched_clock(s, 111.0);
    assert_int_equal(sched_cancel(s, hi), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 111.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_RUNNING);      /* back at 111 s */
    proto_job_info_t info;
    sched_job_info(s, j, 113.0, &info);
    /* 12 s of running for 1 frame: 3 frames left, 36 s; not (112 / 1) * 3. */
    assert_true(fabs(info.eta - 36.0) < 1e-9);
    /* It ends at 121 s and is requeued for one frame at 301 s, starting again at once: the
     * 180 s it sat ended are left out too. */
    for (int f = 0; f < 4; f++) j->written[f] = 1;
    j->frames_done = 4;                      /* the requeue takes frame 4 back */
    sched_clock(s, 121.0);
    assert_int_equal(sched_cancel(s, j->id), PROTO_ST_OK);
    sched_clock(s, 301.0);
    char why[128];
    assert_int_equal(sched_requeue(s, j->id, 4, 4, why, sizeof why), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 301.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_RUNNING);
    sched_job_info(s, j, 303.0, &info);
    /* 22 s of running (10 + 10 before its end, 2 now) for its 3 frames: 1 left, 22 / 3 s. */
    assert_true(fabs(info.eta - 22.0 / 3.0) < 1e-9);
    /* Paused at 303 s, resumed at 403 s while four better jobs hold every place, and running
     * again at 503 s: the pause and the wait after it are both left out. */
    sched_clock(s, 303.0);
    assert_int_equal(sched_pause(s, j->id, 1), PROTO_ST_OK);
    uint64_t better[SCHED_MAX_RUNNING];
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) better[i] = sched_submit(s, &sc, 1, 1, "/tmp/w_b.exr", 9);
    assert_int_equal(sched_running(s, 303.0, &run), SCHED_MAX_RUNNING);
    sched_clock(s, 403.0);
    assert_int_equal(sched_pause(s, j->id, 0), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 403.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_QUEUED);
    sched_clock(s, 503.0);
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) assert_int_equal(sched_cancel(s, better[i]), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 503.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_RUNNING);
    sched_job_info(s, j, 504.0, &info);
    /* 23 s of running (22 + 1 now) for its 3 frames: 1 left, 23 / 3 s. */
    assert_true(fabs(info.eta - 23.0 / 3.0) < 1e-9);
    sched_free(s);
}

/* Waits and pauses together: a pre-empted job paused while it waits, resumed while the better
 * job still runs; then paused, cancelled, requeued while paused and resumed. Each second is
 * counted once, as running, paused or waiting. */
static void test_eta_waits_and_pauses(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    uint64_t hi;
    sched_job_t *j = s_preempted_after_a_frame(s, &hi);
    sched_job_t *const *run;
    sched_clock(s, 21.0);
    assert_int_equal(sched_pause(s, j->id, 1), PROTO_ST_OK);            /* waited 10 s */
    sched_clock(s, 41.0);
    assert_int_equal(sched_pause(s, j->id, 0), PROTO_ST_OK);            /* paused 20 s */
    assert_int_equal(sched_running(s, 41.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_QUEUED);
    sched_clock(s, 51.0);
    assert_int_equal(sched_cancel(s, hi), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 51.0, &run), SCHED_MAX_RUNNING);  /* waited 10 s more */
    assert_int_equal(j->state, SCHED_JOB_RUNNING);
    proto_job_info_t info;
    sched_job_info(s, j, 53.0, &info);
    assert_true(info.paused_s == 20.0);
    /* 12 s of running for 1 frame: 3 left, 36 s. */
    assert_true(fabs(info.eta - 36.0) < 1e-9);
    sched_clock(s, 53.0);
    assert_int_equal(sched_pause(s, j->id, 1), PROTO_ST_OK);
    for (int f = 0; f < 4; f++) j->written[f] = 1;
    j->frames_done = 4;
    sched_clock(s, 63.0);
    assert_int_equal(sched_cancel(s, j->id), PROTO_ST_OK);              /* paused 10 s more */
    sched_clock(s, 163.0);
    char why[128];
    assert_int_equal(sched_requeue(s, j->id, 4, 4, why, sizeof why), PROTO_ST_OK);  /* 100 s ended */
    assert_int_equal(j->paused, 1);
    sched_clock(s, 173.0);
    assert_int_equal(sched_pause(s, j->id, 0), PROTO_ST_OK);            /* paused 10 s more */
    assert_int_equal(sched_running(s, 173.0, &run), SCHED_MAX_RUNNING);
    assert_int_equal(j->state, SCHED_JOB_RUNNING);
    sched_job_info(s, j, 175.0, &info);
    assert_true(info.paused_s == 40.0);
    /* 14 s of running (10, 2 and 2) for 3 frames: 1 left, 14 / 3 s. */
    assert_true(fabs(info.eta - 14.0 / 3.0) < 1e-9);
    sched_free(s);
}

/* Pause sends a running job back to queued and keeps it there; resume lets it run again;
 * a priority change reorders the running jobs; requeue renders written frames again, also of
 * a job that ended. */
static void test_pause_priority_requeue(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 2, "/tmp/a_%d.exr", 0);
    uint64_t b = sched_submit(s, &sc, 1, 1, "/tmp/b.exr", 0);
    sched_worker_t *w = s_worker(s, "w", 8);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    s_feed_job(s, a);
    sched_assign_t t;
    assert_int_equal(sched_assign_next(s, 0.0, &t), 1);
    assert_int_equal(sched_pause(s, a, 1), PROTO_ST_OK);
    assert_int_equal(sched_job_get(s, a)->state, SCHED_JOB_QUEUED);
    assert_int_equal(sched_job_get(s, a)->paused, 1);
    assert_int_equal(w->inflight, 0);
    assert_int_equal(sched_running(s, 0.0, &run), 1);
    assert_int_equal(run[0]->id, b);
    assert_int_equal(sched_pause(s, a, 0), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    assert_int_equal(run[0]->id, a);
    assert_int_equal(sched_set_priority(s, b, 3), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    assert_int_equal(run[0]->id, b);
    assert_int_equal(sched_pause(s, 99, 1), PROTO_ST_NOTFOUND);
    /* b done, then frame 1 of it again */
    s_feed_job(s, b);
    assert_int_equal(s_finish_all(s, w), 1);
    assert_int_equal(sched_job_get(s, b)->state, SCHED_JOB_DONE);
    assert_int_equal(sched_pause(s, b, 1), PROTO_ST_STATE);
    assert_int_equal(sched_set_priority(s, b, 1), PROTO_ST_STATE);
    char why[256];
    assert_int_equal(sched_requeue(s, b, 2, 2, why, sizeof why), PROTO_ST_BADREQ);
    assert_int_equal(sched_requeue(s, b, 1, 1, why, sizeof why), PROTO_ST_OK);
    assert_int_equal(sched_job_get(s, b)->state, SCHED_JOB_QUEUED);
    assert_int_equal(sched_job_get(s, b)->frames_done, 0);
    assert_int_equal(sched_running(s, 0.0, &run), 2);
    s_feed_job(s, b);
    assert_int_equal(s_finish_all(s, w), 1);
    assert_int_equal(sched_job_get(s, b)->state, SCHED_JOB_DONE);
    sched_free(s);
}

/* A cancelled job requeued for some frames renders those and is done: the frames it never
 * wrote outside them leave its list (which the master records), the written ones stay. */
static void test_requeue_cancelled_renders_only_those(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 10, "/tmp/rc_%d.exr", 0);
    sched_job_t *j = sched_job_get(s, a);
    j->written[0] = j->written[1] = j->written[2] = 1;   /* frames 1-3 written */
    j->frames_done = 3;
    assert_int_equal(sched_cancel(s, a), PROTO_ST_OK);
    char why[256];
    assert_int_equal(sched_requeue(s, a, 2, 5, why, sizeof why), PROTO_ST_OK);
    assert_int_equal(j->state, SCHED_JOB_QUEUED);
    assert_int_equal(j->nframes, 5);          /* 1 written, 2-5 asked; 6-10 left out */
    assert_int_equal(j->frames_done, 1);
    assert_string_equal(j->frames, "1-5");
    assert_int_equal(j->written[5], SCHED_NOT_IN_JOB);
    /* The same of a job still running keeps every frame: they are its work. */
    uint64_t b = sched_submit(s, &sc, 1, 10, "/tmp/rr_%d.exr", 0);
    assert_int_equal(sched_requeue(s, b, 2, 3, why, sizeof why), PROTO_ST_OK);
    assert_int_equal(sched_job_get(s, b)->nframes, 10);
    assert_null(sched_job_get(s, b)->frames);
    /* A gap: frames 1 and 9 asked of a job that wrote none. */
    uint64_t c = sched_submit(s, &sc, 1, 10, "/tmp/rg_%d.exr", 0);
    assert_int_equal(sched_cancel(s, c), PROTO_ST_OK);
    assert_int_equal(sched_requeue(s, c, 9, 9, why, sizeof why), PROTO_ST_OK);
    assert_string_equal(sched_job_get(s, c)->frames, "9");
    assert_int_equal(sched_job_get(s, c)->nframes, 1);
    /* A job whose listed frames were all written loses none: its list keeps its own text (as
     * ranges, 1-10000x2 would be longer than a list may be, and the requeue refused). */
    uint64_t d = sched_submit(s, &sc, 1, 9, "/tmp/rd_%d.exr", 0);
    sched_job_t *jd = sched_job_get(s, d);
    jd->frames = strdup("1-9x2");
    for (int f = 1; f <= 9; f++) jd->written[f - 1] = f % 2 ? 1 : SCHED_NOT_IN_JOB;
    jd->nframes = jd->frames_done = 5;
    assert_int_equal(sched_cancel(s, d), PROTO_ST_OK);
    assert_true(jd->state >= SCHED_JOB_DONE);
    assert_int_equal(sched_requeue(s, d, 3, 5, why, sizeof why), PROTO_ST_OK);
    assert_string_equal(jd->frames, "1-9x2");
    assert_int_equal(jd->nframes, 5);
    assert_int_equal(jd->frames_done, 3);
    sched_free(s);
}

/* Paused time: counted from the start (not before), through ended pauses and the current one,
 * left out of the ETA; a job that ends paused keeps the total. */
static void test_paused_time(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 4, "/tmp/pt_%d.exr", 0);
    sched_clock(s, 1.0);
    assert_int_equal(sched_pause(s, a, 1), PROTO_ST_OK);   /* before it started: no part */
    sched_clock(s, 5.0);
    assert_int_equal(sched_pause(s, a, 0), PROTO_ST_OK);
    sched_worker_t *w = s_worker(s, "w", 8);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 10.0, &run), 1);
    proto_job_info_t info;
    sched_job_info(s, sched_job_get(s, a), 12.0, &info);
    assert_true(info.paused_s == 0);
    sched_job_t *j = sched_job_get(s, a);
    j->written[0] = 1;                          /* one frame of four in 2 s of running */
    j->frames_done = 1;
    sched_clock(s, 12.0);
    assert_int_equal(sched_pause(s, a, 1), PROTO_ST_OK);
    sched_job_info(s, j, 112.0, &info);
    assert_true(info.paused_s == 100.0);
    sched_clock(s, 112.0);
    assert_int_equal(sched_pause(s, a, 0), PROTO_ST_OK);
    assert_int_equal(sched_running(s, 112.0, &run), 1);
    sched_job_info(s, j, 112.0, &info);
    assert_true(info.paused_s == 100.0);
    /* 2 s of running for 1 frame: 3 frames left, 6 s; not (102 / 1) * 3. */
    assert_true(fabs(info.eta - 6.0) < 1e-9);
    sched_clock(s, 120.0);
    assert_int_equal(sched_pause(s, a, 1), PROTO_ST_OK);
    sched_clock(s, 130.0);
    assert_int_equal(sched_cancel(s, a), PROTO_ST_OK);
    sched_job_info(s, j, 500.0, &info);
    assert_true(info.paused_s == 110.0);
    (void)w;
    sched_free(s);
}

/* --after: a job waits for its dependencies, starts when they are done, and fails naming the
 * one that failed or was cancelled (down a chain); one after an ended failed job fails at once. */
static void test_after(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    uint64_t a = sched_submit(s, &sc, 1, 1, "/tmp/a.exr", 0);
    uint64_t b = sched_submit(s, &sc, 1, 1, "/tmp/b.exr", 9);
    assert_int_equal(sched_set_after(s, b, &a, 1), 0);
    proto_job_info_t info;
    sched_job_info(s, sched_job_get(s, b), 0.0, &info);
    assert_true(info.nafter == 1 && info.after[0] == a);
    uint64_t c = sched_submit(s, &sc, 1, 1, "/tmp/c.exr", 9);
    assert_int_equal(sched_set_after(s, c, &b, 1), 0);
    assert_string_equal(sched_job_get(s, c)->message, "waiting for job 2");
    sched_worker_t *w = s_worker(s, "w", 8);
    sched_job_t *const *run;
    assert_int_equal(sched_running(s, 0.0, &run), 1);
    assert_int_equal(run[0]->id, a);
    s_feed_job(s, a);
    assert_int_equal(s_finish_all(s, w), 1);
    assert_int_equal(sched_running(s, 0.0, &run), 1);
    assert_int_equal(run[0]->id, b);
    assert_string_equal(sched_job_get(s, b)->message, "");
    assert_int_equal(sched_cancel(s, b), PROTO_ST_OK);
    assert_int_equal(sched_job_get(s, c)->state, SCHED_JOB_FAILED);
    assert_string_equal(sched_job_get(s, c)->message, "job 2, which it runs after, was cancelled");
    uint64_t d = sched_submit(s, &sc, 1, 1, "/tmp/d.exr", 0);
    assert_int_equal(sched_set_after(s, d, &c, 1), 0);
    assert_int_equal(sched_job_get(s, d)->state, SCHED_JOB_FAILED);
    assert_string_equal(sched_job_get(s, d)->message, "job 3, which it runs after, failed");
    char why[128];
    assert_int_equal(sched_after_failed(s, &c, 1, why, sizeof why), c);
    assert_string_equal(why, "job 3, which it runs after, failed");
    assert_int_equal(sched_after_failed(s, &a, 1, why, sizeof why), 0);
    sched_job_info(s, sched_job_get(s, d), 0.0, &info);
    assert_true(info.nafter == 1 && info.after[0] == c);   /* ended, its parents still shown */
    uint64_t e = sched_submit(s, &sc, 1, 1, "/tmp/e.exr", 0);
    uint64_t gone = 1000;
    assert_int_equal(sched_set_after(s, e, &gone, 1), 0);
    assert_int_equal(sched_running(s, 0.0, &run), 1);
    assert_int_equal(run[0]->id, e);
    sched_free(s);
}

/* A worker that lost a frame it was not sent again with the tile (its cache let it go) fails
 * the tile as "missing": requeued, not counted, and the retry carries the FRAME; missing again
 * after that counts as a failure. */
static void test_missing_frame_is_no_failure(void **st)
{
    (void)st;
    uint64_t job;
    sched_t *s = s_new(1, 1, &job);
    sched_worker_t *w = s_worker(s, "w", 1);
    s_feed(s);
    sched_assign_t a;
    sched_frame_t *done;
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_non_null(a.frame_msg);
    assert_int_equal(s_complete(s, &a, &done), SCHED_R_ACCEPTED);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_null(a.frame_msg);
    assert_int_equal(sched_tile_failed(s, w, job, a.frame, a.tile, a.attempt, PROTO_MISSING_FRAME,
                                       "frame data missing", 1.0), SCHED_R_ACCEPTED);
    assert_int_equal(w->failures, 0);
    assert_int_equal(sched_assign_next(s, 0.0, &a), 1);
    assert_non_null(a.frame_msg);
    assert_non_null(a.job_msg);
    assert_int_equal(sched_tile_failed(s, w, job, a.frame, a.tile, a.attempt, PROTO_MISSING_FRAME,
                                       "frame data missing", 1.0), SCHED_R_ACCEPTED);
    assert_int_equal(w->failures, 1);
    sched_free(s);
}

/* A RESULT of a with a tally whose pixels' squared errors add up to the tile's share of a frame
 * error e (the 64 x 32 frame's two tiles alike), and flags. */
static int s_complete_err(sched_t *s, const sched_assign_t *a, double e, uint64_t capped,
                          uint32_t floor, sched_frame_t **done)
{
    sched_tally_t t = {{0, 0}, 100, capped, 1, floor};
    errsum_add_value(&t.err2, e * e * 3.0 * 64 * 32 / 2);
    return sched_result(s, a->worker, a->job, a->frame, a->tile, a->attempt, a->rect, 4, s_px, &t,
                        1.0, done);
}

/* Adaptive sampling's passes: a frame that ends above render.target_error sends every tile
 * out again with a lower target (the last one scaled by the miss and 0.9), drops the last
 * pass's late results, and is done once it meets the target; a plan at its floor, every pixel
 * at max_spp, or SCHED_MAX_PASSES end it above; a frame without a target takes one pass. */
static void test_adaptive_passes(void **st)
{
    (void)st;
    sched_t *s = sched_new(32, 10.0);
    scene_t sc = s_scene();
    sc.target_error = 0.01;
    uint64_t job = sched_submit(s, &sc, 1, 5, "/tmp/x_%d.exr", 0);
    sched_worker_t *w = s_worker(s, "w", 8);
    sched_assign_t a[2], b[2];
    sched_frame_t *done;

    /* Frame 1: 0.02, then 0.009 under the pass's target 0.01 * (0.01 / 0.02) * 0.9. */
    s_feed(s);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
        assert_true(a[i].target == 0);
    }
    assert_int_equal(s_complete_err(s, &a[0], 0.02, 0, 0, &done), SCHED_R_ACCEPTED);
    assert_int_equal(s_complete_err(s, &a[1], 0.02, 0, 0, &done), SCHED_R_ACCEPTED);
    assert_null(done);
    sched_frame_t *f = sched_frame_get(s, job, 1);
    assert_non_null(f);
    assert_int_equal(f->pass, 1);
    assert_int_equal(f->tiles_done, 0);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(sched_assign_next(s, 0.0, &b[i]), 1);
        assert_int_equal(b[i].frame, 1);
        assert_int_equal(b[i].tile, a[i].tile);
        assert_true(b[i].attempt > a[i].attempt);
        assert_true(fabs(b[i].target - 0.0045) < 1e-12);
        assert_null(b[i].frame_msg);    /* the worker holds the frame */
    }
    assert_int_equal(s_complete_err(s, &a[0], 0.009, 0, 0, &done), SCHED_R_DROPPED);
    assert_int_equal(s_complete_err(s, &b[0], 0.009, 0, 0, &done), SCHED_R_ACCEPTED);
    assert_int_equal(s_complete_err(s, &b[1], 0.009, 0, 0, &done), SCHED_R_FRAME_DONE);
    assert_ptr_equal(done, f);
    assert_true(fabs(sched_frame_error(done) - 0.009) < 1e-12);
    assert_int_equal(done->tally.samples, 200);     /* this pass's samples, not both */
    sched_frame_finish(s, done, NULL);

    /* Frame 2: at the floor, done above the target after one pass; frame 3: every pixel at
     * max_spp, the same. */
    for (int fr = 2; fr <= 3; fr++) {
        s_feed(s);
        for (int i = 0; i < 2; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
        uint64_t capped = fr == 3 ? 32 * 32 : 0;
        s_complete_err(s, &a[0], 0.05, capped, fr == 2, &done);
        assert_int_equal(s_complete_err(s, &a[1], 0.05, capped, 0, &done), SCHED_R_FRAME_DONE);
        assert_int_equal(done->pass, 0);
        sched_frame_finish(s, done, NULL);
    }

    /* Frame 4: never meets it: SCHED_MAX_PASSES passes, each target lower than the last. */
    s_feed(s);
    double last = 1;
    int passes = 0;
    for (;;) {
        for (int i = 0; i < 2; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
        double t = a[0].target > 0 ? a[0].target : sc.target_error;
        assert_true(t < last);
        last = t;
        passes++;
        s_complete_err(s, &a[0], 0.05, 0, 0, &done);
        int rc = s_complete_err(s, &a[1], 0.05, 0, 0, &done);
        if (rc == SCHED_R_FRAME_DONE) break;
        assert_int_equal(rc, SCHED_R_ACCEPTED);
    }
    assert_int_equal(passes, SCHED_MAX_PASSES);
    assert_int_equal(done->pass, SCHED_MAX_PASSES - 1);
    sched_frame_finish(s, done, NULL);
    (void)w;
    sched_free(s);

    /* Without a target, an error is only reported. */
    s = s_new(1, 1, &job);
    s_worker(s, "w", 8);
    s_feed(s);
    for (int i = 0; i < 2; i++) assert_int_equal(sched_assign_next(s, 0.0, &a[i]), 1);
    s_complete_err(s, &a[0], 0.05, 0, 0, &done);
    assert_int_equal(s_complete_err(s, &a[1], 0.05, 0, 0, &done), SCHED_R_FRAME_DONE);
    sched_frame_finish(s, done, NULL);
    sched_free(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fifo_within_priority),
        cmocka_unit_test(test_credit_and_frame_once),
        cmocka_unit_test(test_job_once_per_worker),
        cmocka_unit_test(test_credit_scales_with_threads),
        cmocka_unit_test(test_attempts_and_late_results),
        cmocka_unit_test(test_requeue_on_worker_loss),
        cmocka_unit_test(test_three_distinct_workers_fail_job),
        cmocka_unit_test(test_undelivered_not_blamed),
        cmocka_unit_test(test_retry_elsewhere_and_failure_cap), cmocka_unit_test(test_eta_within_first_frame), cmocka_unit_test(test_cancel),
        cmocka_unit_test(test_frame_completion),
        cmocka_unit_test(test_lost_workers_listed),
        cmocka_unit_test(test_keep_finished),
        cmocka_unit_test(test_restore_resumes_unwritten),
        cmocka_unit_test(test_job_again_resends_every_frame),
        cmocka_unit_test(test_window_from_oldest_frame),
        cmocka_unit_test(test_changes_for_the_store),
        cmocka_unit_test(test_skip_and_times),
        cmocka_unit_test(test_delta_to_holders),
        cmocka_unit_test(test_delta_after_a_gap),
        cmocka_unit_test(test_prefer_order),
        cmocka_unit_test(test_priority_job_beside_long_one),
        cmocka_unit_test(test_preempt_beyond_max_running),
        cmocka_unit_test(test_eta_leaves_out_waits),
        cmocka_unit_test(test_eta_waits_and_pauses),
        cmocka_unit_test(test_pause_priority_requeue),
        cmocka_unit_test(test_after),
        cmocka_unit_test(test_requeue_cancelled_renders_only_those),
        cmocka_unit_test(test_paused_time),
        cmocka_unit_test(test_missing_frame_is_no_failure),
        cmocka_unit_test(test_auto_tile),
        cmocka_unit_test(test_adaptive_passes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
