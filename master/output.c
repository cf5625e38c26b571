/* output.c: writing a stitched frame: its path from the job's pattern, its metadata from the
 * job's scene, and the image through OpenImageIO. */
#include "master/output.h"
#include "common/image.h"
#include "master/cli.h"

int output_write_frame(const sched_job_t *j, const sched_frame_t *f, double seconds, char *path,
                       size_t pathlen, char *err, size_t errlen)
{
    const scene_t *s = &j->scene;
    image_meta_t meta = {f->frame, s->spp, s->history, seconds, s->name, s->exr_half};
    if (cli_frame_path(j->output, f->frame, path, pathlen, err, errlen)) return -1;
    return image_write(path, f->width, f->height, f->rgba, &meta, err, errlen);
}
