/* study_main.c: bin/stf-study, the measurements behind `make study`: CPU-timed renders, image
 * error and flicker, the paper's particle map against grids (claim a), eq. 3 against the analytic
 * kernel integral, and the dynamics' error against dt. Every subcommand prints key=value or CSV lines. */
#include "master/anim.h"
#include "master/cli.h"
#include "master/local.h"
#include "common/args.h"
#include "worker/pool.h"
#include "master/dyn.h"
#include "worker/gas.h"
#include "common/clock.h"
#include "common/image.h"
#include "worker/kdtree.h"
#include "common/log.h"
#include "common/pset.h"
#include "worker/render.h"
#include "common/rng.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define S_ERRLEN 512

static void s_usage(FILE *out)
{
    fputs("usage: stf-study COMMAND [options]\n"
          "\n"
          "  render [SCENE.ini] [--frames A-B] --out PATTERN [--set k=v]... [--threads N]\n"
          "         [--next JOB]...\n"
          "        bin/stf render's frame loop, timed in CPU seconds of this process (all its\n"
          "        threads) and wall seconds, without the program's start-up cost; prints\n"
          "        \"frame N: CPU s cpu, WALL s wall, P particles -> PATH\" on stdout. --threads:\n"
          "        render threads, 1.." ARGS_STR(POOL_MAX_THREADS)
          " (default 1, unlike bin/stf render: scripts/study.sh\n"
          "        runs several renders at once and compares CPU time). Each --next starts\n"
          "        another job (same options) in the same process\n"
          "  compare REF.exr IMG.exr [IMG.exr ...] [--region x0,y0,x1,y1]\n"
          "        one line per IMG, in order: rmse, rel_l1 = sum|a-b|/sum|ref|, psnr (peak 1.0)\n"
          "        over RGB; region_* over the pixels x0 <= x < x1, y0 <= y < y1\n"
          "  flicker [--region x0,y0,x1,y1] A.exr B.exr ...\n"
          "        mean over consecutive pairs of the mean absolute RGB difference\n"
          "  mean OUT.exr IN.exr ...   the pixelwise mean of images (float EXR)\n"
          "  grid [--set k=v]...       claim (a): kNN and grid densities against the kernel sum\n"
          "  eq3  [--set k=v]...       eq. 3 against the analytic transmittance over R and rp\n"
          "  dyn  [--ref-dt DT] [--set k=v]...  trajectory error against dynamics.dt and the\n"
          "        observed order, against a run at dt = DT (default 1e-5)\n"
          "  --help              this text (also after any COMMAND)\n"
          "\n"
          "exit codes: 0 success, 1 runtime failure (I/O), 2 bad command line or scene, or an\n"
          "output render cannot write (checked before anything renders)\n",
          out);
}

/* ---- Images ------------------------------------------------------------------------------- */

typedef struct {
    int x0, y0, x1, y1;
} s_region;

static int s_parse_region(const char *arg, s_region *r)
{
    char tail;
    if (sscanf(arg, "%d,%d,%d,%d%c", &r->x0, &r->y0, &r->x1, &r->y1, &tail) != 4) return -1;
    return r->x0 >= 0 && r->y0 >= 0 && r->x1 > r->x0 && r->y1 > r->y0 ? 0 : -1;
}

/* Clips the region to the image; the whole image when none was given. */
static s_region s_clip(const s_region *r, int w, int h)
{
    s_region c = {0, 0, w, h};
    if (!r) return c;
    c.x0 = r->x0 < w ? r->x0 : w;
    c.y0 = r->y0 < h ? r->y0 : h;
    c.x1 = r->x1 < w ? r->x1 : w;
    c.y1 = r->y1 < h ? r->y1 : h;
    return c;
}

typedef struct {
    double rmse, rel_l1, psnr;
} s_err;

static s_err s_image_error(const float *ref, const float *img, int w, s_region r)
{
    double se = 0, ae = 0, ar = 0;
    size_t n = 0;
    for (int y = r.y0; y < r.y1; y++)
        for (int x = r.x0; x < r.x1; x++) {
            size_t p = 4 * ((size_t)y * (size_t)w + (size_t)x);
            for (int c = 0; c < 3; c++) {
                double d = (double)img[p + c] - (double)ref[p + c];
                se += d * d;
                ae += fabs(d);
                ar += fabs((double)ref[p + c]);
                n++;
            }
        }
    s_err e = {0, 0, INFINITY};
    if (n == 0) return e;
    double mse = se / (double)n;
    e.rmse = sqrt(mse);
    e.rel_l1 = ar > 0 ? ae / ar : 0;
    e.psnr = mse > 0 ? 10.0 * log10(1.0 / mse) : INFINITY;
    return e;
}

