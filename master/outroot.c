/* outroot.c: the output-root check: realpath of the deepest existing ancestor, plus a lexical
 * check of the part that does not exist yet. */
#include "master/outroot.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "master/cli.h"
#include "common/xalloc.h"

char *outroot_resolve(const char *dir, char *err, size_t errlen)
{
    char *real = realpath(dir, NULL);
    struct stat st;
    if (!real || stat(real, &st) || !S_ISDIR(st.st_mode)) {
        snprintf(err, errlen, "--out-root %s: %s", dir, real ? "not a directory" : strerror(errno));
        free(real);
        return NULL;
    }
    return real;
}

/* 1 if real is root or below it. */
static int s_under(const char *root, const char *real)
{
    size_t n = strlen(root);
    if (n == 1 && root[0] == '/') return real[0] == '/';
    return strncmp(real, root, n) == 0 && (real[n] == '/' || real[n] == 0);
}

int outroot_check(const char *root, const char *path, char *err, size_t errlen)
{
    char full[PATH_MAX];
    int n = path[0] == '/' ? snprintf(full, sizeof full, "%s", path)
                           : snprintf(full, sizeof full, "%s/%s", root, path);
    if (n < 0 || (size_t)n >= sizeof full) {
        snprintf(err, errlen, "%.200s...: path too long", path);
        return -1;
    }
    char *slash = strrchr(full, '/');
    const char *base = slash + 1;
    if (!*base || strcmp(base, ".") == 0 || strcmp(base, "..") == 0) {
        snprintf(err, errlen, "%s: not a file name", path);
        return -1;
    }
    /* full becomes the directory; walk up until a component exists. */
    if (slash == full) slash[1] = 0;
    else *slash = 0;
    char dir[PATH_MAX];
    snprintf(dir, sizeof dir, "%s", full);
    size_t rest = strlen(dir);   /* dir[rest..] (in full) does not exist */
    struct stat st;
    /* ENOTDIR: a file where a directory goes; the writability check says so, as for any job. */
    while (lstat(dir, &st) != 0) {
        if (errno != ENOENT && errno != ENOTDIR) {
            snprintf(err, errlen, "%s: cannot check: %s: %s", path, dir, strerror(errno));
            return -1;
        }
        char *up = strrchr(dir, '/');
        if (!up) break;
        if (up == dir) up[1] = 0;
        else *up = 0;
        rest = strlen(dir);
    }
    /* The part that does not exist yet is created by mkdir: ".." there would climb out. */
    for (const char *c = full + rest; *c;) {
        while (*c == '/') c++;
        size_t len = strcspn(c, "/");
        if (len == 2 && c[0] == '.' && c[1] == '.') {
            snprintf(err, errlen, "%s: outside the output root %s (\"..\" below %s)", path, root, dir);
            return -1;
        }
        c += len;
    }
    char *real = realpath(dir, NULL);
    if (!real) {
        snprintf(err, errlen, "%s: cannot resolve %s: %s", path, dir, strerror(errno));
        return -1;
    }
    int ok = s_under(root, real);
    /* The resolved folder is named only when a symlink or ".." made it another. */
    if (!ok && strcmp(dir, real))
        snprintf(err, errlen, "%s: outside the output root %s (the master's --out-root; %s is %s)",
                 path, root, dir, real);
    else if (!ok)
        snprintf(err, errlen, "%s: outside the output root %s (the master's --out-root)", path, root);
    free(real);
    return ok ? 0 : -1;
}

int outroot_check_pattern(const char *root, const char *pattern, int first, int last, char *err,
                          size_t errlen)
{
    char path[PATH_MAX];
    int frames[2] = {first, last};
    for (int i = 0; i < 2; i++)
        if (cli_format_path(pattern, frames[i], path, sizeof path, err, errlen) ||
            outroot_check(root, path, err, errlen))
            return -1;
    return 0;
}
