/* image.h: image output through OpenImageIO, behind a C interface (the C++ lives in
 * image_oiio.cpp, a module loaded on first use by image.c, and catches every exception). The
 * path's extension picks the format: .exr is linear float or half RGBA, .png is 8-bit sRGB.
 * Every function fails with "cannot load the OpenImageIO module: ..." if bin/stf-oiio.so is
 * missing from the program's folder. */
#ifndef STF_IMAGE_H
#define STF_IMAGE_H
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* image_write's temporary for a frame NAME is NAME IMAGE_TMP_TAG "." PID "." N (N counts the
 * process's writes); master/staletmp.c finds a crashed writer's leftovers by this name. */
#define IMAGE_TMP_TAG ".tmp"

/* Starts loading the OpenImageIO module in a background thread, so that a process that will
 * write images pays the load while it renders instead of before its first write. A caller that
 * started it calls image_preload_wait before it returns towards exit: a process must not end
 * while the module's constructors run. Call both from one thread. Optional: the functions below
 * load the module themselves, waiting for a load in progress. */
void image_preload(void);
void image_preload_wait(void);

/* 0 if the module file is where image.c looks for it (beside the program, or in the build
 * tree's bin/), else -1 with "cannot load the OpenImageIO module: ..." in err. Cheap: it does
 * not load the module, so a program can refuse a job before rendering a frame it cannot write. */
int image_check(char *err, size_t errlen);

/* Loads the OpenImageIO module now (or waits for a load in progress). Returns 0, or -1 with
 * "cannot load the OpenImageIO module: ..." in err. */
int image_load(char *err, size_t errlen);

typedef struct {
    int frame;
    int spp;
    int history;
    double seconds;         /* render time of the frame */
    const char *scene_name;
    int exr_half;           /* .exr only: 1 = half, 0 = float */
    const char *scene_hash; /* scene_hash of the scene, or NULL */
    double error;           /* the frame's estimated RMSE (stf:error); negative = none */
    double target_error;    /* adaptive frames: render.target_error (stf:target_error); 0 = none */
    double spp_mean;        /* adaptive frames: the samples a pixel on average (stf:spp_mean) */
} image_meta_t;

/* Writes a w x h linear float RGBA image (row-major, top row first, alpha associated as in
 * EXR). meta may be NULL, else it is stored as "stf:frame", "stf:spp", "stf:history",
 * "stf:seconds", "stf:scene", "stf:scene_hash", "stf:error", and for an adaptive frame (target_error
 * > 0) "stf:target_error" and "stf:spp_mean" (typed in .exr, decimal text chunks in .png). .exr keeps linear
 * values; .png un-premultiplies, encodes sRGB and quantizes to 8 bits (clamping to [0,1]). The file
 * is written under a temporary name in the same directory, fsync'd and renamed into place (the
 * directory fsync'd too), so the final name never holds a partial frame, even after a crash. Returns 0 if OK, -1 with a one-line message "PATH: why" in
 * err (unwritable path, unknown extension, OpenImageIO failure). */
int image_write(const char *path, int w, int h, const float *rgba, const image_meta_t *meta,
                char *err, size_t errlen);

/* image_write by handle: the file name in the directory dirfd, with path only for the format
 * (its extension) and the messages. The temporary is created there O_EXCL | O_NOFOLLOW and
 * written through its descriptor, renamed with renameat and dirfd fsync'd, so that no symlink
 * swapped in anywhere along the way is followed. */
int image_write_at(int dirfd, const char *name, const char *path, int w, int h, const float *rgba,
                   const image_meta_t *meta, char *err, size_t errlen);

/* Channels written after R G B A into an .exr: n floats per pixel (w * h * n, row-major, the
 * frame's layout), channel i named names[i] ("gas.R", "Z": OIIO's and Blender's layer.channel).
 * A channel named Z is written in float even when meta->exr_half asks for half. */
