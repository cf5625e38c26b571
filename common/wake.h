/* wake.h: a self-pipe by which a helper thread wakes a main loop's poll (the master's dynamics
 * thread and its HTTP threads). Both ends are non-blocking: a wake never blocks its thread and
 * a drain never waits. */
#ifndef STF_WAKE_H
#define STF_WAKE_H
#include <stddef.h>

typedef struct {
    int fd[2];              /* read end, write end; -1 when closed */
} wake_t;

/* Opens the pipe. Returns 0, or -1 with a message (w is then closed). */
int wake_open(wake_t *w, char *err, size_t errlen);

/* Closes both ends; safe on a closed or zeroed-then-wake_init'ed w. */
void wake_close(wake_t *w);

/* Marks w closed (both ends -1), so that wake_close is safe before wake_open. */
void wake_init(wake_t *w);

/* The end to poll for reading. */
int wake_fd(const wake_t *w);

/* From any thread: wakes the poll. A full pipe already holds a wake-up; any other failure is
 * logged (as "WHO: wake-up pipe: why"), and costs only latency if the loop also looks on every
 * turn. */
void wake_signal(wake_t *w, const char *who);

/* From the polling thread: empties the pipe, before it looks at what the wake-ups were for. */
void wake_drain(wake_t *w);

#endif