static int s_read(const char *path, int *w, int *h, float **px)
{
    char err[S_ERRLEN];
    if (image_read(path, w, h, px, err, sizeof err) != 0) {
        log_error("%s", err);
        return -1;
    }
    return 0;
}

static int s_cmd_compare(int argc, char **argv)
{
    const char **files = xmalloc((size_t)(argc > 0 ? argc : 1) * sizeof *files);
    int nf = 0;
    s_region reg;
    int has_reg = 0, rc = 2;
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "--region") == 0 && i + 1 < argc) {
            if (s_parse_region(argv[++i], &reg) != 0) {
                log_error("--region wants x0,y0,x1,y1 with x1 > x0 >= 0, y1 > y0 >= 0");
                goto out;
            }
            has_reg = 1;
        } else if (argv[i][0] != '-') {
            files[nf++] = argv[i];
        } else {
            log_error("compare: unexpected argument '%s'", argv[i]);
            goto out;
        }
    }
    if (nf < 2) {
        log_error("compare wants REF.exr IMG.exr [IMG.exr ...]");
        goto out;
    }
    rc = 1;
    int w0, h0;
    float *a = NULL;
    if (s_read(files[0], &w0, &h0, &a) != 0) goto out;
    for (int f = 1; f < nf; f++) {
        int w1, h1;
        float *b = NULL;
        if (s_read(files[f], &w1, &h1, &b) != 0) goto out_a;
        if (w0 != w1 || h0 != h1) {
            log_error("compare: %s is %dx%d but %s is %dx%d", files[0], w0, h0, files[f], w1, h1);
            free(b);
            goto out_a;
        }
        s_err e = s_image_error(a, b, w0, s_clip(NULL, w0, h0));
        printf("rmse=%.6g rel_l1=%.6g psnr=%.4f", e.rmse, e.rel_l1, e.psnr);
        if (has_reg) {
            s_region c = s_clip(&reg, w0, h0);
            s_err er = s_image_error(a, b, w0, c);
            printf(" region=%d,%d,%d,%d region_rmse=%.6g region_rel_l1=%.6g region_psnr=%.4f", c.x0,
                   c.y0, c.x1, c.y1, er.rmse, er.rel_l1, er.psnr);
        }
        printf(" psnr_peak=1.0\n");
        free(b);
    }
    rc = 0;
out_a:
    free(a);
out:
    free(files);
    return rc;
}

static int s_cmd_flicker(int argc, char **argv)
{
    s_region reg;
    int has_reg = 0, nf = 0;
    char **files = xcalloc((size_t)argc + 1, sizeof *files);
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "--region") == 0 && i + 1 < argc) {
            if (s_parse_region(argv[++i], &reg) != 0) {
                log_error("--region wants x0,y0,x1,y1");
                free(files);
                return 2;
            }
            has_reg = 1;
        } else {
            files[nf++] = argv[i];
        }
    }
    if (nf < 2) {
        log_error("flicker wants at least two images");
        free(files);
        return 2;
    }
    int w0 = 0, h0 = 0, rc = 1;
    float *prev = NULL, *cur = NULL;
    double sum = 0;
    s_region c = {0, 0, 0, 0};
    for (int i = 0; i < nf; i++) {
        int w, h;
        if (s_read(files[i], &w, &h, &cur) != 0) goto out;
        if (i == 0) {
            w0 = w;
            h0 = h;
            c = s_clip(has_reg ? &reg : NULL, w, h);
        } else if (w != w0 || h != h0) {
            log_error("flicker: %s is %dx%d, not %dx%d", files[i], w, h, w0, h0);
            goto out;
        }
        if (prev) {
            double ad = 0;
            size_t n = 0;
            for (int y = c.y0; y < c.y1; y++)
                for (int x = c.x0; x < c.x1; x++)
                    for (int k = 0; k < 3; k++, n++) {
                        size_t p = 4 * ((size_t)y * (size_t)w + (size_t)x) + (size_t)k;
                        ad += fabs((double)cur[p] - (double)prev[p]);
                    }
            sum += n ? ad / (double)n : 0;
        }
        free(prev);
        prev = cur;
        cur = NULL;
    }
    printf("flicker=%.6g pairs=%d region=%d,%d,%d,%d\n", sum / (nf - 1), nf - 1, c.x0, c.y0, c.x1,
           c.y1);
    rc = 0;
out:
    free(prev);
    free(cur);
    free(files);
    return rc;
}

