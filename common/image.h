/* image.h: image output through OpenImageIO, behind a C interface (the C++ lives in
 * image_oiio.cpp and catches every exception). The path's extension picks the format:
 * .exr is linear float or half RGBA, .png is 8-bit sRGB. */
#ifndef STF_IMAGE_H
#define STF_IMAGE_H
#include <stddef.h>

typedef struct {
    int frame;
    int spp;
    int history;
    double seconds;         /* render time of the frame */
    const char *scene_name;
    int exr_half;           /* .exr only: 1 = half, 0 = float */
} image_meta;

/* Writes a w x h linear float RGBA image (row-major, top row first). Returns 0 if OK, -1 with
 * a one-line message in err (unwritable path, unknown extension, OpenImageIO failure). */
int image_write(const char *path, int w, int h, const float *rgba, const image_meta *meta,
                char *err, size_t errlen);

/* Reads an image as float RGBA (for tests and the study). *rgba is malloc'd; the caller frees
 * it. Returns 0 if OK, -1 with a message. */
int image_read(const char *path, int *w, int *h, float **rgba, char *err, size_t errlen);

#endif
