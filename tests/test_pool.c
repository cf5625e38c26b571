/* test_pool.c: the thread pool and the render threads: par_for and par_start (up to
 * PAR_MAX_RUNS runs queued at once) hand every unit out exactly once on any number of threads,
 * with a thread number in range, and pool_render, and POOL_MAX_STARTED tiles in flight, give
 * render_tile's pixels and counters bit for bit for 1, 2, 3 and 7 threads, odd tile sizes and
 * strides, and through local_run (bin/stf render). */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <stdio.h>
#include <unistd.h>
#include "common/image.h"
#include "common/par.h"
#include "common/pset.h"
#include "common/scene.h"
#include "common/tiles.h"
#include "common/xalloc.h"
#include "master/anim.h"
#include "master/local.h"
#include "worker/pool.h"
#include "worker/render.h"

static const int s_threads[] = {1, 2, 3, 7};
#define S_NTHREADS (sizeof s_threads / sizeof s_threads[0])

typedef struct {
    atomic_int *count;      /* per unit: how many times it ran */
    atomic_int bad_thread;
    int nthreads;
} s_count_ctx;

static void s_count(void *ctx, size_t unit, int thread)
{
    s_count_ctx *c = ctx;
    atomic_fetch_add(&c->count[unit], 1);
    if (thread < 0 || thread >= c->nthreads) atomic_store(&c->bad_thread, 1);
}

static void s_count_for(void *ctx, size_t unit)
{
    s_count(ctx, unit, 0);
}

static void test_run_every_unit_once(void **state)
{
    (void)state;
    char err[128];
    const size_t sizes[] = {0, 1, 5, 1000};
    enum { K = sizeof sizes / sizeof sizes[0] };
    for (size_t t = 0; t < S_NTHREADS; t++) {
        par_t *p = par_new(s_threads[t], "test", err, sizeof err);
        assert_non_null(p);
        assert_int_equal(par_threads(p), s_threads[t]);
        /* Several rounds on one pool: the helpers go back to waiting between them. */
        for (int rep = 0; rep < 3; rep++) {
            s_count_ctx c[K];
            for (size_t k = 0; k < K; k++) {
                size_t n = sizes[k];
                c[k] = (s_count_ctx){xcalloc(n ? n : 1, sizeof(atomic_int)), 0, s_threads[t]};
                for (size_t u = 0; u < n; u++) atomic_init(&c[k].count[u], 0);
                atomic_init(&c[k].bad_thread, 0);
            }
            if (rep == 1) {
                for (size_t k = 0; k < K; k++) par_for(p, sizes[k], s_count_for, &c[k]);
            } else {
                /* All four runs queued at once, then waited for oldest first. */
                for (size_t k = 0; k < K; k++) par_start(p, sizes[k], s_count, &c[k]);
                assert_true(par_started(p) == (s_threads[t] > 1 ? PAR_MAX_RUNS : 0));
                while (par_wait(p) == 0) continue;
                assert_int_equal(par_started(p), 0);
            }
            for (size_t k = 0; k < K; k++) {
                for (size_t u = 0; u < sizes[k]; u++) assert_int_equal(atomic_load(&c[k].count[u]), 1);
                assert_int_equal(atomic_load(&c[k].bad_thread), 0);
                free(c[k].count);
            }
        }
        par_free(p);
    }
    par_free(NULL);
    assert_null(par_new(0, "test", err, sizeof err));
    assert_true(strlen(err) > 0);
    assert_null(par_new(PAR_MAX_THREADS + 1, "test", err, sizeof err));
    pool_free(NULL);
    assert_null(pool_new(0, err, sizeof err));
    assert_true(strlen(err) > 0);
    assert_null(pool_new(POOL_MAX_THREADS + 1, err, sizeof err));
    int d = pool_default_threads();
    assert_true(d >= 1 && d <= POOL_MAX_THREADS);
}

/* A small frame of the default scene, with gas in view. */
typedef struct {
    scene_t s;
    anim_t *an;
    pset_t ps;
    render_frame_t *rf;
    float *ref;             /* render_tile of the whole frame in one call */
    render_stats_t ref_st;
} s_frame;

/* The whole frame through pool p, tile edge `tile`, each tile into buf (its own buffer, as
 * the worker's) and stitched into img, last tile first; img is filled with NaN bytes first so
 * that a pixel no tile wrote shows. Counts into st. */
static void s_pool_tiles(pool_t *p, const render_frame_t *rf, int W, int H, int tile, float *img,
                         float *buf, render_stats_t *st)
{
    memset(img, 0xff, (size_t)W * H * 4 * sizeof(float));
    for (int i = tiles_count(W, H, tile) - 1; i >= 0; i--) {
        tile_rect_t r = tiles_rect(W, H, tile, i);
        assert_int_equal(pool_render(p, rf, r, buf, (size_t)r.w, st), 0);
        tiles_blit(img, W, buf, r);
    }
}