static int s_cmd_mean(int argc, char **argv)
{
    if (argc < 2) {
        log_error("mean wants OUT.exr IN.exr ...");
        return 2;
    }
    int w0 = 0, h0 = 0, rc = 1;
    double *acc = NULL;
    float *img = NULL, *out = NULL;
    for (int i = 1; i < argc; i++) {
        int w, h;
        if (s_read(argv[i], &w, &h, &img) != 0) goto out;
        if (i == 1) {
            w0 = w;
            h0 = h;
            acc = xcalloc((size_t)w * (size_t)h * 4, sizeof *acc);
        } else if (w != w0 || h != h0) {
            log_error("mean: %s is %dx%d, not %dx%d", argv[i], w, h, w0, h0);
            goto out;
        }
        for (size_t p = 0; p < (size_t)w * (size_t)h * 4; p++) acc[p] += img[p];
        free(img);
        img = NULL;
    }
    size_t np = (size_t)w0 * (size_t)h0 * 4;
    out = xmalloc(np * sizeof *out);
    for (size_t p = 0; p < np; p++) out[p] = (float)(acc[p] / (argc - 1));
    char err[S_ERRLEN];
    if (image_write(argv[0], w0, h0, out, NULL, err, sizeof err) != 0) {
        log_error("%s", err);
        goto out;
    }
    rc = 0;
out:
    free(acc);
    free(img);
    free(out);
    return rc;
}

/* ---- Timed renders ------------------------------------------------------------------------ */

/* CPU seconds of the whole process: unlike wall time, other processes on the machine do not
 * add to it, and unlike the child's rusage it leaves out loading the ~260 shared libraries. */
static double s_cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void s_print_frame(void *ctx, const local_frame_t *f)
{
    (void)ctx;
    printf("frame %d: %.4f s cpu, %.4f s wall, %zu particles, error %.6g, %llu samples -> %s\n",
           f->frame, f->seconds, f->wall, f->particles, f->error,
           (unsigned long long)f->stats.samples, f->path);
}

/* One job of s_cmd_render: bin/stf render's loop (master/local.c: dynamics, particle map, tiles
 * of 32; the image write is not timed), so that the study times exactly the span whose wall
 * seconds bin/stf prints. */
static int s_render_job(int argc, char **argv)
{
    char err[S_ERRLEN];
    cli_scene_opts_t so;
    cli_scene_opts_init(&so, argc);
    const char *pattern = NULL;
    long threads = 1;
    int rc = 2;
    for (int i = 0; i < argc; i++) {
        int r = cli_scene_arg(&so, argc, argv, &i, err, sizeof err);
        if (r < 0) goto usage_err;
        if (r > 0) continue;
        if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            pattern = argv[++i];
        } else if (strcmp(argv[i], "--threads") == 0 && i + 1 < argc) {
            if (args_option_int("--threads", argv[++i], 1, POOL_MAX_THREADS, &threads, err,
                                sizeof err))
                goto usage_err;
        } else {
            snprintf(err, sizeof err, "render: unknown option '%s'", argv[i]);
            goto usage_err;
        }
    }
    if (!pattern) {
        snprintf(err, sizeof err, "render: --out PATTERN is required");
        goto usage_err;
    }
    scene_t s;
    int first, last;
    mesh_set_t meshes;
    anim_t *files;
    if (cli_job_build(&so, pattern, CLI_OUT_IMAGE, &s, &first, &last, &meshes, &files, err,
                      sizeof err)) {
        mesh_set_free(&meshes);
        goto usage_err;
    }
    rc = 0;

    /* The frames are timed in process CPU time, so OpenImageIO is loaded first: a load in the
     * background (local_run's image_preload) would be counted in the first frames. */
    if (image_load(err, sizeof err)) {
        log_error("%s", err);
        anim_free(files);
        mesh_set_free(&meshes);
        cli_scene_opts_free(&so);
        return 1;
    }
    local_opts_t lo;
    local_opts_init(&lo);
    lo.clock = s_cpu_now;
    lo.threads = (int)threads;
    lo.frame_done = s_print_frame;
    lo.meshes = &meshes;
    lo.anim = files;
    if (local_run(&s, first, last, pattern, CLI_OUT_IMAGE, &lo, err, sizeof err)) {
        log_error("%s", err);
        rc = 1;
    }
    anim_free(files);
    mesh_set_free(&meshes);
    cli_scene_opts_free(&so);
    return rc;

usage_err:
    rc = 2;
    log_error("%s", err);
    cli_scene_opts_free(&so);
    return rc;
}

/* Jobs separated by --next, run in order in this one process: the start-up costs more CPU than
 * a small render, so the study batches its sweeps. Stops at the first failing job. */
