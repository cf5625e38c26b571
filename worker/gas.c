/* gas.c: eq. 3, eq. 4, the section-5 time weights, the phase function and the analytic kernel
 * line integral. Everything is in double and written so that extreme inputs give finite values. */
#include "worker/gas.h"
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <string.h>
#include <pthread.h>
#include <stdatomic.h>

/* The erf table: x in [0, S_ERF_MAX] at S_ERF_N points a unit; beyond it erf is 1 to within
 * erfc(6) = 2e-17. Each interval holds the cubic Hermite interpolant of erf and its derivative
 * 2/sqrt(pi) exp(-x^2) at its ends, as coefficients in u = the position within the interval, so
 * that an evaluation is one Horner step per degree. It errs by at most h^4/384 max|erf^(4)| <
 * 1e-10. */
#define S_ERF_MAX 6
#define S_ERF_N 128
static double s_erf_c[S_ERF_MAX * S_ERF_N + 1][4];

/* The exp table: exp(-x) for x in [0, S_EXP_MAX) as exp(-i/S_EXP_N) times the degree-5 Taylor
 * polynomial of exp(-u), u = x - i/S_EXP_N in [0, 1/S_EXP_N), exact in double (S_EXP_N is a
 * power of 2): relative error u^6/720 < 1.3e-12, far below what the float positions carry.
 * Beyond the table (and for negative or NaN x) it is libm's exp. */
#define S_EXP_MAX 16
#define S_EXP_N 32
static double s_exp_t[S_EXP_MAX * S_EXP_N];

static pthread_once_t s_tables_once = PTHREAD_ONCE_INIT;
static atomic_int s_tables_ready;       /* set once the tables are filled: skips pthread_once */

static void s_tables_init(void)
{
    for (int i = 0; i < S_EXP_MAX * S_EXP_N; i++) s_exp_t[i] = exp(-(double)i / S_EXP_N);
    for (int i = 0; i <= S_ERF_MAX * S_ERF_N; i++) {
        double x0 = (double)i / S_ERF_N, x1 = (double)(i + 1) / S_ERF_N;
        double y0 = erf(x0), y1 = erf(x1);
        double d0 = 2.0 / sqrt(M_PI) * exp(-x0 * x0) / S_ERF_N;    /* per table step */
        double d1 = 2.0 / sqrt(M_PI) * exp(-x1 * x1) / S_ERF_N;
        /* Hermite: y0 h00 + d0 h10 + y1 h01 + d1 h11, collected by powers of u. */
        s_erf_c[i][0] = y0;
        s_erf_c[i][1] = d0;
        s_erf_c[i][2] = 3 * (y1 - y0) - 2 * d0 - d1;
        s_erf_c[i][3] = 2 * (y0 - y1) + d0 + d1;
    }
    atomic_store_explicit(&s_tables_ready, 1, memory_order_release);
}

/* erf(x) from the filled table. */
static inline double s_erf(double x)
{
    double ax = fabs(x);
    if (!(ax < S_ERF_MAX)) return isnan(x) ? x : copysign(1.0, x);
    double f = ax * S_ERF_N;
    int i = (int)f;
    double u = f - i;
    const double *c = s_erf_c[i];
    return copysign(((c[3] * u + c[2]) * u + c[1]) * u + c[0], x);
}

/* exp(-x) from the filled table. */
static inline double s_exp_neg(double x)
{
    if (!(x >= 0.0 && x < S_EXP_MAX)) return exp(-x);
    double f = x * S_EXP_N;
    int i = (int)f;
    double u = (f - i) * (1.0 / S_EXP_N);
    double p = 1.0 - u * (1.0 - u * (1.0 / 2 - u * (1.0 / 6 - u * (1.0 / 24 - u * (1.0 / 120)))));
    return s_exp_t[i] * p;
}

/* Fills the tables on first use, from any thread. */
static inline void s_tables(void)
{
    if (!atomic_load_explicit(&s_tables_ready, memory_order_acquire)) pthread_once(&s_tables_once, s_tables_init);
}

