/* test_gas.c: eq. 3, eq. 4, the time weights, the phase function and the analytic kernel
 * integral against hand-computed values, closed forms and quadrature, including extreme inputs. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include "worker/gas.h"
#include "common/rng.h"

static void test_eq3_by_hand(void **state)
{
    (void)state;
    /* N = 4, rp = 0.1, R = 0.5: depth 4 * 0.04 = 0.16, transmittance e^-0.16. */
    assert_float_equal(gas_eq3_depth(4, 0.1, 0.5), 0.16, 1e-15);
    assert_float_equal(gas_eq3_transmittance(4, 0.1, 0.5), 0.8521437889662113, 1e-15);
    /* The paper's attenuation f(N) = 1 - e^{-N (rp/R)^2} is one minus it. */
    assert_float_equal(1.0 - gas_eq3_transmittance(1, 1, 1), 1.0 - exp(-1.0), 1e-15);
}

static void test_eq3_extremes(void **state)
{
    (void)state;
    assert_true(gas_eq3_transmittance(0, 0.1, 0.5) == 1.0);         /* N = 0 */
    assert_true(gas_eq3_transmittance(0, 0.1, 0.0) == 1.0);         /* N = 0, R -> 0: not NaN */
    assert_true(gas_eq3_transmittance(1, 0.1, 0.0) == 0.0);         /* R -> 0: opaque */
    assert_true(gas_eq3_transmittance(1, 0.1, 1e-300) == 0.0);
    assert_float_equal(gas_eq3_transmittance(1e6, 0.1, 1e300), 1.0, 1e-15); /* huge R */
    double T = gas_eq3_transmittance(1e4, 1, 1);                    /* optical depth 1e4 */
    assert_true(T == 0.0 && !isnan(T));
    assert_true(gas_eq3_transmittance(1e300, 1e300, 1e-300) == 0.0);
}

static void test_eq4_by_hand(void **state)
{
    (void)state;
    float d2a[2] = {0.0f, 0.1f};
    /* sqrt(2/pi) (1 + e^-0.2) / 2 */
    assert_float_equal(gas_eq4_density(d2a, 2, 2, 2.0), 0.7255685940691451, 1e-7);
    float d2b[3] = {0.01f, 0.04f, 0.09f};
    assert_float_equal(gas_eq4_density(d2b, 3, 3, 5.0), 1.012444068840314, 1e-6);
    assert_true(gas_eq4_density(d2a, 0, 0, 2.0) == 0.0);              /* no neighbours */
    /* One particle at the point: the kernel's peak sqrt(k2 / pi). */
    float z = 0.0f;
    assert_float_equal(gas_eq4_density(&z, 1, 1, 7.0), sqrt(7.0 / M_PI), 1e-12);
}

/* The searches find the neighbours in their own orders: eq. 4 gives the same bits for every
 * order (here all 40320 of 8 neighbours), and 64 unit terms (the most) do not overflow. */
