/* writer.c: the frame writer's thread and its two queues (handed over, written), both in
 * hand-over order under one mutex; a wake-up pipe tells the polling loop that a frame is
 * written. */
#include "master/writer.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/thread.h"
#include "common/wake.h"
#include "common/xalloc.h"
#include "master/output.h"

struct writer {
    pthread_t th;
    pthread_mutex_t mu;
    pthread_cond_t cv;      /* a frame handed over (or quit) for the thread; a frame written */
    int quit;
    writer_item_t *todo, **todo_tail;   /* handed over, oldest first */
    writer_item_t *done, **done_tail;   /* written, not taken */
    int writing;            /* the thread holds one item out of both queues */
    size_t pending;         /* handed over and not taken */
    wake_t wake;
};

static void *s_main(void *arg)
{
    writer_t *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (!w->quit && !w->todo) pthread_cond_wait(&w->cv, &w->mu);
        if (!w->todo) break;    /* quit, and nothing is left to write */
        writer_item_t *it = w->todo;
        w->todo = it->next;
        if (!w->todo) w->todo_tail = &w->todo;
        w->writing = 1;
        pthread_mutex_unlock(&w->mu);

        it->rc = output_write_frame(&it->scene, &it->f, it->seconds, it->dirfd, it->name, it->path,
                                    it->err, sizeof it->err);
        if (it->dirfd >= 0) close(it->dirfd);
        it->dirfd = -1;

        pthread_mutex_lock(&w->mu);
        it->next = NULL;
        *w->done_tail = it;
        w->done_tail = &it->next;
        w->writing = 0;
        pthread_cond_broadcast(&w->cv);
        wake_signal(&w->wake, "frame writer");
    }
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

writer_t *writer_new(char *err, size_t errlen)
{
    writer_t *w = xcalloc(1, sizeof *w);
    w->todo_tail = &w->todo;
    w->done_tail = &w->done;
    wake_init(&w->wake);
    if (wake_open(&w->wake, err, errlen)) {
        free(w);
        return NULL;
    }
    if (pthread_mutex_init(&w->mu, NULL)) {
        snprintf(err, errlen, "cannot create the frame writer's mutex");
        goto no_mutex;
    }
    if (pthread_cond_init(&w->cv, NULL)) {
        snprintf(err, errlen, "cannot create the frame writer's condition variable");
        goto no_cond;
    }
    int rc = thread_start(&w->th, s_main, w);
    if (rc == 0) return w;
    snprintf(err, errlen, "cannot start the frame writer: %s", strerror(rc));
    pthread_cond_destroy(&w->cv);
no_cond:
    pthread_mutex_destroy(&w->mu);
no_mutex:
    wake_close(&w->wake);
    free(w);
    return NULL;
}

void writer_item_free(writer_item_t *it)
{
    if (!it) return;
    if (it->dirfd >= 0) close(it->dirfd);
    free(it->f.rgba);
    free(it->f.extra);
    free(it->name);
    free(it);
}

void writer_free(writer_t *w)
{
    if (!w) return;
    pthread_mutex_lock(&w->mu);
    w->quit = 1;
    pthread_cond_broadcast(&w->cv);
    pthread_mutex_unlock(&w->mu);
    pthread_join(w->th, NULL);
    while (w->done) {
        writer_item_t *it = w->done;
        w->done = it->next;
        writer_item_free(it);
    }
    pthread_cond_destroy(&w->cv);
    pthread_mutex_destroy(&w->mu);
    wake_close(&w->wake);
    free(w);
}

int writer_fd(const writer_t *w)
{
    return wake_fd(&w->wake);
}

void writer_put(writer_t *w, const scene_t *s, sched_frame_t *done, double seconds, int dirfd,
                const char *name, const char *path, uint64_t tag, int tries)
{
    writer_item_t *it = xcalloc(1, sizeof *it);
    /* The frame's values, which output_write_frame reads; its other pointers go with the frame
     * at sched_frame_finish, but the pixels and the extra channels, which are taken. */
    it->f = *done;
    it->f.tiles = NULL;
    it->f.msg = NULL;
    it->f.msg_len = 0;
    it->f.delta_msg = NULL;
    it->f.delta_len = 0;
    memset(&it->f.sent, 0, sizeof it->f.sent);
    done->rgba = NULL;
    done->extra = NULL;
    it->scene = *s;
    it->seconds = seconds;
    it->dirfd = dirfd;
    snprintf(it->path, sizeof it->path, "%s", path);
    it->name = name ? xstrdup(name) : NULL;
    it->tag = tag;
    it->tries = tries;
    pthread_mutex_lock(&w->mu);
    *w->todo_tail = it;
    w->todo_tail = &it->next;
    w->pending++;
    pthread_cond_broadcast(&w->cv);
    pthread_mutex_unlock(&w->mu);
}

writer_item_t *writer_take(writer_t *w, int wait)
{
    pthread_mutex_lock(&w->mu);
    while (wait && !w->done && (w->todo || w->writing)) pthread_cond_wait(&w->cv, &w->mu);
    writer_item_t *it = w->done;
    if (it) {
        w->done = it->next;
        if (!w->done) w->done_tail = &w->done;
        it->next = NULL;
        w->pending--;
    } else {
        wake_drain(&w->wake);
    }
    pthread_mutex_unlock(&w->mu);
    return it;
}

size_t writer_pending(writer_t *w)
{
    pthread_mutex_lock(&w->mu);
    size_t n = w->pending;
    pthread_mutex_unlock(&w->mu);
    return n;
}