/* ---- Four terms at once ---------------------------------------------------------------------
 * GCC's and Clang's vector extensions give elementwise IEEE operations, so a lane computes
 * the bits of the scalar functions above (-ffp-contract=off: no fused multiply-add); the table
 * rows are read whole and transposed. Lanes the scalar code sends elsewhere (libm's exp, erfc)
 * are flagged and recomputed by it. The helpers take vectors through pointers (passing them by
 * value would depend on the clone's ABI); they are always inlined. */
typedef double s_v4d __attribute__((vector_size(4 * sizeof(double))));
typedef long long s_v4l __attribute__((vector_size(4 * sizeof(long long))));
typedef int s_v4i __attribute__((vector_size(4 * sizeof(int))));
#define S_INLINE static inline __attribute__((always_inline))

/* *r = m ? a : b, lane by lane (m all ones or all zeros). */
S_INLINE void s_sel4(s_v4d *r, const s_v4l *m, const s_v4d *a, const s_v4d *b)
{
    s_v4l x, y;
    memcpy(&x, a, sizeof x);
    memcpy(&y, b, sizeof y);
    x = (x & *m) | (y & ~*m);
    memcpy(r, &x, sizeof *r);
}

/* *r = s_erf(*x), lane by lane. */
S_INLINE void s_erf4(s_v4d *r, const s_v4d *x)
{
    const s_v4l sign = (s_v4l){0} + LLONG_MIN;
    const s_v4d zero = {0}, one = zero + 1.0;
    s_v4l xb;
    memcpy(&xb, x, sizeof xb);
    s_v4l ab = xb & ~sign;
    s_v4d ax, f;
    memcpy(&ax, &ab, sizeof ax);
    s_v4l in = ax < S_ERF_MAX, num = *x == *x;
    s_sel4(&f, &in, &ax, &zero);
    f = f * S_ERF_N;
    s_v4i i = __builtin_convertvector(f, s_v4i);
    s_v4d u = f - __builtin_convertvector(i, s_v4d);
    s_v4d w[4];
    memcpy(&w[0], s_erf_c[i[0]], sizeof w[0]);
    memcpy(&w[1], s_erf_c[i[1]], sizeof w[1]);
    memcpy(&w[2], s_erf_c[i[2]], sizeof w[2]);
    memcpy(&w[3], s_erf_c[i[3]], sizeof w[3]);
    s_v4d t0 = __builtin_shufflevector(w[0], w[1], 0, 4, 2, 6);
    s_v4d t1 = __builtin_shufflevector(w[0], w[1], 1, 5, 3, 7);
    s_v4d t2 = __builtin_shufflevector(w[2], w[3], 0, 4, 2, 6);
    s_v4d t3 = __builtin_shufflevector(w[2], w[3], 1, 5, 3, 7);
    s_v4d c0 = __builtin_shufflevector(t0, t2, 0, 1, 4, 5), c2 = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
    s_v4d c1 = __builtin_shufflevector(t1, t3, 0, 1, 4, 5), c3 = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
    s_v4d e = ((c3 * u + c2) * u + c1) * u + c0, beyond, out;
    /* Beyond the table: 1, or the NaN itself; then copysign(out, x) (copysign(x, x) is x). */
    s_sel4(&beyond, &num, &one, x);
    s_sel4(&out, &in, &e, &beyond);
    s_v4l ob;
    memcpy(&ob, &out, sizeof ob);
    ob = (ob & ~sign) | (xb & sign);
    memcpy(r, &ob, sizeof *r);
}

/* *r = s_exp_neg(*x), lane by lane, for lanes in [0, S_EXP_MAX). */
S_INLINE void s_exp_neg4(s_v4d *r, const s_v4d *x)
{
    s_v4d f = *x * S_EXP_N;
    s_v4i i = __builtin_convertvector(f, s_v4i);
    s_v4d u = (f - __builtin_convertvector(i, s_v4d)) * (1.0 / S_EXP_N);
    s_v4d p = 1.0 - u * (1.0 - u * (1.0 / 2 - u * (1.0 / 6 - u * (1.0 / 24 - u * (1.0 / 120)))));
    s_v4d t = {s_exp_t[i[0]], s_exp_t[i[1]], s_exp_t[i[2]], s_exp_t[i[3]]};
    *r = t * p;
}

