/* sched.c: job queue, frames in flight, tile assignment with attempts, credit and failure
 * accounting per worker. Plain state machines and arrays; the main loop does the I/O. */
#include "master/sched.h"

#include <assert.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/args.h"
#include "common/log.h"
#include "common/xalloc.h"
#include "worker/frames.h"

/* Every frame a worker may be sent stays in its cache while its tiles are out. */
_Static_assert(SCHED_MAX_RUNNING <= FRAMES_JOBS &&
               SCHED_MAX_RUNNING * SCHED_MAX_FRAMES_IN_FLIGHT <= FRAMES_CACHE,
               "a worker caches the scenes and frames of every running job");

struct sched {
    int tile;                    /* the tile edge, or with auto_tile the largest */
    int auto_tile;
    double task_timeout;
    sched_job_t **jobs;            /* jobs[id - 1]; ended jobs stay for STATUS until retired */
    size_t njobs, capjobs;
    size_t keep_finished;        /* ended jobs to keep */
    uint64_t *ended;             /* ring of the kept ended jobs' ids, in the order they ended */
    size_t ended_head, nended;
    size_t retired;              /* jobs[0 .. retired) are all NULL (forgotten) */
    uint64_t next_job_id;
    sched_job_t *running[SCHED_MAX_RUNNING]; /* best first (s_better) */
    int nrunning;
    sched_frame_t *frames[SCHED_MAX_RUNNING * SCHED_MAX_FRAMES_IN_FLIGHT]; /* oldest first */
    int nframes;
    sched_worker_t **workers;
    size_t nworkers, capworkers;
    /* The latest lost workers, oldest first, kept (without identity or tiles) only so that
     * WORKERS can show which hosts died and their counts. */
    sched_worker_t *lost[SCHED_KEEP_LOST];
    int nlost;
    uint64_t next_serial;
    uint64_t held_clock;         /* stamps sched_held_t */
    /* The FRAME_DELTA of the latest finished frame of any job (frame 0 = none), for a worker
     * that holds the frame before it and is sent the next one. */
    uint64_t done_job;
    int done_frame;
    unsigned char *done_delta;
    size_t done_delta_len;
    uint64_t *changes;           /* job ids for sched_next_change, from changes_head on */
    size_t nchanges, changes_head, capchanges;
    sched_listener_t listener;
    double clock;                /* the latest time a call gave: stamps the end of a job */
};

