/* gas.h: the paper's equations for the gas, each in one named function: eq. 3 (cylinder
 * transmittance), eq. 4 (Gaussian kernel density), the time weights of section 5, the
 * Henyey-Greenstein phase p(cos theta) of eq. 1, and the analytic line integral (beyond the paper). */
#ifndef STF_GAS_H
#define STF_GAS_H
#include "common/scene.h"   /* GAS_MAX_K */
#include <stddef.h>
#include <stdint.h>

/* Eq. 3: the optical depth N (rp/R)^2 of N particles of radius rp in a cylinder of radius R.
 * f(N) = 1 - exp(-depth) is the paper's attenuation; the transmittance is exp(-depth).
 * N = 0 gives 0 for any R (also R -> 0, where (rp/R)^2 overflows). */
double gas_eq3_depth(double N, double rp, double R);

/* Test-only (the renderer sums depths): eq. 3 as a transmittance, exp(-N (rp/R)^2); 0 (never
 * NaN) for huge depths. */
double gas_eq3_transmittance(double N, double rp, double R);

/* Eq. 4: rho = (1/nk) sqrt(k2/pi) sum_i exp(-k2 d_i^2) over the n nearest neighbours, given
 * their squared distances (n <= nk <= GAS_MAX_K). nk is the number of neighbours eq. 4 asks
 * for: n itself, or more when the search stopped at the kernel's reach (render.knn_cutoff)
 * and those not found add nothing. n = 0 gives 0. The terms are summed in fixed point (2^-56), so
 * the result is the same bits in any order of the neighbours. */
double gas_eq4_density(const float *d2, int n, int nk, double k2);

/* Test-only (the renderer draws from it with gas_time_bounds and gas_time_step, and the tests
 * check those against this and gas_time_sample): section 5's time weight, proportional to 1/(tc - te), regularized as 1/(age + dt) with
 * age = tc - te >= 0, so it is finite at te = tc; normalized over age in [0, H dt):
 * w(age) = 1 / ((age + dt) ln(H + 1)). */
double gas_time_weight(double age, double dt, int H);

/* Test-only (the renderer uses gas_time_bounds and gas_time_step, which pick the same step):
 * maps a uniform u in [0, 1) to an age drawn with density gas_time_weight (inverse CDF):
 * age = dt ((H + 1)^u - 1). Returns the stored step j = floor(age / dt) in [0, H) that the
 * sample uses; *age_out (may be NULL) receives the continuous age. H = 1 always gives 0. */
int gas_time_sample(double u, double dt, int H, double *age_out);

/* The strata bounds of gas_time_sample's steps: c[j] = ln(j + 1) / ln(H + 1) for j in [0, H]
 * (c[0] = 0, c[H] = 1), so that u in [c[j], c[j + 1]) uses step j. c holds H + 1 values. */
void gas_time_bounds(int H, double *c);

/* The step of u from gas_time_bounds' c, as gas_time_sample picks it, without its expm1: the
 * renderer asks once for each sample that reaches the gas. */
static inline int gas_time_step(double u, const double *c, int H)
{
    int j = 0;
    while (j + 1 < H && u >= c[j + 1]) j++;
    return j;
}

/* Test-only: the probability that a sample uses stored step j: ln((j + 2) / (j + 1)) / ln(H + 1). */
double gas_step_probability(int j, int H);

/* Henyey-Greenstein phase function with asymmetry g (g = 0 is isotropic, 1 / (4 pi)). */
double gas_phase_hg(double cos_theta, double g);

/* Test- and study-only (the renderer sums many at once: gas_kernel_segment_sum, or
 * gas_kernel_pieces and gas_erf_sum, which compute the same terms). Beyond the paper: the exact
 * integral over s in [s0, s1] along a line of the kernel
 * sqrt(k2/pi) exp(-k2 d^2) of one particle at squared distance h2 from the line and projection
 * b: 1/2 exp(-k2 h2) [erf(sqrt(k2)(s1 - b)) - erf(sqrt(k2)(s0 - b))], using erfc when both
 * arguments are large and of one sign. Over the whole line it is exp(-k2 h2). */
double gas_kernel_line_integral(double h2, double b, double s0, double s1, double k2);

/* The sum of gas_kernel_line_integral over [0, len] of a segment for the hits pos[0..n) (or
 * 0..n when pos is NULL) of a capsule search: s[i] their projections on the segment and d2[i]
 * their squared distances to the segment clamped to [0, len], as the searches report them. */
