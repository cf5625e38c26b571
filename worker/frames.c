/* frames.c: the worker's job and frame caches and its tile handler. Frame entries never move
 * while cached, because each render_frame points at the particle set stored beside it. The
 * newest frame of each cached job stays cached, as the base of the job's next FRAME_DELTA. An
 * entry with tiles in flight on the pool is never replaced or evicted: a message that would
 * (a JOB, a FRAME of that very frame) first waits for the tiles in flight. */
#include "worker/frames.h"
#include "common/clock.h"
#include "common/log.h"
#include "common/par.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include "worker/meshes.h"
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A job's scene, parsed and validated once for all its frames. */
typedef struct {
    int used;
    uint64_t stamp;         /* last use, for LRU eviction */
    uint64_t job;
    uint64_t frame_stamp;   /* the arrival of its latest frame, 0 = none yet */
    scene_t scene;
    meshes_t *meshes;       /* the job's Embree scene, or NULL when it has no meshes */
    char err[256];          /* non-empty: the scene failed, and why */
} s_job;

typedef struct {
    int used;
    uint64_t stamp;
    uint64_t job;
    int32_t frame;
    int width, height;      /* of the job's image */
    pset_t ps;              /* the decoded particle set that rf points into */
    render_frame_t *rf;     /* NULL for an error entry */
    char err[256];          /* why rf is NULL */
    int no_job;             /* rf is NULL for want of the job's scene */
    double scene_target;    /* its job's render.target_error (a first pass's TILE plans for it) */
    int busy;               /* tiles of it in flight */
} s_entry;

/* A tile on the pool. */
typedef struct {
    proto_tile_t t;
    int entry;              /* its frame's index in e[] */
    uint32_t nch;
    float *px;              /* its pixels, written by the pool until pool_finish */
    double t0;              /* when it was started */
    uint64_t tag;
} s_flight;

/* Replies wait here until the caller takes them: at most one per tile in flight, and one for
 * the message being handled. */
#define S_OUTBOX (POOL_MAX_STARTED + 1)

_Static_assert(FRAMES_CACHE > POOL_MAX_STARTED, "a free frame slot is always left");

struct frames {
    s_job jobs[FRAMES_JOBS];
    meshes_device_t *embree;    /* made for the first job with meshes, kept for the process */
    pool_t *pool;           /* borrowed */
    par_t *plan;            /* adaptive sampling's plan, on as many threads as the pool */
    int plan_tried;         /* plan made, or could not start (then the plans run on one) */
    s_entry e[FRAMES_CACHE];
    uint64_t clock;
    render_stats_t stats;   /* since the last frames_take_stats */
    s_flight flight[POOL_MAX_STARTED];  /* a ring, oldest at fhead */
    int fhead, nflight;
    double last_end;        /* when the latest tile in flight ended */
    proto_buf_t out[S_OUTBOX];          /* a ring, oldest at ohead */
    uint64_t out_tag[S_OUTBOX];
    int ohead, nout;
};

frames_t *frames_new(pool_t *pool)
{
    frames_t *w = xcalloc(1, sizeof(frames_t));
    w->pool = pool;
    return w;
}

void frames_plan_start(frames_t *w)
{
    if (w->plan_tried) return;
    w->plan_tried = 1;
    int n = pool_threads(w->pool);
    if (n > RENDER_PLAN_THREADS) n = RENDER_PLAN_THREADS;
    if (n > 1) w->plan = par_new(n, "plan", NULL, 0);
}

static void s_entry_clear(s_entry *e)
{
    render_frame_free(e->rf);
    pset_free(&e->ps);
    memset(e, 0, sizeof *e);
}

static void s_drain(frames_t *w);

void frames_free(frames_t *w)
{
    if (!w) return;
    s_drain(w);             /* the pool writes into the tiles' pixels until then */
    for (int i = 0; i < S_OUTBOX; i++) proto_buf_free(&w->out[i]);
    for (int i = 0; i < FRAMES_CACHE; i++)
        if (w->e[i].used) s_entry_clear(&w->e[i]);
    for (int i = 0; i < FRAMES_JOBS; i++) meshes_free(w->jobs[i].meshes);
    meshes_device_free(w->embree);
    par_free(w->plan);
    free(w);
}

int frames_embree_started(const frames_t *w)
{
    return w->embree != NULL;
}