static int s_cmd_render(int argc, char **argv)
{
    int start = 0;
    for (int i = 0; i <= argc; i++) {
        if (i < argc && strcmp(argv[i], "--next") != 0) continue;
        int rc = s_render_job(i - start, argv + start);
        if (rc != 0) return rc;
        start = i + 1;
    }
    return 0;
}

/* ---- Scenes and particle sets ------------------------------------------------------------- */

/* Defaults, then every --set; other arguments are errors. */
static int s_scene_args(int argc, char **argv, scene_t *s)
{
    char err[S_ERRLEN];
    scene_defaults(s);
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
            if (scene_set(s, argv[++i], err, sizeof err) != 0) {
                log_error("%s", err);
                return -1;
            }
        } else {
            log_error("unexpected argument '%s'", argv[i]);
            return -1;
        }
    }
    if (scene_validate(s, err, sizeof err) != 0) {
        log_error("%s", err);
        return -1;
    }
    return 0;
}

/* The particles of frame (one time slice: gas.history is forced to 1). */
static int s_frame_particles(const scene_t *s0, int frame, pset_t *ps)
{
    scene_t s = *s0;
    s.history = 1;
    anim_t *a = anim_new(&s);
    if (!a) return -1;
    int rc = anim_frame(a, frame, ps, NULL, 0);
    anim_free(a);
    return rc;
}

static double s_gauss(rng_t *r)
{
    double u1 = rng_uniform(r), u2 = rng_uniform(r);
    return sqrt(-2.0 * log(1.0 - u1)) * cos(2.0 * M_PI * u2);
}

/* The full kernel sum sqrt(k2/pi) sum_i exp(-k2 d_i^2) over every particle: claim (a)'s
 * reference. Its integral over space is N pi / k2. */
static double s_kernel_sum(const pset_t *ps, const float q[3], double k2)
{
    double sum = 0;
    for (size_t i = 0; i < ps->n; i++) sum += exp(-k2 * (double)kdtree_dist2(q, ps->x[i], ps->y[i], ps->z[i]));
    return sqrt(k2 / M_PI) * sum;
}

/* ---- Claim (a): particle map against grids ------------------------------------------------ */

typedef struct {
    float lo[3];
    double h;           /* cell edge */
    int n[3];
    double *cnt;        /* nearest-grid-point counts */
    double *cic;        /* cloud-in-cell weights at the cell centres */
} s_grid;

static size_t s_cell(const s_grid *g, int i, int j, int k)
{
    return ((size_t)k * (size_t)g->n[1] + (size_t)j) * (size_t)g->n[0] + (size_t)i;
}

/* Cells of edge (longest side of the bounds) / res over the bounds; particles deposited by
 * nearest cell and by trilinear (cloud-in-cell) weights onto the cell centres. */
static void s_grid_build(s_grid *g, const pset_t *ps, const float lo[3], const float hi[3], int res)
{
    double ext = 0;
    for (int a = 0; a < 3; a++) ext = fmax(ext, (double)hi[a] - lo[a]);
    g->h = ext / res;
    size_t total = 1;
    for (int a = 0; a < 3; a++) {
        g->lo[a] = lo[a];
        int n = (int)ceil(((double)hi[a] - lo[a]) / g->h);
        g->n[a] = n < 1 ? 1 : n;
        total *= (size_t)g->n[a];
    }
    g->cnt = xcalloc(total, sizeof *g->cnt);
    g->cic = xcalloc(total, sizeof *g->cic);
    for (size_t p = 0; p < ps->n; p++) {
        double u[3] = {ps->x[p], ps->y[p], ps->z[p]};
        int c[3], c0[3];
        double f[3];
        for (int a = 0; a < 3; a++) {
            double gpos = (u[a] - g->lo[a]) / g->h;
            c[a] = (int)floor(gpos);
            if (c[a] >= g->n[a]) c[a] = g->n[a] - 1;
            if (c[a] < 0) c[a] = 0;
            double cc = gpos - 0.5;     /* in units of cell centres */
            c0[a] = (int)floor(cc);
            f[a] = cc - c0[a];
        }
        g->cnt[s_cell(g, c[0], c[1], c[2])] += 1;
        for (int corner = 0; corner < 8; corner++) {
            int idx[3];
            double wgt = 1;
            for (int a = 0; a < 3; a++) {
                int up = (corner >> a) & 1;
                idx[a] = c0[a] + up;
                wgt *= up ? f[a] : 1 - f[a];
            }
            /* Weight falling outside the grid goes to the nearest edge cell, conserving mass. */
            for (int a = 0; a < 3; a++) idx[a] = idx[a] < 0 ? 0 : idx[a] >= g->n[a] ? g->n[a] - 1 : idx[a];
            g->cic[s_cell(g, idx[0], idx[1], idx[2])] += wgt;
        }
    }
}

