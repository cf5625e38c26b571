/* image_module.h: the table of entry points that the OpenImageIO module (image_oiio.cpp, built
 * as bin/stf-oiio.so) exports to image.c, which loads it on first use. Internal to the two. */
#ifndef STF_IMAGE_MODULE_H
#define STF_IMAGE_MODULE_H
#include "common/image.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Each entry has the contract of the image.h function of the same name, except write_to: it
 * writes the frame (image_write_frame's) into the file named target (which exists: image.c made it, and passes its
 * /proc/self/fd/N), with the format of path's extension, and names path in its messages. The
 * temporary, the syncs and the rename are image.c's. */
typedef struct {
    int (*write_to)(const char *target, const char *path, const image_frame_t *f,
                    const image_meta_t *meta, char *err, size_t errlen);
    int (*read)(const char *path, int *w, int *h, float **rgba, char *err, size_t errlen);
    int (*read_meta_int)(const char *path, const char *name, int *value, char *err, size_t errlen);
    int (*read_meta_str)(const char *path, const char *name, char *out, size_t outlen, char *err,
                         size_t errlen);
    int (*downscale)(int w, int h, const float *rgba, int max_edge, int *ow, int *oh, float **out,
                     char *err, size_t errlen);
    int (*png_memory)(int w, int h, const float *rgba, unsigned char **png, size_t *len, char *err,
                      size_t errlen);
} image_module_t;

/* The module's one exported symbol, a const image_module_t; the version changes with the table. */
#define IMAGE_MODULE_SYMBOL "image_module_v3"
#define IMAGE_MODULE_FILE "stf-oiio.so"

#ifdef __cplusplus
}
#endif
#endif
