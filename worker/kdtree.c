/* kdtree.c: the 4D particle map (the paper's section 3): a median-split kd-tree over
 * (x, y, z, t) held in flat structure-of-arrays storage, with time-restricted kNN and capsule
 * queries that allocate nothing. */
#include "worker/kdtree.h"
#include "common/xalloc.h"
#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* At most this many points per leaf: a leaf scan is a tight loop over contiguous floats, so
 * small leaves buy little more pruning than they cost in node visits. */
#define KD_LEAF 12
/* Every split keeps at least a quarter of its range on each side, so the depth is below
 * log_{4/3}(2^32) = 78 and a depth-first traversal never holds more than depth + 1 pending
 * nodes. */
#define KD_STACK 128

typedef struct {
    float lo[4], hi[4]; /* bounding box over x, y, z, t */
    uint32_t begin, end; /* points [begin, end) in tree order */
    uint32_t right; /* right child; the left child is the next node (preorder); 0 in a leaf */
} s_node;

struct kdtree {
    size_t n;
    float *x, *y, *z, *t; /* coordinates in tree order */
    uint32_t *idx; /* original index of each tree-order point */
    s_node *nodes;
    uint32_t nnodes;
};

static void s_swap(kdtree_t *kd, size_t i, size_t j)
{
    float f;
    uint32_t u;
    f = kd->x[i], kd->x[i] = kd->x[j], kd->x[j] = f;
    f = kd->y[i], kd->y[i] = kd->y[j], kd->y[j] = f;
    f = kd->z[i], kd->z[i] = kd->z[j], kd->z[j] = f;
    f = kd->t[i], kd->t[i] = kd->t[j], kd->t[j] = f;
    u = kd->idx[i], kd->idx[i] = kd->idx[j], kd->idx[j] = u;
}

/* Hoare/Wirth selection on the key array: afterwards position k holds the element of rank k
 * in [lo, hi], everything before it is <= and everything after it >=. Hoare partitioning
 * splits runs of equal keys evenly, so coincident points cannot make it quadratic. The points
 * are moved physically (all five arrays) so that every pass reads memory sequentially. */
static void s_select(kdtree_t *kd, const float *key, ptrdiff_t lo, ptrdiff_t hi, ptrdiff_t k)
{
    while (hi > lo) {
        float p0 = key[lo], p1 = key[lo + (hi - lo) / 2], p2 = key[hi];
        float piv = p0 < p1 ? (p1 < p2 ? p1 : (p0 < p2 ? p2 : p0))
                            : (p0 < p2 ? p0 : (p1 < p2 ? p2 : p1));
        ptrdiff_t i = lo, j = hi;
        while (i <= j) {
            while (key[i] < piv) i++;
            while (key[j] > piv) j--;
            if (i <= j) {
                s_swap(kd, (size_t)i, (size_t)j);
                i++;
                j--;
            }
        }
        if (k <= j)
            hi = j;
        else if (k >= i)
            lo = i;
        else
            return;
    }
}

/* Partitions [begin, end) at the median on key and returns the split position. When the
 * median sits in a run of equal keys, the split moves to the nearer end of the run if that
 * leaves at least a quarter on each side: discrete time slices (and lattice coordinates) then
 * never straddle two children, so a one-slice query does not scan other slices' points. */
static uint32_t s_split(kdtree_t *kd, const float *key, uint32_t begin, uint32_t end)
{
    uint32_t n = end - begin, mid = begin + n / 2;
    s_select(kd, key, begin, (ptrdiff_t)end - 1, mid);
    float v = key[mid];
    uint32_t lo = mid, hi = mid + 1;
    for (uint32_t i = mid; i-- > begin;)
        if (key[i] == v) s_swap(kd, i, --lo);
    for (uint32_t i = mid + 1; i < end; i++)
        if (key[i] == v) s_swap(kd, i, hi++);
    uint32_t qlo = begin + n / 4, qhi = end - n / 4;
    int lo_ok = lo > begin && lo >= qlo, hi_ok = hi < end && hi <= qhi;
    if (lo_ok && (!hi_ok || mid - lo <= hi - mid)) return lo;
    if (hi_ok) return hi;
    return mid;
}

