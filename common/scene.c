/* scene.c: the scene description. One table of key descriptors drives the defaults, INI parsing
 * (libinih), range checks, --set overrides, the printed defaults and the wire form. */
#include "common/scene.h"
#include <assert.h>
#include <ctype.h>
#include <errno.h>
#include <ini.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include "common/args.h"
#include "common/pset.h"
#include "common/xalloc.h"

typedef enum { T_INT, T_UINT, T_DOUBLE, T_VEC3, T_STRING, T_PATH, T_BOOL, T_ENUM, T_FLAGS } s_type;

typedef struct {
    const char *section, *key;
    s_type type;
    size_t off, size;           /* the field in scene_t; size lets s_apply check the type */
    const char *def;            /* default, as INI text: defaults go through the parser too */
    double min, max;            /* inclusive; per component for T_VEC3 */
    const char *const *names;   /* T_ENUM: value names indexed by the enum value, NULL-ended;
                                 * T_FLAGS: names of bits 0, 1, ..., NULL-ended */
    const char *help;
} s_key;

/* Messages built here (value echoes, ranges) stay far below this; longer ones are truncated. */
#define MSG_MAX 256
#define BIG 1e6                 /* bound for coordinates and magnitudes with no natural limit */

static const char *const s_cache_names[] = {
    [SCENE_CACHE_OFF] = "off", [SCENE_CACHE_ON] = "on", [SCENE_CACHE_AUTO] = "auto", NULL,
};
static const char *const s_trans_names[] = {
    [SCENE_TRANS_CYLINDER] = "cylinder", [SCENE_TRANS_ANALYTIC] = "analytic", NULL,
};

static const char *const s_source_names[] = {
    [SCENE_SOURCE_DYNAMICS] = "dynamics", [SCENE_SOURCE_FILES] = "files", NULL,
};

static const char *const s_pass_names[] = { "beauty", "gas", "z", NULL };

#define F(field) offsetof(scene_t, field), sizeof(((scene_t *)0)->field)
#define NUM(sec, key, type, field, def, lo, hi, help) \
    { sec, key, type, F(field), def, lo, hi, NULL, help }

