/* atomic_file.c: write-to-temporary, fsync, rename, fsync the directory: a crash at any moment
 * leaves either the old file or the whole new one under the real name. */
#include "common/atomic_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int atomic_file_tmp_name(const char *path, char *out, size_t outlen, char *err, size_t errlen)
{
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base) dot = base + strlen(base);
    int n = snprintf(out, outlen, "%.*s.%.*s.partial%s", (int)(base - path), path,
                     (int)(dot - base), base, dot);
    if (n < 0 || (size_t)n >= outlen) {
        snprintf(err, errlen, "%s: path too long for its temporary name", path);
        return -1;
    }
    return 0;
}

static int s_fsync_path(const char *path, int flags, char *err, size_t errlen)
{
    int fd = open(path, flags | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot open to sync: %s", path, strerror(errno));
        return -1;
    }
    int rc = fsync(fd);
    int e = errno;
    if (close(fd) && !rc) {
        rc = -1;
        e = errno;
    }
    if (rc) snprintf(err, errlen, "%s: fsync: %s", path, strerror(e));
    return rc ? -1 : 0;
}

int atomic_file_commit(const char *tmp, const char *path, char *err, size_t errlen)
{
    if (s_fsync_path(tmp, O_RDONLY, err, errlen)) goto fail;
    if (rename(tmp, path)) {
        snprintf(err, errlen, "%s: cannot rename %s into place: %s", path, tmp, strerror(errno));
        goto fail;
    }
    char dir[4096];
    const char *slash = strrchr(path, '/');
    if (!slash) snprintf(dir, sizeof dir, ".");
    else if (slash == path) snprintf(dir, sizeof dir, "/");
    else snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    return s_fsync_path(dir, O_RDONLY | O_DIRECTORY, err, errlen);
fail:
    unlink(tmp);
    return -1;
}