/* target > 0: adaptive sampling to that error, from 2 to 32 samples. */
static void s_frame_new_full(s_frame *f, int w, int h, int spp, int frame, int cache, double target)
{
    scene_defaults(&f->s);
    f->s.target_error = target;
    f->s.min_spp = 2;
    f->s.max_spp = 32;
    f->s.light_cache = cache;
    f->s.width = w;
    f->s.height = h;
    f->s.spp = spp;
    f->an = anim_new(&f->s);
    pset_init(&f->ps);
    assert_int_equal(anim_frame(f->an, frame, &f->ps, NULL, 0), 0);
    f->rf = render_frame_new(&f->s, &f->ps, frame, NULL, 0);
    assert_non_null(f->rf);
    f->ref = xmalloc((size_t)w * h * 4 * sizeof(float));
    memset(&f->ref_st, 0, sizeof f->ref_st);
    assert_int_equal(render_tile(f->rf, 0, 0, w, h, f->ref, &f->ref_st), 0);
    assert_true(f->ref_st.gas_rays > 0 && f->ref_st.knn_queries > 0);
}

static void s_frame_new_cache(s_frame *f, int w, int h, int spp, int frame, int cache)
{
    s_frame_new_full(f, w, h, spp, frame, cache, 0);
}

static void s_frame_new(s_frame *f, int w, int h, int spp, int frame)
{
    s_frame_new_cache(f, w, h, spp, frame, SCENE_CACHE_AUTO);
}

static void s_frame_free(s_frame *f)
{
    free(f->ref);
    render_frame_free(f->rf);
    pset_free(&f->ps);
    anim_free(f->an);
}

/* The error estimate's sum is exact, so any tiling and thread count give its bits. */
static void s_assert_error_equal(const render_stats_t *a, const render_stats_t *b)
{
    assert_true(a->err2.lo == b->err2.lo && a->err2.hi == b->err2.hi);
    assert_true(a->pixels == b->pixels && a->capped == b->capped && a->rounds == b->rounds);
}

static void s_assert_stats_equal(const render_stats_t *a, const render_stats_t *b)
{
    assert_true(a->samples == b->samples);
    assert_true(a->gas_rays == b->gas_rays);
    assert_true(a->knn_queries == b->knn_queries);
    assert_true(a->capsule_queries == b->capsule_queries);
    assert_true(a->march_steps == b->march_steps);
    s_assert_error_equal(a, b);
}

static void test_render_bitwise(void **state)
{
    (void)state;
    s_frame f;
    s_frame_new(&f, 61, 45, 3, 40);
    const int W = f.s.width, H = f.s.height;
    const int tiles[] = {1, 7, 13, 61};     /* odd sizes, clipped edge tiles, one tile per row */
    const size_t bytes = (size_t)W * H * 4 * sizeof(float);
    float *img = xmalloc(bytes);
    float *buf = xmalloc(bytes);
    char err[128];
    for (size_t t = 0; t < S_NTHREADS; t++) {
        pool_t *p = pool_new(s_threads[t], err, sizeof err);
        assert_non_null(p);
        for (size_t k = 0; k < sizeof tiles / sizeof tiles[0]; k++) {
            /* Into each tile's own buffer (the worker), stitched, in reverse order. */
            render_stats_t st = {0};
            s_pool_tiles(p, f.rf, W, H, tiles[k], img, buf, &st);
            assert_memory_equal(img, f.ref, bytes);
            s_assert_stats_equal(&st, &f.ref_st);
            /* POOL_MAX_STARTED tiles in flight, each in its own buffer, as the worker has. */
            memset(img, 0xff, bytes);
            memset(&st, 0, sizeof st);
            const int n = tiles_count(W, H, tiles[k]);
            float *bufs[POOL_MAX_STARTED];
            tile_rect_t rs[POOL_MAX_STARTED];
            for (int b = 0; b < POOL_MAX_STARTED; b++) bufs[b] = xmalloc(bytes);
            for (int i = 0; i < n + POOL_MAX_STARTED; i++) {
                if (i >= POOL_MAX_STARTED) {
                    int b = i % POOL_MAX_STARTED;
                    assert_int_equal(pool_finish(p, &st), 0);
                    tiles_blit(img, W, bufs[b], rs[b]);
                }
                if (i < n) {
                    int b = i % POOL_MAX_STARTED;
                    rs[b] = tiles_rect(W, H, tiles[k], i);
                    assert_int_equal(pool_start(p, f.rf, rs[b], bufs[b], (size_t)rs[b].w), 0);
                    assert_int_equal(pool_started(p), i + 1 < POOL_MAX_STARTED ? i + 1 : POOL_MAX_STARTED);
                }
            }
            assert_int_equal(pool_started(p), 0);
            assert_int_equal(pool_finish(p, NULL), -1);
            for (int b = 0; b < POOL_MAX_STARTED; b++) free(bufs[b]);
            assert_memory_equal(img, f.ref, bytes);
            s_assert_stats_equal(&st, &f.ref_st);
            /* Straight into the frame, rows W apart (bin/stf render). */
            memset(img, 0xff, bytes);
            for (int i = 0; i < n; i++) {
                tile_rect_t r = tiles_rect(W, H, tiles[k], i);
                float *at = img + 4 * ((size_t)r.y0 * W + (size_t)r.x0);
                assert_int_equal(pool_render(p, f.rf, r, at, (size_t)W, NULL), 0);
            }
            assert_memory_equal(img, f.ref, bytes);
        }
        /* The whole frame as one tile, and a rectangle outside the image is refused. */
        memset(img, 0xff, bytes);
        render_stats_t st = {0};
        tile_rect_t all = {0, 0, W, H};
        assert_int_equal(pool_render(p, f.rf, all, img, (size_t)W, &st), 0);
        assert_memory_equal(img, f.ref, bytes);
        s_assert_stats_equal(&st, &f.ref_st);
        tile_rect_t out = {W - 3, 0, 5, 2};
        assert_int_equal(pool_render(p, f.rf, out, buf, 5, NULL), -1);
        assert_int_equal(pool_render(p, f.rf, all, buf, (size_t)W - 1, NULL), -1);
        pool_free(p);
    }
    free(buf);
    free(img);
    s_frame_free(&f);
}

