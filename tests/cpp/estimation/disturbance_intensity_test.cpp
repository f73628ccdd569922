#include "dapcf/estimation/disturbance_intensity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(DisturbanceIntensity, IsTheWeightedSumOfNorms) {
  DisturbanceIntensityParams p;
  DisturbanceIntensity d(p);
  EXPECT_DOUBLE_EQ(d.intensity(Vec3(3, 4, 0), Vec3(0, 0, 0.1)), 5.0 + 10.0 * 0.1);
  p.force_weight = 2.0;
  p.torque_weight_1_m = 0.0;
  DisturbanceIntensity d2(p);
  EXPECT_DOUBLE_EQ(d2.intensity(Vec3(0, -1, 0), Vec3(1, 0, 0)), 2.0);
}

TEST(SlidingWindowMax, EqualsBruteForceOnRandomData) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> val(0.0, 3.0), jitter(0.0005, 0.004);
  for (double window : {0.0, 0.01, 0.1, 0.37}) {
    SlidingWindowMax w(window, 1000);
    std::vector<double> ts, vs;
    double t = 0.0;
    for (int k = 0; k < 3000; ++k) {
      // Irregular spacing, repeated times and runs of increasing/decreasing values.
      if (k % 7 != 0) t += jitter(rng);
      const double v = (k / 50) % 2 ? val(rng) : 0.001 * (k % 50) + (k % 3 == 0 ? val(rng) : 0.0);
      ts.push_back(t);
      vs.push_back(v);
      double peak = kNaN;
      ASSERT_EQ(w.push(t, v, &peak), Status::kOk);
      double brute = -1.0;
      for (std::size_t i = 0; i < ts.size(); ++i)
        if (ts[i] >= t - window) brute = std::max(brute, vs[i]);
      ASSERT_DOUBLE_EQ(peak, brute) << "k = " << k << " window = " << window;
    }
  }
}

TEST(SlidingWindowMax, RejectsNonFiniteAndBackwardTimeAndAllocatesNothing) {
  SlidingWindowMax w(0.5, 600);
  double peak = 0.0;
  EXPECT_EQ(w.push(0.0, 1.0, &peak), Status::kOk);
  EXPECT_EQ(w.push(0.1, kNaN, &peak), Status::kInvalidInput);
  EXPECT_DOUBLE_EQ(peak, 1.0);
  EXPECT_EQ(w.push(kNaN, 1.0, &peak), Status::kInvalidInput);
  EXPECT_EQ(w.push(-0.1, 5.0, &peak), Status::kInvalidInput);
  EXPECT_DOUBLE_EQ(w.peak(), 1.0);
  const long before = testing::allocationCount();
  for (int k = 1; k < 5000; ++k) w.push(k * 0.001, std::sin(0.01 * k), &peak);
  EXPECT_EQ(testing::allocationCount(), before);
  EXPECT_LE(w.size(), 502u);
  w.reset();
  EXPECT_TRUE(std::isnan(w.peak()));
}

TEST(DisturbanceIntensity, PeakDecaysAfterTheWindow) {
  DisturbanceIntensityParams p;
  p.window_s = 0.2;
  DisturbanceIntensity d(p);
  double i = 0.0, peak = 0.0;
  EXPECT_EQ(d.step(0.0, Vec3(0, 0, 2.0), Vec3::Zero(), &i, &peak), Status::kOk);
  EXPECT_DOUBLE_EQ(peak, 2.0);
  for (int k = 1; k <= 150; ++k) {
    d.step(k * 0.002, Vec3(0, 0, 0.5), Vec3::Zero(), &i, &peak);
    EXPECT_DOUBLE_EQ(i, 0.5);
    EXPECT_DOUBLE_EQ(peak, k * 0.002 <= 0.2 + 1e-12 ? 2.0 : 0.5) << k;
  }
  EXPECT_EQ(d.step(1.0, Vec3(kNaN, 0, 0), Vec3::Zero(), &i, &peak), Status::kInvalidInput);
  EXPECT_TRUE(std::isnan(i));
  EXPECT_DOUBLE_EQ(peak, 0.5);
}

TEST(DisturbanceIntensity, ValidateNamesTheField) {
  DisturbanceIntensityParams p;
  p.window_s = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "window_s");
  }
  p = DisturbanceIntensityParams{};
  p.torque_weight_1_m = -1.0;
  EXPECT_THROW(p.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
