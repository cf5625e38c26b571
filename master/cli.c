/* cli.c: scene options, frame ranges and output patterns for the command line. */
#include "master/cli.h"
#include "master/meshload.h"
#include "master/output.h"
#include "common/args.h"
#include "master/anim.h"
#include "common/log.h"
#include "common/xalloc.h"
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

void cli_scene_opts_init(cli_scene_opts_t *o, int argc)
{
    memset(o, 0, sizeof *o);
    o->sets = xcalloc((size_t)(argc > 0 ? argc : 1), sizeof *o->sets);
    o->first = o->last = -1;
    o->owned = xcalloc((size_t)(argc > 0 ? argc : 1), sizeof *o->owned);
    o->nowned = 0;
}

void cli_scene_opts_free(cli_scene_opts_t *o)
{
    if (!o) return;
    free(o->sets);
    o->sets = NULL;
    for (int i = 0; i < o->nowned; i++) free(o->owned[i]);
    free(o->owned);
    o->owned = NULL;
    o->nowned = 0;
}

int cli_target_error_arg(cli_scene_opts_t *o, int argc, char **argv, int *i, char *err,
                         size_t errlen)
{
    if (strcmp(argv[*i], "--target-error") != 0) return 0;
    if (*i + 1 >= argc) {
        snprintf(err, errlen, "--target-error needs a value");
        return -1;
    }
    const char *v = argv[++*i];
    size_t n = strlen("render.target_error=") + strlen(v) + 1;
    char *set = xmalloc(n);
    snprintf(set, n, "render.target_error=%s", v);
    o->owned[o->nowned++] = set;
    o->sets[o->nsets++] = set;
    return 1;
}

int cli_scene_arg(cli_scene_opts_t *o, int argc, char **argv, int *i, char *err, size_t errlen)
{
    const char *a = argv[*i];
    if (strcmp(a, "--set") == 0 || strcmp(a, "--frames") == 0) {
        if (*i + 1 >= argc) {
            snprintf(err, errlen, "%s needs a value", a);
            return -1;
        }
        const char *v = argv[++*i];
        if (a[2] == 's') {
            o->sets[o->nsets++] = v;
        } else {
            char why[256];
            if (args_parse_frame_list(v, &o->first, &o->last, o->frames, sizeof o->frames, why,
                                      sizeof why)) {
                snprintf(err, errlen, "--frames %s: %s", v, why);
                return -1;
            }
        }
        return 1;
    }
    if (strncmp(a, "--set=", 6) == 0) {
        o->sets[o->nsets++] = a + 6;
        return 1;
    }
    if (a[0] != '-') {
        if (o->scene_path) {
            snprintf(err, errlen, "unexpected argument '%s' (one scene file only)", a);
            return -1;
        }
        o->scene_path = a;
        return 1;
    }
    return 0;
}

int cli_scene_build(const cli_scene_opts_t *o, scene_t *s, int *first, int *last, char *err,
                    size_t errlen)
{
    scene_defaults(s);
    if (o->scene_path && scene_load(s, o->scene_path, err, errlen)) return -1;
    for (int i = 0; i < o->nsets; i++)
        if (scene_set(s, o->sets[i], err, errlen)) return -1;
    if (scene_validate(s, err, errlen)) return -1;
    *first = o->first >= 0 ? o->first : s->first;
    *last = o->last >= 0 ? o->last : s->last;
    if (*first > *last) {
        snprintf(err, errlen, "frame range %d-%d is empty", *first, *last);
        return -1;
    }
    return 0;
}

/* Case-insensitive test of a path's extension. */
static int s_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), m = strlen(ext);
    return n >= m && strcasecmp(path + n - m, ext) == 0;
}

int cli_check_job(const scene_t *s, int first, int last, const char *pattern, cli_output_t kind,
                  char *err, size_t errlen)
{
    char msg[1024];
    if (args_check_pattern(pattern, msg, sizeof msg)) {
        snprintf(err, errlen, "output %s", msg);
        return -1;
    }
    int ok = kind == CLI_OUT_IMAGE ? s_has_ext(pattern, ".exr") || s_has_ext(pattern, ".png")
                                   : s_has_ext(pattern, ".csv") || s_has_ext(pattern, ".ply");
    if (!ok) {
        snprintf(err, errlen, "output %s: the extension must be %s", pattern,
                 kind == CLI_OUT_IMAGE ? ".exr or .png" : ".csv or .ply");
        return -1;
    }
    if (kind == CLI_OUT_IMAGE && s_has_ext(pattern, ".png") && (s->passes & ~SCENE_PASS_BEAUTY)) {
        snprintf(err, errlen, "output %s: image.passes beyond beauty need an .exr output "
                 "(a PNG holds only R G B A)", pattern);
        return -1;
    }
    if (kind == CLI_OUT_IMAGE && s_has_ext(pattern, ".png") && s->deep) {
        snprintf(err, errlen, "output %s: image.deep = 1 needs an .exr output", pattern);
        return -1;
    }
    if (first < 0 || last > ARGS_MAX_FRAME || first > last) {
        snprintf(err, errlen, "frames %d-%d: expected 0 <= first <= last <= %d", first, last,
                 ARGS_MAX_FRAME);
        return -1;
    }
    /* "%%" is a literal '%', not a frame number: every frame would overwrite one file. */
    if (first != last && args_pattern_frames(pattern) == 0) {
        snprintf(err, errlen, "output %s has no frame number but %d frames were asked", pattern,
                 last - first + 1);
        return -1;
    }
    if (anim_frame_time(s, first) < 0) {
        snprintf(err, errlen, "frame %d is before the simulation starts (anim.start_time)", first);
        return -1;
    }
    return 0;
}

