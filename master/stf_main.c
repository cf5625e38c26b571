/* stf_main.c: bin/stf, the command line: one-process rendering, particle export, scene
 * defaults, and the farm client commands (submit, status, wait, cancel, workers). */
#include "master/anim.h"
#include "common/args.h"
#include "common/auth.h"
#include "master/cli.h"
#include "master/local.h"
#include "master/sched.h"
#include "master/client.h"
#include "worker/pool.h"
#include "common/clock.h"
#include "common/image.h"
#include "common/log.h"
#include "common/pset.h"
#include "protocol/proto.h"
#include "worker/render.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char s_usage[] =
    "usage: stf COMMAND [options]\n"
    "\n"
    "Spacetime ray tracing of gases modelled by particle systems (Adabala & Manohar).\n"
    "\n"
    "commands:\n"
    "  render [SCENE.ini] [--frames LIST] [--out PATTERN] [--set k=v]... [--tile N] [--threads N]\n"
    "         [--target-error E] [--progress] [--quiet] [--skip-existing]\n"
    "        render frames in this process (see stf render --help)\n"
    "  particles [SCENE.ini] [--frames LIST] --out PATTERN [--set k=v]... [--steps N]\n"
    "        write each frame's 4D particle set (id,x,y,z,t) as .csv or .ply\n"
    "  scene --defaults             print every scene key, its default and meaning (valid INI)\n"
    "  scene [SCENE.ini] [--set k=v]... [--frames LIST]\n"
    "        print the resolved scene as INI\n"
    "  submit [SCENE.ini] [--master EP] [--frames LIST] [--out PATTERN] [--set k=v]...\n"
    "         [--target-error E] [--priority N] [--after JOB[,JOB...]] [--wait] [--skip-existing] [--check]\n"
    "         [--json]\n"
    "                                           queue a job on a farm master, print its id\n"
    "  status [--master EP] [JOB] [--state S] [--last N] [--long] [--json]\n"
    "                                           jobs, one line each: state, frames, ETA\n"
    "  wait   [--master EP] JOB [--timeout S]   block until the job ends\n"
    "  cancel [--master EP] JOB                 cancel a queued or running job\n"
    "  pause  [--master EP] JOB                 hold a job: no new tiles until resume\n"
    "  resume [--master EP] JOB                 let a paused job run again\n"
    "  priority [--master EP] JOB N             set a queued or running job's priority\n"
    "  requeue [--master EP] JOB [--frames A-B] render those frames (default all) again\n"
    "  workers [--master EP] [--json]           list the workers the master knows\n"
    "  logs   [--master EP] JOB [--follow]      the job's events with their times\n"
    "  keygen FILE                  write a CURVE key pair to FILE (mode 0600) and FILE.pub\n"
    "\n"
    "--master defaults to $STF_MASTER, then tcp://127.0.0.1:5555. Every farm command also takes\n"
    "--timeout S (seconds to wait for each reply, default 10; for wait: in total), --json, and\n"
    "--curve-key FILE --curve-server FILE.pub (default $STF_CURVE_KEY, $STF_CURVE_SERVER) for a\n"
    "master that runs CURVE.\n"
    "\n"
    "exit codes:\n"
    "  0  success\n"
    "  1  runtime failure (I/O, OpenImageIO, transport), a cancel the master refused (the job\n"
    "     already ended), or a CURVE refusal (\"authentication failed: ...\")\n"
    "  2  bad command line, bad scene, or an output that cannot be written (\"PATH: cannot\n"
    "     write: why\": render, particles, submit --check); nothing was written or sent; also\n"
    "     a submit the master refused (the same checks, made there: no job was made)\n"
    "  3  the job failed (wait, submit --wait; submit, submit --check: --after a job that\n"
    "     already failed or was cancelled)\n"
    "  4  the job was cancelled (wait, submit --wait)\n"
    "  5  the master did not answer in time\n"
    "  6  unknown job id\n"
    "  7  wait --timeout ran out while the job was still running (the master answered)\n";

