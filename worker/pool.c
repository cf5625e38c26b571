/* pool.c: the render threads of a process and the split of a tile into row spans.
 *
 * Why one tile at a time, with every thread on its spans, rather than one tile per thread:
 * - the frame cache (frames.c) stays single-threaded: no lock, and no FRAME can evict an entry
 *   while one of its tiles is being rendered, since the caller of pool_render waits;
 * - a tile comes back N times sooner, so the master's credit, scaled with the worker's cores
 *   (sched.c), keeps the same seconds of work queued as on a one-thread worker, and a frame of
 *   few tiles still uses every thread;
 * - spans balance the load inside a tile, where a row through the gas costs many times a row
 *   of sky. The threads wait at the end of a tile for the last span only: with at least
 *   S_SPANS_PER_THREAD spans each, a small fraction of the tile's time.
 * A pixel depends only on (seed, frame, pixel, sample), so the spans give render_tile's bits. */
#include "worker/pool.h"
#include "common/par.h"
#include "common/thread.h"
#include "common/xalloc.h"
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define S_SPANS_PER_THREAD 16

typedef struct {
    pool_t *pool;
    int index;              /* 1 .. nthreads - 1; the caller of pool_run is 0 */
} s_helper;

struct pool {
    int n;
    pthread_t *th;
    s_helper *helpers;
    int started;            /* helpers running */
    render_stats_t *slots;  /* one per thread, for pool_render: render_tile adds to its counters
                             * once per call, so threads sharing cache lines cost nothing */
    render_scratch_t **scratch;     /* one per thread, kept across spans and frames */

    pthread_mutex_t mu;
    pthread_cond_t go;      /* a new run (or quit) for the helpers */
    pthread_cond_t done;    /* the last helper left the run */
    uint64_t run;           /* number of the current run */
    int quit;
    int busy;               /* helpers still in the current run */

    /* The current run, written under mu before `run` changes. */
    void (*fn)(void *ctx, size_t unit, int thread);
    void *ctx;
    size_t nunits;
    atomic_size_t next;     /* the next unit to hand out */
};

int pool_cpus(void)
{
    return par_cpus();
}

int pool_default_threads(void)
{
    int n = pool_cpus();
    return n > POOL_MAX_THREADS ? POOL_MAX_THREADS : n;
}

/* Takes units until none is left. */
static void s_work(pool_t *p, void (*fn)(void *, size_t, int), void *ctx, size_t nunits, int thread)
{
    for (;;) {
        size_t u = atomic_fetch_add_explicit(&p->next, 1, memory_order_relaxed);
        if (u >= nunits) return;
        fn(ctx, u, thread);
    }
}

static void *s_helper_main(void *arg)
{
    s_helper *h = arg;
    pool_t *p = h->pool;
    uint64_t seen = 0;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (!p->quit && p->run == seen) pthread_cond_wait(&p->go, &p->mu);
        if (p->quit) break;
        seen = p->run;
        void (*fn)(void *, size_t, int) = p->fn;
        void *ctx = p->ctx;
        size_t nunits = p->nunits;
        pthread_mutex_unlock(&p->mu);
        s_work(p, fn, ctx, nunits, h->index);
        pthread_mutex_lock(&p->mu);
        /* The mutex orders this thread's pixels before the caller's return from pool_run. */
        if (--p->busy == 0) pthread_cond_signal(&p->done);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

pool_t *pool_new(int nthreads, char *err, size_t errlen)
{
    if (nthreads < 1 || nthreads > POOL_MAX_THREADS) {
        snprintf(err, errlen, "%d threads: expected 1..%d", nthreads, POOL_MAX_THREADS);
        return NULL;
    }
    pool_t *p = xcalloc(1, sizeof *p);
    p->n = nthreads;
    p->slots = xcalloc((size_t)nthreads, sizeof *p->slots);
    p->scratch = xcalloc((size_t)nthreads, sizeof *p->scratch);
    for (int i = 0; i < nthreads; i++) p->scratch[i] = render_scratch_new();
    p->th = xcalloc((size_t)nthreads, sizeof *p->th);
    p->helpers = xcalloc((size_t)nthreads, sizeof *p->helpers);
    atomic_init(&p->next, 0);
    if (pthread_mutex_init(&p->mu, NULL)) goto no_sync;
    if (pthread_cond_init(&p->go, NULL)) {
        pthread_mutex_destroy(&p->mu);
        goto no_sync;
    }
    if (pthread_cond_init(&p->done, NULL)) {
        pthread_cond_destroy(&p->go);
        pthread_mutex_destroy(&p->mu);
        goto no_sync;
    }
    for (int i = 1; i < nthreads; i++) {
        p->helpers[i] = (s_helper){p, i};
        int rc = thread_start(&p->th[i], s_helper_main, &p->helpers[i]);
        if (rc) {
            snprintf(err, errlen, "cannot start render thread %d of %d: %s", i + 1, nthreads,
                     strerror(rc));
            pool_free(p);
            return NULL;
        }
        p->started++;
    }
    return p;

no_sync:
    snprintf(err, errlen, "cannot create the render threads' mutex or condition variables");
    for (int i = 0; i < nthreads; i++) render_scratch_free(p->scratch[i]);
    free(p->scratch);
    free(p->helpers);
    free(p->th);
    free(p->slots);
    free(p);
    return NULL;
}

void pool_free(pool_t *p)
{
    if (!p) return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    for (int i = 1; i <= p->started; i++) pthread_join(p->th[i], NULL);
    pthread_cond_destroy(&p->done);
    pthread_cond_destroy(&p->go);
    pthread_mutex_destroy(&p->mu);
    for (int i = 0; i < p->n; i++) render_scratch_free(p->scratch[i]);
    free(p->scratch);
    free(p->helpers);
    free(p->th);
    free(p->slots);
    free(p);
}

int pool_threads(const pool_t *p)
{
    return p->n;
}

void pool_run(pool_t *p, size_t nunits, void (*fn)(void *ctx, size_t unit, int thread), void *ctx)
{
    if (nunits == 0) return;
    if (p->n == 1 || nunits == 1) {
        for (size_t u = 0; u < nunits; u++) fn(ctx, u, 0);
        return;
    }
    pthread_mutex_lock(&p->mu);
    p->fn = fn;
    p->ctx = ctx;
    p->nunits = nunits;
    atomic_store_explicit(&p->next, 0, memory_order_relaxed);
    p->busy = p->started;
    p->run++;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);

    s_work(p, fn, ctx, nunits, 0);

    pthread_mutex_lock(&p->mu);
    while (p->busy > 0) pthread_cond_wait(&p->done, &p->mu);
    pthread_mutex_unlock(&p->mu);
}

