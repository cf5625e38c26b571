/* test_scene.c: the scene table: defaults, INI and --set parsing, every error message, round trips. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <dirent.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "common/scene.h"

static char s_dir[64];

static int s_setup(void **state)
{
    (void)state;
    strcpy(s_dir, "/tmp/test_scene.XXXXXX");
    return mkdtemp(s_dir) ? 0 : -1;
}

static int s_teardown(void **state)
{
    (void)state;
    DIR *d = opendir(s_dir);
    if (!d) return -1;
    struct dirent *e;
    char path[PATH_MAX];
    while ((e = readdir(d)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) {
            snprintf(path, sizeof path, "%s/%s", s_dir, e->d_name);
            unlink(path);
        }
    closedir(d);
    return rmdir(s_dir);
}

/* Writes text to DIR/name and returns the path in a static buffer. */
static const char *s_write(const char *name, const char *text)
{
    static char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s", s_dir, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
    return path;
}

/* Field-by-field byte comparison: distinguishes -0 from 0 and ignores struct padding. */
static void s_assert_same(const scene_t *a, const scene_t *b)
{
#define SAME(f) assert_memory_equal(&a->f, &b->f, sizeof a->f)
    assert_string_equal(a->name, b->name);
    SAME(width); SAME(height); SAME(exr_half);
    SAME(first); SAME(last); SAME(fps); SAME(start_time);
    SAME(spp); SAME(seed); SAME(step); SAME(min_transmittance); SAME(transmittance);
    SAME(light_cache); SAME(knn_cutoff);
    SAME(cam_pos); SAME(cam_look); SAME(cam_up); SAME(fov);
    for (int i = 0; i < SCENE_MAX_LIGHTS; i++) {
        SAME(light[i].pos); SAME(light[i].color); SAME(light[i].intensity);
    }
    SAME(sky_zenith); SAME(sky_horizon); SAME(sky_ambient);
    SAME(ground_enabled); SAME(ground_height); SAME(ground_color);
    SAME(teepee_enabled); SAME(teepee_base); SAME(teepee_radius); SAME(teepee_height); SAME(teepee_color);
    SAME(sphere_enabled); SAME(sphere_center); SAME(sphere_radius); SAME(sphere_color);
    SAME(rate); SAME(history); SAME(lifetime); SAME(k); SAME(k2); SAME(R); SAME(rp); SAME(tau); SAME(g);
    SAME(gas_color); SAME(ambient);
    SAME(emit_pos); SAME(emit_radius); SAME(emit_vel); SAME(emit_jitter);
    SAME(dt); SAME(dyn_seed); SAME(buoyancy); SAME(drag); SAME(wind); SAME(turbulence);
    SAME(turb_scale); SAME(turb_speed); SAME(world_radius);
#undef SAME
}

static void s_assert_vec(vec3_t v, double x, double y, double z)
{
    assert_true(v.x == x && v.y == y && v.z == z);
}