/* The index of (job, frame) in the frame cache, or -1. */
static int s_find(const frames_t *w, uint64_t job, int32_t frame)
{
    for (int i = 0; i < FRAMES_CACHE; i++) {
        const s_entry *e = &w->e[i];
        if (e->used && e->job == job && e->frame == frame) return i;
    }
    return -1;
}

static s_job *s_find_job(frames_t *w, uint64_t job)
{
    for (int i = 0; i < FRAMES_JOBS; i++)
        if (w->jobs[i].used && w->jobs[i].job == job) return &w->jobs[i];
    return NULL;
}

int frames_cached(const frames_t *w, uint64_t job, int32_t frame)
{
    int i = s_find(w, job, frame);
    return i >= 0 && w->e[i].rf;
}

/* The slot for a new job: its old entry, else a free slot, else the least recently used. */
static s_job *s_job_slot(frames_t *w, uint64_t job)
{
    s_job *j = s_find_job(w, job);
    for (int i = 0; !j && i < FRAMES_JOBS; i++)
        if (!w->jobs[i].used) j = &w->jobs[i];
    if (!j) {
        j = &w->jobs[0];
        for (int i = 1; i < FRAMES_JOBS; i++)
            if (w->jobs[i].stamp < j->stamp) j = &w->jobs[i];
        log_debug("job cache: dropping job %" PRIu64, j->job);
    }
    /* A cached frame keeps its own copy of the scene and stays renderable, unless it traces
     * the job's meshes, which go with the job. */
    if (j->used && j->meshes)
        for (int i = 0; i < FRAMES_CACHE; i++)
            if (w->e[i].used && w->e[i].job == j->job) s_entry_clear(&w->e[i]);
    meshes_free(j->meshes);
    memset(j, 0, sizeof *j);
    return j;
}

/* The job's Embree scene from the JOB's meshes; the device is made on the first use. */
static int s_job_meshes(frames_t *w, s_job *j, const proto_job_t *m, char *err, size_t errlen)
{
    if (!m->meshes) {
        snprintf(err, errlen, "the scene has meshes but the JOB brought none");
        return -1;
    }
    if (!w->embree && !(w->embree = meshes_device_new(err, errlen))) return -1;
    double t0 = clock_now();
    if (!(j->meshes = meshes_new(w->embree, &j->scene, m->meshes, err, errlen))) return -1;
    log_debug("job %" PRIu64 ": %" PRIu64 " mesh triangles, Embree scene built in %.3f s", m->job,
              mesh_set_triangles(m->meshes), clock_now() - t0);
    return 0;
}

static void s_job_msg(frames_t *w, const proto_job_t *m)
{
    for (int i = 0; i < FRAMES_CACHE; i++)
        if (w->e[i].used && w->e[i].job == m->job) s_entry_clear(&w->e[i]);
    s_job *j = s_job_slot(w, m->job);
    j->used = 1;
    j->stamp = ++w->clock;
    j->job = m->job;
    char err[200];
    scene_defaults(&j->scene);
    if (scene_load_string(&j->scene, m->scene, "scene", err, sizeof err) ||
        scene_validate(&j->scene, err, sizeof err)) {
        snprintf(j->err, sizeof j->err, "bad scene in JOB: %s", err);
        log_warn("job %" PRIu64 ": %s", m->job, j->err);
    } else if (scene_meshes(&j->scene) && s_job_meshes(w, j, m, err, sizeof err)) {
        snprintf(j->err, sizeof j->err, "meshes of the JOB: %s", err);
        log_warn("job %" PRIu64 ": %s", m->job, j->err);
    } else {
        log_debug("job cache: job %" PRIu64 ": %dx%d, %d spp", m->job, j->scene.width,
                  j->scene.height, j->scene.spp);
    }
}

/* 1 if e is the highest-numbered frame of one of the PROTO_HELD_JOBS cached jobs whose frames
 * came last (the incoming (job, frame) counting as the latest), and that frame does not take
 * its place: the master counts on it as the base of the job's next FRAME_DELTA (master/sched.c's
 * held). Only that many, so that the frames of ended jobs do not crowd out those in flight. */
