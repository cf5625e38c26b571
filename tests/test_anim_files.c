/* test_anim_files.c: gas.source = files with one step a file (Blender, Houdini and VDB caches):
 * the history anim_frame assembles from the previous frames' files equals the dynamics' own
 * 4D set bit for bit; it stops at a missing file; a job in frame order reads each file once;
 * anim_keep_files lets a check's reading serve the render; without ids it is assembled only
 * when the counts match; a file of several steps among
 * one-step files is refused by name. Also pset_keep_steps, which stf particles --steps uses. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "common/args.h"
#include "common/pset.h"
#include "common/pset_io.h"
#include "common/scene.h"
#include "master/anim.h"

static char s_dir[64];

static int s_setup(void **state)
{
    (void)state;
    strcpy(s_dir, "/tmp/test_anim_files.XXXXXX");
    return mkdtemp(s_dir) ? 0 : -1;
}

static int s_teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    return system(cmd);
}

/* The dynamics' scene, and the same scene reading dir/NAME_%04d.csv. */
static void s_scenes(scene_t *dyn, scene_t *files, const char *name, int history)
{
    scene_defaults(dyn);
    dyn->history = history;
    *files = *dyn;
    files->source = SCENE_SOURCE_FILES;
    snprintf(files->particles, sizeof files->particles, "%s/%s_%%04d.csv", s_dir, name);
}

static const char *s_frame_path(const scene_t *files, int frame)
{
    static char path[512];
    assert_int_equal(args_format_frame(files->particles, frame, path, sizeof path), 0);
    return path;
}

/* err is anim_frame's message for frame's file missing, naming it. */
static void s_assert_missing(const char *err, const scene_t *files, int frame)
{
    char want[600];
    snprintf(want, sizeof want, "%s: cannot open: No such file or directory", s_frame_path(files, frame));
    assert_string_equal(err, want);
}

/* Writes frames first..last of the dynamics as one step a file (stf particles --steps 1). */
static void s_write_steps(const scene_t *dyn, const scene_t *files, int first, int last)
{
    anim_t *a = anim_new(dyn);
    pset_t ps;
    pset_init(&ps);
    char err[256];
    for (int f = first; f <= last; f++) {
        assert_int_equal(anim_frame(a, f, &ps, err, sizeof err), 0);
        pset_keep_steps(&ps, 1);
        assert_int_equal(ps.nsteps, 1);
        assert_int_equal(pset_io_write(&ps, s_frame_path(files, f), err, sizeof err), 0);
    }
    pset_free(&ps);
    anim_free(a);
}

static void s_assert_same(const pset_t *a, const pset_t *b)
{
    assert_int_equal(a->n, b->n);
    assert_int_equal(a->nsteps, b->nsteps);
    assert_memory_equal(a->step_t, b->step_t, sizeof(float) * (size_t)a->nsteps);
    assert_memory_equal(a->x, b->x, sizeof(float) * a->n);
    assert_memory_equal(a->y, b->y, sizeof(float) * a->n);
    assert_memory_equal(a->z, b->z, sizeof(float) * a->n);
    assert_memory_equal(a->t, b->t, sizeof(float) * a->n);
    assert_memory_equal(a->id, b->id, sizeof(uint32_t) * a->n);
    assert_true(a->tc == b->tc);
    assert_true(a->step_dt == b->step_dt);
}

static void test_keep_steps(void **state)
{
    (void)state;
    pset_t ps;
    pset_init(&ps);
    float t[3] = {3, 2, 1};
    for (int j = 0; j < 3; j++) {
        ps.step_t[j] = t[j];
        for (int i = 0; i <= j; i++) pset_push(&ps, (uint32_t)i, (float)i, 0, 0, t[j]);
    }
    ps.nsteps = 3;
    pset_keep_steps(&ps, 5);
    assert_int_equal(ps.n, 6);
    pset_keep_steps(&ps, 2);
    assert_int_equal(ps.n, 3);
    assert_int_equal(ps.nsteps, 2);
    pset_keep_steps(&ps, 0);
    assert_int_equal(ps.n, 0);
    pset_free(&ps);
}

/* Frames 40..44 of one step each give frame 44 a history of 5 equal to the dynamics' set, and
 * the following frames too, reading only the newly needed file each time: a file removed once
 * read is not read again while it is in the window. A frame whose earlier files are missing
 * has the steps there are, as the dynamics at a shorter history. */
