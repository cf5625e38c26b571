/* output.c: writing a stitched frame: its path from the job's pattern, its metadata from the
 * job's scene, and the image through OpenImageIO. */
#include "master/output.h"
#include "common/args.h"
#include "common/image.h"
#include "common/xalloc.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* An adaptive frame's samples a pixel on average. */
static double s_spp_mean(const sched_frame_t *f)
{
    return (double)f->tally.samples / ((double)f->width * (double)f->height);
}

/* *acc = a x b, or 0 with *acc = UINT64_MAX on overflow. */
static int s_mul(uint64_t a, uint64_t b, uint64_t *acc)
{
    if (b && a > UINT64_MAX / b) {
        *acc = UINT64_MAX;
        return 0;
    }
    *acc = a * b;
    return 1;
}

int output_frame_bytes(const scene_t *s, uint64_t *bytes)
{
    passes_t pl;
    passes_layout(s, &pl);
    uint64_t npix, px, stitched, write = 0, smp;
    int ok = s_mul((uint64_t)(s->width > 0 ? s->width : 0),
                   (uint64_t)(s->height > 0 ? s->height : 0), &npix) &&
             s_mul((uint64_t)pl.channels, sizeof(float), &px) && s_mul(npix, px, &stitched);
    if (ok && pl.deep >= 0)
        ok = s_mul((uint64_t)pl.deep_bins + 1, IMAGE_DEEP_CHANNELS * sizeof(float), &smp) &&
             smp <= UINT64_MAX - sizeof(unsigned) &&
             s_mul(npix, smp + sizeof(unsigned), &write);
    else if (ok && pl.nflat > 4)
        ok = s_mul(npix, (uint64_t)pl.nflat * sizeof(float), &write);
    if (!ok || stitched > UINT64_MAX - write) {
        *bytes = UINT64_MAX;
        return -1;
    }
    *bytes = stitched + write;
    return 0;
}

uint64_t output_frame_bytes_max(void)
{
    unsigned long long mem = xalloc_machine_bytes();
    return mem > 0 ? (uint64_t)mem / 2 : OUTPUT_FRAME_BYTES_FALLBACK;
}

int output_check_frame_bytes(const scene_t *s, char *err, size_t errlen)
{
    uint64_t need, max = output_frame_bytes_max();
    int over = output_frame_bytes(s, &need);
    if (!over && need <= max) return 0;
    char needs[48];
    if (over) snprintf(needs, sizeof needs, "more than 2^64");
    else snprintf(needs, sizeof needs, "%llu", (unsigned long long)need);
    snprintf(err, errlen, "image.width %d x image.height %d with image.passes %s%s%s and "
             "image.deep %d (image.deep_samples %d) needs %s bytes a frame, more than the %llu "
             "allowed (half this machine's memory)", s->width, s->height, "beauty",
             s->passes & SCENE_PASS_GAS ? ",gas" : "", s->passes & SCENE_PASS_Z ? ",z" : "",
             s->deep, s->deep_samples, needs, (unsigned long long)max);
    return -1;
}

/* The metadata a frame's file carries; hash is the caller's buffer. */
static image_meta_t s_meta(const scene_t *s, const sched_frame_t *f, double seconds,
                           char hash[SCENE_HASH_LEN + 1])
{
    scene_hash(s, hash);
    int adaptive = s->target_error > 0;
    return (image_meta_t){f->frame, s->spp, s->history, seconds, s->name, s->exr_half, hash,
                          sched_frame_error(f), adaptive ? s->target_error : 0,
                          adaptive ? s_spp_mean(f) : 0};
}

/* The frame's file: its beauty, with the layers its scene asks for, or its deep samples; by
 * handle (dirfd, name) when dirfd >= 0, else by path. */
int output_write_frame(const scene_t *s, const sched_frame_t *f, double seconds, int dirfd,
                       const char *name, const char *path, char *err, size_t errlen)
{
    char hash[SCENE_HASH_LEN + 1];
    image_meta_t meta = s_meta(s, f, seconds, hash);
    const passes_t *pl = &f->layout;
    size_t npix = (size_t)f->width * (size_t)f->height, nx = (size_t)(pl->channels - 4);
    const char *names[PASSES_MAX_CHANNELS];
    image_layers_t layers = {0, names, f->extra};
    image_deep_t deep = {NULL, NULL};
    image_frame_t fr = {f->width, f->height, f->rgba, &layers, NULL};
    unsigned *count = NULL;
    float *smp = NULL;
    int rc = -1;
    if (pl->deep >= 0) {
        /* image.deep: every pixel's bins as deep samples (passes_deep_samples). */
        count = calloc(npix, sizeof *count);
        smp = malloc(npix * ((size_t)pl->deep_bins + 1) * IMAGE_DEEP_CHANNELS * sizeof(float));
        if (!count || !smp) {
            snprintf(err, errlen, "%s: cannot allocate the deep samples of a %d x %d frame", path,
                     f->width, f->height);
            goto out;
        }
        size_t n = 0;
        for (size_t p = 0; p < npix; p++) {
            const float *px = f->extra + p * nx + (size_t)(pl->deep - 4);
            count[p] = (unsigned)passes_deep_samples(pl, px, smp + n * IMAGE_DEEP_CHANNELS);
            n += count[p];
        }
        deep = (image_deep_t){count, smp};
        fr.deep = &deep;
        fr.layers = NULL;
    } else {
        for (int c = 4; c < pl->nflat; c++) names[c - 4] = passes_channel_name(pl, c);
        layers.n = pl->nflat - 4;
    }
    rc = dirfd >= 0 ? image_write_frame_at(dirfd, name, path, &fr, &meta, err, errlen)
                    : image_write_frame(path, &fr, &meta, err, errlen);
out:
    free(count);
    free(smp);
    return rc;
}

void output_error_text(const sched_job_t *j, const sched_frame_t *f, char *buf, size_t len)
{
    const scene_t *s = &j->scene;
    double e = sched_frame_error(f);
    if (s->target_error <= 0) {
        snprintf(buf, len, "error %.4g", e);
        return;
    }
    int n = snprintf(buf, len, "error %.4g (target %.4g, %.1f spp on average, %u rounds", e,
                     s->target_error, s_spp_mean(f), (unsigned)f->tally.rounds + 1);
    if (f->pass > 0 && n > 0 && (size_t)n < len)
        n += snprintf(buf + n, len - (size_t)n, ", %d passes", f->pass + 1);
    if (n > 0 && (size_t)n < len) n += snprintf(buf + n, len - (size_t)n, ")");
    if (f->tally.capped > 0 && n > 0 && (size_t)n < len)
        n += snprintf(buf + n, len - (size_t)n, ", stopped at max_spp %d for %llu pixels",
                      s->max_spp, (unsigned long long)f->tally.capped);
    /* A frame takes passes until it meets its target (master/sched.c), or its plan is at the
     * floor, or SCHED_MAX_PASSES: then it ends above its target, and says so. */
    if (e > s->target_error && n > 0 && (size_t)n < len)
        snprintf(buf + n, len - (size_t)n, ", above its target");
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