static int s_pinned(const frames_t *w, const s_entry *e, uint64_t job, int32_t frame)
{
    const s_job *ej = NULL;
    for (int i = 0; i < FRAMES_JOBS; i++)
        if (w->jobs[i].used && w->jobs[i].job == e->job) ej = &w->jobs[i];
    if (!ej || (e->job == job && frame > e->frame)) return 0;
    for (int i = 0; i < FRAMES_CACHE; i++) {
        const s_entry *o = &w->e[i];
        if (o != e && o->used && o->job == e->job && o->frame > e->frame) return 0;
    }
    int later = e->job != job;
    for (int i = 0; i < FRAMES_JOBS; i++) {
        const s_job *j = &w->jobs[i];
        later += j->used && j != ej && j->job != job && j->frame_stamp > ej->frame_stamp;
    }
    return later < PROTO_HELD_JOBS;
}

/* The slot for a new frame: its old entry (a FRAME always replaces, once that entry's tiles in
 * flight are done), else a free slot, else the least recently used that is not pinned (else
 * the least recently used: the master learns from the tiles that fail that a FRAME_DELTA's
 * base is gone), of those with no tile in flight. */
static s_entry *s_slot(frames_t *w, uint64_t job, int32_t frame)
{
    int k = s_find(w, job, frame);
    if (k >= 0 && w->e[k].busy) s_drain(w);
    s_entry *e = k >= 0 ? &w->e[k] : NULL;
    for (int i = 0; !e && i < FRAMES_CACHE; i++)
        if (!w->e[i].used) e = &w->e[i];
    for (int pass = 0; !e && pass < 2; pass++)
        for (int i = 0; i < FRAMES_CACHE; i++) {
            if (w->e[i].busy || (pass == 0 && s_pinned(w, &w->e[i], job, frame))) continue;
            if (!e || w->e[i].stamp < e->stamp) e = &w->e[i];
        }
    if (e->used) {
        log_debug("frame cache: dropping job %" PRIu64 " frame %" PRId32, e->job, e->frame);
        s_entry_clear(e);
    }
    return e;
}

/* Takes the decoded particle set ps. */
static void s_frame(frames_t *w, const proto_frame_t *m, pset_t *ps)
{
    s_entry *e = s_slot(w, m->job, m->frame);
    e->used = 1;
    e->stamp = ++w->clock;
    e->job = m->job;
    e->frame = m->frame;
    e->ps = *ps;
    pset_init(ps);

    s_job *j = s_find_job(w, m->job);
    if (!j) {
        snprintf(e->err, sizeof e->err, "no scene for job %" PRIu64 " (its JOB is missing)", m->job);
        e->no_job = 1;
    } else if (j->err[0]) {
        snprintf(e->err, sizeof e->err, "%s", j->err);
    } else {
        j->stamp = e->stamp;
        j->frame_stamp = e->stamp;
        e->width = j->scene.width;
        e->height = j->scene.height;
        e->scene_target = j->scene.target_error;
        if (j->scene.target_error > 0) frames_plan_start(w);
        e->rf = render_frame_new_par(&j->scene, &e->ps, e->frame, w->plan, e->err, sizeof e->err);
        if (e->rf) render_frame_use_meshes(e->rf, j->meshes);
    }
    if (e->rf)
        log_debug("frame cache: job %" PRIu64 " frame %" PRId32 ": %zu particles", e->job,
                  e->frame, e->ps.n);
    else
        log_warn("job %" PRIu64 " frame %" PRId32 ": %s", e->job, e->frame, e->err);
}

/* The next reply's buffer in the outbox, with the tag it goes back with. */
static proto_buf_t *s_out(frames_t *w, uint64_t tag)
{
    /* Every call of frames_handle or frames_finish adds at most S_OUTBOX replies, and the
     * caller takes them all after each (frames.h). */
    if (w->nout == S_OUTBOX) {
        log_error("worker outbox full: a reply is dropped (the caller must take every reply)");
        w->nout--;
    }
    int k = (w->ohead + w->nout++) % S_OUTBOX;
    w->out_tag[k] = tag;
    return &w->out[k];
}

/* A TILE_FAILED into the outbox. Returns 0, or -1 (nothing queued) when it cannot be
 * encoded. */
static int s_failed(frames_t *w, const proto_tile_t *t, uint64_t tag, const char *message,
                    uint32_t missing)
{
    proto_tile_failed_t f = {.job = t->job, .frame = t->frame, .tile = t->tile,
                             .attempt = t->attempt, .message = message, .missing = missing};
    log_debug("job %" PRIu64 " frame %" PRId32 " tile %" PRIu32 ": failed: %s", t->job, t->frame,
              t->tile, message);
    proto_buf_t *b = s_out(w, tag);
    int rc = proto_encode_tile_failed(b, &f);
    if (rc) {
        w->nout--;
        log_warn("cannot encode TILE_FAILED: %s", proto_strerror(rc));
        return -1;
    }
    return 0;
}