/* Tells the listener, if any, with a printf-formatted text. */
static void s_event(sched_t *s, uint64_t job, const char *kind, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void s_event(sched_t *s, uint64_t job, const char *kind, const char *fmt, ...)
{
    if (!s->listener.on_event) return;
    char text[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    s->listener.on_event(s->listener.ctx, job, kind, text);
}

void sched_set_listener(sched_t *s, const sched_listener_t *l)
{
    if (l) s->listener = *l;
    else memset(&s->listener, 0, sizeof s->listener);
}

void sched_set_auto_tile(sched_t *s, int on)
{
    s->auto_tile = on;
}

/* The tile edge of a width x height frame activated now (sched_set_auto_tile). */
static int s_frame_tile(const sched_t *s, int width, int height)
{
    int edge = s->tile;
    if (!s->auto_tile) return edge;
    long want = 2 * (long)s->nworkers;
    while (edge / 2 >= SCHED_AUTO_MIN_TILE && tiles_count(width, height, edge) < want) edge /= 2;
    return edge;
}

sched_t *sched_new(int tile, double task_timeout)
{
    sched_t *s = xcalloc(1, sizeof *s);
    s->tile = tile;
    s->task_timeout = task_timeout;
    s->next_job_id = 1;
    s->next_serial = 1;
    s->keep_finished = SCHED_KEEP_FINISHED;
    return s;
}

void sched_set_keep_finished(sched_t *s, size_t keep)
{
    assert(s->nended == 0 && "set before any job ends");
    s->keep_finished = keep ? keep : 1;
    free(s->ended);
    s->ended = NULL;
}

static void s_frame_free(sched_frame_t *f)
{
    if (!f) return;
    for (int i = 0; i < f->ntiles; i++) free(f->tiles[i].last_error);
    free(f->tiles);
    free(f->rgba);
    free(f->extra);
    free(f->msg);
    free(f->delta_msg);
    free(f->sent.serials);
    free(f);
}

static void s_job_free(sched_job_t *j)
{
    if (!j) return;
    free(j->output);
    free(j->frames);
    free(j->written);
    mesh_set_free(&j->meshes);
    free(j->job_msg);
    free(j->job_sent.serials);
    free(j);
}

/* Queues id for sched_next_change (once while j is queued; always for a forgotten job). */
static void s_changed(sched_t *s, uint64_t id, sched_job_t *j)
{
    if (j) {
        if (j->changed) return;
        j->changed = 1;
    }
    if (s->nchanges == s->capchanges) {
        s->capchanges = s->capchanges ? 2 * s->capchanges : 16;
        s->changes = xrealloc(s->changes, s->capchanges * sizeof *s->changes);
    }
    s->changes[s->nchanges++] = id;
}

int sched_next_change(sched_t *s, uint64_t *id)
{
    if (s->changes_head == s->nchanges) {
        s->changes_head = s->nchanges = 0;
        return 0;
    }
    *id = s->changes[s->changes_head++];
    sched_job_t *j = sched_job_get(s, *id);
    if (j) j->changed = 0;
    return 1;
}

int sched_has_changes(const sched_t *s)
{
    return s->changes_head < s->nchanges;
}

static void s_worker_free(sched_worker_t *w)
{
    if (!w) return;
    free(w->name);
    free(w);
}

void sched_free(sched_t *s)
{
    if (!s) return;
    for (int i = 0; i < s->nframes; i++) s_frame_free(s->frames[i]);
    for (size_t i = 0; i < s->njobs; i++) s_job_free(s->jobs[i]);
    free(s->jobs);
    free(s->changes);
    free(s->ended);
    free(s->done_delta);
    for (size_t i = 0; i < s->nworkers; i++) s_worker_free(s->workers[i]);
    free(s->workers);
    for (int i = 0; i < s->nlost; i++) s_worker_free(s->lost[i]);
    free(s);
}

/* A new job with the given id in the jobs array (slots of ids never seen stay NULL). */
static sched_job_t *s_job_add(sched_t *s, uint64_t id, const scene_t *scene, int first, int last,
                              const char *output, int32_t priority)
{
    sched_job_t *j = xcalloc(1, sizeof *j);
    j->id = id;
    j->t_submit = s->clock;
    j->last_error = -1;
    j->state = SCHED_JOB_QUEUED;
    j->scene = *scene;
    j->first = first;
    j->last = last;
    j->next_frame = first;
    j->last_frame = first;
    j->priority = priority;
    j->output = xstrdup(output);
    j->written = xcalloc((size_t)(last - first + 1), 1);
    j->nframes = (uint32_t)(last - first + 1);
    while (s->njobs < id) {
        if (s->njobs == s->capjobs) {
            s->capjobs = s->capjobs ? 2 * s->capjobs : 16;
            s->jobs = xrealloc(s->jobs, s->capjobs * sizeof *s->jobs);
        }
        s->jobs[s->njobs++] = NULL;
    }
    s->jobs[id - 1] = j;
    if (s->next_job_id <= id) s->next_job_id = id + 1;
    while (s->retired < s->njobs && !s->jobs[s->retired]) s->retired++;
    return j;
}

uint64_t sched_submit(sched_t *s, const scene_t *scene, int first, int last, const char *output,
                      int32_t priority)
{
    return s_job_add(s, s->next_job_id, scene, first, last, output, priority)->id;
}

void sched_job_take_meshes(sched_job_t *j, mesh_set_t *ms)
{
    mesh_set_free(&j->meshes);
    mesh_set_move(&j->meshes, ms);
}

uint64_t sched_next_id(const sched_t *s)
{
    return s->next_job_id;
}

void sched_set_next_id(sched_t *s, uint64_t next)
{
    if (next > s->next_job_id) s->next_job_id = next;
}

/* Moves next_frame past the frames already written. */
static void s_skip_written(sched_job_t *j)
{
    while (j->next_frame <= j->last && j->written[j->next_frame - j->first]) j->next_frame++;
}

sched_job_t *sched_job_get(sched_t *s, uint64_t id)
{
    /* Ids are dense and never reused, so the id is the index + 1. */
    if (id == 0 || id > s->njobs) return NULL;
    return s->jobs[id - 1];     /* NULL once retired */
}

static sched_worker_t *s_worker_by_serial(sched_t *s, uint64_t serial)
{
    for (size_t i = 0; i < s->nworkers; i++)
        if (s->workers[i]->serial == serial) return s->workers[i];
    return NULL;
}

/* Forgets job j's frames in flight; the workers' credits held by their tiles come back, and
 * any late results find no frame and are dropped. */
static void s_drop_frames(sched_t *s, const sched_job_t *j)
{
    int k = 0;
    for (int i = 0; i < s->nframes; i++) {
        sched_frame_t *f = s->frames[i];
        if (f->job != j->id) {
            s->frames[k++] = f;
            continue;
        }
        for (int t = 0; t < f->ntiles; t++) {
            if (f->tiles[t].state != SCHED_TILE_ASSIGNED) continue;
            sched_worker_t *w = s_worker_by_serial(s, f->tiles[t].worker);
            if (w) w->inflight--;
        }
        s_frame_free(f);
    }
    for (int i = k; i < s->nframes; i++) s->frames[i] = NULL;
    s->nframes = k;
    if (s->done_job == j->id) {
        free(s->done_delta);
        s->done_delta = NULL;
        s->done_frame = 0;
    }
}

/* a runs before b: higher priority, then the older (lower) id. */
static int s_better(const sched_job_t *a, const sched_job_t *b)
{
    return a->priority != b->priority ? a->priority > b->priority : a->id < b->id;
}

static int s_is_running(const sched_t *s, const sched_job_t *j)
{
    for (int i = 0; i < s->nrunning; i++)
        if (s->running[i] == j) return 1;
    return 0;
}

/* Puts the running jobs back in s_better order (after a priority change or a start). */
static void s_sort_running(sched_t *s)
{
    for (int i = 1; i < s->nrunning; i++)
        for (int k = i; k > 0 && s_better(s->running[k], s->running[k - 1]); k--) {
            sched_job_t *t = s->running[k];
            s->running[k] = s->running[k - 1];
            s->running[k - 1] = t;
        }
}

/* Takes j out of the running set: its frames in flight are dropped and its JOB message freed
 * (a new run sends it again to every worker). Its state is the caller's. */
static void s_stop_running(sched_t *s, sched_job_t *j)
{
    int i = 0;
    while (i < s->nrunning && s->running[i] != j) i++;
    if (i == s->nrunning) return;
    memmove(&s->running[i], &s->running[i + 1], (size_t)(s->nrunning - i - 1) * sizeof s->running[0]);
    s->nrunning--;
    s_drop_frames(s, j);
    free(j->job_msg);
    j->job_msg = NULL;
    j->job_len = 0;
    j->job_sent.n = 0;
}

/* Remembers that job id ended and forgets the job that ended longest ago beyond keep_finished.
 * The job that just ended is never the one forgotten. Ids stay the index + 1: only the slot
 * is emptied. */
static void s_retire(sched_t *s, uint64_t id)
{
    size_t cap = s->keep_finished + 1;
    if (!s->ended) s->ended = xcalloc(cap, sizeof *s->ended);
    s->ended[(s->ended_head + s->nended++) % cap] = id;
    if (s->nended <= s->keep_finished) return;
    uint64_t old = s->ended[s->ended_head];
    s->ended_head = (s->ended_head + 1) % cap;
    s->nended--;
    s_job_free(s->jobs[old - 1]);
    s->jobs[old - 1] = NULL;
    s_changed(s, old, NULL);
    while (s->retired < s->njobs && !s->jobs[s->retired]) s->retired++;
}

static void s_end_job(sched_t *s, sched_job_t *j, sched_job_state_t state, const char *message);

/* Job j ended: the queued jobs waiting for it no longer do if it is done, and fail if not, so
 * that nothing waits for ever on a job that will not end done. */
static void s_release_dependents(sched_t *s, uint64_t id, sched_job_state_t state)
{
    for (size_t i = s->retired; i < s->njobs; i++) {
        sched_job_t *d = s->jobs[i];
        if (!d || d->state != SCHED_JOB_QUEUED || d->nafter == 0) continue;
        size_t k = 0;
        while (k < d->nafter && d->after[k] != id) k++;
        if (k == d->nafter) continue;
        d->after[k] = d->after[--d->nafter];
        if (state != SCHED_JOB_DONE) {
            char why[128];
            snprintf(why, sizeof why, "job %llu, which it runs after, %s",
                     (unsigned long long)id, state == SCHED_JOB_CANCELLED ? "was cancelled" : "failed");
            s_end_job(s, d, SCHED_JOB_FAILED, why);    /* and so on down its own dependents */
        } else if (d->nafter == 0) {
            d->message[0] = '\0';
            s_changed(s, d->id, d);
        }
    }
}

/* The seconds job j has been paused since it first started, up to now: its ended pauses and
 * the one it is in (counted from its first start when it was paused before that). */
static double s_paused_seconds(const sched_job_t *j, double now)
{
    double p = j->paused_s;
    if (j->t_paused > 0 && j->t_start > 0) {
        double from = j->t_paused > j->t_start ? j->t_paused : j->t_start;
        if (now > from) p += now - from;
    }
    return p;
}

/* Job j's pause ends now (resumed, or it ended): its seconds join the ended pauses. */
static void s_pause_end(sched_job_t *j, double now)
{
    j->paused_s = s_paused_seconds(j, now);
    j->t_paused = 0;
}

/* Job j's wait in the queue after it started ends now (it runs again, is paused or ended). */
static void s_wait_end(sched_job_t *j, double now)
{
    if (j->t_waiting > 0 && now > j->t_waiting) j->waited_s += now - j->t_waiting;
    j->t_waiting = 0;
}

static void s_end_job(sched_t *s, sched_job_t *j, sched_job_state_t state, const char *message)
{
    j->state = state;
    j->t_end = s->clock;
    s_pause_end(j, j->t_end);
    s_wait_end(j, j->t_end);
    if (message) snprintf(j->message, sizeof j->message, "%s", message);
    s_changed(s, j->id, j);
    /* Its meshes go (a job may hold many MB of them); its written frames stay, for requeue. */
    mesh_set_free(&j->meshes);
    s_stop_running(s, j);
    uint64_t id = j->id;
    s_retire(s, id);
    /* j may be forgotten from here on (a dependent's end retires the oldest ended job). */
    s_release_dependents(s, id, state);
}

/* Encodes the JOB message of the job that starts. Returns 0, or -1 with the job failed. */
static int s_job_msg(sched_t *s, sched_job_t *j)
{
    char *ini = scene_to_ini(&j->scene);
    proto_job_t m = {.job = j->id, .scene = ini, .meshes = &j->meshes};
    proto_buf_t b;
    proto_buf_init(&b);
    int rc = proto_encode_job(&b, &m);
    free(ini);
    if (rc) {
        char why[128];
        snprintf(why, sizeof why, "cannot encode the JOB message: %s", proto_strerror(rc));
        proto_buf_free(&b);
        s_end_job(s, j, SCHED_JOB_FAILED, why);
        return -1;
    }
    free(j->job_msg);
    j->job_msg = b.data;
    j->job_len = b.len;
    j->job_sent.n = 0;
    return 0;
}

int sched_job_set_frames(sched_t *s, uint64_t id, const char *frames)
{
    sched_job_t *j = sched_job_get(s, id);
    if (!j) return -1;
    if (!frames || !*frames) return 0;
    args_frame_set_t in;
    args_frame_set_init(&in, frames, j->first, j->last);
    if (in.n == 0) {
        args_frame_set_free(&in);
        return -1;
    }
    free(j->frames);
    j->frames = xstrdup(frames);
    j->nframes = (uint32_t)in.n;
    for (int f = j->first; f <= j->last; f++)
        if (!args_frame_set_has(&in, f)) j->written[f - j->first] = SCHED_NOT_IN_JOB;
    args_frame_set_free(&in);
    if (j->state >= SCHED_JOB_DONE) return 0;   /* ended: its counts are the restored ones */
    j->frames_done = 0;
    for (int f = j->first; f <= j->last; f++) j->frames_done += j->written[f - j->first] == 1;
    s_skip_written(j);
    if (j->next_frame > j->last) j->last_frame = j->last;
    if (j->frames_done == j->nframes) s_end_job(s, j, SCHED_JOB_DONE, NULL);
    return 0;
}

/* Job j runs (s->nrunning < SCHED_MAX_RUNNING), from its first unwritten frame. Returns 0, or
 * -1 when its JOB message could not be encoded (the job failed). */
static int s_start(sched_t *s, sched_job_t *j, double now)
{
    assert(s->nrunning < SCHED_MAX_RUNNING);
    j->state = SCHED_JOB_RUNNING;
    if (j->t_start <= 0) j->t_start = now;
    s_wait_end(j, now);
    j->starts++;
    j->activated = 0;
    j->next_frame = j->first;
    s_skip_written(j);
    s->running[s->nrunning++] = j;
    s_sort_running(s);
    s_changed(s, j->id, j);
    return s_job_msg(s, j);
}

/* A running job goes back to queued (paused, pre-empted, or frames requeued before it). */
static void s_suspend(sched_t *s, sched_job_t *j)
{
    s_stop_running(s, j);
    if (!j->paused) j->t_waiting = s->clock > 0 ? s->clock : 1e-9;
    j->state = SCHED_JOB_QUEUED;
    j->next_frame = j->first;
    s_skip_written(j);
    s_changed(s, j->id, j);
}

int sched_restore(sched_t *s, uint64_t id, const scene_t *scene, int first, int last,
                  const char *output, int32_t priority, sched_job_state_t state,
                  const char *message, const int *written, size_t nwritten, double now,
                  char *err, size_t errlen)
{
    if (id < s->next_job_id || id < s->njobs + 1 || first > last) {
        snprintf(err, errlen, "job %llu: id not above the known ones (%llu) or an empty range",
                 (unsigned long long)id, (unsigned long long)s->next_job_id);
        return -1;
    }
    if (state != SCHED_JOB_QUEUED && state != SCHED_JOB_RUNNING && state != SCHED_JOB_DONE &&
        state != SCHED_JOB_FAILED && state != SCHED_JOB_CANCELLED) {
        snprintf(err, errlen, "job %llu: unknown state %d", (unsigned long long)id, (int)state);
        return -1;
    }
    sched_job_t *j = s_job_add(s, id, scene, first, last, output, priority);
    for (size_t i = 0; i < nwritten; i++) {
        if (written[i] < first || written[i] > last || j->written[written[i] - first]) continue;
        j->written[written[i] - first] = 1;
        j->frames_done++;
    }
    s_skip_written(j);
    if (j->next_frame > last) j->last_frame = last;
    else if (j->next_frame > first) j->last_frame = j->next_frame - 1;
    if (message) snprintf(j->message, sizeof j->message, "%s", message);
    int ended = state == SCHED_JOB_DONE || state == SCHED_JOB_FAILED || state == SCHED_JOB_CANCELLED;
    if (!ended && j->frames_done == j->nframes) {
        /* Every frame was written but the end was not recorded: the job is done. */
        s_end_job(s, j, SCHED_JOB_DONE, NULL);
        return 0;
    }
    if (ended) {
        j->state = state;
        s_retire(s, id);
    } else if (state == SCHED_JOB_RUNNING && s->nrunning < SCHED_MAX_RUNNING) {
        s_start(s, j, now);     /* on failure the job ended, with its message */
    }
    return 0;
}

/* The best queued job that may start, or NULL. */
static sched_job_t *s_best_startable(sched_t *s)
{
    sched_job_t *best = NULL;
    for (size_t i = s->retired; i < s->njobs; i++) {
        sched_job_t *j = s->jobs[i];
        if (j && j->state == SCHED_JOB_QUEUED && !j->paused && j->nafter == 0 &&
            (!best || s_better(j, best)))
            best = j;
    }
    return best;
}

size_t sched_running(sched_t *s, double now, sched_job_t *const **jobs)
{
    s->clock = now;
    for (;;) {
        sched_job_t *best = s_best_startable(s);
        if (!best) break;
        if (s->nrunning == SCHED_MAX_RUNNING) {
            sched_job_t *worst = s->running[s->nrunning - 1];
            if (!s_better(best, worst)) break;
            s_event(s, worst->id, "preempted", "job %llu (priority %d) takes its place",
                    (unsigned long long)best->id, best->priority);
            s_suspend(s, worst);
        }
        s_start(s, best, now);  /* on failure the job ended: look again */
    }
    *jobs = s->running;
    return (size_t)s->nrunning;
}

sched_job_t *sched_current(sched_t *s, double now)
{
    sched_job_t *const *run;
    return sched_running(s, now, &run) ? run[0] : NULL;
}

int sched_job_wants_frame(const sched_t *s, const sched_job_t *j, int *frame)
{
    if (!j || j->state != SCHED_JOB_RUNNING || j->next_frame > j->last) return 0;
    const sched_frame_t *oldest = NULL, *newest = NULL;
    int n = 0;
    for (int i = 0; i < s->nframes; i++) {
        if (s->frames[i]->job != j->id) continue;
        if (!oldest) oldest = s->frames[i];
        newest = s->frames[i];
        n++;
    }
    if (n >= SCHED_MAX_FRAMES_IN_FLIGHT) return 0;
    if (newest) {
        if (newest->tiles_assigned + newest->tiles_done < newest->ntiles) return 0;
        /* The window counts from the oldest unfinished frame, not the number alive: a frame
         * whose last tiles hang on a dead worker must not let the frames after it stream past,
         * or a worker's small cache (worker/frames.h) drops it by the time its tiles are
         * requeued there, and they fail as "frame data missing". */
        if (j->activated - oldest->seq >= SCHED_MAX_FRAMES_IN_FLIGHT) return 0;
    }
    *frame = j->next_frame;
    return 1;
}

int sched_wants_frame(const sched_t *s, uint64_t *job, int *frame)
{
    for (int i = 0; i < s->nrunning; i++)
        if (sched_job_wants_frame(s, s->running[i], frame)) {
            *job = s->running[i]->id;
            return 1;
        }
    return 0;
}

/* The running job `job` when it wants exactly `frame`, else NULL. */
static sched_job_t *s_wanting(sched_t *s, uint64_t job, int frame)
{
    sched_job_t *j = sched_job_get(s, job);
    int wf;
    if (!j || !s_is_running(s, j) || !sched_job_wants_frame(s, j, &wf) || wf != frame) return NULL;
    return j;
}

int sched_frame_ready(sched_t *s, uint64_t job, int frame, unsigned char *msg, size_t len,
                      double now)
{
    s->clock = now;
    sched_job_t *j = s_wanting(s, job, frame);
    if (!j) return -1;
    /* A valid scene may ask for 16384 x 16384 (4 GiB a frame): running out of memory fails
     * that job, not the master. */
    float *rgba = calloc((size_t)j->scene.width * (size_t)j->scene.height * 4, sizeof(float));
    if (!rgba) {
        char why[128];
        snprintf(why, sizeof why, "cannot allocate a %d x %d frame buffer", j->scene.width,
                 j->scene.height);
        s_end_job(s, j, SCHED_JOB_FAILED, why);
        return -1;
    }
    passes_t pl;
    passes_layout(&j->scene, &pl);
    float *extra = NULL;
    if (pl.channels > 4 &&
        !(extra = calloc((size_t)j->scene.width * (size_t)j->scene.height * (size_t)(pl.channels - 4),
                         sizeof(float)))) {
        char why[160];
        snprintf(why, sizeof why, "cannot allocate the %d extra channels of a %d x %d frame",
                 pl.channels - 4, j->scene.width, j->scene.height);
        free(rgba);
        s_end_job(s, j, SCHED_JOB_FAILED, why);
        return -1;
    }
    sched_frame_t *f = xcalloc(1, sizeof *f);
    f->layout = pl;
    f->extra = extra;
    f->job = job;
    f->frame = frame;
    f->width = j->scene.width;
    f->height = j->scene.height;
    f->tile = s_frame_tile(s, f->width, f->height);
    f->ntiles = tiles_count(f->width, f->height, f->tile);
    f->tiles = xcalloc((size_t)f->ntiles, sizeof *f->tiles);
    f->rgba = rgba;
    f->t_start = now;
    f->msg = msg;
    f->msg_len = len;
    f->seq = j->activated++;
    assert(s->nframes < (int)(sizeof s->frames / sizeof s->frames[0]));
    s->frames[s->nframes++] = f;
    j->next_frame++;
    s_skip_written(j);
    j->last_frame = frame;
    return 0;
}

int sched_frame_delta(sched_t *s, uint64_t job, int frame, unsigned char *msg, size_t len)
{
    for (int i = 0; i < s->nframes; i++) {
        sched_frame_t *f = s->frames[i];
        if (f->job != job || f->frame != frame || f->delta_msg) continue;
        f->delta_msg = msg;
        f->delta_len = len;
        return 0;
    }
    return -1;
}

int sched_frames_in_flight(const sched_t *s, uint64_t job)
{
    int n = 0;
    for (int i = 0; i < s->nframes; i++) n += !job || s->frames[i]->job == job;
    return n;
}

void sched_job_fail(sched_t *s, uint64_t job, const char *message)
{
    sched_job_t *j = sched_job_get(s, job);
    if (j && (j->state == SCHED_JOB_RUNNING || j->state == SCHED_JOB_QUEUED))
        s_end_job(s, j, SCHED_JOB_FAILED, message);
}

int sched_cancel(sched_t *s, uint64_t id)
{
    sched_job_t *j = sched_job_get(s, id);
    if (!j) return PROTO_ST_NOTFOUND;
    if (j->state != SCHED_JOB_QUEUED && j->state != SCHED_JOB_RUNNING) return PROTO_ST_STATE;
    s_end_job(s, j, SCHED_JOB_CANCELLED, "cancelled");
    return PROTO_ST_OK;
}

uint64_t sched_after_failed(sched_t *s, const uint64_t *after, size_t n, char *why,
                            size_t whylen)
{
    for (size_t i = 0; i < n; i++) {
        const sched_job_t *d = sched_job_get(s, after[i]);
        if (!d || (d->state != SCHED_JOB_FAILED && d->state != SCHED_JOB_CANCELLED)) continue;
        snprintf(why, whylen, "job %llu, which it runs after, %s", (unsigned long long)d->id,
                 d->state == SCHED_JOB_CANCELLED ? "was cancelled" : "failed");
        return d->id;
    }
    return 0;
}

int sched_set_after(sched_t *s, uint64_t job, const uint64_t *after, size_t n)
{
    sched_job_t *j = sched_job_get(s, job);
    if (!j || n > SCHED_MAX_AFTER) return -1;
    if (n) memcpy(j->parents, after, n * sizeof *after);
    j->nparents = n;
    if (j->state != SCHED_JOB_QUEUED) return 0;
    j->nafter = 0;
    char why[128];
    if (sched_after_failed(s, after, n, why, sizeof why)) {
        s_end_job(s, j, SCHED_JOB_FAILED, why);
        return 0;
    }
    for (size_t i = 0; i < n; i++) {
        const sched_job_t *d = sched_job_get(s, after[i]);
        if (!d || d == j || d->state == SCHED_JOB_DONE) continue;
        size_t k = 0;
        while (k < j->nafter && j->after[k] != d->id) k++;
        if (k == j->nafter) j->after[j->nafter++] = d->id;
    }
    if (j->nafter) {
        int o = snprintf(j->message, sizeof j->message, "waiting for job");
        for (size_t k = 0; k < j->nafter && o > 0 && (size_t)o < sizeof j->message; k++)
            o += snprintf(j->message + o, sizeof j->message - (size_t)o, "%s %llu", k ? "," : "",
                          (unsigned long long)j->after[k]);
        s_changed(s, j->id, j);
    }
    return 0;
}

int sched_pause(sched_t *s, uint64_t job, int paused)
{
    sched_job_t *j = sched_job_get(s, job);
    if (!j) return PROTO_ST_NOTFOUND;
    if (j->state != SCHED_JOB_QUEUED && j->state != SCHED_JOB_RUNNING) return PROTO_ST_STATE;
    if (j->paused == !!paused) return PROTO_ST_OK;
    j->paused = !!paused;
    if (paused) {
        j->t_paused = s->clock > 0 ? s->clock : 1e-9;
        s_wait_end(j, s->clock);     /* from now on the pause counts */
    } else {
        s_pause_end(j, s->clock);
        /* a started job resumed into the queue waits there until it runs again */
        if (j->t_start > 0 && j->state == SCHED_JOB_QUEUED)
            j->t_waiting = s->clock > 0 ? s->clock : 1e-9;
    }
    if (paused && j->state == SCHED_JOB_RUNNING) s_suspend(s, j);
    s_changed(s, j->id, j);
    return PROTO_ST_OK;
}

int sched_set_priority(sched_t *s, uint64_t job, int32_t priority)
{
    sched_job_t *j = sched_job_get(s, job);
    if (!j) return PROTO_ST_NOTFOUND;
    if (j->state != SCHED_JOB_QUEUED && j->state != SCHED_JOB_RUNNING) return PROTO_ST_STATE;
    j->priority = priority;
    s_sort_running(s);
    s_changed(s, j->id, j);
    return PROTO_ST_OK;
}

/* Takes id out of the ring of ended jobs (it is queued again). */
static void s_unretire(sched_t *s, uint64_t id)
{
    size_t cap = s->keep_finished + 1;
    for (size_t k = 0; k < s->nended; k++) {
        if (s->ended[(s->ended_head + k) % cap] != id) continue;
        for (size_t m = k; m + 1 < s->nended; m++)
            s->ended[(s->ended_head + m) % cap] = s->ended[(s->ended_head + m + 1) % cap];
        s->nended--;
        return;
    }
}

/* The frame list of job j as its frames would be if those of first..last were requeued (and
 * those never written outside it left out): the canonical text of args_parse_frame_list ("" =
 * every frame of the range) in list (listlen > ARGS_MAX_FRAME_LIST). Returns 0, or -1 when it
 * is longer than a stored list may be. */
static int s_narrowed_list(const sched_job_t *j, int first, int last, char *list, size_t listlen)
{
    size_t o = 0;
    int all = 1;
    list[0] = '\0';
    for (int f = j->first; f <= j->last;) {
        unsigned char w = j->written[f - j->first];
        int in = w == 1 || (w != SCHED_NOT_IN_JOB && f >= first && f <= last);
        if (!in) {
            all = 0;
            f++;
            continue;
        }
        int a = f;
        while (f + 1 <= j->last) {
            unsigned char n = j->written[f + 1 - j->first];
            if (!(n == 1 || (n != SCHED_NOT_IN_JOB && f + 1 >= first && f + 1 <= last))) break;
            f++;
        }
        int r = a == f ? snprintf(list + o, listlen - o, "%s%d", o ? "," : "", a)
                       : snprintf(list + o, listlen - o, "%s%d-%d", o ? "," : "", a, f);
        if (r < 0 || (size_t)r >= listlen - o || o + (size_t)r > ARGS_MAX_FRAME_LIST) return -1;
        o += (size_t)r;
        f++;
    }
    if (all) list[0] = '\0';
    return 0;
}

int sched_requeue(sched_t *s, uint64_t job, int first, int last, char *why, size_t whylen)
{
    sched_job_t *j = sched_job_get(s, job);
    why[0] = '\0';
    if (!j) return PROTO_ST_NOTFOUND;
    if (first < j->first || last > j->last || first > last) return PROTO_ST_BADREQ;
    /* Frames of the range that its frame list leaves out are no work: a requeue of only those
     * would queue a job with nothing to render, which never ends. */
    int listed = 0;
    for (int f = first; f <= last && !listed; f++) listed = j->written[f - j->first] != SCHED_NOT_IN_JOB;
    if (!listed) return PROTO_ST_BADREQ;
    /* An ended job's meshes are gone (s_end_job): it would render without them. */
    if (j->state >= SCHED_JOB_DONE && scene_meshes(&j->scene)) return PROTO_ST_STATE;
    /* An ended job renders what it is asked and no more: its frames outside first..last that
     * were never written (it failed or was cancelled before them) leave it, as a frame list
     * leaves frames out, so that a job cancelled at frame 5 of 60 and requeued for 1-3 renders
     * 1-3 and is done. A job still queued or running keeps every frame: they are its work. */
    int leave = 0;      /* an ended job's unwritten frames outside first..last */
    for (int f = j->first; f <= j->last && j->state >= SCHED_JOB_DONE && !leave; f++)
        leave = j->written[f - j->first] == 0 && (f < first || f > last);
    /* Only a list that loses frames is written again: a done job (every frame written) keeps
     * its own text, 1-10000x2 included, which as ranges would be longer than a list may be. */
    if (leave) {
        char list[ARGS_MAX_FRAME_LIST + 1];
        if (s_narrowed_list(j, first, last, list, sizeof list)) {
            snprintf(why, whylen, "the frames left of job %llu with %d-%d would be a list longer "
                     "than %d characters; submit them as a new job", (unsigned long long)j->id,
                     first, last, ARGS_MAX_FRAME_LIST);
            return PROTO_ST_BADREQ;
        }
        for (int f = j->first; f <= j->last; f++) {
            unsigned char *w = &j->written[f - j->first];
            if (*w == 0 && (f < first || f > last)) {
                *w = SCHED_NOT_IN_JOB;
                j->nframes--;
            }
        }
        free(j->frames);
        j->frames = list[0] ? xstrdup(list) : NULL;
    }
    for (int f = first; f <= last; f++) {
        if (j->written[f - j->first] != 1) continue;     /* not written, or not in its list */
        j->written[f - j->first] = 0;
        j->frames_done--;
    }
    if (j->state == SCHED_JOB_RUNNING) {
        s_suspend(s, j);
    } else if (j->state != SCHED_JOB_QUEUED) {
        s_unretire(s, j->id);
        j->state = SCHED_JOB_QUEUED;
        j->message[0] = '\0';
        /* From its end until it runs again it waits: no part of its ETA's rate. One that ended
         * paused is paused again from now, its time since the end a wait. */
        if (j->t_start > 0) {
            double from = j->t_end > 0 ? j->t_end : s->clock;
            if (!j->paused) {
                j->t_waiting = from;
            } else {
                if (s->clock > from) j->waited_s += s->clock - from;
                j->t_paused = s->clock > 0 ? s->clock : 1e-9;
            }
        }
        j->t_end = 0;
        j->next_frame = j->first;
        s_skip_written(j);
    }
    j->last_frame = first;
    s_changed(s, j->id, j);
    return PROTO_ST_OK;
}

static sched_frame_t *s_frame_find(sched_t *s, uint64_t job, int frame)
{
    for (int i = 0; i < s->nframes; i++)
        if (s->frames[i]->job == job && s->frames[i]->frame == frame) return s->frames[i];
    return NULL;
}

sched_frame_t *sched_frame_get(sched_t *s, uint64_t job, int frame)
{
    return s_frame_find(s, job, frame);
}

static void s_unsend(sched_sent_t *set, uint64_t serial)
{
    for (size_t i = 0; i < set->n; i++)
        if (set->serials[i] == serial) {
            set->serials[i] = set->serials[--set->n];
            return;
        }
}

static int s_in_sent(const sched_sent_t *set, uint64_t serial)
{
    for (size_t i = 0; i < set->n; i++)
        if (set->serials[i] == serial) return 1;
    return 0;
}

/* ---- what each worker holds of each job, for FRAME_DELTA ---- */

static sched_held_t *s_held_find(sched_worker_t *w, uint64_t job)
{
    for (int i = 0; i < SCHED_HELD_JOBS; i++)
        if (w->held[i].job == job) return &w->held[i];
    return NULL;
}

/* Forgets what w holds of job (all jobs when job is 0): its JOB came again, it reconnected or a
 * tile of the job failed on it, and it may have dropped the job's frames. */
static void s_held_forget(sched_worker_t *w, uint64_t job)
{
    for (int i = 0; i < SCHED_HELD_JOBS; i++)
        if (job == 0 || w->held[i].job == job) memset(&w->held[i], 0, sizeof w->held[i]);
}

/* w was sent job's frame: it keeps the highest-numbered one it has of the job, as
 * worker/frames.c does. A new job takes an empty slot or the one sent to longest ago. */
static void s_held_note(sched_t *s, sched_worker_t *w, uint64_t job, int frame)
{
    sched_held_t *h = s_held_find(w, job);
    if (!h) {
        h = &w->held[0];
        for (int i = 1; i < SCHED_HELD_JOBS && h->job; i++)
            if (!w->held[i].job || w->held[i].stamp < h->stamp) h = &w->held[i];
        h->job = job;
        h->frame = frame;
    } else if (frame > h->frame) {
        h->frame = frame;
    }
    h->stamp = ++s->held_clock;
}

/* The FRAME_DELTA of job's frame: in flight, or the latest finished one. 1 with it, else 0. */
static int s_delta_of(const sched_t *s, uint64_t job, int frame, const unsigned char **msg,
                      size_t *len, sched_frame_t **in_flight)
{
    *in_flight = NULL;
    for (int i = 0; i < s->nframes; i++) {
        sched_frame_t *f = s->frames[i];
        if (f->job != job || f->frame != frame) continue;
        *in_flight = f;
        *msg = f->delta_msg;
        *len = f->delta_len;
        return f->delta_msg != NULL;
    }
    if (!s->done_delta || s->done_job != job || s->done_frame != frame) return 0;
    *msg = s->done_delta;
    *len = s->done_delta_len;
    return 1;
}

int sched_affinity(const sched_t *s, const sched_worker_t *w, const sched_frame_t *f)
{
    if (s_in_sent(&f->sent, w->serial)) return SCHED_NEEDS_NOTHING;
    const sched_held_t *h = NULL;
    for (int i = 0; i < SCHED_HELD_JOBS && !h; i++)
        if (w->held[i].job == f->job) h = &w->held[i];
    if (!f->delta_msg || !h) return SCHED_NEEDS_FRAME;
    if (h->frame == f->frame - 1) return SCHED_NEEDS_DELTA;
    const unsigned char *m;
    size_t len;
    sched_frame_t *prev;
    if (h->frame == f->frame - 2 && s_delta_of(s, f->job, f->frame - 1, &m, &len, &prev))
        return SCHED_NEEDS_TWO_DELTAS;
    return SCHED_NEEDS_FRAME;
}

int sched_prefer(const sched_t *s, const sched_worker_t *a, int failed_a, const sched_worker_t *b,
                 int failed_b, const sched_frame_t *f)
{
    if (failed_a != failed_b) return failed_a < failed_b ? 1 : -1;
    int idle_a = a->inflight == 0, idle_b = b->inflight == 0;
    if (idle_a != idle_b) return idle_a ? 1 : -1;
    int aff_a = sched_affinity(s, a, f), aff_b = sched_affinity(s, b, f);
    if (aff_a != aff_b) return aff_a > aff_b ? 1 : -1;
    int free_a = a->capacity - a->inflight, free_b = b->capacity - b->inflight;
    return (free_a > free_b) - (free_a < free_b);
}

/* Marks the message as sent to serial. Returns 1 if it was not sent before. */
static int s_mark_sent(sched_sent_t *set, uint64_t serial)
{
    for (size_t i = 0; i < set->n; i++)
        if (set->serials[i] == serial) return 0;
    if (set->n == set->cap) {
        set->cap = set->cap ? 2 * set->cap : 8;
        set->serials = xrealloc(set->serials, set->cap * sizeof *set->serials);
    }
    set->serials[set->n++] = serial;
    return 1;
}

/* Puts an assigned tile back in the queue. As a failure it is remembered against the worker;
 * the third distinct worker fails the job. Returns 1 if the job failed. */
static int s_requeue(sched_t *s, sched_frame_t *f, int t, sched_worker_t *w, int as_failure,
                     const char *why)
{
    sched_tile_t *tl = &f->tiles[t];
    tl->state = SCHED_TILE_PENDING;
    f->tiles_assigned--;
    if (t < f->next_pending) f->next_pending = t;
    if (w) w->inflight--;
    if (!as_failure) return 0;
    if (w) w->failures++;
    free(tl->last_error);
    tl->last_error = xstrdup(why ? why : "unknown error");
    int known = 0;
    for (int i = 0; i < tl->nfailed; i++) known |= tl->failed_by[i] == tl->worker;
    if (!known && tl->nfailed < SCHED_FAIL_WORKERS) tl->failed_by[tl->nfailed++] = tl->worker;
    tl->failures++;
    /* A farm with fewer than 3 workers could otherwise retry a tile that always fails forever. */
    if (tl->nfailed < SCHED_FAIL_WORKERS && tl->failures < SCHED_MAX_TILE_FAILURES) return 0;
    char msg[512];
    if (tl->nfailed >= SCHED_FAIL_WORKERS)
        snprintf(msg, sizeof msg, "frame %d tile %d failed on %d workers: %s", f->frame, t,
                 SCHED_FAIL_WORKERS, tl->last_error);
    else
        snprintf(msg, sizeof msg, "frame %d tile %d failed %d times on %d worker(s): %s", f->frame,
                 t, tl->failures, tl->nfailed, tl->last_error);
    log_warn("job %llu failed: %s", (unsigned long long)f->job, msg);
    s_end_job(s, sched_job_get(s, f->job), SCHED_JOB_FAILED, msg);
    return 1;
}

/* Requeues every tile w holds. A job that fails takes its frames with it: the walk starts
 * over on what is left (the tiles requeued so far are no longer w's). */
static int s_requeue_worker(sched_t *s, sched_worker_t *w, int as_failure, const char *why)
{
    int n = 0;
    for (int i = 0; i < s->nrunning; i++) s_unsend(&s->running[i]->job_sent, w->serial);
    s_held_forget(w, 0);
again:
    for (int i = 0; i < s->nframes; i++) {
        sched_frame_t *f = s->frames[i];
        s_unsend(&f->sent, w->serial);
        for (int t = 0; t < f->ntiles; t++) {
            if (f->tiles[t].state != SCHED_TILE_ASSIGNED || f->tiles[t].worker != w->serial) continue;
            n++;
            if (s_requeue(s, f, t, w, as_failure, why)) goto again;
        }
    }
    return n;
}

/* The tiles of job that w holds. */
static int s_held(const sched_t *s, const sched_worker_t *w, uint64_t job)
{
    int n = 0;
    for (int i = 0; i < s->nframes; i++) {
        const sched_frame_t *f = s->frames[i];
        if (f->job != job) continue;
        for (int t = 0; t < f->ntiles; t++)
            n += f->tiles[t].state == SCHED_TILE_ASSIGNED && f->tiles[t].worker == w->serial;
    }
    return n;
}

sched_worker_t *sched_worker_find(sched_t *s, const void *ident, size_t ident_len)
{
    for (size_t i = 0; i < s->nworkers; i++) {
        sched_worker_t *w = s->workers[i];
        if (w->ident_len == ident_len && memcmp(w->ident, ident, ident_len) == 0) return w;
    }
    return NULL;
}

sched_worker_t *sched_worker_hello(sched_t *s, const void *ident, size_t ident_len, const char *name,
                                 uint32_t pid, uint32_t cores, uint32_t threads, double now)
{
    sched_worker_t *w = sched_worker_find(s, ident, ident_len);
    if (w) {
        s_requeue_worker(s, w, 0, NULL);
        w->capacity = 0;
        free(w->name);
    } else {
        if (ident_len > sizeof w->ident) ident_len = sizeof w->ident;
        w = xcalloc(1, sizeof *w);
        w->serial = s->next_serial++;
        memcpy(w->ident, ident, ident_len);
        w->ident_len = ident_len;
        w->last_sent = now;
        if (s->nworkers == s->capworkers) {
            s->capworkers = s->capworkers ? 2 * s->capworkers : 8;
            s->workers = xrealloc(s->workers, s->capworkers * sizeof *s->workers);
        }
        s->workers[s->nworkers++] = w;
    }
    w->name = xstrdup(name);
    w->pid = pid;
    w->cores = cores;
    w->threads = threads;
    w->last_seen = now;
    /* A worker we gave up on that comes back (SIGCONT, a network that healed, a restart under
     * the same --name) is no longer lost. */
    for (int i = 0; i < s->nlost;) {
        if (strcmp(s->lost[i]->name, name) == 0) {
            s_worker_free(s->lost[i]);
            memmove(&s->lost[i], &s->lost[i + 1], (size_t)(s->nlost - i - 1) * sizeof s->lost[0]);
            s->nlost--;
        } else {
            i++;
        }
    }
    return w;
}

uint32_t sched_credit(uint32_t credit, uint32_t threads)
{
    uint64_t c = (uint64_t)credit * (threads ? threads : 1);
    return c > PROTO_MAX_HELD ? PROTO_MAX_HELD : (uint32_t)c;
}

void sched_worker_ready(sched_t *s, sched_worker_t *w, uint32_t credit)
{
    (void)s;
    int cap = w->inflight + (int)sched_credit(credit, w->threads);
    w->capacity = cap > PROTO_MAX_HELD ? PROTO_MAX_HELD : cap;
}

int sched_worker_lost(sched_t *s, sched_worker_t *w, int as_failure, const char *why, double now)
{
    s->clock = now;
    (void)now;
    /* Each running job it held tiles of hears of it (the best one also when it held none). */
    for (int i = 0; as_failure && i < s->nrunning; i++) {
        int held = s_held(s, w, s->running[i]->id);
        if (held || i == 0)
            s_event(s, s->running[i]->id, "worker_lost", "%s: %s; %d tile(s) requeued", w->name,
                    why ? why : "lost", held);
    }
    int n = s_requeue_worker(s, w, as_failure, why);
    for (size_t i = 0; i < s->nworkers; i++)
        if (s->workers[i] == w) {
            s->workers[i] = s->workers[--s->nworkers];
            break;
        }
    if (!as_failure) {          /* it said BYE: nothing to look into */
        s_worker_free(w);
        return n;
    }
    if (s->nlost == SCHED_KEEP_LOST) {
        s_worker_free(s->lost[0]);
        memmove(&s->lost[0], &s->lost[1], (SCHED_KEEP_LOST - 1) * sizeof s->lost[0]);
        s->nlost--;
    }
    w->ident_len = 0;
    w->inflight = w->capacity = 0;
    s->lost[s->nlost++] = w;
    return n;
}

int sched_expire_workers(sched_t *s, double now, double dead_after)
{
    int n = 0;
    for (size_t i = 0; i < s->nworkers;) {
        sched_worker_t *w = s->workers[i];
        if (now - w->last_seen <= dead_after) {
            i++;
            continue;
        }
        char why[320];
        snprintf(why, sizeof why, "worker %s silent for %.3f s", w->name, now - w->last_seen);
        int k = sched_worker_lost(s, w, 1, why, now);
        log_warn("%s: presumed dead, %d tile(s) requeued", why, k);
        n++;
        /* the last worker was swapped into slot i */
    }
    return n;
}

int sched_check_timeouts(sched_t *s, double now)
{
    s->clock = now;
    int n = 0;
again:      /* a job that failed took its frames: the walk starts over on the others' */
    for (int i = 0; i < s->nframes; i++) {
        sched_frame_t *f = s->frames[i];
        for (int t = 0; t < f->ntiles; t++) {
            sched_tile_t *tl = &f->tiles[t];
            if (tl->state != SCHED_TILE_ASSIGNED || now - tl->t_assigned <= s->task_timeout) continue;
            char why[128];
            snprintf(why, sizeof why, "no result within the task timeout of %g s", s->task_timeout);
            n++;
            sched_worker_t *w = s_worker_by_serial(s, tl->worker);
            s_event(s, f->job, "tile_failed", "frame %d tile %d on %s: %s", f->frame, t,
                    w ? w->name : "?", why);
            if (s_requeue(s, f, t, w, 1, why)) goto again;
        }
    }
    return n;
}

/* The frame the next tile comes from: of the best running job with a tile pending, its oldest
 * such frame; NULL when every tile in flight is assigned. */
static sched_frame_t *s_next_frame(sched_t *s, sched_job_t **job)
{
    for (int r = 0; r < s->nrunning; r++)
        for (int i = 0; i < s->nframes; i++) {
            sched_frame_t *f = s->frames[i];
            if (f->job == s->running[r]->id && f->tiles_assigned + f->tiles_done < f->ntiles) {
                *job = s->running[r];
                return f;
            }
        }
    return NULL;
}

int sched_assign_next(sched_t *s, double now, sched_assign_t *a)
{
    sched_job_t *j = NULL;
    sched_frame_t *f = s_next_frame(s, &j);
    if (!f) return 0;
    int t = f->next_pending;
    while (f->tiles[t].state != SCHED_TILE_PENDING) t++;
    sched_tile_t *tl = &f->tiles[t];
    /* The worker sched_prefer ranks first (ties: the first in the list). */
    sched_worker_t *best = NULL;
    int best_failed = 1;
    for (size_t i = 0; i < s->nworkers; i++) {
        sched_worker_t *w = s->workers[i];
        if (w->capacity - w->inflight <= 0) continue;
        int failed = 0;
        for (int k = 0; k < tl->nfailed; k++) failed |= tl->failed_by[k] == w->serial;
        if (!best || sched_prefer(s, w, failed, best, best_failed, f) > 0) {
            best = w;
            best_failed = failed;
        }
    }
    if (!best) return 0;
    f->next_pending = t + 1;
    tl->state = SCHED_TILE_ASSIGNED;
    tl->attempt++;
    tl->worker = best->serial;
    tl->t_assigned = now;
    f->tiles_assigned++;
    best->inflight++;
    memset(a, 0, sizeof *a);
    a->worker = best;
    a->job = f->job;
    a->frame = f->frame;
    a->tile = (uint32_t)t;
    a->attempt = tl->attempt;
    a->rect = tiles_rect(f->width, f->height, f->tile, t);
    a->target = f->pass_target;
    if (s_mark_sent(&j->job_sent, best->serial)) {
        /* A worker drops the frames it had of a job when the job's JOB comes again, so every
         * frame of it in flight must reach it again too, not only this one. */
        for (int i = 0; i < s->nframes; i++)
            if (s->frames[i]->job == j->id) s_unsend(&s->frames[i]->sent, best->serial);
        s_held_forget(best, f->job);
        a->job_msg = j->job_msg;
        a->job_len = j->job_len;
    }
    int need = sched_affinity(s, best, f);
    if (need == SCHED_NEEDS_TWO_DELTAS) {
        sched_frame_t *prev;
        s_delta_of(s, f->job, f->frame - 1, &a->gap_msg, &a->gap_len, &prev);
        if (prev) s_mark_sent(&prev->sent, best->serial);
    }
    if (need != SCHED_NEEDS_NOTHING) {
        a->frame_delta = need != SCHED_NEEDS_FRAME;
        a->frame_msg = a->frame_delta ? f->delta_msg : f->msg;
        a->frame_len = a->frame_delta ? f->delta_len : f->msg_len;
        s_mark_sent(&f->sent, best->serial);
        s_held_note(s, best, f->job, f->frame);
    }
    tl->carried_job = a->job_msg != NULL;
    tl->carried_frame = a->frame_msg != NULL;
    return 1;
}

/* The next pass's target is the last one scaled by how far the frame missed, and by this
 * margin, so that a plan that missed by a factor misses by less the next time. */
#define PASS_MARGIN 0.9

/* Adaptive sampling: the plan sets a frame's threshold from a pilot of some of its blocks,
 * which can miss where the frame's error is. A frame that ends above render.target_error
 * takes another pass (sched.h, sched_result): its tiles go out again, their results replace
 * the last pass's. Returns 1 when it does. */
static int s_next_pass(sched_t *s, sched_frame_t *f)
{
    const sched_job_t *j = sched_job_get(s, f->job);
    double goal = j ? j->scene.target_error : 0, e = sched_frame_error(f);
    uint64_t npix = (uint64_t)f->width * (uint64_t)f->height;
    if (!(goal > 0) || !(e > goal) || f->tally.floor || f->tally.capped >= npix ||
        f->pass + 1 >= SCHED_MAX_PASSES)
        return 0;
    double last = f->pass_target > 0 ? f->pass_target : goal;
    double next = last * (goal / e) * PASS_MARGIN;
    if (!(next > 0)) return 0;   /* no target below the last one left to plan for */
    s_event(s, f->job, "frame_pass", "frame %d: error %.4g above its target %.4g: pass %d plans "
            "for %.4g", f->frame, e, goal, f->pass + 2, next);
    log_debug("job %llu frame %d: error %.4g above its target %.4g: pass %d plans for %.4g",
             (unsigned long long)f->job, f->frame, e, goal, f->pass + 2, next);
    f->pass++;
    f->pass_target = next;
    memset(&f->tally, 0, sizeof f->tally);
    for (int t = 0; t < f->ntiles; t++) f->tiles[t].state = SCHED_TILE_PENDING;
    f->tiles_done = 0;
    f->next_pending = 0;
    return 1;
}

/* The frame and tile index of w's current assignment (job, frame, tile, attempt), or NULL. */
static sched_frame_t *s_match(sched_t *s, const sched_worker_t *w, uint64_t job, int frame,
                            uint32_t tile, uint32_t attempt)
{
    sched_frame_t *f = s_frame_find(s, job, frame);
    if (!f || tile >= (uint32_t)f->ntiles) return NULL;
    const sched_tile_t *tl = &f->tiles[tile];
    if (tl->state != SCHED_TILE_ASSIGNED || tl->attempt != attempt || tl->worker != w->serial)
        return NULL;
    return f;
}

void sched_undelivered(sched_t *s, const sched_assign_t *a)
{
    sched_frame_t *f = s_match(s, a->worker, a->job, a->frame, a->tile, a->attempt);
    if (f) s_requeue(s, f, (int)a->tile, a->worker, 0, NULL);
}

int sched_result(sched_t *s, sched_worker_t *w, uint64_t job, int frame, uint32_t tile,
                 uint32_t attempt, tile_rect_t r, uint32_t channels, const float *pixels,
                 const sched_tally_t *tally, double now, sched_frame_t **done)
{
    s->clock = now;
    (void)now;
    *done = NULL;
    sched_frame_t *f = s_match(s, w, job, frame, tile, attempt);
    if (!f) {
        log_debug("dropped late or duplicate result job %llu frame %d tile %u attempt %u from %s",
                  (unsigned long long)job, frame, tile, attempt, w->name);
        return SCHED_R_DROPPED;
    }
    tile_rect_t want = tiles_rect(f->width, f->height, f->tile, (int)tile);
    if (r.x0 != want.x0 || r.y0 != want.y0 || r.w != want.w || r.h != want.h ||
        channels != (uint32_t)f->layout.channels) {
        char why[160];
        if (channels != (uint32_t)f->layout.channels)
            snprintf(why, sizeof why, "result of %u channels per pixel, expected %d", channels,
                     f->layout.channels);
        else
            snprintf(why, sizeof why, "result rectangle %dx%d+%d+%d, expected %dx%d+%d+%d", r.w,
                     r.h, r.x0, r.y0, want.w, want.h, want.x0, want.y0);
        log_warn("worker %s: %s", w->name, why);
        s_event(s, job, "tile_failed", "frame %d tile %u on %s: %s", frame, tile, w->name, why);
        return s_requeue(s, f, (int)tile, w, 1, why) ? SCHED_R_JOB_FAILED : SCHED_R_REJECTED;
    }
    int nch = f->layout.channels;
    tiles_blit_channels(f->rgba, f->width, 4, pixels, nch, 0, want);
    if (f->extra) tiles_blit_channels(f->extra, f->width, nch - 4, pixels, nch, 4, want);
    if (tally) {
        errsum_add(&f->tally.err2, tally->err2);
        f->tally.samples += tally->samples;
        f->tally.capped += tally->capped;
        if (tally->rounds > f->tally.rounds) f->tally.rounds = tally->rounds;
        f->tally.floor |= tally->floor;
    }
    f->tiles[tile].state = SCHED_TILE_DONE;
    f->tiles_assigned--;
    f->tiles_done++;
    w->inflight--;
    w->tiles_done++;
    if (f->tiles_done < f->ntiles || s_next_pass(s, f)) return SCHED_R_ACCEPTED;
    *done = f;
    return SCHED_R_FRAME_DONE;
}

int sched_tile_failed(sched_t *s, sched_worker_t *w, uint64_t job, int frame, uint32_t tile,
                      uint32_t attempt, uint32_t missing, const char *message, double now)
{
    s->clock = now;
    (void)now;
    sched_frame_t *f = s_frame_find(s, job, frame);
    if (f) s_unsend(&f->sent, w->serial);
    sched_job_t *j = sched_job_get(s, job);
    if (j && s_is_running(s, j)) s_unsend(&j->job_sent, w->serial);
    s_held_forget(w, job);
    f = s_match(s, w, job, frame, tile, attempt);
    if (!f) {
        log_debug("dropped late TILE_FAILED job %llu frame %d tile %u attempt %u from %s",
                  (unsigned long long)job, frame, tile, attempt, w->name);
        return SCHED_R_DROPPED;
    }
    const sched_tile_t *tl = &f->tiles[tile];
    if ((missing == PROTO_MISSING_FRAME && !tl->carried_frame) ||
        (missing == PROTO_MISSING_JOB && !tl->carried_job)) {
        log_debug("job %llu frame %d tile %u: %s had let it go (%s): sent again", (unsigned long long)job,
                  frame, tile, w->name, message);
        s_requeue(s, f, (int)tile, w, 0, NULL);
        return SCHED_R_ACCEPTED;
    }
    char why[600];
    snprintf(why, sizeof why, "%s (worker %s)", message, w->name);
    s_event(s, job, "tile_failed", "frame %d tile %u on %s: %s", frame, tile, w->name, message);
    return s_requeue(s, f, (int)tile, w, 1, why) ? SCHED_R_JOB_FAILED : SCHED_R_ACCEPTED;
}

void sched_frame_finish(sched_t *s, sched_frame_t *f, const char *write_err)
{
    int i = 0;
    while (i < s->nframes && s->frames[i] != f) i++;
    if (i == s->nframes) return;
    sched_job_t *j = sched_job_get(s, f->job);
    int f_frame = f->frame;
    double error = sched_frame_error(f);
    memmove(&s->frames[i], &s->frames[i + 1], (size_t)(s->nframes - i - 1) * sizeof *s->frames);
    s->nframes--;
    /* Kept for a worker that holds the frame before and is sent the next one. Frames finish
     * out of order: the highest-numbered one is the one the next frame builds on. */
    if (f->delta_msg && (!s->done_delta || s->done_job != f->job || f->frame > s->done_frame)) {
        free(s->done_delta);
        s->done_job = f->job;
        s->done_frame = f->frame;
        s->done_delta = f->delta_msg;
        s->done_delta_len = f->delta_len;
        f->delta_msg = NULL;
    }
    s_frame_free(f);
    if (write_err) {
        s_end_job(s, j, SCHED_JOB_FAILED, write_err);
        return;
    }
    j->frames_done++;
    j->written[f_frame - j->first] = 1;
    j->last_error = error;
    s_changed(s, j->id, j);
    if (j->frames_done == j->nframes) s_end_job(s, j, SCHED_JOB_DONE, NULL);
}

int sched_frame_skip(sched_t *s, uint64_t job, int frame, double now)
{
    s->clock = now;
    sched_job_t *j = s_wanting(s, job, frame);
    if (!j) return -1;
    /* The file is this job's frame already: it counts as written, for STATUS and the store. */
    j->written[frame - j->first] = 1;
    j->next_frame++;
    s_skip_written(j);
    j->last_frame = frame;
    j->frames_done++;
    s_changed(s, j->id, j);
    if (j->frames_done == j->nframes) s_end_job(s, j, SCHED_JOB_DONE, NULL);
    return 0;
}

void sched_clock(sched_t *s, double now)
{
    s->clock = now;
}

void sched_job_info(const sched_t *s, const sched_job_t *j, double now, proto_job_info_t *info)
{
    memset(info, 0, sizeof *info);
    info->first = j->first;
    info->last = j->last;
    info->scene = j->scene.name;
    info->submitted = j->t_submit;
    /* A job paused or requeued after it started still shows when it did. */
    info->started = j->t_start;
    info->ended = j->state >= SCHED_JOB_DONE ? j->t_end : 0;
    info->paused_s = s_paused_seconds(j, j->state >= SCHED_JOB_DONE ? j->t_end : now);
    info->nafter = (uint32_t)j->nparents;
    memcpy(info->after, j->parents, j->nparents * sizeof *j->parents);
    info->id = j->id;
    info->state = (int32_t)j->state;
    info->frame = j->last_frame;
    info->frames_done = j->frames_done;
    info->frames_total = j->nframes;
    info->priority = j->priority;
    info->message = j->message;
    info->output = j->output;
    info->eta = -1;
    info->paused = (uint32_t)j->paused;
    info->error = j->last_error;
    if (!s_is_running(s, j)) {
        if (j->state == SCHED_JOB_DONE) info->eta = 0;
        return;
    }
    const sched_frame_t *oldest = NULL;
    /* The rate is that of the time it ran: the seconds it was paused, or waited in the queue
     * after it had started, are no part of it. */
    double elapsed = now - j->t_start - info->paused_s - j->waited_s, done = j->frames_done;
    for (int i = 0; i < s->nframes; i++) {
        const sched_frame_t *f = s->frames[i];
        if (f->job != j->id) continue;
        if (!oldest) oldest = f;
        info->tiles_inflight += (uint32_t)f->tiles_assigned;
        /* Progress in frames, counting the finished tiles of the frames in flight, so that a
         * job has an ETA during its first frame; its rate so far is applied to the rest. */
        done += (double)f->tiles_done / f->ntiles;
    }
    if (oldest) {
        info->frame = oldest->frame;
        info->tiles_done = (uint32_t)oldest->tiles_done;
        info->tiles_total = (uint32_t)oldest->ntiles;
    }
    for (size_t i = 0; i < s->nworkers; i++) info->workers += s_held(s, s->workers[i], j->id) > 0;
    if (s->nworkers == 0) {
        info->eta = PROTO_ETA_NO_WORKERS;   /* nobody renders: the rate so far says nothing */
        return;
    }
    if (done > 0 && elapsed > 0) info->eta = elapsed / done * (info->frames_total - done);
}

size_t sched_jobs(const sched_t *s, sched_job_t ***jobs)
{
    *jobs = s->jobs;
    return s->njobs;
}

proto_worker_info_t *sched_worker_infos(const sched_t *s, double now, uint32_t *count)
{
    size_t n = s->nworkers + (size_t)s->nlost;
    proto_worker_info_t *v = xcalloc(n ? n : 1, sizeof *v);
    for (size_t i = 0; i < n; i++) {
        int lost = i >= s->nworkers;
        const sched_worker_t *w = lost ? s->lost[i - s->nworkers] : s->workers[i];
        v[i].name = w->name;
        v[i].pid = w->pid;
        v[i].cores = w->cores;
        v[i].threads = w->threads;
        v[i].state = lost ? PROTO_WORKER_LOST
                     : w->inflight > 0 ? PROTO_WORKER_BUSY : PROTO_WORKER_IDLE;
        v[i].tiles_done = w->tiles_done;
        v[i].tiles_inflight = (uint32_t)w->inflight;
        v[i].last_seen = now > w->last_seen ? now - w->last_seen : 0;
        v[i].failures = w->failures;
        v[i].host = w->host;
        memcpy(v[i].load, w->load, sizeof v[i].load);
        v[i].mem_free = w->mem_free;
        v[i].mem_total = w->mem_total;
    }
    *count = (uint32_t)n;
    return v;
}

size_t sched_workers(const sched_t *s, sched_worker_t ***workers)
{
    *workers = s->workers;
    return s->nworkers;
}

double sched_frame_error(const sched_frame_t *f)
{
    double n = 3.0 * (double)f->width * (double)f->height;
    return n > 0 ? sqrt(errsum_value(f->tally.err2) / n) : 0;
}

sched_tally_t sched_tally_of(const proto_result_t *r)
{
    sched_tally_t t = {r->err2, r->samples, r->capped, r->rounds,
                       (r->flags & PROTO_RESULT_FLOOR) != 0};
    return t;
}
