/* thread.c: helper threads that never take SIGINT/SIGTERM, so that the signals interrupt the
 * main loop's poll instead of landing in a thread that does not look at the stop flag. */
#include "common/thread.h"

void thread_block_signals(sigset_t *old)
{
    sigset_t block;
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &block, old);
}

void thread_unblock_signals(const sigset_t *old)
{
    pthread_sigmask(SIG_SETMASK, old, NULL);
}

int thread_start(pthread_t *t, void *(*fn)(void *), void *arg)
{
    sigset_t old;
    thread_block_signals(&old);
    int rc = pthread_create(t, NULL, fn, arg);
    thread_unblock_signals(&old);
    return rc;
}