/* Sections must stay contiguous: the INI writer prints a header whenever the section changes. */
static const s_key s_keys[] = {
    { "scene", "name", T_STRING, F(name), "teepee", 0, 0, NULL, "scene name for image metadata" },

    NUM("image", "width", T_INT, width, "320", 1, SCENE_MAX_DIM, "image width in pixels"),
    NUM("image", "height", T_INT, height, "240", 1, SCENE_MAX_DIM, "image height in pixels"),
    NUM("image", "exr_half", T_BOOL, exr_half, "1", 0, 1, "1 writes half-float EXR, 0 float (Z is always float)"),
    NUM("image", "transparent", T_BOOL, transparent, "0", 0, 1,
        "1: the sky lights the scene but is not drawn, A is coverage (Cycles' Film > Transparent)"),
    { "image", "passes", T_FLAGS, F(passes), "beauty", 0, 0, s_pass_names,
      "comma list of layers; beauty (R G B A) is always written, gas adds gas.R gas.G gas.B gas.A, "
      "z adds Z (camera distance to the first surface); .exr only" },
    NUM("image", "deep", T_BOOL, deep, "0", 0, 1,
        "1 writes a scanline deep EXR (R G B A Z ZBack): the gas as samples front to back, the first surface last"),
    NUM("image", "deep_samples", T_INT, deep_samples, "16", 1, SCENE_MAX_DEEP,
        "with image.deep: at most this many gas samples a pixel, merged by depth"),

    NUM("anim", "first", T_INT, first, "1", 0, BIG, "first frame; frame f is at start_time + (f - 1) / fps"),
    NUM("anim", "last", T_INT, last, "48", 0, BIG, "last frame, >= first"),
    NUM("anim", "fps", T_DOUBLE, fps, "24", 1e-6, BIG, "frames per second, > 0"),
    NUM("anim", "start_time", T_DOUBLE, start_time, "3.0", 0, BIG, "seconds simulated before frame 1"),

    NUM("render", "spp", T_INT, spp, "8", 1, 65536, "samples per pixel, stratified in area and time"),
    NUM("render", "seed", T_UINT, seed, "1", 0, UINT_MAX, "keys every random number of the renderer"),
    NUM("render", "target_error", T_DOUBLE, target_error, "0", 0, BIG,
        "adaptive sampling to this frame RMSE (per channel, against the converged image): "
        "render.min_spp .. render.max_spp samples instead of render.spp (0: off)"),
    NUM("render", "min_spp", T_INT, min_spp, "8", 2, 65536,
        "adaptive sampling: the first round's samples per pixel, which every pixel takes"),
    NUM("render", "max_spp", T_INT, max_spp, "256", 2, 65536,
        "adaptive sampling: the most samples a pixel takes, >= render.min_spp"),
    NUM("render", "step", T_DOUBLE, step, "0.28", 1e-6, BIG,
        "ray-march step inside the gas (world units), > 0; the march takes at most one kernel width 1/sqrt(gas.k2)"),
    NUM("render", "min_transmittance", T_DOUBLE, min_transmittance, "0.001", 0, 1,
        "stop marching a ray once its transmittance falls below this"),
    { "render", "transmittance", T_ENUM, F(transmittance), "analytic", 0, 0, s_trans_names,
      "analytic: integrated Gaussian kernels (smooth, the default); cylinder: the paper's eq. 3 count" },
    NUM("render", "knn_cutoff", T_BOOL, knn_cutoff, "1", 0, 1,
        "1: eq. 4's neighbours only within 3 kernel widths, farther ones adding less than exp(-9) "
        "each (a shortcut); 0: the exact k nearest"),
    { "render", "light_cache", T_ENUM, F(light_cache), "auto", 0, 0, s_cache_names,
      "off: eq. 2 searched from every march point (exact); on: a depth grid per light (a "
      "shortcut); auto: on when the frame has a sample in the gas per grid node" },

    NUM("camera", "position", T_VEC3, cam_pos, "0, 2.2, 10", -BIG, BIG, "eye point"),
    NUM("camera", "look_at", T_VEC3, cam_look, "0, 2.6, 0", -BIG, BIG, "point the camera looks at, != position"),
    NUM("camera", "up", T_VEC3, cam_up, "0, 1, 0", -BIG, BIG, "up direction, not parallel to the view"),
    NUM("camera", "fov", T_DOUBLE, fov, "40", 1, 179, "vertical field of view in degrees"),

    NUM("light", "position", T_VEC3, light[0].pos, "5, 8, 6", -BIG, BIG, "point light position"),
    NUM("light", "color", T_VEC3, light[0].color, "1, 0.95, 0.85", 0, BIG, "light colour"),
    NUM("light", "intensity", T_DOUBLE, light[0].intensity, "300", 0, 1e9, "radiant intensity; 0 removes the light"),
    /* More point lights, off by default; each costs one light-side search per march point. */
#define LIGHT(sec, i, at) \
    NUM(sec, "position", T_VEC3, light[i].pos, at, -BIG, BIG, "point light position"), \
    NUM(sec, "color", T_VEC3, light[i].color, "1, 1, 1", 0, BIG, "light colour"), \
    NUM(sec, "intensity", T_DOUBLE, light[i].intensity, "0", 0, 1e9, "radiant intensity; 0 (default) = off")
    LIGHT("light2", 1, "-5, 8, 6"),
    LIGHT("light3", 2, "0, 8, -6"),
    LIGHT("light4", 3, "0, 12, 0"),
#undef LIGHT

    NUM("sky", "zenith", T_VEC3, sky_zenith, "0.25, 0.45, 0.85", 0, BIG, "sky radiance straight up"),
    NUM("sky", "horizon", T_VEC3, sky_horizon, "0.75, 0.8, 0.9", 0, BIG, "sky radiance at the horizon"),
    NUM("sky", "ambient", T_DOUBLE, sky_ambient, "0.35", 0, BIG,
        "fraction of the horizon radiance lighting every static surface (a departure from the paper)"),

    NUM("ground", "enabled", T_BOOL, ground_enabled, "1", 0, 1, "draw the ground plane y = height"),
    NUM("ground", "height", T_DOUBLE, ground_height, "0", -BIG, BIG, "height of the ground plane"),
    NUM("ground", "color", T_VEC3, ground_color, "0.45, 0.4, 0.3", 0, 1, "diffuse reflectance"),

    NUM("teepee", "enabled", T_BOOL, teepee_enabled, "1", 0, 1, "draw the teepee (a cone, apex up)"),
    NUM("teepee", "base", T_VEC3, teepee_base, "0, 0, 0", -BIG, BIG, "centre of the base disc"),
    NUM("teepee", "radius", T_DOUBLE, teepee_radius, "0.8", 0, BIG, "base radius, > 0 when enabled"),
    NUM("teepee", "height", T_DOUBLE, teepee_height, "1.6", 1e-6, BIG, "height of the apex above the base, > 0"),
    NUM("teepee", "color", T_VEC3, teepee_color, "0.6, 0.45, 0.3", 0, 1, "diffuse reflectance"),

    NUM("sphere", "enabled", T_BOOL, sphere_enabled, "1", 0, 1, "draw the sphere"),
    NUM("sphere", "center", T_VEC3, sphere_center, "1.9, 0.5, 0.9", -BIG, BIG, "sphere centre"),
    NUM("sphere", "radius", T_DOUBLE, sphere_radius, "0.5", 0, BIG, "sphere radius, > 0 when enabled"),
    NUM("sphere", "color", T_VEC3, sphere_color, "0.3, 0.4, 0.6", 0, 1, "diffuse reflectance"),

    /* Meshes: off until a file is given; each costs an Embree scene per job on every worker. */
#define MESH(sec, i) \
    { sec, "file", T_PATH, F(mesh[i].file), "", 0, 0, NULL, \
      "OBJ file of triangles (read by the master and sent to the workers); empty = no mesh" }, \
    NUM(sec, "position", T_VEC3, mesh[i].pos, "0, 0, 0", -BIG, BIG, "where the mesh's origin goes"), \
    NUM(sec, "scale", T_VEC3, mesh[i].scale, "1, 1, 1", 1e-6, BIG, "scale along x, y, z, > 0, applied first"), \
    NUM(sec, "rotate", T_VEC3, mesh[i].rotate, "0, 0, 0", -BIG, BIG, \
        "rotation in degrees about x, then y, then z, after the scale and before the position"), \
    NUM(sec, "color", T_VEC3, mesh[i].color, "0.6, 0.6, 0.6", 0, 1, "diffuse reflectance"), \
    NUM(sec, "holdout", T_BOOL, mesh[i].holdout, "0", 0, 1, \
        "1: hides what is behind it, the gas included, with A = 0 and black; still casts shadows")
    MESH("mesh", 0), MESH("mesh2", 1), MESH("mesh3", 2), MESH("mesh4", 3),
    MESH("mesh5", 4), MESH("mesh6", 5), MESH("mesh7", 6), MESH("mesh8", 7),
#undef MESH

    { "gas", "source", T_ENUM, F(source), "dynamics", 0, 0, s_source_names,
      "dynamics: our particle system; files: each frame's particles from gas.particles" },
    { "gas", "particles", T_PATH, F(particles), "", 0, 0, NULL,
      "with source = files: CSV, PLY or VDB points path with a printf frame number" },
    NUM("gas", "rate", T_DOUBLE, rate, "30", 0, BIG, "particles emitted per second; 0 = no gas"),
    NUM("gas", "history", T_INT, history, "5", 1, PSET_MAX_STEPS,
        "time steps stored in the 4D map; 1 = no spacetime"),
    NUM("gas", "lifetime", T_DOUBLE, lifetime, "4", 1e-6, BIG, "seconds a particle lives, > 0"),
    NUM("gas", "k", T_INT, k, "8", 1, GAS_MAX_K, "nearest neighbours in the density estimate (eq. 4)"),
    NUM("gas", "k2", T_DOUBLE, k2, "12", 1e-12, 1e12, "Gaussian kernel parameter of eq. 4, > 0"),
    NUM("gas", "R", T_DOUBLE, R, "0.25", 1e-9, BIG, "cylinder radius of eq. 3, > 0"),
    NUM("gas", "rp", T_DOUBLE, rp, "0.1", 0, BIG, "particle radius of eq. 3, <= R for the cylinder model"),
    NUM("gas", "tau", T_DOUBLE, tau, "4", 0, 1e9, "scattering scale of the density in eq. 1"),
    NUM("gas", "g", T_DOUBLE, g, "0.3", -0.999, 0.999, "Henyey-Greenstein asymmetry; 0 = isotropic"),
    NUM("gas", "color", T_VEC3, gas_color, "0.75, 0.75, 0.75", 0, 1, "single-scattering albedo per channel"),
    NUM("gas", "ambient", T_DOUBLE, ambient, "0.25", 0, BIG,
        "sky light scattered by the gas (a departure from the paper)"),

    NUM("emitter", "position", T_VEC3, emit_pos, "0, 1.6, 0", -BIG, BIG, "emitter centre (the teepee apex)"),
    NUM("emitter", "radius", T_DOUBLE, emit_radius, "0.05", 0, BIG, "particles start in a disc of this radius"),
    NUM("emitter", "velocity", T_VEC3, emit_vel, "0, 0.6, 0", -BIG, BIG, "initial particle velocity"),
    NUM("emitter", "jitter", T_DOUBLE, emit_jitter, "0.15", 0, BIG, "random velocity magnitude"),

    NUM("dynamics", "dt", T_DOUBLE, dt, "0.010416666666666666", 1e-9, 10, "integrator step in seconds (1/96)"),
    NUM("dynamics", "seed", T_UINT, dyn_seed, "7", 0, UINT_MAX, "keys the emission and the noise"),
    NUM("dynamics", "buoyancy", T_DOUBLE, buoyancy, "0.8", -BIG, BIG, "upward acceleration"),
    NUM("dynamics", "drag", T_DOUBLE, drag, "1.5", 0, BIG, "rate k of the linear drag towards the wind"),
    NUM("dynamics", "wind", T_VEC3, wind, "0.3, 0, 0", -BIG, BIG, "wind velocity"),
    NUM("dynamics", "turbulence", T_DOUBLE, turbulence, "0.4", 0, BIG, "curl-noise velocity amplitude"),
    NUM("dynamics", "turb_scale", T_DOUBLE, turb_scale, "0.8", 1e-6, BIG, "curl-noise feature size, > 0"),
    NUM("dynamics", "turb_speed", T_DOUBLE, turb_speed, "0.3", 0, BIG, "how fast the noise field evolves"),
    NUM("dynamics", "world_radius", T_DOUBLE, world_radius, "50", 1e-6, 1e9, "particles farther away die"),
};
#define NKEYS (sizeof s_keys / sizeof s_keys[0])
_Static_assert(NKEYS <= SCENE_MAX_KEYS, "raise SCENE_MAX_KEYS");

