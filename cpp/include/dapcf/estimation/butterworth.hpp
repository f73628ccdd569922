#pragma once
// Second-order Butterworth low-pass filter and its matched derivative, the filters of the
// dual-loop INDI observers (paper §III-B: "IMU acceleration and rotor speeds are ... low-pass
// filtered"). Digital design by the bilinear transform with the cut-off pre-warped, so the
// -3 dB point sits exactly at cutoff_hz:
//   k = tan(π f_c / f_s),  a0 = 1 + √2 k + k²
//   H(z)  = k² (1 + 2z⁻¹ + z⁻²) / (a0 + 2(k² − 1) z⁻¹ + (1 − √2 k + k²) z⁻²)
//   H'(z) = 2 f_s k² (1 − z⁻²)  / (same denominator)
// H'(z) is the bilinear image of s·H(s): the bilinear differentiator 2f_s(1 − z⁻¹)/(1 + z⁻¹)
// applied to the low-pass output, with its pole at z = −1 cancelled by the low-pass zero. The
// bilinear differentiator has an exact +90° phase, so the derivative adds no delay over the
// low-pass: ω̇_f stays time-aligned with ω_f and with every other signal filtered by H(z).
//
// Step response (analog prototype, ζ = 1/√2, overshoot 4.3 %): within 5 % of the final value
// from t = 0.466 / f_c on, within 2 % from t = 0.949 / f_c on (the observers' settling times).
//
// Why our own biquad: the project prefers well-kept libraries, but no Debian C++ DSP library
// fits a fixed-size, allocation-free, noexcept real-time path on Eigen vectors; a biquad is a
// few lines and is tested here against its analytic responses.
#include "dapcf/core/types.hpp"

namespace dapcf {

struct ButterworthParams {
  double cutoff_hz = 10.0;         // -3 dB frequency f_c
  double sample_rate_hz = 500.0;   // f_s, the rate step() is called at
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("cutoff_hz", &ButterworthParams::cutoff_hz, "-3 dB frequency f_c");
    v.field("sample_rate_hz", &ButterworthParams::sample_rate_hz, "f_s, the rate step() is called at");
  }
  // Throws ConfigError: both positive, cutoff_hz < 0.45 sample_rate_hz (below Nyquist with margin).
  void validate() const;
};

// Filter parameters for a component's params struct that carries cutoff_hz (the observers),
// after that struct's own validate().
template <typename P>
ButterworthParams butterworthParamsFor(const P& p, double sample_rate_hz) {
  p.validate();
  ButterworthParams b;
  b.cutoff_hz = p.cutoff_hz;
  b.sample_rate_hz = sample_rate_hz;
  return b;
}

// Coefficients normalised by a0 (a0 = 1 implied).
struct BiquadCoefficients {
  double b0 = 0.0, b1 = 0.0, b2 = 0.0;
  double a1 = 0.0, a2 = 0.0;
};

BiquadCoefficients butterworthLowPass(const ButterworthParams& p);
BiquadCoefficients butterworthDerivative(const ButterworthParams& p);  // output unit: input unit per second
// 5 % settling time of the step response, 0.466 / f_c.
double butterworthSettlingTime5pct(double cutoff_hz);

// Biquad in transposed direct form II on an N-vector (N fixed: no allocation).
template <int N>
class Biquad {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;

  Biquad() = default;
  explicit Biquad(const BiquadCoefficients& c) : c_(c) {}

  // Steady state for a constant input x0 (the output starts at DC-gain · x0).
  void reset(const Vec& x0) noexcept {
    const double dc = (c_.b0 + c_.b1 + c_.b2) / (1.0 + c_.a1 + c_.a2);
    y_ = dc * x0;
    s2_ = c_.b2 * x0 - c_.a2 * y_;
    s1_ = c_.b1 * x0 - c_.a1 * y_ + s2_;
    initialised_ = true;
  }
  void clear() noexcept { initialised_ = false; }
  bool initialised() const noexcept { return initialised_; }

  // First call after clear() starts the filter at steady state on x (no start-up transient).
  const Vec& step(const Vec& x) noexcept {
    if (!initialised_) reset(x);
    y_ = c_.b0 * x + s1_;
    s1_ = c_.b1 * x - c_.a1 * y_ + s2_;
    s2_ = c_.b2 * x - c_.a2 * y_;
    return y_;
  }
  const Vec& value() const noexcept { return y_; }
  const BiquadCoefficients& coefficients() const noexcept { return c_; }

 private:
  BiquadCoefficients c_;
  Vec y_ = Vec::Zero();
  Vec s1_ = Vec::Zero();
  Vec s2_ = Vec::Zero();
  bool initialised_ = false;
};

// Second-order Butterworth low-pass on an N-vector.
template <int N>
class ButterworthLowPass {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  ButterworthLowPass() : ButterworthLowPass(ButterworthParams{}) {}
  explicit ButterworthLowPass(const ButterworthParams& p) : lp_((p.validate(), butterworthLowPass(p))) {}

  void reset(const Vec& x0) noexcept { lp_.reset(x0); }
  void clear() noexcept { lp_.clear(); }
  bool initialised() const noexcept { return lp_.initialised(); }
  const Vec& step(const Vec& x) noexcept { return lp_.step(x); }
  const Vec& value() const noexcept { return lp_.value(); }

 private:
  Biquad<N> lp_;
};

// Low-pass value and time derivative of the same signal (e.g. ω_f and ω̇_f from the gyro).
template <int N>
class ButterworthWithDerivative {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  ButterworthWithDerivative() : ButterworthWithDerivative(ButterworthParams{}) {}
  explicit ButterworthWithDerivative(const ButterworthParams& p)
      : lp_((p.validate(), butterworthLowPass(p))), d_(butterworthDerivative(p)) {}

  // Steady state on a constant x0: value x0, derivative 0.
  void reset(const Vec& x0) noexcept {
    lp_.reset(x0);
    d_.reset(x0);
  }
  void clear() noexcept {
    lp_.clear();
    d_.clear();
  }
  bool initialised() const noexcept { return lp_.initialised(); }
  void step(const Vec& x) noexcept {
    lp_.step(x);
    d_.step(x);
  }
  const Vec& value() const noexcept { return lp_.value(); }
  const Vec& derivative() const noexcept { return d_.value(); }

 private:
  Biquad<N> lp_;
  Biquad<N> d_;
};

using ButterworthLowPass3 = ButterworthLowPass<3>;
using ButterworthLowPass4 = ButterworthLowPass<4>;

}  // namespace dapcf
