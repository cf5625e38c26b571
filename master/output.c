/* output.c: writing a stitched frame: its path from the job's pattern, its metadata from the
 * job's scene, and the image through OpenImageIO. */
#include "master/output.h"
#include "common/args.h"
#include "common/image.h"
#include "master/cli.h"
#include <string.h>
#include <unistd.h>

/* The metadata a frame's file carries; hash is the caller's buffer. */
static image_meta_t s_meta(const sched_job_t *j, const sched_frame_t *f, double seconds,
                           char hash[SCENE_HASH_LEN + 1])
{
    const scene_t *s = &j->scene;
    scene_hash(s, hash);
    return (image_meta_t){f->frame, s->spp, s->history, seconds, s->name, s->exr_half, hash};
}

int output_write_frame(const sched_job_t *j, const sched_frame_t *f, double seconds, char *path,
                       size_t pathlen, char *err, size_t errlen)
{
    char hash[SCENE_HASH_LEN + 1];
    image_meta_t meta = s_meta(j, f, seconds, hash);
    if (cli_frame_path(j->output, f->frame, path, pathlen, err, errlen)) return -1;
    return image_write(path, f->width, f->height, f->rgba, &meta, err, errlen);
}

int output_write_frame_at(const sched_job_t *j, const sched_frame_t *f, double seconds, int dirfd,
                          const char *name, const char *path, char *err, size_t errlen)
{
    char hash[SCENE_HASH_LEN + 1];
    image_meta_t meta = s_meta(j, f, seconds, hash);
    return image_write_at(dirfd, name, path, f->width, f->height, f->rgba, &meta, err, errlen);
}

int output_frame_current(const scene_t *s, const char *pattern, int frame, char *path,
                         size_t pathlen)
{
    char err[512], name[sizeof s->name], hash[SCENE_HASH_LEN + 1], want[SCENE_HASH_LEN + 1];
    int spp, fr;
    if (args_format_frame(pattern, frame, path, pathlen) || access(path, F_OK)) return 0;
    scene_hash(s, want);
    return image_read_meta_str(path, "stf:scene", name, sizeof name, err, sizeof err) == 0 &&
           image_read_meta_str(path, "stf:scene_hash", hash, sizeof hash, err, sizeof err) == 0 &&
           image_read_meta_int(path, "stf:spp", &spp, err, sizeof err) == 0 &&
           image_read_meta_int(path, "stf:frame", &fr, err, sizeof err) == 0 &&
           strcmp(name, s->name) == 0 && strcmp(hash, want) == 0 && spp == s->spp && fr == frame;
}
