/* rng.h: counter-based random numbers. A stream is a pure function of its key
 * (seed, frame, pixel, sample for the renderer; seed, particle, step for the dynamics), so any
 * tiling, any order and any process draw the same numbers (Cycles-style deterministic seeding). */
#ifndef STF_RNG_H
#define STF_RNG_H
#include <stdint.h>

typedef struct {
    uint64_t key;
    uint64_t ctr;
} rng_t;

/* SplitMix64's finalizer: a bijective 64-bit mix with good avalanche. */
static inline uint64_t rng_mix(uint64_t z)
{
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

/* Keys a stream on four integers; different tuples give unrelated streams. */
static inline void rng_init(rng_t *r, uint64_t seed, uint64_t a, uint64_t b, uint64_t c)
{
    uint64_t k = rng_mix(seed);
    k = rng_mix(k ^ a);
    k = rng_mix(k ^ b);
    k = rng_mix(k ^ c);
    r->key = k;
    r->ctr = 0;
}

static inline uint64_t rng_u64(rng_t *r) { return rng_mix(r->key ^ rng_mix(r->ctr++)); }

/* Uniform double in [0, 1): the top 53 bits. */
static inline double rng_uniform(rng_t *r) { return (double)(rng_u64(r) >> 11) * 0x1.0p-53; }

#endif
