/* par.c: the one thread pool of a process's loops: helpers sleep on a condition variable
 * while no run has a unit left and otherwise take the next unit of the oldest such run, one
 * at a time under the pool's mutex (a unit is a row span or a chunk of particles, tens of
 * microseconds at least, so the lock costs nothing that shows). A run's slot is reused only
 * once par_wait has seen every unit of it done. */
#define _GNU_SOURCE /* sched_getaffinity, CPU_ALLOC */
#include "common/par.h"
#include "common/thread.h"
#include "common/xalloc.h"
#include <assert.h>
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int par_cpus(void)
{
    /* CPU_ALLOC, grown until the kernel's mask fits: a fixed cpu_set_t fails (EINVAL) on
     * machines with more than CPU_SETSIZE CPUs. */
    for (int ncpu = 1024; ncpu <= (1 << 20); ncpu *= 2) {
        cpu_set_t *set = CPU_ALLOC((size_t)ncpu);
        if (!set) return 1;
        size_t size = CPU_ALLOC_SIZE((size_t)ncpu);
        CPU_ZERO_S(size, set);
        if (sched_getaffinity(0, size, set) == 0) {
            int n = CPU_COUNT_S(size, set);
            CPU_FREE(set);
            return n < 1 ? 1 : n;
        }
        int e = errno;
        CPU_FREE(set);
        if (e != EINVAL) break;
    }
    return 1;
}

/* One run: units [0, n), handed out from next, counted back in done. */
typedef struct {
    void (*fn)(void *ctx, size_t unit, int thread);
    void (*fn_for)(void *ctx, size_t chunk);    /* par_for's, when fn is NULL */
    void *ctx;
    size_t n, next, done;
} s_run;

typedef struct {
    par_t *pool;
    int index;              /* 1 .. n - 1; the caller of par_wait is 0 */
} s_helper;

struct par {
    int n;
    int started;            /* helpers running */
    pthread_t *th;
    s_helper *helpers;
    pthread_mutex_t mu;
    pthread_cond_t go;      /* a new run (or quit) for the helpers */
    pthread_cond_t done;    /* a run's last unit is done */
    int quit;
    s_run runs[PAR_MAX_RUNS];   /* a ring, oldest at head */
    int head, nruns;
};

static void s_call(const s_run *r, size_t unit, int thread)
{
    if (r->fn) r->fn(r->ctx, unit, thread);
    else r->fn_for(r->ctx, unit);
}

/* Under mu: the oldest run with a unit left and that unit, or NULL. */
static s_run *s_take(par_t *p, size_t *unit)
{
    for (int k = 0; k < p->nruns; k++) {
        s_run *r = &p->runs[(p->head + k) % PAR_MAX_RUNS];
        if (r->next < r->n) {
            *unit = r->next++;
            return r;
        }
    }
    return NULL;
}

/* Under mu, which it drops while the unit runs. */
static void s_run_unit(par_t *p, s_run *r, size_t unit, int thread)
{
    pthread_mutex_unlock(&p->mu);
    s_call(r, unit, thread);
    pthread_mutex_lock(&p->mu);
    /* The mutex orders this unit's writes before the waiter's return from par_wait. */
    if (++r->done == r->n) pthread_cond_broadcast(&p->done);
}

static void *s_helper_main(void *arg)
{
    const s_helper *h = arg;
    par_t *p = h->pool;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        size_t unit;
        s_run *r;
        while (!p->quit && !(r = s_take(p, &unit))) pthread_cond_wait(&p->go, &p->mu);
        if (p->quit) break;
        s_run_unit(p, r, unit, h->index);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

par_t *par_new(int nthreads, const char *what, char *err, size_t errlen)
{
    if (nthreads < 1 || nthreads > PAR_MAX_THREADS) {
        snprintf(err, errlen, "%s: %d threads: expected 1..%d", what, nthreads, PAR_MAX_THREADS);
        return NULL;
    }
    par_t *p = xcalloc(1, sizeof *p);
    p->n = nthreads;
    p->th = xcalloc((size_t)nthreads, sizeof *p->th);
    p->helpers = xcalloc((size_t)nthreads, sizeof *p->helpers);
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
            snprintf(err, errlen, "%s: cannot start thread %d of %d: %s", what, i + 1, nthreads,
                     strerror(rc));
            par_free(p);
            return NULL;
        }
        p->started++;
    }
    return p;

no_sync:
    snprintf(err, errlen, "%s: cannot create the threads' mutex or condition variables", what);
    free(p->helpers);
    free(p->th);
    free(p);
    return NULL;
}

void par_free(par_t *p)
{
    if (!p) return;
    while (par_wait(p) == 0) continue;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    for (int i = 1; i <= p->started; i++) pthread_join(p->th[i], NULL);
    pthread_cond_destroy(&p->done);
    pthread_cond_destroy(&p->go);
    pthread_mutex_destroy(&p->mu);
    free(p->helpers);
    free(p->th);
    free(p);
}

int par_threads(const par_t *p)
{
    return p ? p->n : 1;
}

/* Queues a run (fn or fn_for); with no helper, runs it here and now. */
static void s_start(par_t *p, size_t n, void (*fn)(void *, size_t, int), void (*fn_for)(void *, size_t),
                    void *ctx)
{
    s_run r = {fn, fn_for, ctx, n, 0, 0};
    if (!p || p->started == 0) {
        for (size_t u = 0; u < n; u++) s_call(&r, u, 0);
        return;
    }
    pthread_mutex_lock(&p->mu);
    assert(p->nruns < PAR_MAX_RUNS);
    p->runs[(p->head + p->nruns) % PAR_MAX_RUNS] = r;
    p->nruns++;
    if (n) pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
}

void par_start(par_t *p, size_t nunits, void (*fn)(void *ctx, size_t unit, int thread), void *ctx)
{
    s_start(p, nunits, fn, NULL, ctx);
}

int par_wait(par_t *p)
{
    if (!p || p->started == 0) return -1;
    pthread_mutex_lock(&p->mu);
    if (p->nruns == 0) {
        pthread_mutex_unlock(&p->mu);
        return -1;
    }
    s_run *oldest = &p->runs[p->head];
    while (oldest->done < oldest->n) {
        size_t unit;
        s_run *r = s_take(p, &unit);
        if (r) s_run_unit(p, r, unit, 0);
        else pthread_cond_wait(&p->done, &p->mu);
    }
    p->head = (p->head + 1) % PAR_MAX_RUNS;
    p->nruns--;
    pthread_mutex_unlock(&p->mu);
    return 0;
}

int par_started(par_t *p)
{
    if (!p || p->started == 0) return 0;
    pthread_mutex_lock(&p->mu);
    int n = p->nruns;
    pthread_mutex_unlock(&p->mu);
    return n;
}

void par_for(par_t *p, size_t nchunks, void (*fn)(void *ctx, size_t chunk), void *ctx)
{
    if (!p || p->started == 0 || nchunks <= 1) {
        for (size_t c = 0; c < nchunks; c++) fn(ctx, c);
        return;
    }
    assert(par_started(p) == 0);
    s_start(p, nchunks, NULL, fn, ctx);
    par_wait(p);
}
