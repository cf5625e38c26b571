/* test_kdtree.c: the 4D particle map against brute force (full sort by (d2, index)) on uniform,
 * clustered, duplicated and degenerate point sets, with discrete and continuous time. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "worker/kdtree.h"
#include "common/rng.h"
#include "common/xalloc.h"

#define KMAX 64
#define NSLICE 5

typedef struct {
    size_t n;
    float *x, *y, *z, *t;
} pts_t;

typedef struct {
    uint32_t idx;
    float d2;
} cand_t;

static pts_t s_pts_alloc(size_t n)
{
    pts_t p = {n, xmalloc(n * sizeof(float) + 1), xmalloc(n * sizeof(float) + 1),
               xmalloc(n * sizeof(float) + 1), xmalloc(n * sizeof(float) + 1)};
    return p;
}

static void s_pts_free(pts_t *p)
{
    free(p->x);
    free(p->y);
    free(p->z);
    free(p->t);
}

static float s_unif(rng_t *r, float lo, float hi) { return lo + (hi - lo) * (float)rng_uniform(r); }

static float s_gauss(rng_t *r)
{
    double u = rng_uniform(r), v = rng_uniform(r);
    return (float)(sqrt(-2.0 * log(1.0 - u)) * cos(6.283185307179586 * v));
}

/* The renderer's history: t takes NSLICE values 0, 0.25, ..., 1. */
static float s_slice_t(int i) { return 0.25f * (float)i; }

static float s_time(rng_t *r, int discrete)
{
    return discrete ? s_slice_t((int)(rng_u64(r) % NSLICE)) : s_unif(r, 0.0f, 1.0f);
}

static pts_t s_uniform(uint64_t seed, size_t n, int discrete)
{
    pts_t p = s_pts_alloc(n);
    rng_t r;
    rng_init(&r, seed, 1, 0, 0);
    for (size_t i = 0; i < n; i++) {
        p.x[i] = s_unif(&r, 0, 1), p.y[i] = s_unif(&r, 0, 1), p.z[i] = s_unif(&r, 0, 1);
        p.t[i] = s_time(&r, discrete);
    }
    return p;
}

/* Gaussian blobs of very different widths, with every 50th point an exact copy of an earlier
 * one so that ties and coincident points occur. */
static pts_t s_clustered(uint64_t seed, size_t n, int discrete)
{
    pts_t p = s_pts_alloc(n);
    rng_t r;
    rng_init(&r, seed, 2, 0, 0);
    float cx[8], cy[8], cz[8], sg[8];
    for (int c = 0; c < 8; c++) {
        cx[c] = s_unif(&r, -2, 2), cy[c] = s_unif(&r, -2, 2), cz[c] = s_unif(&r, -2, 2);
        sg[c] = 0.01f + 0.3f * (float)c / 7.0f;
    }
    for (size_t i = 0; i < n; i++) {
        if (i > 0 && i % 50 == 0) {
            size_t j = (size_t)(rng_u64(&r) % i);
            p.x[i] = p.x[j], p.y[i] = p.y[j], p.z[i] = p.z[j], p.t[i] = p.t[j];
            continue;
        }
        int c = (int)(rng_u64(&r) % 8);
        p.x[i] = cx[c] + sg[c] * s_gauss(&r);
        p.y[i] = cy[c] + sg[c] * s_gauss(&r);
        p.z[i] = cz[c] + sg[c] * s_gauss(&r);
        p.t[i] = s_time(&r, discrete);
    }
    return p;
}

/* Points on a coarse integer lattice: massive ties in d2 and many exact duplicates. */
static pts_t s_lattice(uint64_t seed, size_t n)
{
    pts_t p = s_pts_alloc(n);
    rng_t r;
    rng_init(&r, seed, 3, 0, 0);
    for (size_t i = 0; i < n; i++) {
        p.x[i] = (float)(rng_u64(&r) % 6), p.y[i] = (float)(rng_u64(&r) % 6);
        p.z[i] = (float)(rng_u64(&r) % 6);
        p.t[i] = s_slice_t((int)(rng_u64(&r) % NSLICE));
    }
    return p;
}