/* ---- Tiles as row spans ------------------------------------------------------------------- */

typedef struct {
    const render_frame_t *rf;
    tile_rect_t r;
    float *rgba;
    size_t stride;
    int span;               /* pixels per span; the last one of a row may be shorter */
    int spans_per_row;
    render_stats_t *slots;
    render_scratch_t **scratch;
    atomic_int failed;
} s_job;

static void s_render_span(void *ctx, size_t unit, int thread)
{
    s_job *j = ctx;
    int row = (int)(unit / (size_t)j->spans_per_row);
    int x = (int)(unit % (size_t)j->spans_per_row) * j->span;
    int w = j->r.w - x < j->span ? j->r.w - x : j->span;
    float *out = j->rgba + (size_t)render_frame_channels(j->rf) * ((size_t)row * j->stride + (size_t)x);
    if (render_tile_scratch(j->rf, j->scratch[thread], j->r.x0 + x, j->r.y0 + row, w, 1, out,
                            &j->slots[thread]))
        atomic_store(&j->failed, 1);
}

int pool_render(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride,
                render_stats_t *stats)
{
    if (r.w <= 0 || r.h <= 0 || stride < (size_t)r.w) return -1;
    if (p->n == 1 && stride == (size_t)r.w)     /* one call: nothing to balance */
        return render_tile_scratch(rf, p->scratch[0], r.x0, r.y0, r.w, r.h, rgba, stats);
    /* Whole rows when there are enough of them, else each row cut into equal spans, of at
     * least a pixel block (whose eye rays share their candidates) where the row allows. */
    int want = S_SPANS_PER_THREAD * p->n;
    int spr = p->n == 1 || r.h >= want ? 1 : (want + r.h - 1) / r.h;
    int most = (r.w + RENDER_PIXEL_BLOCK - 1) / RENDER_PIXEL_BLOCK;
    if (spr > most) spr = most;
    int span = (r.w + spr - 1) / spr;
    /* Spans of whole pixel blocks, so that those of a tile whose x0 is a block's start cut no
     * block: adaptive sampling renders all of a block that a span holds part of. */
    span = (span + RENDER_PIXEL_BLOCK - 1) / RENDER_PIXEL_BLOCK * RENDER_PIXEL_BLOCK;
    s_job j = {.rf = rf, .r = r, .rgba = rgba, .stride = stride, .span = span,
               .spans_per_row = (r.w + span - 1) / span, .slots = p->slots, .scratch = p->scratch};
    atomic_init(&j.failed, 0);
    memset(p->slots, 0, (size_t)p->n * sizeof *p->slots);
    pool_run(p, (size_t)r.h * (size_t)j.spans_per_row, s_render_span, &j);
    if (atomic_load(&j.failed)) return -1;
    if (stats)
        for (int i = 0; i < p->n; i++) render_stats_add(stats, &p->slots[i]);
    return 0;
}