static void s_grid_free(s_grid *g)
{
    free(g->cnt);
    free(g->cic);
}

/* Nearest-cell density at q: count / volume * pi / k2 (the kernel's mass). */
static double s_grid_ngp(const s_grid *g, const float q[3], double k2)
{
    int c[3];
    for (int a = 0; a < 3; a++) {
        c[a] = (int)floor(((double)q[a] - g->lo[a]) / g->h);
        if (c[a] < 0 || c[a] >= g->n[a]) return 0;
    }
    return g->cnt[s_cell(g, c[0], c[1], c[2])] / (g->h * g->h * g->h) * M_PI / k2;
}

/* Cloud-in-cell density at q: trilinear interpolation of the centre weights. */
static double s_grid_cic(const s_grid *g, const float q[3], double k2)
{
    int c0[3];
    double f[3];
    for (int a = 0; a < 3; a++) {
        double cc = ((double)q[a] - g->lo[a]) / g->h - 0.5;
        c0[a] = (int)floor(cc);
        f[a] = cc - c0[a];
    }
    double v = 0;
    for (int corner = 0; corner < 8; corner++) {
        int idx[3], out = 0;
        double wgt = 1;
        for (int a = 0; a < 3; a++) {
            int up = (corner >> a) & 1;
            idx[a] = c0[a] + up;
            wgt *= up ? f[a] : 1 - f[a];
            if (idx[a] < 0 || idx[a] >= g->n[a]) out = 1;
        }
        if (!out) v += wgt * g->cic[s_cell(g, idx[0], idx[1], idx[2])];
    }
    return v / (g->h * g->h * g->h) * M_PI / k2;
}

/* Fraction of cells with no particle among the cells "inside the gas": those whose centre has
 * a reference density of at least frac_thresh times the mean reference at the sample points. */
static double s_grid_empty_inside(const s_grid *g, const pset_t *ps, double k2, double thresh)
{
    size_t inside = 0, empty = 0;
    for (int k = 0; k < g->n[2]; k++)
        for (int j = 0; j < g->n[1]; j++)
            for (int i = 0; i < g->n[0]; i++) {
                float q[3] = {(float)(g->lo[0] + (i + 0.5) * g->h), (float)(g->lo[1] + (j + 0.5) * g->h),
                              (float)(g->lo[2] + (k + 0.5) * g->h)};
                if (s_kernel_sum(ps, q, k2) < thresh) continue;
                inside++;
                if (g->cnt[s_cell(g, i, j, k)] == 0) empty++;
            }
    return inside ? (double)empty / (double)inside : 0;
}

typedef struct {
    double sum_abs, sum_sq, zero;
    size_t n;
} s_acc;

static void s_acc_add(s_acc *a, double est, double ref)
{
    double e = (est - ref) / ref;
    a->sum_abs += fabs(e);
    a->sum_sq += e * e;
    a->zero += est == 0;
    a->n++;
}

static void s_acc_print(const char *method, int param, double rate, size_t np, const s_acc *a,
                        double empty)
{
    double n = a->n ? (double)a->n : 1;
    printf("grid,%s,%d,%g,%zu,%.4g,%.4g,%.4g,", method, param, rate, np, a->sum_abs / n,
           sqrt(a->sum_sq / n), a->zero / n);
    if (empty >= 0) printf("%.4g\n", empty);
    else printf("\n");
}

