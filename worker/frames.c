/* frames.c: the worker's frame cache and tile handler. Entries never move while cached,
 * because each render_frame points at the particle set stored beside it. */
#include "worker/frames.h"
#include "common/log.h"
#include "worker/render.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    int used;
    uint64_t stamp;         /* last use, for LRU eviction */
    proto_frame_t msg;        /* owns the decoded particle set that rf points into */
    scene_t scene;
    render_frame_t *rf;     /* NULL for an error entry */
    char err[256];          /* why rf is NULL */
} s_entry;

struct frames {
    s_entry e[FRAMES_CACHE];
    uint64_t clock;
    render_stats_t stats;   /* since the last frames_take_stats */
};

frames_t *frames_new(void)
{
    return xcalloc(1, sizeof(frames_t));
}

static void s_entry_clear(s_entry *e)
{
    render_frame_free(e->rf);
    proto_frame_free(&e->msg);
    memset(e, 0, sizeof *e);
}

void frames_free(frames_t *w)
{
    if (!w) return;
    for (int i = 0; i < FRAMES_CACHE; i++)
        if (w->e[i].used) s_entry_clear(&w->e[i]);
    free(w);
}

static s_entry *s_find(const frames_t *w, uint64_t job, int32_t frame)
{
    for (int i = 0; i < FRAMES_CACHE; i++) {
        const s_entry *e = &w->e[i];
        if (e->used && e->msg.job == job && e->msg.frame == frame) return (s_entry *)e;
    }
    return NULL;
}

int frames_cached(const frames_t *w, uint64_t job, int32_t frame)
{
    const s_entry *e = s_find(w, job, frame);
    return e && e->rf;
}

/* The slot for a new frame: its old entry (a master that restarted may reuse job ids, so a
 * FRAME always replaces), else a free slot, else the least recently used. */
static s_entry *s_slot(frames_t *w, uint64_t job, int32_t frame)
{
    s_entry *e = s_find(w, job, frame);
    if (!e) {
        e = &w->e[0];
        for (int i = 0; i < FRAMES_CACHE; i++) {
            if (!w->e[i].used) {
                e = &w->e[i];
                break;
            }
            if (w->e[i].stamp < e->stamp) e = &w->e[i];
        }
    }
    if (e->used) {
        log_debug("frame cache: dropping job %" PRIu64 " frame %" PRId32, e->msg.job, e->msg.frame);
        s_entry_clear(e);
    }
    return e;
}

static void s_frame(frames_t *w, proto_frame_t *m)
{
    s_entry *e = s_slot(w, m->job, m->frame);
    e->used = 1;
    e->stamp = ++w->clock;
    e->msg = *m;            /* takes ownership of the decoded strings and arrays */
    memset(m, 0, sizeof *m);

    char err[200];
    scene_defaults(&e->scene);
    if (scene_load_string(&e->scene, e->msg.scene, "scene", err, sizeof err) ||
        scene_validate(&e->scene, err, sizeof err)) {
        snprintf(e->err, sizeof e->err, "bad scene in FRAME: %s", err);
    } else if (!(e->rf = render_frame_new(&e->scene, &e->msg.pset, e->msg.frame))) {
        snprintf(e->err, sizeof e->err, "cannot build the particle map of %zu points",
                 e->msg.pset.n);
    }
    if (e->rf)
        log_debug("frame cache: job %" PRIu64 " frame %" PRId32 ": %zu particles", e->msg.job,
                  e->msg.frame, e->msg.pset.n);
    else
        log_warn("job %" PRIu64 " frame %" PRId32 ": %s", e->msg.job, e->msg.frame, e->err);
}

static int s_failed(proto_buf_t *reply, const proto_tile_t *t, const char *message, char *err,
                    size_t errlen)
{
    proto_tile_failed_t f = {t->job, t->frame, t->tile, t->attempt, (char *)message};
    log_debug("job %" PRIu64 " frame %" PRId32 " tile %" PRIu32 ": failed: %s", t->job, t->frame,
              t->tile, message);
    int rc = proto_encode_tile_failed(reply, &f);
    if (rc) {
        snprintf(err, errlen, "cannot encode TILE_FAILED: %s", proto_strerror(rc));
        return -1;
    }
    return 1;
}

static int s_tile(frames_t *w, const proto_tile_t *t, proto_buf_t *reply, char *err, size_t errlen)
{
    s_entry *e = s_find(w, t->job, t->frame);
    if (!e) return s_failed(reply, t, "frame data missing", err, errlen);
    e->stamp = ++w->clock;
    if (!e->rf) return s_failed(reply, t, e->err, err, errlen);
    const proto_rect_t *r = &t->rect;
    if (r->x0 + r->w > e->scene.width || r->y0 + r->h > e->scene.height) {
        char msg[160];
        snprintf(msg, sizeof msg, "tile %dx%d at (%d, %d) is outside the %dx%d image", r->w, r->h,
                 r->x0, r->y0, e->scene.width, e->scene.height);
        return s_failed(reply, t, msg, err, errlen);
    }
    /* The protocol bounds w * h, so the buffer size cannot overflow. */
    float *px = xmalloc((size_t)r->w * (size_t)r->h * 4 * sizeof(float));
    render_stats_t st = {0};
    double t0 = clock_now();
    int rc = render_tile(e->rf, r->x0, r->y0, r->w, r->h, px, &st);
    double secs = clock_now() - t0;
    render_stats_add(&w->stats, &st);
    if (rc) {
        free(px);
        return s_failed(reply, t, "render_tile rejected the rectangle", err, errlen);
    }
    proto_result_t res = {t->job, t->frame, t->tile, t->attempt, *r, secs, st.samples, px};
    rc = proto_encode_result(reply, &res);
    free(px);
    if (rc) {
        snprintf(err, errlen, "cannot encode RESULT: %s", proto_strerror(rc));
        return -1;
    }
    return 1;
}

void frames_take_stats(frames_t *w, render_stats_t *st)
{
    *st = w->stats;
    memset(&w->stats, 0, sizeof w->stats);
}

int frames_handle(frames_t *w, const void *data, size_t len, proto_buf_t *reply, char *err,
                 size_t errlen)
{
    char derr[200];
    int type, rc = proto_peek_type(data, len, &type, derr, sizeof derr);
    if (rc) {
        snprintf(err, errlen, "malformed message: %s", derr);
        return -1;
    }
    if (type == PROTO_FRAME) {
        proto_frame_t m;
        if ((rc = proto_decode_frame(data, len, &m, derr, sizeof derr))) {
            snprintf(err, errlen, "malformed FRAME: %s", derr);
            return -1;
        }
        s_frame(w, &m);
        return 0;
    }
    if (type == PROTO_TILE) {
        proto_tile_t t;
        if ((rc = proto_decode_tile(data, len, &t, derr, sizeof derr))) {
            snprintf(err, errlen, "malformed TILE: %s", derr);
            return -1;
        }
        return s_tile(w, &t, reply, err, errlen);
    }
    snprintf(err, errlen, "unexpected %s for the render loop", proto_type_name(type));
    return -1;
}
