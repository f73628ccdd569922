#include "dapcf/control/emergency_descent.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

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

TEST(EmergencyDescent, WithoutAMeasuredRateItCommandsNoTorque) {
  VehicleParams v;
  EmergencyDescentParams p;
  EmergencyDescent e(v, p);
  // Tilted, every stream gone: a rate law against an assumed zero rate would hold a torque on
  // for as long as the streams stay away; equal rotor thrusts (collective only) instead.
  e.reset(quatFromRotationVector(Vec3(0.3, -0.2, 0.0)), nanVec3(), nanVec3());
  RateCommand rc;
  ASSERT_EQ(e.step(0.0, EmergencySensors{}, 0.002, &rc), Status::kOk);
  EXPECT_LT(rc.w_des_B.x(), -0.1);  // the wanted rate is still reported
  const double each = p.descent_thrust_ratio * v.mass_kg * v.gravity_m_s2 / 4.0;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(rc.thrust_ff_N(i), each, 1e-9) << i;
  // With a gyro the same state levels: a torque about x against the roll.
  EmergencySensors s;
  s.gyro_B = Vec3::Zero();
  ASSERT_EQ(e.step(0.002, s, 0.002, &rc), Status::kOk);
  EXPECT_GT((rc.thrust_ff_N.array() - rc.thrust_ff_N.mean()).abs().maxCoeff(), 1e-3);
  ASSERT_EQ(e.step(0.004, nanVec3(), 0.002, &rc), Status::kOk);  // the gyro-only law alike
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(rc.thrust_ff_N(i), each, 1e-9) << i;
}

// A point mass whose body rates follow the command exactly: the brake on the IMU alone (no
// odometry) must stop a vehicle flying at 0.6 m/s and sink it at the descent speed.
struct PointMass {
  Vec4 q = Vec4(1, 0, 0, 0);
  Vec3 v = Vec3(0.6, -0.3, 0.0);
  Vec3 p = Vec3::Zero();
  Vec3 w = Vec3::Zero();
};

// max_across_m: the largest |y| flown (the corridor's axis is x when along_x).
void fly(EmergencyDescent& e, PointMass& x, const VehicleParams& v, bool with_odometry, double seconds,
         bool along_x = false, double* max_across_m = nullptr) {
  const double dt = 0.002;
  double collective = v.mass_kg * v.gravity_m_s2;
  for (int i = 0; i * dt < seconds; ++i) {
    EmergencySensors s;
    s.gyro_B = x.w;
    s.specific_force_B = Vec3(0, 0, collective / v.mass_kg);  // thrust only, no drag
    if (with_odometry) {
      s.p_W = x.p;
      s.v_W = x.v;
      s.q_WB = x.q;
      s.w_B = x.w;
    }
    if (along_x) s.along_W = Vec3::UnitX();
    RateCommand rc;
    ASSERT_EQ(e.step(i * dt, s, dt, &rc), Status::kOk);
    collective = rc.collective_thrust_N;
    x.w = rc.w_des_B;
    x.q = quatMultiply(x.q, quatFromRotationVector(x.w * dt)).normalized();
    x.v += (rotationFromWxyz<double>(x.q) * Vec3(0, 0, collective / v.mass_kg) - Vec3(0, 0, v.gravity_m_s2)) * dt;
    x.p += x.v * dt;
    if (max_across_m) *max_across_m = std::max(*max_across_m, std::abs(x.p.y()));
  }
}

TEST(EmergencyDescent, BrakesOnTheImuAloneAndSinksSlowly) {
  VehicleParams v;
  EmergencyDescentParams p;
  EmergencyDescent e(v, p);
  PointMass x;
  e.reset(x.q, x.p, x.v);
  fly(e, x, v, false, 4.0);
  EXPECT_LT(x.v.head<2>().norm(), 0.05);
  EXPECT_NEAR(x.v.z(), -p.descent_speed_m_s, 0.05);
  // The dead-reckoned velocity is the point mass's (same accelerations).
  EXPECT_LT((e.velocity() - x.v).norm(), 0.02);
  // Stopped within the brake's distance: v0 / k_v ≈ 0.34 m, not coasting on.
  EXPECT_LT(x.p.head<2>().norm(), 0.5);
}

TEST(EmergencyDescent, OdometryWithoutItsPositionStillGivesTheVelocity) {
  VehicleParams v;
  EmergencyDescent e(v, EmergencyDescentParams{});
  e.reset(Vec4(1, 0, 0, 0), Vec3::Zero(), Vec3(0.3, 0.0, 0.0));
  RateCommand rc;
  for (int i = 0; i < 100; ++i) {
    EmergencySensors s;
    s.gyro_B = Vec3::Zero();
    s.specific_force_B = Vec3(1.0, 0.0, v.gravity_m_s2);  // an accelerometer 1 m/s² off
    s.v_W = Vec3(0.3, 0.0, 0.0);                          // a jumped sample: velocity and attitude
    s.q_WB = Vec4(1, 0, 0, 0);
    ASSERT_EQ(e.step(0.002 * i, s, 0.002, &rc), Status::kOk);
  }
  EXPECT_LT((e.velocity() - Vec3(0.3, 0.0, 0.0)).norm(), 1e-12);  // not the accelerometer's 0.5 m/s
  EXPECT_NEAR(e.position().x(), 0.06, 1e-9);                       // 0.3 m/s over 0.2 s
}

