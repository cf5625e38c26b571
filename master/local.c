/* local.c: the one-process job loop. Frames are made in order on one anim_t, as the master's
 * producer makes them; images then take the farm's path in memory: the scheduler and its
 * stitch (master/sched.c) on one side, one worker's frame handler (worker/frames.c) on the
 * other, and the protocol's own messages between them. */
#include "master/local.h"

#include <assert.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/clock.h"
#include "common/image.h"
#include "common/log.h"
#include "common/par.h"
#include "common/thread.h"
#include "common/pset.h"
#include "common/pset_io.h"
#include "common/tiles.h"
#include "master/anim.h"
#include "master/output.h"
#include "master/sched.h"
#include "master/staletmp.h"
#include "master/writer.h"
#include "protocol/proto.h"
#include "worker/frames.h"
#include "worker/pool.h"

/* The in-memory farm: a scheduler with one worker, which holds one tile at a time and renders
 * it on every thread of the pool, as stf-worker does. */
typedef struct {
    sched_t *sched;
    sched_worker_t *worker;
    pool_t *pool;
    frames_t *frames;
    uint64_t job;
    int width, height, tile;
    proto_buf_t buf, reply;
} s_farm;

/* Reports the frame in writing (its values in *info), once written, through o->frame_done: with
 * wait, after its write ends; without, only if it has ended. *writing is cleared once it is
 * reported. Returns 0, or -1 with the write's message. */
static int s_report_written(writer_t *w, int wait, int *writing, local_frame_t *info,
                            const local_opts_t *o, char *err, size_t errlen)
{
    if (!*writing) return 0;
    writer_item_t *it = writer_take(w, wait);
    if (!it) return 0;
    *writing = 0;
    int rc = it->rc;
    if (rc) {
        snprintf(err, errlen, "%s", it->err);
    } else if (o->frame_done) {
        info->path = it->path;
        o->frame_done(o->ctx, info);
    }
    writer_item_free(it);
    return rc;
}

void local_opts_init(local_opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->tile = SCHED_DEFAULT_TILE;
    o->threads = pool_default_threads();
}

static void s_farm_free(s_farm *f)
{
    sched_free(f->sched);
    frames_free(f->frames);
    pool_free(f->pool);
    proto_buf_free(&f->buf);
    proto_buf_free(&f->reply);
}

/* Returns 0, or -1 with a message when the threads cannot start or the job cannot (f is then
 * freed). */
static int s_farm_init(s_farm *f, const scene_t *s, int first, int last, const char *pattern,
                       const char *frames, int tile, int threads, const mesh_set_t *meshes,
                       char *err, size_t errlen)
{
    static const char ident[] = "local";
    memset(f, 0, sizeof *f);
    double now = clock_now();
    /* No tile ever times out here: the worker is this thread. The protocol's tile limit
     * bounds the edge; a smaller edge gives the same pixels. */
    if (tile > PROTO_MAX_TILE_EDGE) tile = PROTO_MAX_TILE_EDGE;
    f->width = s->width;
    f->height = s->height;
    f->tile = tile;
    f->sched = sched_new(tile, 1e30);
    f->job = sched_submit(f->sched, s, first, last, pattern, 0);
    sched_job_set_frames(f->sched, f->job, frames);
    if (meshes) {
        mesh_set_t copy;
        mesh_set_copy(&copy, meshes);
        sched_job_take_meshes(sched_job_get(f->sched, f->job), &copy);
    }
    if (!sched_current(f->sched, now)) {   /* its JOB message could not be encoded */
        snprintf(err, errlen, "%s", sched_job_get(f->sched, f->job)->message);
        s_farm_free(f);
        return -1;
    }
    /* Each tile on the whole pool, the next one queued behind it: credit POOL_MAX_STARTED of
     * a one-thread worker. */
    f->worker = sched_worker_hello(f->sched, ident, sizeof ident - 1, ident, (uint32_t)getpid(),
                                   1, 1, now);
    sched_worker_ready(f->sched, f->worker, POOL_MAX_STARTED);
    if (!(f->pool = pool_new(threads, err, errlen))) {
        s_farm_free(f);
        return -1;
    }
    f->frames = frames_new(f->pool);
    /* Before OpenImageIO loads beside the first frame (run_local's preload). */
    if (s->target_error > 0) frames_plan_start(f->frames);
    return 0;
}

/* Hands one message to the worker's frame handler (its replies wait there for s_from_worker). */
static int s_to_worker(s_farm *f, const void *data, size_t len, char *err, size_t errlen)
{
    char werr[256];
    int rc = frames_handle(f->frames, data, len, 0, werr, sizeof werr);
    if (rc < 0) snprintf(err, errlen, "worker: %s", werr);
    return rc;
}

/* The worker's next answer to a TILE, given to the scheduler. Returns 1 with *done (the frame
 * when it is complete, else NULL), 0 when the worker has no answer waiting, or -1 with a
 * message. */
