/* passes.h: the channels of a frame besides its beauty, as the scene asks for them
 * (image.passes, later image.deep): how many floats a pixel carries from the renderer to the
 * file, where each layer sits among them, and the EXR name of each channel. The renderer, the
 * wire (RESULT's channel count) and the writer all take the layout from here. */
#ifndef STF_PASSES_H
#define STF_PASSES_H
#include "common/scene.h"

#define PASSES_MAX_CHANNELS 512     /* floats per pixel on the wire, beauty included */

typedef struct {
    int channels;           /* floats per pixel: 4 (R G B A) + the extras below */
    int gas;                /* offset of gas.R gas.G gas.B gas.A, or -1 */
    int z;                  /* offset of Z, or -1 */
    int nflat;              /* channels written to a flat EXR: channels[0 .. nflat) */
    int deep;               /* offset of the deep bins, or -1 (then no flat file is written) */
    int deep_bins;          /* image.deep_samples */
} passes_t;

/* With image.deep, a pixel carries deep_bins bins of the gas along the eye ray, front to back,
 * each PASSES_BIN floats, then the surface behind (PASSES_SURFACE floats), all averaged over
 * the pixel's samples:
 *   bin:     L.r L.g L.b  the gas's radiance from the bin's stretch, as it reaches the eye
 *            T            the transmittance from the eye to the bin's far end
 *            z0 z1        the nearest and farthest march point in the bin (z0 > z1: empty)
 *   surface: C.r C.g C.b  T x the radiance behind the gas (a surface, or the drawn sky)
 *            cover        T x its coverage (1 for a surface or the drawn sky, 0 for open sky
 *                         or a holdout)
 *            z            the nearest surface distance (inf: none)
 * passes_deep_samples turns this into the deep samples of the pixel. */
#define PASSES_BIN 6
#define PASSES_SURFACE 5

/* The layout of scene s. */
void passes_layout(const scene_t *s, passes_t *p);

/* The deep samples (IMAGE_DEEP_CHANNELS floats each: R G B A Z ZBack, premultiplied) of one
 * pixel whose deep channels start at px, into out (room for deep_bins + 1 samples): the bins
 * that hold gas, each with A = 1 - T / T_before and colour L / T_before, and the surface last.
 * Composited front to back (over) they give the flat pixel, sum of L plus the surface's C, with
 * alpha 1 - T + cover. Returns the number of samples, sorted and non-overlapping. */
int passes_deep_samples(const passes_t *p, const float *px, float *out);

/* The EXR name of flat channel c (0 <= c < p->nflat): "R", "gas.A", "Z", ... */
const char *passes_channel_name(const passes_t *p, int c);

#endif