static void s_bound(const kdtree_t *kd, s_node *nd)
{
    const float *c[4] = {kd->x, kd->y, kd->z, kd->t};
    for (int a = 0; a < 4; a++) {
        float lo = c[a][nd->begin], hi = lo;
        for (uint32_t i = nd->begin + 1; i < nd->end; i++) {
            float v = c[a][i];
            lo = v < lo ? v : lo;
            hi = v > hi ? v : hi;
        }
        nd->lo[a] = lo;
        nd->hi[a] = hi;
    }
}

/* Builds the subtree over [begin, end) and returns its node id. Recursion is safe: the
 * depth is bounded as for KD_STACK. */
static uint32_t s_build(kdtree_t *kd, uint32_t begin, uint32_t end, uint32_t cap, float tscale)
{
    uint32_t id = kd->nnodes++;
    assert(id < cap);
    (void)cap;
    s_node *nd = &kd->nodes[id];
    nd->begin = begin;
    nd->end = end;
    nd->right = 0;
    s_bound(kd, nd);
    if (end - begin <= KD_LEAF) return id;
    /* The axis of largest spread, with t measured in tscale units (see kdtree_new). Strict >
     * keeps the lowest axis on ties, so with a single time step t (spread 0) is never chosen
     * and history = 1 pays nothing for the fourth axis. */
    int axis = 0;
    float best = nd->hi[0] - nd->lo[0];
    for (int a = 1; a < 4; a++) {
        float sp = (nd->hi[a] - nd->lo[a]) * (a == 3 ? tscale : 1.0f);
        if (sp > best) best = sp, axis = a;
    }
    const float *key[4] = {kd->x, kd->y, kd->z, kd->t};
    uint32_t mid = s_split(kd, key[axis], begin, end);
    s_build(kd, begin, mid, cap, tscale);
    uint32_t r = s_build(kd, mid, end, cap, tscale);
    kd->nodes[id].right = r;
    return id;
}

/* Departure from a plain largest-spread rule: time has its own units, so its spread is
 * rescaled to make the whole history count as KD_TIME_WEIGHT times the cloud's largest spatial
 * extent. Most queries cover one time step, and a leaf mixing m steps scans m times the
 * points it needs; the weight makes the top levels separate the renderer's few discrete steps
 * first, so that one 4D tree behaves like a separate 3D tree per time step (the obvious
 * index for a discrete history) without keeping several trees. */
#define KD_TIME_WEIGHT 8.0f

static float s_time_scale(const float *x, const float *y, const float *z, const float *t,
                          size_t n)
{
    const float *c[4] = {x, y, z, t};
    float ext[4];
    for (int a = 0; a < 4; a++) {
        float lo = c[a][0], hi = lo;
        for (size_t i = 1; i < n; i++) {
            lo = c[a][i] < lo ? c[a][i] : lo;
            hi = c[a][i] > hi ? c[a][i] : hi;
        }
        ext[a] = hi - lo;
    }
    float e = ext[0] > ext[1] ? ext[0] : ext[1];
    e = e > ext[2] ? e : ext[2];
    if (!(ext[3] > 0.0f) || !(e > 0.0f)) return 1.0f;
    return KD_TIME_WEIGHT * e / ext[3];
}

