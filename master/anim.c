/* anim.c: the frame clock over the dynamics (history samples land on frame times). */
#include "master/anim.h"
#include "common/args.h"
#include "common/pset_io.h"
#include "common/xalloc.h"
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

struct anim {
    scene_t s;
    dyn_t *d;
    int next;           /* next frame whose time has not been recorded yet */
    par_t *par;         /* borrowed */
    int (*stop)(void *);
    void *stop_ctx;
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
    dyn_free(a->d);
    free(a);
}

void anim_set_par(anim_t *a, par_t *par)
{
    a->par = par;
    if (a->d) dyn_set_par(a->d, par);
}

void anim_set_stop(anim_t *a, int (*stop)(void *ctx), void *ctx)
{
    a->stop = stop;
    a->stop_ctx = ctx;
}

/* gas.source = files: tc and step_dt as dyn_export gives them for the same frame, so that a
 * set written by stf particles and read back renders bit for bit as the original. */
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

static int s_frame_from_file(const anim_t *a, int frame, pset_t *ps, char *err, size_t errlen)
{
    char path[SCENE_MAX_PATH + 32];
    if (s_frame_path(&a->s, frame, path, sizeof path, err, errlen)) return -1;
    if (pset_io_read(path, a->s.history, ps, err, errlen)) return -1;
    ps->tc = anim_frame_time(&a->s, frame);
    ps->step_dt = ps->nsteps >= 2 ? ps->tc - anim_frame_time(&a->s, frame - 1) : 1.0 / a->s.fps;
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
        dyn_advance_to(a->d, anim_frame_time(&a->s, a->next));
        a->next++;
    }
    dyn_export(a->d, ps);
    return 0;
}