/* origin stamps: a file line is its number, a --set comes after every line, in order. */
#define ORIGIN_SET 0x40000000u

/* Sections and keys match without regard to case, as INI users expect ([Camera] is [camera]);
 * the table has no two names that differ only in case. */
static const s_key *s_find(const char *section, const char *key)
{
    for (size_t i = 0; i < NKEYS; i++)
        if (!strcasecmp(s_keys[i].section, section) && !strcasecmp(s_keys[i].key, key))
            return &s_keys[i];
    return NULL;
}

static int s_known_section(const char *section)
{
    for (size_t i = 0; i < NKEYS; i++)
        if (!strcasecmp(s_keys[i].section, section)) return 1;
    return 0;
}

/* Levenshtein distance between a and b, without regard to case, capped at 99 (names are short). */
static int s_distance(const char *a, const char *b)
{
    size_t n = strlen(a), m = strlen(b);
    int row[MSG_MAX + 1];
    if (n >= MSG_MAX || m >= MSG_MAX) return 99;
    for (size_t j = 0; j <= m; j++) row[j] = (int)j;
    for (size_t i = 1; i <= n; i++) {
        int diag = row[0];
        row[0] = (int)i;
        for (size_t j = 1; j <= m; j++) {
            int up = row[j];
            int cost = tolower((unsigned char)a[i - 1]) != tolower((unsigned char)b[j - 1]);
            int best = diag + cost;
            if (up + 1 < best) best = up + 1;
            if (row[j - 1] + 1 < best) best = row[j - 1] + 1;
            row[j] = best;
            diag = up;
        }
    }
    return row[m] < 99 ? row[m] : 99;
}

/* The known name nearest to what was written: "section.key" when key is given, else a section
 * name. NULL when nothing is close enough to be a likely typo (a third of the length, at
 * least 1 edit). */
static const char *s_suggest(const char *section, const char *key, char *buf, size_t buflen)
{
    char want[2 * MSG_MAX];
    if (key) snprintf(want, sizeof want, "%s.%s", section, key);
    else snprintf(want, sizeof want, "%s", section);
    int best = 99;
    int limit = (int)strlen(want) / 3;
    if (limit < 1) limit = 1;
    for (size_t i = 0; i < NKEYS; i++) {
        char name[2 * MSG_MAX];
        if (key) snprintf(name, sizeof name, "%s.%s", s_keys[i].section, s_keys[i].key);
        else snprintf(name, sizeof name, "%s", s_keys[i].section);
        /* The lengths' difference is a lower bound of the distance: a name it puts past the
         * limit cannot be the answer, so the quadratic distance is not computed for it (a long
         * garbage key then costs no more than a short one). */
        int dlen = (int)strlen(want) - (int)strlen(name);
        if (dlen > limit || -dlen > limit) continue;
        int d = s_distance(want, name);
        if (d < best) {
            best = d;
            snprintf(buf, buflen, "%s", name);
        }
    }
    return best <= limit ? buf : NULL;
}

/* For a numbered section past the last of its kind ([mesh9], [light5]): the last one's name in
 * buf, which is a better hint than the nearest name (the first of the kind is as near). NULL
 * for any other section. */
static const char *s_past_last(const char *section, char *buf, size_t buflen)
{
    size_t n = strlen(section), d = n;
    while (d > 0 && isdigit((unsigned char)section[d - 1])) d--;
    if (d == 0 || d == n || n - d > 9) return NULL;
    char name[MSG_MAX];
    int last = 1;
    for (;;) {
        snprintf(name, sizeof name, "%.*s%d", (int)d, section, last + 1);
        if (!s_known_section(name)) break;
        last++;
    }
    if (last == 1 || atoi(section + d) <= last) return NULL;
    snprintf(buf, buflen, "%.*s%d", (int)d, section, last);
    return buf;
}

