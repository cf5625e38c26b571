/* scene.h: the scene description. Every key has a default (the paper's teepee), scenes are INI
 * files parsed with libinih, and `--set section.key=value` overrides any key. */
#ifndef STF_SCENE_H
#define STF_SCENE_H
#include <stddef.h>
#include <stdio.h>
#include "common/vec.h"

enum { SCENE_TRANS_CYLINDER = 0, SCENE_TRANS_ANALYTIC = 1 };
enum { SCENE_CACHE_OFF = 0, SCENE_CACHE_ON = 1, SCENE_CACHE_AUTO = 2 };
enum { SCENE_SOURCE_DYNAMICS = 0, SCENE_SOURCE_FILES = 1 };
/* image.passes: bits of the layers written besides the beauty (R G B A, always written). */
enum { SCENE_PASS_BEAUTY = 1, SCENE_PASS_GAS = 2, SCENE_PASS_Z = 4 };

#define SCENE_MAX_PATH 1024     /* gas.particles, with its NUL */
#define SCENE_MAX_DIM 16384     /* image.width and image.height; the wire's limit (PROTO_MAX_DIM) */
#define SCENE_MAX_FILE (1u << 20)   /* bytes of a scene file (scene_load), the wire's string limit */

#define SCENE_MAX_KEYS 192      /* room in scene_t.origin; scene.c asserts its table fits */
#define SCENE_MAX_LIGHTS 4
#define SCENE_MAX_DEEP 64       /* image.deep_samples */
#define SCENE_MAX_MESHES 8      /* [mesh], [mesh2] ... [mesh8] */
/* The largest gas.k: eq. 4's neighbour buffers (worker/gas.h, the study) are this long. */
#define GAS_MAX_K 64

typedef struct {
    vec3_t pos, color;        /* light.position, light.color */
    double intensity;       /* light.intensity: radiant intensity; 0 = off */
} scene_light_t;

/* [mesh], [mesh2] ... [mesh8]: an OBJ file placed in the scene (scale, then rotation about x,
 * then y, then z, then position), a diffuse surface or a holdout. */
typedef struct {
    char file[SCENE_MAX_PATH];  /* mesh.file: OBJ path; "" = no mesh */
    vec3_t pos, scale, rotate;  /* mesh.position, mesh.scale, mesh.rotate (degrees) */
    vec3_t color;               /* mesh.color: diffuse reflectance */
    int holdout;                /* mesh.holdout: 1 hides what is behind, with A = 0 and black */
} scene_mesh_t;