/* Adaptive sampling decides per fixed pixel block of a row, whatever the tiles, spans and
 * threads: the bits, the error sum, the samples and the pixels at max_spp are those of one
 * render_tile call for odd tiles that cut blocks (a tile renders all of a block it holds part
 * of) and for every thread count. The other counters count that duplicated work, so they are
 * not compared. */
static void test_render_bitwise_adaptive(void **state)
{
    (void)state;
    s_frame f;
    s_frame_new_full(&f, 61, 45, 3, 40, SCENE_CACHE_AUTO, 0.006);
    assert_true(f.ref_st.rounds >= 2);                  /* some blocks took rounds... */
    assert_true(f.ref_st.samples > 2ull * 61 * 45);     /* ... and some did not */
    assert_true(f.ref_st.samples < 32ull * 61 * 45);
    const int W = f.s.width, H = f.s.height;
    const int tiles[] = {1, 7, 13, 16, 61};
    const size_t bytes = (size_t)W * H * 4 * sizeof(float);
    float *img = xmalloc(bytes), *buf = xmalloc(bytes);
    char err[128];
    for (size_t t = 0; t < S_NTHREADS; t++) {
        pool_t *p = pool_new(s_threads[t], err, sizeof err);
        assert_non_null(p);
        for (size_t k = 0; k < sizeof tiles / sizeof tiles[0]; k++) {
            render_stats_t st = {0};
            s_pool_tiles(p, f.rf, W, H, tiles[k], img, buf, &st);
            assert_memory_equal(img, f.ref, bytes);
            s_assert_error_equal(&st, &f.ref_st);
            assert_true(st.samples == f.ref_st.samples);
        }
        pool_free(p);
    }
    /* The blocks the tiles took from the plan's pilot are the ones they render. */
    assert_true(render_frame_drop_pilot(f.rf) > 0);
    assert_int_equal(render_frame_drop_pilot(f.rf), 0);
    render_stats_t again = {0};
    assert_int_equal(render_tile(f.rf, 0, 0, W, H, img, &again), 0);
    assert_memory_equal(img, f.ref, bytes);
    s_assert_error_equal(&again, &f.ref_st);
    assert_true(again.samples == f.ref_st.samples && again.gas_rays > f.ref_st.gas_rays);
    /* The plan's pilot on threads (render_frame_new_threads, as a worker's frames make it):
     * the same threshold, blocks kept and bits for any number. */
    for (size_t t = 0; t < S_NTHREADS; t++) {
        render_frame_t *rt = render_frame_new_threads(&f.s, &f.ps, 40, s_threads[t], NULL, 0);
        assert_non_null(rt);
        assert_true(render_frame_threshold(rt) == render_frame_threshold(f.rf));
        render_stats_t st = {0};
        assert_int_equal(render_tile(rt, 0, 0, W, H, img, &st), 0);
        assert_memory_equal(img, f.ref, bytes);
        s_assert_error_equal(&st, &f.ref_st);
        assert_true(st.samples == f.ref_st.samples);
        render_frame_free(rt);
    }
    /* One plan pool kept for a process's frames (render_frame_new_par, as frames.c keeps
     * it), serving frame after frame: the same bits each time. */
    par_t *plan = par_new(3, "plan", NULL, 0);
    assert_non_null(plan);
    for (int k = 0; k < 2; k++) {
        render_frame_t *rt = render_frame_new_par(&f.s, &f.ps, 40, plan, NULL, 0);
        assert_non_null(rt);
        assert_true(render_frame_threshold(rt) == render_frame_threshold(f.rf));
        render_stats_t st = {0};
        assert_int_equal(render_tile(rt, 0, 0, W, H, img, &st), 0);
        assert_memory_equal(img, f.ref, bytes);
        assert_true(st.samples == f.ref_st.samples);
        render_frame_free(rt);
    }
    par_free(plan);
    /* The negative control: another target changes the bits. */
    s_frame g;
    s_frame_new_full(&g, 61, 45, 3, 40, SCENE_CACHE_AUTO, 0.004);
    assert_true(memcmp(g.ref, f.ref, bytes) != 0 && g.ref_st.samples > f.ref_st.samples);
    s_frame_free(&g);
    free(buf);
    free(img);
    s_frame_free(&f);
}

