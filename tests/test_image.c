/* test_image.c: image_oiio.cpp through image.h: EXR float/half round trips, the PNG sRGB encode
 * against the closed-form OETF, metadata, error messages, and no temporary files left behind. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include "common/image.h"

#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define W 7
#define H 5

typedef struct {
    char dir[64];
} s_fixture;

static int s_setup(void **state)
{
    s_fixture *f = calloc(1, sizeof *f);
    if (!f) return -1;
    snprintf(f->dir, sizeof f->dir, "/tmp/test_image.XXXXXX");
    if (!mkdtemp(f->dir)) {
        free(f);
        return -1;
    }
    *state = f;
    return 0;
}

/* Removes regular files and empty subdirectories (one level is all the tests create). */
static int s_teardown(void **state)
{
    s_fixture *f = *state;
    DIR *d = opendir(f->dir);
    if (d) {
        struct dirent *e;
        while ((e = readdir(d))) {
            if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
            char p[512];
            snprintf(p, sizeof p, "%s/%s", f->dir, e->d_name);
            if (remove(p) != 0) rmdir(p);
        }
        closedir(d);
    }
    int rc = rmdir(f->dir);
    free(f);
    return rc;
}

static void s_path(const s_fixture *f, const char *name, char *out, size_t n)
{
    snprintf(out, n, "%s/%s", f->dir, name);
}

/* Directory entries other than . and ..; also fails the test if any looks like a temp file. */
static int s_count_entries(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
        assert_null(strstr(e->d_name, ".tmp"));
        n++;
    }
    closedir(d);
    return n;
}

/* A gradient that differs along both axes (so a flip or transpose shows), with values outside
 * [0,1] and a varying alpha: EXR must keep all of them. */
static void s_gradient(float *px)
{
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            float *p = px + 4 * (y * W + x);
            p[0] = (float)x / (W - 1) * 3.0f - 0.5f;
            p[1] = (float)y / (H - 1) + 1e-3f * (float)x;
            p[2] = 0.123456789f * (float)(x * H + y);
            p[3] = 1.0f - 0.1f * (float)y;
        }
}

static void test_exr_float_exact(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "frame.exr", path, sizeof path);
    float px[W * H * 4];
    s_gradient(px);
    image_meta_t m = {.frame = 1, .spp = 4, .history = 2, .seconds = 0.5, .scene_name = "t"};
    assert_int_equal(image_write(path, W, H, px, &m, err, sizeof err), 0);

    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), 0);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    assert_memory_equal(back, px, sizeof px);
    free(back);
    assert_int_equal(s_count_entries(f->dir), 1);

    /* The rename must not leave a temp-file mode behind: the frame gets 0666 less the umask. */
    mode_t mask = umask(0);
    umask(mask);
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    assert_int_equal(st.st_mode & 0777, 0666 & ~mask);
}

static void test_exr_half_precision(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "frame_half.EXR", path, sizeof path);
    float px[W * H * 4];
    s_gradient(px);
    image_meta_t m = {.exr_half = 1};
    assert_int_equal(image_write(path, W, H, px, &m, err, sizeof err), 0);

    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), 0);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    int inexact = 0;
    for (int i = 0; i < W * H * 4; i++) {
        /* Half has an 11-bit significand: round-to-nearest errs by at most 2^-11 relative for
         * normals; 2^-25 covers the subnormal spacing near zero. */
        double tol = fabs(px[i]) * ldexp(1.0, -11) + ldexp(1.0, -25);
        assert_true(fabs((double)back[i] - px[i]) <= tol);
        if (back[i] != px[i]) inexact++;
    }
    /* Proves the file really is half: 0.123456789 * k is not representable in 11 bits. */
    assert_true(inexact > 0);
    free(back);
}

static double s_srgb_oetf(double v)
{
    if (v <= 0.0) return 0.0;
    if (v >= 1.0) return 1.0;
    return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}

