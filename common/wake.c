/* wake.c: the self-pipe of wake.h. */
#include "common/wake.h"
#include "common/log.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

void wake_init(wake_t *w)
{
    w->fd[0] = w->fd[1] = -1;
}

int wake_open(wake_t *w, char *err, size_t errlen)
{
    if (pipe(w->fd)) {
        snprintf(err, errlen, "pipe: %s", strerror(errno));
        wake_init(w);
        return -1;
    }
    for (int i = 0; i < 2; i++) {
        int fl = fcntl(w->fd[i], F_GETFL);
        if (fl < 0 || fcntl(w->fd[i], F_SETFL, fl | O_NONBLOCK) < 0) {
            snprintf(err, errlen, "fcntl: %s", strerror(errno));
            wake_close(w);
            return -1;
        }
    }
    return 0;
}

void wake_close(wake_t *w)
{
    for (int i = 0; i < 2; i++)
        if (w->fd[i] >= 0) close(w->fd[i]);
    wake_init(w);
}

int wake_fd(const wake_t *w)
{
    return w->fd[0];
}

void wake_signal(wake_t *w, const char *who)
{
    char c = 1;
    if (write(w->fd[1], &c, 1) < 0 && errno != EAGAIN)
        log_error("%s: wake-up pipe: %s", who, strerror(errno));
}

void wake_drain(wake_t *w)
{
    char buf[64];
    while (read(w->fd[0], buf, sizeof buf) > 0) {}
}
