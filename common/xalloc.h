/* xalloc.h: the one aborting allocation family (Redis' zmalloc idea).
 * Out of memory is not recoverable for a renderer; every other error is returned. */
#ifndef STF_XALLOC_H
#define STF_XALLOC_H
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

void *xmalloc(size_t n);
void *xcalloc(size_t count, size_t size);
void *xrealloc(void *p, size_t n);
char *xstrdup(const char *s);

/* This machine's physical memory in bytes, or 0 when the system does not say: the one place
 * the bounds that scale with memory (a frame's size, a cache's points, the files kept) ask. */
unsigned long long xalloc_machine_bytes(void);

#ifdef __cplusplus
}
#endif
#endif
