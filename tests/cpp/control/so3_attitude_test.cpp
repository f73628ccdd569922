#include "dapcf/control/so3_attitude.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

TEST(So3Attitude, ZeroErrorAtTheTargetAndTheRightSignAway) {
  const Mat3 I = Mat3::Identity();
  const AttitudeTarget level = attitudeTarget(Vec3(0, 0, 10), 0.0, I);
  EXPECT_LT(level.e_R.norm(), 1e-12);
  EXPECT_LT((level.R_des - I).norm(), 1e-12);
  // Rolled +0.2 rad about x while the target is level: e_R ≈ +0.2 x, so ω_des = −K e_R rolls back.
  const Mat3 R = rotationFromWxyz<double>(quatFromRotationVector(Vec3(0.2, 0, 0)));
  const AttitudeTarget t = attitudeTarget(Vec3(0, 0, 10), 0.0, R);
  EXPECT_NEAR(t.e_R.x(), std::sin(0.2), 1e-12);
  EXPECT_NEAR(t.e_R.y(), 0.0, 1e-12);
  // A heading of 90°: the desired body x points along world +y.
  const AttitudeTarget yawed = attitudeTarget(Vec3(0, 0, 10), M_PI / 2, I);
  EXPECT_LT((yawed.R_des.col(0) - Vec3(0, 1, 0)).norm(), 1e-12);
}

TEST(So3Attitude, TheSingularHeadingFallsBackToTheCurrentBodyY) {
  const AttitudeTarget t = attitudeTarget(Vec3(10, 0, 0), 0.0, Mat3::Identity());  // z_d ∥ x_c
  EXPECT_TRUE(t.R_des.allFinite());
  EXPECT_LT((t.R_des.col(1) - Vec3(0, 1, 0)).norm(), 1e-12);
  EXPECT_NEAR(t.R_des.determinant(), 1.0, 1e-12);
}

}  // namespace
}  // namespace dapcf