kdtree_t *kdtree_new(const float *x, const float *y, const float *z, const float *t, size_t n)
{
    if (n > UINT32_MAX) return NULL;
    kdtree_t *kd = xcalloc(1, sizeof *kd);
    kd->n = n;
    if (n == 0) return kd;
    kd->x = xmalloc(n * sizeof *kd->x);
    kd->y = xmalloc(n * sizeof *kd->y);
    kd->z = xmalloc(n * sizeof *kd->z);
    kd->t = xmalloc(n * sizeof *kd->t);
    kd->idx = xmalloc(n * sizeof *kd->idx);
    memcpy(kd->x, x, n * sizeof *x);
    memcpy(kd->y, y, n * sizeof *y);
    memcpy(kd->z, z, n * sizeof *z);
    memcpy(kd->t, t, n * sizeof *t);
    for (size_t i = 0; i < n; i++) kd->idx[i] = (uint32_t)i;
    /* Every split of more than KD_LEAF points leaves at least a quarter, (KD_LEAF + 1) / 4, on
     * each side, which bounds the leaf count and so the node count (2 * leaves - 1). */
    size_t cap = n <= KD_LEAF ? 1 : 2 * (n / ((KD_LEAF + 1) / 4)) + 1;
    kd->nodes = xmalloc(cap * sizeof *kd->nodes);
    s_build(kd, 0, (uint32_t)n, (uint32_t)cap, s_time_scale(x, y, z, t, n));
    kd->nodes = xrealloc(kd->nodes, kd->nnodes * sizeof *kd->nodes);
    return kd;
}

void kdtree_free(kdtree_t *kd)
{
    if (!kd) return;
    free(kd->x);
    free(kd->y);
    free(kd->z);
    free(kd->t);
    free(kd->idx);
    free(kd->nodes);
    free(kd);
}

size_t kdtree_size(const kdtree_t *kd) { return kd ? kd->n : 0; }

void kdtree_segment_setup(const float a[3], const float b[3], float dir[3], float *len)
{
    float d0 = b[0] - a[0], d1 = b[1] - a[1], d2 = b[2] - a[2];
    float l = sqrtf(d0 * d0 + d1 * d1 + d2 * d2);
    if (l > 0.0f) {
        dir[0] = d0 / l, dir[1] = d1 / l, dir[2] = d2 / l;
    } else {
        dir[0] = 1.0f, dir[1] = 0.0f, dir[2] = 0.0f;
    }
    *len = l;
}

static inline int s_time_misses(const s_node *nd, float t0, float t1)
{
    return nd->hi[3] < t0 || nd->lo[3] > t1;
}

/* Squared distance from p to the node's spatial box, summed in the same order as kdtree_dist2.
 * Float subtraction and addition round monotonically, so this never exceeds the computed
 * d2 of any point inside the box, which makes pruning on it exact. */
static inline float s_box_dist2(const s_node *nd, const float p[3])
{
    float s = 0.0f;
    for (int a = 0; a < 3; a++) {
        float v = p[a] < nd->lo[a] ? nd->lo[a] - p[a] : (p[a] > nd->hi[a] ? p[a] - nd->hi[a] : 0.0f);
        s += v * v;
    }
    return s;
}

/* Order on (d2, index), the result order of kdtree_knn. */
static inline int s_less(float da, uint32_t ia, float db, uint32_t ib)
{
    return da < db || (da == db && ia < ib);
}

/* Max-heap on (d2, index) kept in the caller's output arrays. */
static void s_sift_down(float *d, uint32_t *id, int cnt, int i)
{
    for (;;) {
        int m = 2 * i + 1;
        if (m >= cnt) return;
        if (m + 1 < cnt && s_less(d[m], id[m], d[m + 1], id[m + 1])) m++;
        if (!s_less(d[i], id[i], d[m], id[m])) return;
        float fd = d[i];
        d[i] = d[m], d[m] = fd;
        uint32_t u = id[i];
        id[i] = id[m], id[m] = u;
        i = m;
    }
}

static void s_sift_up(float *d, uint32_t *id, int i)
{
    while (i > 0) {
        int p = (i - 1) / 2;
        if (!s_less(d[p], id[p], d[i], id[i])) return;
        float fd = d[i];
        d[i] = d[p], d[p] = fd;
        uint32_t u = id[i];
        id[i] = id[p], id[p] = u;
        i = p;
    }
}