typedef struct {
    int n;
    const char *const *names;
    const float *pixels;
} image_layers_t;

/* A deep image: count[p] samples for pixel p (row-major, top row first), and the samples of
 * every pixel in that order, IMAGE_DEEP_CHANNELS floats each (R G B A Z ZBack: premultiplied
 * colour, alpha, front and back depth), sorted front to back within a pixel. */
#define IMAGE_DEEP_CHANNELS 6
typedef struct {
    const unsigned *count;
    const float *samples;
} image_deep_t;

/* What one frame's file holds: w x h RGBA pixels (rgba) and the extra channels of layers (NULL
 * or n = 0: none); or, when deep is not NULL, instead of both, a scanline deep OpenEXR of
 * channels R G B A Z ZBack (R G B A in half when meta->exr_half, Z and ZBack always in float).
 * Layers and deep need an .exr path. */
typedef struct {
    int w, h;
    const float *rgba;
    const image_layers_t *layers;
    const image_deep_t *deep;
} image_frame_t;

/* image_write and image_write_at of a whole frame f. */
int image_write_frame(const char *path, const image_frame_t *f, const image_meta_t *meta,
                      char *err, size_t errlen);
int image_write_frame_at(int dirfd, const char *name, const char *path, const image_frame_t *f,
                         const image_meta_t *meta, char *err, size_t errlen);

/* Removes this process's temporaries of the frame file name in the directory dirfd (entries
 * name IMAGE_TMP_TAG "." PID "." N with PID getpid()), through the handle: what a failed write
 * could not remove itself (a folder made immutable after its temporary was created refuses the
 * rename and the unlink alike). Call it only where no write of name by this process is under
 * way. Returns the number removed, or -1 with "NAME: why" in err about the first that could not
 * be removed (or the listing that failed); the others are still tried. */
int image_remove_temporaries_at(int dirfd, const char *name, char *err, size_t errlen);

/* Test-only (the tests and the study): reads an image as float RGBA, top row first; 3-channel files get
 * alpha 1, 1-channel files are replicated to RGB. Values are as stored: a PNG gives its
 * sRGB-encoded, straight-alpha values / 255, not linearized. *rgba is malloc'd; the caller frees
 * it. Returns 0 if OK, -1 with a message. */
int image_read(const char *path, int *w, int *h, float **rgba, char *err, size_t errlen);

/* Test-only: reads the int metadata attribute name (e.g. "stf:frame") of the file at path into
 * *value; a text attribute holding a whole decimal int (how .png stores them) counts. Returns 0
 * if OK, -1 with a message if the file is unreadable or has no such int attribute. */
int image_read_meta_int(const char *path, const char *name, int *value, char *err,
                        size_t errlen);

/* Shrinks a w x h linear RGBA image (associated alpha) with OpenImageIO's filtered resize so that
 * it fits max_edge x max_edge, keeping its aspect (never enlarged; a small image is copied).
 * *out (ow x oh RGBA) is malloc'd; the caller frees it. Returns 0, or -1 with a message. */
int image_downscale(int w, int h, const float *rgba, int max_edge, int *ow, int *oh, float **out,
                    char *err, size_t errlen);

/* Encodes a w x h linear RGBA image as an 8-bit sRGB PNG in memory, converted as image_write
 * converts a .png. *png (*len bytes) is malloc'd; the caller frees it. Returns 0, or -1 with a
 * message. */
int image_png_memory(int w, int h, const float *rgba, unsigned char **png, size_t *len,
                     char *err, size_t errlen);

/* Reads the text metadata attribute name (e.g. "stf:scene") of the file at path into out.
 * Returns 0 if OK, -1 with a message if the file is unreadable, has no such text attribute, or
 * it does not fit in outlen bytes. */
int image_read_meta_str(const char *path, const char *name, char *out, size_t outlen, char *err,
                        size_t errlen);

#ifdef __cplusplus
}
#endif

#endif
