/* test_outroot.c: the output-root check (master/outroot.c) on a real tree of folders and links:
 * what resolves under the root is let through (relative, absolute, a link that points inside,
 * folders not made yet), what resolves elsewhere is refused as outside the root (absolute
 * paths elsewhere, a sibling whose name starts like the root's, "..", a symlinked folder that
 * points out, ".." in the part not made yet), a link that leads nowhere or in a loop is
 * refused, and no check creates anything. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "master/outroot.h"

static char s_dir[] = "/tmp/stf-outroot-test.XXXXXX";
static char *s_root;           /* the real path of s_dir/root */

static void s_mkdir(const char *rel)
{
    char p[512];
    snprintf(p, sizeof p, "%s/%s", s_dir, rel);
    assert_int_equal(mkdir(p, 0755), 0);
}

static void s_link(const char *target, const char *rel)
{
    char p[512], t[512];
    snprintf(p, sizeof p, "%s/%s", s_dir, rel);
    snprintf(t, sizeof t, "%s/%s", s_dir, target);
    assert_int_equal(symlink(t, p), 0);
}

static int s_setup(void **st)
{
    (void)st;
    if (!mkdtemp(s_dir)) return -1;
    s_mkdir("root");
    s_mkdir("root2");
    s_mkdir("outside");
    s_mkdir("root/in");
    s_mkdir("root/p");
    s_link("outside", "root/link_out");
    s_link("root/in", "root/link_in");
    s_link("nowhere", "root/dangling");
    s_link("root/loop", "root/loop");
    s_link("outside", "root/p/0003");
    char err[512], root[512];
    snprintf(root, sizeof root, "%s/root", s_dir);
    s_root = outroot_resolve(root, err, sizeof err);
    return s_root ? 0 : -1;
}