int frames_in_flight(const frames_t *w)
{
    return w->nflight;
}

int frames_finish(frames_t *w)
{
    if (w->nflight == 0) return 0;
    s_flight *fl = &w->flight[w->fhead];
    w->fhead = (w->fhead + 1) % POOL_MAX_STARTED;
    w->nflight--;
    render_stats_t st = {0};
    int rc = pool_finish(w->pool, &st);
    /* The tile's seconds: from when the pool could take its spans, not from when it was
     * queued behind the tile before it. */
    double end = clock_now(), from = fl->t0 > w->last_end ? fl->t0 : w->last_end;
    w->last_end = end;
    w->e[fl->entry].busy--;
    render_stats_add(&w->stats, &st);
    if (rc) {
        s_failed(w, &fl->t, fl->tag, "render_tile rejected the rectangle", 0);
    } else {
        const proto_rect_t *r = &fl->t.rect;
        uint32_t flags = render_frame_floor(w->e[fl->entry].rf) ? PROTO_RESULT_FLOOR : 0;
        proto_result_t res = {fl->t.job, fl->t.frame, fl->t.tile, fl->t.attempt, *r, end - from,
                              st.samples, fl->nch, st.err2, st.capped, (uint32_t)st.rounds,
                              flags, fl->px, NULL};
        proto_buf_t *b = s_out(w, fl->tag);
        int erc = proto_encode_result(b, &res);
        if (erc) {
            w->nout--;
            log_warn("cannot encode RESULT: %s", proto_strerror(erc));
        }
    }
    free(fl->px);
    fl->px = NULL;
    return 1;
}

/* Finishes every tile in flight (their replies go to the outbox). */
static void s_drain(frames_t *w)
{
    while (frames_finish(w)) continue;
}

int frames_reply(frames_t *w, proto_buf_t *reply, uint64_t *tag)
{
    if (w->nout == 0) return 0;
    proto_buf_t t = *reply;
    *reply = w->out[w->ohead];
    w->out[w->ohead] = t;
    if (tag) *tag = w->out_tag[w->ohead];
    w->ohead = (w->ohead + 1) % S_OUTBOX;
    w->nout--;
    return 1;
}

/* Adaptive sampling: e's render frame planned for the error target that tile t's pass asks
 * (a later pass's own, or its scene's), once e's tiles in flight are finished. Returns 0, or
 * -1 with a message. */
static int s_retarget(frames_t *w, s_entry *e, const proto_tile_t *t, char *err, size_t errlen)
{
    double want = t->target > 0 ? t->target : e->scene_target;
    if (want == render_frame_target(e->rf)) return 0;
    if (!(e->scene_target > 0)) {
        snprintf(err, errlen, "an error target of %g for a scene without render.target_error",
                 t->target);
        return -1;
    }
    if (e->busy) s_drain(w);    /* the pool reads the render frame until then */
    frames_plan_start(w);
    render_frame_t *n = render_frame_retarget(e->rf, want, w->plan, err, errlen);
    if (!n) return -1;
    log_debug("job %" PRIu64 " frame %" PRId32 ": planned again for the error target %g", e->job,
              e->frame, want);
    render_frame_free(e->rf);
    e->rf = n;
    return 0;
}