static void test_png_srgb_encode(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "frame.png", path, sizeof path);
    /* Row 0: hand-picked values; row 1: a ramp across the linear/power seam and beyond [0,1]. */
    enum { PW = 12, PH = 2 };
    const float picked[PW] = {0.0f, 1.0f, 0.5f, 0.0031308f, 0.002f, 0.01f,
                              0.18f, 2.0f, -0.5f, 1e6f, 0.0031f, 0.0032f};
    float px[PW * PH * 4];
    for (int x = 0; x < PW; x++) {
        float r = (float)x / (PW - 1) * 1.2f - 0.1f;
        for (int c = 0; c < 3; c++) {
            px[4 * x + c] = picked[x];
            px[4 * (PW + x) + c] = r * (float)(c + 1) / 3.0f;
        }
        px[4 * x + 3] = 1.0f;
        px[4 * (PW + x) + 3] = 1.0f;
    }
    assert_int_equal(image_write(path, PW, PH, px, NULL, err, sizeof err), 0);

    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), 0);
    assert_int_equal(w, PW);
    assert_int_equal(h, PH);
    for (int i = 0; i < PW * PH; i++)
        for (int c = 0; c < 4; c++) {
            double v8 = back[4 * i + c] * 255.0;
            /* Reads give code/255 exactly (no linearization). */
            assert_true(fabs(v8 - round(v8)) < 1e-3);
            double want = c == 3 ? 255.0 : round(255.0 * s_srgb_oetf(px[4 * i + c]));
            assert_true(fabs(v8 - want) <= 1.0);
        }
    /* The values the brief names, by hand: 0 -> 0, 1 -> 255, 0.5 -> 187.5 -> 188, 0.0031308 ->
     * 0.04045 * 255 = 10.3, the clamps 2 -> 255 and -0.5 -> 0. */
    assert_int_equal((int)lround(back[0] * 255.0), 0);
    assert_int_equal((int)lround(back[4] * 255.0), 255);
    assert_true(labs(lround(back[8] * 255.0) - 188) <= 1);
    assert_true(labs(lround(back[12] * 255.0) - 10) <= 1);
    assert_int_equal((int)lround(back[28] * 255.0), 255);
    assert_int_equal((int)lround(back[32] * 255.0), 0);
    assert_int_equal((int)lround(back[36] * 255.0), 255);
    free(back);
    assert_int_equal(s_count_entries(f->dir), 1);
}

/* Input alpha is associated: (0.25, 0.25, 0.25, 0.5) is colour 0.5 at half coverage, so the
 * PNG's straight colour must be sRGB(0.5) = 188, not sRGB(0.25) = 137. */
static void test_png_unpremultiplies(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "alpha.png", path, sizeof path);
    const float px[8] = {0.25f, 0.25f, 0.25f, 0.5f, 0.0f, 0.0f, 0.0f, 0.0f};
    assert_int_equal(image_write(path, 2, 1, px, NULL, err, sizeof err), 0);
    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), 0);
    assert_true(labs(lround(back[0] * 255.0) - 188) <= 1);
    assert_true(labs(lround(back[3] * 255.0) - 128) <= 1);
    assert_int_equal((int)lround(back[7] * 255.0), 0);
    free(back);
}

static void test_exr_metadata(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "meta.exr", path, sizeof path);
    float px[W * H * 4];
    s_gradient(px);
    image_meta_t m = {.frame = 42, .spp = 256, .history = -3, .seconds = 12.5, .scene_name = "fire"};
    assert_int_equal(image_write(path, W, H, px, &m, err, sizeof err), 0);
    int v = 0;
    assert_int_equal(image_read_meta_int(path, "stf:frame", &v, err, sizeof err), 0);
    assert_int_equal(v, 42);
    assert_int_equal(image_read_meta_int(path, "stf:spp", &v, err, sizeof err), 0);
    assert_int_equal(v, 256);
    assert_int_equal(image_read_meta_int(path, "stf:history", &v, err, sizeof err), 0);
    assert_int_equal(v, -3);
    assert_int_equal(image_read_meta_int(path, "stf:nosuch", &v, err, sizeof err), -1);
    assert_non_null(strstr(err, "stf:nosuch"));

    s_path(f, "nometa.exr", path, sizeof path);
    assert_int_equal(image_write(path, W, H, px, NULL, err, sizeof err), 0);
    assert_int_equal(image_read_meta_int(path, "stf:frame", &v, err, sizeof err), -1);
}

static void test_png_metadata(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "meta.png", path, sizeof path);
    const float px[4] = {0.5f, 0.5f, 0.5f, 1.0f};
    image_meta_t m = {.frame = 7, .spp = 16, .history = -1, .seconds = 1.0, .scene_name = "x"};
    assert_int_equal(image_write(path, 1, 1, px, &m, err, sizeof err), 0);
    /* OIIO's PNG writer drops int attributes, so the shim stores them as text; they must come
     * back as the same ints, and text that is not an int must not pass for one. */
    int v = 0;
    assert_int_equal(image_read_meta_int(path, "stf:frame", &v, err, sizeof err), 0);
    assert_int_equal(v, 7);
    assert_int_equal(image_read_meta_int(path, "stf:spp", &v, err, sizeof err), 0);
    assert_int_equal(v, 16);
    assert_int_equal(image_read_meta_int(path, "stf:history", &v, err, sizeof err), 0);
    assert_int_equal(v, -1);
    assert_int_equal(image_read_meta_int(path, "stf:scene", &v, err, sizeof err), -1);
    assert_int_equal(image_read_meta_int(path, "Software", &v, err, sizeof err), -1);
}