double gas_kernel_segment_sum(const float *s, const float *d2, const uint32_t *pos, size_t n, double len,
                              double k2);

/* The transmittance exp(-depth) of an optical depth (eq. 2's and eq. 3's exponential), to a
 * relative 1.3e-12 (the exp table of the kernels) for depths in [0, 16). */
double gas_transmittance(double depth);

/* A hit's kernel integral from the ray's start to beyond its reach: amp (erf(inf) - e0), with
 * amp and e0 from gas_kernel_pieces. */
double gas_kernel_passed(double amp, double e0);

/* The gas's ambient light: gas.ambient times the sky's mean colour, (zenith + horizon) / 2.
 * Departure: the paper's eq. 1 has only the lights. */
vec3_t gas_ambient_light(vec3_t zenith, vec3_t horizon, double ambient);

/* Test-only (the renderer's amplitudes come from gas_kernel_pieces): the amplitude
 * 1/2 exp(-k2 h2) of a particle's kernel line integral at squared distance h2 from the line: gas_kernel_line_integral(h2, b, s0, s1, k2) is gas_kernel_amp(h2, k2) x
 * [erf(sqrt(k2) (s1 - b)) - erf(sqrt(k2) (s0 - b))], which the march evaluates in pieces: the
 * amplitude and the lower term once per hit, the upper one at each march point. */
double gas_kernel_amp(double h2, double k2);

/* gas_erf_sum's pieces for n hits of a ray's segment [0, len] from its start, in place: on input
 * amp[i] holds the hit's squared distance from the segment (clamped to its ends) and a[i] its
 * projection b, as the capsule searches report them; on output amp[i] = gas_kernel_amp(h2, k2)
 * with h2 the squared distance from the line, a[i] = sqrt(k2) b and e0[i] = gas_erf(-a[i]).
 * One loop for the ray's hits instead of calls a hit. */
void gas_kernel_pieces(double *amp, double *a, double *e0, size_t n, double len, double k2);

/* Test-only (the kernel sums evaluate the same table inside gas.c): erf(x) from a table with
 * cubic Hermite interpolation (the derivative 2/sqrt(pi) exp(-x^2) is tabled too): absolute
 * error below 1e-10 for every x (4.3e-11 measured), cheaper than libm's. The table is filled
 * once, thread-safely, on first use. */
double gas_erf(double x);

/* The march's eye-side kernel sum at x = sqrt(k2) t: sum over i < n of
 * amp[i] (erf(x - a[i]) - e0[i]) (the even and the odd terms summed apart, then added), each
 * erf as gas_erf's: with amp = gas_kernel_amp,
 * a = sqrt(k2) b and e0 = erf(sqrt(k2) (s0 - b)) per particle, the sum of
 * gas_kernel_line_integral over [s0, t]. One call per march point keeps the table lookups in
 * one loop. */
double gas_erf_sum(const double *amp, const double *a, const double *e0, size_t n, double x);

/* Beyond the paper: the optical depth of a sum of kernel line integrals (each integral over the
 * whole line is exp(-k2 h^2)): k2 rp^2 sum, so that one particle removes the cross-section
 * pi rp^2 from a uniform beam, as eq. 3 gives it. */
double gas_analytic_depth(double sum, double k2, double rp);

/* The point light's falloff 1/d^2, with d kept at least dmin: a light inside the gas would
 * otherwise give the march points next to it unbounded weight (a departure from eq. 2). */
double gas_falloff(double dl, double dmin);

/* Eq. 1's lit term for one light at P: I_i p(cos theta) = intensity x T x falloff x
 * p_HG(cos theta), where T is eq. 2's transmittance towards the light and cos theta = l . d,
 * l the unit direction from P to the light and d the eye ray's direction (the light travels
 * along -l and leaves towards the eye along -d). */
double gas_eq1_lit(double intensity, double T, double falloff, double cos_theta, double g);

/* Eq. 1's integrand at one march point times its step h: Te x tau x rho x h, the factor of
 * the in-scattered light (lit terms plus ambient) x the albedo gas.color. tau scales the
 * density here because eq. 3 has replaced the exponent it scales in the paper (departure). */
double gas_eq1_weight(double Te, double tau, double rho, double h);

#endif
