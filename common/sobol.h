/* sobol.h: Owen-scrambled Sobol points for the renderer's camera samples (the hash-based
 * scrambling of Burley, "Practical Hash-based Owen Scrambling", JCGT 2020): a sequence per key
 * whose first 2^k points are
 * stratified in every 1D projection and in the 2D ones of dimensions (0, 1), (0, 2) and (1, 2),
 * so that a pixel's samples stay stratified however many it takes, in rounds or at once. */
#ifndef STF_SOBOL_H
#define STF_SOBOL_H
#include <stdint.h>

#define SOBOL_DIMS 4

/* Point index of the sequence keyed on key[d] (the scramble of dimension d): its SOBOL_DIMS
 * coordinates in [0, 1) into out. */
void sobol_owen(uint32_t index, const uint32_t key[SOBOL_DIMS], double out[SOBOL_DIMS]);

#endif
