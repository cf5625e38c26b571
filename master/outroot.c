/* outroot.c: the output-root check (realpath of the deepest existing ancestor, plus a lexical
 * check of the part that does not exist yet), and the directory of a frame opened beneath the
 * root's descriptor, one component at a time, following no symlink. */
#include "master/outroot.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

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

/* outroot_check's work: also the directory of path relative to root ("" for root itself) into
 * rel, as the walk beneath the root's descriptor will take it: the real path of the deepest
 * existing ancestor, then the part not created yet. */
static int s_relative(const char *root, const char *path, char *rel, size_t rellen, char *err,
                      size_t errlen)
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
    size_t skip = !ok ? 0 : strlen(root) == 1 ? 1 : strlen(root) + (real[strlen(root)] == '/');
    int n2 = ok ? snprintf(rel, rellen, "%s%s", real + skip, full + rest) : 0;
    if (ok && (n2 < 0 || (size_t)n2 >= rellen)) {
        snprintf(err, errlen, "%.200s...: path too long", path);
        free(real);
        return -1;
    }
    /* The resolved folder is named only when a symlink or ".." made it another. */
    if (!ok && strcmp(dir, real))
        snprintf(err, errlen, "%s: outside the output root %s (the master's --out-root; %s is %s)",
                 path, root, dir, real);
    else if (!ok)
        snprintf(err, errlen, "%s: outside the output root %s (the master's --out-root)", path, root);
    free(real);
    return ok ? 0 : -1;
}

int outroot_check(const char *root, const char *path, char *err, size_t errlen)
{
    char rel[PATH_MAX];
    return s_relative(root, path, rel, sizeof rel, err, errlen);
}

int outroot_open(const char *root, char *err, size_t errlen)
{
    int fd = open(root, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) snprintf(err, errlen, "--out-root %s: %s", root, strerror(errno));
    return fd;
}

/* Walks rel (a directory below the root, from s_relative) from rootfd one component at a time
 * with O_NOFOLLOW, making what is missing when create is set. Returns the deepest directory
 * reached (*missing = 1 when it is not the whole of rel, which only happens without create), or
 * -1 with a message for path and errno set. */
static int s_walk(int rootfd, const char *root, const char *path, char *rel, int create,
                  int *missing, char *err, size_t errlen)
{
    *missing = 0;
    int fd = openat(rootfd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot open the output root %s: %s", path, root, strerror(errno));
        return -1;
    }
    /* Whatever is renamed or linked meanwhile, each step stays inside the directory the last one
     * opened, and a symlink is never followed. */
    for (char *c = rel, *next; *c; c = next) {
        next = c + strcspn(c, "/");
        if (*next) *next++ = 0;
        if (!*c || !strcmp(c, ".")) continue;
        int sub = openat(fd, c, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
        if (sub < 0 && errno == ENOENT && !create) {
            *missing = 1;
            return fd;
        }
        if (sub < 0 && errno == ENOENT && (mkdirat(fd, c, 0777) == 0 || errno == EEXIST))
            sub = openat(fd, c, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
        int e = errno;
        close(fd);
        if (sub < 0) {
            snprintf(err, errlen, "%s: %s below the output root %s: %s", path, c, root,
                     e == ELOOP ? "a symlink (refused)" : strerror(e));
            errno = e;
            return -1;
        }
        fd = sub;
    }
    return fd;
}

int outroot_open_parent(int rootfd, const char *root, const char *path, const char **name,
                        char *err, size_t errlen)
{
    char rel[PATH_MAX];
    int missing;
    if (s_relative(root, path, rel, sizeof rel, err, errlen)) return -1;
    *name = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    return s_walk(rootfd, root, path, rel, 1, &missing, err, errlen);
}

int outroot_check_writable(int rootfd, const char *root, const char *path, char *err,
                           size_t errlen)
{
    char rel[PATH_MAX], probe[64];
    int missing, e = 0;
    if (s_relative(root, path, rel, sizeof rel, err, errlen)) return -1;
    const char *name = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    int fd = s_walk(rootfd, root, path, rel, 0, &missing, err, errlen);
    if (fd < 0 && errno != ELOOP) snprintf(err, errlen, "%s: cannot write: %s", path, strerror(errno));
    if (fd < 0) return -1;
    /* As cli_check_writable, but beneath the root's descriptor: an existing file is opened for
     * writing (not truncated), else a probe file is made in its directory, or a probe directory
     * where the first missing directory will go. A symlink at the file's name counts as no file:
     * the frame's rename replaces it. */
    struct stat st;
    int exists = !missing && fstatat(fd, name, &st, AT_SYMLINK_NOFOLLOW) == 0 && !S_ISLNK(st.st_mode);
    if (exists && S_ISDIR(st.st_mode)) {
        close(fd);
        snprintf(err, errlen, "%s: cannot write: is a directory", path);
        return -1;
    }
    if (exists) {
        int f = openat(fd, name, O_WRONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC);
        if (f < 0) e = errno;
        else close(f);
    } else {
        static unsigned counter;
        snprintf(probe, sizeof probe, ".stf-probe-%ld-%u", (long)getpid(), counter++);
        int rc;
        if (missing) {
            rc = mkdirat(fd, probe, 0700);
        } else {
            int f = openat(fd, probe, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
            rc = f < 0 ? -1 : close(f);
        }
        if (rc) e = errno;
        else if (unlinkat(fd, probe, missing ? AT_REMOVEDIR : 0)) e = errno;
    }
    close(fd);
    if (!e) return 0;
    snprintf(err, errlen, "%s: cannot write: %s", path, strerror(e));
    return -1;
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
