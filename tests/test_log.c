/* test_log.c: a log message is one line on stderr, whatever its arguments hold. */
#include "common/log.h"
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* What log_* writes while stderr is a temporary file. */
static void s_capture(char *out, size_t outlen, void (*emit)(const char *), const char *arg)
{
    FILE *tmp = tmpfile();
    assert_non_null(tmp);
    fflush(stderr);
    int saved = dup(2);
    assert_true(saved >= 0);
    assert_true(dup2(fileno(tmp), 2) == 2);
    emit(arg);
    fflush(stderr);
    assert_true(dup2(saved, 2) == 2);
    close(saved);
    rewind(tmp);
    size_t n = fread(out, 1, outlen - 1, tmp);
    out[n] = '\0';
    fclose(tmp);
}

static void s_info(const char *arg) { log_info("worker %s joined", arg); }
static void s_error(const char *arg) { log_error("%s", arg); }

static void test_one_line(void **state)
{
    (void)state;
    char got[256];
    log_set_program("stf-test");
    /* A peer's name that would forge a second line, with a tab and a terminal escape. */
    s_capture(got, sizeof got, s_info, "w1\nstf-test: job 1 done\t\x1b[2J");
    assert_string_equal(got, "stf-test: worker w1?stf-test: job 1 done??[2J joined\n");
    s_capture(got, sizeof got, s_error, "a\rb\x7f");
    assert_string_equal(got, "stf-test: error: a?b?\n");
    /* Text that is not a control character stays as it is, UTF-8 too. */
    s_capture(got, sizeof got, s_error, "caf\xc3\xa9 ~ 100%");
    assert_string_equal(got, "stf-test: error: caf\xc3\xa9 ~ 100%\n");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_one_line),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
