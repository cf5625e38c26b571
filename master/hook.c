/* hook.c: the --on-job-end command, spawned with posix_spawn (no fork of a process with ZeroMQ
 * threads) and reaped without blocking. */
#include "master/hook.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/log.h"
#include "common/xalloc.h"
#include "protocol/proto.h"

extern char **environ;

struct hook {
    const char *cmd;
    struct s_child { pid_t pid; uint64_t job; } *run;   /* hooks not reaped yet */
    size_t nrun, caprun;
};

hook_t *hook_new(const char *cmd)
{
    hook_t *h = xcalloc(1, sizeof *h);
    h->cmd = cmd;
    return h;
}

void hook_free(hook_t *h)
{
    if (!h) return;
    free(h->run);
    free(h);
}

/* "NAME=value" in a new string. */
static char *s_env(const char *name, const char *value)
{
    size_t n = strlen(name) + strlen(value) + 2;
    char *e = xmalloc(n);
    snprintf(e, n, "%s=%s", name, value);
    return e;
}

int hook_run(hook_t *h, uint64_t job, int state, const char *message)
{
    static const char *const names[PROTO_JOB_END] = {"queued", "running", "done", "failed",
                                                     "cancelled"};
    /* The codes stf wait exits with for a job that ended so. */
    int code = state == PROTO_JOB_DONE ? STF_EXIT_OK
               : state == PROTO_JOB_CANCELLED ? STF_EXIT_JOB_CANCELLED : STF_EXIT_JOB_FAILED;
    char id[32], ex[16];
    snprintf(id, sizeof id, "%llu", (unsigned long long)job);
    snprintf(ex, sizeof ex, "%d", code);
    size_t n = 0;
    while (environ[n]) n++;
    char **env = xcalloc(n + 5, sizeof *env);
    size_t k = 0;
    for (size_t i = 0; i < n; i++)
        if (strncmp(environ[i], "STF_JOB=", 8) && strncmp(environ[i], "STF_STATE=", 10) &&
            strncmp(environ[i], "STF_EXIT=", 9) && strncmp(environ[i], "STF_MESSAGE=", 12))
            env[k++] = environ[i];
    char *mine[4] = {s_env("STF_JOB", id),
                     s_env("STF_STATE", state >= 0 && state < PROTO_JOB_END ? names[state] : "unknown"),
                     s_env("STF_EXIT", ex), s_env("STF_MESSAGE", message ? message : "")};
    for (int i = 0; i < 4; i++) env[k++] = mine[i];
    env[k] = NULL;
    char *argv[] = {"sh", "-c", (char *)h->cmd, NULL};
    posix_spawn_file_actions_t fa;
    pid_t pid = -1;
    int rc = posix_spawn_file_actions_init(&fa);
    if (rc == 0) {
        rc = posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
        if (rc == 0) rc = posix_spawn(&pid, "/bin/sh", &fa, NULL, argv, env);
        posix_spawn_file_actions_destroy(&fa);
    }
    for (int i = 0; i < 4; i++) free(mine[i]);
    free(env);
    if (rc) {
        log_error("--on-job-end for job %llu: cannot start /bin/sh: %s", (unsigned long long)job,
                  strerror(rc));
        return -1;
    }
    log_info("--on-job-end for job %llu (%s): started, pid %d", (unsigned long long)job,
             names[state], (int)pid);
    if (h->nrun == h->caprun) {
        h->caprun = h->caprun ? 2 * h->caprun : 8;
        h->run = xrealloc(h->run, h->caprun * sizeof *h->run);
    }
    h->run[h->nrun].pid = pid;
    h->run[h->nrun].job = job;
    h->nrun++;
    return 0;
}

void hook_reap(hook_t *h)
{
    for (size_t i = 0; i < h->nrun;) {
        int st;
        pid_t r = waitpid(h->run[i].pid, &st, WNOHANG);
        if (r == 0 || (r < 0 && errno == EINTR)) {
            i++;
            continue;
        }
        if (r > 0 && WIFEXITED(st) && WEXITSTATUS(st) != 0)
            log_warn("--on-job-end for job %llu failed: exit %d", (unsigned long long)h->run[i].job,
                     WEXITSTATUS(st));
        else if (r > 0 && WIFSIGNALED(st))
            log_warn("--on-job-end for job %llu failed: killed by signal %d",
                     (unsigned long long)h->run[i].job, WTERMSIG(st));
        h->run[i] = h->run[--h->nrun];
    }
}