static int s_from_worker(s_farm *f, sched_frame_t **done, char *err, size_t errlen)
{
    char derr[256];
    int type = 0;
    *done = NULL;
    if (!frames_reply(f->frames, &f->reply, NULL)) return 0;
    if (proto_peek_type(f->reply.data, f->reply.len, &type, derr, sizeof derr) == 0 &&
        type == PROTO_TILE_FAILED) {
        proto_tile_failed_t tf;
        if (proto_decode_tile_failed(f->reply.data, f->reply.len, &tf, derr, sizeof derr) == 0) {
            snprintf(err, errlen, "frame %d: %s", (int)tf.frame, tf.message);
            proto_tile_failed_free(&tf);
        } else {
            snprintf(err, errlen, "bad TILE_FAILED from the worker: %s", derr);
        }
        return -1;
    }
    proto_result_t r;
    if (proto_decode_result(f->reply.data, f->reply.len, &r, derr, sizeof derr)) {
        snprintf(err, errlen, "bad answer from the worker: %s", derr);
        return -1;
    }
    tile_rect_t rect = {r.rect.x0, r.rect.y0, r.rect.w, r.rect.h};
    sched_tally_t tally = sched_tally_of(&r);
    int rc = sched_result(f->sched, f->worker, r.job, r.frame, r.tile, r.attempt, rect, r.channels,
                          r.pixels, &tally, clock_now(), done);
    int frame = (int)r.frame;
    proto_result_free(&r);
    if (rc == SCHED_R_ACCEPTED || rc == SCHED_R_FRAME_DONE) return 1;
    snprintf(err, errlen, "frame %d: the scheduler refused a tile", frame);
    return -1;
}

/* Renders frame (its particle set ps) through the scheduler and the worker's handler, with
 * POOL_MAX_STARTED tiles in flight as a worker has, so that the threads go from one tile to
 * the next without waiting for this thread. Returns the stitched frame, or NULL with a
 * message. */
static sched_frame_t *s_farm_frame(s_farm *f, int frame, int index, const pset_t *ps,
                                   const local_opts_t *o, char *err, size_t errlen)
{
    uint64_t job;
    int want;
    if (!sched_wants_frame(f->sched, &job, &want) || job != f->job || want != frame) {
        snprintf(err, errlen, "frame %d: the scheduler does not want it", frame);
        return NULL;
    }
    proto_frame_t m = {job, frame, ps};
    int rc = proto_encode_frame(&f->buf, &m);
    if (rc) {
        snprintf(err, errlen, "frame %d: cannot encode FRAME: %s", frame, proto_strerror(rc));
        return NULL;
    }
    /* The scheduler takes the message's bytes. */
    if (sched_frame_ready(f->sched, job, frame, f->buf.data, f->buf.len, clock_now())) {
        snprintf(err, errlen, "frame %d: %s", frame, sched_job_get(f->sched, job)->message);
        return NULL;
    }
    proto_buf_init(&f->buf);
    for (;;) {
        sched_assign_t a;
        while (sched_assign_next(f->sched, clock_now(), &a)) {
            if (a.job_msg && s_to_worker(f, a.job_msg, a.job_len, err, errlen) < 0) return NULL;
            if (a.frame_msg && s_to_worker(f, a.frame_msg, a.frame_len, err, errlen) < 0)
                return NULL;
            proto_tile_t t = {a.job, a.frame, a.tile, a.attempt,
                              {a.rect.x0, a.rect.y0, a.rect.w, a.rect.h}, a.target};
            if ((rc = proto_encode_tile(&f->buf, &t))) {
                snprintf(err, errlen, "frame %d: cannot encode TILE: %s", frame, proto_strerror(rc));
                return NULL;
            }
            if (s_to_worker(f, f->buf.data, f->buf.len, err, errlen) < 0) return NULL;
        }
        /* One answer at a time, each freeing the credit for the next tile; with none waiting,
         * the oldest tile in flight ends first. */
        sched_frame_t *done;
        rc = s_from_worker(f, &done, err, errlen);
        if (rc < 0) return NULL;
        if (rc == 0) {
            if (!frames_finish(f->frames)) break;
            continue;
        }
        if (o->progress) {
            /* The tiles of the frame's current pass (adaptive sampling may take more). */
            const sched_frame_t *cur = done ? done : sched_frame_get(f->sched, job, frame);
            o->progress(o->ctx, index, cur ? (double)cur->tiles_done / cur->ntiles : 1.0);
        }
        if (done) return done;
    }
    snprintf(err, errlen, "frame %d: the scheduler stopped handing out tiles", frame);
    return NULL;
}