/* The light cache is the one thing render threads write: each fills the grid nodes its rays
 * reach first. Threads that race to fill a fresh frame's grid give the bits of one thread. */
static void test_render_bitwise_cache(void **state)
{
    (void)state;
    s_frame f;
    s_frame_new_cache(&f, 61, 45, 3, 40, SCENE_CACHE_ON);
    const int W = f.s.width, H = f.s.height;
    const size_t bytes = (size_t)W * H * 4 * sizeof(float);
    float *img = xmalloc(bytes);
    char err[128];
    for (size_t t = 0; t < S_NTHREADS; t++) {
        pool_t *p = pool_new(s_threads[t], err, sizeof err);
        assert_non_null(p);
        for (int tile = 1; tile <= 61; tile += 12) {
            render_frame_t *rf = render_frame_new(&f.s, &f.ps, 40, err, sizeof err);   /* unfilled */
            assert_non_null(rf);
            assert_true(render_frame_light_nodes(rf) > 0);
            memset(img, 0xff, bytes);
            render_stats_t st = {0};
            int n = tiles_count(W, H, tile);
            for (int i = 0; i < n; i++) {
                tile_rect_t r = tiles_rect(W, H, tile, i);
                float *at = img + 4 * ((size_t)r.y0 * W + (size_t)r.x0);
                assert_int_equal(pool_render(p, rf, r, at, (size_t)W, &st), 0);
            }
            assert_memory_equal(img, f.ref, bytes);
            s_assert_stats_equal(&st, &f.ref_st);
            render_frame_free(rf);
        }
        pool_free(p);
    }
    free(img);
    s_frame_free(&f);
}

/* bin/stf render's job loop (local_run) on 1 and 3 threads: its frame file holds the bits of
 * one render_tile call, and its counters are that call's. */
typedef struct {
    render_stats_t st;
    int frames;
} s_done_ctx;

static void s_done(void *ctx, const local_frame_t *f)
{
    s_done_ctx *d = ctx;
    d->st = f->stats;
    d->frames++;
}

static void test_local_run(void **state)
{
    (void)state;
    s_frame f;
    s_frame_new(&f, 37, 29, 2, 45);
    f.s.exr_half = 0;
    char dir[] = "/tmp/test_pool.XXXXXX", pattern[64], path[64], err[256];
    assert_non_null(mkdtemp(dir));
    snprintf(pattern, sizeof pattern, "%s/f_%%04d.exr", dir);
    snprintf(path, sizeof path, "%s/f_0045.exr", dir);
    const int threads[] = {1, 3};
    for (int t = 0; t < 2; t++) {
        local_opts_t lo;
        local_opts_init(&lo);
        assert_true(lo.threads >= 1);
        lo.tile = 9;
        lo.threads = threads[t];
        s_done_ctx d = {.frames = 0};
        lo.frame_done = s_done;
        lo.ctx = &d;
        assert_int_equal(local_run(&f.s, 45, 45, pattern, CLI_OUT_IMAGE, &lo, err, sizeof err), 0);
        assert_int_equal(d.frames, 1);
        s_assert_stats_equal(&d.st, &f.ref_st);
        int w, h;
        float *img = NULL;
        assert_int_equal(image_read(path, &w, &h, &img, err, sizeof err), 0);
        assert_true(w == f.s.width && h == f.s.height);
        assert_memory_equal(img, f.ref, (size_t)w * h * 4 * sizeof(float));
        free(img);
        assert_int_equal(unlink(path), 0);
    }
    assert_int_equal(rmdir(dir), 0);
    s_frame_free(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_run_every_unit_once),
        cmocka_unit_test(test_render_bitwise), cmocka_unit_test(test_render_bitwise_cache),
        cmocka_unit_test(test_render_bitwise_adaptive),
        cmocka_unit_test(test_local_run),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
