/* anim.c: the frame clock over the dynamics (history samples land on frame times). */
#include "master/anim.h"
#include "common/args.h"
#include "common/pset_io.h"
#include "common/log.h"
#include "common/xalloc.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* gas.source = files: one frame's file as read, kept while it can still be a step of a later
 * frame's history (or, with anim_keep_files, while the budget allows), so that a job in frame
 * order reads each file once. */
typedef struct {
    int frame;
    pset_t ps;
} s_cached;

struct anim {
    scene_t s;
    dyn_t *d;
    int next;           /* next frame whose time has not been recorded yet */
    par_t *par;         /* borrowed */
    int (*stop)(void *);
    void *stop_ctx;
    s_cached **cache;   /* the files held, in the order read (each its own allocation, so
                         * that a set stays where it is while others come and go) */
    size_t ncache, capcache;
    size_t keep_budget; /* anim_keep_files: bytes of sets that may stay beyond the history */
    int noid;           /* without ids: 0 not yet met, 1 assembled by row order, 2 alone (the
                         * last frame's way, said again whenever a frame goes the other) */
    int noid_frame;     /* the last frame that decided it: a second pass (stf render's check,
                         * then its render) says nothing again */
};

double anim_frame_time(const scene_t *s, int frame)
{
    return s->start_time + (frame - 1) / s->fps;
}

/* The first frame whose time is >= 0: the simulation starts empty at t = 0. */
static int s_first_frame(const scene_t *s)
{
    int f = (int)ceil(1.0 - s->start_time * s->fps);
    while (anim_frame_time(s, f) < 0) f++;
    while (anim_frame_time(s, f - 1) >= 0) f--;
    return f;
}

anim_t *anim_new(const scene_t *s)
{
    anim_t *a = xcalloc(1, sizeof *a);
    a->s = *s;
    a->next = s_first_frame(s);
    return a;
}

void anim_free(anim_t *a)
{
    if (!a) return;
    for (size_t i = 0; i < a->ncache; i++) {
        pset_free(&a->cache[i]->ps);
        free(a->cache[i]);
    }
    free(a->cache);
    dyn_free(a->d);
    free(a);
}

void anim_set_par(anim_t *a, par_t *par)
{
    a->par = par;
    if (a->d) dyn_set_par(a->d, par);
}

void anim_keep_files(anim_t *a, size_t budget)
{
    a->keep_budget = budget;
}

void anim_set_stop(anim_t *a, int (*stop)(void *ctx), void *ctx)
{
    a->stop = stop;
    a->stop_ctx = ctx;
}

/* Frame's file: gas.particles formatted with it. Returns 0, or -1 with a message. */
static int s_frame_path(const scene_t *s, int frame, char *path, size_t pathlen, char *err,
                        size_t errlen)
{
    if (args_format_frame(s->particles, frame, path, pathlen)) {
        snprintf(err, errlen, "frame %d: gas.particles path too long", frame);
        return -1;
    }
    return 0;
}

int anim_frame_file_check(const scene_t *s, int frame, char *err, size_t errlen)
{
    char path[SCENE_MAX_PATH + 32];
    if (s_frame_path(s, frame, path, sizeof path, err, errlen)) return -1;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    int rc = fstat(fd, &st);
    int e = errno;
    close(fd);
    if (rc) snprintf(err, errlen, "%s: cannot open: %s", path, strerror(e));
    else if (!S_ISREG(st.st_mode)) snprintf(err, errlen, "%s: not a regular file", path);
    return rc || !S_ISREG(st.st_mode) ? -1 : 0;
}

int anim_read_file(const scene_t *s, int frame, pset_t *ps, char *err, size_t errlen)
{
    char path[SCENE_MAX_PATH + 32];
    if (s_frame_path(s, frame, path, sizeof path, err, errlen)) return -1;
    if (pset_io_read(path, s->history, ps, err, errlen)) return -1;
    /* A file of one step is a cache frame: its step is at the frame's time, whatever t (if
     * any: VDB points have none) the file gives. */
    if (ps->nsteps <= 1) {
        float t = (float)anim_frame_time(s, frame);
        for (size_t i = 0; i < ps->n; i++) ps->t[i] = t;
        ps->step_t[0] = t;
        ps->nsteps = 1;
    }
    ps->tc = anim_frame_time(s, frame);
    ps->step_dt = 1.0 / s->fps;
    return 0;
}

