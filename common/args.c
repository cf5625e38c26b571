/* args.c: strict parsing of command-line values shared by every program. */
#include "common/args.h"

#include <errno.h>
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
