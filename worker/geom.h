/* geom.h: the static 3D scene the gas sits in: the pinhole camera, the ground plane, the teepee
 * (a cone), the sphere, the sky gradient and the point lights. Nothing here knows about time or
 * particles; the spacetime integrator (render.c) calls it for every ray. */
#ifndef STF_GEOM_H
#define STF_GEOM_H
#include "common/scene.h"
#include "common/vec.h"

/* A static surface hit: distance along the (unit) ray, outward normal, diffuse reflectance. */
typedef struct {
    double t;
    vec3_t n;
    vec3_t albedo;
    int holdout;        /* a holdout mesh (worker/meshes.h): hides what is behind, drawn as A = 0 */
} geom_hit_t;

/* The pinhole camera of scene.camera.* for an image of width x height. */
typedef struct {
    vec3_t eye, cu, cv, cw;     /* position and the right, up, forward unit vectors */
    double tan_half, aspect;
    int width, height;
} geom_camera_t;

void geom_camera_init(geom_camera_t *c, const scene_t *s);

/* The unit direction through image point (x, y) in pixels, y down from the top row. */
vec3_t geom_camera_dir(const geom_camera_t *c, double x, double y);

/* The image point of p (pixels) into *x, *y; 0 when p is not in front of the camera. */
int geom_camera_project(const geom_camera_t *c, vec3_t p, double *x, double *y);

/* The nearest static hit of o + t d with RAY_EPS < t < tmax; returns 0 if none. */
int geom_trace(const scene_t *s, vec3_t o, vec3_t d, double tmax, geom_hit_t *hit);

/* 1 if a static object lies on o + (0, dist) d. */
int geom_occluded(const scene_t *s, vec3_t o, vec3_t d, double dist);

/* The sky's radiance in direction d (a vertical gradient). */
vec3_t geom_sky(const scene_t *s, vec3_t d);

/* The lights that add anything (intensity and colour not zero), in scene order, into out;
 * returns how many. Lights that are off then cost no searches. */
int geom_lights_on(const scene_t *s, scene_light_t out[SCENE_MAX_LIGHTS]);

/* The unit direction *l and distance *dl from p to a light at lp; 0 when the light sits on p
 * and has no direction from it. */
int geom_light_dir(vec3_t lp, vec3_t p, vec3_t *l, double *dl);

/* Lambert's diffuse reflection of a light of the given colour and irradiance E (intensity x
 * transmittance x falloff x cos) by a surface of albedo a: a * colour * E / pi. */
vec3_t geom_lambert(vec3_t albedo, vec3_t color, double E);

/* Departure from the paper (which has no ambient term): the static surfaces also get the sky's
 * horizon colour x sky.ambient, so that their shadowed sides are not black. */
vec3_t geom_ambient(const scene_t *s, vec3_t albedo);

#endif