static int s_mkdirs(char *path, char *err, size_t errlen)
{
    for (char *c = path + 1; *c; c++) {
        if (*c != '/') continue;
        *c = 0;
        int rc = mkdir(path, 0777);
        int e = errno;
        *c = '/';
        if (rc && e != EEXIST) {
            *c = 0;
            snprintf(err, errlen, "%s: cannot create directory: %s", path, strerror(e));
            *c = '/';
            return -1;
        }
    }
    return 0;
}

int cli_format_path(const char *pattern, int frame, char *out, size_t outlen, char *err,
                    size_t errlen)
{
    if (args_format_frame(pattern, frame, out, outlen)) {
        snprintf(err, errlen, "output path for frame %d is too long", frame);
        return -1;
    }
    return 0;
}

int cli_frame_path(const char *pattern, int frame, char *out, size_t outlen, char *err, size_t errlen)
{
    if (cli_format_path(pattern, frame, out, outlen, err, errlen)) return -1;
    return s_mkdirs(out, err, errlen);
}

int cli_check_writable(const char *pattern, int frame, char *err, size_t errlen)
{
    char path[4096], dir[4096], probe[4200];
    if (cli_format_path(pattern, frame, path, sizeof path, err, errlen)) return -1;
    /* dir: the file's directory, then its deepest existing ancestor. */
    const char *slash = strrchr(path, '/');
    if (!slash) snprintf(dir, sizeof dir, ".");
    else if (slash == path) snprintf(dir, sizeof dir, "/");
    else snprintf(dir, sizeof dir, "%.*s", (int)(slash - path), path);
    struct stat st;
    const char *why = NULL;
    int e = 0, missing = 0;   /* missing: directories the write will have to make */
    while (stat(dir, &st)) {
        e = errno;
        if (e != ENOENT || strcmp(dir, ".") == 0 || strcmp(dir, "/") == 0) break;
        e = 0;
        char *up = strrchr(dir, '/');
        missing = 1;
        if (!up) snprintf(dir, sizeof dir, ".");
        else if (up == dir) up[1] = '\0';
        else *up = '\0';
    }
    if (!e && !S_ISDIR(st.st_mode)) e = ENOTDIR;
    else if (!e && !missing && stat(path, &st) == 0 && S_ISDIR(st.st_mode)) why = "is a directory";
    if (e || why) goto refused;
    /* access(W_OK) says yes to root everywhere, and /proc or a read-only mount only refuse
     * when something is made: so make it, and remove it. An existing file is opened for
     * writing (not truncated); a new one is a probe file in its directory; below directories
     * that do not exist yet, a probe directory where the first of them will go. */
    int fd;
    if (!missing && access(path, F_OK) == 0) {
        fd = open(path, O_WRONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0) e = errno;
        else close(fd);
    } else if (!missing) {
        snprintf(probe, sizeof probe, "%s/.stf-probe-XXXXXX", dir);
        fd = mkstemp(probe);
        if (fd < 0) {
            e = errno;
        } else {
            close(fd);
            if (unlink(probe)) e = errno;
        }
    } else {
        snprintf(probe, sizeof probe, "%s/.stf-probe-XXXXXX", dir);
        if (!mkdtemp(probe)) e = errno;
        else if (rmdir(probe)) e = errno;
    }
    if (!e) return 0;
refused:
    snprintf(err, errlen, "%s: cannot write: %s", path, why ? why : strerror(e));
    return -1;
}

/* The sets a check keeps for the render (anim_keep_files): an eighth of the machine's memory,
 * at most 4 GiB; beyond that the render reads the older files again. */
static size_t s_keep_budget(void)
{
    unsigned long long m = xalloc_machine_bytes();
    size_t mem = m > 0 ? (size_t)m : (size_t)1 << 30;
    size_t b = mem / 8, cap = (size_t)4 << 30;
    return b < cap ? b : cap;
}

/* gas.source = files: every frame's file is read before anything renders, so that a missing
 * file or a bad row is a bad scene (nothing written), not a failure at frame 40. Returns the
 * animation that read them (its sets kept for the render), or NULL with a message. */
static anim_t *s_check_particles(const scene_t *s, int first, int last, const char *frames,
                                 char *err, size_t errlen)
{
    anim_t *a = anim_new(s);
    anim_keep_files(a, s_keep_budget());
    pset_t ps;
    pset_init(&ps);
    int rc = 0;
    args_frame_set_t in;
    args_frame_set_init(&in, frames, first, last);
    for (int f = first; f <= last && rc == 0; f++)
        if (args_frame_set_has(&in, f)) rc = anim_frame(a, f, &ps, err, errlen);
    args_frame_set_free(&in);
    pset_free(&ps);
    if (rc) {
        anim_free(a);
        return NULL;
    }
    return a;
}

int cli_job_build(const cli_scene_opts_t *o, const char *pattern, cli_output_t kind, scene_t *s,
                  int *first, int *last, mesh_set_t *meshes, anim_t **files, char *err,
                  size_t errlen)
{
    mesh_set_init(meshes);
    *files = NULL;
    if (cli_scene_build(o, s, first, last, err, errlen) ||
        cli_check_job(s, *first, *last, pattern, kind, err, errlen) ||
        (kind == CLI_OUT_IMAGE && output_check_frame_bytes(s, err, errlen)) ||
        cli_check_writable(pattern, *first, err, errlen) ||
        (s->source == SCENE_SOURCE_FILES &&
         !(*files = s_check_particles(s, *first, *last, o->frames, err, errlen))) ||
        (kind == CLI_OUT_IMAGE && meshload_scene(s, meshes, err, errlen))) {
        anim_free(*files);
        *files = NULL;
        return -1;
    }
    return 0;
}