int kdtree_knn(const kdtree_t *kd, const float p[3], float t0, float t1, int k,
               uint32_t *out_idx, float *out_d2)
{
    if (!kd || kd->nnodes == 0 || k <= 0 || !(t0 <= t1)) return 0;
    struct {
        uint32_t node;
        float d2;
    } stack[KD_STACK];
    const s_node *nodes = kd->nodes;
    int sp = 0, cnt = 0;
    if (s_time_misses(&nodes[0], t0, t1)) return 0;
    stack[sp].node = 0;
    stack[sp++].d2 = s_box_dist2(&nodes[0], p);
    while (sp > 0) {
        sp--;
        /* Only strictly farther boxes are pruned: a box at exactly the worst d2 may still hold
         * a tie with a smaller index, which ranks ahead of the current worst. */
        if (cnt == k && stack[sp].d2 > out_d2[0]) continue;
        uint32_t ni = stack[sp].node;
        const s_node *nd = &nodes[ni];
        if (nd->right == 0) {
            for (uint32_t i = nd->begin; i < nd->end; i++) {
                float ti = kd->t[i];
                if (ti < t0 || ti > t1) continue;
                float d = kdtree_dist2(p, kd->x[i], kd->y[i], kd->z[i]);
                uint32_t id = kd->idx[i];
                if (cnt < k) {
                    out_d2[cnt] = d;
                    out_idx[cnt] = id;
                    s_sift_up(out_d2, out_idx, cnt++);
                } else if (s_less(d, id, out_d2[0], out_idx[0])) {
                    out_d2[0] = d;
                    out_idx[0] = id;
                    s_sift_down(out_d2, out_idx, cnt, 0);
                }
            }
            continue;
        }
        uint32_t c[2] = {ni + 1, nd->right};
        float cd[2];
        int live[2];
        for (int j = 0; j < 2; j++) {
            live[j] = !s_time_misses(&nodes[c[j]], t0, t1);
            cd[j] = live[j] ? s_box_dist2(&nodes[c[j]], p) : 0.0f;
            if (live[j] && cnt == k && cd[j] > out_d2[0]) live[j] = 0;
        }
        /* Push the far child first so the near one is searched first and tightens the bound. */
        int near = cd[1] < cd[0];
        for (int j = 0; j < 2; j++) {
            int w = j == 0 ? !near : near;
            if (!live[w]) continue;
            assert(sp < KD_STACK);
            stack[sp].node = c[w];
            stack[sp++].d2 = cd[w];
        }
    }
    for (int m = cnt - 1; m > 0; m--) {
        float fd = out_d2[0];
        out_d2[0] = out_d2[m], out_d2[m] = fd;
        uint32_t u = out_idx[0];
        out_idx[0] = out_idx[m], out_idx[m] = u;
        s_sift_down(out_d2, out_idx, m, 0);
    }
    return cnt;
}

/* Whether all 8 spatial corners of the box lie within sqrt(rin2) of the segment (and, for a
 * cylinder, project inside [sin, len - sin]); capsule and cylinder are convex, so then the
 * whole box does. */
static int s_corners_inside(const s_node *nd, const float a[3], const float dir[3], float len,
                            float rin2, int cylinder, float sin)
{
    for (int c = 0; c < 8; c++) {
        float q[3] = {(c & 1) ? nd->hi[0] : nd->lo[0], (c & 2) ? nd->hi[1] : nd->lo[1],
                      (c & 4) ? nd->hi[2] : nd->lo[2]};
        float s;
        if (kdtree_seg_dist2(q, a, dir, len, &s) > rin2) return 0;
        if (cylinder && (s < sin || s > len - sin)) return 0;
    }
    return 1;
}

/* The one capsule traversal behind count and list. With out == NULL it counts, and may then
 * accept whole subtrees; with out it must visit every hit to report s and d2.
 * Node tests are geometric and so carry a slack: the per-point test is kdtree_seg_dist2 in
 * float, and a point whose exact distance is just over r may still pass it. Pruning uses
 * r + slack and acceptance r - slack, where slack is far above the few-ulp float error of
 * both the node test and the point test (errors scale with the coordinates' magnitude and the
 * segment's length). */
