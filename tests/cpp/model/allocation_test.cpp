#include "dapcf/model/allocation.hpp"

#include <gtest/gtest.h>

namespace dapcf {
namespace {

TEST(Allocation, MatchesThePaperMatrix) {
  VehicleParams p;
  Allocation a(p);
  const double s = std::sqrt(2.0) / 4.0 * 0.25;
  Mat4 expected;
  expected << 1, 1, 1, 1, -s, s, s, -s, -s, s, -s, s, -0.015, -0.015, 0.015, 0.015;
  EXPECT_LT((a.matrix() - expected).norm(), 1e-15);
  EXPECT_LT((a.matrix() * a.inverse() - Mat4::Identity()).norm(), 1e-12);
  EXPECT_NEAR(a.rotorOffsetM(), 0.0884, 1e-4);
}

TEST(Allocation, RotorPositionsFollowMotorOrder) {
  Allocation a{VehicleParams{}};
  // 0 front-right, 1 rear-left, 2 front-left, 3 rear-right (DESIGN §2).
  EXPECT_GT(a.rotorPositionB(0).x(), 0);
  EXPECT_LT(a.rotorPositionB(0).y(), 0);
  EXPECT_LT(a.rotorPositionB(1).x(), 0);
  EXPECT_GT(a.rotorPositionB(1).y(), 0);
  EXPECT_GT(a.rotorPositionB(2).x(), 0);
  EXPECT_GT(a.rotorPositionB(2).y(), 0);
  EXPECT_LT(a.rotorPositionB(3).x(), 0);
  EXPECT_LT(a.rotorPositionB(3).y(), 0);
  EXPECT_EQ(a.yawSign(0), -1.0);
  EXPECT_EQ(a.yawSign(1), -1.0);
  EXPECT_EQ(a.yawSign(2), 1.0);
  EXPECT_EQ(a.yawSign(3), 1.0);
  // τ = Σ r_i × T_i e3 reproduces the roll/pitch rows.
  const Vec4 t(1.0, 2.0, 3.0, 4.0);
  Vec3 tau = Vec3::Zero();
  for (int i = 0; i < 4; ++i) tau += a.rotorPositionB(i).cross(Vec3(0, 0, t(i))) + Vec3(0, 0, a.yawSign(i) * 0.015 * t(i));
  EXPECT_LT((tau - a.wrench(t).tail<3>()).norm(), 1e-12);
}

TEST(Allocation, HoverSpeedIsAbout13060Rpm) {
  VehicleParams p;
  Allocation a(p);
  const double rpm = a.rpmFromThrust(p.hoverThrustPerRotorN());
  EXPECT_NEAR(rpm, 13060.0, 30.0);
  EXPECT_NEAR(a.thrustFromRpm(rpm), p.hoverThrustPerRotorN(), 1e-12);
  EXPECT_EQ(a.rpmFromThrust(-1.0), 0.0);
}

TEST(Allocation, RoundTripsWrench) {
  Allocation a{VehicleParams{}};
  const Vec4 w(10.3, 0.05, -0.02, 0.01);
  EXPECT_LT((a.wrench(a.thrusts(w)) - w).norm(), 1e-12);
}

}  // namespace
}  // namespace dapcf
