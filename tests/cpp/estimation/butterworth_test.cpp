#include "dapcf/estimation/butterworth.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

using V1 = Eigen::Matrix<double, 1, 1>;
V1 s(double x) { return V1::Constant(x); }

ButterworthParams params(double fc, double fs) {
  ButterworthParams p;
  p.cutoff_hz = fc;
  p.sample_rate_hz = fs;
  return p;
}

// Steady-state amplitude of the filter output for a unit sinusoid at f.
double gainAt(double f, double fc, double fs) {
  ButterworthLowPass<1> lp(params(fc, fs));
  lp.reset(s(0.0));
  double amp = 0.0;
  const int n = static_cast<int>(fs * 4.0);
  for (int k = 0; k < n; ++k) {
    const double y = lp.step(s(std::sin(2.0 * M_PI * f * k / fs)))(0);
    if (k > n / 2) amp = std::max(amp, std::abs(y));
  }
  return amp;
}

TEST(Butterworth, MagnitudeIsTheDigitalButterworthWithPrewarpedCutoff) {
  const double fc = 10.0, fs = 500.0;
  for (double f : {1.0, 5.0, 10.0, 20.0, 50.0, 100.0}) {
    const double r = std::tan(M_PI * f / fs) / std::tan(M_PI * fc / fs);
    const double expected = 1.0 / std::sqrt(1.0 + std::pow(r, 4));
    EXPECT_NEAR(gainAt(f, fc, fs), expected, 2e-3 + 0.01 * expected) << "f = " << f;
  }
  EXPECT_NEAR(gainAt(fc, fc, fs), 1.0 / std::sqrt(2.0), 3e-3);  // -3 dB exactly at the cut-off
}

TEST(Butterworth, StepSettlesWithinFivePercentAtThePredictedTime) {
  for (double fc : {5.0, 10.0, 30.0}) {
    const double fs = 500.0;
    ButterworthLowPass<1> lp(params(fc, fs));
    lp.reset(s(0.0));
    const double ts = butterworthSettlingTime5pct(fc);
    double last_outside = 0.0, peak = 0.0;
    for (int k = 1; k <= static_cast<int>(fs); ++k) {
      const double y = lp.step(s(1.0))(0);  // the output of sample k is the response at t = (k-1)/fs
      const double t = (k - 1) / fs;
      if (std::abs(y - 1.0) > 0.05) last_outside = t;
      peak = std::max(peak, y);
    }
    // The digital response follows the analog prototype to within a sample at these ratios.
    EXPECT_NEAR(last_outside, ts, 1.5 / fs + 0.03 * ts) << "fc = " << fc;
    EXPECT_NEAR(peak, 1.043, 0.01);  // Butterworth overshoot 4.3 %
    EXPECT_NEAR(lp.value()(0), 1.0, 1e-9);
  }
}

TEST(Butterworth, DerivativeIsTheExactBilinearDerivativeOfTheLowPass) {
  // y'[n] + y'[n-1] = 2 f_s (y[n] − y[n-1]): trapezoidal integration of the derivative gives
  // back the low-pass output, so the two are time-aligned with no extra delay.
  const double fs = 500.0;
  ButterworthWithDerivative<1> f(params(20.0, fs));
  f.reset(s(0.3));
  double y_prev = f.value()(0), d_prev = f.derivative()(0);
  EXPECT_NEAR(d_prev, 0.0, 1e-12);
  for (int k = 0; k < 400; ++k) {
    const double x = 0.3 + std::sin(0.05 * k) + 0.5 * std::cos(0.31 * k) + (k > 100 ? 1.0 : 0.0);
    f.step(s(x));
    const double y = f.value()(0), d = f.derivative()(0);
    EXPECT_NEAR(d + d_prev, 2.0 * fs * (y - y_prev), 1e-9 * (1.0 + std::abs(d)));
    y_prev = y;
    d_prev = d;
  }
}

TEST(Butterworth, DerivativeOfARampSettlesToTheSlope) {
  const double fs = 500.0, slope = 2.5;
  ButterworthWithDerivative<1> f(params(30.0, fs));
  f.reset(s(0.0));
  for (int k = 0; k < 250; ++k) f.step(s(slope * k / fs));
  EXPECT_NEAR(f.derivative()(0), slope, 1e-6);
  // The low-pass lags the ramp by its group delay at DC, √2 / ω_c.
  const double t = 249.0 / fs;
  EXPECT_NEAR(f.value()(0), slope * (t - std::sqrt(2.0) / (2.0 * M_PI * 30.0)), 2e-3);
}

TEST(Butterworth, ResetStartsAtSteadyStateAndVectorChannelsAreIndependent) {
  ButterworthLowPass<3> v(params(10.0, 500.0));
  ButterworthLowPass<1> a(params(10.0, 500.0)), b(params(10.0, 500.0));
  const Vec3 x0(1.0, -2.0, 3.0);
  v.reset(x0);
  EXPECT_TRUE(v.step(x0).isApprox(x0, 1e-12));
  a.reset(s(1.0));
  b.reset(s(-2.0));
  for (int k = 0; k < 50; ++k) {
    const Vec3 x(std::sin(0.1 * k), -2.0 + k * 0.01, 3.0);
    v.step(x);
    EXPECT_NEAR(v.value()(0), a.step(s(x(0)))(0), 1e-12);
    EXPECT_NEAR(v.value()(1), b.step(s(x(1)))(0), 1e-12);
  }
  // After clear() the first sample initialises the state (no start-up transient).
  v.clear();
  EXPECT_FALSE(v.initialised());
  EXPECT_TRUE(v.step(Vec3(5, 5, 5)).isApprox(Vec3(5, 5, 5), 1e-12));
}

TEST(Butterworth, ValidateRejectsBadCutoffs) {
  EXPECT_THROW(params(0.0, 500.0).validate(), ConfigError);
  EXPECT_THROW(params(-1.0, 500.0).validate(), ConfigError);
  EXPECT_THROW(params(250.0, 500.0).validate(), ConfigError);
  EXPECT_THROW(params(10.0, 0.0).validate(), ConfigError);
  try {
    params(300.0, 500.0).validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "cutoff_hz");
  }
  EXPECT_NO_THROW(params(100.0, 500.0).validate());
}

}  // namespace
}  // namespace dapcf
