/* thread.h: starting the helper threads of a daemon (the master's dynamics thread, its ZAP
 * handler) so that SIGINT and SIGTERM always reach the main thread, the one that polls. */
#ifndef STF_THREAD_H
#define STF_THREAD_H
#include <pthread.h>

#include <signal.h>

/* pthread_create with SIGINT and SIGTERM blocked in the new thread (the caller's mask is
 * restored). Returns 0 or pthread_create's error number. */
int thread_start(pthread_t *t, void *(*fn)(void *), void *arg);

/* For threads a library starts (libmicrohttpd's): blocks SIGINT and SIGTERM in the calling
 * thread, whose mask they inherit, keeping its mask in *old for thread_unblock_signals. */
void thread_block_signals(sigset_t *old);
void thread_unblock_signals(const sigset_t *old);

#endif
