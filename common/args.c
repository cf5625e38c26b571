/* args.c: strict parsing of command-line values shared by every program. */
#include "common/args.h"
#include "common/xalloc.h"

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
    /* A well-formed whole number (however large) is out of range, not "not an integer". */
    const char *d = text ? text : "";
    d += *d == '-' || *d == '+';
    int digits = *d != '\0';
    for (; *d; d++) digits &= *d >= '0' && *d <= '9';
    snprintf(err, errlen, "%s %s: %sexpected an integer in %ld..%ld", opt, text ? text : "",
             digits ? "out of range, " : "", lo, hi);
    return -1;
}

int args_option_frames(const char *opt, const char *text, int *first, int *last, char *err,
                       size_t errlen)
{
    if (args_parse_frames(text, first, last) == 0) return 0;
    char buf[64], label[160];
    const char *t = text ? text : "";
    snprintf(buf, sizeof buf, "%s", t);
    char *dash = strlen(t) < sizeof buf ? strchr(buf + 1, '-') : NULL;
    if (dash) *dash = '\0';
    long a = 0, b = 0;
    snprintf(label, sizeof label, "%s %.64s: frame", opt, t);
    int bad = strlen(t) >= sizeof buf ||
              args_option_int(label, buf, 0, ARGS_MAX_FRAME, &a, err, errlen) ||
              (dash && args_option_int(label, dash + 1, 0, ARGS_MAX_FRAME, &b, err, errlen));
    if (bad) {
        /* A well-formed number out of range keeps args_option_int's words; the rest is no range. */
        if (strlen(t) >= sizeof buf || !strstr(err, "out of range"))
            snprintf(err, errlen, "%s %.64s: expected A-B or N, whole numbers in 0..%d", opt, t,
                     ARGS_MAX_FRAME);
        return -1;
    }
    snprintf(err, errlen, "%s %.64s: %ld is after %ld (expected A-B with A <= B)", opt, t, a, b);
    return -1;
}

/* Levenshtein distance of a and b, capped: strings longer than 63 characters count as far. */
static int s_edits(const char *a, const char *b)
{
    size_t n = strlen(a), m = strlen(b);
    if (n > 63 || m > 63) return 99;
    int row[64];
    for (size_t j = 0; j <= m; j++) row[j] = (int)j;
    for (size_t i = 1; i <= n; i++) {
        int diag = row[0];
        row[0] = (int)i;
        for (size_t j = 1; j <= m; j++) {
            int up = row[j];
            int best = diag + (a[i - 1] != b[j - 1]);
            if (up + 1 < best) best = up + 1;
            if (row[j - 1] + 1 < best) best = row[j - 1] + 1;
            row[j] = best;
            diag = up;
        }
    }
    return row[m];
}