static int s_cmd_grid(int argc, char **argv)
{
    scene_t s0;
    if (s_scene_args(argc, argv, &s0) != 0) return 2;
    const double rates[] = {10, 30, 100, 300};
    const int ks[] = {3, 7, 15, 31, 63};
    const int res[] = {4, 8, 16, 32, 64};
    const int npts = 2000, frame = 48;
    const double k2 = s0.k2, sig = 1.0 / sqrt(2.0 * k2);
    printf("# claim (a), frame %d, history 1, k2 %g: reference = sqrt(k2/pi) sum over ALL particles "
           "of exp(-k2 d^2) at %d points drawn from that density (a particle plus a kernel-shaped "
           "Gaussian offset, sigma %.3g per axis)\n", frame, k2, npts, sig);
    printf("# knn: n * rho_eq4 = the same kernel sum over the k nearest only (eq. 4 divides by n; "
           "times n it is the kernel sum truncated to the k nearest, which underestimates it)\n");
    printf("# grid_ngp / grid_cic: particles per cell (nearest cell / cloud-in-cell) / cell volume "
           "* pi/k2 (the kernel's mass); res = cells along the longest side of the particle bounds\n");
    printf("# empty_inside: fraction of empty cells among cells whose centre has reference >= 5%% "
           "of the mean reference at the sample points; zero_frac: points where the estimate is 0\n");
    printf("csv,method,param,rate,particles,mean_rel_err,rms_rel_err,zero_frac,empty_inside\n");
    for (size_t ri = 0; ri < sizeof rates / sizeof rates[0]; ri++) {
        scene_t s = s0;
        s.rate = rates[ri];
        pset_t ps;
        pset_init(&ps);
        if (s_frame_particles(&s, frame, &ps) != 0 || ps.n == 0) {
            log_error("grid: no particles at frame %d for rate %g", frame, s.rate);
            pset_free(&ps);
            return 1;
        }
        kdtree_t *kd = kdtree_new(ps.x, ps.y, ps.z, ps.t, ps.n);
        float lo[3], hi[3];
        pset_bounds(&ps, lo, hi);
        float *q = xmalloc(3 * (size_t)npts * sizeof *q);
        double *ref = xmalloc((size_t)npts * sizeof *ref), mean_ref = 0;
        rng_t r;
        rng_init(&r, 2024, (uint64_t)ri, 0, 0);
        for (int p = 0; p < npts; p++) {
            size_t i = (size_t)(rng_uniform(&r) * (double)ps.n);
            if (i >= ps.n) i = ps.n - 1;
            q[3 * p + 0] = (float)(ps.x[i] + sig * s_gauss(&r));
            q[3 * p + 1] = (float)(ps.y[i] + sig * s_gauss(&r));
            q[3 * p + 2] = (float)(ps.z[i] + sig * s_gauss(&r));
            ref[p] = s_kernel_sum(&ps, q + 3 * p, k2);
            mean_ref += ref[p] / npts;
        }
        for (size_t ki = 0; ki < sizeof ks / sizeof ks[0]; ki++) {
            s_acc a = {0};
            for (int p = 0; p < npts; p++) {
                float d2[GAS_MAX_K];
                uint32_t idx[GAS_MAX_K];
                int n = kdtree_knn(kd, q + 3 * p, -INFINITY, INFINITY, ks[ki], idx, d2);
                s_acc_add(&a, gas_eq4_density(d2, n, n, k2) * n, ref[p]);
            }
            s_acc_print("knn", ks[ki], s.rate, ps.n, &a, -1);
        }
        for (size_t gi = 0; gi < sizeof res / sizeof res[0]; gi++) {
            s_grid g;
            s_grid_build(&g, &ps, lo, hi, res[gi]);
            s_acc a = {0}, b = {0};
            for (int p = 0; p < npts; p++) {
                s_acc_add(&a, s_grid_ngp(&g, q + 3 * p, k2), ref[p]);
                s_acc_add(&b, s_grid_cic(&g, q + 3 * p, k2), ref[p]);
            }
            double empty = s_grid_empty_inside(&g, &ps, k2, 0.05 * mean_ref);
            s_acc_print("grid_ngp", res[gi], s.rate, ps.n, &a, empty);
            s_acc_print("grid_cic", res[gi], s.rate, ps.n, &b, empty);
            s_grid_free(&g);
        }
        free(q);
        free(ref);
        kdtree_free(kd);
        pset_free(&ps);
    }
    return 0;
}

/* ---- Eq. 3 against the analytic transmittance --------------------------------------------- */

