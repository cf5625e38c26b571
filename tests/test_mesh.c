/* test_mesh.c: meshes from OBJ files to pixels. The reader's counts and its FILE:LINE: errors;
 * the built-in teepee exported as an OBJ cone renders as the analytic teepee (a second
 * method); a holdout quad gives A = 0 and black exactly inside its projected rectangle and
 * still casts shadows; a plain mesh covers (A = 1) and shadows the gas; tiles give the same
 * bits with meshes as without; and a job without meshes never starts Embree. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "common/mesh.h"
#include "common/obj.h"
#include "common/pset.h"
#include "common/scene.h"
#include "common/xalloc.h"
#include "master/anim.h"
#include "master/meshload.h"
#include "protocol/proto.h"
#include "worker/frames.h"
#include "worker/geom.h"
#include "worker/meshes.h"
#include "worker/pool.h"
#include "worker/render.h"

#define FRAME 48

static char s_dir[] = "/tmp/stf-test-mesh-XXXXXX";

static int s_setup(void **state)
{
    (void)state;
    return mkdtemp(s_dir) ? 0 : -1;
}

static int s_teardown(void **state)
{
    (void)state;
    char cmd[256];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* Writes text to DIR/name and returns the path (static buffer). */
static const char *s_file(const char *name, const char *text)
{
    static char path[512];
    snprintf(path, sizeof path, "%s/%s", s_dir, name);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
    return path;
}

static void s_bad(const char *name, const char *text, int line, const char *want)
{
    const char *p = s_file(name, text);
    char err[1024], prefix[600];
    mesh_t m;
    assert_int_equal(obj_read(p, &m, err, sizeof err), -1);
    assert_int_equal(m.nt, 0);
    assert_null(m.v);
    if (line > 0) snprintf(prefix, sizeof prefix, "%s:%d: ", p, line);
    else snprintf(prefix, sizeof prefix, "%s: ", p);
    if (strncmp(err, prefix, strlen(prefix)) || !strstr(err, want)) fail_msg("got '%s', want '%s...%s'", err, prefix, want);
}