/* ---- value parsing: each fills msg and returns -1 on error ---- */

static int s_parse_double(const char *tok, double *out, char *msg)
{
    char *end;
    if (!*tok) return snprintf(msg, MSG_MAX, "empty value"), -1;
    double v = strtod(tok, &end);
    if (end == tok || *end) return snprintf(msg, MSG_MAX, "malformed number '%s'", tok), -1;
    /* strtod happily returns NaN and infinities; no key has a use for them */
    if (!isfinite(v)) return snprintf(msg, MSG_MAX, "non-finite number '%s'", tok), -1;
    *out = v;
    return 0;
}

static int s_parse_integer(const char *tok, long long *out, char *msg)
{
    char *end;
    if (!*tok) return snprintf(msg, MSG_MAX, "empty value"), -1;
    errno = 0;
    long long v = strtoll(tok, &end, 10);
    if (end == tok || *end) return snprintf(msg, MSG_MAX, "malformed integer '%s'", tok), -1;
    if (errno == ERANGE) return snprintf(msg, MSG_MAX, "integer overflow '%s'", tok), -1;
    *out = v;
    return 0;
}

static int s_check_range(const s_key *d, double v, const char *tok, char *msg)
{
    if (v >= d->min && v <= d->max) return 0;
    if (d->type == T_DOUBLE || d->type == T_VEC3)
        snprintf(msg, MSG_MAX, "value %s out of range (%g .. %g)", tok, d->min, d->max);
    else
        snprintf(msg, MSG_MAX, "value %s out of range (%.0f .. %.0f)", tok, d->min, d->max);
    return -1;
}

/* Three numbers; each separator is one comma and/or whitespace, so "1,,2" is an error. */
static int s_parse_vec3(const s_key *d, const char *text, vec3_t *out, char *msg)
{
    double c[3];
    const char *p = text;
    for (int i = 0; i < 3; i++) {
        if (i > 0) {
            p += strspn(p, " \t");
            if (*p == ',') p++;
            p += strspn(p, " \t");
        }
        size_t len = strcspn(p, " \t,");
        char tok[64];
        if (len == 0) goto count;
        if (len >= sizeof tok) return snprintf(msg, MSG_MAX, "malformed number '%.*s'", (int)len, p), -1;
        memcpy(tok, p, len);
        tok[len] = '\0';
        if (s_parse_double(tok, &c[i], msg) || s_check_range(d, c[i], tok, msg)) return -1;
        p += len;
    }
    p += strspn(p, " \t");
    if (*p) goto count;
    *out = v3(c[0], c[1], c[2]);
    return 0;
count:
    if (!*text) return snprintf(msg, MSG_MAX, "empty value"), -1;
    snprintf(msg, MSG_MAX, "expected 3 numbers 'x, y, z', got '%s'", text);
    return -1;
}

static int s_parse_bool(const char *tok, int *out, char *msg)
{
    static const char *const yes[] = { "1", "true", "yes", "on" }, *const no[] = { "0", "false", "no", "off" };
    for (size_t i = 0; i < 4; i++) {
        if (!strcasecmp(tok, yes[i])) return *out = 1, 0;
        if (!strcasecmp(tok, no[i])) return *out = 0, 0;
    }
    if (!*tok) return snprintf(msg, MSG_MAX, "empty value"), -1;
    snprintf(msg, MSG_MAX, "expected a boolean (0/1/true/false/yes/no/on/off), got '%s'", tok);
    return -1;
}

static int s_parse_enum(const s_key *d, const char *tok, int *out, char *msg)
{
    char list[96] = "";
    for (int i = 0; d->names[i]; i++) {
        if (!strcmp(tok, d->names[i])) return *out = i, 0;
        snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", i ? "|" : "", d->names[i]);
    }
    if (!*tok) return snprintf(msg, MSG_MAX, "empty value"), -1;
    snprintf(msg, MSG_MAX, "unknown value '%.120s' (expected %s)", tok, list);
    return -1;
}

/* A comma list of d->names (blanks around names allowed, each at most once) into bits. */
static int s_parse_flags(const s_key *d, const char *text, int *out, char *msg)
{
    int bits = 0;
    const char *p = text;
    if (!*text) return snprintf(msg, MSG_MAX, "empty value"), -1;
    for (;;) {
        p += strspn(p, " \t");
        size_t len = strcspn(p, ",");
        size_t tl = len;
        while (tl > 0 && (p[tl - 1] == ' ' || p[tl - 1] == '\t')) tl--;
        int found = -1;
        for (int i = 0; d->names[i]; i++)
            if (strlen(d->names[i]) == tl && !strncmp(p, d->names[i], tl)) found = i;
        if (found < 0) {
            char list[96] = "";
            for (int i = 0; d->names[i]; i++)
                snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", i ? "," : "", d->names[i]);
            return snprintf(msg, MSG_MAX, "unknown layer '%.*s' (expected a comma list of %s)",
                            (int)(tl > 100 ? 100 : tl), p, list), -1;
        }
        if (bits & (1 << found)) return snprintf(msg, MSG_MAX, "'%s' is listed twice", d->names[found]), -1;
        bits |= 1 << found;
        if (!p[len]) break;
        p += len + 1;
    }
    *out = bits;
    return 0;
}

/* Restricted so that the name survives INI quoting rules, metadata and file names unchanged. */
static int s_parse_string(const s_key *d, const char *tok, char *out, char *msg)
{
    size_t len = strlen(tok);
    if (len == 0) return snprintf(msg, MSG_MAX, "empty value"), -1;
    if (len >= d->size) return snprintf(msg, MSG_MAX, "longer than %zu characters", d->size - 1), -1;
    size_t bad = strspn(tok, "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789._-");
    if (bad < len)
        return snprintf(msg, MSG_MAX, "invalid character '%c' in '%s' (allowed: A-Z a-z 0-9 . _ -)",
                        tok[bad], tok), -1;
    memset(out, 0, d->size);
    memcpy(out, tok, len);
    return 0;
}

