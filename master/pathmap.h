/* pathmap.h: stf-master's --path-map FROM=TO: the submitter's path prefixes rewritten into the
 * master's own view of the same files, before any check or file I/O. */
#ifndef STF_PATHMAP_H
#define STF_PATHMAP_H
#include <stddef.h>

#define PATHMAP_MAX 32              /* --path-map options a master takes */

typedef struct {
    size_t n;
    char *from[PATHMAP_MAX], *to[PATHMAP_MAX];   /* absolute, no trailing '/' (but "/" itself) */
} pathmap_t;

void pathmap_init(pathmap_t *pm);
void pathmap_free(pathmap_t *pm);   /* NULL-safe; leaves it empty */

/* Adds one FROM=TO (both absolute paths; a trailing '/' is dropped). Returns 0, or -1 with a
 * one-line message (no '=', a relative side, a FROM given twice, too many). */
int pathmap_add(pathmap_t *pm, const char *spec, char *err, size_t errlen);

/* Rewrites path's prefix by the mapping whose FROM is the longest one that matches whole
 * components ("/mnt/a" maps "/mnt/a" and "/mnt/a/x", not "/mnt/ab"). Returns 1 with the
 * rewritten path in out, 0 when no FROM matches (out holds path), -1 when the result does not
 * fit in outlen. out may not be path. */
int pathmap_apply(const pathmap_t *pm, const char *path, char *out, size_t outlen);

#endif
