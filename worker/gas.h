/* gas.h: the paper's equations for the gas, each in one named function: eq. 3 (cylinder
 * transmittance), eq. 4 (Gaussian kernel density), the time weights of section 5, the
 * Henyey-Greenstein phase p(cos theta) of eq. 1, and the analytic line integral (beyond the paper). */
#ifndef STF_GAS_H
#define STF_GAS_H

/* Eq. 3: the optical depth N (rp/R)^2 of N particles of radius rp in a cylinder of radius R.
 * f(N) = 1 - exp(-depth) is the paper's attenuation; the transmittance is exp(-depth).
 * N = 0 gives 0 for any R (also R -> 0, where (rp/R)^2 overflows). */
double gas_eq3_depth(double N, double rp, double R);

/* Test-only (the renderer sums depths): eq. 3 as a transmittance, exp(-N (rp/R)^2); 0 (never
 * NaN) for huge depths. */
double gas_eq3_transmittance(double N, double rp, double R);

/* Eq. 4: rho = (1/n) sqrt(k2/pi) sum_i exp(-k2 d_i^2) over the n nearest neighbours, given
 * their squared distances. n = 0 gives 0. */
double gas_eq4_density(const float *d2, int n, double k2);

/* Test-only (the renderer draws from it with gas_time_sample, and the tests check one against
 * the other): section 5's time weight, proportional to 1/(tc - te), regularized as 1/(age + dt) with
 * age = tc - te >= 0, so it is finite at te = tc; normalized over age in [0, H dt):
 * w(age) = 1 / ((age + dt) ln(H + 1)). */
double gas_time_weight(double age, double dt, int H);

/* Maps a uniform u in [0, 1) to an age drawn with density gas_time_weight (inverse CDF):
 * age = dt ((H + 1)^u - 1). Returns the stored step j = floor(age / dt) in [0, H) that the
 * sample uses; *age_out (may be NULL) receives the continuous age. H = 1 always gives 0. */
int gas_time_sample(double u, double dt, int H, double *age_out);

/* Test-only: the probability that a sample uses stored step j: ln((j + 2) / (j + 1)) / ln(H + 1). */
double gas_step_probability(int j, int H);

/* Henyey-Greenstein phase function with asymmetry g (g = 0 is isotropic, 1 / (4 pi)). */
double gas_phase_hg(double cos_theta, double g);

/* Beyond the paper: the exact integral over s in [s0, s1] along a line of the kernel
 * sqrt(k2/pi) exp(-k2 d^2) of one particle at squared distance h2 from the line and projection
 * b: 1/2 exp(-k2 h2) [erf(sqrt(k2)(s1 - b)) - erf(sqrt(k2)(s0 - b))], using erfc when both
 * arguments are large and of one sign. Over the whole line it is exp(-k2 h2). */
double gas_kernel_line_integral(double h2, double b, double s0, double s1, double k2);

#endif