/* The functions with four-lane loops are compiled for x86-64-v4 (AVX-512), AVX2 and the
 * baseline, and the loader picks one (GCC's target_clones); each lane's operations are the
 * same IEEE ones on every one. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define S_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define S_CLONES
#endif

double gas_eq3_depth(double N, double rp, double R)
{
    if (N <= 0.0 || rp <= 0.0) return 0.0;
    double q = rp / R;                  /* R -> 0 gives +inf: an opaque cylinder */
    return N * q * q;
}

double gas_transmittance(double depth)
{
    /* The exp table's (relative error < 1.3e-12) where the depth is in it, libm's elsewhere:
     * every march point and every shadowed surface sample takes one, and libm's exp was 3 % of
     * a frame. */
    s_tables();
    return s_exp_neg(depth);
}

double gas_eq3_transmittance(double N, double rp, double R)
{
    /* exp(-inf) = 0 and exp of a huge negative is 0, never NaN. */
    return exp(-gas_eq3_depth(N, rp, R));
}

S_CLONES double gas_eq4_density(const float *d2, int n, int nk, double k2)
{
    if (n <= 0 || nk <= 0) return 0.0;
    /* Each term in [0, 1] becomes an integer multiple of 2^-56 (rounded down; at most 64 terms
     * cannot overflow), so that the sum does not depend on the order of the neighbours, which
     * each search finds in its own order. */
    _Static_assert(GAS_MAX_K <= 64, "2^56 x 64 terms must fit in 64 bits");
    if (n > GAS_MAX_K) return NAN;
    s_tables();
    uint64_t sum = 0;
    int i = 0;
    /* Four terms at once; a lane beyond the exp table takes s_exp_neg (libm's exp). */
    for (; i + 4 <= n; i += 4) {
        s_v4d x = {k2 * (double)d2[i], k2 * (double)d2[i + 1], k2 * (double)d2[i + 2],
                   k2 * (double)d2[i + 3]}, xe, e;
        s_v4l in = (x >= 0.0) & (x < S_EXP_MAX);
        const s_v4d zero = {0};
        s_sel4(&xe, &in, &x, &zero);
        s_exp_neg4(&e, &xe);
        for (int l = 0; l < 4; l++) {
            double t = in[l] ? e[l] : s_exp_neg(x[l]);
            if (!(t >= 0.0 && t <= 1.0)) return NAN;    /* a NaN or negative squared distance */
            sum += (uint64_t)(t * 0x1p56);
        }
    }
    for (; i < n; i++) {
        double e = s_exp_neg(k2 * (double)d2[i]);
        if (!(e >= 0.0 && e <= 1.0)) return NAN;
        sum += (uint64_t)(e * 0x1p56);
    }
    return sqrt(k2 / M_PI) * ((double)sum * 0x1p-56) / nk;
}

double gas_time_weight(double age, double dt, int H)
{
    if (age < 0.0 || age >= H * dt) return 0.0;
    return 1.0 / ((age + dt) * log1p((double)H));
}

int gas_time_sample(double u, double dt, int H, double *age_out)
{
    if (H <= 1) {
        if (age_out) *age_out = u * dt;
        return 0;
    }
    /* expm1 keeps the small-u end exact: age = dt ((H+1)^u - 1); the step does not need dt,
     * so a zero dt cannot divide 0 by 0. */
    double steps = expm1(u * log1p((double)H));
    if (age_out) *age_out = dt * steps;
    /* The step is found against gas_time_bounds' values (the same expression, so the same
     * bits), so that it is the renderer's gas_time_step exactly: mathematically floor(steps),
     * as (H + 1)^u >= j + 1 when u >= ln(j + 1) / ln(H + 1); within an ulp or so of a bound the
     * rounded steps may still read as the step below. */
    double L = log1p((double)H);
    int j = 0;
    while (j + 1 < H && u >= log1p((double)(j + 1)) / L) j++;
    return j;
}

void gas_time_bounds(int H, double *c)
{
    double L = log1p((double)H);
    c[0] = 0.0;
    for (int j = 1; j < H; j++) c[j] = log1p((double)j) / L;
    c[H] = 1.0;
}

double gas_step_probability(int j, int H)
{
    if (j < 0 || j >= H) return 0.0;
    return log((j + 2.0) / (j + 1.0)) / log1p((double)H);
}

