/* hook.h: stf-master --on-job-end CMD: CMD run through /bin/sh when a job ends, with the job in
 * its environment, never waited for by the master's loop (children are reaped as they exit). */
#ifndef STF_HOOK_H
#define STF_HOOK_H
#include <stdint.h>

typedef struct hook hook_t;

/* cmd: the shell command (borrowed: it must outlive the hook). */
hook_t *hook_new(const char *cmd);
void hook_free(hook_t *h);       /* NULL-safe; leaves running hooks running */

/* Starts cmd for a job that ended, with STF_JOB (its id), STF_STATE (done, failed or
 * cancelled), STF_EXIT (the code stf wait exits with for it: 0, 3 or 4) and STF_MESSAGE in its
 * environment, stdin from /dev/null, stdout and stderr the master's. Returns 0 once it is
 * started, -1 (logged) if it could not be. */
int hook_run(hook_t *h, uint64_t job, int state, const char *message);

/* Reaps hooks that exited, logging each that failed (exit code or signal). Never blocks. */
void hook_reap(hook_t *h);

#endif
