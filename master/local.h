/* local.h: the job loop of the one-process commands (stf render, stf particles, stf-study
 * render). Images go through the farm's own pipeline with no sockets in between: the
 * scheduler cuts each frame into tiles, the worker's frame handler (worker/frames.c) builds the
 * particle map and renders them, and the scheduler stitches the results, so that a local frame
 * is the farm's frame by construction. */
#ifndef STF_LOCAL_H
#define STF_LOCAL_H
#include <stddef.h>
#include "common/mesh.h"
#include "common/scene.h"
#include "master/cli.h"
#include "worker/render.h"

/* What the loop reports after each frame it wrote. */
typedef struct {
    int frame;
    const char *path;       /* the file written */
    double seconds;         /* dynamics and render, not the write, by the options' clock */
    double wall;            /* the same span in wall-clock seconds */
    double dyn_wall;        /* the part of wall spent in the dynamics (anim_frame) */
    size_t particles;
    render_stats_t stats;   /* images: the frame's samples and searches */
    double error;           /* images: its stf:error (sched_frame_error) */
    char error_text[200];   /* images: output_error_text's, for the frame's line */
    int skipped;            /* skip_existing: the file was this scene's already, not rendered */
} local_frame_t;

typedef struct {
    int tile;               /* images: tile edge in pixels (>= 1); any edge gives the same bits */
    int threads;            /* images: render threads, 1..POOL_MAX_THREADS; any number gives
                             * the same bits */
    int steps;              /* particles: the newest steps of each set written; 0 = all */
    int skip_existing;      /* images: leave out frames output_frame_current finds on disk */
    const char *frames;     /* the frames of first..last to make: a canonical frame list
                             * (args_parse_frame_list); NULL or "" = all of them */
    double (*clock)(void);  /* times each frame for its report and metadata; NULL = clock_now */
    /* images (may be NULL): after each tile, with the frame's index among those the run makes
     * (0 for the first; skipped ones count) and the fraction of its tiles done. The frame
     * being rendered, not the last written: writing runs a frame behind. */
    void (*progress)(void *ctx, int index, double fraction);
    /* may be NULL; called on local_run's thread, for an image once it is written (a frame is
     * written on a thread of its own while the next one renders, so a process CPU clock counts
     * that write in the next frame's seconds) */
    void (*frame_done)(void *ctx, const local_frame_t *f);
    anim_t *anim;           /* the frames' source (borrowed; cli_job_build's, which holds the
                             * files its check read); NULL = local_run makes its own */
    const mesh_set_t *meshes;   /* images: the scene's meshes (meshload_scene), borrowed; NULL
                                 * when it has none */
    void *ctx;
} local_opts_t;

/* Zeroes o and sets the tile edge to SCHED_DEFAULT_TILE and the threads to pool_default_threads(). */
void local_opts_init(local_opts_t *o);

/* Runs the job: frames first..last of scene s (checked by cli_job_build), in order on one
 * dynamics, each written to pattern as an image (kind CLI_OUT_IMAGE) or a particle set
 * (CLI_OUT_PARTICLES). Images are rendered on a pool of o->threads threads, started once for
 * the job; first the temporaries a crashed writer left beside the images are removed
 * (staletmp_clean). Stops at the first frame that fails (cli_job_build has checked that the
 * output can be written). Returns 0, or -1 with a one-line message. */
int local_run(const scene_t *s, int first, int last, const char *pattern, cli_output_t kind,
              const local_opts_t *o, char *err, size_t errlen);

#endif
