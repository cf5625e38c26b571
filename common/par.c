/* par.c: the fork-join pool behind par_for: helpers sleep on a condition variable between runs
 * and take chunks from an atomic counter, as the render pool (worker/pool.c) takes row spans. */
#define _GNU_SOURCE /* sched_getaffinity, CPU_ALLOC */
#include "common/par.h"
#include "common/thread.h"
#include "common/xalloc.h"
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>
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

struct par {
    int n;
    int started;            /* helpers running */
    pthread_t *th;
    pthread_mutex_t mu;
    pthread_cond_t go;      /* a new run (or quit) for the helpers */
    pthread_cond_t done;    /* the last helper left the run */
    uint64_t run;           /* number of the current run */
    int quit;
    int busy;               /* helpers still in the current run */
    /* The current run, written under mu before `run` changes. */
    void (*fn)(void *ctx, size_t chunk);
    void *ctx;
    size_t nchunks;
    atomic_size_t next;     /* the next chunk to hand out */
};

static void s_work(par_t *p, void (*fn)(void *, size_t), void *ctx, size_t nchunks)
{
    for (;;) {
        size_t c = atomic_fetch_add_explicit(&p->next, 1, memory_order_relaxed);
        if (c >= nchunks) return;
        fn(ctx, c);
    }
}

static void *s_helper_main(void *arg)
{
    par_t *p = arg;
    uint64_t seen = 0;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (!p->quit && p->run == seen) pthread_cond_wait(&p->go, &p->mu);
        if (p->quit) break;
        seen = p->run;
        void (*fn)(void *, size_t) = p->fn;
        void *ctx = p->ctx;
        size_t nchunks = p->nchunks;
        pthread_mutex_unlock(&p->mu);
        s_work(p, fn, ctx, nchunks);
        pthread_mutex_lock(&p->mu);
        /* The mutex orders this thread's writes before the caller's return from par_for. */
        if (--p->busy == 0) pthread_cond_signal(&p->done);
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
        int rc = thread_start(&p->th[i], s_helper_main, p);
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
    free(p->th);
    free(p);
    return NULL;
}

void par_free(par_t *p)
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
    free(p->th);
    free(p);
}

int par_threads(const par_t *p)
{
    return p ? p->n : 1;
}

void par_for(par_t *p, size_t nchunks, void (*fn)(void *ctx, size_t chunk), void *ctx)
{
    if (!p || p->started == 0 || nchunks <= 1) {
        for (size_t c = 0; c < nchunks; c++) fn(ctx, c);
        return;
    }
    pthread_mutex_lock(&p->mu);
    p->fn = fn;
    p->ctx = ctx;
    p->nchunks = nchunks;
    atomic_store_explicit(&p->next, 0, memory_order_relaxed);
    p->busy = p->started;
    p->run++;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    s_work(p, fn, ctx, nchunks);
    pthread_mutex_lock(&p->mu);
    while (p->busy > 0) pthread_cond_wait(&p->done, &p->mu);
    pthread_mutex_unlock(&p->mu);
}
