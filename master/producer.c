/* producer.c: the dynamics thread. It runs anim_frame for the running job's frames in
 * increasing order on one anim_t (so frames match bin/stf render bit for bit) and encodes each
 * FRAME once, and its FRAME_DELTA on the frame before when that is shorter, staying at most
 * PRODUCER_AHEAD ready frames ahead of the main loop. */
#include "master/producer.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"
#include "common/par.h"
#include "master/anim.h"
#include "protocol/proto.h"
#include "common/thread.h"
#include "common/wake.h"
#include "common/xalloc.h"

typedef struct {
    int frame;
    unsigned char *msg;     /* NULL: failed, err says why */
    size_t len;
    unsigned char *delta;   /* FRAME_DELTA on frame - 1, or NULL */
    size_t delta_len;
    char err[1200];
} s_item;

struct producer {
    pthread_t thread;
    pthread_mutex_t mu;
    pthread_cond_t cv;
    /* quit and gen are written under mu but read without it by s_stop, mid-dynamics. */
    atomic_int quit;
    uint64_t job;           /* 0 = idle */
    atomic_uint_fast64_t gen; /* bumped by every producer_start, so stale work is discarded */
    scene_t scene;
    int next, last;
    int failed;             /* a frame failed: produce nothing more for this job */
    s_item queue[PRODUCER_AHEAD];
    int nq;
    wake_t wake;            /* wakes the main loop's poll when a frame is ready */
    par_t *par;             /* the dynamics' threads: every CPU the master may use */
};

/* Wakes the main loop's poll; a failed wake costs only latency: the main loop also takes ready
 * frames on every turn, at least twice a heartbeat interval. */
static void s_wake(producer_t *p)
{
    wake_signal(&p->wake, "dynamics thread");
}

static void s_clear_queue(producer_t *p)
{
    for (int i = 0; i < p->nq; i++) {
        free(p->queue[i].msg);
        free(p->queue[i].delta);
    }
    p->nq = 0;
}

typedef struct {
    producer_t *p;
    uint64_t gen;           /* the generation the dynamics run for */
} s_stop_ctx;

/* Stops the dynamics as soon as their work is stale (cancel, another job) or the master quits,
 * rather than after a frame that may lie hours of simulation away. */
static int s_stop(void *arg)
{
    const s_stop_ctx *c = arg;
    return atomic_load(&c->p->quit) || atomic_load(&c->p->gen) != c->gen;
}

/* Adds to it the FRAME_DELTA of m on the set of frame m->frame - 1 (prev, or NULL when there is
 * none), when one can say it in fewer bytes than the FRAME. A set that no delta can tell (a
 * file source whose old steps changed) just has none: the FRAME goes to everyone. */
static void s_delta(s_item *it, const proto_frame_t *m, const pset_t *prev)
{
    if (!prev) return;
    proto_frame_t base = {m->job, m->frame - 1, prev};
    proto_buf_t b;
    proto_buf_init(&b);
    if (proto_encode_frame_delta(&b, m, &base) == 0 && b.len < it->len) {
        it->delta = b.data;
        it->delta_len = b.len;
        return;
    }
    proto_buf_free(&b);
}

