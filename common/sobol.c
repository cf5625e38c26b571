/* sobol.c: Owen-scrambled Sobol points (sobol.h). Direction numbers: dimension 0 is
 * van der Corput, 1-3 are Joe and Kuo's (new-joe-kuo-6.21201, d = 2..4). */
#include "common/sobol.h"
#include <pthread.h>
#include <string.h>

static const uint32_t s_dirs[SOBOL_DIMS][32] = {
    {0x80000000u, 0x40000000u, 0x20000000u, 0x10000000u, 0x08000000u, 0x04000000u, 0x02000000u, 0x01000000u, 0x00800000u, 0x00400000u, 0x00200000u, 0x00100000u, 0x00080000u, 0x00040000u, 0x00020000u, 0x00010000u, 0x00008000u, 0x00004000u, 0x00002000u, 0x00001000u, 0x00000800u, 0x00000400u, 0x00000200u, 0x00000100u, 0x00000080u, 0x00000040u, 0x00000020u, 0x00000010u, 0x00000008u, 0x00000004u, 0x00000002u, 0x00000001u},
    {0x80000000u, 0xc0000000u, 0xa0000000u, 0xf0000000u, 0x88000000u, 0xcc000000u, 0xaa000000u, 0xff000000u, 0x80800000u, 0xc0c00000u, 0xa0a00000u, 0xf0f00000u, 0x88880000u, 0xcccc0000u, 0xaaaa0000u, 0xffff0000u, 0x80008000u, 0xc000c000u, 0xa000a000u, 0xf000f000u, 0x88008800u, 0xcc00cc00u, 0xaa00aa00u, 0xff00ff00u, 0x80808080u, 0xc0c0c0c0u, 0xa0a0a0a0u, 0xf0f0f0f0u, 0x88888888u, 0xccccccccu, 0xaaaaaaaau, 0xffffffffu},
    {0x80000000u, 0xc0000000u, 0x60000000u, 0x90000000u, 0xe8000000u, 0x5c000000u, 0x8e000000u, 0xc5000000u, 0x68800000u, 0x9cc00000u, 0xee600000u, 0x55900000u, 0x80680000u, 0xc09c0000u, 0x60ee0000u, 0x90550000u, 0xe8808000u, 0x5cc0c000u, 0x8e606000u, 0xc5909000u, 0x6868e800u, 0x9c9c5c00u, 0xeeee8e00u, 0x5555c500u, 0x8000e880u, 0xc0005cc0u, 0x60008e60u, 0x9000c590u, 0xe8006868u, 0x5c009c9cu, 0x8e00eeeeu, 0xc5005555u},
    {0x80000000u, 0xc0000000u, 0x20000000u, 0x50000000u, 0xf8000000u, 0x74000000u, 0xa2000000u, 0x93000000u, 0xd8800000u, 0x25400000u, 0x59e00000u, 0xe6d00000u, 0x78080000u, 0xb40c0000u, 0x82020000u, 0xc3050000u, 0x208f8000u, 0x51474000u, 0xfbea2000u, 0x75d93000u, 0xa0858800u, 0x914e5400u, 0xdbe79e00u, 0x25db6d00u, 0x58800080u, 0xe54000c0u, 0x79e00020u, 0xb6d00050u, 0x800800f8u, 0xc00c0074u, 0x200200a2u, 0x50050093u},
};

/* The four dimensions of a point go through the same integer operations side by side, in the
 * lanes of one vector (GCC's vector extension; SSE2 in the baseline, wider where the renderer's
 * clones inline this). Lane d computes what a scalar loop over d would: the same bits. */
_Static_assert(SOBOL_DIMS == 4, "one lane a dimension");
typedef uint32_t s_v4u __attribute__((vector_size(SOBOL_DIMS * sizeof(uint32_t))));

static inline s_v4u s_reverse(s_v4u x)
{
    x = (x << 16) | (x >> 16);
    x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
    x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
    x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
    return ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
}

/* Burley's nested uniform scramble of a value given with its bits reversed: a hash whose bit b
 * depends only on bits <= b of its input, so that each digit of the value is permuted
 * depending on the digits above it (Owen scrambling in base 2); the result is reversed back. */
static inline s_v4u s_scramble_reversed(s_v4u x, s_v4u seed)
{
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return s_reverse(x);
}

/* s_tab[b][x]: for each dimension (a lane), the XOR of its direction numbers 8b .. 8b + 7
 * selected by the bits of x, bit-reversed (the scramble works on reversed values), so that a
 * point takes four lookups instead of a loop over 32 bits. Filled once, before any thread reads
 * it. */
static s_v4u s_tab[4][256];
static pthread_once_t s_once = PTHREAD_ONCE_INIT;

static void s_fill(void)
{
    for (int b = 0; b < 4; b++)
        for (int x = 0; x < 256; x++) {
            s_v4u v = {0, 0, 0, 0};
            for (int d = 0; d < SOBOL_DIMS; d++)
                for (int k = 0; k < 8; k++)
                    if (x >> k & 1) v[d] ^= s_dirs[d][8 * b + k];
            s_tab[b][x] = s_reverse(v);
        }
}

void sobol_owen(uint32_t index, const uint32_t key[SOBOL_DIMS], double out[SOBOL_DIMS])
{
    pthread_once(&s_once, s_fill);
    /* The points in order: every prefix of 2^k is a net already, and each dimension's own
     * scramble decorrelates them (Burley's index shuffle is left out: it buys nothing for one
     * pixel's sequence, and it cost a scramble a sample, 4 % of a frame at 16 spp). */
    uint32_t i = index;
    s_v4u v = s_tab[0][i & 255] ^ s_tab[1][i >> 8 & 255] ^ s_tab[2][i >> 16 & 255] ^ s_tab[3][i >> 24];
    s_v4u k;
    memcpy(&k, key, sizeof k);
    v = s_scramble_reversed(v, k);
    for (int d = 0; d < SOBOL_DIMS; d++) out[d] = (double)v[d] * 0x1p-32;
}
