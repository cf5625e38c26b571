/* test_pset_io.c: the particle file readers: what pset_io_write writes reads back bit for bit
 * (CSV and PLY), other tools' shapes (no ids, headers, ascii PLY with doubles, extra
 * properties), every bad row named by FILE:LINE, and duplicate ids within a time step. */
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
#include "common/pset.h"
#include "common/pset_io.h"

static char s_dir[64];

static int s_setup(void **state)
{
    (void)state;
    strcpy(s_dir, "/tmp/test_pset_io.XXXXXX");
    return mkdtemp(s_dir) ? 0 : -1;
}

static int s_teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    return system(cmd);
}

static const char *s_path(const char *name)
{
    static char path[256];
    snprintf(path, sizeof path, "%s/%s", s_dir, name);
    return path;
}

static const char *s_write(const char *name, const void *data, size_t len)
{
    const char *path = s_path(name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
    return path;
}

static const char *s_text(const char *name, const char *text)
{
    return s_write(name, text, strlen(text));
}

/* Three steps, newest first, with awkward floats (subnormal, huge, negative zero). */
static void s_sample(pset_t *ps)
{
    pset_init(ps);
    float t[3] = {2.0f / 3.0f, 0.625f, 0.5833333f};
    uint32_t id = 7;
    for (int j = 0; j < 3; j++) {
        ps->step_t[j] = t[j];
        for (int i = 0; i <= j + 1; i++, id += 3)
            pset_push(ps, id, 1.0f / (float)(i + 3), -0.0f + (float)i * 1e-40f, 3.4e38f / (float)(j + 1), t[j]);
    }
    ps->nsteps = 3;
}

static void s_same(const pset_t *a, const pset_t *b)
{
    assert_int_equal(a->n, b->n);
    assert_int_equal(a->nsteps, b->nsteps);
    assert_memory_equal(a->step_t, b->step_t, sizeof(float) * (size_t)a->nsteps);
    assert_memory_equal(a->x, b->x, sizeof(float) * a->n);
    assert_memory_equal(a->y, b->y, sizeof(float) * a->n);
    assert_memory_equal(a->z, b->z, sizeof(float) * a->n);
    assert_memory_equal(a->t, b->t, sizeof(float) * a->n);
    assert_memory_equal(a->id, b->id, sizeof(uint32_t) * a->n);
}

static void test_round_trip(void **state)
{
    (void)state;
    char err[512];
    pset_t a, b;
    s_sample(&a);
    pset_init(&b);
    const char *names[] = {"rt.csv", "rt.ply", "RT.PLY"};
    for (int k = 0; k < 3; k++) {
        char path[256];
        snprintf(path, sizeof path, "%s", s_path(names[k]));
        assert_int_equal(pset_io_write(&a, path, err, sizeof err), 0);
        assert_int_equal(pset_io_read(path, 64, &b, err, sizeof err), 0);
        s_same(&a, &b);
    }
    /* An empty set reads back empty, without steps. */
    pset_t e;
    pset_init(&e);
    assert_int_equal(pset_io_write(&e, s_path("empty.ply"), err, sizeof err), 0);
    assert_int_equal(pset_io_read(s_path("empty.ply"), 64, &b, err, sizeof err), 0);
    assert_int_equal(b.n, 0);
    assert_int_equal(b.nsteps, 0);
    pset_free(&a);
    pset_free(&b);
}

static void test_other_shapes(void **state)
{
    (void)state;
    char err[512];
    pset_t ps;
    pset_init(&ps);
    /* No header, no ids: numbered in file order; CRLF and blanks are fine. */
    assert_int_equal(pset_io_read(s_text("a.csv", "1, 2, 3, 0.5\r\n\r\n4,5,6,0.5\r\n7,8,9,0.25\r\n"),
                                    4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 3);
    assert_int_equal(ps.nsteps, 2);
    assert_true(ps.step_t[0] == 0.5f && ps.step_t[1] == 0.25f);
    assert_true(ps.id[0] == 0 && ps.id[2] == 2 && ps.x[1] == 4.0f && ps.z[2] == 9.0f);
    /* A header x,y,z,t. */
    assert_int_equal(pset_io_read(s_text("b.csv", "X,Y,Z,T\n1,2,3,1\n"), 4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 1);
    /* Ascii PLY, doubles, properties in another order and one we ignore, a later element. */
    const char *ply = "ply\nformat ascii 1.0\ncomment from elsewhere\nelement vertex 2\n"
                      "property double t\nproperty float x\nproperty double y\nproperty uchar red\n"
                      "property float z\nproperty int id\nelement face 0\n"
                      "property list uchar int vertex_indices\nend_header\n"
                      "0.5 1 2 255 3 41\n0.5 -1 -2 0 -3 42\n";
    assert_int_equal(pset_io_read(s_text("c.ply", ply), 4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 2);
    assert_true(ps.x[1] == -1.0f && ps.y[1] == -2.0f && ps.z[1] == -3.0f && ps.id[1] == 42);
    pset_free(&ps);
}

/* Expects pset_io_read to fail with exactly msg. */
static void s_bad(const char *name, const char *text, size_t len, int max_steps, const char *msg)
{
    char err[512], want[512];
    pset_t ps;
    pset_init(&ps);
    const char *path = s_write(name, text, len);
    assert_int_equal(pset_io_read(path, max_steps, &ps, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s%s", path, msg);
    assert_string_equal(err, want);
    assert_int_equal(ps.n, 0);
    assert_int_equal(ps.nsteps, 0);
    pset_free(&ps);
}

#define BAD(name, text, steps, msg) s_bad(name, text, sizeof text - 1, steps, msg)

static void test_bad_rows(void **state)
{
    (void)state;
    BAD("nan.csv", "id,x,y,z,t\n0,1,2,3,1\n1,nan,2,3,1\n", 4, ":3: x is not a finite number ('nan')");
    BAD("inf.csv", "1,2,3,1\n1,2,-inf,1\n", 4, ":2: z is not a finite number ('-inf')");
    BAD("big.csv", "1,2,3,1\n1,2,1e39,1\n", 4, ":2: z is not a finite number ('1e39')");
    BAD("cols.csv", "id,x,y,z,t\n0,1,2,3,1\n1,2,3,1\n", 4, ":3: 4 columns, expected 5 (id,x,y,z,t)");
    BAD("cols3.csv", "1,2,3\n", 4, ":1: 3 columns, expected 4 (x,y,z,t) or 5 (id,x,y,z,t)");
    BAD("order.csv", "1,2,3,0.5\n1,2,3,0.25\n1,2,3,0.5\n", 4,
        ":3: t = 0.5 after t = 0.25: points must be grouped by time, newest first (as stf "
        "particles writes them)");
    BAD("steps.csv", "1,2,3,3\n1,2,3,2\n1,2,3,1\n", 2,
        ":3: t = 1 is time step 3, more than the 2 that gas.history keeps");
    BAD("num.csv", "1,2,3x,1\n", 4, ":1: z: malformed number '3x'");
    BAD("id.csv", "-1,1,2,3,1\n", 4, ":1: id: expected an integer 0..4294967295, got '-1'");
    BAD("hdr.csv", "a,b,c,d\n", 4, ":1: header must be x,y,z,t or id,x,y,z,t");
    BAD("e.csv", "1,2,,1\n", 4, ":1: z is empty");
    BAD("x.ply", "ply\nformat binary_big_endian 1.0\n", 4,
        ":2: format 'binary_big_endian' not supported (ascii or binary_little_endian)");
    BAD("n.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n1 2 3\n", 4, ": the vertex element needs properties x, y, z and t");
    BAD("f.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nproperty float t\nend_header\n1 2 3 1\n1 2 3\n", 4, ":10: fewer values, expected 4");
    BAD("o.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nproperty float t\nend_header\n1 2 3 1\n1 2 3 2\n", 4,
        ":10: t = 2 after t = 1: points must be grouped by time, newest first (as stf particles "
        "writes them)");
    BAD("nan.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nproperty float t\nend_header\n1 nan 3 1\n", 4, ":9: y is not a finite number");
    BAD("h.ply", "ply\nformat ascii 1.0\nelement vertex 1\n", 4, ": no end_header: not a complete PLY header");
    /* An ASCII value its declared type cannot hold (a binary file's bytes could not), and a
     * header with two format lines. */
    BAD("u8.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty float y\n"
        "property float z\nproperty float t\nend_header\n1e30 2 3 1\n", 4,
        ":9: '1e30' does not fit the property's integer type");
    BAD("i32.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nproperty float t\nproperty int id\nend_header\n1 2 3 1 4.5\n", 4,
        ":10: '4.5' does not fit the property's integer type");
    BAD("ff.ply", "ply\nformat ascii 1.0\nformat binary_little_endian 1.0\nelement vertex 1\n", 4,
        ":3: a second format line");
    BAD("face.ply", "ply\nformat ascii 1.0\nelement face 1\n", 4,
        ":3: element 'face' before 'vertex': the vertex element must come first");
    /* Binary: a count the bytes cannot hold is refused before anything is allocated. */
    BAD("t.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
        "property float y\nproperty float z\nproperty float t\nend_header\n\0\0\0\0", 4,
        ": truncated: 4000000000 vertices of 16 bytes need 64000000000 bytes, 4 present");
    /* Binary NaN in vertex 1 (0-based), named by its index. */
    BAD("bn.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
        "property float y\nproperty float z\nproperty float t\nend_header\n"
        "\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f"
        "\0\0\xc0\x7f\0\0\x80\x3f\0\0\x80\x3f\0\0\x80\x3f", 4, ": vertex 1: x is not a finite number");
}

/* Two rows of one id in one time step are refused (gas.history matches steps by id), named by
 * the smallest such id and its first two rows (from 1, file order, the header not counted);
 * one id in different steps is a particle's history, and files without ids have none to check. */
static void test_duplicate_ids(void **state)
{
    (void)state;
    BAD("dup.csv", "id,x,y,z,t\n5,1,2,3,1\n3,1,2,3,1\n5,4,5,6,1\n", 4,
        ": duplicate particle id 5 (rows 1 and 3)");
    BAD("dup2.csv", "9,1,2,3,1\n7,1,2,3,1\n9,1,2,3,1\n7,1,2,3,1\n", 4,
        ": duplicate particle id 7 (rows 2 and 4)");
    BAD("adj.csv", "1,1,2,3,1\n2,1,2,3,1\n2,1,2,3,1\n", 4, ": duplicate particle id 2 (rows 2 and 3)");
    /* In the second step of a file holding two: rows count over the whole file. */
    BAD("dupstep.csv", "1,0,0,0,1\n2,0,0,0,1\n2,0,0,0,0.5\n1,0,0,0,0.5\n2,0,0,0,0.5\n", 4,
        ": duplicate particle id 2 (rows 3 and 5)");
    BAD("dup.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nproperty float t\nproperty uint id\nend_header\n"
        "1 2 3 1 4000000000\n1 2 3 1 0\n1 2 3 1 4000000000\n", 4,
        ": duplicate particle id 4000000000 (rows 1 and 3)");
    char err[512];
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(pset_io_read(s_text("steps.csv", "1,0,0,0,1\n2,0,0,0,1\n2,0,0,0,0.5\n1,0,0,0,0.5\n"),
                                  4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 4);
    assert_int_equal(ps.nsteps, 2);
    assert_int_equal(pset_io_read(s_text("noid.csv", "1,2,3,1\n1,2,3,1\n"), 4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 2);
    assert_int_equal(ps.has_id, 0);
    /* 300,000 rows with ids descending (so sorted, not the one-pass path): unique reads, and
     * one repeated id far apart is found. */
    enum { N = 300000 };
    pset_t big;
    pset_init(&big);
    for (uint32_t i = 0; i < N; i++) pset_push(&big, 3u * (N - i), (float)i, 0, 0, 1);
    big.nsteps = 1;
    big.step_t[0] = 1;
    big.has_id = 1;
    assert_int_equal(pset_io_write(&big, s_path("big.csv"), err, sizeof err), 0);
    assert_int_equal(pset_io_read(s_path("big.csv"), 4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, N);
    big.id[N - 1] = big.id[10];
    assert_int_equal(pset_io_write(&big, s_path("big.ply"), err, sizeof err), 0);
    assert_int_equal(pset_io_read(s_path("big.ply"), 4, &ps, err, sizeof err), -1);
    char want[512];
    snprintf(want, sizeof want, "%s: duplicate particle id %u (rows 11 and %d)", s_path("big.ply"),
             3u * (N - 10), N);
    assert_string_equal(err, want);
    assert_int_equal(ps.n, 0);
    pset_free(&big);
    pset_free(&ps);
}

static void test_empty_and_missing(void **state)
{
    (void)state;
    char err[512], want[512];
    pset_t ps;
    pset_init(&ps);
    assert_int_equal(pset_io_read(s_text("empty.csv", ""), 4, &ps, err, sizeof err), 0);
    assert_int_equal(ps.n, 0);
    assert_int_equal(pset_io_read(s_path("none_0007.csv"), 4, &ps, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: cannot open: No such file or directory", s_path("none_0007.csv"));
    assert_string_equal(err, want);
    assert_int_equal(pset_io_read(s_text("p.txt", "1,2,3,4\n"), 4, &ps, err, sizeof err), -1);
    snprintf(want, sizeof want, "%s: particle files must end in .csv, .ply or .vdb", s_path("p.txt"));
    assert_string_equal(err, want);
    pset_free(&ps);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_other_shapes),
        cmocka_unit_test(test_bad_rows),
        cmocka_unit_test(test_duplicate_ids),
        cmocka_unit_test(test_empty_and_missing),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