static void test_history_equals_dynamics(void **state)
{
    (void)state;
    scene_t dyn, files;
    s_scenes(&dyn, &files, "p", 5);
    s_write_steps(&dyn, &files, 38, 46);
    anim_t *ad = anim_new(&dyn), *af = anim_new(&files);
    pset_t a, b;
    pset_init(&a);
    pset_init(&b);
    char err[512];
    for (int f = 42; f <= 46; f++) {
        assert_int_equal(anim_frame(ad, f, &a, err, sizeof err), 0);
        assert_int_equal(anim_frame(af, f, &b, err, sizeof err), 0);
        assert_int_equal(b.nsteps, 5);
        s_assert_same(&a, &b);
        /* Frame f - 3 is in the cache: gone from disk, it is not needed again. */
        assert_int_equal(unlink(s_frame_path(&files, f - 3)), 0);
    }
    anim_free(af);
    anim_free(ad);

    /* Frames 39..43 are gone now: frame 46's history is 46..44, as the dynamics' at 3. */
    scene_t dyn3 = dyn;
    dyn3.history = 3;
    ad = anim_new(&dyn3);
    af = anim_new(&files);
    assert_int_equal(anim_frame(ad, 46, &a, err, sizeof err), 0);
    assert_int_equal(anim_frame(af, 46, &b, err, sizeof err), 0);
    assert_int_equal(b.nsteps, 3);
    s_assert_same(&a, &b);
    anim_free(af);
    anim_free(ad);

    /* The frame's own file missing is an error naming it. */
    af = anim_new(&files);
    assert_int_equal(anim_frame(af, 47, &b, err, sizeof err), -1);
    s_assert_missing(err, &files, 47);
    anim_free(af);
    pset_free(&a);
    pset_free(&b);
}

/* anim_keep_files: a check's pass over a job keeps the sets for the render's pass, so the render
 * needs none of the files again (they are deleted in between) and gives the dynamics' sets bit
 * for bit; a budget below the job's sets keeps only the history window, so the render's pass
 * needs the files again (and, without them, names the first one missing). */
static void test_keep_files(void **state)
{
    (void)state;
    scene_t dyn, files;
    s_scenes(&dyn, &files, "k", 4);
    s_write_steps(&dyn, &files, 20, 30);
    pset_t a, b;
    pset_init(&a);
    pset_init(&b);
    char err[512];
    /* The check, kept (a set here is a few kB), then every file gone. */
    anim_t *af = anim_new(&files);
    anim_keep_files(af, (size_t)64 << 20);
    for (int f = 24; f <= 30; f++) assert_int_equal(anim_frame(af, f, &b, err, sizeof err), 0);
    anim_t *small = anim_new(&files);
    anim_keep_files(small, 1);
    for (int f = 24; f <= 30; f++) assert_int_equal(anim_frame(small, f, &b, err, sizeof err), 0);
    for (int f = 20; f <= 30; f++) assert_int_equal(unlink(s_frame_path(&files, f)), 0);
    /* The render's pass, in frame order from the start again. */
    anim_t *ad = anim_new(&dyn);
    for (int f = 24; f <= 30; f++) {
        assert_int_equal(anim_frame(ad, f, &a, err, sizeof err), 0);
        assert_int_equal(anim_frame(af, f, &b, err, sizeof err), 0);
        assert_int_equal(b.nsteps, 4);
        s_assert_same(&a, &b);
    }
    /* The tiny budget kept frames 27..30 only: frame 24 reads its file again, which is gone. */
    assert_int_equal(anim_frame(small, 24, &b, err, sizeof err), -1);
    s_assert_missing(err, &files, 24);
    /* And the try at 24 made room by dropping 27..30, whose files are gone too. */
    assert_int_equal(anim_frame(small, 30, &b, err, sizeof err), -1);
    anim_free(small);
    anim_free(ad);
    anim_free(af);
    pset_free(&a);
    pset_free(&b);
}

/* Writes frame fr's file of n rows (x = i, y = fr): "x,y,z,t" rows, or with ids (7 + i) an
 * "id,x,y,z,t" header and rows; n = 0 with ids is an empty file, no header either. */
