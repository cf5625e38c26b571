/* gas.c: eq. 3, eq. 4, the section-5 time weights, the phase function and the analytic kernel
 * line integral. Everything is in double and written so that extreme inputs give finite values. */
#include "worker/gas.h"
#include <math.h>

double gas_eq3_depth(double N, double rp, double R)
{
    if (N <= 0.0 || rp <= 0.0) return 0.0;
    double q = rp / R;                  /* R -> 0 gives +inf: an opaque cylinder */
    return N * q * q;
}

double gas_eq3_transmittance(double N, double rp, double R)
{
    /* exp(-inf) = 0 and exp of a huge negative is 0, never NaN. */
    return exp(-gas_eq3_depth(N, rp, R));
}

double gas_eq4_density(const float *d2, int n, double k2)
{
    if (n <= 0) return 0.0;
    double sum = 0.0;
    for (int i = 0; i < n; i++) sum += exp(-k2 * (double)d2[i]);
    return sqrt(k2 / M_PI) * sum / n;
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
    double age = dt * steps;
    int j = (int)floor(steps);
    if (j < 0) j = 0;
    if (j >= H) j = H - 1;
    if (age_out) *age_out = age;
    return j;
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

double gas_kernel_line_integral(double h2, double b, double s0, double s1, double k2)
{
    double sk = sqrt(k2);
    double a0 = sk * (s0 - b), a1 = sk * (s1 - b);
    double diff;
    if (a0 > 3.0 && a1 > 3.0)           /* both far right: erf ~ 1, cancellation */
        diff = erfc(a0) - erfc(a1);
    else if (a0 < -3.0 && a1 < -3.0)    /* both far left: erf ~ -1 */
        diff = erfc(-a1) - erfc(-a0);
    else
        diff = erf(a1) - erf(a0);
    return 0.5 * exp(-k2 * h2) * diff;
}
