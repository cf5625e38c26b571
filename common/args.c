/* args.c: strict parsing of command-line values shared by every program. */
#include "common/args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int args_parse_int(const char *text, long lo, long hi, long *out)
{
    if (!text || !*text) return -1;
    char *end;
    errno = 0;
    long v = strtol(text, &end, 10);
    if (errno || *end || v < lo || v > hi) return -1;
    *out = v;
    return 0;
}

int args_option_int(const char *opt, const char *text, long lo, long hi, long *out, char *err,
                    size_t errlen)
{
    if (args_parse_int(text, lo, hi, out) == 0) return 0;
    snprintf(err, errlen, "%s %s: expected an integer in %ld..%ld", opt, text ? text : "", lo, hi);
    return -1;
}

int args_parse_frames(const char *text, int *first, int *last)
{
    char buf[64];
    if (!text || strlen(text) >= sizeof buf) return -1;
    strcpy(buf, text);
    char *dash = strchr(buf + 1, '-');  /* buf + 1: a leading '-' would be a sign */
    long a, b;
    if (dash) {
        *dash = 0;
        if (args_parse_int(buf, 0, ARGS_MAX_FRAME, &a) || args_parse_int(dash + 1, 0, ARGS_MAX_FRAME, &b))
            return -1;
    } else {
        if (args_parse_int(buf, 0, ARGS_MAX_FRAME, &a)) return -1;
        b = a;
    }
    if (a > b) return -1;
    *first = (int)a;
    *last = (int)b;
    return 0;
}

int args_check_pattern(const char *p, char *err, size_t errlen)
{
    int conv = 0;
    for (const char *c = p; *c; c++) {
        if (*c != '%') continue;
        if (c[1] == '%') {
            c++;
            continue;
        }
        const char *q = c + 1;
        if (*q == '0') q++;
        while (*q >= '0' && *q <= '9') q++;
        if (*q != 'd' || q - c > 4) {
            snprintf(err, errlen, "pattern '%s': only %%d-style frame numbers (e.g. %%04d) are allowed", p);
            return -1;
        }
        conv++;
        c = q;
    }
    if (conv > 1) {
        snprintf(err, errlen, "pattern '%s' has more than one frame number", p);
        return -1;
    }
    if (!*p) {
        snprintf(err, errlen, "empty pattern");
        return -1;
    }
    return 0;
}

int args_format_frame(const char *pattern, int frame, char *out, size_t outlen)
{
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
    int n = snprintf(out, outlen, pattern, frame);   /* checked by args_check_pattern */
#pragma GCC diagnostic pop
    return n < 0 || (size_t)n >= outlen ? -1 : 0;
}
