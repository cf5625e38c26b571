// bench_kdtree.cpp: prints build time and kNN, capsule and cylinder query rates of the 4D
// particle map (worker/kdtree.c) against brute force and against nanoflann with one 3D tree per
// time slice (the obvious index for a discrete history), on clustered particles in 5 time
// slices. Every rate is the best of kReps runs in thread CPU time, ours and nanoflann's runs
// interleaved, so that the ratios survive a shared machine.
// Usage: bench_kdtree [--quick] [--knn]   (--knn: the kNN table only)
#include <algorithm>
#include <ctime>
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
constexpr int kReps = 5;
constexpr int kMarchSteps = 32; // march points per ray, as a ray crosses a neighbourhood 16 times
constexpr float kCapsuleLen = 0.5f; // a ray crossing a good part of the unit-sized cloud
constexpr float kCapsuleR = 0.02f;

double cpu_ms()
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

// The best of kReps runs of each function in CPU ms, alternating which one goes first.
template <class F, class G> void best_of(F f, G g, double *bf, double *bg)
{
    *bf = *bg = 1e300;
    for (int r = 0; r < kReps; r++) {
        for (int w = 0; w < 2; w++) {
            double t = cpu_ms();
            ((r + w) % 2 == 0) ? f() : g();
            t = cpu_ms() - t;
            double *b = ((r + w) % 2 == 0) ? bf : bg;
            *b = std::min(*b, t);
        }
    }
}