static void test_defaults(void **state)
{
    (void)state;
    scene_t s;
    scene_defaults(&s);
    assert_string_equal(s.name, "teepee");
    assert_int_equal(s.width, 320); assert_int_equal(s.height, 240); assert_int_equal(s.exr_half, 1);
    assert_int_equal(s.first, 1); assert_int_equal(s.last, 48);
    assert_true(s.fps == 24 && s.start_time == 3.0);
    assert_int_equal(s.spp, 8); assert_int_equal(s.seed, 1);
    assert_true(s.step == 0.28 && s.min_transmittance == 0.001);
    assert_int_equal(s.transmittance, SCENE_TRANS_ANALYTIC);
    s_assert_vec(s.cam_pos, 0, 2.2, 10); s_assert_vec(s.cam_look, 0, 2.6, 0); s_assert_vec(s.cam_up, 0, 1, 0);
    assert_true(s.fov == 40);
    s_assert_vec(s.light[0].pos, 5, 8, 6); s_assert_vec(s.light[0].color, 1, 0.95, 0.85);
    assert_true(s.light[0].intensity == 300);
    for (int i = 1; i < SCENE_MAX_LIGHTS; i++) assert_true(s.light[i].intensity == 0);
    s_assert_vec(s.sky_zenith, 0.25, 0.45, 0.85); s_assert_vec(s.sky_horizon, 0.75, 0.8, 0.9);
    assert_true(s.sky_ambient == 0.35); assert_int_equal(s.light_cache, SCENE_CACHE_AUTO); assert_int_equal(s.knn_cutoff, 1);
    assert_int_equal(s.ground_enabled, 1); assert_true(s.ground_height == 0);
    s_assert_vec(s.ground_color, 0.45, 0.4, 0.3);
    assert_int_equal(s.teepee_enabled, 1); s_assert_vec(s.teepee_base, 0, 0, 0);
    assert_true(s.teepee_radius == 0.8 && s.teepee_height == 1.6);
    s_assert_vec(s.teepee_color, 0.6, 0.45, 0.3);
    assert_int_equal(s.sphere_enabled, 1); s_assert_vec(s.sphere_center, 1.9, 0.5, 0.9);
    assert_true(s.sphere_radius == 0.5); s_assert_vec(s.sphere_color, 0.3, 0.4, 0.6);
    assert_true(s.rate == 30); assert_int_equal(s.history, 5); assert_true(s.lifetime == 4);
    assert_int_equal(s.k, 8);
    assert_true(s.target_error == 0); assert_int_equal(s.min_spp, 8); assert_int_equal(s.max_spp, 256);
    assert_true(s.k2 == 12 && s.R == 0.25 && s.rp == 0.1 && s.tau == 4 && s.g == 0.3);
    s_assert_vec(s.gas_color, 0.75, 0.75, 0.75); assert_true(s.ambient == 0.25);
    s_assert_vec(s.emit_pos, 0, 1.6, 0); assert_true(s.emit_radius == 0.05);
    s_assert_vec(s.emit_vel, 0, 0.6, 0); assert_true(s.emit_jitter == 0.15);
    assert_true(s.dt == 1.0 / 96); assert_int_equal(s.dyn_seed, 7);
    assert_true(s.buoyancy == 0.8 && s.drag == 1.5); s_assert_vec(s.wind, 0.3, 0, 0);
    assert_true(s.turbulence == 0.4 && s.turb_scale == 0.8 && s.turb_speed == 0.3);
    assert_true(s.world_radius == 50);

    char err[256];
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);
}

static int s_count(const char *text, const char *needle)
{
    int n = 0;
    for (const char *p = text; (p = strstr(p, needle)); p += strlen(needle)) n++;
    return n;
}

static void test_print_defaults_round_trip(void **state)
{
    (void)state;
    const char *path = s_write("defaults.ini", "");
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    scene_print_defaults(f);
    assert_int_equal(fclose(f), 0);

    /* loaded over zeros, so a key missing from the output would show */
    scene_t got, want;
    memset(&got, 0, sizeof got);
    char err[256] = "";
    assert_int_equal(scene_load(&got, path, err, sizeof err), 0);
    scene_defaults(&want);
    s_assert_same(&got, &want);

    f = fopen(path, "r");
    assert_non_null(f);
    char text[16384];
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = '\0';
    const char *sections[] = { "scene", "image", "anim", "render", "camera", "light", "light2", "light3", "light4", "sky", "ground",
                               "teepee", "sphere", "gas", "emitter", "dynamics" };
    char hdr[32];
    for (size_t i = 0; i < sizeof sections / sizeof sections[0]; i++) {
        snprintf(hdr, sizeof hdr, "\n[%s]\n", sections[i]);
        assert_int_equal(s_count(text, hdr), 1);
    }
    assert_non_null(strstr(text, "\n; Gaussian kernel parameter of eq. 4, > 0 (1e-12 .. 1e+12)\nk2 = 12\n"));
    assert_non_null(strstr(text, "\ndt = 0.010416666666666666\n"));
    assert_non_null(strstr(text, "\nposition = 0, 2.2, 10\n"));
    assert_non_null(strstr(text, "\ntransmittance = analytic\n"));
    /* 127 keys, each right below its "; help (range)" line; one title comment on top */
    int comments = 0, keys = 0;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        if (line[0] == ';') comments++;
        else if (line[0] != '[') {
            keys++;
            assert_non_null(strstr(line, " = "));
            assert_int_equal(comments, keys + 1);
        }
    }
    assert_int_equal(keys, 127);
}

/* A small deterministic generator so the random scenes are the same on every run. */
static uint64_t s_rng = 0x9E3779B97F4A7C15u;
static double s_uniform(double lo, double hi)
{
    s_rng = s_rng * 6364136223846793005u + 1442695040888963407u;
    return lo + (hi - lo) * (double)(s_rng >> 11) * 0x1p-53;
}
static vec3_t s_uvec(double lo, double hi) { return v3(s_uniform(lo, hi), s_uniform(lo, hi), s_uniform(lo, hi)); }