/* A file path or pattern, empty allowed: no control characters, and nothing that the INI
 * reader would take as a comment or strip (';', '#', blanks at either end). */
static int s_parse_path(const s_key *d, const char *tok, char *msg)
{
    size_t len = strlen(tok);
    if (len >= d->size) return snprintf(msg, MSG_MAX, "longer than %zu characters", d->size - 1), -1;
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)tok[i];
        if (c < 0x20 || c == 0x7f || c == ';' || c == '#')
            return snprintf(msg, MSG_MAX, "character 0x%02x is not allowed in a path", c), -1;
    }
    if (len && (tok[0] == ' ' || tok[len - 1] == ' '))
        return snprintf(msg, MSG_MAX, "a path may not start or end with a blank"), -1;
    return 0;
}

/* Parses text as the value of key d and stores it into s; on error s is untouched. */
static int s_apply(const s_key *d, scene_t *s, const char *text, char *msg)
{
    char *field = (char *)s + d->off;
    long long iv;
    double dv;
    vec3_t vv;
    int bv;
    char sv[sizeof s->name];
    switch (d->type) {
    case T_INT:
    case T_UINT:
        assert(d->size == sizeof(int));
        if (s_parse_integer(text, &iv, msg) || s_check_range(d, (double)iv, text, msg)) return -1;
        if (d->type == T_INT) *(int *)field = (int)iv;
        else *(unsigned *)field = (unsigned)iv;
        return 0;
    case T_DOUBLE:
        assert(d->size == sizeof(double));
        if (s_parse_double(text, &dv, msg) || s_check_range(d, dv, text, msg)) return -1;
        *(double *)field = dv;
        return 0;
    case T_VEC3:
        assert(d->size == sizeof(vec3_t));
        if (s_parse_vec3(d, text, &vv, msg)) return -1;
        *(vec3_t *)field = vv;
        return 0;
    case T_BOOL:
        assert(d->size == sizeof(int));
        if (s_parse_bool(text, &bv, msg)) return -1;
        *(int *)field = bv;
        return 0;
    case T_ENUM:
        assert(d->size == sizeof(int));
        if (s_parse_enum(d, text, &bv, msg)) return -1;
        *(int *)field = bv;
        return 0;
    case T_FLAGS:
        assert(d->size == sizeof(int));
        if (s_parse_flags(d, text, &bv, msg)) return -1;
        *(int *)field = bv;
        return 0;
    case T_STRING:
        assert(d->size <= sizeof sv);
        if (s_parse_string(d, text, sv, msg)) return -1;
        memcpy(field, sv, d->size);
        return 0;
    case T_PATH:
        if (s_parse_path(d, text, msg)) return -1;
        memset(field, 0, d->size);
        memcpy(field, text, strlen(text));
        return 0;
    }
    assert(!"unknown key type");
    return -1;
}

void scene_defaults(scene_t *s)
{
    char msg[MSG_MAX];
    /* zeroed first so that padding and the tail of name compare equal between scenes */
    memset(s, 0, sizeof *s);
    for (size_t i = 0; i < NKEYS; i++) {
        int rc = s_apply(&s_keys[i], s, s_keys[i].def, msg);
        assert(rc == 0 && "a default in s_keys fails its own range");
        (void)rc;
    }
}

/* ---- INI input ---- */

typedef struct {
    scene_t *s;
    const char *name;           /* file name or caller's label, for "NAME:LINE:" */
    const char *pos;            /* the reader's position in the text */
    int line;                   /* physical line last handed to libinih */
    int failed;                 /* our first error, at line fail_line */
    int fail_line;
    int seen[NKEYS];            /* the line that set each key in this text, 0 = not yet */
    char *err;
    size_t errlen;
} s_parser;