template <class F> double best_of1(F f)
{
    double b = 1e300;
    for (int r = 0; r < kReps; r++) {
        double t = cpu_ms();
        f();
        b = std::min(b, cpu_ms() - t);
    }
    return b;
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

// Renderer-like marches: kMarchSteps points P + i h d in one slice along a ray whose middle
// passes near a particle, h half the median k-th neighbour distance (the default scene's march
// step is about 0.45 of its k-th neighbour distance), so that consecutive queries share most
// of their neighbours, as at the renderer's march points.
std::vector<Query> make_march(const Points &p, size_t nrays, float h)
{
    std::vector<Query> qs(nrays * kMarchSteps);
    rng_t r;
    rng_init(&r, 44, p.x.size(), 0, 0);
    for (size_t i = 0; i < nrays; i++) {
        size_t j = (size_t)(rng_u64(&r) % p.x.size());
        float c[3] = {p.x[j] + 0.02f * gauss(&r), p.y[j] + 0.02f * gauss(&r),
                      p.z[j] + 0.02f * gauss(&r)};
        int slice = (int)(rng_u64(&r) % kSlices);
        float d[3] = {gauss(&r), gauss(&r), gauss(&r)};
        float dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + 1e-12f;
        for (int s = 0; s < kMarchSteps; s++) {
            Query &q = qs[i * kMarchSteps + (size_t)s];
            float u = h * (float)(s - kMarchSteps / 2);
            for (int a = 0; a < 3; a++) q.q[a] = c[a] + u * d[a] / dl;
            q.slice = slice;
        }
    }
    return qs;
}

struct Clouds {
    SliceCloud c[kSlices];
    std::vector<NfTree *> trees;
    ~Clouds()
    {
        for (NfTree *tr : trees) delete tr;
    }
};

void nf_build(const Points &p, Clouds *cl)
{
    for (NfTree *tr : cl->trees) delete tr;
    cl->trees.clear();
    for (int s = 0; s < kSlices; s++)
        cl->trees.push_back(new NfTree(3, cl->c[s], nanoflann::KDTreeSingleIndexAdaptorParams(10)));
    (void)p;
}

// Our kNN over a query list, cold (each query on its own) or warm (kdtree_knn_warm, restarted
// at each ray's first point); the k-th d2 of each query is summed into *sink.
void our_knn(const kdtree_t *kd, const std::vector<Query> &qs, bool warm, double *sink)
{
    uint32_t idx[kK];
    float d2[kK];
    double s = 0;
    kdtree_warm_t w;
    for (size_t i = 0; i < qs.size(); i++) {
        float ts = slice_t(qs[i].slice);
        int m;
        if (warm) {
            if (i % kMarchSteps == 0) kdtree_warm_reset(&w);
            m = kdtree_knn_warm(kd, &w, qs[i].q, ts, ts, kK, idx, d2);
        } else {
            m = kdtree_knn(kd, qs[i].q, ts, ts, kK, idx, d2);
        }
        s += d2[m - 1];
    }
    *sink += s;
}

void nf_knn(const Clouds &cl, const std::vector<Query> &qs, double *sink)
{
    uint32_t idx[kK];
    float d2[kK];
    double s = 0;
    for (const Query &q : qs) {
        size_t m = cl.trees[q.slice]->knnSearch(q.q, kK, idx, d2);
        s += d2[m - 1];
    }
    *sink += s;
}

// Queries whose kNN differs from nanoflann's (which breaks ties arbitrarily, so d2 lists are
// compared, and indices where d2 is unique), among the first nmax of qs.
size_t nf_disagree(const kdtree_t *kd, const Clouds &cl, const std::vector<Query> &qs, size_t nmax)
{
    uint32_t idx[kK], nidx[kK];
    float d2[kK], nd2[kK];
    size_t bad = 0;
    for (size_t i = 0; i < std::min(nmax, qs.size()); i++) {
        const Query &q = qs[i];
        float ts = slice_t(q.slice);
        int mt = kdtree_knn(kd, q.q, ts, ts, kK, idx, d2);
        size_t m = cl.trees[q.slice]->knnSearch(q.q, kK, nidx, nd2);
        bool ok = (size_t)mt == m && std::memcmp(d2, nd2, m * sizeof *d2) == 0;
        for (size_t j = 0; ok && j < m; j++) {
            bool tied = (j > 0 && d2[j] == d2[j - 1]) || (j + 1 < m && d2[j] == d2[j + 1]);
            ok = tied || idx[j] == cl.c[q.slice].gidx[nidx[j]];
        }
        bad += !ok;
    }
    return bad;
}

struct KnnRow {
    size_t n;
    double build, nf_build, knn, nf_knn, march, warm, nf_march; // ms, ms, then M queries/s
    size_t bad_bf, nb, bad_nf, nnf, bad_warm;
};

// The kNN table's row: builds, random queries and marches, ours against nanoflann's.
KnnRow knn_row(size_t n0, double *sink)
{
    Points p = make_points(n0);
    size_t n = p.x.size();
    KnnRow row{};
    row.n = n;
    std::vector<Query> qs = make_queries(p, kQueries);
    Clouds cl;
    for (size_t i = 0; i < n; i++) {
        SliceCloud &c = cl.c[(int)std::lround(p.t[i] * 4.0f)];
        c.xyz.insert(c.xyz.end(), {p.x[i], p.y[i], p.z[i]});
        c.gidx.push_back((uint32_t)i);
    }
    kdtree_t *kd = nullptr;
    best_of(
        [&] {
            kdtree_free(kd);
            kd = kdtree_new(p.x.data(), p.y.data(), p.z.data(), p.t.data(), n);
        },
        [&] { nf_build(p, &cl); }, &row.build, &row.nf_build);

    double ms, nf_ms;
    best_of([&] { our_knn(kd, qs, false, sink); }, [&] { nf_knn(cl, qs, sink); }, &ms, &nf_ms);
    row.knn = qs.size() / ms * 1e-3, row.nf_knn = qs.size() / nf_ms * 1e-3;

    // The march step: half the median k-th neighbour distance of the random queries.
    std::vector<float> rk;
    uint32_t idx[kK], bidx[kK];
    float d2[kK], bd2[kK];
    for (size_t i = 0; i < 20000; i++) {
        float ts = slice_t(qs[i].slice);
        int m = kdtree_knn(kd, qs[i].q, ts, ts, kK, idx, d2);
        rk.push_back(std::sqrt(d2[m - 1]));
    }
    std::nth_element(rk.begin(), rk.begin() + (long)rk.size() / 2, rk.end());
    std::vector<Query> mq = make_march(p, kQueries / kMarchSteps, 0.5f * rk[rk.size() / 2]);
    double warm_ms;
    best_of([&] { our_knn(kd, mq, false, sink); }, [&] { nf_knn(cl, mq, sink); }, &ms, &nf_ms);
    warm_ms = best_of1([&] { our_knn(kd, mq, true, sink); });
    row.march = mq.size() / ms * 1e-3, row.nf_march = mq.size() / nf_ms * 1e-3;
    row.warm = mq.size() / warm_ms * 1e-3;

    // Exactness: brute force on a prefix of both query sets (indices and d2 bit for bit), the
    // warm march against the cold one on every query, nanoflann on a sample.
    row.nb = std::min(kQueries, std::max<size_t>(50, (size_t)(1.5e7 / (double)n)));
    for (size_t i = 0; i < row.nb; i++) {
        for (const Query *q : {&qs[i], &mq[i]}) {
            float ts = slice_t(q->slice);
            int mb = brute_knn(p, q->q, ts, ts, kK, bidx, bd2);
            int mt = kdtree_knn(kd, q->q, ts, ts, kK, idx, d2);
            row.bad_bf += mb != mt || std::memcmp(bidx, idx, sizeof idx) ||
                          std::memcmp(bd2, d2, sizeof d2);
        }
    }
    row.nb *= 2;
    kdtree_warm_t w;
    for (size_t i = 0; i < mq.size(); i++) {
        float ts = slice_t(mq[i].slice);
        if (i % kMarchSteps == 0) kdtree_warm_reset(&w);
        int mw = kdtree_knn_warm(kd, &w, mq[i].q, ts, ts, kK, bidx, bd2);
        int mt = kdtree_knn(kd, mq[i].q, ts, ts, kK, idx, d2);
        row.bad_warm += mw != mt || std::memcmp(bidx, idx, sizeof idx) ||
                        std::memcmp(bd2, d2, sizeof d2);
    }
    row.nnf = 20000;
    row.bad_nf = nf_disagree(kd, cl, qs, row.nnf / 2) + nf_disagree(kd, cl, mq, row.nnf / 2);
    kdtree_free(kd);
    std::printf("%8zu %8.2f %8.2f %6.2f %8.3f %8.3f %6.2f %8.3f %8.3f %8.3f %6.2f %6.2f "
                "%5zu/%zu %zu/%zu %zu/%zu\n",
                row.n, row.build, row.nf_build, row.nf_build / row.build, row.knn, row.nf_knn,
                row.knn / row.nf_knn, row.march, row.warm, row.nf_march, row.march / row.nf_march,
                row.warm / row.nf_march, row.bad_bf, row.nb, row.bad_warm, mq.size(), row.bad_nf,
                row.nnf);
    std::fflush(stdout);
    return row;
}

// The range table's row: capsules over all slices, and eq. 3's cylinders inside
// one slice (kdtree_cylinder_count at t0 = t1 = the slice's time) against nanoflann, on the
// same segments. nanoflann's sphere holds ~100 times the cylinder's points, so large n use a
// prefix of the queries; both trees answer that same prefix, and every count must be equal.
void range_row(size_t n0, double *sink)
{
    Points p = make_points(n0);
    size_t n = p.x.size();
    std::vector<Query> qs = make_queries(p, kQueries);
    qs.resize(std::min(kQueries, (size_t)(2e9 / (double)n)));
    size_t nq = qs.size();
    kdtree_t *kd = kdtree_new(p.x.data(), p.y.data(), p.z.data(), p.t.data(), n);
    Clouds cl;
    for (size_t i = 0; i < n; i++) {
        SliceCloud &c = cl.c[(int)std::lround(p.t[i] * 4.0f)];
        c.xyz.insert(c.xyz.end(), {p.x[i], p.y[i], p.z[i]});
        c.gidx.push_back((uint32_t)i);
    }
    nf_build(p, &cl);

    double hits = 0, cyl_hits = 0;
    double cap_ms = best_of1([&] {
        hits = 0;
        for (const Query &q : qs) hits += (double)kdtree_capsule_count(kd, q.a, q.b, kCapsuleR, 0.0f, 1.0f);
    });
    std::vector<uint32_t> ccount(nq), nccount(nq);
    double cyl_ms, nf_ms;
    best_of(
        [&] {
            for (size_t i = 0; i < nq; i++) {
                float ts = slice_t(qs[i].slice);
                ccount[i] = (uint32_t)kdtree_cylinder_count(kd, qs[i].a, qs[i].b, kCapsuleR, ts, ts);
            }
        },
        [&] {
            for (size_t i = 0; i < nq; i++) {
                const Query &q = qs[i];
                nccount[i] = (uint32_t)nf_cylinder_count(*cl.trees[q.slice], cl.c[q.slice], q.a, q.b, kCapsuleR);
            }
        },
        &cyl_ms, &nf_ms);
    for (size_t i = 0; i < nq; i++) {
        cyl_hits += ccount[i];
        if (ccount[i] == nccount[i]) continue;
        std::fflush(stdout);
        std::fprintf(stderr, "bench_kdtree: n %zu query %zu: cylinder count %u, nanoflann %u\n", n,
                     i, ccount[i], nccount[i]);
        std::abort();
    }
    // Brute force once on a prefix sized to a fixed amount of work, checked against the tree.
    size_t nb = std::min(nq, std::max<size_t>(50, (size_t)(1.5e7 / (double)n))), bad = 0;
    double t = cpu_ms();
    for (size_t i = 0; i < nb; i++) *sink += (double)brute_capsule(p, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f);
    double bcap_ms = cpu_ms() - t;
    t = cpu_ms();
    for (size_t i = 0; i < nb; i++)
        *sink += (double)brute_cylinder(p, qs[i].a, qs[i].b, kCapsuleR, slice_t(qs[i].slice));
    double bcyl_ms = cpu_ms() - t;
    for (size_t i = 0; i < nb; i++) {
        bad += brute_capsule(p, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f) !=
               kdtree_capsule_count(kd, qs[i].a, qs[i].b, kCapsuleR, 0.0f, 1.0f);
        bad += brute_cylinder(p, qs[i].a, qs[i].b, kCapsuleR, slice_t(qs[i].slice)) != ccount[i];
    }
    kdtree_free(kd);
    std::printf("%8zu %8zu %10.4f %9.4f %7.1f %10.4f %9.4f %10.4f %7.2f %6.1f %6zu/%zu\n", n, nq,
                nq / cap_ms * 1e-3, nb / bcap_ms * 1e-3, hits / (double)nq, nq / cyl_ms * 1e-3,
                nb / bcyl_ms * 1e-3, nq / nf_ms * 1e-3, nf_ms / cyl_ms, cyl_hits / (double)nq,
                bad, 2 * nb);
    std::fflush(stdout);
}

} // namespace