static void test_missing_directory(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    float px[W * H * 4];
    s_gradient(px);
    const char *names[2] = {"no/such/dir/frame.exr", "no/such/dir/frame.png"};
    for (int i = 0; i < 2; i++) {
        s_path(f, names[i], path, sizeof path);
        err[0] = '\0';
        assert_int_equal(image_write(path, W, H, px, NULL, err, sizeof err), -1);
        assert_int_equal(strncmp(err, path, strlen(path)), 0);
        assert_int_equal(strncmp(err + strlen(path), ": ", 2), 0);
        assert_string_equal(err + strlen(path) + 2, strerror(ENOENT));
    }
    assert_int_equal(s_count_entries(f->dir), 0);
}

static void test_unwritable_directory(void **state)
{
    s_fixture *f = *state;
    if (geteuid() == 0) skip(); /* root writes through directory permissions */
    char sub[256], path[300], err[512], want[400];
    s_path(f, "ro", sub, sizeof sub);
    assert_int_equal(mkdir(sub, 0555), 0);
    snprintf(path, sizeof path, "%s/frame.exr", sub);
    const float px[4] = {1.0f, 1.0f, 1.0f, 1.0f};
    assert_int_equal(image_write(path, 1, 1, px, NULL, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: %s", path, strerror(EACCES));
    assert_string_equal(err, want);
    assert_int_equal(s_count_entries(sub), 0);
}

static void test_unsupported_extension(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512], want[600];
    const float px[4] = {0};
    const char *names[3] = {"frame.tif", "frame", "dir.exr/frame"};
    for (int i = 0; i < 3; i++) {
        s_path(f, names[i], path, sizeof path);
        assert_int_equal(image_write(path, 1, 1, px, NULL, err, sizeof err), -1);
        snprintf(want, sizeof want, "%s: unsupported image format (use .exr or .png)", path);
        assert_string_equal(err, want);
    }
    assert_int_equal(s_count_entries(f->dir), 0);
}

/* A directory already holding the final name makes rename() fail after the frame was written:
 * the temporary must go, and the directory must be untouched. */
static void test_failed_rename_leaves_no_temp(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "taken.exr", path, sizeof path);
    assert_int_equal(mkdir(path, 0755), 0);
    const float px[4] = {1.0f, 0.0f, 0.0f, 1.0f};
    assert_int_equal(image_write(path, 1, 1, px, NULL, err, sizeof err), -1);
    assert_int_equal(strncmp(err, path, strlen(path)), 0);
    assert_null(strchr(err, '\n'));
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    assert_true(S_ISDIR(st.st_mode));
    assert_int_equal(s_count_entries(f->dir), 1);
}

/* Rewriting a frame replaces it whole. */
static void test_overwrite(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "again.exr", path, sizeof path);
    const float a[4] = {1.0f, 2.0f, 3.0f, 1.0f};
    const float b[8] = {4.0f, 5.0f, 6.0f, 1.0f, 7.0f, 8.0f, 9.0f, 0.5f};
    assert_int_equal(image_write(path, 1, 1, a, NULL, err, sizeof err), 0);
    assert_int_equal(image_write(path, 1, 2, b, NULL, err, sizeof err), 0);
    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), 0);
    assert_int_equal(w, 1);
    assert_int_equal(h, 2);
    assert_memory_equal(back, b, sizeof b);
    free(back);
    assert_int_equal(s_count_entries(f->dir), 1);
}

static void test_read_missing_file(void **state)
{
    s_fixture *f = *state;
    char path[256], err[512];
    s_path(f, "absent.exr", path, sizeof path);
    int w = 0, h = 0;
    float *back = NULL;
    assert_int_equal(image_read(path, &w, &h, &back, err, sizeof err), -1);
    assert_null(back);
    assert_int_equal(strncmp(err, path, strlen(path)), 0);
    assert_null(strchr(err, '\n'));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_exr_float_exact, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_exr_half_precision, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_png_srgb_encode, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_png_unpremultiplies, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_exr_metadata, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_png_metadata, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_missing_directory, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_unwritable_directory, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_unsupported_extension, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_failed_rename_leaves_no_temp, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_overwrite, s_setup, s_teardown),
        cmocka_unit_test_setup_teardown(test_read_missing_file, s_setup, s_teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