static int s_cmd_eq3(int argc, char **argv)
{
    scene_t s;
    if (s_scene_args(argc, argv, &s) != 0) return 2;
    const double Rs[] = {0.05, 0.1, 0.15, 0.25, 0.4, 0.6};
    const double rps[] = {0.02, 0.05, 0.1, 0.2};
    const int nrays = 4000, frame = 48;
    pset_t ps;
    pset_init(&ps);
    if (s_frame_particles(&s, frame, &ps) != 0 || ps.n == 0) {
        log_error("eq3: no particles at frame %d", frame);
        pset_free(&ps);
        return 1;
    }
    float lo[3], hi[3];
    pset_bounds(&ps, lo, hi);
    double diag = 0;
    for (int a = 0; a < 3; a++) diag += ((double)hi[a] - lo[a]) * ((double)hi[a] - lo[a]);
    double half = sqrt(diag) + 3.0 / sqrt(s.k2);
    /* Each ray: a line through a particle offset by a kernel-shaped Gaussian, random direction,
     * long enough to cross every particle, so every ray meets gas. Per ray keep the squared
     * distances and projections once; each (R, rp) then only recounts. */
    float *a = xmalloc(3 * (size_t)nrays * sizeof *a), *dir = xmalloc(3 * (size_t)nrays * sizeof *dir);
    float *d2 = xmalloc((size_t)nrays * ps.n * sizeof *d2);
    double *lineint = xmalloc((size_t)nrays * sizeof *lineint);
    rng_t r;
    rng_init(&r, 303, 0, 0, 0);
    double sig = 1.0 / sqrt(2.0 * s.k2);
    for (int i = 0; i < nrays; i++) {
        size_t p = (size_t)(rng_uniform(&r) * (double)ps.n);
        if (p >= ps.n) p = ps.n - 1;
        double c[3] = {ps.x[p] + sig * s_gauss(&r), ps.y[p] + sig * s_gauss(&r), ps.z[p] + sig * s_gauss(&r)};
        double dv[3] = {s_gauss(&r), s_gauss(&r), s_gauss(&r)};
        double dn = sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]);
        float b[3];
        for (int k = 0; k < 3; k++) {
            a[3 * i + k] = (float)(c[k] - half * dv[k] / dn);
            b[k] = (float)(c[k] + half * dv[k] / dn);
        }
        float L;
        kdtree_segment_setup(a + 3 * i, b, dir + 3 * i, &L);
        double sum = 0;
        for (size_t j = 0; j < ps.n; j++) {
            float q[3] = {ps.x[j], ps.y[j], ps.z[j]}, sp;
            d2[(size_t)i * ps.n + j] = kdtree_seg_dist2(q, a + 3 * i, dir + 3 * i, L, &sp);
            /* The analytic side uses the distance from the line, as the renderer does when the
             * particle projects inside the segment (all do: the segment overhangs the bounds). */
            sum += gas_kernel_line_integral(d2[(size_t)i * ps.n + j], sp, 0.0, L, s.k2);
        }
        lineint[i] = sum;
    }
    printf("# eq. 3 T = exp(-N (rp/R)^2), N = particles within R of the ray, against the analytic "
           "T = exp(-k2 rp^2 sum_i lineint_i) (cross-section pi rp^2 per particle spread as the "
           "eq. 4 kernel, k2 = %g); %d rays through frame %d's %zu particles (history 1)\n",
           s.k2, nrays, frame, ps.n);
    printf("csv,R,rp,mean_abs_err,rms_err,max_abs_err,mean_T_analytic,mean_T_eq3,bias\n");
    for (size_t ri = 0; ri < sizeof Rs / sizeof Rs[0]; ri++)
        for (size_t pi = 0; pi < sizeof rps / sizeof rps[0]; pi++) {
            double R = Rs[ri], rp = rps[pi];
            if (rp > R) continue;
            float R2 = (float)R * (float)R;
            double sa = 0, ss = 0, mx = 0, ta_sum = 0, t3_sum = 0, bias = 0;
            for (int i = 0; i < nrays; i++) {
                size_t N = 0;
                for (size_t j = 0; j < ps.n; j++) N += d2[(size_t)i * ps.n + j] <= R2;
                double t3 = gas_eq3_transmittance((double)N, rp, R);
                double ta = exp(-s.k2 * rp * rp * lineint[i]);
                double e = t3 - ta;
                sa += fabs(e);
                ss += e * e;
                bias += e;
                if (fabs(e) > mx) mx = fabs(e);
                ta_sum += ta;
                t3_sum += t3;
            }
            printf("eq3,%g,%g,%.4g,%.4g,%.4g,%.4g,%.4g,%.4g\n", R, rp, sa / nrays, sqrt(ss / nrays),
                   mx, ta_sum / nrays, t3_sum / nrays, bias / nrays);
        }
    free(a);
    free(dir);
    free(d2);
    free(lineint);
    pset_free(&ps);
    return 0;
}

/* ---- Dynamics against dt ------------------------------------------------------------------ */

typedef struct {
    size_t n;
    uint32_t *id;
    vec3_t *pos;
    double seconds;
} s_track;

static void s_run(const scene_t *s, double T, s_track *tr)
{
    dyn_t *d = dyn_new(s, NULL, 0);
    double t0 = clock_now();
    dyn_advance_to(d, T);
    tr->seconds = clock_now() - t0;
    size_t n = dyn_alive(d);
    tr->id = xmalloc((n ? n : 1) * sizeof *tr->id);
    tr->pos = xmalloc((n ? n : 1) * sizeof *tr->pos);
    tr->n = dyn_positions(d, tr->id, tr->pos, NULL, n);
    dyn_free(d);
}