void args_unknown_option(const char *opt, const char *const *known, char *err, size_t errlen)
{
    const char *best = NULL;
    int best_d = 3, prefixed = 0;
    const char *prefix_of = NULL;
    size_t n = strlen(opt);
    for (const char *const *k = known; k && *k; k++) {
        int d = s_edits(opt, *k);
        if (d < best_d) best_d = d, best = *k;
        if (n > 3 && strncmp(*k, opt, n) == 0) prefixed++, prefix_of = *k;
    }
    if (!best && prefixed == 1) best = prefix_of;
    if (best) snprintf(err, errlen, "unknown option '%s' (did you mean %s?)", opt, best);
    else snprintf(err, errlen, "unknown option '%s'", opt);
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

/* One item of a frame list: "N", "A-B" or "A-BxS" in text[0..n). Returns 0 or -1. */
static int s_frame_item(const char *text, size_t n, long *a, long *b, long *step)
{
    char buf[64];
    if (n == 0 || n >= sizeof buf) return -1;
    memcpy(buf, text, n);
    buf[n] = '\0';
    char *x = strchr(buf, 'x');
    *step = 1;
    if (x) {
        *x = '\0';
        if (args_parse_int(x + 1, 1, ARGS_MAX_FRAME, step) || !strchr(buf, '-')) return -1;
    }
    char *dash = strchr(buf + 1, '-');
    if (dash) {
        *dash = '\0';
        if (args_parse_int(buf, 0, ARGS_MAX_FRAME, a) ||
            args_parse_int(dash + 1, 0, ARGS_MAX_FRAME, b) || *a > *b)
            return -1;
        *b = *a + (*b - *a) / *step * *step;      /* the last frame the step reaches */
    } else {
        if (args_parse_int(buf, 0, ARGS_MAX_FRAME, a)) return -1;
        *b = *a;
    }
    return 0;
}

int args_parse_frame_list(const char *text, int *first, int *last, char *list, size_t listlen,
                          char *err, size_t errlen)
{
    const char *expected = "expected N, A-B, A-BxS (every S-th frame) or a comma-separated "
                           "list of those, with 0 <= A <= B <= " ARGS_STR(ARGS_MAX_FRAME);
    size_t len = text ? strlen(text) : 0;
    if (!text || len == 0 || len > ARGS_MAX_FRAME_LIST || listlen <= len) {
        snprintf(err, errlen, "%s", len > ARGS_MAX_FRAME_LIST ? "longer than "
                 ARGS_STR(ARGS_MAX_FRAME_LIST) " characters" : expected);
        return -1;
    }
    long lo = ARGS_MAX_FRAME + 1, hi = -1, count = 0;
    int plain = 1;   /* one item without a step, or only single frames that form a range */
    size_t out = 0;
    for (const char *p = text;;) {
        while (*p == ' ') p++;
        size_t n = strcspn(p, ",");
        size_t m = n;
        while (m > 0 && p[m - 1] == ' ') m--;
        long a, b, step;
        if (s_frame_item(p, m, &a, &b, &step)) {
            snprintf(err, errlen, "%s", expected);
            return -1;
        }
        if (out) list[out++] = ',';
        memcpy(list + out, p, m);
        out += m;
        if (step > 1 && b > a) plain = 0;
        count++;
        if (a < lo) lo = a;
        if (b > hi) hi = b;
        if (!p[n]) break;
        p += n + 1;
    }
    list[out] = '\0';
    *first = (int)lo;
    *last = (int)hi;
    /* A list whose frames are every one of lo..hi is a plain range: "" keeps it one. */
    if (count > 1 || !plain) {
        args_frame_set_t fs;
        args_frame_set_init(&fs, list, (int)lo, (int)hi);
        plain = fs.n == hi - lo + 1;
        args_frame_set_free(&fs);
    }
    if (plain) list[0] = '\0';
    return 0;
}

int args_frame_in_list(const char *list, int frame)
{
    if (!list || !*list) return 1;
    for (const char *p = list;;) {
        size_t n = strcspn(p, ",");
        long a, b, step;
        if (s_frame_item(p, n, &a, &b, &step) == 0 && frame >= a && frame <= b &&
            (frame - a) % step == 0)
            return 1;
        if (!p[n]) return 0;
        p += n + 1;
    }
}

/* Marks the frames a, a + step, ... up to b that lie in fs's range. */
static void s_mark(args_frame_set_t *fs, long a, long b, long step)
{
    if (a < fs->first) a += (fs->first - a + step - 1) / step * step;
    if (b > fs->last) b = fs->last;
    if (a <= b && step == 1) {
        memset(fs->in + (a - fs->first), 1, (size_t)(b - a) + 1);
    } else {
        for (long f = a; f <= b; f += step) fs->in[f - fs->first] = 1;
    }
}

void args_frame_set_init(args_frame_set_t *fs, const char *list, int first, int last)
{
    fs->first = first;
    fs->last = last;
    fs->in = NULL;
    fs->n = last >= first ? (long)last - first + 1 : 0;
    if (!list || !*list || last < first) return;
    fs->in = xcalloc((size_t)(last - first) + 1, 1);
    for (const char *p = list;;) {
        size_t n = strcspn(p, ",");
        long a, b, step;
        if (s_frame_item(p, n, &a, &b, &step) == 0) s_mark(fs, a, b, step);
        if (!p[n]) break;
        p += n + 1;
    }
    fs->n = 0;
    for (long i = 0; i <= (long)last - first; i++) fs->n += fs->in[i];
}

int args_frame_set_has(const args_frame_set_t *fs, int frame)
{
    if (frame < fs->first || frame > fs->last) return 0;
    return !fs->in || fs->in[frame - fs->first];
}

void args_frame_set_free(args_frame_set_t *fs)
{
    free(fs->in);
    fs->in = NULL;
}

/* The pattern's frame numbers, or -1 at a conversion that is not %d-style. */
static int s_conversions(const char *p)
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
        if (*q != 'd' || q - c > 4) return -1;
        conv++;
        c = q;
    }
    return conv;
}

int args_pattern_frames(const char *p)
{
    int conv = s_conversions(p);
    return conv < 0 ? 0 : conv;
}

int args_check_pattern(const char *p, char *err, size_t errlen)
{
    int conv = s_conversions(p);
    if (conv < 0) {
        snprintf(err, errlen, "pattern '%s': only %%d-style frame numbers (e.g. %%04d) are allowed", p);
        return -1;
    }
    if (conv > 1) {
        snprintf(err, errlen, "pattern '%s' has more than one frame number", p);
        return -1;
    }
    /* Blender's and Nuke's #### padding is not ours; a literal '#' in a frame's name is
     * almost always that mistake, so it is refused with the printf form of the same pattern. */
    const char *hash = strchr(p, '#');
    if (!conv && hash) {
        size_t run = strspn(hash, "#");
        snprintf(err, errlen, "pattern '%s': %.*s is not a frame number here: write %.*s%%0%zud%s",
                 p, (int)run, hash, (int)(hash - p), p, run, hash + run);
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
