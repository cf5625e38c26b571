/* module.c: module.h's loader. A module may be, in order: in the program's own folder (a
 * checkout's bin/), in the installed layout's PREFIX/lib/spacetime-farm/ beside the program's
 * PREFIX/bin/ (make install), then in the build tree's bin/ (tests and benchmarks; the Makefile
 * passes its path as STF_BUILD_BIN). */
#include "common/module.h"

#include <dlfcn.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#ifndef STF_BUILD_BIN
#define STF_BUILD_BIN ""
#endif

#define S_MAX_DIRS 3

/* Fills dirs with the folders to look in and returns how many. */
static int s_dirs(char dirs[S_MAX_DIRS][PATH_MAX])
{
    int nd = 0;
    char exe[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    char *slash = n > 0 ? (exe[n] = '\0', strrchr(exe, '/')) : NULL;
    if (slash) {
        *slash = '\0';
        if (strlen(exe) < PATH_MAX) strcpy(dirs[nd++], exe);
        if ((size_t)snprintf(dirs[nd], PATH_MAX, "%s/../lib/spacetime-farm", exe) < PATH_MAX) nd++;
    }
    if (STF_BUILD_BIN[0] && strlen(STF_BUILD_BIN) < PATH_MAX &&
        !(slash && strcmp(dirs[0], STF_BUILD_BIN) == 0))
        strcpy(dirs[nd++], STF_BUILD_BIN);
    return nd;
}

const void *module_load(const char *file, const char *symbol, char *why, size_t whylen)
{
    char dirs[S_MAX_DIRS][PATH_MAX], path[PATH_MAX];
    int nd = s_dirs(dirs);
    size_t used = 0;
    if (whylen) why[0] = '\0';
    for (int i = 0; i < nd; i++) {
        if ((size_t)snprintf(path, sizeof path, "%s/%s", dirs[i], file) >= sizeof path) continue;
        void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (h) {
            const void *sym = dlsym(h, symbol);
            if (!sym) snprintf(why, whylen, "%.300s: %.200s", path, dlerror());
            return sym;
        }
        if (used < whylen) {
            int k = snprintf(why + used, whylen - used, "%s%s", used ? "; " : "", dlerror());
            used += k > 0 ? (size_t)k : 0;
        }
    }
    if (nd == 0) snprintf(why, whylen, "/proc/self/exe: cannot read the program's path");
    return NULL;
}

int module_check(const char *file, char *err, size_t errlen)
{
    char dirs[S_MAX_DIRS][PATH_MAX], path[PATH_MAX];
    int nd = s_dirs(dirs);
    for (int i = 0; i < nd; i++)
        if ((size_t)snprintf(path, sizeof path, "%s/%s", dirs[i], file) < sizeof path &&
            access(path, R_OK) == 0)
            return 0;
    if (nd == 0) {
        snprintf(err, errlen, "/proc/self/exe: cannot read the program's path");
        return -1;
    }
    int k = snprintf(err, errlen, "no readable %s in ", file);
    for (int i = 0; i < nd && k >= 0 && (size_t)k < errlen; i++) {
        int m = snprintf(err + k, errlen - (size_t)k, "%s%s", i == 0 ? "" : i + 1 == nd ? " or " : ", ",
                         dirs[i]);
        k = m < 0 ? -1 : k + m;
    }
    return -1;
}
