/* pool.c: the render threads of a process (a common/par.c pool) and the split of a tile into
 * row spans.
 *
 * Why every thread on the spans of one tile, rather than one tile per thread:
 * - the frame cache (frames.c) stays single-threaded: no lock, and the one thread that calls
 *   pool_start knows which frames its tiles in flight use;
 * - a tile comes back N times sooner, so the master's credit, scaled with the worker's threads
 *   (sched.c), keeps the same seconds of work queued as on a one-thread worker, and a frame of
 *   few tiles still uses every thread;
 * - spans balance the load inside a tile, where a row through the gas costs many times a row
 *   of sky.
 * Up to POOL_MAX_STARTED tiles are started at once, so that the threads take the next tile's
 * spans while the last spans of the current one finish, and while the caller encodes its
 * RESULT and takes the next message: no thread waits at a tile's end unless no tile is there.
 * A pixel depends only on (seed, frame, pixel, sample), so the spans give render_tile's bits. */
#include "worker/pool.h"
#include "common/par.h"
#include "common/xalloc.h"
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define S_SPANS_PER_THREAD 16

_Static_assert(POOL_MAX_STARTED <= PAR_MAX_RUNS, "a started tile is a par run");

/* A tile started: its spans, where they go, and its threads' counters. */
typedef struct {
    const render_frame_t *rf;
    tile_rect_t r;
    float *rgba;
    size_t stride;
    int span;               /* pixels per span; the last one of a row may be shorter */
    int spans_per_row;
    render_stats_t *slots;  /* one per thread: render_tile adds to its counters once per call */
    render_scratch_t **scratch;
    atomic_int failed;
} s_tile;

struct pool {
    int n;
    par_t *par;             /* NULL for one thread */
    render_scratch_t **scratch;     /* one per thread, kept across spans and frames */
    render_stats_t *slots;  /* POOL_MAX_STARTED x n */
    s_tile tiles[POOL_MAX_STARTED];     /* a ring, oldest at head */
    int head, ntiles;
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

pool_t *pool_new(int nthreads, char *err, size_t errlen)
{
    if (nthreads < 1 || nthreads > POOL_MAX_THREADS) {
        snprintf(err, errlen, "%d threads: expected 1..%d", nthreads, POOL_MAX_THREADS);
        return NULL;
    }
    pool_t *p = xcalloc(1, sizeof *p);
    p->n = nthreads;
    if (nthreads > 1 && !(p->par = par_new(nthreads, "render", err, errlen))) {
        free(p);
        return NULL;
    }
    p->slots = xcalloc((size_t)POOL_MAX_STARTED * (size_t)nthreads, sizeof *p->slots);
    p->scratch = xcalloc((size_t)nthreads, sizeof *p->scratch);
    for (int i = 0; i < nthreads; i++) p->scratch[i] = render_scratch_new();
    return p;
}

void pool_free(pool_t *p)
{
    if (!p) return;
    par_free(p->par);       /* waits for the tiles started */
    for (int i = 0; i < p->n; i++) render_scratch_free(p->scratch[i]);
    free(p->scratch);
    free(p->slots);
    free(p);
}

int pool_threads(const pool_t *p)
{
    return p->n;
}

int pool_started(const pool_t *p)
{
    return p->ntiles;
}

static void s_render_span(void *ctx, size_t unit, int thread)
{
    s_tile *j = ctx;
    int row = (int)(unit / (size_t)j->spans_per_row);
    int x = (int)(unit % (size_t)j->spans_per_row) * j->span;
    int w = j->r.w - x < j->span ? j->r.w - x : j->span;
    float *out = j->rgba + (size_t)render_frame_channels(j->rf) * ((size_t)row * j->stride + (size_t)x);
    if (render_tile_scratch(j->rf, j->scratch[thread], j->r.x0 + x, j->r.y0 + row, w, 1, out,
                            &j->slots[thread]))
        atomic_store(&j->failed, 1);
}

int pool_start(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride)
{
    if (r.w <= 0 || r.h <= 0 || stride < (size_t)r.w || p->ntiles >= POOL_MAX_STARTED) return -1;
    int k = (p->head + p->ntiles) % POOL_MAX_STARTED;
    s_tile *j = &p->tiles[k];
    memset(j, 0, sizeof *j);
    j->rf = rf;
    j->r = r;
    j->rgba = rgba;
    j->stride = stride;
    j->slots = p->slots + (size_t)k * (size_t)p->n;
    j->scratch = p->scratch;
    atomic_init(&j->failed, 0);
    memset(j->slots, 0, (size_t)p->n * sizeof *j->slots);
    p->ntiles++;
    if (p->n == 1 && stride == (size_t)r.w) {   /* one call: nothing to balance */
        if (render_tile_scratch(rf, p->scratch[0], r.x0, r.y0, r.w, r.h, rgba, &j->slots[0]))
            atomic_store(&j->failed, 1);
        return 0;
    }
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
    j->span = span;
    j->spans_per_row = (r.w + span - 1) / span;
    par_start(p->par, (size_t)r.h * (size_t)j->spans_per_row, s_render_span, j);
    return 0;
}

int pool_finish(pool_t *p, render_stats_t *stats)
{
    if (p->ntiles == 0) return -1;
    s_tile *j = &p->tiles[p->head];
    /* A one-thread pool rendered it in pool_start (par_start without helpers runs it there). */
    if (p->par) par_wait(p->par);
    p->head = (p->head + 1) % POOL_MAX_STARTED;
    p->ntiles--;
    if (atomic_load(&j->failed)) return -1;
    if (stats)
        for (int i = 0; i < p->n; i++) render_stats_add(stats, &j->slots[i]);
    return 0;
}

int pool_render(pool_t *p, const render_frame_t *rf, tile_rect_t r, float *rgba, size_t stride,
                render_stats_t *stats)
{
    if (p->ntiles || pool_start(p, rf, r, rgba, stride)) return -1;
    return pool_finish(p, stats);
}