static void test_obj_reader(void **state)
{
    (void)state;
    char err[1024];
    mesh_t m;
    /* A quad and a pentagon (fan-triangulated), normals, texture coordinates, a negative
     * index, groups and a material line, which are read over. */
    const char *p = s_file("ok.obj", "# a comment\nmtllib none.mtl\no thing\n"
                                     "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0 1\n"
                                     "vn 0 0 1\nvt 0 0\ng a\nusemtl x\n"
                                     "f 1/1/1 2/1/1 3/1/1 4/1/1\nf 1//1 2//1 3 -2 -1\n");
    assert_int_equal(obj_read(p, &m, err, sizeof err), 0);
    assert_int_equal(m.nv, 5);
    assert_int_equal(m.nt, 2 + 3);
    assert_float_equal(m.v[3 * 4 + 1], 2.0f, 0);
    for (uint32_t i = 0; i < 3 * m.nt; i++) assert_true(m.tri[i] < m.nv);
    assert_int_equal(m.tri[3 * 4 + 2], 4);       /* -1 is the last vertex so far */
    free(m.v);
    free(m.tri);

    s_bad("b1.obj", "v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", 2, "malformed or non-finite number 'x'");
    s_bad("b2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 7\n", 5, "face refers to vertex 7, but 3 vertices");
    s_bad("b3.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", 4, "a face needs at least 3 vertices");
    s_bad("b4.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 3\n", 4, "face refers to vertex 0");
    s_bad("b5.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", 2, "a vertex needs x y z");
    s_bad("b6.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 1, "non-finite");
    s_bad("b7.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", 1, "0 vertices are defined before it");
    s_bad("b8.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3a\n", 4, "malformed vertex reference '3a'");
    s_bad("b9.obj", "v 0 0 0\n", 0, "no faces");
    s_bad("b10.obj", "v 0 0 0 \\\n 1\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 1, "line continuations");
    /* What tinyobjloader reads as 0 is refused, not drawn elsewhere: hex, inf, nan. */
    s_bad("b11.obj", "v -0x1 0 0\nv 0x1 0 0\nv 0 1 0\nf 1 2 3\n", 1, "malformed or non-finite number '-0x1'");
    s_bad("b12.obj", "v 0 0 0\nv infinity 0 0\nv 0 1 0\nf 1 2 3\n", 2, "number 'infinity'");
    snprintf(err, sizeof err, "%s/missing.obj", s_dir);
    char e2[1024];
    assert_int_equal(obj_read(err, &m, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "missing.obj: cannot open: No such file or directory"));
    assert_int_equal(obj_read(s_dir, &m, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "is a directory"));
    /* The file is read whole: a device, or a file past OBJ_MAX_FILE (a sparse one here), is
     * refused before a byte is read. */
    assert_int_equal(obj_read("/dev/zero", &m, e2, sizeof e2), -1);
    assert_string_equal(e2, "/dev/zero: not a regular file");
    snprintf(err, sizeof err, "%s/huge.obj", s_dir);
    FILE *hf = fopen(err, "w");
    assert_non_null(hf);
    assert_int_equal(fclose(hf), 0);
    assert_int_equal(truncate(err, (off_t)OBJ_MAX_FILE + 1), 0);
    assert_int_equal(obj_read(err, &m, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "huge.obj: 1073741825 bytes, more than the 1073741824"));

    /* meshload names the key after the file's own FILE:LINE:. */
    scene_t s;
    scene_defaults(&s);
    snprintf(s.mesh[2].file, sizeof s.mesh[2].file, "%s/b2.obj", s_dir);
    mesh_set_t ms;
    assert_int_equal(meshload_scene(&s, &ms, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "b2.obj:5: face refers to vertex 7"));
    assert_non_null(strstr(e2, "(mesh3.file)"));
    assert_int_equal(mesh_set_triangles(&ms), 0);
    /* A vertex that the placement takes beyond what Embree takes (it would drop the triangle
     * without a word): refused by meshload, and by the worker's meshes_new. */
    s_file("far.obj", "v 0 0 0\nv 1e17 0 0\nv 0 1 0\nf 1 2 3\n");
    snprintf(s.mesh[2].file, sizeof s.mesh[2].file, "%s/far.obj", s_dir);
    assert_int_equal(meshload_scene(&s, &ms, e2, sizeof e2), 0);
    s.mesh[2].scale = v3(100, 1, 1);
    assert_int_equal(mesh_place(&s.mesh[2], &ms.m[2], NULL, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "vertex 2 lies at (1e+19, 0, 0) once placed"));
    meshes_device_t *dev = meshes_device_new(e2, sizeof e2);
    assert_non_null(dev);
    assert_null(meshes_new(dev, &s, &ms, e2, sizeof e2));
    assert_non_null(strstr(e2, "vertex 2 lies at (1e+19, 0, 0) once placed"));
    meshes_device_free(dev);
    mesh_set_free(&ms);
    mesh_set_t ms2;
    assert_int_equal(meshload_scene(&s, &ms2, e2, sizeof e2), -1);
    assert_non_null(strstr(e2, "far.obj: vertex 2 lies at (1e+19, 0, 0) once placed"));
}

/* Renders the default scene's frame FRAME at w x h with the meshes of s (read by meshload),
 * into a malloc'd buffer of *nch channels a pixel. tile = 0 renders in one call. */
static float *s_render(const scene_t *s, int tile, int *nch)
{
    char err[1024];
    mesh_set_t ms;
    if (meshload_scene(s, &ms, err, sizeof err)) fail_msg("%s", err);
    meshes_device_t *dev = NULL;
    meshes_t *m = NULL;
    if (scene_meshes(s)) {
        dev = meshes_device_new(err, sizeof err);
        assert_non_null(dev);
        m = meshes_new(dev, s, &ms, err, sizeof err);
        if (!m) fail_msg("%s", err);
    }
    anim_t *a = anim_new(s);
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(anim_frame(a, FRAME, &ps, NULL, 0), 0);
    render_frame_t *rf = render_frame_new(s, &ps, FRAME, NULL, 0);
    assert_non_null(rf);
    render_frame_use_meshes(rf, m);
    *nch = render_frame_channels(rf);
    float *px = xmalloc((size_t)s->width * s->height * (size_t)*nch * sizeof(float));
    if (tile) assert_int_equal(render_frame_tiled(rf, tile, px, NULL, NULL, NULL), 0);
    else assert_int_equal(render_tile(rf, 0, 0, s->width, s->height, px, NULL), 0);
    render_frame_free(rf);
    pset_free(&ps);
    anim_free(a);
    meshes_free(m);
    meshes_device_free(dev);
    mesh_set_free(&ms);
    return px;
}

static void s_scene(scene_t *s, int w, int h, int spp)
{
    scene_defaults(s);
    s->width = w;
    s->height = h;
    s->spp = spp;
}

/* The teepee as an OBJ cone of n segments: a ring, the apex and the base's centre. */
static const char *s_teepee_obj(const scene_t *s, int n)
{
    size_t cap = (size_t)n * 160 + 256, len = 0;
    char *t = xmalloc(cap);
    double r = s->teepee_radius, H = s->teepee_height;
    vec3_t b = s->teepee_base;
    for (int i = 0; i < n; i++) {
        double a = 2 * M_PI * i / n;
        len += (size_t)snprintf(t + len, cap - len, "v %.9g %.9g %.9g\n", b.x + r * cos(a), b.y, b.z + r * sin(a));
    }
    len += (size_t)snprintf(t + len, cap - len, "v %.9g %.9g %.9g\nv %.9g %.9g %.9g\n", b.x, b.y + H, b.z, b.x, b.y, b.z);
    for (int i = 0; i < n; i++) {
        int j = (i + 1) % n;
        len += (size_t)snprintf(t + len, cap - len, "f %d %d %d\nf %d %d %d\n", i + 1, j + 1, n + 1,
                                j + 1, i + 1, n + 2);
    }
    const char *p = s_file("teepee.obj", t);
    free(t);
    return p;
}

/* The second method: the teepee as 4096 triangles through Embree against the analytic cone. */
static void test_teepee_obj(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s, 160, 120, 4);
    int n1, n2;
    float *ref = s_render(&s, 32, &n1);
    snprintf(s.mesh[0].file, sizeof s.mesh[0].file, "%s", s_teepee_obj(&s, 2048));
    s.mesh[0].color = s.teepee_color;
    s.teepee_enabled = 0;
    float *obj = s_render(&s, 32, &n2);
    assert_int_equal(n1, 4);
    assert_int_equal(n2, 4);
    double se = 0;
    size_t npx = (size_t)s.width * s.height, differ = 0;
    for (size_t i = 0; i < npx; i++)
        for (int c = 0; c < 4; c++) {
            double e = obj[4 * i + c] - ref[4 * i + c];
            se += e * e;
            differ += e != 0;
        }
    double rmse = sqrt(se / (4.0 * npx));
    print_message("teepee OBJ (4096 triangles) against the analytic teepee: RMSE %.3g, %zu values differ\n",
                  rmse, differ);
    assert_true(rmse <= 1e-3);
    assert_true(differ > 100);      /* the mesh is really there: not bit for bit the cone */
    /* The negative control: without the mesh the teepee is missing, far above the bound. */
    s.mesh[0].file[0] = 0;
    float *none = s_render(&s, 32, &n2);
    se = 0;
    for (size_t i = 0; i < 4 * npx; i++) se += (none[i] - ref[i]) * (none[i] - ref[i]);
    assert_true(sqrt(se / (4.0 * npx)) > 1e-2);
    free(ref);
    free(obj);
    free(none);
}

/* The check's quad at z = 2, x in [-0.2, 0.2], y in [2.2, 2.8], in front of the plume. */
static const char *s_quad(void)
{
    return s_file("quad.obj", "v -0.2 2.2 2\nv 0.2 2.2 2\nv 0.2 2.8 2\nv -0.2 2.8 2\nf 1 2 3\nf 1 3 4\n");
}

/* 1 if every corner ray of pixel (x, y) meets the plane z = 2 inside the quad (shrunk by
 * inset), 0 if none of them comes within grow of it, -1 otherwise. */
static int s_in_quad(const geom_camera_t *c, int x, int y, double grow)
{
    int in = 0, near = 0;
    for (int k = 0; k < 4; k++) {
        vec3_t d = geom_camera_dir(c, x + (k & 1), y + (k >> 1));
        double t = (2 - c->eye.z) / d.z;
        vec3_t p = v3_madd(c->eye, d, t);
        in += fabs(p.x) < 0.2 && fabs(p.y - 2.5) < 0.3;
        near += fabs(p.x) < 0.2 + grow && fabs(p.y - 2.5) < 0.3 + grow;
    }
    return in == 4 ? 1 : near == 0 ? 0 : -1;
}

static void test_holdout_quad(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s, 160, 120, 8);
    s.transparent = 1;
    s.passes = SCENE_PASS_BEAUTY | SCENE_PASS_GAS | SCENE_PASS_Z;
    int nch;
    float *none = s_render(&s, 16, &nch);
    snprintf(s.mesh[0].file, sizeof s.mesh[0].file, "%s", s_quad());
    s.mesh[0].holdout = 1;
    float *hold = s_render(&s, 16, &nch);
    s.mesh[0].holdout = 0;
    float *plain = s_render(&s, 16, &nch);
    assert_int_equal(nch, 9);
    geom_camera_t cam;
    geom_camera_init(&cam, &s);
    size_t inside = 0, gas_hidden = 0, outside = 0, same = 0;
    for (int y = 0; y < s.height; y++)
        for (int x = 0; x < s.width; x++) {
            size_t i = (size_t)y * s.width + x;
            const float *h = hold + 9 * i, *p = plain + 9 * i, *n = none + 9 * i;
            int q = s_in_quad(&cam, x, y, 0.02);
            if (q == 1) {
                inside++;
                for (int c = 0; c < 4; c++) assert_true(h[c] == 0.0f);   /* black, A = 0 exactly */
                for (int c = 0; c < 4; c++) assert_true(h[4 + c] == 0.0f);  /* no gas before it */
                assert_true(h[8] >= 8.0f && h[8] < 8.1f);       /* Z: the quad, 8 from the eye */
                assert_true(p[3] == 1.0f);                               /* a plain mesh covers */
                assert_true(h[8] == p[8]);
                gas_hidden += n[7] > 0.01f;
            } else if (q == 0) {
                outside++;
                same += !memcmp(h, n, 9 * sizeof(float));
            }
        }
    print_message("holdout: %zu pixels inside the quad's rectangle (%zu with gas behind), %zu of %zu "
                  "outside unchanged\n", inside, gas_hidden, same, outside);
    assert_true(inside > 40);
    assert_true(gas_hidden > 10);           /* the quad is in front of the plume */
    /* The quad's shadow falls on some of the gas behind it; everything else is the same. */
    assert_true(same > outside * 9 / 10);
    free(none);
    free(hold);
    free(plain);
}

