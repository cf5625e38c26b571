/* cli.h: the command-line pieces shared by bin/stf's subcommands and the master: the scene
 * options ([SCENE.ini] --set k=v --frames A-B), output patterns and the checks a job passes
 * before any work. */
#ifndef STF_CLI_H
#define STF_CLI_H
#include <stddef.h>
#include "common/args.h"
#include "common/mesh.h"
#include "common/scene.h"
#include "master/anim.h"

/* Scene-related options collected from argv; the scene is loaded once all are seen, so that
 * --set always wins over the file whatever the order. */
typedef struct {
    const char *scene_path;     /* NULL: the built-in default scene */
    const char **sets;          /* --set assignments, in order */
    int nsets;
    char **owned;               /* the assignments --target-error made (cli_target_error_arg) */
    int nowned;
    int first, last;            /* --frames; -1 = the scene's anim.first/last */
    char frames[ARGS_MAX_FRAME_LIST + 1];  /* --frames as a list (args_parse_frame_list): the
                                            * frames of first..last it holds; "" = all */
} cli_scene_opts_t;

void cli_scene_opts_init(cli_scene_opts_t *o, int argc);
void cli_scene_opts_free(cli_scene_opts_t *o);

/* Consumes argv[*i] (and its value) if it is --set or --frames (a frame list: "1-48x4",
 * "1,5,9"), or a positional scene path.
 * Returns 1 if consumed, 0 if not ours, -1 on an error (message in err). */
int cli_scene_arg(cli_scene_opts_t *o, int argc, char **argv, int *i, char *err, size_t errlen);

/* stf render's and stf submit's --target-error E: consumes argv[*i] and its value if it is
 * --target-error, as --set render.target_error=E at that place. Returns 1 if consumed, 0 if
 * not ours, -1 when the value is missing (message in err); the key's own check judges E. */
int cli_target_error_arg(cli_scene_opts_t *o, int argc, char **argv, int *i, char *err,
                         size_t errlen);

/* Builds the scene: defaults, then the file, then every --set, then validation; resolves the
 * frame range. Returns 0 or -1 with a one-line message. */
int cli_scene_build(const cli_scene_opts_t *o, scene_t *s, int *first, int *last, char *err,
                    size_t errlen);

/* What an output pattern names: images (.exr, .png) or particle sets (.csv, .ply). */
typedef enum { CLI_OUT_IMAGE, CLI_OUT_PARTICLES } cli_output_t;

/* The checks every job passes before anything is rendered: the pattern (args_check_pattern) and
 * its extension, a frame number in it when there are several frames, the frame range, and a
 * first frame that is not before the simulation starts. Returns 0 or -1 with a message. */
int cli_check_job(const scene_t *s, int first, int last, const char *pattern, cli_output_t kind,
                  char *err, size_t errlen);

/* Formats the pattern for a frame (pattern must have passed args_check_pattern), creating
 * nothing. Returns 0 or -1 with a message (too long). */
int cli_format_path(const char *pattern, int frame, char *out, size_t outlen, char *err,
                    size_t errlen);

/* Formats the pattern for a frame (pattern must have passed args_check_pattern) and creates the
 * parent directories. Returns 0 or -1 with a message. */
int cli_frame_path(const char *pattern, int frame, char *out, size_t outlen, char *err, size_t errlen);

/* Checks, before any work, that frame's file can be written, creating nothing: an existing
 * file must open for writing (it is not truncated), a new one needs a probe file to be
 * creatable (and is removed) in its directory, and where directories are missing, a probe
 * directory where the first of them will be made. So /proc, read-only mounts and what root's
 * access() would wave through are all caught, and a refused job leaves nothing behind. The one
 * check of stf render, stf particles, stf submit --check and the master's SUBMIT. Returns 0 or
 * -1 with "PATH: cannot write: why". */
int cli_check_writable(const char *pattern, int frame, char *err, size_t errlen);

/* A one-process job from its options: cli_scene_build, cli_check_job, for images
 * output_check_frame_bytes (the frame must fit this machine), cli_check_writable for
 * the first frame, with gas.source = files a read of every frame's particle file, and for
 * images the scene's meshes read into *meshes (meshload_scene; mesh_set_free it, also after a
 * failure). With gas.source = files, *files is the animation that read them, holding the sets
 * it read up to a memory budget (anim_keep_files), for the job to render from so that a file is
 * read once (anim_free it; NULL otherwise, and after a failure). Returns 0, or -1 with a
 * one-line message when the scene, the job or its output is bad: nothing has been rendered or
 * written then. */
int cli_job_build(const cli_scene_opts_t *o, const char *pattern, cli_output_t kind, scene_t *s,
                  int *first, int *last, mesh_set_t *meshes, anim_t **files, char *err,
                  size_t errlen);

#endif