int local_run(const scene_t *s, int first, int last, const char *pattern, cli_output_t kind,
              const local_opts_t *o, char *err, size_t errlen)
{
    double (*clk)(void) = o->clock ? o->clock : clock_now;
    int images = kind == CLI_OUT_IMAGE, rc = 0;
    if (images && image_check(err, errlen)) return -1;
    /* A crashed run's temporaries beside these frames (staletmp.h); a failure is not this job's. */
    char terr[1024];
    if (images && staletmp_clean(pattern, first, last, NULL, terr, sizeof terr) < 0)
        log_warn("%s", terr);
    s_farm farm;
    if (images && s_farm_init(&farm, s, first, last, pattern, o->frames, o->tile, o->threads,
                              o->meshes, err, errlen))
        return -1;
    /* The dynamics run on as many threads as the render (between frames, while the render's
     * sleep); the particle sets are the same bits for any number. */
    par_t *par = NULL;
    if (o->threads > 1 && !(par = par_new(o->threads, "dynamics", err, errlen))) {
        if (images) s_farm_free(&farm);
        return -1;
    }
    /* Frame f is written on the writer's thread while frame f + 1 renders, so that the render
     * threads do not wait for OpenImageIO (a 320x240 EXR is about 10 ms; a dozen of them were
     * 4 % of a two-thread run's wall time); one frame at a time is in writing. */
    writer_t *writer = NULL;
    local_frame_t writing_info = {0};
    int writing = 0;
    if (images && !(writer = writer_new(err, errlen))) {
        par_free(par);
        s_farm_free(&farm);
        return -1;
    }
    /* OpenImageIO loads while the first frame renders: after its dynamics, whose threads meet
     * at every frame interval and lose more to a thread that takes a core than the render's
     * tiles do, and after every thread is started, since the load holds the dynamic loader's
     * lock for a quarter of a second and starting a thread needs that lock (for its TLS). */
    int preloading = 0;
    anim_t *an = o->anim ? o->anim : anim_new(s);
    anim_set_par(an, par);
    pset_t ps;
    pset_init(&ps);
    args_frame_set_t in;
    args_frame_set_init(&in, o->frames, first, last);
    for (int frame = first, index = -1; frame <= last && rc == 0; frame++) {
        /* A frame the list leaves out is not made; the dynamics reach the next one anyway. */
        if (!args_frame_set_has(&in, frame)) continue;
        index++;
        char path[4096];
        local_frame_t info = {.frame = frame, .path = path};
        double c0 = clk(), w0 = clock_now();
        if (anim_frame(an, frame, &ps, err, errlen)) {
            rc = -1;
            break;
        }
        info.dyn_wall = clock_now() - w0;
        if (images && !preloading) {
            image_preload();
            preloading = 1;
        }
        info.particles = ps.n;
        if (images && (rc = s_report_written(writer, 0, &writing, &writing_info, o, err, errlen)))
            break;
        if (!images) {
            if (o->steps > 0) pset_keep_steps(&ps, o->steps);
            info.particles = ps.n;
            info.seconds = clk() - c0;
            info.wall = clock_now() - w0;
            rc = cli_frame_path(pattern, frame, path, sizeof path, err, errlen) ||
                         pset_io_write(&ps, path, err, errlen)
                     ? -1
                     : 0;
        } else if (o->skip_existing && output_frame_current(s, pattern, frame, path, sizeof path)) {
            /* The dynamics above still ran: the next frame starts from this one's state. The
             * frame before is reported first. */
            if ((rc = s_report_written(writer, 1, &writing, &writing_info, o, err, errlen))) break;
            info.skipped = 1;
            if (sched_frame_skip(farm.sched, farm.job, frame, clock_now())) {
                snprintf(err, errlen, "frame %d: the scheduler did not expect it", frame);
                rc = -1;
            }
        } else {
            frames_take_stats(farm.frames, &info.stats);   /* starts the frame's count */
            sched_frame_t *done = s_farm_frame(&farm, frame, index, &ps, o, err, errlen);
            if (!done) {
                rc = -1;
                break;
            }
            info.seconds = clk() - c0;
            info.wall = clock_now() - w0;
            frames_take_stats(farm.frames, &info.stats);
            info.error = sched_frame_error(done);
            output_error_text(sched_job_get(farm.sched, farm.job), done, info.error_text,
                              sizeof info.error_text);
            /* The frame before is written by now, or this waits for it. */
            if ((rc = s_report_written(writer, 1, &writing, &writing_info, o, err, errlen))) break;
            if (cli_frame_path(pattern, frame, path, sizeof path, err, errlen)) {
                rc = -1;
                break;
            }
            writer_put(writer, s, done, info.seconds, -1, NULL, path, 0, 0);
            writing_info = info;
            writing = 1;
            sched_frame_finish(farm.sched, done, NULL);
            continue;           /* reported once written */
        }
        if (rc == 0 && o->frame_done) o->frame_done(o->ctx, &info);
    }
    if (images) {
        int wrc = s_report_written(writer, 1, &writing, &writing_info, o, rc ? terr : err,
                                   rc ? sizeof terr : errlen);
        if (rc == 0) rc = wrc;
        writer_free(writer);
    }
    args_frame_set_free(&in);
    pset_free(&ps);
    if (an != o->anim) anim_free(an);
    par_free(par);
    if (images) s_farm_free(&farm);
    if (images) image_preload_wait();
    return rc;
}