double gas_phase_hg(double cos_theta, double g)
{
    double d = 1.0 + g * g - 2.0 * g * cos_theta;
    return (1.0 - g * g) / (4.0 * M_PI * d * sqrt(d));
}

double gas_erf(double x)
{
    s_tables();
    return s_erf(x);
}

S_CLONES double gas_erf_sum(const double *amp, const double *a, const double *e0, size_t n, double x)
{
    s_tables();
    /* Two running sums, even and odd terms, so that the additions do not wait on each other;
     * the terms come four at a time from vector lanes, added in the same order. */
    double s0 = 0, s1 = 0;
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s_v4d A, B, E, v, er;
        memcpy(&A, amp + i, sizeof A);
        memcpy(&B, a + i, sizeof B);
        memcpy(&E, e0 + i, sizeof E);
        v = x - B;
        s_erf4(&er, &v);
        s_v4d t = A * (er - E);
        s0 += t[0];
        s1 += t[1];
        s0 += t[2];
        s1 += t[3];
    }
    for (; i + 1 < n; i += 2) {
        s0 += amp[i] * (s_erf(x - a[i]) - e0[i]);
        s1 += amp[i + 1] * (s_erf(x - a[i + 1]) - e0[i + 1]);
    }
    if (i < n) s0 += amp[i] * (s_erf(x - a[i]) - e0[i]);
    return s0 + s1;
}

/* The squared distance from the line of a segment [0, len] of a point whose projection on it is
 * s and whose squared distance from the segment (clamped to its ends) is d2, as the capsule
 * searches report them; never negative. */
static inline double s_line_h2(double d2, double s, double len)
{
    double c = s < 0 ? 0 : (s > len ? len : s), ds = s - c;
    double h2 = d2 - ds * ds;
    return h2 > 0 ? h2 : 0;
}

static inline double s_kernel_amp(double h2, double k2)
{
    return 0.5 * s_exp_neg(k2 * h2);
}

/* gas_kernel_line_integral with sqrt(k2) given and the erf table filled. */
static inline double s_line_integral(double h2, double b, double s0, double s1, double k2, double sk)
{
    double a0 = sk * (s0 - b), a1 = sk * (s1 - b);
    double diff;
    if (a0 > 3.0 && a1 > 3.0)           /* both far right: erf ~ 1, cancellation */
        diff = erfc(a0) - erfc(a1);
    else if (a0 < -3.0 && a1 < -3.0)    /* both far left: erf ~ -1 */
        diff = erfc(-a1) - erfc(-a0);
    else
        diff = s_erf(a1) - s_erf(a0);
    return s_kernel_amp(h2, k2) * diff;
}

double gas_kernel_line_integral(double h2, double b, double s0, double s1, double k2)
{
    s_tables();
    return s_line_integral(h2, b, s0, s1, k2, sqrt(k2));
}

/* One hit's term of gas_kernel_segment_sum. */
static inline double s_segment_term(float s, float d2, double len, double k2, double sk)
{
    return s_line_integral(s_line_h2(d2, s, len), s, 0.0, len, k2, sk);
}