TEST(EmergencyDescent, HoldsTheLastGoodPositionOnFreshOdometry) {
  VehicleParams v;
  EmergencyDescent e(v, EmergencyDescentParams{});
  PointMass x;
  e.reset(x.q, x.p, x.v);
  fly(e, x, v, true, 8.0);
  EXPECT_LT(x.p.head<2>().norm(), 0.1);  // back to where the emergency began
  EXPECT_LT(x.v.head<2>().norm(), 0.05);
}

TEST(EmergencyDescent, AfterEveryStreamWasGoneItHoldsWhereOdometryResumes) {
  VehicleParams v;
  EmergencyDescent e(v, EmergencyDescentParams{});
  PointMass x;
  x.v = Vec3::Zero();
  e.reset(x.q, x.p, x.v);
  RateCommand rc;
  for (int i = 0; i < 50; ++i) ASSERT_EQ(e.step(0.002 * i, EmergencySensors{}, 0.002, &rc), Status::kOk);
  EXPECT_FALSE(e.position().allFinite());  // nothing measured: the track is gone
  x.p = Vec3(0.2, -0.1, 0.0);              // where the vehicle was carried meanwhile
  fly(e, x, v, true, 4.0);
  // Held where odometry came back, not flown 0.22 m back to where the emergency began.
  EXPECT_LT((x.p - Vec3(0.2, -0.1, 0.0)).head<2>().norm(), 0.03);
}

// In a corridor along x, flying 0.6 m/s along it and 0.2 m/s toward a wall: the brake demand
// (k_v v) exceeds the tilt budget, and the part across the axis is kept whole.
TEST(EmergencyDescent, InACorridorTheBrakeAcrossItComesFirst) {
  VehicleParams v;
  EmergencyDescentParams p;
  EmergencyDescent e(v, p);
  const Vec3 v0(0.6, -0.2, 0.0);
  e.reset(Vec4(1, 0, 0, 0), Vec3::Zero(), v0);
  EmergencySensors s;
  s.gyro_B = Vec3::Zero();
  s.specific_force_B = Vec3(0, 0, v.gravity_m_s2);
  s.p_W = Vec3::Zero();
  s.v_W = v0;
  s.q_WB = Vec4(1, 0, 0, 0);
  s.w_B = Vec3::Zero();
  s.along_W = Vec3::UnitX();
  RateCommand rc;
  ASSERT_EQ(e.step(0.0, s, 0.002, &rc), Status::kOk);
  // Level: w_des = K_R (e3 × z_des), so z_des = (w_y, −w_x) / K_R horizontally.
  const double zx = rc.w_des_B.y() / p.attitude_gain_1_s.y(), zy = -rc.w_des_B.x() / p.attitude_gain_1_s.x();
  const double zz = std::sqrt(1.0 - zx * zx - zy * zy);
  const double fz = v.gravity_m_s2 + p.brake_gain_1_s * (-p.descent_speed_m_s - v0.z());  // per kg
  EXPECT_NEAR(std::atan2(std::hypot(zx, zy), zz), p.max_tilt_rad, 1e-9);  // the whole budget
  EXPECT_NEAR(zy / zz * fz, -p.brake_gain_1_s * v0.y(), 1e-9);           // across: all of k_v v_y
  EXPECT_LT(zx, 0.0);                                                      // along: braking with the rest
}

TEST(EmergencyDescent, InACorridorTheDriftTowardAWallIsStoppedSooner) {
  VehicleParams v;
  double across[2] = {0.0, 0.0};
  for (int with_axis = 0; with_axis < 2; ++with_axis) {
    EmergencyDescent e(v, EmergencyDescentParams{});
    PointMass x;
    x.v = Vec3(0.6, -0.2, 0.0);
    e.reset(x.q, x.p, x.v);
    fly(e, x, v, true, 1.0, with_axis == 1, &across[with_axis]);
  }
  // Critically damped at 4 rad/s from 0.2 m/s: 0.2 / (4 e) ≈ 0.018 m, plus the attitude loop's
  // lag (K_R 8 /s): 0.029 m. Scaled as one vector, the brake along the axis takes most of the
  // tilt and the vehicle drifts 0.037 m toward the wall.
  EXPECT_LT(across[1], 0.032) << across[0];
  EXPECT_GT(across[0], across[1] + 0.006);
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
