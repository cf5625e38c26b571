/* vec.h: small double-precision 3-vector helpers used by the dynamics and the renderer. */
#ifndef STF_VEC_H
#define STF_VEC_H
#include <math.h>

typedef struct { double x, y, z; } vec3_t;

static inline vec3_t v3(double x, double y, double z) { vec3_t r = {x, y, z}; return r; }
static inline vec3_t v3_add(vec3_t a, vec3_t b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vec3_t v3_sub(vec3_t a, vec3_t b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline vec3_t v3_scale(vec3_t a, double s) { return v3(a.x * s, a.y * s, a.z * s); }
static inline vec3_t v3_mul(vec3_t a, vec3_t b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline vec3_t v3_madd(vec3_t a, vec3_t b, double s) { return v3(a.x + b.x * s, a.y + b.y * s, a.z + b.z * s); }
static inline double v3_dot(vec3_t a, vec3_t b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vec3_t v3_cross(vec3_t a, vec3_t b)
{
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double v3_len(vec3_t a) { return sqrt(v3_dot(a, a)); }
static inline vec3_t v3_norm(vec3_t a)
{
    double l = v3_len(a);
    return l > 0 ? v3_scale(a, 1.0 / l) : a;
}

#endif
