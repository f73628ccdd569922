#include "dapcf/estimation/butterworth.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void ButterworthParams::validate() const {
  requirePositive("sample_rate_hz", sample_rate_hz);
  requirePositive("cutoff_hz", cutoff_hz);
  // Pre-warping tan(π f_c/f_s) diverges at Nyquist; keep a margin so the design stays well
  // conditioned.
  if (!(cutoff_hz < 0.45 * sample_rate_hz))
    throw ConfigError("cutoff_hz", "must be < 0.45 * sample_rate_hz = " + detail::str(0.45 * sample_rate_hz) +
                                       ", got " + detail::str(cutoff_hz));
}

namespace {
struct Design {
  double k2, a0, a1, a2;
};
Design design(const ButterworthParams& p) {
  p.validate();
  const double k = std::tan(M_PI * p.cutoff_hz / p.sample_rate_hz);
  const double k2 = k * k;
  const double a0 = 1.0 + std::sqrt(2.0) * k + k2;
  return {k2, a0, 2.0 * (k2 - 1.0) / a0, (1.0 - std::sqrt(2.0) * k + k2) / a0};
}
}  // namespace

BiquadCoefficients butterworthLowPass(const ButterworthParams& p) {
  const Design d = design(p);
  BiquadCoefficients c;
  c.b0 = d.k2 / d.a0;
  c.b1 = 2.0 * d.k2 / d.a0;
  c.b2 = d.k2 / d.a0;
  c.a1 = d.a1;
  c.a2 = d.a2;
  return c;
}

BiquadCoefficients butterworthDerivative(const ButterworthParams& p) {
  const Design d = design(p);
  BiquadCoefficients c;
  const double g = 2.0 * p.sample_rate_hz * d.k2 / d.a0;
  c.b0 = g;
  c.b1 = 0.0;
  c.b2 = -g;
  c.a1 = d.a1;
  c.a2 = d.a2;
  return c;
}

double butterworthSettlingTime5pct(double cutoff_hz) {
  // Last exit of the analog ζ = 1/√2 step response from the ±5 % band, in units of 1/f_c
  // (computed once by bisection on y(t) = 1 − e^{−ζωt}(cos ω_d t + sin ω_d t), ω_d = ζω).
  return 0.46629 / cutoff_hz;
}

}  // namespace dapcf