static void *s_run(void *arg)
{
    producer_t *p = arg;
    anim_t *an = NULL;
    uint64_t my_gen = 0;
    s_stop_ctx stop = {p, 0};
    /* This frame's set and the one before (prev_frame of the same generation, or none), which
     * its FRAME_DELTA builds on. */
    pset_t sets[2], *ps = &sets[0], *prev = &sets[1];
    int prev_frame = 0, have_prev = 0;
    pset_init(&sets[0]);
    pset_init(&sets[1]);
    pthread_mutex_lock(&p->mu);
    while (!p->quit) {
        if (!p->job || p->failed || p->nq >= PRODUCER_AHEAD || p->next > p->last) {
            pthread_cond_wait(&p->cv, &p->mu);
            continue;
        }
        uint64_t gen = p->gen, job = p->job;
        int frame = p->next;
        scene_t scene = p->scene;
        pthread_mutex_unlock(&p->mu);

        if (gen != my_gen) {
            /* One anim_t per job, as bin/stf render uses one for its whole frame range. */
            anim_free(an);
            an = anim_new(&scene);
            anim_set_par(an, p->par);
            my_gen = gen;
            stop.gen = gen;
            anim_set_stop(an, s_stop, &stop);
            have_prev = 0;
            /* What tests wait for (tests/e2e_farm.sh) before they cancel mid-dynamics. */
            log_debug("job %llu: dynamics running, toward frame %d", (unsigned long long)job,
                      frame);
        }
        s_item it = {frame, NULL, 0, NULL, 0, ""};
        int arc = anim_frame(an, frame, ps, it.err, sizeof it.err);
        if (arc == ANIM_STOPPED) {
            pthread_mutex_lock(&p->mu);
            continue;           /* the loop sees the new job or quit */
        }
        if (arc == 0) {
            proto_frame_t m = {job, frame, ps};
            proto_buf_t b;
            proto_buf_init(&b);
            int rc = proto_encode_frame(&b, &m);
            if (rc) {
                snprintf(it.err, sizeof it.err, "frame %d: cannot encode FRAME: %s", frame,
                         proto_strerror(rc));
                proto_buf_free(&b);
            } else {
                it.msg = b.data;
                it.len = b.len;
                s_delta(&it, &m, have_prev && prev_frame == frame - 1 ? prev : NULL);
            }
            pset_t *t = prev;
            prev = ps;
            ps = t;
            prev_frame = frame;
            have_prev = 1;
        } else {
            have_prev = 0;
        }

        pthread_mutex_lock(&p->mu);
        if (p->gen == gen) {
            p->queue[p->nq++] = it;
            p->next++;
            if (!it.msg) p->failed = 1;
            s_wake(p);
        } else {
            free(it.msg);
            free(it.delta);
        }
    }
    pthread_mutex_unlock(&p->mu);
    pset_free(&sets[0]);
    pset_free(&sets[1]);
    anim_free(an);
    return NULL;
}

producer_t *producer_new(char *err, size_t errlen)
{
    producer_t *p = xcalloc(1, sizeof *p);
    if (wake_open(&p->wake, err, errlen)) {
        free(p);
        return NULL;
    }
    int cpus = par_cpus();
    if (!(p->par = par_new(cpus < PAR_MAX_THREADS ? cpus : PAR_MAX_THREADS, "dynamics", err, errlen)))
        goto fail;
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->cv, NULL);
    int rc = thread_start(&p->thread, s_run, p);
    if (rc) {
        snprintf(err, errlen, "pthread_create: %s", strerror(rc));
        pthread_mutex_destroy(&p->mu);
        pthread_cond_destroy(&p->cv);
        goto fail;
    }
    return p;
fail:
    par_free(p->par);
    wake_close(&p->wake);
    free(p);
    return NULL;
}

void producer_free(producer_t *p)
{
    if (!p) return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_signal(&p->cv);
    pthread_mutex_unlock(&p->mu);
    pthread_join(p->thread, NULL);
    s_clear_queue(p);
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->cv);
    wake_close(&p->wake);
    par_free(p->par);
    free(p);
}

int producer_fd(const producer_t *p)
{
    return wake_fd(&p->wake);
}

void producer_start(producer_t *p, uint64_t job, const scene_t *s, int first, int last)
{
    pthread_mutex_lock(&p->mu);
    s_clear_queue(p);
    wake_drain(&p->wake);
    p->gen++;
    p->job = job;
    if (s) p->scene = *s;
    p->next = first;
    p->last = last;
    p->failed = 0;
    pthread_cond_signal(&p->cv);
    pthread_mutex_unlock(&p->mu);
}

int producer_pop(producer_t *p, uint64_t *job, int *frame, unsigned char **msg, size_t *len,
                 unsigned char **delta, size_t *delta_len, char *err, size_t errlen)
{
    pthread_mutex_lock(&p->mu);
    int got = p->nq > 0;
    if (got) {
        s_item it = p->queue[0];
        memmove(&p->queue[0], &p->queue[1], (size_t)(p->nq - 1) * sizeof p->queue[0]);
        p->nq--;
        *job = p->job;
        *frame = it.frame;
        *msg = it.msg;
        *len = it.len;
        *delta = it.delta;
        *delta_len = it.delta_len;
        if (!it.msg) snprintf(err, errlen, "%s", it.err);
        pthread_cond_signal(&p->cv);
    }
    if (p->nq == 0) wake_drain(&p->wake);
    pthread_mutex_unlock(&p->mu);
    return got;
}
