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

/* Opens the module file in dir; returns the handle, or NULL with the reason in why. */
static void *s_open_in(const char *dir, char *why, size_t whylen)
{
    char path[PATH_MAX];
    if ((size_t)snprintf(path, sizeof path, "%s/%s", dir, IMAGE_MODULE_FILE) >= sizeof path) {
        snprintf(why, whylen, "%s/%s: path too long", dir, IMAGE_MODULE_FILE);
        return NULL;
    }
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) snprintf(why, whylen, "%s", dlerror());
    return h;
}

/* Loads the module from the program's own folder, else from the build tree's bin/. */
static void s_load(void)
{
    char exe[PATH_MAX], why1[240] = "", why2[240] = "";
    void *h = NULL;
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    char *slash = n > 0 ? (exe[n] = '\0', strrchr(exe, '/')) : NULL;
    if (slash) {
        *slash = '\0';
        h = s_open_in(exe, why1, sizeof why1);
    } else {
        snprintf(why1, sizeof why1, "/proc/self/exe: cannot read the program's path");
    }
    if (!h && STF_BUILD_BIN[0]) h = s_open_in(STF_BUILD_BIN, why2, sizeof why2);
    if (!h) {
        snprintf(s_why, sizeof s_why, "%s%s%s", why1, why2[0] ? "; " : "", why2);
        return;
    }
    /* The handle stays open for the process's life: OpenImageIO keeps threads and caches. */
    if (!(s_mod = dlsym(h, IMAGE_MODULE_SYMBOL)))
        snprintf(s_why, sizeof s_why, "%s: %s", IMAGE_MODULE_FILE, dlerror());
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
    char dirs[2][PATH_MAX], path[PATH_MAX];
    int nd = 0;
    ssize_t n = readlink("/proc/self/exe", dirs[0], sizeof dirs[0] - 1);
    char *slash = n > 0 ? (dirs[0][n] = '\0', strrchr(dirs[0], '/')) : NULL;
    if (slash) {
        *slash = '\0';
        nd = 1;
    }
    if (STF_BUILD_BIN[0] && strlen(STF_BUILD_BIN) < sizeof dirs[1] &&
        !(nd == 1 && strcmp(dirs[0], STF_BUILD_BIN) == 0))
        strcpy(dirs[nd++], STF_BUILD_BIN);
    for (int i = 0; i < nd; i++)
        if ((size_t)snprintf(path, sizeof path, "%s/%s", dirs[i], IMAGE_MODULE_FILE) < sizeof path &&
            access(path, R_OK) == 0)
            return 0;
    snprintf(err, errlen, "cannot load the OpenImageIO module: no readable %s in %s%s%s",
             IMAGE_MODULE_FILE, nd > 0 ? dirs[0] : "the program's folder", nd > 1 ? " or " : "",
             nd > 1 ? dirs[1] : "");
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
