/* kdtree.h: the 4D particle map (the paper's section 3): a kd-tree over (x, y, z, t) in flat
 * arrays, built in O(n log n), with k-nearest-neighbour and capsule ("cylinder") range queries
 * restricted to a time range. */
#ifndef STF_KDTREE_H
#define STF_KDTREE_H
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct kdtree kdtree_t;

/* One capsule hit: the original index, the projection s of the point on the segment's line
 * measured from a in world units (unclamped), and the squared distance d2 to the segment. */
typedef struct {
    uint32_t idx;
    float s;
    float d2;
} kdtree_hit_t;

/* Builds the tree over n points (copied). Returns NULL only if n exceeds UINT32_MAX. */
kdtree_t *kdtree_new(const float *x, const float *y, const float *z, const float *t, size_t n);
void kdtree_free(kdtree_t *kd);
size_t kdtree_size(const kdtree_t *kd);     /* test-only: the number of points */

/* The k nearest points to p (3D distance) among those with t0 <= t <= t1, sorted by
 * (d2, index) ascending so that ties break deterministically. Writes up to k results and
 * returns how many. No allocation. */
int kdtree_knn(const kdtree_t *kd, const float p[3], float t0, float t1, int k,
               uint32_t *out_idx, float *out_d2);

/* A warm start for a march of kNN queries (P, P + h d, P + 2 h d, ...): the neighbours of the
 * previous query. Their distances from the next point bound its k-th neighbour's distance
 * from the start of the search, which then skips most of what a cold search visits. Keep one
 * per march (per thread, on the stack: no allocation), reset it when a march begins. */
#define KDTREE_WARM_MAX 64 /* larger k run cold (the tree's own limit, whoever asks) */
typedef struct {
    const kdtree_t *kd; /* the tree of the previous query; NULL after a reset */
    float t0, t1;       /* its time window */
    int k;              /* its k; 0 = nothing to reuse */
    uint32_t idx[KDTREE_WARM_MAX]; /* its neighbours */
} kdtree_warm_t;

void kdtree_warm_reset(kdtree_warm_t *w);  /* test-only (the tests and the benchmark) */

/* Exactly kdtree_knn (the same results in the same order, whatever w holds), faster when p is
 * near w's previous query with the same tree, window and k; then records this query in w.
 * Queries with another tree, window or k simply start cold. No allocation. Test- and
 * bench-only: the renderer's march reuses the previous point's neighbours through the eye ray's
 * own hit list instead (worker/render.c, s_window_knn). */
int kdtree_knn_warm(const kdtree_t *kd, kdtree_warm_t *w, const float p[3], float t0, float t1,
                    int k, uint32_t *out_idx, float *out_d2);

/* Test-only (the tests and the benchmark; the renderer uses kdtree_capsule_list): the number
 * of points with t0 <= t <= t1 within distance r of the segment a-b (a capsule). */
size_t kdtree_capsule_count(const kdtree_t *kd, const float a[3], const float b[3], float r,
                            float t0, float t1);

/* Test-only (the tests and the benchmark; the renderer counts from kdtree_capsule_list): the
 * paper's cylinder: points with t0 <= t <= t1 within distance r of the segment a-b whose
 * projection on it lies inside [0, |b - a|] (a capsule without its caps). */
size_t kdtree_cylinder_count(const kdtree_t *kd, const float a[3], const float b[3], float r,
                             float t0, float t1);

/* As kdtree_capsule_count, and writes the first `cap` hits (in tree order) into out.
 * Returns the total number of hits, which may exceed cap. */
size_t kdtree_capsule_list(const kdtree_t *kd, const float a[3], const float b[3], float r,
                           float t0, float t1, kdtree_hit_t *out, size_t cap);

/* Squared distance from q to the segment a-b and the projection s of q on the line (from a,
 * world units). The kd-tree and every brute-force check use this one function, so that they
 * agree bit for bit. len is |b - a| and dir the unit direction (any unit vector if len = 0). */
static inline float kdtree_seg_dist2(const float q[3], const float a[3], const float dir[3],
                                 float len, float *s_out)
{
    float w0 = q[0] - a[0], w1 = q[1] - a[1], w2 = q[2] - a[2];
    float s = w0 * dir[0] + w1 * dir[1] + w2 * dir[2];
    float c = s < 0.0f ? 0.0f : (s > len ? len : s);
    float d0 = w0 - c * dir[0], d1 = w1 - c * dir[1], d2 = w2 - c * dir[2];
    *s_out = s;
    return d0 * d0 + d1 * d1 + d2 * d2;
}

/* Computes dir and len for kdtree_seg_dist2 from the endpoints. */
void kdtree_segment_setup(const float a[3], const float b[3], float dir[3], float *len);

/* Squared 3D distance from q to (x, y, z): the kNN metric. The tree and every brute-force
 * check use this one function, so that their d2 agree bit for bit. */
static inline float kdtree_dist2(const float q[3], float x, float y, float z)
{
    float d0 = x - q[0], d1 = y - q[1], d2 = z - q[2];
    return d0 * d0 + d1 * d1 + d2 * d2;
}

#ifdef __cplusplus
}
#endif

#endif
