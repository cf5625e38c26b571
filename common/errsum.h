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
 * to a multiple of 2^-64. */
void errsum_add_value(errsum_t *a, double v);

/* The sum as a double. */
double errsum_value(errsum_t a);

#endif