/* A mesh out of view, between the light and the plume: the gas and the ground get darker, for a
 * holdout as for a plain mesh (both cast shadows), and nothing changes with it far away. */
static void test_mesh_shadows(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s, 96, 72, 4);
    s.passes = SCENE_PASS_BEAUTY | SCENE_PASS_GAS;
    int nch;
    float *none = s_render(&s, 16, &nch);
    /* A 3 x 3 square above the light's line to the plume, out of the camera's view. */
    const char *p = s_file("roof.obj", "v -1.5 0 -1.5\nv 1.5 0 -1.5\nv 1.5 0 1.5\nv -1.5 0 1.5\nf 1 2 3\nf 1 3 4\n");
    snprintf(s.mesh[1].file, sizeof s.mesh[1].file, "%s", p);
    s.mesh[1].pos = v3(3.0, 6.0, 3.6);
    for (int holdout = 0; holdout < 2; holdout++) {
        s.mesh[1].holdout = holdout;
        float *roof = s_render(&s, 16, &nch);
        double g0 = 0, g1 = 0;
        size_t darker = 0, lighter = 0;
        for (size_t i = 0; i < (size_t)s.width * s.height; i++) {
            g0 += none[8 * i + 4];
            g1 += roof[8 * i + 4];
            darker += roof[8 * i] < none[8 * i] - 1e-4f;
            lighter += roof[8 * i] > none[8 * i] + 1e-6f;
        }
        print_message("a mesh between the light and the plume (holdout %d): gas layer %.4g -> %.4g, "
                      "%zu pixels darker, %zu lighter\n", holdout, g0, g1, darker, lighter);
        assert_true(g1 < 0.9 * g0);
        assert_true(darker > 200);
        assert_int_equal(lighter, 0);
        free(roof);
    }
    free(none);
}