static int s_cand_cmp(const void *pa, const void *pb)
{
    const cand_t *a = pa, *b = pb;
    if (a->d2 != b->d2) return a->d2 < b->d2 ? -1 : 1;
    return a->idx < b->idx ? -1 : (a->idx > b->idx);
}

static int s_hit_cmp(const void *pa, const void *pb)
{
    const kdtree_hit_t *a = pa, *b = pb;
    return a->idx < b->idx ? -1 : (a->idx > b->idx);
}

static uint32_t s_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* Checks one kNN query against a full sort; scratch holds n candidates. With w, the query is
 * kdtree_knn_warm's with that warm start. */
static void s_check_knn(const kdtree_t *kd, const pts_t *p, const float q[3], float t0, float t1,
                        int k, cand_t *scratch, kdtree_warm_t *w)
{
    size_t m = 0;
    for (size_t i = 0; i < p->n; i++) {
        if (p->t[i] < t0 || p->t[i] > t1) continue;
        scratch[m].idx = (uint32_t)i;
        scratch[m++].d2 = kdtree_dist2(q, p->x[i], p->y[i], p->z[i]);
    }
    qsort(scratch, m, sizeof *scratch, s_cand_cmp);
    uint32_t idx[KMAX];
    float d2[KMAX];
    int got = w ? kdtree_knn_warm(kd, w, q, t0, t1, k, idx, d2) : kdtree_knn(kd, q, t0, t1, k, idx, d2);
    int want = (size_t)k < m ? k : (int)m;
    assert_int_equal(got, want);
    for (int i = 0; i < got; i++) {
        assert_int_equal(idx[i], scratch[i].idx);
        assert_int_equal(s_bits(d2[i]), s_bits(scratch[i].d2));
    }
}

/* Checks count and list for one capsule against brute force; hits and ref hold n entries. */
static void s_check_capsule(const kdtree_t *kd, const pts_t *p, const float a[3],
                            const float b[3], float r, float t0, float t1, kdtree_hit_t *hits,
                            kdtree_hit_t *ref)
{
    float dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    float r2 = r * r;
    size_t m = 0;
    for (size_t i = 0; i < p->n; i++) {
        if (p->t[i] < t0 || p->t[i] > t1) continue;
        float q[3] = {p->x[i], p->y[i], p->z[i]}, s;
        float d2 = kdtree_seg_dist2(q, a, dir, len, &s);
        if (d2 <= r2) ref[m++] = (kdtree_hit_t){(uint32_t)i, s, d2};
    }
    assert_int_equal(kdtree_capsule_count(kd, a, b, r, t0, t1), m);
    /* The cylinder is the capsule without its caps: the hits projecting inside [0, len]. */
    size_t mc = 0;
    for (size_t i = 0; i < m; i++) mc += ref[i].s >= 0.0f && ref[i].s <= len;
    assert_int_equal(kdtree_cylinder_count(kd, a, b, r, t0, t1), mc);
    size_t got = kdtree_capsule_list(kd, a, b, r, t0, t1, hits, p->n);
    assert_int_equal(got, m);
    /* A truncated list is the prefix of the full one (tree order) with the full total. */
    if (m > 1) {
        kdtree_hit_t few[4];
        size_t cap = m < 4 ? m - 1 : 4;
        assert_int_equal(kdtree_capsule_list(kd, a, b, r, t0, t1, few, cap), m);
        assert_memory_equal(few, hits, cap * sizeof *few);
    }
    qsort(hits, got, sizeof *hits, s_hit_cmp);
    for (size_t i = 0; i < m; i++) {
        assert_int_equal(hits[i].idx, ref[i].idx);
        assert_int_equal(s_bits(hits[i].s), s_bits(ref[i].s));
        assert_int_equal(s_bits(hits[i].d2), s_bits(ref[i].d2));
    }
}