static void s_write_rows(const scene_t *files, int fr, int ids, int n)
{
    FILE *f = fopen(s_frame_path(files, fr), "w");
    assert_non_null(f);
    if (ids && n) fprintf(f, "id,x,y,z,t\n");
    for (int i = 0; i < n; i++) {
        if (ids) fprintf(f, "%d,%d,%d,0,0\n", 7 + i, i, fr);
        else fprintf(f, "%d,%d,0,0\n", i, fr);
    }
    assert_int_equal(fclose(f), 0);
}

/* Rows without ids: counts that differ leave the frame alone (one step); equal counts are
 * assembled by row order. */
static void test_history_without_ids(void **state)
{
    (void)state;
    scene_t dyn, files;
    s_scenes(&dyn, &files, "n", 4);
    char err[512];
    for (int fr = 10; fr <= 12; fr++) s_write_rows(&files, fr, 0, fr == 12 ? 3 : 2);
    anim_t *af = anim_new(&files);
    pset_t b;
    pset_init(&b);
    assert_int_equal(anim_frame(af, 12, &b, err, sizeof err), 0);
    assert_int_equal(b.nsteps, 1);
    assert_int_equal(b.n, 3);
    assert_int_equal(anim_frame(af, 11, &b, err, sizeof err), 0);
    assert_int_equal(b.nsteps, 2);
    assert_int_equal(b.n, 4);
    assert_true(b.step_t[0] == (float)anim_frame_time(&files, 11));
    assert_true(b.step_t[1] == (float)anim_frame_time(&files, 10));
    assert_true(b.y[2] == 10.0f && b.t[2] == b.step_t[1]);
    anim_free(af);
    pset_free(&b);
}

/* A frame's file may be empty (no particle alive then): an empty file, 0 bytes with no header,
 * says nothing about ids, so the history of files with ids is kept across it. */
static void test_empty_file_keeps_history(void **state)
{
    (void)state;
    scene_t dyn, files;
    s_scenes(&dyn, &files, "e", 3);
    char err[512];
    for (int fr = 20; fr <= 22; fr++) s_write_rows(&files, fr, 1, fr == 21 ? 0 : fr == 22 ? 3 : 2);
    anim_t *af = anim_new(&files);
    pset_t b;
    pset_init(&b);
    assert_int_equal(anim_frame(af, 22, &b, err, sizeof err), 0);
    assert_int_equal(b.nsteps, 3);
    assert_int_equal(b.n, 5);           /* frame 22's 3, frame 21's none, frame 20's 2 */
    assert_true(b.has_id);
    assert_true(b.y[3] == 20.0f && b.t[3] == b.step_t[2] && b.id[3] == 7);
    anim_free(af);
    pset_free(&b);
}

/* A whole history among one-step files: refused by name. */
static void test_mixed_steps(void **state)
{
    (void)state;
    scene_t dyn, files;
    s_scenes(&dyn, &files, "m", 4);
    char err[512];
    FILE *f;
    assert_non_null(f = fopen(s_frame_path(&files, 20), "w"));
    fprintf(f, "id,x,y,z,t\n1,0,0,0,2\n1,0,0,0,1\n");
    fclose(f);
    assert_non_null(f = fopen(s_frame_path(&files, 21), "w"));
    fprintf(f, "id,x,y,z,t\n1,0,0,0,2\n");
    fclose(f);
    anim_t *af = anim_new(&files);
    pset_t b;
    pset_init(&b);
    assert_int_equal(anim_frame(af, 21, &b, err, sizeof err), -1);
    char want[700];
    snprintf(want, sizeof want, "%s: 2 time steps, but frame 21's file has one: a cache holds "
             "one step in every file or whole histories in every file", s_frame_path(&files, 20));
    assert_string_equal(err, want);
    /* The whole history on its own is read as it is. */
    assert_int_equal(anim_frame(af, 20, &b, err, sizeof err), 0);
    assert_int_equal(b.nsteps, 2);
    assert_true(b.step_t[0] == 2.0f && b.step_t[1] == 1.0f);
    anim_free(af);
    pset_free(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_keep_steps),
        cmocka_unit_test(test_history_equals_dynamics),
        cmocka_unit_test(test_keep_files),
        cmocka_unit_test(test_history_without_ids),
        cmocka_unit_test(test_empty_file_keeps_history),
        cmocka_unit_test(test_mixed_steps),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
