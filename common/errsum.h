/* errsum.h: exact sums of squared-error estimates, so that a frame's error (stf:error) is the
 * same bits whatever order its tiles and pixels were added in: 128-bit fixed point with 64
 * fraction bits, saturating. */
#ifndef STF_ERRSUM_H
#define STF_ERRSUM_H
#include <stdint.h>

typedef struct {
    uint64_t lo, hi;        /* the value is hi + lo 2^-64; both UINT64_MAX once saturated */
} errsum_t;

/* A value added counts as at most this (NaN too), so that the sum of 2^24 of them fits. */
#define ERRSUM_VALUE_MAX 0x1p40

/* a += b, saturating. */
void errsum_add(errsum_t *a, errsum_t b);

/* a += v for v >= 0 (clamped to [0, ERRSUM_VALUE_MAX], NaN counting as the most), rounded down
 * to a multiple of 2^-64. Inline, once a pixel: a cast and a product by 2^64, both exact here,
 * rather than floor and ldexp calls. */
static inline void errsum_add_value(errsum_t *a, double v)
{
    if (!(v <= ERRSUM_VALUE_MAX)) v = ERRSUM_VALUE_MAX;
    if (!(v > 0)) return;
    uint64_t whole = (uint64_t)v;
    errsum_t b = {(uint64_t)((v - (double)whole) * 0x1p64), whole};
    errsum_add(a, b);
}

/* The sum as a double. */
double errsum_value(errsum_t a);

#endif
