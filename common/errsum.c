/* errsum.c: exact fixed-point sums of squared-error estimates (errsum.h). */
#include "common/errsum.h"
#include <math.h>

void errsum_add(errsum_t *a, errsum_t b)
{
    uint64_t lo = a->lo + b.lo, carry = lo < b.lo;
    uint64_t hi = a->hi + carry;
    int over = hi < a->hi;
    if (!over) {
        hi += b.hi;
        over = hi < b.hi;
    }
    a->lo = over ? UINT64_MAX : lo;
    a->hi = over ? UINT64_MAX : hi;
}

double errsum_value(errsum_t a)
{
    return (double)a.hi + ldexp((double)a.lo, -64);
}