/* RMS position difference over the ids alive in both (both lists ascend by id). */
static double s_track_err(const s_track *a, const s_track *ref, size_t *matched)
{
    size_t i = 0, j = 0, m = 0;
    double se = 0;
    while (i < a->n && j < ref->n) {
        if (a->id[i] < ref->id[j]) i++;
        else if (a->id[i] > ref->id[j]) j++;
        else {
            vec3_t dd = v3_sub(a->pos[i], ref->pos[j]);
            se += v3_dot(dd, dd);
            m++;
            i++;
            j++;
        }
    }
    *matched = m;
    return m ? sqrt(se / (double)m) : 0;
}

static void s_track_free(s_track *t)
{
    free(t->id);
    free(t->pos);
}

static int s_cmd_dyn(int argc, char **argv)
{
    double ref_dt = 1e-5;
    if (argc >= 2 && strcmp(argv[0], "--ref-dt") == 0) {
        char *end;
        ref_dt = strtod(argv[1], &end);
        if (*end != '\0' || !(ref_dt > 0 && ref_dt < 1.0 / 3072)) {
            log_error("--ref-dt %s: expected a number in (0, 1/3072)", argv[1]);
            return 2;
        }
        argc -= 2;
        argv += 2;
    }
    scene_t s0;
    if (s_scene_args(argc, argv, &s0) != 0) return 2;
    const int divs[] = {24, 48, 96, 192, 384, 768, 1536, 3072};
    const int nd = (int)(sizeof divs / sizeof divs[0]);
    const double T = anim_frame_time(&s0, 48);
    const double drags[] = {s0.drag, 1e4};
    printf("# trajectory error at t = %.4f s (frame 48): RMS position difference over particles "
           "alive in both runs, matched by id, against dt = %g; order from consecutive halvings "
           "and a least-squares fit of log error on log dt\n", T, ref_dt);
    printf("csv,drag,dt,seconds,rms_error,matched,order_pair\n");
    for (int c = 0; c < 2; c++) {
        scene_t s = s0;
        s.drag = drags[c];
        s.dt = ref_dt;
        s_track ref;
        s_run(&s, T, &ref);
        double le_prev = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
        int m = 0;
        for (int i = 0; i < nd; i++) {
            s.dt = 1.0 / divs[i];
            s_track tr;
            s_run(&s, T, &tr);
            size_t matched;
            double e = s_track_err(&tr, &ref, &matched);
            double le = log(e), lx = log(s.dt);
            printf("dyn,%g,1/%d,%.4g,%.4g,%zu,", s.drag, divs[i], tr.seconds, e, matched);
            if (i > 0 && e > 0) printf("%.3f\n", (le_prev - le) / log((double)divs[i] / divs[i - 1]));
            else printf("\n");
            if (e > 0) {
                sx += lx;
                sy += le;
                sxx += lx * lx;
                sxy += lx * le;
                m++;
            }
            le_prev = le;
            s_track_free(&tr);
        }
        double order = m > 1 ? (m * sxy - sx * sy) / (m * sxx - sx * sx) : NAN;
        printf("dyn_fit drag=%g fitted_order=%.3f ref_dt=%g ref_seconds=%.3f ref_particles=%zu\n",
               s.drag, order, ref_dt, ref.seconds, ref.n);
        s_track_free(&ref);
    }
    return 0;
}

int main(int argc, char **argv)
{
    log_set_program("stf-study");
    if (argc < 2 || strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        s_usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    const char *cmd = argv[1];
    int n = argc - 2;
    char **rest = argv + 2;
    /* One text documents every command's options: COMMAND --help prints it. */
    for (int i = 0; i < n; i++)
        if (strcmp(rest[i], "--help") == 0 || strcmp(rest[i], "-h") == 0) {
            s_usage(stdout);
            return 0;
        }
    if (strcmp(cmd, "render") == 0) return s_cmd_render(n, rest);
    if (strcmp(cmd, "compare") == 0) return s_cmd_compare(n, rest);
    if (strcmp(cmd, "flicker") == 0) return s_cmd_flicker(n, rest);
    if (strcmp(cmd, "mean") == 0) return s_cmd_mean(n, rest);
    if (strcmp(cmd, "grid") == 0) return s_cmd_grid(n, rest);
    if (strcmp(cmd, "eq3") == 0) return s_cmd_eq3(n, rest);
    if (strcmp(cmd, "dyn") == 0) return s_cmd_dyn(n, rest);
    log_error("unknown command '%s' (try --help)", cmd);
    return 2;
}
