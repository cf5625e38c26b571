/* kdtree.c: the 4D particle map (the paper's section 3): a kd-tree over (x, y, z, t) split
 * near the median, with leaves of up to 64 points in flat structure-of-arrays storage scanned
 * four at a time, and time-restricted kNN (cold or warm-started) and capsule queries that
 * allocate nothing. */
#include "worker/kdtree.h"
#include "common/xalloc.h"
#include <assert.h>
#include <math.h>
#if defined(__SSE__)
#include <xmmintrin.h>
#endif
#include <stdlib.h>
#include <string.h>

/* At most this many points per leaf: a leaf scan is a tight loop over contiguous floats, so
 * small leaves buy little more pruning than they cost in node visits. */
#ifndef KD_LEAF
#define KD_LEAF 64
#endif
/* Every split keeps at least a quarter of its range on each side, so the depth is below
 * log_{4/3}(2^32) + a few = 80 and a depth-first traversal never holds more than depth + 1
 * pending nodes. */
#define KD_STACK 128

typedef struct {
    float lo[4], hi[4]; /* bounding box over x, y, z, t */
    uint32_t begin, end; /* points [begin, end) in tree order */
    uint32_t right; /* right child; the left child is the next node (preorder); 0 in a leaf */
    float split; /* inner node: keys <= split on the left, >= split on the right */
    int axis;    /* inner node: the axis of split (3 = t) */
} s_node;

struct kdtree {
    size_t n;
    float *x, *y, *z, *t; /* coordinates in tree order */
    uint32_t *idx; /* original index of each tree-order point */
    uint32_t *pos; /* tree position of each original index (idx's inverse) */
    s_node *nodes;
    uint32_t nnodes;
};

/* A point while the tree is built: its four coordinates and original index side by side, so
 * that partitioning moves one 20-byte record per swap instead of touching five arrays. The
 * finished order is scattered into the structure-of-arrays storage the queries read. */
typedef struct {
    float c[4];
    uint32_t idx;
} s_pt;

/* Hoare partition of [lo, hi) by key < v (le = 0) or key <= v (le = 1): returns p with the
 * keys of [lo, p) passing and those of [p, hi) failing. */
static size_t s_partition(s_pt *pt, size_t lo, size_t hi, int axis, float v, int le)
{
    size_t i = lo, j = hi;
    for (;;) {
        while (i < j && (le ? pt[i].c[axis] <= v : pt[i].c[axis] < v)) i++;
        while (i < j && !(le ? pt[j - 1].c[axis] <= v : pt[j - 1].c[axis] < v)) j--;
        if (i >= j) return i;
        s_pt tmp = pt[i];
        pt[i] = pt[j - 1];
        pt[j - 1] = tmp;
        i++;
        j--;
    }
}

/* The median of a fixed sample of [lo, hi) on one axis: evenly spaced positions, so the same
 * input always gives the same pivot and hence the same tree. */
static float s_pivot(const s_pt *pt, size_t lo, size_t hi, int axis)
{
    size_t m = hi - lo;
    int ns = m >= 1024 ? 31 : (m >= 128 ? 15 : (m >= 7 ? 7 : (int)m));
    float s[31];
    for (int i = 0; i < ns; i++) {
        float v = pt[lo + (size_t)(2 * i + 1) * m / (size_t)(2 * ns)].c[axis];
        int j = i;
        while (j > 0 && s[j - 1] > v) {
            s[j] = s[j - 1];
            j--;
        }
        s[j] = v;
    }
    return s[ns / 2];
}

/* Partitions [begin, end) on one axis and returns the split position, which lies in the
 * middle half [begin + n/4, end - n/4]. Instead of selecting the exact median it partitions
 * around sample medians until a partition boundary falls into that window (usually one pass).
 * Every boundary it can return has keys < v on its left and >= v on its right, so a run of
 * equal keys never straddles two children (discrete time slices and lattice coordinates stay
 * whole, and a one-slice query does not scan other slices' points), unless a single run covers
 * the whole window; then the split is its middle. */