/* A time window: one slice, a run of slices, everything, or nothing (discrete); a random
 * interval (continuous). */
static void s_window(rng_t *r, int discrete, float *t0, float *t1)
{
    if (!discrete) {
        *t0 = s_unif(r, -0.1f, 1.0f);
        *t1 = *t0 + s_unif(r, 0.0f, 0.5f);
        return;
    }
    int kind = (int)(rng_u64(r) % 8), i = (int)(rng_u64(r) % NSLICE);
    if (kind < 5) {
        *t0 = *t1 = s_slice_t(i);
    } else if (kind == 5) {
        *t0 = s_slice_t(i);
        *t1 = s_slice_t(i + (int)(rng_u64(r) % (NSLICE - i)));
    } else if (kind == 6) {
        *t0 = -1.0f, *t1 = 2.0f;
    } else {
        *t0 = 0.1f, *t1 = 0.2f;
    }
}

/* Runs nk kNN and nc capsule queries around the data's bounding box lo..hi. */
static void s_run_queries(const pts_t *p, uint64_t seed, int discrete, float lo, float hi,
                          int nk, int nc)
{
    kdtree_t *kd = kdtree_new(p->x, p->y, p->z, p->t, p->n);
    assert_non_null(kd);
    assert_int_equal(kdtree_size(kd), p->n);
    cand_t *scratch = xmalloc((p->n + 1) * sizeof *scratch);
    kdtree_hit_t *hits = xmalloc((p->n + 1) * sizeof *hits), *ref = xmalloc((p->n + 1) * sizeof *ref);
    rng_t r;
    rng_init(&r, seed, 10, 0, 0);
    static const int ks[] = {1, 2, 8, 16, KMAX};
    for (int qi = 0; qi < nk; qi++) {
        float q[3], t0, t1;
        if (p->n > 0 && qi % 2 == 0) {
            /* At a data point itself (distance 0, exact duplicates) or just beside one. */
            size_t j = (size_t)(rng_u64(&r) % p->n);
            float jit = qi % 4 == 0 ? 0.0f : 0.01f;
            q[0] = p->x[j] + jit * s_gauss(&r), q[1] = p->y[j] + jit * s_gauss(&r);
            q[2] = p->z[j] + jit * s_gauss(&r);
        } else {
            for (int c = 0; c < 3; c++) q[c] = s_unif(&r, lo - 0.5f, hi + 0.5f);
        }
        s_window(&r, discrete, &t0, &t1);
        s_check_knn(kd, p, q, t0, t1, ks[qi % 5], scratch, NULL);
    }
    /* Marches as the renderer makes them, warm-started: steps along a line from near a data
     * point, of a random length up to a tenth of the box (sometimes 0: the same point again),
     * with the window or k changed now and then mid-march (the warm start must then not
     * carry over). */
    for (int mi = 0; mi < nk / 20; mi++) {
        kdtree_warm_t w;
        kdtree_warm_reset(&w);
        float q[3], d[3] = {s_gauss(&r), s_gauss(&r), s_gauss(&r)}, t0, t1;
        size_t j = p->n > 0 ? (size_t)(rng_u64(&r) % p->n) : 0;
        for (int c = 0; c < 3; c++)
            q[c] = p->n > 0 ? (c == 0 ? p->x[j] : c == 1 ? p->y[j] : p->z[j]) : 0.0f;
        float h = mi % 9 == 0 ? 0.0f : s_unif(&r, 0.0f, 0.1f * (hi - lo));
        int k = ks[mi % 5];
        s_window(&r, discrete, &t0, &t1);
        for (int st = 0; st < 20; st++) {
            if (st % 7 == 6) s_window(&r, discrete, &t0, &t1);
            if (st % 11 == 10) k = ks[(mi + st) % 5];
            s_check_knn(kd, p, q, t0, t1, k, scratch, &w);
            for (int c = 0; c < 3; c++) q[c] += h * d[c];
        }
    }
    static const float rs[] = {0.0f, 0.01f, 0.05f, 0.2f, 1.0f};
    for (int qi = 0; qi < nc; qi++) {
        float a[3], b[3], t0, t1, span = hi - lo;
        for (int c = 0; c < 3; c++) a[c] = s_unif(&r, lo, hi);
        float seg = qi % 7 == 0 ? 0.0f : s_unif(&r, 0.0f, 0.6f * span);
        float d[3] = {s_gauss(&r), s_gauss(&r), s_gauss(&r)};
        float dl = sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + 1e-12f;
        for (int c = 0; c < 3; c++) b[c] = a[c] + seg * d[c] / dl;
        if (p->n > 0 && qi % 11 == 0) {
            /* Through a data point, so that r = 0 can hit. */
            size_t j = (size_t)(rng_u64(&r) % p->n);
            a[0] = b[0] = p->x[j], a[1] = b[1] = p->y[j], a[2] = b[2] = p->z[j];
        }
        s_window(&r, discrete, &t0, &t1);
        s_check_capsule(kd, p, a, b, rs[qi % 5] * span, t0, t1, hits, ref);
    }
    free(scratch);
    free(hits);
    free(ref);
    kdtree_free(kd);
}