static const char s_render_usage[] =
    "usage: stf render [SCENE.ini] [options]\n"
    "\n"
    "Renders frames of a scene in this process: runs the dynamics, builds each frame's 4D\n"
    "particle map and spacetime-ray-traces it tile by tile. Without SCENE.ini it renders the\n"
    "built-in default scene (smoke rising from a teepee).\n"
    "\n"
    "options:\n"
    "  --frames LIST    frames: A-B, N, A-BxS (every S-th: 1-48x4) or a comma-separated list\n"
    "                   of those (1,5,9); default anim.first-anim.last of the scene\n"
    "  --out PATTERN    output path with a printf frame number, default out/frame_%04d.exr;\n"
    "                   .exr writes linear float/half RGBA, .png 8-bit sRGB\n"
    "  --set KEY=VALUE  override a scene key (section.key), repeatable; wins over the file\n"
    "  --target-error E  adaptive sampling to the frame RMSE E: --set render.target_error=E\n"
    "  --tile N         tile edge in pixels, 1.." ARGS_STR(PROTO_MAX_TILE_EDGE) " as stf-master's (default "
    ARGS_STR(SCHED_DEFAULT_TILE) ");\n"
    "                   any N gives identical pixels\n"
    "  --threads N      render threads, 1.." ARGS_STR(POOL_MAX_THREADS)
    " (default: the CPUs this process may run on, as\n"
    "                   taskset, cgroups or Slurm allow); any N gives identical pixels\n"
    "  --progress       show progress on stderr even when it is not a terminal\n"
    "  --quiet          no per-frame summary lines\n"
    "  --skip-existing  leave out each frame whose file exists and was written for this scene\n"
    "                   (its stf:scene, stf:spp and stf:scene_hash metadata match): after a\n"
    "                   crash, the same command renders only the missing frames\n"
    "  --help           this text\n"
    "\n"
    "Scene keys: stf scene --defaults.\n"
    "\n"
    "exit codes: 0 success, 1 runtime failure (e.g. a write that fails midway, or a frame\n"
    "buffer that cannot be allocated), 2 bad command line or scene (also a frame that needs\n"
    "more than half this machine's memory), or an output that cannot be written (checked\n"
    "before anything renders): nothing is written.\n";

typedef struct {
    int frame_n;
    double t_start;
    int show, quiet;
    int line_open;          /* a progress line waits for its newline */
} s_progress_ctx;

static void s_progress(void *ctx, int index, double fraction)
{
    s_progress_ctx *p = ctx;
    if (!p->show) return;
    double now = clock_now(), el = now - p->t_start;
    double done = (index + fraction) / p->frame_n;
    double eta = done > 0 ? el / done - el : 0;
    fprintf(stderr, "\rframe %d of %d  %5.1f%% of tiles  elapsed %.1fs  ETA %.1fs   ", index + 1,
            p->frame_n, 100.0 * fraction, el, eta);
    fflush(stderr);
    p->line_open = 1;
}

static void s_end_line(s_progress_ctx *p)
{
    if (p->line_open) fputc('\n', stderr);
    p->line_open = 0;
}

static void s_frame_done(void *ctx, const local_frame_t *f)
{
    s_progress_ctx *p = ctx;
    s_end_line(p);
    if (p->quiet) return;
    if (f->skipped) {
        fprintf(stderr, "frame %d: skipped, %s is this scene's already\n", f->frame, f->path);
        return;
    }
    const render_stats_t *st = &f->stats;
    fprintf(stderr,
            "frame %d: %.3f s, %s, %.0f samples/s, %zu particles, %llu gas rays, "
            "%llu march points, %llu kNN, %llu range searches, dynamics %.3f s -> %s\n",
            f->frame, f->seconds, f->error_text,
            (double)st->samples / (f->seconds > 0 ? f->seconds : 1e-9), f->particles,
            (unsigned long long)st->gas_rays, (unsigned long long)st->march_steps,
            (unsigned long long)st->knn_queries, (unsigned long long)st->capsule_queries,
            f->dyn_wall, f->path);
}

/* The one-process job of stf render and stf particles: the checks (cli_job_build, exit 2 with
 * nothing written), then master/local.c's job loop (exit 1 if a frame fails). pc (may be NULL)
 * is told the number of frames before the first starts. */
