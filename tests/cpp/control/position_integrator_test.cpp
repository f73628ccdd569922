#include "dapcf/control/position_integrator.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(PositionIntegrator, IntegratesTheErrorTimesTheGain) {
  PositionIntegratorParams p;
  p.gain_1_s3 = Vec3(2.0, 2.0, 2.0);
  p.limit_m_s2 = Vec3(10.0, 10.0, 10.0);
  PositionIntegrator in(p);
  Vec3 a;
  for (int k = 0; k <= 100; ++k) in.step(0.01 * k, Vec3(0.1, -0.2, 0.0), false, &a);
  // 1 s of e = (0.1, −0.2, 0): ξ = (0.1, −0.2, 0), a_I = K_I ξ.
  EXPECT_NEAR(a.x(), 0.2, 1e-9);
  EXPECT_NEAR(a.y(), -0.4, 1e-9);
  EXPECT_NEAR(a.z(), 0.0, 1e-12);
}

TEST(PositionIntegrator, ClampsAndFreezesAgainstSaturationButUnwinds) {
  PositionIntegratorParams p;
  p.gain_1_s3 = Vec3(1.0, 1.0, 1.0);
  p.limit_m_s2 = Vec3(0.5, 0.5, 0.5);
  PositionIntegrator in(p);
  Vec3 a;
  for (int k = 0; k <= 1000; ++k) in.step(0.01 * k, Vec3(1.0, 0.0, 0.0), false, &a);
  EXPECT_NEAR(a.x(), 0.5, 1e-12);  // clamp
  in.reset();
  for (int k = 0; k <= 10; ++k) in.step(0.01 * k, Vec3(1.0, 0.0, 0.0), false, &a);
  const double held = a.x();
  for (int k = 11; k <= 50; ++k) in.step(0.01 * k, Vec3(1.0, 0.0, 0.0), true, &a);
  EXPECT_NEAR(a.x(), held, 1e-12);  // saturated: no growth
  in.step(0.51, Vec3(-1.0, 0.0, 0.0), true, &a);
  EXPECT_LT(a.x(), held);           // but it unwinds
}

TEST(PositionIntegrator, GapsAndNonFiniteInputIntegrateNothing) {
  PositionIntegrator in(PositionIntegratorParams{});
  Vec3 a;
  in.step(0.0, Vec3(1, 1, 1), false, &a);
  in.step(5.0, Vec3(1, 1, 1), false, &a);  // a 5 s gap: restart, not 5 s of error
  EXPECT_LT(a.norm(), 1e-12);
  EXPECT_EQ(in.step(5.01, Vec3(kNaN, 0, 0), false, &a), Status::kInvalidInput);
  PositionIntegratorParams bad;
  bad.limit_m_s2.z() = 0.0;
  EXPECT_THROW(bad.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
