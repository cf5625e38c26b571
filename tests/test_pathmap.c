/* test_pathmap.c: --path-map's parsing and rewriting: longest prefix, whole components, the
 * root as either side, and the errors. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <string.h>

#include "master/pathmap.h"

static void s_expect(const pathmap_t *pm, const char *in, int rc, const char *want)
{
    char out[64];
    assert_int_equal(pathmap_apply(pm, in, out, sizeof out), rc);
    if (rc >= 0) assert_string_equal(out, want);
}

static void test_longest_prefix_whole_components(void **st)
{
    (void)st;
    pathmap_t pm;
    char err[256];
    pathmap_init(&pm);
    assert_int_equal(pathmap_add(&pm, "/Volumes/shots=/mnt/shots", err, sizeof err), 0);
    assert_int_equal(pathmap_add(&pm, "/Volumes/shots/s01/=/fast/s01", err, sizeof err), 0);
    s_expect(&pm, "/Volumes/shots/s02/a_%04d.exr", 1, "/mnt/shots/s02/a_%04d.exr");
    s_expect(&pm, "/Volumes/shots/s01/a.exr", 1, "/fast/s01/a.exr");
    s_expect(&pm, "/Volumes/shots", 1, "/mnt/shots");
    s_expect(&pm, "/Volumes/shotsX/a.exr", 0, "/Volumes/shotsX/a.exr");
    s_expect(&pm, "/tmp/a.exr", 0, "/tmp/a.exr");
    s_expect(&pm, "/Volumes/shots/s02/a_very_long_name_that_does_not_fit_in_64_bytes.exr", -1, "");
    pathmap_free(&pm);
}

static void test_root_and_errors(void **st)
{
    (void)st;
    pathmap_t pm;
    char err[256];
    pathmap_init(&pm);
    assert_int_equal(pathmap_add(&pm, "/=/mnt/c", err, sizeof err), 0);
    s_expect(&pm, "/a/b", 1, "/mnt/c/a/b");
    pathmap_free(&pm);
    assert_int_equal(pathmap_add(&pm, "/home/me=/", err, sizeof err), 0);
    s_expect(&pm, "/home/me/x.exr", 1, "/x.exr");
    assert_int_equal(pathmap_add(&pm, "/home/me/=/y", err, sizeof err), -1);
    assert_non_null(strstr(err, "twice"));
    assert_int_equal(pathmap_add(&pm, "/a", err, sizeof err), -1);
    assert_non_null(strstr(err, "FROM=TO"));
    assert_int_equal(pathmap_add(&pm, "a=/b", err, sizeof err), -1);
    assert_non_null(strstr(err, "absolute"));
    assert_int_equal(pathmap_add(&pm, "/a=b", err, sizeof err), -1);
    pathmap_free(&pm);
    pathmap_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_longest_prefix_whole_components),
        cmocka_unit_test(test_root_and_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