typedef struct {
    char name[64];          /* scene.name: written into image metadata */

    /* [image] */
    int width, height;      /* image.width, image.height: pixels */
    int exr_half;           /* image.exr_half: 1 writes half-float EXR, 0 float */
    int transparent;        /* image.transparent: the sky is not drawn; A is coverage */
    int passes;             /* image.passes: SCENE_PASS_* bits */
    int deep;               /* image.deep: 1 writes a scanline deep EXR instead of a flat one */
    int deep_samples;       /* image.deep_samples: at most this many gas samples a pixel */

    /* [anim] frames are at t = start_time + (frame - 1) / fps */
    int first, last;        /* anim.first, anim.last: default frame range */
    double fps;             /* anim.fps */
    double start_time;      /* anim.start_time: seconds of simulation before frame 1 */

    /* [render] */
    int spp;                /* render.spp: samples per pixel (area and time strata) */
    double target_error;    /* render.target_error: adaptive sampling's goal, 0 = off */
    int min_spp;            /* render.min_spp: adaptive sampling's first round */
    int max_spp;            /* render.max_spp: adaptive sampling's most samples per pixel */
    unsigned seed;          /* render.seed: keys every random number */
    double step;            /* render.step: ray-march step inside the gas (world units) */
    double min_transmittance; /* render.min_transmittance: early termination threshold */
    int transmittance;      /* render.transmittance: cylinder (eq. 3) | analytic */
    int knn_cutoff;         /* render.knn_cutoff: 1 looks for eq. 4's neighbours only within
                             * the kernel's reach (a shortcut), 0 finds the exact k nearest */
    int light_cache;        /* render.light_cache: off (exact) | on (a depth grid per light,
                             * a shortcut) | auto (on when the frame has enough samples in the
                             * gas to pay for the grid) */

    /* [camera] */
    vec3_t cam_pos, cam_look, cam_up;
    double fov;             /* camera.fov: vertical field of view, degrees */

    /* [light], [light2] ... [light4]: point lights; intensity 0 removes one (light2 to light4
     * are off by default) */
    scene_light_t light[SCENE_MAX_LIGHTS];

    /* [sky] vertical gradient background */
    vec3_t sky_zenith, sky_horizon;
    double sky_ambient;     /* sky.ambient: horizon light reaching static surfaces (departure) */

    /* [ground] the plane y = height */
    int ground_enabled;
    double ground_height;
    vec3_t ground_color;

    /* [teepee] a cone, apex up */
    int teepee_enabled;
    vec3_t teepee_base;       /* centre of the base disc */
    double teepee_radius, teepee_height;
    vec3_t teepee_color;

    /* [sphere] */
    int sphere_enabled;
    vec3_t sphere_center;
    double sphere_radius;
    vec3_t sphere_color;

    scene_mesh_t mesh[SCENE_MAX_MESHES];

    /* [gas] the particle map and the low-albedo medium of eq. 1 */
    int source;             /* gas.source: dynamics (ours) | files (imported, gas.particles) */
    char particles[SCENE_MAX_PATH]; /* gas.particles: CSV/PLY path pattern, printf frame number */
    double rate;            /* gas.rate: particles emitted per second; 0 = no gas */
    int history;            /* gas.history: stored time steps in the 4D map; 1 = no spacetime */
    double lifetime;        /* gas.lifetime: seconds a particle lives */
    int k;                  /* gas.k: nearest neighbours in eq. 4 */
    double k2;              /* gas.k2: Gaussian kernel parameter of eq. 4 */
    double R;               /* gas.R: cylinder radius of eq. 3 */
    double rp;              /* gas.rp: particle radius of eq. 3 */
    double tau;             /* gas.tau: scattering scale of the density in eq. 1 */
    double g;               /* gas.g: Henyey-Greenstein asymmetry, 0 = isotropic */
    vec3_t gas_color;         /* gas.color: single-scattering albedo per channel */
    double ambient;         /* gas.ambient: sky light scattered by the gas (departure) */

    /* [emitter] */
    vec3_t emit_pos;          /* emitter.position: default is the teepee apex */
    double emit_radius;     /* emitter.radius: particles start in a disc of this radius */
    vec3_t emit_vel;          /* emitter.velocity */
    double emit_jitter;     /* emitter.jitter: random velocity magnitude */

    /* [dynamics] */
    double dt;              /* dynamics.dt: integrator step (seconds) */
    unsigned dyn_seed;      /* dynamics.seed */
    double buoyancy;        /* dynamics.buoyancy: upward acceleration */
    double drag;            /* dynamics.drag: k of the linear drag towards the wind */
    vec3_t wind;              /* dynamics.wind */
    double turbulence;      /* dynamics.turbulence: curl-noise velocity amplitude */
    double turb_scale;      /* dynamics.turb_scale: curl-noise feature size */
    double turb_speed;      /* dynamics.turb_speed: how fast the noise field evolves */
    double world_radius;    /* dynamics.world_radius: particles farther away die */

    /* Where each key got its value, so that scene_validate can blame a line or a --set:
     * 0 = its default, else a stamp (scene.c) ordering file lines before --sets. Not part of
     * what the scene means: scene_to_ini leaves it out. */
    unsigned origin[SCENE_MAX_KEYS];
    unsigned origin_sets;   /* --set stamps handed out */
    char origin_file[4096]; /* the NAME of the last scene_load / scene_load_string */
} scene_t;

/* Fills s with every default (the teepee scene). */
void scene_defaults(scene_t *s);

/* Parses an INI file over the current values of s. Returns 0 if OK, -1 with
 * "FILE:LINE: message" in err. Unknown sections or keys, malformed or non-finite numbers and
 * out-of-range values are errors. */
int scene_load(scene_t *s, const char *path, char *err, size_t errlen);

/* Applies "section.key=value". Returns 0 if OK, -1 with "--set KEY: message" in err. */
int scene_set(scene_t *s, const char *assignment, char *err, size_t errlen);

/* Checks cross-key constraints (e.g. anim.first <= anim.last). Returns 0 or -1 with a message
 * that starts like the one for a bad value of the key set last among those involved:
 * "FILE:LINE: " or "--set KEY: " (nothing if all of them are defaults). */
int scene_validate(const scene_t *s, char *err, size_t errlen);

/* Prints every section, key, default and meaning as a valid INI file. */
void scene_print_defaults(FILE *out);

/* Calls fn on each path-valued key of s (T_PATH in the key table: gas.particles), with its
 * name ("gas.particles"), its value in place and the field's size, so that a caller may
 * rewrite it (stf-master --path-map). Stops at the first non-zero return of fn and returns
 * it, else 0. */
typedef int (*scene_path_fn_t)(void *ctx, const char *key, char *value, size_t size);
int scene_map_paths(scene_t *s, scene_path_fn_t fn, void *ctx);

/* Writes the current values of every key as INI text into a malloc'd string (the wire form of
 * a scene: workers parse it with scene_load_string). */
char *scene_to_ini(const scene_t *s);

#define SCENE_HASH_LEN 16

/* A hash of everything in s that shapes its frames (its canonical INI text with anim.first and
 * anim.last left out), as 16 hex digits: frames carry it as "stf:scene_hash", so that a frame
 * on disk can be known to be this scene's, whatever its name. */
void scene_hash(const scene_t *s, char out[SCENE_HASH_LEN + 1]);
int scene_load_string(scene_t *s, const char *text, const char *name, char *err, size_t errlen);

/* The section name of mesh i (0 <= i < SCENE_MAX_MESHES): "mesh", "mesh2", ... */
void scene_mesh_section(int i, char *out, size_t outlen);

/* The number of meshes with a file. */
int scene_meshes(const scene_t *s);

#endif
