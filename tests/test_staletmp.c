/* test_staletmp.c: the frame writer's stale temporaries. staletmp_parse reads exactly the names
 * image_write makes (NAME.tmp.PID.N) and nothing like them; staletmp_clean removes a job's
 * frames' temporaries whose pid is gone (or is this process's) and leaves a live writer's,
 * other names, other frames, other jobs, links, directories and whatever lies outside the
 * root. The dead pid is a child that has exited and been reaped, the live one a child that
 * waits. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "master/outroot.h"
#include "master/staletmp.h"

static void test_parse(void **st)
{
    (void)st;
    static const struct {
        const char *entry;
        long pid;
        size_t namelen;
    } cases[] = {
        {"a_0001.exr.tmp.123.0", 123, 10},
        {"x.tmp.1.4294967295", 1, 1},
        {"f.exr.tmp.2147483647.17", 2147483647, 5},
        {"x.tmp.5.3.tmp.7.1", 7, 9},          /* a frame whose own name looks like one */
        {"a.tmp.0.1", 0, 0},                  /* no pid 0 */
        {"a.tmp.0123.1", 0, 0},               /* %ld writes no leading zero */
        {"a.tmp.123.01", 0, 0},
        {"a.tmp.123.", 0, 0},
        {"a.tmp..1", 0, 0},
        {"a.tmp.123", 0, 0},
        {".tmp.5.1", 0, 0},                   /* no frame name */
        {"a.tmp.-5.1", 0, 0},
        {"a.tmp.+5.1", 0, 0},
        {"a.TMP.5.1", 0, 0},
        {"a.tmpx.5.1", 0, 0},
        {"a.tmp.2147483648.1", 0, 0},         /* above any pid */
        {"a.tmp.5.4294967296", 0, 0},         /* above %u */
        {"a.tmp.5.1.bak", 0, 0},
        {"a.tmp.5.1 ", 0, 0},
        {"a.exr", 0, 0},
        {"", 0, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        size_t namelen = 999;
        long pid = staletmp_parse(cases[i].entry, &namelen);
        if (pid != cases[i].pid) fail_msg("%s: pid %ld, expected %ld", cases[i].entry, pid, cases[i].pid);
        if (pid) assert_int_equal(namelen, cases[i].namelen);
    }
}

static char s_dir[] = "/tmp/stf-staletmp-test.XXXXXX";

static void s_touch(const char *name)
{
    char path[8300];
    snprintf(path, sizeof path, "%s/%s", s_dir, name);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("partial frame", f);
    fclose(f);
}

static int s_exists(const char *name)
{
    char path[8300];
    struct stat st;
    snprintf(path, sizeof path, "%s/%s", s_dir, name);
    return lstat(path, &st) == 0;
}

/* A pid that no process has: a child's, once it has exited and been reaped. */
static long s_dead_pid(void)
{
    pid_t p = fork();
    assert_true(p >= 0);
    if (p == 0) _exit(0);
    assert_int_equal(waitpid(p, NULL, 0), p);
    assert_int_equal(kill(p, 0), -1);
    return (long)p;
}

