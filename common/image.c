/* image.c: image.h's functions, forwarded to the OpenImageIO module (bin/stf-oiio.so), which is
 * loaded on first use. OpenImageIO pulls in some 240 shared libraries whose relocation costs a
 * quarter of a second at start-up; linked into the programs, every `stf status` paid that, and a
 * rendering process paid it before its first sample. */
#include "common/image.h"
#include "common/image_module.h"
#include "common/module.h"
#include "common/thread.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

static pthread_once_t s_once = PTHREAD_ONCE_INIT;
static const image_module_t *s_mod;
static char s_why[512];             /* why loading failed, when s_mod is NULL */

static void s_load(void)
{
    s_mod = module_load(IMAGE_MODULE_FILE, IMAGE_MODULE_SYMBOL, s_why, sizeof s_why);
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
    char why[600];
    if (module_check(IMAGE_MODULE_FILE, why, sizeof why) == 0) return 0;
    snprintf(err, errlen, "cannot load the OpenImageIO module: %s", why);
    return -1;
}

/* 1 if path's extension is a format the module writes (.exr, .png, any case); checked before
 * anything is created, so that such a path leaves nothing behind. */
static int s_supported(const char *path)
{
    const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
    return dot && (!slash || dot > slash) && (!strcasecmp(dot, ".exr") || !strcasecmp(dot, ".png"));
}

/* 1 if path ends in .exr (any case). */
static int s_is_exr(const char *path)
{
    const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
    return dot && (!slash || dot > slash) && !strcasecmp(dot, ".exr");
}

int image_write_frame_at(int dirfd, const char *name, const char *path, const image_frame_t *f,
                         const image_meta_t *meta, char *err, size_t errlen)
{
    static atomic_uint counter;
    const image_module_t *m = s_module(err, errlen);
    if (!m) return -1;
    if (!s_supported(path)) {
        snprintf(err, errlen, "%s: unsupported image format (use .exr or .png)", path);
        return -1;
    }
    if ((f->deep || (f->layers && f->layers->n > 0)) && !s_is_exr(path)) {
        snprintf(err, errlen, "%s: %s need an .exr file", path, f->deep ? "deep samples" : "extra channels");
        return -1;
    }
    char tmp[NAME_MAX + 64], target[64];
    int fd = -1;
    for (int attempt = 0; attempt < 100 && fd < 0; attempt++) {
        snprintf(tmp, sizeof tmp, "%s" IMAGE_TMP_TAG ".%ld.%u", name, (long)getpid(),
                 atomic_fetch_add(&counter, 1u));
        fd = openat(dirfd, tmp, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0666);
        if (fd < 0 && errno != EEXIST) break;
    }
    if (fd < 0) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    /* OpenImageIO's writers open files by name; this name is the descriptor's own file, which no
     * one can swap for a link as one could the temporary's name. */
    snprintf(target, sizeof target, "/proc/self/fd/%d", fd);
    int rc = m->write_to(target, path, f, meta, err, errlen);
    /* On disk before the rename, and the rename on disk after it: a master that resumes a job
     * after a crash takes a frame under its name for written, so it must never be a truncated
     * one (the rename alone orders nothing against a power cut). */
    const char *what = NULL;
    if (!rc && fsync(fd)) what = "fsync of the temporary file";
    if (close(fd) && !rc && !what) what = "close of the temporary file";
    if (!rc && !what && renameat(dirfd, tmp, dirfd, name)) what = "rename from temporary file";
    if (rc || what) {
        if (what) snprintf(err, errlen, "%s: %s: %s", path, what, strerror(errno));
        unlinkat(dirfd, tmp, 0);
        return -1;
    }
    if (fsync(dirfd)) {
        snprintf(err, errlen, "%s: fsync of its directory: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

int image_remove_temporaries_at(int dirfd, const char *name, char *err, size_t errlen)
{
    char prefix[NAME_MAX + 64];
    int n = snprintf(prefix, sizeof prefix, "%s" IMAGE_TMP_TAG ".%ld.", name, (long)getpid());
    if (n < 0 || (size_t)n >= sizeof prefix) {
        snprintf(err, errlen, "%.200s...: name too long", name);
        return -1;
    }
    /* A descriptor of its own for the listing: closedir closes it, not dirfd. */
    int fd = openat(dirfd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
    if (!d) {
        snprintf(err, errlen, "%s: cannot list its folder: %s", name, strerror(errno));
        if (fd >= 0) close(fd);
        return -1;
    }
    int removed = 0, bad = 0;
    struct dirent *e;
    errno = 0;
    while ((e = readdir(d))) {
        const char *num = e->d_name + n;
        if (strncmp(e->d_name, prefix, (size_t)n) != 0 || !*num ||
            strspn(num, "0123456789") != strlen(num))
            continue;
        if (unlinkat(dirfd, e->d_name, 0) == 0) {
            removed++;
        } else if (errno != ENOENT && !bad) {
            snprintf(err, errlen, "%s: cannot remove: %s", e->d_name, strerror(errno));
            bad = 1;
        }
        errno = 0;
    }
    if (errno && !bad) {
        snprintf(err, errlen, "%s: cannot list its folder: %s", name, strerror(errno));
        bad = 1;
    }
    closedir(d);
    return bad ? -1 : removed;
}

int image_write_at(int dirfd, const char *name, const char *path, int w, int h, const float *rgba,
                   const image_meta_t *meta, char *err, size_t errlen)
{
    image_frame_t f = {w, h, rgba, NULL, NULL};
    return image_write_frame_at(dirfd, name, path, &f, meta, err, errlen);
}

int image_write(const char *path, int w, int h, const float *rgba, const image_meta_t *meta,
                char *err, size_t errlen)
{
    image_frame_t f = {w, h, rgba, NULL, NULL};
    return image_write_frame(path, &f, meta, err, errlen);
}

int image_write_frame(const char *path, const image_frame_t *f, const image_meta_t *meta,
                      char *err, size_t errlen)
{
    if (!s_supported(path)) {
        snprintf(err, errlen, "%s: unsupported image format (use .exr or .png)", path);
        return -1;
    }
    const char *slash = strrchr(path, '/');
    char dir[PATH_MAX];
    int n = !slash ? snprintf(dir, sizeof dir, ".")
            : slash == path ? snprintf(dir, sizeof dir, "/")
                            : snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    if (n < 0 || (size_t)n >= sizeof dir) {
        snprintf(err, errlen, "%.200s...: path too long", path);
        return -1;
    }
    int dirfd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dirfd < 0) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    int rc = image_write_frame_at(dirfd, slash ? slash + 1 : path, path, f, meta, err, errlen);
    close(dirfd);
    return rc;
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
