/* staletmp.c: the stale temporaries of crashed frame writers, found by their exact name
 * (NAME.tmp.PID.N beside the frame NAME) and removed when their PID is gone. Each directory of a
 * job's frames is read once; its candidates are matched against the frames' names. */
#include "master/staletmp.h"

#include "common/image.h"

#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "common/image.h"
#include "common/log.h"
#include "common/xalloc.h"
#include "master/cli.h"
#include "master/outroot.h"

/* The digits of one printf'd number ending at end (exclusive), scanned backwards from end to
 * the '.' before them; *start gets that '.'. Returns the value, or -1 for no digits, a leading
 * zero (other than "0" itself) or more than max. */
static long long s_number_before(const char *begin, const char *end, long long max,
                                 const char **start)
{
    const char *p = end;
    while (p > begin && p[-1] >= '0' && p[-1] <= '9') p--;
    if (p == end || p == begin || p[-1] != '.' || end - p > 10) return -1;
    if (*p == '0' && end - p > 1) return -1;
    long long v = 0;
    for (const char *q = p; q < end; q++) v = v * 10 + (*q - '0');
    if (v > max) return -1;
    *start = p - 1;
    return v;
}

long staletmp_parse(const char *entry, size_t *namelen)
{
    static const char tag[] = IMAGE_TMP_TAG;
    const char *end = entry + strlen(entry), *dot_n, *dot_pid;
    if (s_number_before(entry, end, UINT32_MAX, &dot_n) < 0) return 0;
    long long pid = s_number_before(entry, dot_n, INT_MAX, &dot_pid);
    size_t taglen = sizeof tag - 1;
    if (pid < 1 || (size_t)(dot_pid - entry) <= taglen ||
        memcmp(dot_pid - taglen, tag, taglen) != 0)
        return 0;
    *namelen = (size_t)(dot_pid - taglen - entry);
    return (long)pid;
}

/* A process that may still be writing: kill(pid, 0) finds it (EPERM: it exists, as another
 * user's). This process's own pid counts as gone: the caller writes nothing yet. */
static int s_alive(long pid)
{
    if (pid == (long)getpid()) return 0;
    return kill((pid_t)pid, 0) == 0 || errno != ESRCH;
}

typedef struct {
    char *entry;            /* the file's name in dir */
    size_t namelen;         /* the frame name it is a temporary of: entry[0..namelen) */
    long pid;
    int ours;               /* its name is one of the job's frames */
} s_cand;

typedef struct {
    char dir[4096];
    s_cand *c;
    size_t n, cap;
    long removed;
    int bad;                /* err holds the first failure */
} s_group;

/* Orders frame names a[0..an) and b[0..bn) bytewise, a prefix first. */
static int s_name_cmp(const char *a, size_t an, const char *b, size_t bn)
{
    int c = memcmp(a, b, an < bn ? an : bn);
    return c ? c : (an > bn) - (an < bn);
}

static int s_cand_cmp(const void *a, const void *b)
{
    const s_cand *x = a, *y = b;
    return s_name_cmp(x->entry, x->namelen, y->entry, y->namelen);
}

static void s_fail(s_group *g, char *err, size_t errlen, const char *fmt, const char *what)
{
    if (!g->bad) snprintf(err, errlen, fmt, what, strerror(errno));
    g->bad = 1;
}

/* Reads g->dir's candidates, sorted by the name they belong to. */
static void s_scan(s_group *g, char *err, size_t errlen)
{
    DIR *d = opendir(g->dir);
    if (!d) {
        if (errno != ENOENT && errno != ENOTDIR) s_fail(g, err, errlen, "%s: cannot list: %s", g->dir);
        return;
    }
    struct dirent *e;
    errno = 0;
    while ((e = readdir(d))) {
        size_t namelen;
        long pid = staletmp_parse(e->d_name, &namelen);
        if (pid == 0) continue;
        if (g->n == g->cap) {
            g->cap = g->cap ? 2 * g->cap : 8;
            g->c = xrealloc(g->c, g->cap * sizeof *g->c);
        }
        g->c[g->n++] = (s_cand){xstrdup(e->d_name), namelen, pid, 0};
        errno = 0;
    }
    if (errno) s_fail(g, err, errlen, "%s: cannot list: %s", g->dir);
    closedir(d);
    if (g->n > 1) qsort(g->c, g->n, sizeof *g->c, s_cand_cmp);
}

/* Marks the candidates that are temporaries of the frame file name. */
static void s_mark(s_group *g, const char *name)
{
    size_t len = strlen(name), lo = 0, hi = g->n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (s_name_cmp(g->c[mid].entry, g->c[mid].namelen, name, len) < 0) lo = mid + 1;
        else hi = mid;
    }
    for (; lo < g->n && s_name_cmp(g->c[lo].entry, g->c[lo].namelen, name, len) == 0; lo++)
        g->c[lo].ours = 1;
}

/* Removes the group's marked candidates whose writer is gone, and empties the group. */
static void s_flush(s_group *g, const char *root, char *err, size_t errlen)
{
    for (size_t i = 0; i < g->n; i++) {
        s_cand *c = &g->c[i];
        char path[8192], why[1024];
        struct stat st;
        snprintf(path, sizeof path, "%s/%s", g->dir, c->entry);
        if (c->ours && !s_alive(c->pid) && lstat(path, &st) == 0 && S_ISREG(st.st_mode) &&
            (!root || outroot_check(root, path, why, sizeof why) == 0)) {
            if (unlink(path) == 0) {
                g->removed++;
                log_info("removed %s: a temporary frame left by a writer that is no longer "
                         "running (pid %ld)", path, c->pid);
            } else if (errno != ENOENT) {
                s_fail(g, err, errlen, "%s: cannot remove: %s", path);
            }
        }
        free(c->entry);
    }
    g->n = 0;
}

long staletmp_clean(const char *pattern, int first, int last, const char *root, char *err,
                    size_t errlen)
{
    s_group g;
    memset(&g, 0, sizeof g);
    for (int f = first; f <= last; f++) {
        char path[4096];
        if (cli_format_path(pattern, f, path, sizeof path, err, errlen)) {
            g.bad = 1;
            break;
        }
        char dir[sizeof g.dir];
        const char *slash = strrchr(path, '/'), *name = slash ? slash + 1 : path;
        if (!slash) snprintf(dir, sizeof dir, ".");
        else snprintf(dir, sizeof dir, "%.*s", slash == path ? 1 : (int)(slash - path), path);
        if (f == first || strcmp(dir, g.dir) != 0) {
            s_flush(&g, root, err, errlen);
            snprintf(g.dir, sizeof g.dir, "%s", dir);
            s_scan(&g, err, errlen);
        }
        if (g.n) s_mark(&g, name);
    }
    s_flush(&g, root, err, errlen);
    free(g.c);
    return g.bad ? -1 : g.removed;
}
