// bench_kdtree.cpp: prints build time and kNN, capsule and cylinder query rates of the 4D
// particle map (worker/kdtree.c) against brute force and against nanoflann with one 3D tree per
// time slice (the obvious index for a discrete history), on clustered particles in 5 time slices. Usage: bench_kdtree [--quick]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <nanoflann.hpp>

#include "worker/kdtree.h"
#include "common/rng.h"

namespace {

constexpr int kSlices = 5;
constexpr int kK = 8;
constexpr size_t kQueries = 200000;
constexpr float kCapsuleLen = 0.5f; // a ray crossing a good part of the unit-sized cloud
constexpr float kCapsuleR = 0.02f;

double now_ms()
{
    using namespace std::chrono;
    return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

float unif(rng_t *r) { return (float)rng_uniform(r); }

float gauss(rng_t *r)
{
    double u = rng_uniform(r), v = rng_uniform(r);
    return (float)(std::sqrt(-2.0 * std::log(1.0 - u)) * std::cos(6.283185307179586 * v));
}

float slice_t(int s) { return 0.25f * (float)s; }

struct Points {
    std::vector<float> x, y, z, t;
};

// n / 5 particles in gaussian blobs inside the unit cube, each recorded at 5 times while it
// drifts, stored particle by particle as the dynamics would append its history.
Points make_points(size_t n)
{
    Points p;
    rng_t r;
    rng_init(&r, 42, n, 0, 0);
    float cx[16], cy[16], cz[16], sg[16];
    for (int c = 0; c < 16; c++) {
        cx[c] = 0.2f + 0.6f * unif(&r), cy[c] = 0.2f + 0.6f * unif(&r);
        cz[c] = 0.2f + 0.6f * unif(&r), sg[c] = 0.02f + 0.1f * unif(&r);
    }
    size_t np = n / kSlices;
    for (size_t i = 0; i < np; i++) {
        int c = (int)(rng_u64(&r) % 16);
        float px = cx[c] + sg[c] * gauss(&r), py = cy[c] + sg[c] * gauss(&r);
        float pz = cz[c] + sg[c] * gauss(&r);
        float vx = 0.05f * gauss(&r), vy = 0.05f * gauss(&r), vz = 0.05f * gauss(&r);
        for (int s = 0; s < kSlices; s++) {
            p.x.push_back(px + vx * (float)s);
            p.y.push_back(py + vy * (float)s);
            p.z.push_back(pz + vz * (float)s);
            p.t.push_back(slice_t(s));
        }
    }
    return p;
}

struct Query {
    float q[3];
    int slice;
    float a[3], b[3];
};

std::vector<Query> make_queries(const Points &p, size_t nq)
{
    std::vector<Query> qs(nq);
    rng_t r;
    rng_init(&r, 43, p.x.size(), 0, 0);
    for (Query &q : qs) {
        size_t j = (size_t)(rng_u64(&r) % p.x.size());
        q.q[0] = p.x[j] + 0.02f * gauss(&r), q.q[1] = p.y[j] + 0.02f * gauss(&r);
        q.q[2] = p.z[j] + 0.02f * gauss(&r);
        q.slice = (int)(rng_u64(&r) % kSlices);
        float d[3] = {gauss(&r), gauss(&r), gauss(&r)};
        float dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + 1e-12f;
        for (int c = 0; c < 3; c++) {
            q.a[c] = q.q[c] - 0.5f * kCapsuleLen * d[c] / dl;
            q.b[c] = q.q[c] + 0.5f * kCapsuleLen * d[c] / dl;
        }
    }
    return qs;
}

int brute_knn(const Points &p, const float q[3], float t0, float t1, int k, uint32_t *idx,
              float *d2)
{
    int m = 0;
    for (size_t i = 0; i < p.x.size(); i++) {
        if (p.t[i] < t0 || p.t[i] > t1) continue;
        float d = kdtree_dist2(q, p.x[i], p.y[i], p.z[i]);
        if (m == k && !(d < d2[m - 1])) continue; // scanned in index order: ties keep the first
        int j = m < k ? m++ : m - 1;
        while (j > 0 && d < d2[j - 1]) {
            d2[j] = d2[j - 1], idx[j] = idx[j - 1];
            j--;
        }
        d2[j] = d, idx[j] = (uint32_t)i;
    }
    return m;
}

size_t brute_capsule(const Points &p, const float a[3], const float b[3], float r, float t0,
                     float t1)
{
    float dir[3], len, r2 = r * r, s;
    kdtree_segment_setup(a, b, dir, &len);
    size_t m = 0;
    for (size_t i = 0; i < p.x.size(); i++) {
        if (p.t[i] < t0 || p.t[i] > t1) continue;
        float q[3] = {p.x[i], p.y[i], p.z[i]};
        m += kdtree_seg_dist2(q, a, dir, len, &s) <= r2;
    }
    return m;
}

// nanoflann's dataset adaptor over one slice's points.
struct SliceCloud {
    std::vector<float> xyz;
    std::vector<uint32_t> gidx; // global index of each local point
    size_t kdtree_get_point_count() const { return gidx.size(); }
    float kdtree_get_pt(size_t i, size_t d) const { return xyz[3 * i + d]; }
    template <class B> bool kdtree_get_bbox(B &) const { return false; }
};

using NfTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, SliceCloud>, SliceCloud, 3, uint32_t>;

// nanoflann has no capsule query: its radius search over the sphere around the segment's
// midpoint that encloses the cylinder, with this result set counting, as the points arrive, those
// that pass the tree's own exact test (kdtree_seg_dist2 and the projection inside [0, len]), so that
// no hit list is built and both count by the same float arithmetic.
struct NfCylinderCount {
    const SliceCloud &cloud;
    float a[3], dir[3], len, r2, sphere2;
    size_t count = 0;
    NfCylinderCount(const SliceCloud &c, const float a_[3], const float b[3], float r) : cloud(c)
    {
        std::memcpy(a, a_, sizeof a);
        kdtree_segment_setup(a_, b, dir, &len);
        r2 = r * r;
        // Widened by 1e-4 so that float rounding in nanoflann's distance drops no hit.
        float rs = (0.5f * len + r) * (1.0f + 1e-4f);
        sphere2 = rs * rs;
    }
    size_t size() const { return count; }
    bool full() const { return true; }
    float worstDist() const { return sphere2; }
    bool addPoint(float, uint32_t i)
    {
        float s, q[3] = {cloud.xyz[3 * i], cloud.xyz[3 * i + 1], cloud.xyz[3 * i + 2]};
        count += kdtree_seg_dist2(q, a, dir, len, &s) <= r2 && s >= 0.0f && s <= len;
        return true;
    }
};

size_t nf_cylinder_count(const NfTree &tree, const SliceCloud &cloud, const float a[3],
                         const float b[3], float r)
{
    NfCylinderCount rs(cloud, a, b, r);
    float mid[3] = {0.5f * (a[0] + b[0]), 0.5f * (a[1] + b[1]), 0.5f * (a[2] + b[2])};
    tree.findNeighbors(rs, mid, nanoflann::SearchParams(32, 0.0f, false));
    return rs.count;
}

size_t brute_cylinder(const Points &p, const float a[3], const float b[3], float r, float ts)
{
    float dir[3], len, r2 = r * r, s;
    kdtree_segment_setup(a, b, dir, &len);
    size_t m = 0;
    for (size_t i = 0; i < p.x.size(); i++) {
        if (p.t[i] != ts) continue;
        float q[3] = {p.x[i], p.y[i], p.z[i]};
        m += kdtree_seg_dist2(q, a, dir, len, &s) <= r2 && s >= 0.0f && s <= len;
    }
    return m;
}

// The second table's row: the renderer's eq. 3 cylinder inside one slice.
struct CylRow {
    size_t n, nc, nb, bad;
    double qps, bqps, nf_qps, hits;
};

CylRow run(size_t n, double *sink)
{
    Points p = make_points(n);
    n = p.x.size();
    std::vector<Query> qs = make_queries(p, kQueries);

    double t = now_ms();
    kdtree_t *kd = kdtree_new(p.x.data(), p.y.data(), p.z.data(), p.t.data(), n);
    double build_ms = now_ms() - t;

    uint32_t idx[kK];
    float d2[kK];
    t = now_ms();
    for (const Query &q : qs) {
        float ts = slice_t(q.slice);
        int m = kdtree_knn(kd, q.q, ts, ts, kK, idx, d2);
        *sink += d2[m - 1];
    }
    double knn_qps = kQueries / ((now_ms() - t) * 1e-3);

    size_t hits = 0;
    t = now_ms();
    for (const Query &q : qs) hits += kdtree_capsule_count(kd, q.a, q.b, kCapsuleR, 0.0f, 1.0f);
    double cap_qps = kQueries / ((now_ms() - t) * 1e-3);

    // Brute force on a prefix of the queries, sized to a fixed amount of work, and checked
    // against the tree on the same queries (indices and d2 must match exactly).
    size_t nb = std::min(kQueries, std::max<size_t>(50, (size_t)(1.5e7 / (double)n)));
    uint32_t bidx[kK];
    float bd2[kK];
    size_t bad = 0;
    t = now_ms();
    for (size_t i = 0; i < nb; i++) {
        float ts = slice_t(qs[i].slice);
        int m = brute_knn(p, qs[i].q, ts, ts, kK, bidx, bd2);
        *sink += bd2[m - 1];
    }
    double bknn_qps = nb / ((now_ms() - t) * 1e-3);
    t = now_ms();
    for (size_t i = 0; i < nb; i++) *sink += (double)brute_capsule(p, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f);
    double bcap_qps = nb / ((now_ms() - t) * 1e-3);
    for (size_t i = 0; i < nb; i++) {
        float ts = slice_t(qs[i].slice);
        int mb = brute_knn(p, qs[i].q, ts, ts, kK, bidx, bd2);
        int mt = kdtree_knn(kd, qs[i].q, ts, ts, kK, idx, d2);
        bad += mb != mt || std::memcmp(bidx, idx, sizeof idx) || std::memcmp(bd2, d2, sizeof d2);
        bad += brute_capsule(p, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f) !=
               kdtree_capsule_count(kd, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f);
    }

    SliceCloud clouds[kSlices];
    for (size_t i = 0; i < n; i++) {
        SliceCloud &c = clouds[(int)std::lround(p.t[i] * 4.0f)];
        c.xyz.insert(c.xyz.end(), {p.x[i], p.y[i], p.z[i]});
        c.gidx.push_back((uint32_t)i);
    }
    t = now_ms();
    std::vector<NfTree *> trees;
    for (int s = 0; s < kSlices; s++)
        trees.push_back(new NfTree(3, clouds[s], nanoflann::KDTreeSingleIndexAdaptorParams(10)));
    double nf_build_ms = now_ms() - t;
    uint32_t nidx[kK];
    float nd2[kK];
    t = now_ms();
    for (const Query &q : qs) {
        size_t m = trees[q.slice]->knnSearch(q.q, kK, nidx, nd2);
        *sink += nd2[m - 1];
    }
    double nf_qps = kQueries / ((now_ms() - t) * 1e-3);

    // Cylinders as the renderer asks for them (kdtree_cylinder_count at t0 = t1 = the slice's
    // time), on the same segments; each count is kept, and every one must equal nanoflann's.
    // nanoflann's sphere holds ~100 times the cylinder's points, so at 1M points a prefix of the
    // queries keeps its run to seconds; both trees answer that same prefix.
    CylRow cr{};
    size_t nc = std::min(kQueries, (size_t)(2e10 / (double)n));
    cr.n = n, cr.nc = nc, cr.nb = std::min(nb, nc);
    std::vector<uint32_t> ccount(nc), nccount(nc);
    t = now_ms();
    for (size_t i = 0; i < nc; i++) {
        float ts = slice_t(qs[i].slice);
        ccount[i] = (uint32_t)kdtree_cylinder_count(kd, qs[i].a, qs[i].b, kCapsuleR, ts, ts);
    }
    cr.qps = nc / ((now_ms() - t) * 1e-3);
    t = now_ms();
    for (size_t i = 0; i < nc; i++) {
        const Query &q = qs[i];
        nccount[i] = (uint32_t)nf_cylinder_count(*trees[q.slice], clouds[q.slice], q.a, q.b,
                                                 kCapsuleR);
    }
    cr.nf_qps = nc / ((now_ms() - t) * 1e-3);
    for (size_t i = 0; i < nc; i++) {
        cr.hits += ccount[i];
        if (ccount[i] == nccount[i]) continue;
        std::fflush(stdout);
        std::fprintf(stderr, "bench_kdtree: n %zu query %zu: cylinder count %u, nanoflann %u\n", n,
                     i, ccount[i], nccount[i]);
        std::abort();
    }
    cr.hits /= (double)nc;
    t = now_ms();
    for (size_t i = 0; i < cr.nb; i++)
        *sink += (double)brute_cylinder(p, qs[i].a, qs[i].b, kCapsuleR, slice_t(qs[i].slice));
    cr.bqps = cr.nb / ((now_ms() - t) * 1e-3);
    for (size_t i = 0; i < cr.nb; i++)
        cr.bad += brute_cylinder(p, qs[i].a, qs[i].b, kCapsuleR, slice_t(qs[i].slice)) != ccount[i];
    // nanoflann breaks ties arbitrarily, so compare d2 lists, and indices where d2 is unique.
    size_t nf_bad = 0, nsample = std::min<size_t>(kQueries, 20000);
    for (size_t i = 0; i < nsample; i++) {
        const Query &q = qs[i];
        float ts = slice_t(q.slice);
        int mt = kdtree_knn(kd, q.q, ts, ts, kK, idx, d2);
        size_t m = trees[q.slice]->knnSearch(q.q, kK, nidx, nd2);
        bool ok = (size_t)mt == m && std::memcmp(d2, nd2, m * sizeof *d2) == 0;
        for (size_t j = 0; ok && j < m; j++) {
            bool tied = (j > 0 && d2[j] == d2[j - 1]) || (j + 1 < m && d2[j] == d2[j + 1]);
            ok = tied || idx[j] == clouds[q.slice].gidx[nidx[j]];
        }
        nf_bad += !ok;
    }
    for (NfTree *tr : trees) delete tr;
    kdtree_free(kd);

    std::printf("%8zu %9.1f %10.3f %10.3f %9.3f %9.3f %6.1f %9.1f %10.3f %6zu/%zu %6zu/%zu\n",
                n, build_ms, knn_qps * 1e-6, cap_qps * 1e-6, bknn_qps * 1e-6,
                bcap_qps * 1e-6, (double)hits / kQueries, nf_build_ms, nf_qps * 1e-6, bad,
                nb, nf_bad, nsample);
    std::fflush(stdout);
    return cr;
}

} // namespace

int main(int argc, char **argv)
{
    bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
    std::printf("clustered points, %d time slices; %zu queries per row; kNN k=%d within one "
                "slice;\ncapsule len %.2f r %.3f over all slices; rates in M queries/s; brute "
                "force on a prefix (bad = disagreements)\n",
                kSlices, kQueries, kK, kCapsuleLen, kCapsuleR);
    std::printf("%8s %9s %10s %10s %9s %9s %6s %9s %10s %13s %13s\n", "n", "build_ms",
                "knn_Mq/s", "caps_Mq/s", "bf_knn", "bf_caps", "hits", "nf_build", "nf_knn",
                "bad_vs_bf", "bad_vs_nf");
    double sink = 0;
    const size_t ns[] = {1000, 10000, 100000, 1000000};
    std::vector<CylRow> cyl;
    for (size_t n : ns) {
        if (quick && n > 100000) break;
        cyl.push_back(run(n, &sink));
    }
    std::printf("\ncylinders (the renderer's eq. 3 query) len %.2f r %.3f within one slice, on the "
                "same segments\n(the first `queries` of them); nanoflann: radius search on the "
                "slice's tree over the enclosing\nsphere plus the same exact test, equal counts "
                "on every query (checked); cyl/nf = our rate / nanoflann's\n",
                kCapsuleLen, kCapsuleR);
    std::printf("%8s %8s %10s %9s %10s %7s %6s %13s\n", "n", "queries", "cyl_Mq/s", "bf_cyl",
                "nf_cyl", "cyl/nf", "hits", "bad_vs_bf");
    for (const CylRow &c : cyl)
        std::printf("%8zu %8zu %10.4f %9.4f %10.4f %7.2f %6.1f %6zu/%zu\n", c.n, c.nc,
                    c.qps * 1e-6, c.bqps * 1e-6, c.nf_qps * 1e-6, c.qps / c.nf_qps, c.hits,
                    c.bad, c.nb);
    std::printf("(checksum %g)\n", sink);
    return 0;
}