static size_t s_set_bytes(const pset_t *ps)
{
    return ps->n * (4 * sizeof(float) + sizeof(uint32_t));
}

/* Makes room for one more file while frame is made: drops the files that neither frame nor a
 * later one can use (older than frame's history window, or after frame: a restarted order),
 * unless all of them, with one more set the size of the newest, fit the keep budget. */
static void s_cache_trim(anim_t *a, int frame)
{
    size_t bytes = 0, newest = 0;
    for (size_t i = 0; i < a->ncache; i++) bytes += s_set_bytes(&a->cache[i]->ps);
    if (a->ncache) newest = s_set_bytes(&a->cache[a->ncache - 1]->ps);
    if (a->keep_budget && bytes + newest <= a->keep_budget) return;
    size_t k = 0;
    for (size_t i = 0; i < a->ncache; i++) {
        s_cached *c = a->cache[i];
        if (c->frame > frame - a->s.history && c->frame <= frame) {
            a->cache[k++] = c;
        } else {
            pset_free(&c->ps);
            free(c);
        }
    }
    a->ncache = k;
}

/* File g's set through the cache while frame is made (g is frame or one of its history's
 * frames): read once while it stays within the history window of the frames asked for, or
 * within anim_keep_files' budget. Returns the set (owned by the cache, and where it is until
 * a later frame), or NULL with a message; with if_exists, NULL with *missing = 1 and no message
 * when the file does not exist. */
static const pset_t *s_cached_file(anim_t *a, int frame, int g, int if_exists, int *missing,
                                   char *err, size_t errlen)
{
    *missing = 0;
    for (size_t i = 0; i < a->ncache; i++)
        if (a->cache[i]->frame == g) return &a->cache[i]->ps;
    char path[SCENE_MAX_PATH + 32];
    if (if_exists && (args_format_frame(a->s.particles, g, path, sizeof path) || access(path, F_OK))) {
        *missing = 1;
        return NULL;
    }
    s_cache_trim(a, frame);
    s_cached *c = xcalloc(1, sizeof *c);
    c->frame = g;
    pset_init(&c->ps);
    if (anim_read_file(&a->s, g, &c->ps, err, errlen)) {
        pset_free(&c->ps);
        free(c);
        return NULL;
    }
    if (a->ncache == a->capcache) {
        a->capcache = a->capcache ? 2 * a->capcache : PSET_MAX_STEPS;
        a->cache = xrealloc(a->cache, a->capcache * sizeof *a->cache);
    }
    a->cache[a->ncache++] = c;
    return &c->ps;
}

/* gas.source = files. A frame whose file holds several steps is its own history. A file of
 * one step (a Blender, Houdini or VDB cache) gets the previous frames' files as its older steps,
 * up to gas.history of them, back to the first frame whose time is negative or whose file does
 * not exist: each step holds the particles that existed at its frame, as our dynamics keep
 * them, so a particle keeps exactly the steps its id appears in. tc and step_dt are as
 * dyn_export gives them for the same frame, so that a set written by stf particles (whole or
 * one step a file) and read back renders bit for bit as the original. */
