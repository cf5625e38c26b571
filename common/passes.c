/* passes.c: the per-pixel channel layout of a scene's frames (passes.h). */
#include "common/passes.h"
#include <assert.h>
#include <math.h>

void passes_layout(const scene_t *s, passes_t *p)
{
    int n = 4;
    p->gas = -1;
    p->z = -1;
    if (s->passes & SCENE_PASS_GAS) {
        p->gas = n;
        n += 4;
    }
    if (s->passes & SCENE_PASS_Z) p->z = n++;
    p->nflat = n;
    p->deep = -1;
    p->deep_bins = 0;
    if (s->deep) {
        p->deep = n;
        p->deep_bins = s->deep_samples;
        n += s->deep_samples * PASSES_BIN + PASSES_SURFACE;
    }
    p->channels = n;
}

int passes_deep_samples(const passes_t *p, const float *px, float *out)
{
    /* Below this transmittance nothing behind can show (less than one part in 1e7). */
    const double T_MIN = 1e-7;
    int n = 0;
    double Tb = 1;                  /* the transmittance in front of the bin */
    float zback = -INFINITY;
    for (int b = 0; b < p->deep_bins && Tb > T_MIN; b++) {
        const float *q = px + b * PASSES_BIN;
        if (!(q[4] <= q[5])) continue;              /* no march point in the bin */
        double T = q[3] < Tb ? q[3] : Tb;
        float *o = out + n * 6;
        for (int c = 0; c < 3; c++) o[c] = (float)(q[c] / Tb);
        double a = 1 - T / Tb;
        o[3] = (float)(a < 0 ? 0 : a > 1 ? 1 : a);
        o[4] = q[4];
        o[5] = q[5];
        Tb = T;
        if (o[3] == 0 && q[0] == 0 && q[1] == 0 && q[2] == 0) continue;   /* adds nothing */
        zback = q[5];
        n++;
    }
    const float *sf = px + p->deep_bins * PASSES_BIN;
    if (Tb > T_MIN && sf[3] > 0) {
        float *o = out + n * 6;
        for (int c = 0; c < 3; c++) o[c] = (float)(sf[c] / Tb);
        double a = sf[3] / Tb;
        o[3] = (float)(a > 1 ? 1 : a);
        /* A hard surface: Z = ZBack, behind the last gas sample. */
        o[4] = o[5] = sf[4] > zback ? sf[4] : zback;
        n++;
    }
    return n;
}

const char *passes_channel_name(const passes_t *p, int c)
{
    static const char *const beauty[4] = {"R", "G", "B", "A"};
    static const char *const gas[4] = {"gas.R", "gas.G", "gas.B", "gas.A"};
    assert(c >= 0 && c < p->nflat);
    if (c < 4) return beauty[c];
    if (p->gas >= 0 && c >= p->gas && c < p->gas + 4) return gas[c - p->gas];
    if (c == p->z) return "Z";
    return "?";
}
