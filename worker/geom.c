/* geom.c: the static scene: camera rays, ray intersections with the ground plane, the teepee
 * (cone and base disc) and the sphere, the sky gradient, point lights and Lambert shading. */
#include "worker/geom.h"
#include <float.h>
#include <math.h>

#define RAY_EPS 1e-6

void geom_camera_init(geom_camera_t *c, const scene_t *s)
{
    c->eye = s->cam_pos;
    c->cw = v3_norm(v3_sub(s->cam_look, s->cam_pos));
    c->cu = v3_norm(v3_cross(c->cw, s->cam_up));
    c->cv = v3_cross(c->cu, c->cw);
    c->tan_half = tan(0.5 * s->fov * M_PI / 180.0);
    c->aspect = (double)s->width / s->height;
    c->width = s->width;
    c->height = s->height;
}

vec3_t geom_camera_dir(const geom_camera_t *c, double x, double y)
{
    double ndx = (2.0 * x / c->width - 1.0) * c->tan_half * c->aspect;
    double ndy = (1.0 - 2.0 * y / c->height) * c->tan_half;
    return v3_norm(v3_add(c->cw, v3_add(v3_scale(c->cu, ndx), v3_scale(c->cv, ndy))));
}

int geom_camera_project(const geom_camera_t *c, vec3_t p, double *x, double *y)
{
    vec3_t q = v3_sub(p, c->eye);
    double z = v3_dot(q, c->cw);
    if (z <= 1e-9) return 0;
    *x = (v3_dot(q, c->cu) / z / (c->tan_half * c->aspect) + 1.0) * 0.5 * c->width;
    *y = (1.0 - v3_dot(q, c->cv) / z / c->tan_half) * 0.5 * c->height;
    return 1;
}

static int s_hit_sphere(vec3_t o, vec3_t d, vec3_t c, double r, double tmax, double *t_out)
{
    vec3_t oc = v3_sub(o, c);
    double b = v3_dot(oc, d), cc = v3_dot(oc, oc) - r * r;
    double disc = b * b - cc;
    if (disc < 0) return 0;
    double sq = sqrt(disc);
    double t = -b - sq;
    if (t <= RAY_EPS) t = -b + sq;
    if (t <= RAY_EPS || t >= tmax) return 0;
    *t_out = t;
    return 1;
}

/* The teepee: a cone with its apex up, plus its base disc. */
static int s_hit_cone(const scene_t *s, vec3_t o, vec3_t d, double tmax, double *t_out, vec3_t *n_out)
{
    double H = s->teepee_height, r = s->teepee_radius;
    vec3_t apex = v3_add(s->teepee_base, v3(0, H, 0));
    vec3_t axis = v3(0, -1, 0);
    /* Most rays miss the teepee: first its bounding sphere (centre half-way up the axis, through
     * the base circle and the apex), which rejects them without the cone's quadratic. */
    vec3_t mid = v3_add(s->teepee_base, v3(0, 0.5 * H, 0)), om = v3_sub(o, mid);
    double bb = v3_dot(om, d), cc = v3_dot(om, om) - (r * r + 0.25 * H * H) * (1 + 1e-9);
    if (bb * bb - cc < 0 || (cc > 0 && bb > 0)) return 0;   /* misses it, or it is behind */
    double c2 = H * H / (H * H + r * r);
    vec3_t co = v3_sub(o, apex);
    double dv = v3_dot(d, axis), cov = v3_dot(co, axis);
    double A = dv * dv - c2, B = 2.0 * (dv * cov - c2 * v3_dot(d, co)), C = cov * cov - c2 * v3_dot(co, co);
    int found = 0;
    double best = tmax;
    if (fabs(A) > 1e-12) {
        double disc = B * B - 4 * A * C;
        if (disc >= 0) {
            double sq = sqrt(disc);
            double roots[2] = {(-B - sq) / (2 * A), (-B + sq) / (2 * A)};
            for (int i = 0; i < 2; i++) {
                double t = roots[i];
                if (t <= RAY_EPS || t >= best) continue;
                vec3_t q = v3_madd(co, d, t);
                double h = v3_dot(q, axis);
                if (h < 0 || h > H) continue;
                best = t;
                found = 1;
                *n_out = v3_norm(v3_sub(v3_scale(q, c2), v3_scale(axis, h)));
            }
        }
    }
    if (fabs(d.y) > 1e-12) {            /* the base disc */
        double t = (s->teepee_base.y - o.y) / d.y;
        if (t > RAY_EPS && t < best) {
            vec3_t p = v3_sub(v3_madd(o, d, t), s->teepee_base);
            if (p.x * p.x + p.z * p.z <= r * r) {
                best = t;
                found = 1;
                *n_out = v3(0, -1, 0);
            }
        }
    }
    if (found) *t_out = best;
    return found;
}

int geom_trace(const scene_t *s, vec3_t o, vec3_t d, double tmax, geom_hit_t *hit)
{
    int found = 0;
    hit->holdout = 0;
    double t;
    vec3_t n;
    if (s->ground_enabled && fabs(d.y) > 1e-12) {
        t = (s->ground_height - o.y) / d.y;
        if (t > RAY_EPS && t < tmax) {
            tmax = t;
            hit->t = t;
            hit->n = v3(0, d.y < 0 ? 1 : -1, 0);
            hit->albedo = s->ground_color;
            found = 1;
        }
    }
    if (s->sphere_enabled && s_hit_sphere(o, d, s->sphere_center, s->sphere_radius, tmax, &t)) {
        tmax = t;
        hit->t = t;
        hit->n = v3_norm(v3_sub(v3_madd(o, d, t), s->sphere_center));
        hit->albedo = s->sphere_color;
        found = 1;
    }
    if (s->teepee_enabled && s_hit_cone(s, o, d, tmax, &t, &n)) {
        hit->t = t;
        hit->n = n;
        hit->albedo = s->teepee_color;
        found = 1;
    }
    return found;
}

int geom_occluded(const scene_t *s, vec3_t o, vec3_t d, double dist)
{
    geom_hit_t h;
    return geom_trace(s, o, d, dist, &h);
}

vec3_t geom_sky(const scene_t *s, vec3_t d)
{
    double t = d.y < 0 ? 0 : d.y;
    return v3_add(v3_scale(s->sky_horizon, 1 - t), v3_scale(s->sky_zenith, t));
}

int geom_lights_on(const scene_t *s, scene_light_t out[SCENE_MAX_LIGHTS])
{
    int n = 0;
    for (int i = 0; i < SCENE_MAX_LIGHTS; i++) {
        const scene_light_t *lt = &s->light[i];
        if (lt->intensity > 0 && (lt->color.x > 0 || lt->color.y > 0 || lt->color.z > 0))
            out[n++] = *lt;
    }
    return n;
}

int geom_light_dir(vec3_t lp, vec3_t p, vec3_t *l, double *dl)
{
    vec3_t L = v3_sub(lp, p);
    *dl = v3_len(L);
    if (!(*dl > 1e-12)) return 0;
    *l = v3_scale(L, 1.0 / *dl);
    return 1;
}

vec3_t geom_lambert(vec3_t albedo, vec3_t color, double E)
{
    return v3_scale(v3_mul(albedo, color), E / M_PI);
}

vec3_t geom_ambient(const scene_t *s, vec3_t albedo)
{
    return v3_scale(v3_mul(albedo, s->sky_horizon), s->sky_ambient);
}