static size_t s_capsule(const kdtree_t *kd, const float a[3], const float b[3], float r,
                        float t0, float t1, int cylinder, kdtree_hit_t *out, size_t cap)
{
    if (!kd || kd->nnodes == 0 || !(t0 <= t1) || !(r >= 0.0f)) return 0;
    float dir[3], len;
    kdtree_segment_setup(a, b, dir, &len);
    float r2 = r * r;
    float mag = 0.0f;
    for (int i = 0; i < 3; i++) {
        float fa = fabsf(a[i]), fb = fabsf(b[i]);
        mag = fa > mag ? fa : mag;
        mag = fb > mag ? fb : mag;
    }
    float slack = 1e-6f * mag + 1e-5f * (len + r);
    float rout = r + slack, rin = r - slack;
    float rin2 = rin > 0.0f ? rin * rin : -1.0f;
    float blo[3], bhi[3];
    for (int i = 0; i < 3; i++) {
        blo[i] = (a[i] < b[i] ? a[i] : b[i]) - rout;
        bhi[i] = (a[i] > b[i] ? a[i] : b[i]) + rout;
    }
    const s_node *nodes = kd->nodes;
    uint32_t stack[KD_STACK];
    int sp = 0;
    size_t total = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        uint32_t ni = stack[--sp];
        const s_node *nd = &nodes[ni];
        if (s_time_misses(nd, t0, t1)) continue;
        if (nd->lo[0] > bhi[0] || nd->hi[0] < blo[0] || nd->lo[1] > bhi[1] ||
            nd->hi[1] < blo[1] || nd->lo[2] > bhi[2] || nd->hi[2] < blo[2])
            continue;
        float ctr[3], h2 = 0.0f;
        for (int i = 0; i < 3; i++) {
            float e = 0.5f * (nd->hi[i] - nd->lo[i]);
            ctr[i] = nd->lo[i] + e;
            h2 += e * e;
        }
        float s, dc = sqrtf(kdtree_seg_dist2(ctr, a, dir, len, &s));
        float h = sqrtf(h2);
        if (dc > (rout + h) * (1.0f + 1e-5f)) continue;
        if (!out && dc <= rin && nd->lo[3] >= t0 && nd->hi[3] <= t1 &&
            s_corners_inside(nd, a, dir, len, rin2, cylinder, slack)) {
            total += nd->end - nd->begin;
            continue;
        }
        if (nd->right == 0) {
            for (uint32_t i = nd->begin; i < nd->end; i++) {
                float ti = kd->t[i];
                if (ti < t0 || ti > t1) continue;
                float q[3] = {kd->x[i], kd->y[i], kd->z[i]};
                float d2 = kdtree_seg_dist2(q, a, dir, len, &s);
                if (d2 <= r2 && (!cylinder || (s >= 0.0f && s <= len))) {
                    if (total < cap) {
                        out[total].idx = kd->idx[i];
                        out[total].s = s;
                        out[total].d2 = d2;
                    }
                    total++;
                }
            }
            continue;
        }
        assert(sp + 2 <= KD_STACK);
        stack[sp++] = nd->right;
        stack[sp++] = ni + 1;
    }
    return total;
}

size_t kdtree_cylinder_count(const kdtree_t *kd, const float a[3], const float b[3], float r,
                             float t0, float t1)
{
    return s_capsule(kd, a, b, r, t0, t1, 1, NULL, 0);
}

size_t kdtree_capsule_count(const kdtree_t *kd, const float a[3], const float b[3], float r,
                            float t0, float t1)
{
    return s_capsule(kd, a, b, r, t0, t1, 0, NULL, 0);
}

size_t kdtree_capsule_list(const kdtree_t *kd, const float a[3], const float b[3], float r,
                           float t0, float t1, kdtree_hit_t *out, size_t cap)
{
    return s_capsule(kd, a, b, r, t0, t1, 0, out, cap);
}