/* The same bits for any tiling, with meshes: Embree's answers depend only on the ray. */
static void test_mesh_tiles(void **state)
{
    (void)state;
    scene_t s;
    s_scene(&s, 61, 45, 2);
    snprintf(s.mesh[0].file, sizeof s.mesh[0].file, "%s", s_teepee_obj(&s, 64));
    s.mesh[0].pos = v3(-1.2, 0, 1);
    s.mesh[0].rotate = v3(10, 20, 30);
    s.mesh[0].scale = v3(1, 1.5, 0.7);
    snprintf(s.mesh[3].file, sizeof s.mesh[3].file, "%s", s_quad());
    s.mesh[3].holdout = 1;
    int n1, n2, n3;
    float *a = s_render(&s, 0, &n1);
    float *b = s_render(&s, 7, &n2);
    float *c = s_render(&s, 13, &n3);
    size_t bytes = (size_t)s.width * s.height * 4 * sizeof(float);
    assert_memory_equal(a, b, bytes);
    assert_memory_equal(a, c, bytes);
    free(a);
    free(b);
    free(c);
}

/* The JOB carries the meshes; the worker makes the Embree device for the first job that has
 * any, and not before. */
static void test_embree_only_when_needed(void **state)
{
    (void)state;
    char err[256];
    pool_t *pool = pool_new(1, err, sizeof err);
    frames_t *w = frames_new(pool);
    proto_buf_t b = {0};
    scene_t s;
    s_scene(&s, 16, 16, 1);
    char *ini = scene_to_ini(&s);
    proto_job_t j = {.job = 1, .scene = ini};
    assert_int_equal(proto_encode_job(&b, &j), 0);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_int_equal(frames_embree_started(w), 0);
    free(ini);
    snprintf(s.mesh[0].file, sizeof s.mesh[0].file, "%s", s_quad());
    mesh_set_t ms;
    assert_int_equal(meshload_scene(&s, &ms, err, sizeof err), 0);
    ini = scene_to_ini(&s);
    proto_job_t j2 = {.job = 2, .scene = ini, .meshes = &ms};
    assert_int_equal(proto_encode_job(&b, &j2), 0);
    /* The JOB decodes to the same meshes. */
    proto_job_t d;
    assert_int_equal(proto_decode_job(b.data, b.len, &d, err, sizeof err), 0);
    assert_non_null(d.meshes);
    assert_int_equal(d.meshes->m[0].nt, 2);
    assert_memory_equal(d.meshes->m[0].v, ms.m[0].v, 12 * sizeof(float));
    proto_job_free(&d);
    assert_int_equal(frames_handle(w, b.data, b.len, 0, err, sizeof err), 0);
    assert_int_equal(frames_embree_started(w), 1);
    free(ini);
    mesh_set_free(&ms);
    proto_buf_free(&b);
    frames_free(w);
    pool_free(pool);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_obj_reader),
        cmocka_unit_test(test_teepee_obj),
        cmocka_unit_test(test_holdout_quad),
        cmocka_unit_test(test_mesh_shadows),
        cmocka_unit_test(test_mesh_tiles),
        cmocka_unit_test(test_embree_only_when_needed),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
