/* pathmap.c: prefix rewriting of submitted paths (stf-master --path-map), as Flamenco's
 * two-way variables do it: longest matching prefix, whole path components only. */
#include "master/pathmap.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/xalloc.h"

void pathmap_init(pathmap_t *pm)
{
    memset(pm, 0, sizeof *pm);
}

void pathmap_free(pathmap_t *pm)
{
    if (!pm) return;
    for (size_t i = 0; i < pm->n; i++) {
        free(pm->from[i]);
        free(pm->to[i]);
    }
    pathmap_init(pm);
}

/* A copy of s[0 .. n) without trailing slashes, "/" itself kept. */
static char *s_trimmed(const char *s, size_t n)
{
    while (n > 1 && s[n - 1] == '/') n--;
    char *c = xmalloc(n + 1);
    memcpy(c, s, n);
    c[n] = '\0';
    return c;
}

int pathmap_add(pathmap_t *pm, const char *spec, char *err, size_t errlen)
{
    const char *eq = strchr(spec, '=');
    if (!eq) {
        snprintf(err, errlen, "--path-map %s: expected FROM=TO", spec);
        return -1;
    }
    if (spec[0] != '/' || eq[1] != '/') {
        snprintf(err, errlen, "--path-map %s: FROM and TO must both be absolute paths", spec);
        return -1;
    }
    if (pm->n == PATHMAP_MAX) {
        snprintf(err, errlen, "--path-map: at most %d mappings", PATHMAP_MAX);
        return -1;
    }
    char *from = s_trimmed(spec, (size_t)(eq - spec)), *to = s_trimmed(eq + 1, strlen(eq + 1));
    for (size_t i = 0; i < pm->n; i++)
        if (strcmp(pm->from[i], from) == 0) {
            snprintf(err, errlen, "--path-map: %s is mapped twice", from);
            free(from);
            free(to);
            return -1;
        }
    pm->from[pm->n] = from;
    pm->to[pm->n] = to;
    pm->n++;
    return 0;
}

/* Length of from when it is a prefix of path at a component boundary, else 0. */
static size_t s_match(const char *from, const char *path)
{
    size_t n = strlen(from);
    if (strcmp(from, "/") == 0) return path[0] == '/' ? 1 : 0;
    if (strncmp(from, path, n) != 0 || (path[n] != '\0' && path[n] != '/')) return 0;
    return n;
}

int pathmap_apply(const pathmap_t *pm, const char *path, char *out, size_t outlen)
{
    size_t best = 0, bi = 0;
    for (size_t i = 0; i < pm->n; i++) {
        size_t n = s_match(pm->from[i], path);
        if (n > best) {
            best = n;
            bi = i;
        }
    }
    const char *to = best ? pm->to[bi] : "", *rest = path + best;
    /* "/" as TO, or as FROM: no doubled slash at the seam. */
    if (best && strcmp(to, "/") == 0 && rest[0] == '/') to = "";
    if (best && strcmp(pm->from[bi], "/") == 0 && strcmp(to, "/") != 0) rest = path;
    int k = snprintf(out, outlen, "%s%s", to, rest);
    if (k < 0 || (size_t)k >= outlen) return -1;
    return best ? 1 : 0;
}
