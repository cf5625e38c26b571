/* output.c: writing a stitched frame: its path from the job's pattern, its metadata from the
 * job's scene, and the image through OpenImageIO, under a temporary name renamed into place. */
#include "master/output.h"
#include "common/atomic_file.h"
#include "common/image.h"
#include "master/cli.h"

#include <unistd.h>

int output_write_frame(const sched_job_t *j, const sched_frame_t *f, double seconds, char *path,
                       size_t pathlen, char *err, size_t errlen)
{
    const scene_t *s = &j->scene;
    image_meta_t meta = {f->frame, s->spp, s->history, seconds, s->name, s->exr_half};
    char tmp[4096];
    /* A crash (or a kill) mid-write leaves at most the temporary file: never a truncated frame
     * under its name, which a resumed job would take for written. */
    if (cli_frame_path(j->output, f->frame, path, pathlen, err, errlen) ||
        atomic_file_tmp_name(path, tmp, sizeof tmp, err, errlen))
        return -1;
    if (image_write(tmp, f->width, f->height, f->rgba, &meta, err, errlen)) {
        unlink(tmp);
        return -1;
    }
    return atomic_file_commit(tmp, path, err, errlen);
}