/* Starts tile t on the pool, or queues its TILE_FAILED. */
static void s_tile(frames_t *w, const proto_tile_t *t, uint64_t tag)
{
    int k = s_find(w, t->job, t->frame);
    if (k < 0) {
        s_failed(w, t, tag, "frame data missing", PROTO_MISSING_FRAME);
        return;
    }
    s_entry *e = &w->e[k];
    e->stamp = ++w->clock;
    if (!e->rf) {
        s_failed(w, t, tag, e->err, e->no_job ? PROTO_MISSING_JOB : 0);
        return;
    }
    char perr[256];
    if (s_retarget(w, e, t, perr, sizeof perr)) {
        s_failed(w, t, tag, perr, 0);
        return;
    }
    const proto_rect_t *r = &t->rect;
    if (r->x0 + r->w > e->width || r->y0 + r->h > e->height) {
        char msg[160];
        snprintf(msg, sizeof msg, "tile %dx%d at (%d, %d) is outside the %dx%d image", r->w, r->h,
                 r->x0, r->y0, e->width, e->height);
        s_failed(w, t, tag, msg, 0);
        return;
    }
    /* The protocol bounds w * h, and the scene's layout the channels: no overflow. */
    uint32_t nch = (uint32_t)render_frame_channels(e->rf);
    if ((uint64_t)r->w * (uint64_t)r->h * nch > PROTO_MAX_TILE_FLOATS) {
        char msg[200];
        snprintf(msg, sizeof msg, "a %dx%d tile of %u channels is more than a RESULT carries "
                 "(PROTO_MAX_TILE_FLOATS, %zu floats): use a smaller --tile", r->w, r->h, nch,
                 PROTO_MAX_TILE_FLOATS);
        s_failed(w, t, tag, msg, 0);
        return;
    }
    if (w->nflight == POOL_MAX_STARTED) frames_finish(w);
    float *px = xmalloc((size_t)r->w * (size_t)r->h * nch * sizeof(float));
    tile_rect_t tr = {r->x0, r->y0, r->w, r->h};
    if (pool_start(w->pool, e->rf, tr, px, (size_t)r->w)) {
        free(px);
        s_failed(w, t, tag, "render_tile rejected the rectangle", 0);
        return;
    }
    s_flight *fl = &w->flight[(w->fhead + w->nflight++) % POOL_MAX_STARTED];
    *fl = (s_flight){*t, k, nch, px, clock_now(), tag};
    e->busy++;
    /* A pool of one thread has rendered it already: its RESULT goes now, not behind the next
     * tile's render (which would hold back the master's credit a whole tile). */
    if (pool_threads(w->pool) == 1) frames_finish(w);
}

void frames_take_stats(frames_t *w, render_stats_t *st)
{
    *st = w->stats;
    memset(&w->stats, 0, sizeof w->stats);
}

int frames_handle(frames_t *w, const void *data, size_t len, uint64_t tag, char *err,
                  size_t errlen)
{
    char derr[200];
    int type, rc = proto_peek_type(data, len, &type, derr, sizeof derr);
    if (rc) {
        snprintf(err, errlen, "malformed message: %s", derr);
        return -1;
    }
    if (type == PROTO_JOB) {
        proto_job_t m;
        if (proto_decode_job(data, len, &m, derr, sizeof derr)) {
            snprintf(err, errlen, "malformed JOB: %s", derr);
            return -1;
        }
        s_drain(w);         /* a JOB drops cached frames, maybe some in flight */
        s_job_msg(w, &m);
        proto_job_free(&m);
        return 0;
    }
    if (type == PROTO_FRAME) {
        proto_frame_t m;
        pset_t ps;
        if (proto_decode_frame(data, len, &m, &ps, derr, sizeof derr)) {
            snprintf(err, errlen, "malformed FRAME: %s", derr);
            return -1;
        }
        s_frame(w, &m, &ps);
        return 0;
    }
    if (type == PROTO_FRAME_DELTA) {
        uint64_t job;
        int32_t frame, base;
        if (proto_peek_frame_delta(data, len, &job, &frame, &base, derr, sizeof derr)) {
            snprintf(err, errlen, "malformed FRAME_DELTA: %s", derr);
            return -1;
        }
        int k = s_find(w, job, base);
        if (k < 0) {
            snprintf(err, errlen, "FRAME_DELTA for job %" PRIu64 " frame %" PRId32 " is on frame %"
                     PRId32 ", which is not cached", job, frame, base);
            return -1;
        }
        proto_frame_t held = {job, base, &w->e[k].ps}, m;
        pset_t ps;
        if (proto_decode_frame_delta(data, len, &held, &m, &ps, derr, sizeof derr)) {
            snprintf(err, errlen, "malformed FRAME_DELTA: %s", derr);
            return -1;
        }
        s_frame(w, &m, &ps);
        return 0;
    }
    if (type == PROTO_TILE) {
        proto_tile_t t;
        if (proto_decode_tile(data, len, &t, derr, sizeof derr)) {
            snprintf(err, errlen, "malformed TILE: %s", derr);
            return -1;
        }
        s_tile(w, &t, tag);
        return 0;
    }
    snprintf(err, errlen, "unexpected %s for the render loop", proto_type_name(type));
    return -1;
}