static void test_to_ini_round_trip(void **state)
{
    (void)state;
    char err[256];
    for (int it = 0; it < 200; it++) {
        scene_t a, b;
        scene_defaults(&a);
        snprintf(a.name, sizeof a.name, "scene-%d.v_%d", it, it * 7);
        a.width = 1 + it * 80; a.height = 16384 - it; a.exr_half = it & 1;
        a.first = it; a.last = it * 3 + 1; a.fps = s_uniform(1e-3, 120); a.start_time = s_uniform(0, 100);
        a.spp = 1 + it * 300; a.seed = 4294967295u - (unsigned)it; a.step = s_uniform(1e-4, 1);
        a.min_transmittance = s_uniform(0, 1); a.transmittance = it % 2; a.light_cache = (it >> 1) % 3; a.knn_cutoff = (it >> 2) & 1;
        a.cam_pos = s_uvec(-1e3, 1e3); a.cam_look = s_uvec(-1e-7, 1e-7); a.cam_up = s_uvec(-1, 1);
        a.fov = s_uniform(1, 179);
        for (int l = 0; l < SCENE_MAX_LIGHTS; l++) {
            a.light[l].pos = s_uvec(-50, 50); a.light[l].color = s_uvec(0, 10); a.light[l].intensity = s_uniform(0, 1e8);
        }
        a.sky_zenith = s_uvec(0, 3); a.sky_horizon = s_uvec(0, 3); a.sky_ambient = s_uniform(0, 2);
        a.ground_enabled = !(it & 2); a.ground_height = -s_uniform(0, 5); a.ground_color = s_uvec(0, 1);
        a.teepee_enabled = !(it & 4); a.teepee_base = s_uvec(-5, 5);
        a.teepee_radius = s_uniform(0, 3); a.teepee_height = s_uniform(1e-3, 3); a.teepee_color = s_uvec(0, 1);
        a.sphere_enabled = !(it & 8); a.sphere_center = s_uvec(-5, 5);
        a.sphere_radius = s_uniform(0, 3); a.sphere_color = s_uvec(0, 1);
        a.rate = s_uniform(0, 1e6); a.history = 1 + it % 64; a.lifetime = s_uniform(1e-3, 10);
        a.k = 1 + it % 64; a.k2 = s_uniform(1e-12, 1e-9) * (it % 3 ? 1 : 1e20); a.R = s_uniform(1e-9, 1);
        a.rp = s_uniform(0, 1); a.tau = s_uniform(0, 100); a.g = s_uniform(-0.999, 0.999);
        a.gas_color = s_uvec(0, 1); a.ambient = s_uniform(0, 2);
        a.emit_pos = s_uvec(-3, 3); a.emit_radius = s_uniform(0, 1);
        a.emit_vel = s_uvec(-2, 2); a.emit_jitter = s_uniform(0, 1);
        a.dt = s_uniform(1e-9, 10); a.dyn_seed = (unsigned)it * 2654435761u;
        a.buoyancy = s_uniform(-2, 2); a.drag = s_uniform(0, 20); a.wind = s_uvec(-3, 3);
        a.turbulence = s_uniform(0, 2); a.turb_scale = s_uniform(1e-3, 5); a.turb_speed = s_uniform(0, 2);
        a.world_radius = s_uniform(1, 1e4);
        if (it == 0) a.wind = v3(-0.0, 0.0, 1.0 / 3);     /* signed zero and a non-terminating fraction */

        char *ini = scene_to_ini(&a);
        /* over a very different starting scene, so every key must be in the text */
        memset(&b, 0, sizeof b);
        assert_int_equal(scene_load_string(&b, ini, "wire", err, sizeof err), 0);
        s_assert_same(&a, &b);
        free(ini);
    }
}

