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
#include <stdio.h>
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
    /* "%%" is a literal '%': a pattern of only that has no frame number, so a job of several
     * frames must not take it (each frame would overwrite the one file). */
    assert_int_equal(args_check_pattern("a%%d.png", err, sizeof err), 0);
    assert_int_equal(args_pattern_frames("a%%d.png"), 0);
    assert_int_equal(args_pattern_frames("one.exr"), 0);
    assert_int_equal(args_pattern_frames("f_%04d.exr"), 1);
    assert_int_equal(args_pattern_frames("100%%_%d.exr"), 1);
}

/* Frame lists and steps, as farms write them: the range they span, their canonical text ("" for
 * a plain range), and membership checked against brute force over every frame. */
static void test_frame_list(void **state)
{
    (void)state;
    char list[ARGS_MAX_FRAME_LIST + 1], err[256];
    int a = -1, b = -1;
    static const struct { const char *text, *canon; int first, last; const char *members; } ok[] = {
        {"1-48x4", "1-48x4", 1, 45, "1 5 9 13 17 21 25 29 33 37 41 45"},
        {"1,5,9", "1,5,9", 1, 9, "1 5 9"},
        {" 9, 1 ,5 ", "9,1,5", 1, 9, "1 5 9"},
        {"3-7", "", 3, 7, "3 4 5 6 7"},
        {"5", "", 5, 5, "5"},
        {"1-3,4,5-6", "", 1, 6, "1 2 3 4 5 6"},
        {"2-3x5", "", 2, 2, "2"},
        {"0-10x5,1", "0-10x5,1", 0, 10, "0 1 5 10"},
        {"4-6,5", "", 4, 6, "4 5 6"},
    };
    for (size_t i = 0; i < sizeof ok / sizeof ok[0]; i++) {
        assert_int_equal(args_parse_frame_list(ok[i].text, &a, &b, list, sizeof list, err, sizeof err), 0);
        assert_string_equal(list, ok[i].canon);
        assert_int_equal(a, ok[i].first);
        assert_int_equal(b, ok[i].last);
        char got[256] = "";
        for (int f = 0; f <= 60; f++)
            if (args_frame_in_list(list, f) && (list[0] || (f >= a && f <= b)))
                snprintf(got + strlen(got), sizeof got - strlen(got), "%s%d", got[0] ? " " : "", f);
        assert_string_equal(got, ok[i].members);
    }
    const char *bad[] = {"", "7-3", "1-48x0", "1-48x", "x4", "5x2", "1,,2", "1,", "a", "-1",
                         "1-1000001", "1-4y2", "1--2"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(args_parse_frame_list(bad[i], &a, &b, list, sizeof list, err, sizeof err), -1);
        assert_non_null(strstr(err, "expected N, A-B, A-BxS"));
    }
    assert_true(args_frame_in_list(NULL, 3) && args_frame_in_list("", 3));
    assert_false(args_frame_in_list("1-48x4", 2));
}

/* The frame set gives what testing every frame against the list's text gives, over the list's
 * range and over windows that clip its items (a job's first..last, a step starting before it). */
static void test_frame_set(void **state)
{
    (void)state;
    static const char *lists[] = {"1-48x4", "1,5,9", "0-10x5,1", "3-20x7,2-4,40", "", "7"};
    static const int win[][2] = {{0, 60}, {6, 30}, {2, 2}, {13, 47}, {50, 60}};
    for (size_t i = 0; i < sizeof lists / sizeof lists[0]; i++) {
        for (size_t w = 0; w < sizeof win / sizeof win[0]; w++) {
            args_frame_set_t fs;
            args_frame_set_init(&fs, lists[i], win[w][0], win[w][1]);
            long n = 0;
            for (int f = -2; f <= 64; f++) {
                int want = f >= win[w][0] && f <= win[w][1] && args_frame_in_list(lists[i], f);
                assert_int_equal(args_frame_set_has(&fs, f), want);
                n += want;
            }
            assert_int_equal(fs.n, n);
            args_frame_set_free(&fs);
        }
    }
    args_frame_set_t fs;
    args_frame_set_init(&fs, "1-4y2,7", 0, 9);     /* a bad item holds no frame, as for in_list */
    assert_int_equal(fs.n, 1);
    assert_true(args_frame_set_has(&fs, 7) && !args_frame_set_has(&fs, 1));
    args_frame_set_free(&fs);
    /* The longest list: 280 items that tile 0..ARGS_MAX_FRAME are the plain range (once
     * testing every frame against them took seconds inside the master's SUBMIT decoder). */
    char text[ARGS_MAX_FRAME_LIST + 1], list[ARGS_MAX_FRAME_LIST + 1], err[256];
    size_t o = 0;
    int items = 0;
    for (long f = 0; f <= ARGS_MAX_FRAME; items++) {
        long e = f + ARGS_MAX_FRAME / 280;
        if (e > ARGS_MAX_FRAME) e = ARGS_MAX_FRAME;
        o += (size_t)snprintf(text + o, sizeof text - o, "%s%ld-%ld", o ? "," : "", f, e);
        f = e + 1;
    }
    assert_true(o <= ARGS_MAX_FRAME_LIST && items >= 280);
    int a = -1, b = -1;
    assert_int_equal(args_parse_frame_list(text, &a, &b, list, sizeof list, err, sizeof err), 0);
    assert_true(a == 0 && b == ARGS_MAX_FRAME);
    assert_string_equal(list, "");
    /* ... and with one frame left out they are not. */
    char *end = strrchr(text, '-');
    assert_non_null(end);
    snprintf(end + 1, sizeof text - (size_t)(end + 1 - text), "%d,%d", ARGS_MAX_FRAME - 2, ARGS_MAX_FRAME);
    assert_int_equal(args_parse_frame_list(text, &a, &b, list, sizeof list, err, sizeof err), 0);
    assert_true(a == 0 && b == ARGS_MAX_FRAME);
    assert_string_not_equal(list, "");
    args_frame_set_init(&fs, list, a, b);
    assert_true(fs.n == ARGS_MAX_FRAME);
    assert_false(args_frame_set_has(&fs, ARGS_MAX_FRAME - 1));
    args_frame_set_free(&fs);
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
        cmocka_unit_test(test_frame_list),
        cmocka_unit_test(test_frame_set),
        cmocka_unit_test(test_parse_frames),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
