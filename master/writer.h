/* writer.h: the frame writer, a thread that writes stitched frames (OpenImageIO's encode, the
 * file's fsync, the rename and the directory's fsync) in the order they are handed over, so
 * that the loop that hands them over goes on serving tiles meanwhile: bin/stf-master's main
 * loop and bin/stf's job loop (master/local.c). */
#ifndef STF_WRITER_H
#define STF_WRITER_H
#include <stddef.h>
#include <stdint.h>
#include "common/scene.h"
#include "master/sched.h"

typedef struct writer writer_t;

/* One frame handed over, and once written, what came of it. */
typedef struct writer_item {
    struct writer_item *next;   /* the writer's queue */
    sched_frame_t f;        /* the frame's values; f.rgba and f.extra owned, no other pointer */
    scene_t scene;          /* its job's scene, for the file's metadata */
    double seconds;         /* the render time written into the metadata */
    int dirfd;              /* owned (closed once written), or -1: written by path */
    char path[4096];        /* the file, for messages; by path when dirfd < 0 */
    char *name;             /* owned: the file's name in dirfd, or NULL */
    uint64_t tag;           /* the caller's, e.g. which run of its job the frame belongs to */
    int tries;              /* the caller's: attempts made before this one */
    int rc;                 /* once written: 0, or -1 with err */
    char err[1024];
} writer_item_t;

/* Starts the thread. Returns NULL with a one-line message. */
writer_t *writer_new(char *err, size_t errlen);

/* Writes what was handed over, stops the thread and frees the items not taken. NULL-safe. */
void writer_free(writer_t *w);

/* A file descriptor that becomes readable when a frame is written (for zmq_poll); call
 * writer_take until it returns NULL, which also clears it. */
int writer_fd(const writer_t *w);

/* Hands frame done over, taking its pixels and extra channels (done->rgba and done->extra are
 * NULL afterwards) and dirfd (closed once written; -1 to write by path). s is copied; path is
 * the file (name, when dirfd >= 0, its last component within it, as outroot_open_parent gives
 * it). tag and tries come back with the item. */
void writer_put(writer_t *w, const scene_t *s, sched_frame_t *done, double seconds, int dirfd,
                const char *name, const char *path, uint64_t tag, int tries);

/* The oldest written frame not taken yet, or NULL when none is (with wait, waits while frames
 * handed over are not written yet, so NULL then means none is left). The caller owns it:
 * writer_item_free. */
writer_item_t *writer_take(writer_t *w, int wait);

/* Tries again, on the writer's thread (before its next write, or at once when it has none), to
 * remove the temporaries that failed writes had to leave (a folder that refused their removal); each
 * write does so first too, and writer_free last. Call it when a job ends. NULL-safe. */
void writer_sweep(writer_t *w);

/* Frames handed over and not taken yet. */
size_t writer_pending(writer_t *w);

/* Frees it, its pixels included. NULL-safe. */
void writer_item_free(writer_item_t *it);

#endif
