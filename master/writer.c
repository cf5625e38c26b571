/* writer.c: the frame writer's thread and its two queues (handed over, written), both in
 * hand-over order under one mutex; a wake-up pipe tells the polling loop that a frame is
 * written. The thread also keeps the temporaries that failed writes could not remove, and
 * removes them as soon as their folder lets it. */
#include "master/writer.h"

#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/image.h"
#include "common/log.h"
#include "common/thread.h"
#include "common/wake.h"
#include "common/xalloc.h"
#include "master/output.h"

/* Folders of failed writes whose temporaries are still there: past that many, the oldest is
 * given up (logged), so that a folder that never lets go cannot hold descriptors without end. */
#define S_MAX_LEFT 64

/* A frame whose failed write left its temporary: the folder (a descriptor of its own) and the
 * frame's name there. */
typedef struct {
    int dirfd;
    char *name;
    char path[4096];        /* the frame, for messages */
} s_left;

struct writer {
    pthread_t th;
    pthread_mutex_t mu;
    pthread_cond_t cv;      /* a frame handed over (or quit) for the thread; a frame written */
    int quit;
    writer_item_t *todo, **todo_tail;   /* handed over, oldest first */
    writer_item_t *done, **done_tail;   /* written, not taken */
    int writing;            /* the thread holds one item out of both queues */
    size_t pending;         /* handed over and not taken */
    int sweep;              /* writer_sweep asked for the leftovers to be tried again */
    wake_t wake;
    s_left left[S_MAX_LEFT];    /* the thread's own: no lock */
    int nleft;
};

static void s_left_drop(writer_t *w, int i)
{
    close(w->left[i].dirfd);
    free(w->left[i].name);
    w->left[i] = w->left[--w->nleft];
}

/* Removes the temporaries of failed writes whose folders now let it; the others stay kept.
 * Only on the writer's thread (or once it stopped): no write of this process is under way. */
static void s_left_sweep(writer_t *w)
{
    for (int i = 0; i < w->nleft;) {
        char err[1024];
        int n = image_remove_temporaries_at(w->left[i].dirfd, w->left[i].name, err, sizeof err);
        if (n < 0) {
            i++;
            continue;
        }
        if (n > 0)
            log_info("%s: removed %d temporary file(s) a failed write had to leave", w->left[i].path, n);
        s_left_drop(w, i);
    }
}

/* After the write of it failed: removes what it left, or keeps it for s_left_sweep. */
static void s_left_keep(writer_t *w, const writer_item_t *it)
{
    char err[1024];
    if (it->dirfd < 0 || image_remove_temporaries_at(it->dirfd, it->name, err, sizeof err) >= 0)
        return;
    if (w->nleft == S_MAX_LEFT) {
        log_warn("%s: its temporary file stays: %d folders of failed writes are kept already",
                 w->left[0].path, S_MAX_LEFT);
        s_left_drop(w, 0);
    }
    int fd = fcntl(it->dirfd, F_DUPFD_CLOEXEC, 0);
    if (fd < 0) {
        log_warn("%s: its temporary file stays (%s), and cannot be kept for later", it->path, err);
        return;
    }
    s_left *l = &w->left[w->nleft++];
    l->dirfd = fd;
    l->name = xstrdup(it->name);
    snprintf(l->path, sizeof l->path, "%s", it->path);
}

static void *s_main(void *arg)
{
    writer_t *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (!w->quit && !w->todo && !(w->sweep && w->nleft)) pthread_cond_wait(&w->cv, &w->mu);
        if (w->sweep && w->nleft && !w->todo) {
            w->sweep = 0;
            pthread_mutex_unlock(&w->mu);
            s_left_sweep(w);
            pthread_mutex_lock(&w->mu);
            continue;
        }
        if (!w->todo) break;    /* quit, and nothing is left to write */
        writer_item_t *it = w->todo;
        w->todo = it->next;
        if (!w->todo) w->todo_tail = &w->todo;
        w->writing = 1;
        pthread_mutex_unlock(&w->mu);

        /* A retry of a frame finds its earlier attempt's temporary gone once the folder lets
         * it: the leftovers are tried before each write. */
        s_left_sweep(w);
        it->rc = output_write_frame(&it->scene, &it->f, it->seconds, it->dirfd, it->name, it->path,
                                    it->err, sizeof it->err);
        if (it->rc) s_left_keep(w, it);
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
    s_left_sweep(w);
    while (w->nleft) {
        log_warn("%s: its temporary file stays: the folder still refuses its removal",
                 w->left[0].path);
        s_left_drop(w, 0);
    }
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

void writer_sweep(writer_t *w)
{
    if (!w) return;
    pthread_mutex_lock(&w->mu);
    w->sweep = 1;
    pthread_cond_broadcast(&w->cv);
    pthread_mutex_unlock(&w->mu);
}

size_t writer_pending(writer_t *w)
{
    pthread_mutex_lock(&w->mu);
    size_t n = w->pending;
    pthread_mutex_unlock(&w->mu);
    return n;
}