static void test_clean(void **st)
{
    (void)st;
    assert_non_null(mkdtemp(s_dir));
    char name[64][128], pattern[512], err[512];
    int n = 0;
    long dead = s_dead_pid(), me = (long)getpid();
    pid_t parent = getpid(), live = fork();
    assert_true(live >= 0);
    if (live == 0) {
        /* Gone with the test however it ends, and never holding its output open. */
        if (prctl(PR_SET_PDEATHSIG, SIGKILL) || getppid() != parent) _exit(0);
        close(1);
        close(2);
        alarm(120);
        pause();
        _exit(0);
    }
    char sub[512];
    snprintf(sub, sizeof sub, "%s/sub", s_dir);
    assert_int_equal(mkdir(sub, 0777), 0);
    /* Removed: frame 2's temporaries of a dead writer and of this pid (an earlier process's). */
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.%ld.0", dead);
    snprintf(name[n++], sizeof name[0], "f_0003.exr.tmp.%ld.41", me);
    int removed = n;
    /* Kept: everything else. */
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.%ld.1", (long)live);   /* live writer */
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.x.0");
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.%ld", dead);
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.%ld.0.bak", dead);
    snprintf(name[n++], sizeof name[0], "f_0002.exr.tmp.0%ld.0", dead);
    snprintf(name[n++], sizeof name[0], "f_0002.tmp.%ld.0", dead);           /* not a frame */
    snprintf(name[n++], sizeof name[0], "f_0009.exr.tmp.%ld.0", dead);       /* outside 1-3 */
    snprintf(name[n++], sizeof name[0], "g_0002.exr.tmp.%ld.0", dead);       /* another job */
    snprintf(name[n++], sizeof name[0], "f_0002.exr");
    for (int i = 0; i < n; i++) s_touch(name[i]);
    char odd[2][128], path[700];
    snprintf(odd[0], sizeof odd[0], "f_0001.exr.tmp.%ld.0", dead);   /* a directory */
    snprintf(path, sizeof path, "%s/%s", s_dir, odd[0]);
    assert_int_equal(mkdir(path, 0777), 0);
    snprintf(odd[1], sizeof odd[1], "f_0001.exr.tmp.%ld.1", dead);   /* a link to a file */
    snprintf(path, sizeof path, "%s/%s", s_dir, odd[1]);
    assert_int_equal(symlink(sub, path), 0);

    snprintf(pattern, sizeof pattern, "%s/f_%%04d.exr", s_dir);
    char *root = outroot_resolve(sub, err, sizeof err);
    assert_non_null(root);
    assert_int_equal(staletmp_clean(pattern, 1, 3, root, err, sizeof err), 0);   /* not under root */
    for (int i = 0; i < n; i++) assert_true(s_exists(name[i]));
    free(root);
    root = outroot_resolve(s_dir, err, sizeof err);
    assert_non_null(root);
    assert_int_equal(staletmp_clean(pattern, 1, 3, root, err, sizeof err), removed);
    for (int i = 0; i < n; i++)
        if (s_exists(name[i]) != (i >= removed)) fail_msg("%s: %s", name[i], i < removed ? "kept" : "removed");
    assert_true(s_exists(odd[0]));
    assert_true(s_exists(odd[1]));
    assert_int_equal(staletmp_clean(pattern, 1, 3, NULL, err, sizeof err), 0);   /* once */
    free(root);

    /* A frame number in the directory: each frame's directory is read; a missing one is empty. */
    char d1[600];
    snprintf(d1, sizeof d1, "%s/d_1", s_dir);
    assert_int_equal(mkdir(d1, 0777), 0);
    snprintf(name[0], sizeof name[0], "d_1/x.png.tmp.%ld.3", dead);
    snprintf(name[1], sizeof name[1], "d_1/y.png.tmp.%ld.3", dead);
    s_touch(name[0]);
    s_touch(name[1]);
    snprintf(pattern, sizeof pattern, "%s/d_%%d/x.png", s_dir);
    assert_int_equal(staletmp_clean(pattern, 1, 2, NULL, err, sizeof err), 1);
    assert_false(s_exists(name[0]));
    assert_true(s_exists(name[1]));

    /* A relative pattern, as stf render has it. */
    assert_int_equal(chdir(s_dir), 0);
    snprintf(name[0], sizeof name[0], "sub/r.exr.tmp.%ld.0", dead);
    s_touch(name[0]);
    assert_int_equal(staletmp_clean("sub/r.exr", 1, 1, NULL, err, sizeof err), 1);
    assert_false(s_exists(name[0]));
    assert_int_equal(chdir("/"), 0);

    kill(live, SIGKILL);
    waitpid(live, NULL, 0);
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    assert_int_equal(system(cmd), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parse),
        cmocka_unit_test(test_clean),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