static void s_fail(s_parser *p, const char *fmt, ...)
{
    char msg[MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(p->err, p->errlen, "%s:%d: %s", p->name, p->line, msg);
    p->failed = 1;
    p->fail_line = p->line;
}

/* libinih's fgets-style reader. It hands over one whole physical line per call, so that
 * libinih's line count, ours and the file's agree: lines longer than the buffer are refused
 * instead of split. It also catches unknown section headers at their own line, which the
 * handler (only called for key = value lines) could not, and empty sections would never reach. */
static char *s_reader(char *str, int num, void *user)
{
    s_parser *p = user;
    if (p->failed || !*p->pos) return NULL;
    size_t len = strcspn(p->pos, "\n");
    p->line++;
    if (num < 2 || len > (size_t)num - 2) {
        s_fail(p, "line too long (more than %d characters)", num - 2);
        return NULL;
    }
    memcpy(str, p->pos, len);
    str[len] = '\n';
    str[len + 1] = '\0';
    p->pos += len + (p->pos[len] == '\n');

    /* '#' starts a comment as ';' does, also after a value ("fov = 30 # narrow"): libinih
     * only takes ';' inline. As for ';', the '#' must open the line or follow a blank; no
     * value can hold one (names allow only A-Z a-z 0-9 . _ -). */
    for (char *c = str; *c; c++)
        if (*c == '#' && (c == str || c[-1] == ' ' || c[-1] == '\t')) {
            c[0] = '\n';
            c[1] = '\0';
            break;
        }

    const char *h = str;
    if (p->line == 1 && !strncmp(h, "\xEF\xBB\xBF", 3)) h += 3;     /* libinih skips a BOM */
    h += strspn(h, " \t\r");
    const char *close = h[0] == '[' ? strchr(h, ']') : NULL;
    if (close) {
        char section[MSG_MAX];
        snprintf(section, sizeof section, "%.*s", (int)(close - h - 1), h + 1);
        if (!s_known_section(section)) {
            char near[MSG_MAX];
            if (s_past_last(section, near, sizeof near))
                s_fail(p, "unknown section [%s] (the last of its kind is [%s])", section, near);
            else if (s_suggest(section, NULL, near, sizeof near))
                s_fail(p, "unknown section [%s] (did you mean [%s]?)", section, near);
            else
                s_fail(p, "unknown section [%s] (see stf scene --defaults)", section);
            return NULL;
        }
    }
    return str;
}

static int s_handler(void *user, const char *section, const char *key, const char *value)
{
    s_parser *p = user;
    char msg[MSG_MAX];
    if (p->failed) return 1;
    const s_key *d = s_find(section, key);
    if (!d) {
        char near[2 * MSG_MAX];
        if (!*section) s_fail(p, "key '%s' outside any section", key);
        else if (s_suggest(section, key, near, sizeof near))
            s_fail(p, "unknown key '%s' in section [%s] (did you mean `%s`?)", key, section, near);
        else s_fail(p, "unknown key '%s' in section [%s] (see stf scene --defaults)", key, section);
        return 0;
    }
    /* A key given twice is a mistake whichever value was meant: keeping either would hide it. */
    int *seen = &p->seen[d - s_keys];
    if (*seen) {
        s_fail(p, "%s.%s is set again (first set at line %d)", d->section, d->key, *seen);
        return 0;
    }
    *seen = p->line;
    if (s_apply(d, p->s, value, msg)) {
        s_fail(p, "%s.%s: %s", d->section, d->key, msg);
        return 0;
    }
    p->s->origin[d - s_keys] = (unsigned)p->line < ORIGIN_SET ? (unsigned)p->line : ORIGIN_SET - 1;
    return 1;
}

int scene_load_string(scene_t *s, const char *text, const char *name, char *err, size_t errlen)
{
    scene_t tmp = *s;           /* a failed load leaves s as it was */
    s_parser p = { .s = &tmp, .name = name, .pos = text, .err = err, .errlen = errlen };
    snprintf(tmp.origin_file, sizeof tmp.origin_file, "%s", name);
    /* libinih keeps going after a syntax error and returns the first error's line, ours or its */
    int rc = ini_parse_stream(s_reader, &p, s_handler, &p);
    if (rc > 0 && (!p.failed || rc < p.fail_line)) {
        snprintf(err, errlen, "%s:%d: syntax error", name, rc);
        return -1;
    }
    if (p.failed) return -1;
    if (rc < 0) {
        snprintf(err, errlen, "%s: out of memory in the INI parser", name);
        return -1;
    }
    *s = tmp;
    return 0;
}

int scene_load(scene_t *s, const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    if (fstat(fileno(f), &st) == 0 && S_ISDIR(st.st_mode)) {
        fclose(f);
        snprintf(err, errlen, "%s: is a directory, not a scene file", path);
        return -1;
    }
    /* Read up to SCENE_MAX_FILE bytes, stopping at the first NUL: a device or a pipe that
     * never ends (/dev/zero, /dev/urandom) is refused, not read until memory runs out. */
    size_t len = 0, cap = 4096;
    char *text = xmalloc(cap);
    size_t got;
    int nul = 0;
    errno = 0;
    while (!nul && len <= SCENE_MAX_FILE && (got = fread(text + len, 1, cap - len - 1, f)) > 0) {
        nul = memchr(text + len, '\0', got) != NULL;
        len += got;
        if (cap - len - 1 == 0) text = xrealloc(text, cap *= 2);
    }
    int bad = ferror(f) ? (errno ? errno : EIO) : 0;
    fclose(f);
    text[len] = '\0';
    int rc = -1;
    if (bad) snprintf(err, errlen, "%s: read error: %s", path, strerror(bad));
    else if (nul) snprintf(err, errlen, "%s: contains a NUL byte", path);
    else if (len > SCENE_MAX_FILE)
        snprintf(err, errlen, "%s: longer than %u bytes: not a scene file", path, SCENE_MAX_FILE);
    else rc = scene_load_string(s, text, path, err, errlen);
    free(text);
    return rc;
}

int scene_set(scene_t *s, const char *assignment, char *err, size_t errlen)
{
    char msg[MSG_MAX], key[MSG_MAX];
    const char *eq = strchr(assignment, '=');
    if (!eq) {
        snprintf(err, errlen, "--set %s: expected section.key=value", assignment);
        return -1;
    }
    const char *k0 = assignment + strspn(assignment, " \t"), *k1 = eq;
    while (k1 > k0 && (k1[-1] == ' ' || k1[-1] == '\t')) k1--;
    snprintf(key, sizeof key, "%.*s", (int)(k1 - k0), k0);

    const s_key *d = NULL;
    char *dot = strchr(key, '.');
    if (dot) {
        *dot = '\0';
        d = s_find(key, dot + 1);
        *dot = '.';
    }
    if (!d) {
        char near[2 * MSG_MAX];
        if (dot) {
            *dot = '\0';
            if (s_past_last(key, near, sizeof near)) {
                *dot = '.';
                snprintf(err, errlen,
                         "--set %s: unknown section `%.*s` (the last of its kind is `%s`)", key,
                         (int)(dot - key), key, near);
                return -1;
            }
            const char *hit = s_suggest(key, dot + 1, near, sizeof near);
            *dot = '.';
            if (hit) {
                snprintf(err, errlen, "--set %s: unknown key (did you mean `%s`?)", key, near);
                return -1;
            }
        }
        snprintf(err, errlen, "--set %s: unknown key (keys are section.key: stf scene --defaults)",
                 key);
        return -1;
    }
    const char *v0 = eq + 1 + strspn(eq + 1, " \t");
    size_t vlen = strlen(v0);
    while (vlen > 0 && (v0[vlen - 1] == ' ' || v0[vlen - 1] == '\t')) vlen--;
    char *value = xmalloc(vlen + 1);
    memcpy(value, v0, vlen);
    value[vlen] = '\0';
    int rc = s_apply(d, s, value, msg);
    if (rc) snprintf(err, errlen, "--set %s: %s", key, msg);
    else if (s->origin_sets < ORIGIN_SET - 1) s->origin[d - s_keys] = ORIGIN_SET + ++s->origin_sets;
    free(value);
    return rc;
}

/* Formats a cross-key error, prefixed like a bad value of whichever of the NULL-ended
 * "section.key" names was set last. Returns -1. */
static int s_invalid(const scene_t *s, char *err, size_t errlen, const char *const *keys,
                     const char *fmt, ...)
{
    char msg[MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    unsigned latest = 0;
    const char *blame = NULL;
    for (; *keys; keys++) {
        char sec[MSG_MAX];
        const char *dot = strchr(*keys, '.');
        assert(dot);
        snprintf(sec, sizeof sec, "%.*s", (int)(dot - *keys), *keys);
        const s_key *d = s_find(sec, dot + 1);
        assert(d && "s_invalid names a key that does not exist");
        if (s->origin[d - s_keys] > latest) {
            latest = s->origin[d - s_keys];
            blame = *keys;
        }
    }
    if (latest >= ORIGIN_SET) snprintf(err, errlen, "--set %s: %s", blame, msg);
    else if (latest > 0) snprintf(err, errlen, "%s:%u: %s", s->origin_file, latest, msg);
    else snprintf(err, errlen, "%s", msg);
    return -1;
}

#define KEYS(...) (const char *const[]){__VA_ARGS__, NULL}

static int s_v3_same(vec3_t a, vec3_t b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

/* The first of a mesh section's keys whose value is not its default, or NULL. */
static const char *s_mesh_key_set(const scene_mesh_t *m)
{
    scene_t *d = xmalloc(sizeof *d);
    scene_defaults(d);
    const scene_mesh_t *z = &d->mesh[0];
    const char *key = m->holdout != z->holdout             ? "holdout"
                      : !s_v3_same(m->pos, z->pos)          ? "position"
                      : !s_v3_same(m->scale, z->scale)      ? "scale"
                      : !s_v3_same(m->rotate, z->rotate)    ? "rotate"
                      : !s_v3_same(m->color, z->color)      ? "color"
                                                            : NULL;
    free(d);
    return key;
}

int scene_validate(const scene_t *s, char *err, size_t errlen)
{
    vec3_t view = v3_sub(s->cam_look, s->cam_pos);
    if (s->first > s->last)
        return s_invalid(s, err, errlen, KEYS("anim.first", "anim.last"),
                         "anim.first (%d) is after anim.last (%d)", s->first, s->last);
    /* The 4D map stores times as float: frames must stay several float steps apart (2^-21
     * relative), or two history steps would share one time stamp. */
    if ((s->start_time * s->fps + s->last) > 0x1p21)
        return s_invalid(s, err, errlen, KEYS("anim.start_time", "anim.fps", "anim.last"),
                         "anim.start_time * anim.fps + anim.last exceeds %g: frame times "
                         "would be too close for the 4D map's float time stamps", 0x1p21);
    if (v3_len(view) == 0)
        return s_invalid(s, err, errlen, KEYS("camera.look_at", "camera.position"),
                         "camera.look_at equals camera.position");
    if (v3_len(v3_cross(v3_norm(view), v3_norm(s->cam_up))) < 1e-9)
        return s_invalid(s, err, errlen, KEYS("camera.up", "camera.look_at", "camera.position"),
                         "camera.up is zero or parallel to the view direction");
    if (s->teepee_enabled && s->teepee_radius <= 0)
        return s_invalid(s, err, errlen, KEYS("teepee.radius", "teepee.enabled"),
                         "teepee.radius must be > 0 when teepee.enabled = 1");
    if (s->sphere_enabled && s->sphere_radius <= 0)
        return s_invalid(s, err, errlen, KEYS("sphere.radius", "sphere.enabled"),
                         "sphere.radius must be > 0 when sphere.enabled = 1");
    if (s->source == SCENE_SOURCE_FILES) {
        char msg[MSG_MAX];
        if (!s->particles[0])
            return s_invalid(s, err, errlen, KEYS("gas.source", "gas.particles"),
                             "gas.source = files needs gas.particles (a CSV, PLY or VDB path pattern)");
        if (args_check_pattern(s->particles, msg, sizeof msg))
            return s_invalid(s, err, errlen, KEYS("gas.particles", "gas.source"), "gas.particles: %s", msg);
        size_t n = strlen(s->particles);
        if (n < 4 || (strcasecmp(s->particles + n - 4, ".csv") && strcasecmp(s->particles + n - 4, ".ply") &&
                      strcasecmp(s->particles + n - 4, ".vdb")))
            return s_invalid(s, err, errlen, KEYS("gas.particles", "gas.source"),
                             "gas.particles %s: the extension must be .csv, .ply or .vdb", s->particles);
    }
    if (s->target_error > 0 && s->max_spp < s->min_spp)
        return s_invalid(s, err, errlen, KEYS("render.max_spp", "render.min_spp", "render.target_error"),
                         "render.max_spp (%d) is below render.min_spp (%d) with render.target_error set",
                         s->max_spp, s->min_spp);
    /* A particle cache named but not read would render the built-in dynamics without a word. */
    if (s->source != SCENE_SOURCE_FILES && s->particles[0])
        return s_invalid(s, err, errlen, KEYS("gas.particles", "gas.source"),
                         "gas.particles is set but gas.source is dynamics, so the files would "
                         "not be read: add gas.source = files (--set gas.source=files), or "
                         "leave gas.particles out");
    /* A mesh section given placement, colour or holdout but no file has no mesh, and a
     * holdout the user asked for would be left out without a word. Values against the
     * defaults, not whether a key was written, so that `stf scene --defaults` (every key, no
     * file) reads back. */
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        if (s->mesh[i].file[0]) continue;
        const char *key = s_mesh_key_set(&s->mesh[i]);
        if (!key) continue;
        char sec[16], name[32];
        scene_mesh_section(i, sec, sizeof sec);
        snprintf(name, sizeof name, "%s.%s", sec, key);
        return s_invalid(s, err, errlen, KEYS(name), "%s is set but %s.file is empty, so there is "
                         "no mesh: add %s.file = PATH.obj, or leave [%s] out", name, sec, sec, sec);
    }
    if (s->deep && (s->passes & ~SCENE_PASS_BEAUTY))
        return s_invalid(s, err, errlen, KEYS("image.passes", "image.deep"),
                         "image.deep = 1 writes only R G B A Z ZBack: image.passes must be beauty");
    /* The adaptive rounds accumulate only the flat pixel, so a deep file would be left empty. */
    if (s->deep && s->target_error > 0)
        return s_invalid(s, err, errlen, KEYS("render.target_error", "image.deep"),
                         "image.deep = 1 needs uniform sampling: render.target_error must be 0 "
                         "(set render.spp instead)");
    /* eq. 3 is the chance that a ray in the cylinder hits a particle; rp > R breaks it. The
     * analytic mode does not count particles in a cylinder of radius R (R only widens its
     * search), so there rp > R is allowed. */
    if (s->transmittance == SCENE_TRANS_CYLINDER && s->rp > s->R)
        return s_invalid(s, err, errlen, KEYS("gas.rp", "gas.R", "render.transmittance"),
                         "gas.rp (%g) exceeds gas.R (%g) with render.transmittance = cylinder",
                         s->rp, s->R);
    return 0;
}

/* ---- INI output ---- */

typedef struct { char *p; size_t len, cap; } s_buf;

static void s_printf(s_buf *b, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(b->p + b->len, b->cap - b->len, fmt, ap);
    va_end(ap);
    assert(n >= 0);
    if ((size_t)n >= b->cap - b->len) {
        while ((size_t)n >= b->cap - b->len) b->cap *= 2;
        b->p = xrealloc(b->p, b->cap);
        va_start(ap, fmt);
        vsnprintf(b->p + b->len, b->cap - b->len, fmt, ap);
        va_end(ap);
    }
    b->len += (size_t)n;
}

/* The shortest %g form that reads back to the same double: exact round trip, readable text. */
static void s_put_double(s_buf *b, double v)
{
    char t[40];
    for (int prec = 15; prec <= 17; prec++) {
        snprintf(t, sizeof t, "%.*g", prec, v);
        if (strtod(t, NULL) == v) break;
    }
    s_printf(b, "%s", t);
}

static void s_put_value(s_buf *b, const s_key *d, const scene_t *s)
{
    const char *field = (const char *)s + d->off;
    const vec3_t *v = (const vec3_t *)field;
    switch (d->type) {
    case T_INT: s_printf(b, "%d", *(const int *)field); break;
    case T_UINT: s_printf(b, "%u", *(const unsigned *)field); break;
    case T_BOOL: s_printf(b, "%d", *(const int *)field != 0); break;
    case T_DOUBLE: s_put_double(b, *(const double *)field); break;
    case T_STRING: case T_PATH: s_printf(b, "%s", field); break;
    case T_ENUM: s_printf(b, "%s", d->names[*(const int *)field]); break;
    case T_FLAGS:
        for (int i = 0, first = 1; d->names[i]; i++)
            if (*(const int *)field & (1 << i)) {
                s_printf(b, "%s%s", first ? "" : ",", d->names[i]);
                first = 0;
            }
        break;
    case T_VEC3:
        s_put_double(b, v->x);
        s_printf(b, ", ");
        s_put_double(b, v->y);
        s_printf(b, ", ");
        s_put_double(b, v->z);
        break;
    }
}

static void s_put_range(s_buf *b, const s_key *d)
{
    switch (d->type) {
    case T_INT:
    case T_UINT: s_printf(b, "%.0f .. %.0f", d->min, d->max); break;
    case T_DOUBLE: s_printf(b, "%g .. %g", d->min, d->max); break;
    case T_VEC3: s_printf(b, "x, y, z each %g .. %g", d->min, d->max); break;
    case T_BOOL: s_printf(b, "0/1/true/false/yes/no/on/off"); break;
    case T_STRING: s_printf(b, "1-%zu of A-Z a-z 0-9 . _ -", d->size - 1); break;
    case T_PATH: s_printf(b, "a path of up to %zu characters, no ; or #", d->size - 1); break;
    case T_ENUM:
        for (int i = 0; d->names[i]; i++) s_printf(b, "%s%s", i ? "|" : "", d->names[i]);
        break;
    case T_FLAGS:
        s_printf(b, "a comma list of ");
        for (int i = 0; d->names[i]; i++) s_printf(b, "%s%s", i ? ", " : "", d->names[i]);
        break;
    }
}

/* Every key of s as INI text, with a "; help (range)" line above each key if help is set. */
static char *s_format(const scene_t *s, int help)
{
    s_buf b = { xmalloc(4096), 0, 4096 };
    b.p[0] = '\0';
    if (help) s_printf(&b, "; spacetime-farm scene: every key with its default\n");
    for (size_t i = 0; i < NKEYS; i++) {
        const s_key *d = &s_keys[i];
        if (i == 0 || strcmp(d->section, s_keys[i - 1].section))
            s_printf(&b, "%s[%s]\n", i > 0 || help ? "\n" : "", d->section);
        if (help) {
            s_printf(&b, "; %s (", d->help);
            s_put_range(&b, d);
            s_printf(&b, ")\n");
        }
        s_printf(&b, "%s = ", d->key);
        s_put_value(&b, d, s);
        s_printf(&b, "\n");
    }
    return b.p;
}

void scene_print_defaults(FILE *out)
{
    scene_t s;
    scene_defaults(&s);
    char *text = s_format(&s, 1);
    fputs(text, out);
    free(text);
}

int scene_map_paths(scene_t *s, scene_path_fn_t fn, void *ctx)
{
    for (size_t i = 0; i < sizeof s_keys / sizeof s_keys[0]; i++) {
        const s_key *k = &s_keys[i];
        if (k->type != T_PATH) continue;
        char name[64];
        snprintf(name, sizeof name, "%s.%s", k->section, k->key);
        int rc = fn(ctx, name, (char *)s + k->off, k->size);
        if (rc) return rc;
    }
    return 0;
}

char *scene_to_ini(const scene_t *s)
{
    return s_format(s, 0);
}

void scene_hash(const scene_t *s, char out[SCENE_HASH_LEN + 1])
{
    /* The frame range is the job's, not the picture's: a longer animation of the same scene
     * has the same frames. */
    scene_t c = *s;
    c.first = c.last = 0;
    char *text = s_format(&c, 0);
    uint64_t h = 0xcbf29ce484222325ull;     /* FNV-1a, 64 bits */
    for (const unsigned char *p = (const unsigned char *)text; *p; p++) {
        h ^= *p;
        h *= 0x100000001b3ull;
    }
    free(text);
    snprintf(out, SCENE_HASH_LEN + 1, "%016llx", (unsigned long long)h);
}

void scene_mesh_section(int i, char *out, size_t outlen)
{
    if (i == 0) snprintf(out, outlen, "mesh");
    else snprintf(out, outlen, "mesh%d", i + 1);
}

int scene_meshes(const scene_t *s)
{
    int n = 0;
    for (int i = 0; i < SCENE_MAX_MESHES; i++) n += s->mesh[i].file[0] != 0;
    return n;
}
