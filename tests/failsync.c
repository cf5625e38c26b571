/* tests/failsync.c: an LD_PRELOAD library for the end-to-end tests: while the file named by
 * $STF_FAILSYNC exists, fsync and fdatasync of a file whose path ends in $STF_FAILSYNC_SUFFIX
 * (default "-wal", SQLite's write-ahead log) fail with EIO, as a dying disk would; otherwise
 * they are the system calls. Each failure is counted in $STF_FAILSYNC.count (one line each). */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/syscall.h>
#include <unistd.h>

int fsync(int fd);
int fdatasync(int fd);

/* 1 if a sync of fd is to fail now. */
static int s_fail(int fd)
{
    const char *flag = getenv("STF_FAILSYNC");
    const char *suffix = getenv("STF_FAILSYNC_SUFFIX");
    if (!suffix) suffix = "-wal";
    if (!flag || access(flag, F_OK)) return 0;
    char link[64], path[PATH_MAX];
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    ssize_t n = readlink(link, path, sizeof path - 1);
    if (n < 0) return 0;
    path[n] = 0;
    size_t ls = strlen(suffix);
    if ((size_t)n < ls || strcmp(path + n - ls, suffix)) return 0;
    char count[PATH_MAX];
    snprintf(count, sizeof count, "%s.count", flag);
    int c = open(count, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
    if (c >= 0) {
        if (write(c, "1\n", 2) != 2) { /* the count is only a help for the test's message */ }
        close(c);
    }
    return 1;
}

int fsync(int fd)
{
    if (s_fail(fd)) {
        errno = EIO;
        return -1;
    }
    return (int)syscall(SYS_fsync, fd);
}

int fdatasync(int fd)
{
    if (s_fail(fd)) {
        errno = EIO;
        return -1;
    }
    return (int)syscall(SYS_fdatasync, fd);
}