static int s_teardown(void **st)
{
    (void)st;
    free(s_root);
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* Every entry under s_dir, one a line, sorted: what a check must leave as it was. */
static char *s_tree(void)
{
    char cmd[300];
    snprintf(cmd, sizeof cmd, "find '%s' | sort", s_dir);
    FILE *f = popen(cmd, "r");
    assert_non_null(f);
    char *buf = calloc(1, 1 << 16);
    assert_non_null(buf);
    size_t n = fread(buf, 1, (1 << 16) - 1, f);
    assert_true(n > 0);
    assert_int_equal(pclose(f), 0);
    return buf;
}

/* path with "@" standing for s_dir. */
static const char *s_path(const char *p, char *buf, size_t len)
{
    if (p[0] == '@') snprintf(buf, len, "%s%s", s_dir, p + 1);
    else snprintf(buf, len, "%s", p);
    return buf;
}

static void s_ok(const char *p)
{
    char err[1024], path[1024];
    if (outroot_check(s_root, s_path(p, path, sizeof path), err, sizeof err))
        fail_msg("%s: refused: %s", p, err);
}

static void s_refused(const char *p, const char *why)
{
    char err[1024], path[1024];
    if (outroot_check(s_root, s_path(p, path, sizeof path), err, sizeof err) == 0)
        fail_msg("%s: let through", p);
    if (!strstr(err, why)) fail_msg("%s: \"%s\" does not say \"%s\"", p, err, why);
    assert_null(strchr(err, '\n'));
}

static void test_under_root(void **st)
{
    (void)st;
    char *before = s_tree();
    s_ok("a.exr");
    s_ok("./a.exr");
    s_ok("in/a.exr");
    s_ok("in/../a.exr");               /* an existing folder's ".." stays in the root here */
    s_ok("new/deeper/a_%04d.exr");     /* folders the write will make */
    s_ok("link_in/a.exr");             /* a link that points inside counts where it points */
    s_ok("link_in/new/a.exr");
    s_ok("link_out");                  /* the file itself: a rename replaces the link */
    s_ok("@/root/in/a.exr");           /* absolute, under the root */
    s_ok("@/root/new/a.exr");
    char err[512], path[512];
    assert_int_equal(outroot_check("/", s_path("@/outside/a.exr", path, sizeof path), err,
                                   sizeof err), 0);                /* --out-root / */
    char *after = s_tree();
    assert_string_equal(before, after);
    free(before);
    free(after);
}

static void test_outside_root(void **st)
{
    (void)st;
    char *before = s_tree();
    const char *out = "outside the output root";
    s_refused("@/outside/a.exr", out);
    s_refused("@/outside/new/a.exr", out);
    s_refused("@/root2/a.exr", out);           /* starts like the root, is not under it */
    s_refused("@/a.exr", out);
    s_refused("/a.exr", out);
    s_refused("../outside/a.exr", out);
    s_refused("../root2/a.exr", out);
    s_refused("in/../../outside/a.exr", out);
    s_refused("link_out/a.exr", out);          /* a symlinked folder that points out */
    s_refused("link_out/new/deeper/a.exr", out);
    s_refused("link_in/../../outside/a.exr", out);
    s_refused("new/../../outside/a.exr", "\"..\" below");   /* ".." in what mkdir would make */
    s_refused("in/new/../../../outside/a.exr", "\"..\" below");
    s_refused("new/..", "not a file name");
    s_refused("in/", "not a file name");
    s_refused("dangling/a.exr", "cannot resolve");
    s_refused("loop/a.exr", "cannot resolve");
    char *after = s_tree();
    assert_string_equal(before, after);         /* nothing made, not even inside */
    free(before);
    free(after);
}

/* A pattern is checked at its first and last frame; a folder named by a frame number between
 * them is the master's check before each write. */
static void test_pattern(void **st)
{
    (void)st;
    char err[1024];
    assert_int_equal(outroot_check_pattern(s_root, "p/%04d/f.exr", 1, 2, err, sizeof err), 0);
    assert_int_equal(outroot_check_pattern(s_root, "p/%04d/f.exr", 1, 3, err, sizeof err), -1);
    assert_non_null(strstr(err, "p/0003/f.exr: outside the output root"));
    assert_int_equal(outroot_check_pattern(s_root, "p/%04d/f.exr", 3, 5, err, sizeof err), -1);
    assert_int_equal(outroot_check_pattern(s_root, "p/f_%04d.exr", 1, 9999, err, sizeof err), 0);
    assert_int_equal(outroot_check_pattern(s_root, "../x/f_%04d.exr", 1, 2, err, sizeof err), -1);
}

/* By handle: the frame's folder is opened (and made) beneath the root's descriptor; a link
 * inside that points inside is the folder it names, one that points out is refused; and the
 * writability probe says what cli_check_writable says, leaving nothing. */
static void test_by_handle(void **st)
{
    (void)st;
    char err[1024], path[512], want[600];
    const char *name = NULL;
    int rootfd = outroot_open(s_root, err, sizeof err);
    assert_true(rootfd >= 0);
    int fd = outroot_open_parent(rootfd, s_root, s_path("@/root/new/sub/f.exr", path, sizeof path),
                                 &name, err, sizeof err);
    assert_true(fd >= 0);
    assert_string_equal(name, "f.exr");
    struct stat a, b;
    assert_int_equal(fstat(fd, &a), 0);
    snprintf(want, sizeof want, "%s/root/new/sub", s_dir);
    assert_int_equal(stat(want, &b), 0);
    assert_true(a.st_ino == b.st_ino && a.st_dev == b.st_dev);
    close(fd);
    fd = outroot_open_parent(rootfd, s_root, s_path("@/root/link_in/f.exr", path, sizeof path),
                             &name, err, sizeof err);
    assert_true(fd >= 0);
    assert_int_equal(fstat(fd, &a), 0);
    snprintf(want, sizeof want, "%s/root/in", s_dir);
    assert_int_equal(stat(want, &b), 0);
    assert_true(a.st_ino == b.st_ino);
    close(fd);
    assert_int_equal(outroot_open_parent(rootfd, s_root, s_path("@/root/link_out/x/f.exr", path,
                                         sizeof path), &name, err, sizeof err), -1);
    assert_non_null(strstr(err, "outside the output root"));
    char *before = s_tree();
    assert_int_equal(outroot_check_writable(rootfd, s_root, s_path("@/root/in/f.exr", path,
                                            sizeof path), err, sizeof err), 0);
    assert_int_equal(outroot_check_writable(rootfd, s_root, s_path("@/root/in/a/b/f.exr", path,
                                            sizeof path), err, sizeof err), 0);
    assert_int_equal(outroot_check_writable(rootfd, s_root, s_path("@/root/in", path,
                                            sizeof path), err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: cannot write: is a directory", path);
    assert_string_equal(err, want);
    char *after = s_tree();
    assert_string_equal(before, after);         /* the probes are gone */
    free(before);
    free(after);
    close(rootfd);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_under_root),
        cmocka_unit_test(test_outside_root),
        cmocka_unit_test(test_pattern),
        cmocka_unit_test(test_by_handle),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
