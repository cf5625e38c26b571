/* meshes.c: Embree 3 behind meshes.h. Embree's C API needs no shim; every call that can fail is
 * followed by rtcGetDeviceError, and its error callback keeps the message. */
#include "worker/meshes.h"
#include "common/xalloc.h"
#include <embree3/rtcore.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct meshes_device {
    RTCDevice dev;
    char last[256];         /* the last error message Embree gave */
};

struct meshes {
    RTCScene scene;
    vec3_t color[SCENE_MAX_MESHES];     /* by geometry id, which is the section */
    int holdout[SCENE_MAX_MESHES];
};

static void s_on_error(void *user, enum RTCError code, const char *str)
{
    meshes_device_t *d = user;
    snprintf(d->last, sizeof d->last, "Embree error %d: %s", (int)code, str ? str : "");
}

/* 0 if the device has no error pending, else -1 with its message. */
static int s_check(meshes_device_t *d, const char *what, char *err, size_t errlen)
{
    enum RTCError e = rtcGetDeviceError(d->dev);
    if (e == RTC_ERROR_NONE) return 0;
    snprintf(err, errlen, "%s: %s", what, d->last[0] ? d->last : "Embree failed");
    return -1;
}

meshes_device_t *meshes_device_new(char *err, size_t errlen)
{
    meshes_device_t *d = xcalloc(1, sizeof *d);
    /* One build thread: a job's scene is built once while the render threads wait, and one
     * thread builds the same tree in every process, so that every worker traces the same. */
    d->dev = rtcNewDevice("threads=1,set_affinity=0");
    if (!d->dev) {
        snprintf(err, errlen, "cannot create the Embree device (error %d)", (int)rtcGetDeviceError(NULL));
        free(d);
        return NULL;
    }
    rtcSetDeviceErrorFunction(d->dev, s_on_error, d);
    return d;
}

void meshes_device_free(meshes_device_t *d)
{
    if (!d) return;
    rtcReleaseDevice(d->dev);
    free(d);
}

meshes_t *meshes_new(meshes_device_t *d, const scene_t *s, const mesh_set_t *ms, char *err,
                     size_t errlen)
{
    meshes_t *m = xcalloc(1, sizeof *m);
    d->last[0] = 0;
    m->scene = rtcNewScene(d->dev);
    if (!m->scene || s_check(d, "cannot create the Embree scene", err, errlen)) goto fail;
    /* Robust: a ray through the shared edge of two triangles hits one of them. */
    rtcSetSceneFlags(m->scene, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(m->scene, RTC_BUILD_QUALITY_HIGH);
    for (unsigned i = 0; i < SCENE_MAX_MESHES; i++) {
        const scene_mesh_t *sm = &s->mesh[i];
        const mesh_t *me = &ms->m[i];
        if (!sm->file[0]) continue;
        char sec[16];
        scene_mesh_section((int)i, sec, sizeof sec);
        if (!me->nt) {
            snprintf(err, errlen, "[%s] has a file but its JOB brought no triangles", sec);
            goto fail;
        }
        RTCGeometry g = rtcNewGeometry(d->dev, RTC_GEOMETRY_TYPE_TRIANGLE);
        if (!g) {
            s_check(d, "cannot create an Embree geometry", err, errlen);
            goto fail;
        }
        float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                           3 * sizeof(float), me->nv);
        unsigned *ix = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                               3 * sizeof(unsigned), me->nt);
        if (!v || !ix) {
            rtcReleaseGeometry(g);
            s_check(d, "cannot allocate the Embree buffers", err, errlen);
            if (!err[0]) snprintf(err, errlen, "cannot allocate the Embree buffers");
            goto fail;
        }
        if (mesh_place(sm, me, v, err, errlen)) {    /* a JOB's meshes, not the master's */
            rtcReleaseGeometry(g);
            goto fail;
        }
        memcpy(ix, me->tri, 3 * sizeof(unsigned) * me->nt);
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(m->scene, g, i);
        rtcReleaseGeometry(g);
        if (s_check(d, "cannot attach a mesh to the Embree scene", err, errlen)) goto fail;
        m->color[i] = sm->color;
        m->holdout[i] = sm->holdout;
    }
    rtcCommitScene(m->scene);
    if (s_check(d, "cannot build the Embree scene", err, errlen)) goto fail;
    return m;
fail:
    meshes_free(m);
    return NULL;
}

void meshes_free(meshes_t *m)
{
    if (!m) return;
    if (m->scene) rtcReleaseScene(m->scene);
    free(m);
}

static void s_ray(struct RTCRay *r, vec3_t o, vec3_t d, double tmax)
{
    r->org_x = (float)o.x;
    r->org_y = (float)o.y;
    r->org_z = (float)o.z;
    r->dir_x = (float)d.x;
    r->dir_y = (float)d.y;
    r->dir_z = (float)d.z;
    r->tnear = (float)MESHES_EPS;
    r->tfar = tmax < FLT_MAX ? (float)tmax : INFINITY;
    r->time = 0;
    r->mask = UINT32_MAX;
    r->id = 0;
    r->flags = 0;
}

int meshes_intersect(const meshes_t *m, vec3_t o, vec3_t d, double tmax, geom_hit_t *hit)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    s_ray(&rh.ray, o, d, tmax);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(m->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || !(rh.ray.tfar < tmax)) return 0;
    unsigned id = rh.hit.geomID < SCENE_MAX_MESHES ? rh.hit.geomID : 0;
    vec3_t n = v3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    double len = v3_len(n);
    if (!(len > 0)) return 0;
    n = v3_scale(n, 1.0 / len);
    hit->t = rh.ray.tfar;
    hit->n = v3_dot(n, d) > 0 ? v3_scale(n, -1) : n;   /* two-sided: towards the ray's origin */
    hit->albedo = m->color[id];
    hit->holdout = m->holdout[id];
    return 1;
}

int meshes_occluded(const meshes_t *m, vec3_t o, vec3_t d, double dist)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    s_ray(&r, o, d, dist);
    rtcOccluded1(m->scene, &ctx, &r);
    return r.tfar == -INFINITY;
}