int main(int argc, char **argv)
{
    bool quick = false, knn_only = false;
    for (int i = 1; i < argc; i++) {
        if (std::strcmp(argv[i], "--quick") == 0) {
            quick = true;
        } else if (std::strcmp(argv[i], "--knn") == 0) {
            knn_only = true;
        } else {
            std::fprintf(stderr, "usage: bench_kdtree [--quick] [--knn]\n");
            return 2;
        }
    }
    const size_t ns[] = {1000, 10000, 100000, 1000000};
    double sink = 0;
    std::printf("kNN, k=%d within one of %d time slices of clustered points; best of %d runs in CPU "
                "time, interleaved with nanoflann's\n(one 3D tree per slice, leaf size 10); build in "
                "ms; rates in M queries/s; x/nf = nanoflann's build time / ours, or our rate / "
                "nanoflann's;\n%zu random queries; %zu marches of %d points (step = half the median "
                "k-th neighbour distance): cold = kdtree_knn,\nwarm = kdtree_knn_warm; bad = "
                "disagreements with brute force (random and march prefixes), warm with cold, and "
                "nanoflann\n",
                kK, kSlices, kReps, kQueries, kQueries / kMarchSteps, kMarchSteps);
    std::printf("%8s %8s %8s %6s %8s %8s %6s %8s %8s %8s %6s %6s %9s %9s %9s\n", "n", "build",
                "nf_build", "x/nf", "knn", "nf_knn", "x/nf", "march", "warm", "nf_march", "cold/nf",
                "warm/nf", "bad_bf", "bad_warm", "bad_nf");
    for (size_t n : ns) {
        if (quick && n > 100000) break;
        knn_row(n, &sink);
    }
    if (!knn_only) {
        std::printf("\nranges, segments of length %.2f, r %.3f through the random queries' points: "
                    "capsules (kdtree_capsule_count) over all\nslices, and eq. 3's "
                    "cylinders (kdtree_cylinder_count) inside one slice; nanoflann: radius search "
                    "on the\nslice's tree over the sphere enclosing the cylinder plus the same "
                    "exact test (equal counts checked on every query);\ncyl/nf = our cylinder rate / "
                    "nanoflann's; brute force once on a prefix; M queries/s, best of %d for ours and "
                    "nanoflann's\n",
                    kCapsuleLen, kCapsuleR, kReps);
        std::printf("%8s %8s %10s %9s %7s %10s %9s %10s %7s %6s %13s\n", "n", "queries",
                    "caps", "bf_caps", "hits", "cyl", "bf_cyl", "nf_cyl", "cyl/nf", "hits",
                    "bad_vs_bf");
        for (size_t n : ns) {
            if (quick && n > 100000) break;
            range_row(n, &sink);
        }
    }
    std::printf("(checksum %g)\n", sink);
    return 0;
}