static void test_uniform_discrete(void **state)
{
    (void)state;
    pts_t p = s_uniform(1, 4000, 1);
    s_run_queries(&p, 1, 1, 0.0f, 1.0f, 3000, 3000);
    s_pts_free(&p);
}

static void test_uniform_continuous(void **state)
{
    (void)state;
    pts_t p = s_uniform(2, 3000, 0);
    s_run_queries(&p, 2, 0, 0.0f, 1.0f, 2000, 2000);
    s_pts_free(&p);
}

static void test_clustered_discrete(void **state)
{
    (void)state;
    pts_t p = s_clustered(3, 6000, 1);
    s_run_queries(&p, 3, 1, -2.5f, 2.5f, 2500, 2500);
    s_pts_free(&p);
}

static void test_clustered_continuous(void **state)
{
    (void)state;
    pts_t p = s_clustered(4, 3000, 0);
    s_run_queries(&p, 4, 0, -2.5f, 2.5f, 1500, 1500);
    s_pts_free(&p);
}

static void test_lattice_ties(void **state)
{
    (void)state;
    pts_t p = s_lattice(5, 2000);
    s_run_queries(&p, 5, 1, 0.0f, 5.0f, 1500, 1500);
    s_pts_free(&p);
}

/* Small sets: fewer points than a leaf, and k larger than any slice. */
static void test_small_sets(void **state)
{
    (void)state;
    for (size_t n = 1; n <= 40; n += 3) {
        pts_t p = s_uniform(100 + n, n, 1);
        s_run_queries(&p, 100 + n, 1, 0.0f, 1.0f, 40, 40);
        s_pts_free(&p);
    }
}

static void test_empty(void **state)
{
    (void)state;
    kdtree_t *kd = kdtree_new(NULL, NULL, NULL, NULL, 0);
    assert_non_null(kd);
    assert_int_equal(kdtree_size(kd), 0);
    float q[3] = {0, 0, 0}, b[3] = {1, 0, 0}, d2[4];
    uint32_t idx[4];
    kdtree_hit_t hit[4];
    assert_int_equal(kdtree_knn(kd, q, -1e30f, 1e30f, 4, idx, d2), 0);
    assert_int_equal(kdtree_capsule_count(kd, q, b, 10.0f, -1e30f, 1e30f), 0);
    assert_int_equal(kdtree_capsule_list(kd, q, b, 10.0f, -1e30f, 1e30f, hit, 4), 0);
    kdtree_free(kd);
    kdtree_free(NULL);
}