static int s_run_job(const cli_scene_opts_t *so, const char *pattern, cli_output_t kind,
                     local_opts_t *lo, s_progress_ctx *pc)
{
    char err[1024];
    scene_t s;
    int first, last;
    mesh_set_t meshes;
    anim_t *files;
    if (cli_job_build(so, pattern, kind, &s, &first, &last, &meshes, &files, err, sizeof err)) {
        log_error("%s", err);
        return STF_EXIT_USAGE;
    }
    lo->frames = so->frames;
    if (pc) {
        args_frame_set_t in;
        args_frame_set_init(&in, so->frames, first, last);
        pc->frame_n = (int)in.n;
        args_frame_set_free(&in);
        pc->t_start = clock_now();
    }
    lo->meshes = &meshes;
    lo->anim = files;
    int rc = STF_EXIT_OK;
    if (local_run(&s, first, last, pattern, kind, lo, err, sizeof err)) {
        if (pc) s_end_line(pc);
        log_error("%s", err);
        rc = STF_EXIT_FAIL;
    }
    lo->meshes = NULL;
    lo->anim = NULL;
    anim_free(files);
    mesh_set_free(&meshes);
    return rc;
}

static int s_cmd_render(int argc, char **argv)
{
    char err[1024];
    cli_scene_opts_t so;
    cli_scene_opts_init(&so, argc);
    const char *pattern = "out/frame_%04d.exr";
    long tile = SCHED_DEFAULT_TILE, threads = pool_default_threads();
    int show = isatty(2), quiet = 0, skip = 0, rc = STF_EXIT_USAGE;
    for (int i = 1; i < argc; i++) {
        int r = cli_scene_arg(&so, argc, argv, &i, err, sizeof err);
        if (r == 0) r = cli_target_error_arg(&so, argc, argv, &i, err, sizeof err);
        if (r < 0) goto usage_err;
        if (r > 0) continue;
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            fputs(s_render_usage, stdout);
            cli_scene_opts_free(&so);
            return STF_EXIT_OK;
        } else if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            pattern = argv[++i];
        } else if (strcmp(argv[i], "--tile") == 0 && i + 1 < argc) {
            if (args_option_int("--tile", argv[++i], 1, PROTO_MAX_TILE_EDGE, &tile, err,
                                sizeof err))
                goto usage_err;
        } else if (strcmp(argv[i], "--threads") == 0 && i + 1 < argc) {
            if (args_option_int("--threads", argv[++i], 1, POOL_MAX_THREADS, &threads, err,
                                sizeof err))
                goto usage_err;
        } else if (strcmp(argv[i], "--progress") == 0) {
            show = 1;
        } else if (strcmp(argv[i], "--quiet") == 0) {
            quiet = 1;
        } else if (strcmp(argv[i], "--skip-existing") == 0) {
            skip = 1;
        } else if (!strcmp(argv[i], "--out") || !strcmp(argv[i], "--tile") ||
                   !strcmp(argv[i], "--threads")) {
            snprintf(err, sizeof err, "%s needs a value", argv[i]);
            goto usage_err;
        } else {
            static const char *const known[] = {"--frames", "--set", "--out", "--tile",
                "--threads", "--progress", "--quiet", "--skip-existing", "--help", NULL};
            args_unknown_option(argv[i], known, err, sizeof err);
            goto usage_err;
        }
    }
    s_progress_ctx pc = {0, 0, show, quiet, 0};
    local_opts_t lo;
    local_opts_init(&lo);
    lo.tile = (int)tile;
    lo.threads = (int)threads;
    lo.skip_existing = skip;
    lo.progress = s_progress;
    lo.frame_done = s_frame_done;
    lo.ctx = &pc;
    rc = s_run_job(&so, pattern, CLI_OUT_IMAGE, &lo, &pc);
    cli_scene_opts_free(&so);
    return rc;

usage_err:  /* a bad command line (the scene is checked in s_run_job) */
    rc = STF_EXIT_USAGE;
    log_error("render: %s (see stf render --help)", err);
    cli_scene_opts_free(&so);
    return rc;
}