static int s_frame_from_file(anim_t *a, int frame, pset_t *ps, char *err, size_t errlen)
{
    const pset_t *step[PSET_MAX_STEPS];
    int n = 0, counts_match = 1, ids = 1, missing;
    if (!(step[n++] = s_cached_file(a, frame, frame, 0, &missing, err, errlen))) return -1;
    /* A step without rows (an empty file, or a header alone) says nothing about ids. */
    ids = step[0]->has_id || step[0]->n == 0;
    if (step[0]->nsteps == 1) {
        for (int g = frame - 1; n < a->s.history && anim_frame_time(&a->s, g) >= 0; g--) {
            const pset_t *p = s_cached_file(a, frame, g, 1, &missing, err, errlen);
            if (missing) break;
            if (!p) return -1;
            if (p->nsteps != 1) {
                char path[SCENE_MAX_PATH + 32];
                if (args_format_frame(a->s.particles, g, path, sizeof path))
                    snprintf(path, sizeof path, "%s (frame %d)", a->s.particles, g);
                snprintf(err, errlen, "%s: %d time steps, but frame %d's file has one: a cache "
                         "holds one step in every file or whole histories in every file",
                         path, p->nsteps, frame);
                return -1;
            }
            ids = ids && (p->has_id || p->n == 0);
            counts_match = counts_match && p->n == step[0]->n;
            step[n++] = p;
        }
    }
    if (n > 1 && !ids) {
        /* Without ids nothing says which row of one frame is which row of the next. The way
         * is decided per frame, so it is said at the first such frame and again at each frame
         * that goes the other way, not once for a job whose frames differ. */
        int way = counts_match ? 1 : 2;
        if (!a->noid || frame > a->noid_frame) {
            if (way != a->noid)
                log_warn("%s: frame %d: no particle ids: %s", a->s.particles, frame,
                         counts_match ? "the history is assembled by row order, as its frames "
                                        "have the same count"
                                      : "its frames' counts differ, so it renders alone "
                                        "(gas.history = 1); give every row an id");
            a->noid = way;
            a->noid_frame = frame;
        }
        if (!counts_match) n = 1;
    }
    pset_clear(ps);
    size_t total = 0;
    for (int j = 0; j < n; j++) total += step[j]->n;
    pset_reserve(ps, total);
    if (step[0]->nsteps > 1) {
        for (size_t i = 0; i < step[0]->n; i++)
            pset_push(ps, step[0]->id[i], step[0]->x[i], step[0]->y[i], step[0]->z[i], step[0]->t[i]);
        memcpy(ps->step_t, step[0]->step_t, sizeof ps->step_t);
        n = step[0]->nsteps;
    } else {
        for (int j = 0; j < n; j++) {
            float t = (float)anim_frame_time(&a->s, frame - j);
            ps->step_t[j] = t;
            for (size_t i = 0; i < step[j]->n; i++)
                pset_push(ps, step[j]->id[i], step[j]->x[i], step[j]->y[i], step[j]->z[i], t);
        }
    }
    ps->nsteps = n;
    ps->has_id = step[0]->nsteps > 1 ? step[0]->has_id : ids;
    ps->tc = anim_frame_time(&a->s, frame);
    ps->step_dt = n >= 2 ? ps->tc - anim_frame_time(&a->s, frame - 1) : 1.0 / a->s.fps;
    return 0;
}

int anim_frame(anim_t *a, int frame, pset_t *ps, char *err, size_t errlen)
{
    if (anim_frame_time(&a->s, frame) < 0) {
        snprintf(err, errlen, "frame %d is before the simulation starts (anim.start_time)", frame);
        return -1;
    }
    if (a->s.source == SCENE_SOURCE_FILES) return s_frame_from_file(a, frame, ps, err, errlen);
    if (a->d && frame < a->next - 1) {
        dyn_free(a->d);
        a->d = NULL;
    }
    if (!a->d) {
        a->d = dyn_new(&a->s, err, errlen);
        if (!a->d) return -1;
        dyn_set_par(a->d, a->par);
        a->next = s_first_frame(&a->s);
    }
    while (a->next <= frame) {
        if (a->stop && a->stop(a->stop_ctx)) return ANIM_STOPPED;
        double t1 = anim_frame_time(&a->s, a->next);
        /* A long interval (a very low anim.fps, a long pre-roll) goes in pieces of
         * ANIM_PIECE_STEPS integrator steps, each a stop point: one dyn call would emit every
         * particle the interval bears before any dies, and could not be cancelled. The
         * pieces' ends are a function of the scene alone (the interval's start plus whole
         * pieces), so every process that makes the frame takes the same steps; an interval
         * within one piece, every interval of an ordinary scene, is one call as before. */
        const double piece = ANIM_PIECE_STEPS * a->s.dt;
        for (double t = dyn_time(a->d); t1 - t > piece;) {
            t += piece;
            dyn_skip_to(a->d, t);
            if (a->stop && a->stop(a->stop_ctx)) return ANIM_STOPPED;
        }
        /* Only the frame's last gas.history samples are exported, so the steps before them
         * (the pre-roll from the simulation's start) record none. */
        if (a->next > frame - a->s.history)
            dyn_advance_to(a->d, t1);
        else
            dyn_skip_to(a->d, t1);
        a->next++;
    }
    dyn_export(a->d, ps);
    return 0;
}
