/* image.c: image.h's functions, forwarded to the OpenImageIO module (bin/stf-oiio.so), which is
 * loaded on first use. OpenImageIO pulls in some 240 shared libraries whose relocation costs a
 * quarter of a second at start-up; linked into the programs, every `stf status` paid that, and a
 * rendering process paid it before its first sample. */
#include "common/image.h"
#include "common/image_module.h"
#include "common/thread.h"

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

/* The build tree's bin/ (the Makefile passes it), where tests and benchmarks find the module. */
#ifndef STF_BUILD_BIN
#define STF_BUILD_BIN ""
#endif

static pthread_once_t s_once = PTHREAD_ONCE_INIT;
static const image_module_t *s_mod;
static char s_why[512];             /* why loading failed, when s_mod is NULL */

/* Where the module may be, in order: the program's own folder (a checkout's bin/), the
 * installed layout's PREFIX/lib/spacetime-farm/ beside the program's PREFIX/bin/ (make install),
 * then the build tree's bin/ (tests and benchmarks). Fills dirs and returns how many. */
#define S_MAX_DIRS 3
static int s_module_dirs(char dirs[S_MAX_DIRS][PATH_MAX])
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

/* Loads the module from the first of s_module_dirs that has one. */
static void s_load(void)
{
    char dirs[S_MAX_DIRS][PATH_MAX], path[PATH_MAX];
    int nd = s_module_dirs(dirs);
    size_t used = 0;
    s_why[0] = '\0';
    for (int i = 0; i < nd; i++) {
        if ((size_t)snprintf(path, sizeof path, "%s/%s", dirs[i], IMAGE_MODULE_FILE) >= sizeof path)
            continue;
        void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (h) {
            /* The handle stays open for the process's life: OpenImageIO keeps threads and
             * caches. */
            if (!(s_mod = dlsym(h, IMAGE_MODULE_SYMBOL)))
                snprintf(s_why, sizeof s_why, "%.300s: %.200s", path, dlerror());
            return;
        }
        if (used < sizeof s_why) {
            int k = snprintf(s_why + used, sizeof s_why - used, "%s%s", used ? "; " : "", dlerror());
            used += k > 0 ? (size_t)k : 0;
        }
    }
    if (nd == 0) snprintf(s_why, sizeof s_why, "/proc/self/exe: cannot read the program's path");
}

/* The module, or NULL with a one-line message in err. */
static const image_module_t *s_module(char *err, size_t errlen)
{
    pthread_once(&s_once, s_load);
    if (!s_mod) snprintf(err, errlen, "cannot load the OpenImageIO module: %s", s_why);
    return s_mod;
}

int image_load(char *err, size_t errlen)
{
    return s_module(err, errlen) ? 0 : -1;
}

static void *s_preload_run(void *arg)
{
    (void)arg;
    pthread_once(&s_once, s_load);
    return NULL;
}

static pthread_t s_preloader;
static int s_preloading;

void image_preload_wait(void)
{
    if (s_preloading) pthread_join(s_preloader, NULL);
    s_preloading = 0;
}

void image_preload(void)
{
    /* Once until image_preload_wait (a module already loaded makes the thread return at once);
     * a failure to start only means loading on first use instead. */
    if (s_preloading) return;
    if (thread_start(&s_preloader, s_preload_run, NULL) != 0) return;
    s_preloading = 1;
}

int image_check(char *err, size_t errlen)
{
    char dirs[S_MAX_DIRS][PATH_MAX], path[PATH_MAX];
    int nd = s_module_dirs(dirs);
    for (int i = 0; i < nd; i++)
        if ((size_t)snprintf(path, sizeof path, "%s/%s", dirs[i], IMAGE_MODULE_FILE) < sizeof path &&
            access(path, R_OK) == 0)
            return 0;
    int k = snprintf(err, errlen, "cannot load the OpenImageIO module: no readable %s in ",
                     IMAGE_MODULE_FILE);
    for (int i = 0; i < nd && k >= 0 && (size_t)k < errlen; i++) {
        int m = snprintf(err + k, errlen - (size_t)k, "%s%s", i == 0 ? "" : i + 1 == nd ? " or " : ", ",
                         dirs[i]);
        k = m < 0 ? -1 : k + m;
    }
    if (nd == 0) snprintf(err, errlen, "cannot load the OpenImageIO module: /proc/self/exe: cannot read the program's path");
    return -1;
}

int image_write(const char *path, int w, int h, const float *rgba, const image_meta_t *meta,
                char *err, size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->write(path, w, h, rgba, meta, err, errlen) : -1;
}

int image_read(const char *path, int *w, int *h, float **rgba, char *err, size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->read(path, w, h, rgba, err, errlen) : -1;
}

int image_read_meta_int(const char *path, const char *name, int *value, char *err, size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->read_meta_int(path, name, value, err, errlen) : -1;
}

int image_read_meta_str(const char *path, const char *name, char *out, size_t outlen, char *err,
                        size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->read_meta_str(path, name, out, outlen, err, errlen) : -1;
}

int image_downscale(int w, int h, const float *rgba, int max_edge, int *ow, int *oh, float **out,
                    char *err, size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->downscale(w, h, rgba, max_edge, ow, oh, out, err, errlen) : -1;
}

int image_png_memory(int w, int h, const float *rgba, unsigned char **png, size_t *len, char *err,
                     size_t errlen)
{
    const image_module_t *m = s_module(err, errlen);
    return m ? m->png_memory(w, h, rgba, png, len, err, errlen) : -1;
}
