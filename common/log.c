/* log.c: stderr diagnostics with a program prefix. */
#include "common/log.h"
#include <stdarg.h>
#include <stdio.h>
#include <time.h>

static const char *s_prog = "stf";
static int s_verbose = 0;
static int s_timestamps = 0;

void log_set_program(const char *name) { s_prog = name; }
void log_set_verbose(int verbose) { s_verbose = verbose; }
void log_set_timestamps(int on) { s_timestamps = on; }

static void s_vlog(const char *level, const char *fmt, va_list ap)
{
    char line[1024], stamp[40] = "";
    vsnprintf(line, sizeof line, fmt, ap);
    /* One line, whatever a message quotes: a worker's name, a peer's error text or a file's
     * contents may hold a newline (which would forge a line of its own) or a terminal's
     * escape; control characters print as '?'. */
    for (char *c = line; *c; c++)
        if ((unsigned char)*c < 0x20 || *c == 0x7f) *c = '?';
    if (s_timestamps) {
        struct timespec ts;
        struct tm tm;
        clock_gettime(CLOCK_REALTIME, &ts);
        gmtime_r(&ts.tv_sec, &tm);
        size_t n = strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &tm);
        snprintf(stamp + n, sizeof stamp - n, ".%03ldZ ", ts.tv_nsec / 1000000);
    }
    fprintf(stderr, "%s%s: %s%s\n", stamp, s_prog, level, line);
}

void log_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    s_vlog("error: ", fmt, ap);
    va_end(ap);
}

void log_warn(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    s_vlog("warning: ", fmt, ap);
    va_end(ap);
}

void log_info(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    s_vlog("", fmt, ap);
    va_end(ap);
}

void log_debug(const char *fmt, ...)
{
    if (!s_verbose) return;
    va_list ap;
    va_start(ap, fmt);
    s_vlog("debug: ", fmt, ap);
    va_end(ap);
}