/* One point, checked by hand: distance 5 from (3, 4, 0), inside the window only. */
static void test_single_point(void **state)
{
    (void)state;
    float x = 3, y = 4, z = 0, t = 0.5f;
    kdtree_t *kd = kdtree_new(&x, &y, &z, &t, 1);
    float q[3] = {0, 0, 0}, d2[2];
    uint32_t idx[2];
    assert_int_equal(kdtree_knn(kd, q, 0.5f, 0.5f, 2, idx, d2), 1);
    assert_int_equal(idx[0], 0);
    assert_true(d2[0] == 25.0f);
    assert_int_equal(kdtree_knn(kd, q, 0.0f, 0.49f, 2, idx, d2), 0);
    assert_int_equal(kdtree_knn(kd, q, 0.5f, 0.5f, 0, idx, d2), 0);
    /* Segment along y = 0 from x = 0 to x = 10: the point is 4 away, projection s = 3. */
    float a[3] = {0, 0, 0}, b[3] = {10, 0, 0};
    kdtree_hit_t h;
    assert_int_equal(kdtree_capsule_count(kd, a, b, 4.0f, 0.0f, 1.0f), 1);
    assert_int_equal(kdtree_capsule_count(kd, a, b, 3.99f, 0.0f, 1.0f), 0);
    assert_int_equal(kdtree_capsule_count(kd, a, b, 4.0f, 0.6f, 1.0f), 0);
    assert_int_equal(kdtree_capsule_list(kd, a, b, 4.0f, 0.0f, 1.0f, &h, 1), 1);
    assert_int_equal(h.idx, 0);
    assert_true(h.s == 3.0f && h.d2 == 16.0f);
    kdtree_free(kd);
}

/* All points at one location: every distance ties, so kNN returns the smallest indices, and a
 * zero-radius, zero-length capsule there holds everything (the whole-subtree count path). */
static void test_one_location(void **state)
{
    (void)state;
    size_t n = 1000;
    pts_t p = s_pts_alloc(n);
    for (size_t i = 0; i < n; i++) p.x[i] = 0.3f, p.y[i] = -1.0f, p.z[i] = 2.0f, p.t[i] = 1.0f;
    kdtree_t *kd = kdtree_new(p.x, p.y, p.z, p.t, n);
    float q[3] = {0.3f, -1.0f, 2.0f}, d2[KMAX];
    uint32_t idx[KMAX];
    assert_int_equal(kdtree_knn(kd, q, 1.0f, 1.0f, KMAX, idx, d2), KMAX);
    for (int i = 0; i < KMAX; i++) {
        assert_int_equal(idx[i], (uint32_t)i);
        assert_true(d2[i] == 0.0f);
    }
    float b[3] = {1.3f, -1.0f, 2.0f};
    assert_int_equal(kdtree_capsule_count(kd, q, q, 0.0f, 0.0f, 1.0f), n);
    assert_int_equal(kdtree_capsule_count(kd, q, b, 0.5f, 0.0f, 1.0f), n);
    assert_int_equal(kdtree_capsule_count(kd, q, b, 0.5f, 0.0f, 0.9f), 0);
    kdtree_free(kd);
    s_run_queries(&p, 7, 1, -1.0f, 2.0f, 200, 200);
    s_pts_free(&p);
}

/* A capsule enclosing everything counts every point in the window, through whole-subtree
 * acceptance, and the same input always builds the same tree (same list order). */