static size_t s_split(s_pt *pt, size_t begin, size_t end, int axis, float *split)
{
    size_t n = end - begin, mid = begin + n / 2;
    size_t qlo = begin + n / 4, qhi = end - n / 4;
    size_t lo = begin, hi = end;
    for (;;) {
        float v = s_pivot(pt, lo, hi, axis);
        *split = v;
        size_t p = s_partition(pt, lo, hi, axis, v, 0);
        if (p > qhi) {
            hi = p; /* v is in [p, hi), so the range shrinks */
            continue;
        }
        size_t q = s_partition(pt, p, hi, axis, v, 1); /* [p, q) == v: at least v itself */
        int p_ok = p >= qlo, q_ok = q <= qhi;
        if (p_ok && (!q_ok || mid - p <= q - mid)) return p;
        if (q_ok && q >= qlo) return q;
        if (q < qlo) {
            lo = q;
            continue;
        }
        return mid;
    }
}

static void s_bound(const s_pt *pt, s_node *nd)
{
    float lo[4], hi[4];
    for (int a = 0; a < 4; a++) lo[a] = hi[a] = pt[nd->begin].c[a];
    for (uint32_t i = nd->begin + 1; i < nd->end; i++) {
        for (int a = 0; a < 4; a++) {
            float v = pt[i].c[a];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    memcpy(nd->lo, lo, sizeof lo);
    memcpy(nd->hi, hi, sizeof hi);
}

/* Builds the subtree over [begin, end) and returns its node id. Recursion is safe: the
 * depth is bounded as for KD_STACK. */
static uint32_t s_build(kdtree_t *kd, s_pt *pt, uint32_t begin, uint32_t end, uint32_t cap,
                        float tscale)
{
    uint32_t id = kd->nnodes++;
    assert(id < cap);
    (void)cap;
    s_node *nd = &kd->nodes[id];
    nd->begin = begin;
    nd->end = end;
    nd->right = 0;
    nd->split = 0.0f;
    nd->axis = 0;
    s_bound(pt, nd);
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
    float split;
    uint32_t mid = (uint32_t)s_split(pt, begin, end, axis, &split);
    nd->split = split;
    nd->axis = axis;
    s_build(kd, pt, begin, mid, cap, tscale);
    uint32_t r = s_build(kd, pt, mid, end, cap, tscale);
    kd->nodes[id].right = r;
    return id;
}

/* Departure from a plain largest-spread rule: time has its own units, so its spread is
 * rescaled to make the whole history count as KD_TIME_WEIGHT times the cloud's largest spatial
 * extent. Most queries cover one time step, and a leaf mixing m steps scans m times the
 * points it needs; the weight makes the top levels separate the renderer's few discrete steps
 * first, so that one 4D tree behaves like a separate 3D tree per time step (the obvious
 * index for a discrete history) without keeping several trees. The extents are the root's
 * bounding box. */
#define KD_TIME_WEIGHT 8.0f

static float s_time_scale(const s_node *root)
{
    float ext[4];
    for (int a = 0; a < 4; a++) ext[a] = root->hi[a] - root->lo[a];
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
    s_pt *pt = xmalloc(n * sizeof *pt);
    for (size_t i = 0; i < n; i++) {
        pt[i].c[0] = x[i], pt[i].c[1] = y[i], pt[i].c[2] = z[i], pt[i].c[3] = t[i];
        pt[i].idx = (uint32_t)i;
    }
    /* Every split of more than KD_LEAF points leaves at least a quarter, (KD_LEAF + 1) / 4, on
     * each side, which bounds the leaf count and so the node count (2 * leaves - 1). */
    size_t cap = n <= KD_LEAF ? 1 : 2 * (n / ((KD_LEAF + 1) / 4)) + 1;
    kd->nodes = xmalloc(cap * sizeof *kd->nodes);
    s_node root;
    root.begin = 0;
    root.end = (uint32_t)n;
    s_bound(pt, &root);
    s_build(kd, pt, 0, (uint32_t)n, (uint32_t)cap, s_time_scale(&root));
    kd->nodes = xrealloc(kd->nodes, kd->nnodes * sizeof *kd->nodes);
    /* 3 spare slots at the end for s_leaf_dist2's four-wide reads. */
    kd->x = xcalloc(n + 3, sizeof *kd->x);
    kd->y = xcalloc(n + 3, sizeof *kd->y);
    kd->z = xcalloc(n + 3, sizeof *kd->z);
    kd->t = xcalloc(n + 3, sizeof *kd->t);
    kd->idx = xmalloc(n * sizeof *kd->idx);
    kd->pos = xmalloc(n * sizeof *kd->pos);
    for (size_t i = 0; i < n; i++) {
        kd->x[i] = pt[i].c[0], kd->y[i] = pt[i].c[1], kd->z[i] = pt[i].c[2];
        kd->t[i] = pt[i].c[3], kd->idx[i] = pt[i].idx;
        kd->pos[pt[i].idx] = (uint32_t)i;
    }
    free(pt);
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
    free(kd->pos);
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
        /* At most one of u, w is positive (lo <= hi), and the sign of a float difference is
         * exact, so v is exactly the distance term the branchy form would pick. */
        float u = nd->lo[a] - p[a], w = p[a] - nd->hi[a];
        float v = (u > 0.0f ? u : 0.0f) + (w > 0.0f ? w : 0.0f);
        s += v * v;
    }
    return s;
}

/* The order on (d2, index), the result order of kdtree_knn, as one integer: d2 is a sum of
 * squares, so +0 or positive (or NaN, which never enters a result), and non-negative floats
 * order as their bit patterns. */
static inline uint64_t s_key(float d2, uint32_t idx)
{
    uint32_t u;
    memcpy(&u, &d2, sizeof u);
    return (uint64_t)u << 32 | idx;
}

/* Four floats at once: GCC and Clang map this onto SSE (or NEON), and the arithmetic is the
 * same IEEE single precision as kdtree_dist2's, lane by lane, so the results agree bit for bit. */
typedef float s_v4 __attribute__((vector_size(16)));
typedef int32_t s_i4 __attribute__((vector_size(16)));

static inline s_v4 s_load4(const float *f)
{
    s_v4 v;
    memcpy(&v, f, sizeof v);
    return v;
}

static inline unsigned s_movemask(s_i4 m)
{
#if defined(__SSE__)
    return (unsigned)_mm_movemask_ps((__m128)m);
#else
    return (unsigned)((m[0] & 1) | (m[1] & 2) | (m[2] & 4) | (m[3] & 8));
#endif
}

/* d2 from p to the m <= 64 points from tree position b into dd[0 .. m), four at a time, each
 * summed as in kdtree_dist2; points outside [t0, t1] (checked only if check_t) get NaN, which
 * fails every comparison. Returns the bit mask of the points with d2 <= lim. Reads up to 3
 * points past the leaf: the coordinate arrays carry 3 spare slots, and the mask drops them. */
static inline uint64_t s_leaf_dist2(const kdtree_t *kd, uint32_t b, uint32_t m, const float p[3],
                                    float t0, float t1, int check_t, float lim, float *dd)
{
    s_v4 px = {p[0], p[0], p[0], p[0]}, py = {p[1], p[1], p[1], p[1]};
    s_v4 pz = {p[2], p[2], p[2], p[2]}, vl = {lim, lim, lim, lim};
    s_v4 vt0 = {t0, t0, t0, t0}, vt1 = {t1, t1, t1, t1};
    s_i4 nan = {0x7fc00000, 0x7fc00000, 0x7fc00000, 0x7fc00000};
    uint64_t mask = 0;
    for (uint32_t j = 0; j < m; j += 4) {
        s_v4 d0 = s_load4(kd->x + b + j) - px, d1 = s_load4(kd->y + b + j) - py;
        s_v4 d2 = s_load4(kd->z + b + j) - pz;
        s_v4 d = d0 * d0 + d1 * d1 + d2 * d2;
        if (check_t) {
            s_v4 t = s_load4(kd->t + b + j);
            s_i4 in = (t >= vt0) & (t <= vt1), di;
            memcpy(&di, &d, sizeof di);
            di = (di & in) | (nan & ~in);
            memcpy(&d, &di, sizeof d);
        }
        memcpy(dd + j, &d, sizeof d);
        mask |= (uint64_t)s_movemask(d <= vl) << j;
    }
    return m < 64 ? mask & ((UINT64_C(1) << m) - 1) : mask;
}

/* The first full leaf of a search for k <= 8 (m >= 32 points, all in the window): instead of
 * inserting every point while the result is short, bound the search at once. The leaf's four
 * lanes times two halves are 8 disjoint groups of points; the k-th smallest of their minima is
 * the d2 of k distinct points, so the k-th nearest lies within it, and lowering lim to it is
 * exact like any bound2 (every point with d2 <= lim is still inserted). Returns the mask of
 * the points within the new lim. */
static uint64_t s_first_bound(float *dd, uint32_t m, int k, float *lim, uint64_t mask)
{
    uint32_t nv = (m + 3) / 4, half = nv / 2; /* both halves hold >= 4 vectors */
    for (uint32_t j = m; j < 4 * nv; j++) dd[j] = INFINITY; /* the padding lanes */
    s_v4 g[2];
    for (int h = 0; h < 2; h++) {
        uint32_t v0 = h ? half : 0, v1 = h ? nv : half;
        s_v4 mn = s_load4(dd + 4 * v0);
        for (uint32_t v = v0 + 1; v < v1; v++) {
            s_v4 x = s_load4(dd + 4 * v);
            s_i4 lt = x < mn, xi, mi;
            memcpy(&xi, &x, sizeof xi);
            memcpy(&mi, &mn, sizeof mi);
            mi = (xi & lt) | (mi & ~lt);
            memcpy(&mn, &mi, sizeof mn);
        }
        g[h] = mn;
    }
    float srt[8];
    for (int i = 0; i < 8; i++) {
        float v = g[i / 4][i % 4];
        int j = i;
        while (j > 0 && srt[j - 1] > v) {
            srt[j] = srt[j - 1];
            j--;
        }
        srt[j] = v;
    }
    float bound = srt[k - 1];
    if (!(bound < *lim)) return mask;
    *lim = bound;
    s_v4 vb = {bound, bound, bound, bound};
    uint64_t nm = 0;
    for (uint32_t v = 0; v < nv; v++) nm |= (uint64_t)s_movemask(s_load4(dd + 4 * v) <= vb) << (4 * v);
    return mask & nm;
}

/* The k best points on (d2, index) among those with d2 <= bound2, kept sorted in the caller's
 * output arrays: k is small (the renderer's 8), so an insertion into a sorted array costs a few
 * moves and the worst entry is always at [k - 1]. Returns how many it found; when that is k,
 * they are the k nearest of the whole window whatever bound2 was (see kdtree_knn_warm).
 *
 * Pruning is exact: lim is bound2 while fewer than k points are held and the worst held d2
 * afterwards (never more than bound2). A box whose distance exceeds lim holds no point with
 * d2 <= lim, because s_box_dist2 never exceeds a contained point's d2, and such a point could
 * not rank ahead of the worst held one (its d2 is strictly larger); only strictly farther boxes
 * are pruned, since a box at exactly lim may hold a tie with a smaller index. */
static int s_knn(const kdtree_t *kd, const float p[3], float t0, float t1, int k, float bound2,
                 uint32_t *oi, float *od)
{
    struct {
        uint32_t node;
        float d2;
    } stack[KD_STACK];
    const s_node *nodes = kd->nodes;
    const uint32_t *ix = kd->idx;
    float lim = bound2;
    int sp = 0, cnt = 0;
    if (s_time_misses(&nodes[0], t0, t1) || s_box_dist2(&nodes[0], p) > lim) return 0;
    uint32_t ni = 0;
    for (;;) {
        const s_node *nd = &nodes[ni];
        /* A node's own box is tested when it is visited, so a node that is never reached costs
         * nothing; the root has passed this test above. */
        if (ni != 0 && (s_time_misses(nd, t0, t1) || s_box_dist2(nd, p) > lim)) goto next;
        if (nd->right != 0) {
            /* Go to the child on p's side of the split at once; keep the other one with the
             * plane's distance as its lower bound: its keys lie beyond split, so each of its
             * points has a coordinate difference at least |p - split| on that axis, and its
             * computed d2 is at least (p - split)^2 because float rounding is monotone and the
             * other terms are >= 0. Time splits give no spatial bound (0). */
            uint32_t c0 = ni + 1, c1 = nd->right;
            float lb = 0.0f;
            if (nd->axis < 3) {
                float dp = p[nd->axis] - nd->split;
                if (dp > 0.0f) {
                    c0 = nd->right, c1 = ni + 1;
                }
                lb = dp * dp;
            }
            if (lb <= lim) {
                assert(sp < KD_STACK);
                stack[sp].node = c1;
                stack[sp++].d2 = lb;
            }
            ni = c0;
            continue;
        } else {
            uint32_t b = nd->begin, m = nd->end - b;
            float dd[KD_LEAF + 3];
            int whole = nd->lo[3] >= t0 && nd->hi[3] <= t1;
            uint64_t mask = s_leaf_dist2(kd, b, m, p, t0, t1, !whole, lim, dd);
            if (cnt == 0 && lim == INFINITY && k <= 8 && m >= 32 && whole)
                mask = s_first_bound(dd, m, k, &lim, mask);
            for (; mask; mask &= mask - 1) {
                uint32_t j = (uint32_t)__builtin_ctzll(mask);
                float d = dd[j];
                if (!(d <= lim)) continue; /* lim has shrunk since the mask was taken */
                uint64_t key = s_key(d, ix[b + j]);
                int q;
                if (cnt < k) {
                    q = cnt++;
                } else {
                    if (key >= s_key(od[k - 1], oi[k - 1])) continue;
                    q = k - 1;
                }
                while (q > 0 && key < s_key(od[q - 1], oi[q - 1])) {
                    od[q] = od[q - 1];
                    oi[q] = oi[q - 1];
                    q--;
                }
                od[q] = d;
                oi[q] = (uint32_t)key;
                if (cnt == k) lim = od[k - 1];
            }
        }
    next:
        /* The next pending node still within reach (lim may have shrunk since it was pushed). */
        do {
            if (sp == 0) return cnt;
            sp--;
        } while (stack[sp].d2 > lim);
        ni = stack[sp].node;
    }
}

int kdtree_knn(const kdtree_t *kd, const float p[3], float t0, float t1, int k,
               uint32_t *out_idx, float *out_d2)
{
    if (!kd || kd->nnodes == 0 || k <= 0 || !(t0 <= t1)) return 0;
    return s_knn(kd, p, t0, t1, k, INFINITY, out_idx, out_d2);
}

void kdtree_warm_reset(kdtree_warm_t *w)
{
    w->kd = NULL;
    w->k = 0;
}

/* Exact for any bound: s_knn returns the k best points with d2 <= bound2, and when it finds k
 * of them every point it did not return has d2 > bound2 >= the k-th d2 it did return, or was
 * outranked, so they are the k nearest overall; when it finds fewer, the query is repeated
 * without a bound. The bound is the largest d2 from p to the previous query's k neighbours,
 * computed by the search's own kdtree_dist2: those k points lie in the window (same tree and
 * window) at d2 <= bound2, so the repeat never happens in a real march. */
int kdtree_knn_warm(const kdtree_t *kd, kdtree_warm_t *w, const float p[3], float t0, float t1,
                    int k, uint32_t *out_idx, float *out_d2)
{
    if (!kd || kd->nnodes == 0 || k <= 0 || !(t0 <= t1)) return 0;
    float bound2 = INFINITY;
    if (w->kd == kd && w->k == k && w->t0 == t0 && w->t1 == t1) {
        bound2 = 0.0f;
        for (int j = 0; j < k; j++) {
            /* idx < n only guards memory: exactness does not depend on the bound. */
            uint32_t i = w->idx[j] < kd->n ? kd->pos[w->idx[j]] : 0;
            float d = kdtree_dist2(p, kd->x[i], kd->y[i], kd->z[i]);
            bound2 = d > bound2 ? d : bound2;
        }
    }
    int n = s_knn(kd, p, t0, t1, k, bound2, out_idx, out_d2);
    if (n < k && bound2 < INFINITY) n = s_knn(kd, p, t0, t1, k, INFINITY, out_idx, out_d2);
    w->kd = kd;
    w->t0 = t0, w->t1 = t1;
    /* Fewer than k in the window, or k too large to keep: nothing to pass on. */
    w->k = n == k && k <= KDTREE_WARM_MAX ? k : 0;
    if (w->k) memcpy(w->idx, out_idx, (size_t)k * sizeof *out_idx);
    return n;
}

/* kdtree_seg_dist2 for the m <= 64 points from tree position b, four at a time with the same
 * float operations lane by lane (so the same bits): projections into ss, squared distances
 * into dd. Returns the bit mask of the hits: d2 <= r2, inside [t0, t1] (checked only if
 * check_t) and, for a cylinder, projecting onto [0, len]. Reads up to 3 points past the leaf,
 * as s_leaf_dist2. */
static inline uint64_t s_leaf_seg(const kdtree_t *kd, uint32_t b, uint32_t m, const float a[3],
                                  const float dir[3], float len, float r2, int cylinder, float t0,
                                  float t1, int check_t, float *ss, float *dd)
{
    s_v4 a0 = {a[0], a[0], a[0], a[0]}, a1 = {a[1], a[1], a[1], a[1]};
    s_v4 a2 = {a[2], a[2], a[2], a[2]}, u0 = {dir[0], dir[0], dir[0], dir[0]};
    s_v4 u1 = {dir[1], dir[1], dir[1], dir[1]}, u2 = {dir[2], dir[2], dir[2], dir[2]};
    s_v4 vlen = {len, len, len, len}, vr2 = {r2, r2, r2, r2}, zero = {0, 0, 0, 0};
    s_v4 vt0 = {t0, t0, t0, t0}, vt1 = {t1, t1, t1, t1};
    uint64_t mask = 0;
    for (uint32_t j = 0; j < m; j += 4) {
        s_v4 w0 = s_load4(kd->x + b + j) - a0, w1 = s_load4(kd->y + b + j) - a1;
        s_v4 w2 = s_load4(kd->z + b + j) - a2;
        s_v4 sv = w0 * u0 + w1 * u1 + w2 * u2;
        /* c = s < 0 ? 0 : (s > len ? len : s), by lane masks */
        s_i4 lo = sv < zero, hi = sv > vlen, si, li, ci;
        memcpy(&si, &sv, sizeof si);
        memcpy(&li, &vlen, sizeof li);
        ci = ((si & ~hi) | (li & hi)) & ~lo;
        s_v4 c;
        memcpy(&c, &ci, sizeof c);
        s_v4 d0 = w0 - c * u0, d1 = w1 - c * u1, d2 = w2 - c * u2;
        s_v4 d = d0 * d0 + d1 * d1 + d2 * d2;
        s_i4 hit = d <= vr2;
        if (cylinder) hit &= (sv >= zero) & (sv <= vlen);
        if (check_t) {
            s_v4 t = s_load4(kd->t + b + j);
            hit &= (t >= vt0) & (t <= vt1);
        }
        memcpy(ss + j, &sv, sizeof sv);
        memcpy(dd + j, &d, sizeof d);
        mask |= (uint64_t)s_movemask(hit) << j;
    }
    return m < 64 ? mask & ((UINT64_C(1) << m) - 1) : mask;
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
            uint32_t first = nd->begin, m = nd->end - first;
            float ss[KD_LEAF + 3], dd[KD_LEAF + 3];
            uint64_t mask = s_leaf_seg(kd, first, m, a, dir, len, r2, cylinder, t0, t1,
                                       !(nd->lo[3] >= t0 && nd->hi[3] <= t1), ss, dd);
            if (!out) {
                total += (size_t)__builtin_popcountll(mask);
                continue;
            }
            for (; mask; mask &= mask - 1, total++) {
                uint32_t j = (uint32_t)__builtin_ctzll(mask);
                if (total < cap) {
                    out[total].idx = kd->idx[first + j];
                    out[total].s = ss[j];
                    out[total].d2 = dd[j];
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