static const char s_particles_usage[] =
    "usage: stf particles [SCENE.ini] --out PATTERN [options]\n"
    "\n"
    "Writes each frame's 4D particle set as CSV (id,x,y,z,t) or binary PLY, by the extension\n"
    "of PATTERN (e.g. out/p_%04d.ply).\n"
    "\n"
    "options:\n"
    "  --out PATTERN    output path with a printf frame number (.csv or .ply), required\n"
    "  --frames LIST    frames: A-B, N, A-BxS (every S-th: 1-48x4) or a comma-separated list\n"
    "                   of those (1,5,9); default anim.first-anim.last of the scene\n"
    "  --set KEY=VALUE  override a scene key (section.key), repeatable; wins over the file\n"
    "  --steps N        write only the newest N time steps of each set, 1..gas.history (1: one\n"
    "                   step a file, as Blender and Houdini caches hold; default all)\n"
    "  --help           this text\n"
    "\n"
    "exit codes: 0 written, 1 I/O error while writing, 2 bad command line or scene, or an output\n"
    "that cannot be written (checked first: nothing is written).\n";

static int s_cmd_particles(int argc, char **argv)
{
    char err[1024];
    int rc;
    cli_scene_opts_t so;
    cli_scene_opts_init(&so, argc);
    const char *pattern = NULL;
    long steps = 0;
    for (int i = 1; i < argc; i++) {
        int r = cli_scene_arg(&so, argc, argv, &i, err, sizeof err);
        if (r < 0) goto usage_err;
        if (r > 0) continue;
        if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            pattern = argv[++i];
        } else if (strcmp(argv[i], "--steps") == 0 && i + 1 < argc) {
            if (args_option_int("--steps", argv[++i], 1, PSET_MAX_STEPS, &steps, err, sizeof err))
                goto usage_err;
        } else if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            fputs(s_particles_usage, stdout);
            cli_scene_opts_free(&so);
            return STF_EXIT_OK;
        } else if (!strcmp(argv[i], "--out") || !strcmp(argv[i], "--steps")) {
            snprintf(err, sizeof err, "%s needs a value", argv[i]);
            goto usage_err;
        } else {
            static const char *const known[] = {"--frames", "--set", "--out", "--help", NULL};
            args_unknown_option(argv[i], known, err, sizeof err);
            goto usage_err;
        }
    }
    if (!pattern) {
        snprintf(err, sizeof err, "--out PATTERN is required (.csv or .ply)");
        goto usage_err;
    }
    local_opts_t lo;
    local_opts_init(&lo);
    lo.steps = (int)steps;
    rc = s_run_job(&so, pattern, CLI_OUT_PARTICLES, &lo, NULL);
    cli_scene_opts_free(&so);
    return rc;
usage_err:  /* a bad command line (the scene is checked in s_run_job) */
    rc = STF_EXIT_USAGE;
    log_error("particles: %s (see stf particles --help)", err);
    cli_scene_opts_free(&so);
    return rc;
}

static const char s_scene_usage[] =
    "usage: stf scene --defaults\n"
    "       stf scene [SCENE.ini] [--set KEY=VALUE]... [--frames LIST]\n"
    "\n"
    "--defaults prints every scene key with its default, range and meaning, as a valid INI\n"
    "file. Otherwise prints the resolved scene (defaults, then SCENE.ini, then every --set) as\n"
    "INI, after the checks a job makes; --frames is checked against the scene too.\n"
    "\n"
    "options:\n"
    "  --defaults       every key, its default and meaning\n"
    "  --set KEY=VALUE  override a scene key (section.key), repeatable; wins over the file\n"
    "  --frames LIST    frames to check (A-B, N, A-BxS or a comma-separated list of those)\n"
    "  --help           this text\n"
    "\n"
    "exit codes: 0 printed, 2 bad command line or scene.\n";