/* Loads text from a file and checks the exact message "PATH" + suffix, and that s is untouched. */
static void s_expect_load_error(const char *text, const char *suffix)
{
    const char *path = s_write("x.ini", text);
    scene_t s, before;
    scene_defaults(&s);
    before = s;
    char err[512], want[512];
    assert_int_equal(scene_load(&s, path, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s%s", path, suffix);
    assert_string_equal(err, want);
    assert_memory_equal(&s, &before, sizeof s);
}

static void test_load_errors(void **state)
{
    (void)state;
    s_expect_load_error("[image]\nwidth = 10\n[gass]\nk = 3\n", ":3: unknown section [gass] (did you mean [gas]?)");
    s_expect_load_error("[gas]\nk = 3\n\n[nothing]\n", ":4: unknown section [nothing] (see stf scene --defaults)");
    s_expect_load_error("[gas]\n; comment\nfoo = 1\n", ":3: unknown key 'foo' in section [gas] (see stf scene --defaults)");
    s_expect_load_error("width = 3\n", ":1: key 'width' outside any section");
    s_expect_load_error("[gas]\nk2 = 1.2.3\n", ":2: gas.k2: malformed number '1.2.3'");
    s_expect_load_error("[gas]\ntau = 5x\n", ":2: gas.tau: malformed number '5x'");
    s_expect_load_error("[gas]\nk = 5x\n", ":2: gas.k: malformed integer '5x'");
    s_expect_load_error("[gas]\nk = 2.5\n", ":2: gas.k: malformed integer '2.5'");
    s_expect_load_error("[gas]\n\nk2 =\n", ":3: gas.k2: empty value");
    s_expect_load_error("[gas]\nk2 = nan\n", ":2: gas.k2: non-finite number 'nan'");
    s_expect_load_error("[gas]\nk2 = inf\n", ":2: gas.k2: non-finite number 'inf'");
    s_expect_load_error("[gas]\ng = -inf\n", ":2: gas.g: non-finite number '-inf'");
    s_expect_load_error("[gas]\nk2 = 1e999\n", ":2: gas.k2: non-finite number '1e999'");
    s_expect_load_error("[a]\n", ":1: unknown section [a] (see stf scene --defaults)");
    s_expect_load_error("\n\n\n\n\n[gas]\nk2 = 0\n", ":7: gas.k2: value 0 out of range (1e-12 .. 1e+12)");
    s_expect_load_error("[gas]\nrp = -0.1\n", ":2: gas.rp: value -0.1 out of range (0 .. 1e+06)");
    s_expect_load_error("[gas]\ng = 1\n", ":2: gas.g: value 1 out of range (-0.999 .. 0.999)");
    s_expect_load_error("[gas]\nhistory = 65\n", ":2: gas.history: value 65 out of range (1 .. 64)");
    s_expect_load_error("[sphere]\ncolor = 0.5, -0.25, 0\n",
                        ":2: sphere.color: value -0.25 out of range (0 .. 1)");
    s_expect_load_error("[image]\nwidth = 99999999999999999999\n",
                        ":2: image.width: integer overflow '99999999999999999999'");
    s_expect_load_error("[image]\nwidth = 4294967297\n",
                        ":2: image.width: value 4294967297 out of range (1 .. 16384)");
    s_expect_load_error("[render]\nseed = -1\n", ":2: render.seed: value -1 out of range (0 .. 4294967295)");
    s_expect_load_error("[camera]\nposition = 1, 2\n",
                        ":2: camera.position: expected 3 numbers 'x, y, z', got '1, 2'");
    s_expect_load_error("[camera]\nposition = 1,,2,3\n",
                        ":2: camera.position: expected 3 numbers 'x, y, z', got '1,,2,3'");
    s_expect_load_error("[camera]\nposition = 1 2 3 4\n",
                        ":2: camera.position: expected 3 numbers 'x, y, z', got '1 2 3 4'");
    s_expect_load_error("[camera]\nposition = 1, 2, nan\n", ":2: camera.position: non-finite number 'nan'");
    s_expect_load_error("[camera]\nposition = 1, 2x, 3\n", ":2: camera.position: malformed number '2x'");
    s_expect_load_error("[render]\ntransmittance = exact\n",
                        ":2: render.transmittance: unknown value 'exact' (expected cylinder|analytic)");
    s_expect_load_error("[ground]\nenabled = maybe\n",
                        ":2: ground.enabled: expected a boolean (0/1/true/false/yes/no/on/off), got 'maybe'");
    s_expect_load_error("[scene]\nname = my scene\n",
                        ":2: scene.name: invalid character ' ' in 'my scene' (allowed: A-Z a-z 0-9 . _ -)");
    s_expect_load_error("[gas]\nk = 3\nthis line has no equals sign\n", ":3: syntax error");
    s_expect_load_error("[gas\nk = 3\n", ":1: syntax error");
    /* CRLF endings, comments and blank lines must not shift the line count */
    s_expect_load_error("; top\r\n\r\n[gas]\r\n  ; indented comment\r\nk = 3\r\n\r\nk2 = -1\r\n",
                        ":7: gas.k2: value -1 out of range (1e-12 .. 1e+12)");
    /* the first error is the one reported */
    s_expect_load_error("[gas]\nk = 0\nk2 = 0\n", ":2: gas.k: value 0 out of range (1 .. 64)");

    char longline[400];
    memset(longline, 'x', 300);
    strcpy(longline + 300, "\n");
    char text[512];
    snprintf(text, sizeof text, "[gas]\n;%s[gas]\nk = 0\n", longline);
    s_expect_load_error(text, ":2: line too long (more than 198 characters)");
}

static void test_missing_file(void **state)
{
    (void)state;
    char path[PATH_MAX], err[PATH_MAX + 64], want[PATH_MAX + 64];
    snprintf(path, sizeof path, "%s/does-not-exist.ini", s_dir);
    scene_t s;
    scene_defaults(&s);
    assert_int_equal(scene_load(&s, path, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: cannot open: No such file or directory", path);
    assert_string_equal(err, want);
}

static void test_load_accepts(void **state)
{
    (void)state;
    const char *path = s_write("ok.ini",
        "; a hand-written scene\n"
        "[scene]\nname = smoke_2.v1\n"
        "[image]\nwidth = +640 ; inline comment\nexr_half = off\n"
        "[ground]\nenabled = No\n[teepee]\nenabled = TRUE\n[sphere]\nenabled = yes\n"
        "[camera]\nposition = 1 2 3\nlook_at = 1,2,4\nup=\t0 ,1,\t0\n"
        "[render]\ntransmittance = analytic\nseed = 4294967295\n"
        "[gas]\nk2 = 1e3\ng = -0.5\nk = 64\n");
    scene_t s, want;
    scene_defaults(&s);
    scene_defaults(&want);
    char err[512] = "";
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_string_equal(s.name, "smoke_2.v1");
    assert_int_equal(s.width, 640);
    assert_int_equal(s.exr_half, 0);
    assert_int_equal(s.ground_enabled, 0);
    assert_int_equal(s.teepee_enabled, 1);
    assert_int_equal(s.sphere_enabled, 1);
    s_assert_vec(s.cam_pos, 1, 2, 3); s_assert_vec(s.cam_look, 1, 2, 4); s_assert_vec(s.cam_up, 0, 1, 0);
    assert_int_equal(s.transmittance, SCENE_TRANS_ANALYTIC);
    assert_int_equal(s.seed, 4294967295u);
    assert_true(s.k2 == 1000 && s.g == -0.5);
    assert_int_equal(s.k, 64);
    /* keys not in the file keep their values */
    assert_int_equal(s.height, want.height);
    assert_true(s.tau == want.tau);

    /* scene_load_string labels lines with the given name */
    assert_int_equal(scene_load_string(&s, "[gas]\n\nk = 99\n", "wire", err, sizeof err), -1);
    assert_string_equal(err, "wire:3: gas.k: value 99 out of range (1 .. 64)");
    assert_int_equal(scene_load_string(&s, "", "wire", err, sizeof err), 0);
    assert_int_equal(s.k, 64);
}

static void s_expect_set_error(const char *assignment, const char *want)
{
    scene_t s, before;
    scene_defaults(&s);
    before = s;
    char err[512];
    assert_int_equal(scene_set(&s, assignment, err, sizeof err), -1);
    assert_string_equal(err, want);
    assert_memory_equal(&s, &before, sizeof s);
}

static void test_set(void **state)
{
    (void)state;
    scene_t s;
    scene_defaults(&s);
    char err[512];
    assert_int_equal(scene_set(&s, "gas.k2=3.5", err, sizeof err), 0);
    assert_true(s.k2 == 3.5);
    assert_int_equal(scene_set(&s, "camera.position = 1, -2, 3e1", err, sizeof err), 0);
    s_assert_vec(s.cam_pos, 1, -2, 30);
    assert_int_equal(scene_set(&s, "render.transmittance=analytic", err, sizeof err), 0);
    assert_int_equal(s.transmittance, SCENE_TRANS_ANALYTIC);
    assert_int_equal(scene_set(&s, "scene.name=foo", err, sizeof err), 0);
    assert_string_equal(s.name, "foo");
    assert_int_equal(scene_set(&s, "sphere.enabled=off", err, sizeof err), 0);
    assert_int_equal(s.sphere_enabled, 0);
    assert_int_equal(scene_set(&s, "gas.history=1", err, sizeof err), 0);
    assert_int_equal(s.history, 1);

    assert_int_equal(scene_set(&s, "gas.source=files", err, sizeof err), 0);
    assert_int_equal(s.source, SCENE_SOURCE_FILES);
    assert_int_equal(scene_set(&s, "gas.particles = /cache/my smoke_%04d.ply ", err, sizeof err), 0);
    assert_string_equal(s.particles, "/cache/my smoke_%04d.ply");
    char *ini = scene_to_ini(&s);
    scene_t back;
    scene_defaults(&back);
    assert_int_equal(scene_load_string(&back, ini, "wire", err, sizeof err), 0);
    assert_string_equal(back.particles, s.particles);
    assert_int_equal(back.source, SCENE_SOURCE_FILES);
    free(ini);
    s_expect_set_error("gas.source=cache", "--set gas.source: unknown value 'cache' (expected dynamics|files)");
    s_expect_set_error("gas.particles=a;b.csv", "--set gas.particles: character 0x3b is not allowed in a path");
    s_expect_set_error("gas.k2=-1", "--set gas.k2: value -1 out of range (1e-12 .. 1e+12)");
    s_expect_set_error("foo.bar=1",
                       "--set foo.bar: unknown key (keys are section.key: stf scene --defaults)");
    s_expect_set_error("gas.foo=1",
                       "--set gas.foo: unknown key (keys are section.key: stf scene --defaults)");
    s_expect_set_error("gas=1", "--set gas: unknown key (keys are section.key: stf scene --defaults)");
    s_expect_set_error("camera.fow=30", "--set camera.fow: unknown key (did you mean `camera.fov`?)");
    s_expect_set_error("mesh9.file=a.obj",
                       "--set mesh9.file: unknown section `mesh9` (the last of its kind is `mesh8`)");
    s_expect_set_error("gas.kk2=1", "--set gas.kk2: unknown key (did you mean `gas.k2`?)");
    /* names match without regard to case, in --set as in files */
    assert_int_equal(scene_set(&s, "Camera.FOV=33", err, sizeof err), 0);
    assert_true(s.fov == 33);
    s_expect_set_error("gas.k2", "--set gas.k2: expected section.key=value");
    s_expect_set_error("gas.k2=", "--set gas.k2: empty value");
    s_expect_set_error("gas.k2=inf", "--set gas.k2: non-finite number 'inf'");
    s_expect_set_error("gas.k=1e3", "--set gas.k: malformed integer '1e3'");
    s_expect_set_error("light.color=1,2", "--set light.color: expected 3 numbers 'x, y, z', got '1,2'");
    s_expect_set_error("image.exr_half=2",
                       "--set image.exr_half: expected a boolean (0/1/true/false/yes/no/on/off), got '2'");
}

static void test_validate(void **state)
{
    (void)state;
    scene_t s;
    char err[256];
    scene_defaults(&s);
    s.first = 10; s.last = 9;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "anim.first (10) is after anim.last (9)");

    scene_defaults(&s);
    s.source = SCENE_SOURCE_FILES;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "gas.source = files needs gas.particles (a CSV, PLY or VDB path pattern)");
    strcpy(s.particles, "p_%04d_%d.csv");
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "gas.particles: pattern 'p_%04d_%d.csv' has more than one frame number");
    strcpy(s.particles, "p_%04d.txt");
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "gas.particles p_%04d.txt: the extension must be .csv, .ply or .vdb");
    strcpy(s.particles, "p_%04d.PLY");
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);
    /* A cache named without gas.source = files would be ignored: refused, with the fix. */
    s.source = SCENE_SOURCE_DYNAMICS;
    strcpy(s.particles, "p_%04d.csv");
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "gas.particles is set but gas.source is dynamics, so the files would "
                             "not be read: add gas.source = files (--set gas.source=files), or "
                             "leave gas.particles out");
    s.particles[0] = '\0';
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);

    /* Adaptive rounds fill only the flat pixel: with a deep output they are refused. */
    scene_defaults(&s);
    s.deep = 1;
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);
    s.target_error = 0.002;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "image.deep = 1 needs uniform sampling: render.target_error must be 0 "
                             "(set render.spp instead)");
    s.deep = 0;
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);

    scene_defaults(&s);
    s.start_time = 1e6;             /* 2.4e7 frame intervals: float time stamps would merge */
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_non_null(strstr(err, "float time stamps"));

    scene_defaults(&s);
    s.cam_look = s.cam_pos;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "camera.look_at equals camera.position");

    scene_defaults(&s);
    s.cam_up = v3(0, 0, -3);        /* the default view looks along -z */
    s.cam_look = v3(0, 2.2, 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "camera.up is zero or parallel to the view direction");

    scene_defaults(&s);
    s.teepee_radius = 0;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "teepee.radius must be > 0 when teepee.enabled = 1");
    s.teepee_enabled = 0;
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);

    scene_defaults(&s);
    s.sphere_radius = 0;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "sphere.radius must be > 0 when sphere.enabled = 1");

    scene_defaults(&s);
    s.rp = 0.5;
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);    /* the default is analytic */
    s.transmittance = SCENE_TRANS_CYLINDER;
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "gas.rp (0.5) exceeds gas.R (0.25) with render.transmittance = cylinder");
    s.transmittance = SCENE_TRANS_ANALYTIC;
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);
}