static void test_eq4_any_order(void **state)
{
    (void)state;
    const float base[8] = {0.3f, 0.01f, 0.7f, 0.0f, 0.25f, 0.3f, 1e-7f, 0.05f};
    int perm[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    float d2[8];
    for (int i = 0; i < 8; i++) d2[i] = base[i];
    double ref = gas_eq4_density(d2, 8, 8, 12.0);
    double plain = 0;                   /* the formula in double, in one order */
    for (int i = 0; i < 8; i++) plain += exp(-12.0 * base[i]);
    assert_float_equal(ref, sqrt(12.0 / M_PI) * plain / 8, 1e-15);
    for (int count = 0;; count++) {     /* the next permutation, lexicographically */
        for (int i = 0; i < 8; i++) d2[i] = base[perm[i]];
        assert_true(gas_eq4_density(d2, 8, 8, 12.0) == ref);
        int i = 6;
        while (i >= 0 && perm[i] > perm[i + 1]) i--;
        if (i < 0) {
            assert_int_equal(count + 1, 40320);
            break;
        }
        int j = 7;
        while (perm[j] < perm[i]) j--;
        int x = perm[i]; perm[i] = perm[j]; perm[j] = x;
        for (int a = i + 1, b = 7; a < b; a++, b--) { x = perm[a]; perm[a] = perm[b]; perm[b] = x; }
    }
    float zeros[GAS_MAX_K] = {0};
    assert_float_equal(gas_eq4_density(zeros, GAS_MAX_K, GAS_MAX_K, 1.0), sqrt(1.0 / M_PI), 1e-15);
}

static void test_eq4_extremes(void **state)
{
    (void)state;
    float d2[4] = {0.0f, 0.0f, 1.0f, 100.0f};   /* includes particles at the point itself */
    for (double k2 = 1e-8; k2 <= 1e8; k2 *= 10) {
        double rho = gas_eq4_density(d2, 4, 4, k2);
        assert_true(isfinite(rho) && rho >= 0.0);
        /* Two of four particles at distance 0: at least half the peak, at most the peak. */
        assert_true(rho >= 0.5 * sqrt(k2 / M_PI) * (1 - 1e-12));
        assert_true(rho <= sqrt(k2 / M_PI) * (1 + 1e-12));
    }
}

static void test_time_weights(void **state)
{
    (void)state;
    const double dt = 1.0 / 24;
    /* Up to the largest history the map can hold (PSET_MAX_STEPS = 64). */
    const int Hs[] = {1, 2, 3, 4, 5, 10, 20, 40, 64};
    for (size_t c = 0; c < sizeof Hs / sizeof Hs[0]; c++) {
        int H = Hs[c];
        /* Finite at te = tc (age 0), decreasing with age, zero outside the window. */
        double w0 = gas_time_weight(0.0, dt, H);
        assert_true(isfinite(w0) && w0 > 0);
        assert_float_equal(w0, 1.0 / (dt * log(H + 1.0)), 1e-12 * w0);
        assert_true(gas_time_weight(0.5 * dt, dt, H) < w0);
        assert_true(gas_time_weight(H * dt, dt, H) == 0.0);
        assert_true(gas_time_weight(-1e-9, dt, H) == 0.0);
        /* Normalized: midpoint quadrature of the weight over [0, H dt). */
        int m = 200000;
        double sum = 0;
        for (int i = 0; i < m; i++) sum += gas_time_weight((i + 0.5) * H * dt / m, dt, H);
        assert_float_equal(sum * H * dt / m, 1.0, 1e-6);
        /* The discrete step probabilities sum to 1 and match the continuous weight. */
        double ps = 0;
        for (int j = 0; j < H; j++) {
            /* Each is the weight's integral over its step, dt ln((j+2)/(j+1)) / (dt ln(H+1)). */
            assert_float_equal(gas_step_probability(j, H), log((j + 2.0) / (j + 1.0)) / log(H + 1.0), 1e-14);
            ps += gas_step_probability(j, H);
        }
        assert_float_equal(ps, 1.0, 1e-12);
        /* Inverse CDF: u -> age has the weight as density; check the step histogram. */
        int counts[64] = {0};
        int n = 200000;
        rng_t r;
        rng_init(&r, 1, 2, 3, (uint64_t)H);
        for (int i = 0; i < n; i++) {
            double age;
            int j = gas_time_sample(rng_uniform(&r), dt, H, &age);
            assert_true(j >= 0 && j < H);
            assert_true(age >= 0 && age < H * dt * (1 + 1e-12));
            counts[j]++;
        }
        for (int j = 0; j < H; j++) {
            double p = gas_step_probability(j, H);
            double sigma = sqrt(p * (1 - p) / n);
            assert_true(fabs((double)counts[j] / n - p) < 5 * sigma + 1e-12);
        }
    }
    /* H = 1 pays nothing: always step 0. */
    assert_int_equal(gas_time_sample(0.999999, dt, 1, NULL), 0);
    /* u = 0 is te = tc exactly. */
    double age;
    assert_int_equal(gas_time_sample(0.0, dt, 5, &age), 0);
    assert_true(age == 0.0);
}

static void test_phase(void **state)
{
    (void)state;
    assert_float_equal(gas_phase_hg(0.3, 0.0), 1.0 / (4 * M_PI), 1e-15);
    for (double g = -0.9; g <= 0.9; g += 0.3) {
        /* Integrates to 1 over the sphere: 2 pi int_{-1}^{1} p(mu) dmu. */
        int m = 200000;
        double sum = 0;
        for (int i = 0; i < m; i++) sum += gas_phase_hg(-1 + (i + 0.5) * 2.0 / m, g);
        assert_float_equal(2 * M_PI * sum * 2.0 / m, 1.0, 1e-4);
        /* Mean cosine is g. */
        double mc = 0;
        for (int i = 0; i < m; i++) {
            double mu = -1 + (i + 0.5) * 2.0 / m;
            mc += mu * gas_phase_hg(mu, g);
        }
        assert_float_equal(2 * M_PI * mc * 2.0 / m, g, 1e-3);
    }
}

/* Simpson quadrature of the kernel sqrt(k2/pi) exp(-k2 (h2 + (s-b)^2)) over [s0, s1]. */
static double s_kernel_quad(double h2, double b, double s0, double s1, double k2)
{
    int m = 20000;
    double hstep = (s1 - s0) / m, sum = 0;
    for (int i = 0; i <= m; i++) {
        double s = s0 + i * hstep;
        double f = sqrt(k2 / M_PI) * exp(-k2 * (h2 + (s - b) * (s - b)));
        sum += f * (i == 0 || i == m ? 1 : (i % 2 ? 4 : 2));
    }
    return sum * hstep / 3;
}

static void test_line_integral(void **state)
{
    (void)state;
    double cases[][5] = {
        {0.0, 0.5, 0.0, 1.0, 10.0}, {0.04, 0.2, 0.0, 2.0, 12.0}, {0.01, -0.3, 0.0, 1.0, 50.0},
        {0.0, 0.0, 0.5, 0.6, 1.0},  {0.09, 3.0, 0.0, 1.0, 1.0},  {0.0, -2.0, 0.0, 1.0, 4.0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        double *c = cases[i];
        double a = gas_kernel_line_integral(c[0], c[1], c[2], c[3], c[4]);
        double q = s_kernel_quad(c[0], c[1], c[2], c[3], c[4]);
        assert_float_equal(a, q, 1e-9 + 1e-7 * q);
    }
    /* Over the whole line it is exp(-k2 h2). */
    for (double k2 = 1e-8; k2 <= 1e8; k2 *= 100) {
        double L = 1e3 / sqrt(k2);
        double v = gas_kernel_line_integral(0.3 / k2, 0.0, -L, L, k2);
        assert_float_equal(v, exp(-0.3), 1e-12);
    }
    /* Far tails (both arguments large and of one sign) keep their relative precision: the
     * erfc form against quadrature where plain erf differences would cancel to 0. */
    double far = gas_kernel_line_integral(0.0, 0.0, 5.0, 5.5, 1.0);
    double qf = s_kernel_quad(0.0, 0.0, 5.0, 5.5, 1.0);
    assert_true(far > 0);
    assert_float_equal(far, qf, 1e-6 * qf);
    double farl = gas_kernel_line_integral(0.0, 0.0, -5.5, -5.0, 1.0);
    assert_float_equal(farl, qf, 1e-6 * qf);
}

/* The table erf against libm's on a dense grid (every table cell, inside and on its knots),
 * and at the special values. */
static void test_erf_table(void **state)
{
    (void)state;
    double worst = 0;
    for (int i = -700000; i <= 700000; i++) {
        double x = i * 1e-5 + 1e-7 * (i % 7);
        double e = fabs(gas_erf(x) - erf(x));
        if (e > worst) worst = e;
    }
    assert_true(worst < 1e-10);
    assert_true(gas_erf(0.0) == 0.0 && gas_erf(6.0) == 1.0 && gas_erf(-1e300) == -1.0);
    assert_true(gas_erf(INFINITY) == 1.0 && gas_erf(-INFINITY) == -1.0 && isnan(gas_erf(NAN)));
}

/* The table exp behind eq. 4 and the kernel amplitude, against libm's: relative error on a
 * dense grid over the table (every cell, inside and on its knots) and past it, and the
 * values eq. 4 must refuse. */
static void test_exp_table(void **state)
{
    (void)state;
    double worst = 0;
    for (int i = 0; i <= 2000000; i++) {
        double x = i * 1e-5 + 1e-7 * (i % 7);   /* 0 .. 20, past the table's end at 16 */
        double want = 0.5 * exp(-x), e = fabs(gas_kernel_amp(x, 1.0) - want) / want;
        if (e > worst) worst = e;
    }
    assert_true(worst < 2e-12);
    assert_true(gas_kernel_amp(0.0, 3.0) == 0.5 && gas_kernel_amp(1e300, 1e300) == 0.0);
    assert_true(gas_kernel_amp(-1.0, 1.0) == 0.5 * exp(1.0));   /* outside the table: libm */
    float bad[2] = {0.5f, -0.25f}, nan1[1] = {NAN};
    assert_true(isnan(gas_eq4_density(bad, 2, 2, 1.0)) && isnan(gas_eq4_density(nan1, 1, 1, 1.0)));
    float one[1] = {0.75f};             /* one neighbour, checked against libm */
    assert_float_equal(gas_eq4_density(one, 1, 1, 2.0), sqrt(2.0 / M_PI) * exp(-1.5), 1e-15);
}

/* The march's sum (two lanes) against the scalar formula, with the even and the odd terms
 * summed apart as it documents: the same bits, for arguments inside and outside the table, of
 * both signs, and an odd count; a NaN argument makes the sum NaN. */
static void test_erf_sum(void **state)
{
    (void)state;
    enum { N = 41 };
    double amp[N], a[N], e0[N];
    uint32_t r = 12345;
    for (int i = 0; i < N; i++) {
        r = r * 1664525u + 1013904223u;
        amp[i] = (r >> 8) * 0x1p-24;
        a[i] = ((double)(r >> 8) * 0x1p-24 - 0.5) * 20.0;  /* x - a spans -10 .. 10 */
        e0[i] = gas_erf(-a[i]);
    }
    for (int m = 0; m <= N; m++) {
        for (double x = -4.0; x <= 4.0; x += 0.37) {
            double s0 = 0, s1 = 0;
            for (int i = 0; i < m; i++) {
                double t = amp[i] * (gas_erf(x - a[i]) - e0[i]);
                if (i & 1) s1 += t;
                else s0 += t;
            }
            assert_true(gas_erf_sum(amp, a, e0, (size_t)m, x) == s0 + s1);
        }
    }
    a[3] = NAN;
    assert_true(isnan(gas_erf_sum(amp, a, e0, N, 0.5)));
}

/* gas_kernel_segment_sum, four hits at a time in the machine's widest clone, is the sum in
 * order of gas_kernel_line_integral over the segment, bit for bit: for every count (the lanes
 * left over), through a position list, and with hits that take the scalar paths (erfc when
 * both ends lie far on one side, libm's exp beyond the table, a NaN). */
static void test_segment_sum(void **state)
{
    (void)state;
    enum { N = 43 };
    float s[N], d2[N];
    uint32_t pos[N];
    const double len = 1.7, k2 = 12;
    rng_t r;
    rng_init(&r, 9, 0, 0, 0);
    for (int i = 0; i < N; i++) {
        s[i] = (float)(rng_uniform(&r) * 3.6 - 0.95);     /* up to 0.95 past either end */
        d2[i] = (float)(rng_uniform(&r) * 0.75);
        pos[i] = (uint32_t)((i * 17) % N);
    }
    s[5] = -2.5f;                       /* both ends far right of it: erfc */
    s[22] = 4.5f;                       /* both far left */
    d2[9] = 2.0f;                       /* k2 h2 = 24: beyond the exp table */
    for (int use_pos = 0; use_pos < 2; use_pos++)
        for (int m = 0; m <= N; m++) {
            double want = 0;
            for (int k = 0; k < m; k++) {
                int i = use_pos ? (int)pos[k] : k;
                double b = s[i], c = b < 0 ? 0 : (b > len ? len : b), h2 = d2[i] - (b - c) * (b - c);
                want += gas_kernel_line_integral(h2 > 0 ? h2 : 0, b, 0.0, len, k2);
            }
            double got = gas_kernel_segment_sum(s, d2, use_pos ? pos : NULL, (size_t)m, len, k2);
            assert_memory_equal(&got, &want, sizeof got);
        }
    s[2] = NAN;
    assert_true(isnan(gas_kernel_segment_sum(s, d2, NULL, N, len, k2)));
}

/* The four-lane loops against the scalar code. gas_kernel_pieces: each output is
 * gas_kernel_amp's and gas_erf's bits, for every count (the lanes left over), with amplitudes
 * beyond the exp table (libm's exp). gas_eq4_density: its integer sum does not depend on the
 * order, so a term that a lane and the scalar tail computed differently would show in some
 * rotation of 5, 6 or 7 neighbours (a tail of 1 to 3). */
static void test_lanes_match_scalar(void **state)
{
    (void)state;
    enum { N = 13 };
    const double len = 1.3, k2 = 12, sk = sqrt(k2);
    rng_t r;
    rng_init(&r, 4, 0, 0, 0);
    for (int n = 0; n <= N; n++) {
        double amp[N], a[N], e0[N], d[N], b[N];
        for (int i = 0; i < n; i++) {
            b[i] = a[i] = rng_uniform(&r) * 2.5 - 0.6;
            d[i] = amp[i] = rng_uniform(&r) * (i % 3 ? 0.7 : 3.0);  /* k2 h2 past 16 for some */
        }
        gas_kernel_pieces(amp, a, e0, (size_t)n, len, k2);
        for (int i = 0; i < n; i++) {
            double c = b[i] < 0 ? 0 : (b[i] > len ? len : b[i]), h2 = d[i] - (b[i] - c) * (b[i] - c);
            double wa = gas_kernel_amp(h2 > 0 ? h2 : 0, k2), ws = sk * b[i], we = gas_erf(-ws);
            assert_memory_equal(&amp[i], &wa, sizeof wa);
            assert_memory_equal(&a[i], &ws, sizeof ws);
            assert_memory_equal(&e0[i], &we, sizeof we);
        }
    }
    const float base[7] = {0.3f, 0.01f, 2.5f, 0.0f, 0.25f, 1.9f, 1e-7f};   /* 2.5, 1.9: past the table */
    for (int n = 5; n <= 7; n++) {
        float d2[7];
        double ref = 0;
        for (int rot = 0; rot < n; rot++) {
            for (int i = 0; i < n; i++) d2[i] = base[(i + rot) % n];
            double v = gas_eq4_density(d2, n, n, k2);
            if (rot == 0) ref = v;
            assert_memory_equal(&v, &ref, sizeof v);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_erf_table), cmocka_unit_test(test_exp_table), cmocka_unit_test(test_erf_sum), cmocka_unit_test(test_eq3_by_hand),   cmocka_unit_test(test_eq3_extremes),
        cmocka_unit_test(test_eq4_by_hand),   cmocka_unit_test(test_eq4_any_order), cmocka_unit_test(test_eq4_extremes),
        cmocka_unit_test(test_time_weights),  cmocka_unit_test(test_phase),
        cmocka_unit_test(test_line_integral), cmocka_unit_test(test_segment_sum),
        cmocka_unit_test(test_lanes_match_scalar),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