static int s_cmd_scene(int argc, char **argv)
{
    char err[1024];
    for (int i = 1; i < argc; i++)
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            fputs(s_scene_usage, stdout);
            return STF_EXIT_OK;
        }
    if (argc >= 2 && strcmp(argv[1], "--defaults") == 0) {
        if (argc > 2) {
            log_error("scene: --defaults takes no other arguments (see stf scene --help)");
            return STF_EXIT_USAGE;
        }
        scene_print_defaults(stdout);
        return STF_EXIT_OK;
    }
    cli_scene_opts_t so;
    cli_scene_opts_init(&so, argc);
    for (int i = 1; i < argc; i++) {
        int r = cli_scene_arg(&so, argc, argv, &i, err, sizeof err);
        static const char *const known[] = {"--defaults", "--frames", "--set", "--help", NULL};
        if (r == 0) args_unknown_option(argv[i], known, err, sizeof err);
        if (r <= 0) {
            log_error("scene: %s (see stf scene --help)", err);
            cli_scene_opts_free(&so);
            return STF_EXIT_USAGE;
        }
    }
    scene_t s;
    int first, last;
    int bad = cli_scene_build(&so, &s, &first, &last, err, sizeof err);
    cli_scene_opts_free(&so);
    if (bad) {
        log_error("%s", err);
        return STF_EXIT_USAGE;
    }
    char *text = scene_to_ini(&s);
    fputs(text, stdout);
    free(text);
    return STF_EXIT_OK;
}

/* stf keygen FILE: a CURVE key pair for a master, a worker or a client. */
static int s_cmd_keygen(int argc, char **argv)
{
    char err[1024];
    if (argc == 2 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
        puts("usage: stf keygen FILE\n\nWrites a new CURVE key pair to FILE (mode 0600) and its public key to\n"
             "FILE.pub; neither may exist.\n\noptions:\n  --help           this text\n\n"
             "exit codes: 0 written, 1 cannot write, 2 usage.");
        return STF_EXIT_OK;
    }
    if (argc != 2 || argv[1][0] == '-') {
        log_error("usage: stf keygen FILE");
        return STF_EXIT_USAGE;
    }
    if (auth_keygen(argv[1], err, sizeof err)) {
        log_error("%s", err);
        return STF_EXIT_FAIL;
    }
    printf("key pair in %s, public key in %s.pub\n", argv[1], argv[1]);
    return STF_EXIT_OK;
}

/* The exit code of each client outcome (the table in s_usage and in stf COMMAND --help). */
static int s_client_exit(client_outcome_t outcome)
{
    switch (outcome) {
    case CLIENT_OK: return STF_EXIT_OK;
    case CLIENT_FAILED: return STF_EXIT_FAIL;
    case CLIENT_BAD_REQUEST: return STF_EXIT_USAGE;
    case CLIENT_JOB_FAILED: return STF_EXIT_JOB_FAILED;
    case CLIENT_JOB_CANCELLED: return STF_EXIT_JOB_CANCELLED;
    case CLIENT_NO_REPLY: return STF_EXIT_UNREACHABLE;
    case CLIENT_WAIT_TIMEOUT: return STF_EXIT_WAIT_TIMEOUT;
    case CLIENT_UNKNOWN_JOB: return STF_EXIT_NOT_FOUND;
    }
    return STF_EXIT_FAIL;
}

/* A farm command: its message on stderr and, with --json, also as a document on stdout when
 * the command printed none. */
static int s_cmd_client(const char *cmd, int argc, char **argv)
{
    char err[1024];
    client_result_t res;
    int bad = client_run(cmd, argc, argv, s_client_exit, &res, err, sizeof err);
    int rc = s_client_exit(res.outcome);
    if (bad) log_error("%s", err);
    if (res.json && rc != STF_EXIT_OK && !res.json_printed)
        client_json_error(&res, bad ? err : "", rc);
    return rc;
}

int main(int argc, char **argv)
{
    log_set_program("stf");
    if (argc < 2 || strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 ||
        strcmp(argv[1], "help") == 0) {
        fputs(s_usage, argc < 2 ? stderr : stdout);
        return argc < 2 ? STF_EXIT_USAGE : STF_EXIT_OK;
    }
    const char *cmd = argv[1];
    if (strcmp(cmd, "render") == 0) return s_cmd_render(argc - 1, argv + 1);
    if (strcmp(cmd, "particles") == 0) return s_cmd_particles(argc - 1, argv + 1);
    if (strcmp(cmd, "scene") == 0) return s_cmd_scene(argc - 1, argv + 1);
    if (strcmp(cmd, "keygen") == 0) return s_cmd_keygen(argc - 1, argv + 1);
    if (client_is_command(cmd)) return s_cmd_client(cmd, argc - 1, argv + 1);
    log_error("unknown command '%s' (see stf --help)", cmd);
    return STF_EXIT_USAGE;
}
