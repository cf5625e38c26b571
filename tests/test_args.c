/* test_args.c: the command-line value parsers every program shares (common/args.c): whole
 * integers within a range and nothing else, the one message an option's bad value gets, and
 * frame ranges. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <limits.h>
#include <string.h>
#include "common/args.h"

static void test_parse_int(void **state)
{
    (void)state;
    long v = 7;
    assert_int_equal(args_parse_int("12", 1, 12, &v), 0);
    assert_int_equal(v, 12);
    assert_int_equal(args_parse_int("-3", -3, 0, &v), 0);
    assert_int_equal(v, -3);
    /* out of range, trailing or leading junk, empty, overflow: refused, *out untouched */
    const char *bad[] = {"13", "0", "12x", "x12", "", "1.5", "99999999999999999999"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        v = 7;
        assert_int_equal(args_parse_int(bad[i], 1, 12, &v), -1);
        assert_int_equal(v, 7);
    }
    assert_int_equal(args_parse_int(NULL, 1, 12, &v), -1);
    assert_int_equal(args_parse_int("9223372036854775807", 0, LONG_MAX, &v), 0);
    assert_true(v == LONG_MAX);
}

static void test_option_int(void **state)
{
    (void)state;
    char err[128] = "";
    long v = 0;
    assert_int_equal(args_option_int("--tile", "16", 1, 4096, &v, err, sizeof err), 0);
    assert_int_equal(v, 16);
    assert_string_equal(err, "");
    assert_int_equal(args_option_int("--tile", "0", 1, 4096, &v, err, sizeof err), -1);
    assert_string_equal(err, "--tile 0: out of range, expected an integer in 1..4096");
    assert_int_equal(args_option_int("--priority", "99999999999999999999", -5, 5, &v, err,
                                     sizeof err), -1);
    assert_string_equal(err, "--priority 99999999999999999999: out of range, expected an "
                             "integer in -5..5");
    assert_int_equal(v, 16);
    assert_int_equal(args_option_int("--heartbeat-ms", "5ms", 10, 60000, &v, err, sizeof err), -1);
    assert_string_equal(err, "--heartbeat-ms 5ms: expected an integer in 10..60000");
}

static void test_unknown_option(void **state)
{
    (void)state;
    char err[128];
    static const char *const known[] = {"--frames", "--out", "--set", "--priority", NULL};
    args_unknown_option("--frame", known, err, sizeof err);
    assert_string_equal(err, "unknown option '--frame' (did you mean --frames?)");
    args_unknown_option("--prio", known, err, sizeof err);
    assert_string_equal(err, "unknown option '--prio' (did you mean --priority?)");
    args_unknown_option("--ot", known, err, sizeof err);
    assert_string_equal(err, "unknown option '--ot' (did you mean --out?)");
    args_unknown_option("--bogus", known, err, sizeof err);
    assert_string_equal(err, "unknown option '--bogus'");
    args_unknown_option("--x", NULL, err, sizeof err);
    assert_string_equal(err, "unknown option '--x'");
}

static void test_check_pattern(void **state)
{
    (void)state;
    char err[256];
    assert_int_equal(args_check_pattern("out/f_%04d.exr", err, sizeof err), 0);
    assert_int_equal(args_check_pattern("one.exr", err, sizeof err), 0);
    assert_int_equal(args_check_pattern("take#2_%04d.exr", err, sizeof err), 0);
    assert_int_equal(args_check_pattern("out/f_####.exr", err, sizeof err), -1);
    assert_string_equal(err, "pattern 'out/f_####.exr': #### is not a frame number here: write "
                             "out/f_%04d.exr");
    assert_int_equal(args_check_pattern("#.png", err, sizeof err), -1);
    assert_string_equal(err, "pattern '#.png': # is not a frame number here: write %01d.png");
}

static void test_parse_frames(void **state)
{
    (void)state;
    int a = -1, b = -1;
    assert_int_equal(args_parse_frames("3-7", &a, &b), 0);
    assert_true(a == 3 && b == 7);
    assert_int_equal(args_parse_frames("5", &a, &b), 0);
    assert_true(a == 5 && b == 5);
    const char *bad[] = {"7-3", "-1", "1-", "a-b", "", "1-1000001", "1--2"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(args_parse_frames(bad[i], &a, &b), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parse_int),
        cmocka_unit_test(test_option_int),
        cmocka_unit_test(test_unknown_option),
        cmocka_unit_test(test_check_pattern),
        cmocka_unit_test(test_parse_frames),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