S_CLONES double gas_kernel_segment_sum(const float *s, const float *d2, const uint32_t *pos, size_t n,
                                       double len, double k2)
{
    s_tables();
    const double sk = sqrt(k2);
    double sum = 0;
    size_t k = 0;
    /* Four terms at once, summed in order: the same bits as one at a time. */
    for (; k + 4 <= n; k += 4) {
        size_t i0 = pos ? pos[k] : k, i1 = pos ? pos[k + 1] : k + 1, i2 = pos ? pos[k + 2] : k + 2,
               i3 = pos ? pos[k + 3] : k + 3;
        s_v4d b = {s[i0], s[i1], s[i2], s[i3]}, dd = {d2[i0], d2[i1], d2[i2], d2[i3]};
        /* s_line_h2 */
        const s_v4d zero = {0}, vlen = zero + len;
        s_v4l neg = b < 0, past = b > len;
        s_v4d c, h2, xe, e, e1, e0;
        s_sel4(&c, &past, &vlen, &b);
        s_sel4(&c, &neg, &zero, &c);
        s_v4d ds = b - c, h2r = dd - ds * ds;
        s_v4l pos2 = h2r > 0;
        s_sel4(&h2, &pos2, &h2r, &zero);
        /* s_line_integral over [0, len] */
        s_v4d a0 = sk * (0.0 - b), a1 = sk * (len - b), x = k2 * h2;
        s_v4l odd = ((a0 > 3.0) & (a1 > 3.0)) | ((a0 < -3.0) & (a1 < -3.0)) | ~((x >= 0.0) & (x < S_EXP_MAX));
        s_sel4(&xe, &odd, &zero, &x);
        s_exp_neg4(&e, &xe);
        s_erf4(&e1, &a1);
        s_erf4(&e0, &a0);
        s_v4d term = 0.5 * e * (e1 - e0);
        if (odd[0] | odd[1] | odd[2] | odd[3]) {
            size_t ii[4] = {i0, i1, i2, i3};
            double t[4] = {term[0], term[1], term[2], term[3]};
            for (int l = 0; l < 4; l++) {
                if (odd[l]) t[l] = s_segment_term(s[ii[l]], d2[ii[l]], len, k2, sk);
                sum += t[l];
            }
            continue;
        }
        sum += term[0];
        sum += term[1];
        sum += term[2];
        sum += term[3];
    }
    for (; k < n; k++) {
        size_t i = pos ? pos[k] : k;
        /* The search gives the distance to the clamped segment; the integral needs the
         * distance to the line. */
        sum += s_segment_term(s[i], d2[i], len, k2, sk);
    }
    return sum;
}

double gas_kernel_passed(double amp, double e0)
{
    return amp * (1.0 - e0);
}

vec3_t gas_ambient_light(vec3_t zenith, vec3_t horizon, double ambient)
{
    return v3_scale(v3_add(zenith, horizon), 0.5 * ambient);
}

double gas_kernel_amp(double h2, double k2)
{
    return s_kernel_amp(h2, k2);
}

S_CLONES void gas_kernel_pieces(double *amp, double *a, double *e0, size_t n, double len, double k2)
{
    s_tables();
    const double sk = sqrt(k2);
    size_t i = 0;
    /* Four hits at once; a lane beyond the exp table takes s_kernel_amp (libm's exp). */
    for (; i + 4 <= n; i += 4) {
        s_v4d dd, b, c, h2, xe, e, na, er;
        memcpy(&dd, amp + i, sizeof dd);
        memcpy(&b, a + i, sizeof b);
        /* s_line_h2 */
        const s_v4d zero = {0}, vlen = zero + len;
        s_v4l neg = b < 0, past = b > len;
        s_sel4(&c, &past, &vlen, &b);
        s_sel4(&c, &neg, &zero, &c);
        s_v4d ds = b - c, h2r = dd - ds * ds;
        s_v4l pos2 = h2r > 0;
        s_sel4(&h2, &pos2, &h2r, &zero);
        s_v4d x = k2 * h2;
        s_v4l in = (x >= 0.0) & (x < S_EXP_MAX);
        s_sel4(&xe, &in, &x, &zero);
        s_exp_neg4(&e, &xe);
        s_v4d A = 0.5 * e, sa = sk * b;
        na = -sa;
        s_erf4(&er, &na);
        for (int l = 0; l < 4; l++) if (!in[l]) A[l] = s_kernel_amp(h2[l], k2);
        memcpy(amp + i, &A, sizeof A);
        memcpy(a + i, &sa, sizeof sa);
        memcpy(e0 + i, &er, sizeof er);
    }
    for (; i < n; i++) {
        amp[i] = s_kernel_amp(s_line_h2(amp[i], a[i], len), k2);
        a[i] = sk * a[i];
        e0[i] = s_erf(-a[i]);
    }
}

double gas_analytic_depth(double sum, double k2, double rp)
{
    return k2 * rp * rp * sum;
}

double gas_falloff(double dl, double dmin)
{
    double d = dl > dmin ? dl : dmin;
    return 1.0 / (d * d);
}

double gas_eq1_lit(double intensity, double T, double falloff, double cos_theta, double g)
{
    return intensity * T * falloff * gas_phase_hg(cos_theta, g);
}

double gas_eq1_weight(double Te, double tau, double rho, double h)
{
    return Te * tau * rho * h;
}
