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

#ifdef __cplusplus
}
#endif
#endif
