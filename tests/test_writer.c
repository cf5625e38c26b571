/* test_writer.c: the frame writer (master/writer.c) on real files: frames handed over come back
 * written in the order they went in, each file holds its own pixels and frame number, the
 * caller's tag and tries come back, the frame it was taken from has no pixels left, and a write
 * that cannot succeed (a folder that does not exist) comes back as a failure with the path in
 * its message, the frames after it still written. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/image.h"
#include "common/passes.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include "master/writer.h"

#define S_W 7
#define S_H 5

static char s_dir[] = "/tmp/stf-writer-test.XXXXXX";

/* A stitched frame of scene s whose pixel values say its frame number (exact in half floats:
 * the default scene writes half EXRs). */
static sched_frame_t s_frame(const scene_t *s, int frame)
{
    sched_frame_t f;
    memset(&f, 0, sizeof f);
    f.job = 1;
    f.frame = frame;
    f.width = S_W;
    f.height = S_H;
    passes_layout(s, &f.layout);
    f.rgba = xmalloc(S_W * S_H * 4 * sizeof(float));
    for (int i = 0; i < S_W * S_H * 4; i++) f.rgba[i] = (float)frame + (float)(i % 8) * 0.125f;
    return f;
}

static void test_in_order(void **st)
{
    (void)st;
    scene_t s;
    scene_defaults(&s);
    s.width = S_W;
    s.height = S_H;
    char err[512];
    writer_t *w = writer_new(err, sizeof err);
    assert_non_null(w);
    assert_int_equal(writer_pending(w), 0);
    assert_null(writer_take(w, 1));   /* nothing handed over: no wait */
    char path[600];
    for (int frame = 1; frame <= 4; frame++) {
        sched_frame_t f = s_frame(&s, frame);
        int dirfd = -1;
        const char *name = NULL;
        if (frame == 2) {
            snprintf(path, sizeof path, "%s/missing/f_%d.exr", s_dir, frame);
        } else if (frame == 3) {   /* by handle */
            dirfd = open(s_dir, O_RDONLY | O_DIRECTORY);
            assert_true(dirfd >= 0);
            name = "f_3.exr";
            snprintf(path, sizeof path, "%s/%s", s_dir, name);
        } else {
            snprintf(path, sizeof path, "%s/f_%d.exr", s_dir, frame);
        }
        writer_put(w, &s, &f, 0.5, dirfd, name, path, 100 + (uint64_t)frame, frame);
        assert_null(f.rgba);
        assert_null(f.extra);
    }
    for (int frame = 1; frame <= 4; frame++) {
        writer_item_t *it = writer_take(w, 1);
        assert_non_null(it);
        assert_int_equal(it->f.frame, frame);
        assert_int_equal(it->tag, 100 + (uint64_t)frame);
        assert_int_equal(it->tries, frame);
        assert_int_equal(writer_pending(w), (size_t)(4 - frame));
        if (frame == 2) {
            assert_int_equal(it->rc, -1);
            assert_non_null(strstr(it->err, "missing/f_2.exr"));
        } else {
            assert_int_equal(it->rc, 0);
            snprintf(path, sizeof path, "%s/f_%d.exr", s_dir, frame);
            assert_string_equal(it->path, path);
            int rw, rh, fr;
            float *px = NULL;
            assert_int_equal(image_read(path, &rw, &rh, &px, err, sizeof err), 0);
            assert_int_equal(rw, S_W);
            assert_int_equal(rh, S_H);
            assert_memory_equal(px, it->f.rgba, S_W * S_H * 4 * sizeof(float));
            free(px);
            assert_int_equal(image_read_meta_int(path, "stf:frame", &fr, err, sizeof err), 0);
            assert_int_equal(fr, frame);
        }
        writer_item_free(it);
    }
    assert_null(writer_take(w, 1));
    writer_free(w);
}

/* Frames not taken when the writer stops are still written, then freed (the leak checker of
 * the sanitizer build sees to the second). */
static void test_free_writes_what_is_left(void **st)
{
    (void)st;
    scene_t s;
    scene_defaults(&s);
    s.width = S_W;
    s.height = S_H;
    char err[512], path[600];
    writer_t *w = writer_new(err, sizeof err);
    assert_non_null(w);
    sched_frame_t f = s_frame(&s, 9);
    snprintf(path, sizeof path, "%s/left_9.exr", s_dir);
    writer_put(w, &s, &f, 0.5, -1, NULL, path, 0, 0);
    writer_free(w);
    assert_int_equal(access(path, F_OK), 0);
}

int main(void)
{
    if (!mkdtemp(s_dir)) return 1;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_in_order),
        cmocka_unit_test(test_free_writes_what_is_left),
    };
    int rc = cmocka_run_group_tests(tests, NULL, NULL);
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    if (system(cmd) != 0) return 1;
    return rc;
}