/* Cross-key errors carry the location of the key set last among those involved, as a bad
 * value would: the file line, or the --set that came after the file. */
static void test_validate_blames(void **state)
{
    (void)state;
    scene_t s;
    char err[512], want[512];
    const char *path = s_write("v.ini", "[anim]\nfirst = 10\n\nlast = 5\n");
    scene_defaults(&s);
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s:4: anim.first (10) is after anim.last (5)", path);
    assert_string_equal(err, want);
    /* A --set of either key comes after every line of the file. */
    assert_int_equal(scene_set(&s, "anim.first=20", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "--set anim.first: anim.first (20) is after anim.last (5)");
    assert_int_equal(scene_set(&s, "anim.last = 7", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "--set anim.last: anim.first (20) is after anim.last (7)");
    /* A --set of an unrelated key blames nothing new. */
    assert_int_equal(scene_set(&s, "gas.k=3", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "--set anim.last: anim.first (20) is after anim.last (7)");

    /* A default key paired with a set one: the set one is named. */
    scene_defaults(&s);
    assert_int_equal(scene_set(&s, "render.transmittance=cylinder", err, sizeof err), 0);
    assert_int_equal(scene_set(&s, "gas.rp=1", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "--set gas.rp: gas.rp (1) exceeds gas.R (0.25) with "
                             "render.transmittance = cylinder");
    path = s_write("cam.ini", "[camera]\nposition = 0, 2.6, 0\n");
    scene_defaults(&s);
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s:2: camera.look_at equals camera.position", path);
    assert_string_equal(err, want);
    path = s_write("tp.ini", "[teepee]\n\n\nradius = 0\n");
    scene_defaults(&s);
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s:4: teepee.radius must be > 0 when teepee.enabled = 1", path);
    assert_string_equal(err, want);
    /* A wire scene names its text. */
    scene_defaults(&s);
    assert_int_equal(scene_load_string(&s, "[sphere]\nradius = 0\n", "scene", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "scene:2: sphere.radius must be > 0 when sphere.enabled = 1");

    /* A mesh section set up but with no file has no mesh: said, not left out. */
    scene_defaults(&s);
    assert_int_equal(scene_load_string(&s, "[mesh2]\nholdout = 1\n", "scene", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "scene:2: mesh2.holdout is set but mesh2.file is empty, so there is no "
                             "mesh: add mesh2.file = PATH.obj, or leave [mesh2] out");
    scene_defaults(&s);
    assert_int_equal(scene_set(&s, "mesh.position=0, -0, 1", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), -1);
    assert_string_equal(err, "--set mesh.position: mesh.position is set but mesh.file is empty, so "
                             "there is no mesh: add mesh.file = PATH.obj, or leave [mesh] out");
    /* Every mesh key at its default (as `stf scene --defaults` writes them), and -0: no mesh, no error. */
    scene_defaults(&s);
    assert_int_equal(scene_load_string(&s, "[mesh8]\nposition = -0, 0, 0\nscale = 1, 1, 1\n"
                                           "color = 0.6, 0.6, 0.6\nholdout = 0\n",
                                       "scene", err, sizeof err), 0);
    assert_int_equal(scene_validate(&s, err, sizeof err), 0);
}

/* The file-level errors: an over-long name, a NUL byte, and a read error (a directory). */
static void test_file_errors(void **state)
{
    (void)state;
    s_expect_load_error("[scene]\nname = "
                        "a123456789b123456789c123456789d123456789e123456789f123456789abcd\n",
                        ":2: scene.name: longer than 63 characters");
    scene_t s;
    char err[512], want[PATH_MAX + 64];
    scene_defaults(&s);
    assert_int_equal(scene_set(&s, "scene.name=a123456789b123456789c123456789d123456789e123456789f123",
                               err, sizeof err), 0);  /* 63 characters fit */
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/nul.ini", s_dir);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite("[gas]\nk = 3\0\n", 1, 13, f), 13);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(scene_load(&s, path, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: contains a NUL byte", path);
    assert_string_equal(err, want);
    assert_int_equal(scene_load(&s, s_dir, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: is a directory, not a scene file", s_dir);
    assert_string_equal(err, want);
    /* A device that never ends is refused, not read until memory runs out: with NUL bytes at
     * the first, and without any (comments past SCENE_MAX_FILE) at the limit. */
    assert_int_equal(scene_load(&s, "/dev/zero", err, sizeof err), -1);
    assert_string_equal(err, "/dev/zero: contains a NUL byte");
    snprintf(path, sizeof path, "%s/long.ini", s_dir);
    assert_non_null(f = fopen(path, "wb"));
    assert_true(fputs("[gas]\nk = 3\n", f) >= 0);
    while (ftell(f) <= (long)SCENE_MAX_FILE) assert_true(fputs("# a comment line\n", f) >= 0);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(scene_load(&s, path, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: longer than %u bytes: not a scene file", path, SCENE_MAX_FILE);
    assert_string_equal(err, want);
    assert_int_equal(truncate(path, SCENE_MAX_FILE), 0);    /* the limit itself is a scene */
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_int_equal(s.k, 3);
}

/* What a new user writes: repeated keys, '#' comments, capitals, typos. */
static void test_user_mistakes(void **state)
{
    (void)state;
    /* a repeated key names both lines, also across two headers of one section */
    s_expect_load_error("[camera]\nfov = 30\n\nfov = 35\n",
                        ":4: camera.fov is set again (first set at line 2)");
    s_expect_load_error("[gas]\nk = 3\n[camera]\nfov = 30\n[gas]\nk = 4\n",
                        ":6: gas.k is set again (first set at line 2)");
    s_expect_load_error("[Camera]\nfov = 30\n[camera]\nFOV = 31\n",
                        ":4: camera.fov is set again (first set at line 2)");
    /* typos get the nearest known name; far-off names point at the list */
    s_expect_load_error("[camera]\nfow = 30\n",
                        ":2: unknown key 'fow' in section [camera] (did you mean `camera.fov`?)");
    s_expect_load_error("[camera]\nlookat = 0, 1, 0\n",
                        ":2: unknown key 'lookat' in section [camera] (did you mean `camera.look_at`?)");
    s_expect_load_error("[gas]\nzzzzzz = 1\n",
                        ":2: unknown key 'zzzzzz' in section [gas] (see stf scene --defaults)");
    s_expect_load_error("[camra]\n", ":1: unknown section [camra] (did you mean [camera]?)");
    /* a numbered section past the last of its kind names the last, not the nearest */
    s_expect_load_error("[mesh9]\n", ":1: unknown section [mesh9] (the last of its kind is [mesh8])");
    s_expect_load_error("[light5]\n", ":1: unknown section [light5] (the last of its kind is [light4])");
    s_expect_load_error("[light1]\n", ":1: unknown section [light1] (did you mean [light]?)");
    s_expect_load_error("[xyzzyplugh]\n", ":1: unknown section [xyzzyplugh] (see stf scene --defaults)");
    /* adaptive sampling's target: a NaN or a negative one is a scene error, and so is a
     * max_spp below min_spp while it is on */
    s_expect_load_error("[render]\ntarget_error = nan\n", ":2: render.target_error: non-finite number 'nan'");
    s_expect_load_error("[render]\ntarget_error = -0.01\n",
                        ":2: render.target_error: value -0.01 out of range (0 .. 1e+06)");
    {
        scene_t a;
        char verr[256];
        scene_defaults(&a);
        a.max_spp = 2;
        assert_int_equal(scene_validate(&a, verr, sizeof verr), 0);    /* off: not looked at */
        a.target_error = 1e-3;
        assert_int_equal(scene_validate(&a, verr, sizeof verr), -1);
        assert_non_null(strstr(verr, "render.max_spp (2) is below render.min_spp (8)"));
    }
    /* '#' comments where ';' works; a '#' inside a token is still part of it */
    s_expect_load_error("[camera]\nfov = 30#narrow\n", ":2: camera.fov: malformed number '30#narrow'");

    const char *path = s_write("user.ini",
        "# a scene written by hand\n"
        "[Camera]   # capitals are fine\n"
        "FOV = 30 # narrow\n"
        "Position = 1, 2, 3\t# tab before the comment\n"
        "  # an indented comment\n"
        "[GAS]\nR = 0.5 ; semicolon comment\nrp = 0.2\n");
    scene_t s;
    scene_defaults(&s);
    char err[512] = "";
    assert_int_equal(scene_load(&s, path, err, sizeof err), 0);
    assert_true(s.fov == 30);
    s_assert_vec(s.cam_pos, 1, 2, 3);
    assert_true(s.R == 0.5 && s.rp == 0.2);
    /* the printed form is lowercase and reads back the same */
    char *ini = scene_to_ini(&s);
    scene_t back;
    scene_defaults(&back);
    assert_int_equal(scene_load_string(&back, ini, "ini", err, sizeof err), 0);
    s_assert_same(&s, &back);
    free(ini);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_print_defaults_round_trip),
        cmocka_unit_test(test_to_ini_round_trip),
        cmocka_unit_test(test_load_errors),
        cmocka_unit_test(test_missing_file),
        cmocka_unit_test(test_load_accepts),
        cmocka_unit_test(test_set),
        cmocka_unit_test(test_validate),
        cmocka_unit_test(test_validate_blames),
        cmocka_unit_test(test_file_errors),
        cmocka_unit_test(test_user_mistakes),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