static void test_enclosing_and_determinism(void **state)
{
    (void)state;
    pts_t p = s_clustered(8, 20000, 1);
    kdtree_t *k1 = kdtree_new(p.x, p.y, p.z, p.t, p.n);
    kdtree_t *k2 = kdtree_new(p.x, p.y, p.z, p.t, p.n);
    float a[3] = {-1, 0, 0}, b[3] = {1, 0, 0};
    size_t inwin = 0;
    for (size_t i = 0; i < p.n; i++) inwin += p.t[i] >= 0.25f && p.t[i] <= 0.75f;
    assert_int_equal(kdtree_capsule_count(k1, a, b, 100.0f, 0.25f, 0.75f), inwin);
    assert_int_equal(kdtree_capsule_count(k1, a, b, 100.0f, -1.0f, 2.0f), p.n);
    kdtree_hit_t *h1 = xmalloc(p.n * sizeof *h1), *h2 = xmalloc(p.n * sizeof *h2);
    float c[3] = {0.5f, 0.5f, 0.5f};
    size_t m1 = kdtree_capsule_list(k1, a, c, 1.5f, 0.0f, 0.5f, h1, p.n);
    size_t m2 = kdtree_capsule_list(k2, a, c, 1.5f, 0.0f, 0.5f, h2, p.n);
    assert_int_equal(m1, m2);
    assert_true(m1 > 0);
    assert_memory_equal(h1, h2, m1 * sizeof *h1);
    free(h1);
    free(h2);
    kdtree_free(k1);
    kdtree_free(k2);
    s_pts_free(&p);
}

/* A warm start left over from another tree (or another window) must not change any result:
 * its indices may not even exist in the new tree. */
static void test_warm_stale(void **state)
{
    (void)state;
    pts_t pa = s_clustered(9, 5000, 1), pb = s_uniform(10, 300, 1);
    kdtree_t *ka = kdtree_new(pa.x, pa.y, pa.z, pa.t, pa.n);
    kdtree_t *kb = kdtree_new(pb.x, pb.y, pb.z, pb.t, pb.n);
    cand_t *scratch = xmalloc(pa.n * sizeof *scratch);
    rng_t r;
    rng_init(&r, 11, 0, 0, 0);
    for (int i = 0; i < 300; i++) {
        kdtree_warm_t w;
        kdtree_warm_reset(&w);
        float q[3] = {s_unif(&r, 0, 1), s_unif(&r, 0, 1), s_unif(&r, 0, 1)};
        float ts = s_slice_t(i % NSLICE);
        s_check_knn(ka, &pa, q, ts, ts, 8, scratch, &w);
        /* The same window and k on the other tree, then corrupted records: indices past the
         * tree's end, and all k set to the nearest point, whose bound then holds fewer than k
         * points and the search must start again. */
        s_check_knn(kb, &pb, q, ts, ts, 8, scratch, &w);
        w.kd = ka;
        for (int j = 0; j < KDTREE_WARM_MAX; j++) w.idx[j] = (uint32_t)(rng_u64(&r) % (2 * pa.n));
        s_check_knn(ka, &pa, q, ts, ts, 8, scratch, &w);
        uint32_t near = scratch[0].idx;
        for (int j = 0; j < KDTREE_WARM_MAX; j++) w.idx[j] = near;
        s_check_knn(ka, &pa, q, ts, ts, 8, scratch, &w);
    }
    free(scratch);
    kdtree_free(ka);
    kdtree_free(kb);
    s_pts_free(&pa);
    s_pts_free(&pb);
}

static void test_segment_setup(void **state)
{
    (void)state;
    float a[3] = {1, 2, 3}, b[3] = {1, 5, 7}, dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    assert_true(len == 5.0f);
    assert_true(dir[0] == 0.0f && dir[1] == 0.6f && dir[2] == 0.8f);
    kdtree_segment_setup(a, a, dir, &len);
    assert_true(len == 0.0f);
    assert_true(dir[0] == 1.0f && dir[1] == 0.0f && dir[2] == 0.0f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_empty),
        cmocka_unit_test(test_single_point),
        cmocka_unit_test(test_segment_setup),
        cmocka_unit_test(test_one_location),
        cmocka_unit_test(test_small_sets),
        cmocka_unit_test(test_uniform_discrete),
        cmocka_unit_test(test_uniform_continuous),
        cmocka_unit_test(test_clustered_discrete),
        cmocka_unit_test(test_clustered_continuous),
        cmocka_unit_test(test_lattice_ties),
        cmocka_unit_test(test_enclosing_and_determinism),
        cmocka_unit_test(test_warm_stale),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
