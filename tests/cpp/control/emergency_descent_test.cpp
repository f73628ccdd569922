#include "dapcf/control/emergency_descent.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

TEST(EmergencyDescent, LevelsATiltedVehicleAndSinks) {
  VehicleParams v;
  EmergencyDescentParams p;
  EmergencyDescent e(v, p);
  // Rolled +0.3 rad about body x: the law must command a negative roll rate.
  e.reset(quatFromRotationVector(Vec3(0.3, 0.0, 0.0)));
  RateCommand rc;
  ASSERT_EQ(e.step(0.0, Vec3::Zero(), 0.002, &rc), Status::kOk);
  EXPECT_LT(rc.w_des_B.x(), -0.1);
  EXPECT_NEAR(rc.w_des_B.z(), 0.0, 1e-15);
  EXPECT_NEAR(rc.collective_thrust_N, p.descent_thrust_ratio * v.mass_kg * v.gravity_m_s2, 1e-12);
  EXPECT_LT(rc.collective_thrust_N, v.mass_kg * v.gravity_m_s2);  // sinks
  EXPECT_NEAR(rc.thrust_ff_N.sum(), rc.collective_thrust_N, 1e-9);
}

TEST(EmergencyDescent, IntegratesTheGyro) {
  VehicleParams v;
  EmergencyDescent e(v, EmergencyDescentParams{});
  e.reset(Vec4(1, 0, 0, 0));
  RateCommand rc;
  for (int i = 0; i < 100; ++i) e.step(0.002 * i, Vec3(0.5, 0.0, 0.0), 0.002, &rc);  // 0.1 rad of roll
  EXPECT_NEAR(2.0 * std::asin(e.attitude()(1)), 0.1, 1e-9);
  EXPECT_LT(rc.w_des_B.x(), 0.0);
}

TEST(EmergencyDescent, LevelHoverNeedsNoRate) {
  VehicleParams v;
  EmergencyDescent e(v, EmergencyDescentParams{});
  e.reset(nanVec4());  // no attitude: level
  RateCommand rc;
  e.step(0.0, nanVec3(), 0.002, &rc);
  EXPECT_LT(rc.w_des_B.norm(), 1e-12);
  EXPECT_TRUE(rc.thrust_ff_N.allFinite());
}

TEST(EmergencyDescent, BadParamsNameTheField) {
  EmergencyDescentParams p;
  p.descent_thrust_ratio = 1.2;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& err) {
    EXPECT_EQ(err.field(), "descent_thrust_ratio");
  }
}

}  // namespace
}  // namespace dapcf
