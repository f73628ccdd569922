#include "dapcf/control/pid_cascade.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

VehicleState hoverAt(const Vec3& p, const VehicleParams& v) { return VehicleState::hover(p, v.hoverThrustPerRotorN()); }

FlatOutput refAt(const Vec3& p) {
  FlatOutput r;
  r.t_s = 0.0;
  r.p = p;
  r.v.setZero();
  r.a.setZero();
  r.j.setZero();
  r.s.setZero();
  r.yaw = r.yaw_rate = r.yaw_acc = 0.0;
  return r;
}

FilteredSignals still() {
  FilteredSignals f;
  f.t_s = 0.0;
  f.w_f_B.setZero();
  f.w_dot_f_B.setZero();
  f.thrust_f_N.setZero();
  f.tau_f_B.setZero();
  return f;
}

TEST(PidCascade, HoverAtTheReferenceIsHoverThrustAndNoRate) {
  VehicleParams v;
  PidCascade c(v, PidCascadeParams{});
  RateCommand out;
  EXPECT_EQ(c.step(0.0, hoverAt(Vec3(0, 0, 1), v), refAt(Vec3(0, 0, 1)), &out), Status::kOk);
  EXPECT_NEAR(out.collective_thrust_N, v.mass_kg * v.gravity_m_s2, 1e-9);
  EXPECT_LT(out.w_des_B.norm(), 1e-12);
}

TEST(PidCascade, EveryLoopPushesTowardsTheReference) {
  VehicleParams v;
  PidCascadeParams p;
  PidCascade c(v, p);
  RateCommand out;
  // Reference 0.1 m ahead in +x: thrust tilts towards +x, i.e. a positive pitch rate (about +y).
  c.step(0.0, hoverAt(Vec3(0, 0, 1), v), refAt(Vec3(0.1, 0, 1)), &out);
  const double expected_a = p.velocity_p_1_s.x() * p.position_p_1_s.x() * 0.1;  // K_vp K_p e_p
  const double tilt = std::atan(expected_a / v.gravity_m_s2);
  EXPECT_NEAR(out.w_des_B.y(), 2.0 * p.attitude_p_1_s.y() * std::sin(tilt / 2.0), 1e-9);
  EXPECT_NEAR(out.w_des_B.x(), 0.0, 1e-12);
  // +y: a negative roll rate. Above the reference: less thrust.
  c.reset();
  c.step(0.0, hoverAt(Vec3(0, 0, 1), v), refAt(Vec3(0, 0.1, 1)), &out);
  EXPECT_LT(out.w_des_B.x(), -0.1);
  c.reset();
  c.step(0.0, hoverAt(Vec3(0, 0, 1.1), v), refAt(Vec3(0, 0, 1)), &out);
  EXPECT_NEAR(out.collective_thrust_N,
              v.mass_kg * (v.gravity_m_s2 - p.velocity_p_1_s.z() * p.position_p_1_s.z() * 0.1), 1e-9);
  // Moving at +1 m/s in x over a still reference: a deceleration (negative pitch rate).
  c.reset();
  VehicleState moving = hoverAt(Vec3(0, 0, 1), v);
  moving.v_W = Vec3(1.0, 0, 0);
  c.step(0.0, moving, refAt(Vec3(0, 0, 1)), &out);
  EXPECT_LT(out.w_des_B.y(), -0.1);
  // Rolled +0.2 rad over a level target: the rate set-point rolls back.
  c.reset();
  VehicleState rolled = hoverAt(Vec3(0, 0, 1), v);
  rolled.q_WB = quatFromRotationVector(Vec3(0.2, 0, 0));
  c.step(0.0, rolled, refAt(Vec3(0, 0, 1)), &out);
  EXPECT_NEAR(out.w_des_B.x(), -2.0 * p.attitude_p_1_s.x() * std::sin(0.1), 1e-3);
}

TEST(PidCascade, VelocityDerivativeOpposesAccelerationAndIntegralIsClampedAndFrozen) {
  VehicleParams v;
  PidCascadeParams p;
  p.velocity_i_1_s2 = Vec3(1.0, 1.0, 1.0);
  PidCascade c(v, p);
  RateCommand out;
  // Speeding up in +x (measured v rises) with v_ref following it exactly: only the D term acts,
  // against the acceleration: pitch back (negative).
  for (int k = 0; k < 50; ++k) {
    VehicleState s = hoverAt(Vec3(0, 0, 1), v);
    s.v_W = Vec3(0.02 * k, 0, 0);
    FlatOutput r = refAt(Vec3(0, 0, 1));
    r.v = s.v_W;
    c.step(0.01 * k, s, r, &out);
  }
  EXPECT_LT(out.w_des_B.y(), -0.01);
  // A persistent position error grows ξ_v, never beyond its limit.
  c.reset();
  for (int k = 0; k < 2000; ++k) c.step(0.01 * k, hoverAt(Vec3(0, 0, 1), v), refAt(Vec3(0.2, 0, 1)), &out);
  EXPECT_NEAR(c.velocityIntegral().x(), p.velocity_integral_limit_m_s2.x(), 1e-9);
  // Saturated by the tilt limit (a huge error): the integral does not grow further.
  PidCascade sat(v, p);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(sat.step(0.01 * k, hoverAt(Vec3(0, 0, 1), v), refAt(Vec3(50, 0, 1)), &out),
                                         Status::kSaturated);
  EXPECT_LT(sat.velocityIntegral().x(), 0.01);
}

TEST(PidRateLoop, RateErrorGivesATorqueOfTheRightSignAndSize) {
  VehicleParams v;
  PidCascadeParams p;
  PidRateLoop loop(v, p);
  Allocation alloc(v);
  RateCommand cmd;
  cmd.t_s = 0.0;
  cmd.collective_thrust_N = v.mass_kg * v.gravity_m_s2;
  cmd.w_des_B = Vec3(1.0, -0.5, 0.2);
  cmd.w_dot_des_B.setZero();
  RotorCommand out;
  EXPECT_EQ(loop.step(0.0, cmd, still(), &out), Status::kOk);
  const Vec4 w = alloc.wrench(out.thrust_N);
  EXPECT_NEAR(w(0), cmd.collective_thrust_N, 1e-9);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(w(i + 1), p.rate_p[i] * cmd.w_des_B[i] * loop.fullTorque()[i], 1e-9) << i;
  // τ_full of this vehicle: 4 rotors × lever × half the thrust range.
  EXPECT_NEAR(loop.fullTorque().x(), 4 * 0.25 / (2 * std::sqrt(2.0)) * 0.5 * (v.rotor_thrust_max_N - v.rotor_thrust_min_N), 1e-9);
  // D on the measurement: an angular acceleration about +x gives a negative roll torque.
  loop.reset();
  cmd.w_des_B.setZero();
  FilteredSignals f = still();
  f.w_dot_f_B = Vec3(10.0, 0, 0);
  loop.step(0.0, cmd, f, &out);
  EXPECT_NEAR(alloc.wrench(out.thrust_N)(1), -p.rate_d.x() * 10.0 * loop.fullTorque().x(), 1e-9);
  // The integral grows with a held error and stops at its limit.
  loop.reset();
  cmd.w_des_B = Vec3(0.5, 0, 0);
  for (int k = 0; k < 5000; ++k) loop.step(0.002 * k, cmd, still(), &out);
  EXPECT_NEAR(loop.integral().x(), p.rate_integral_limit.x(), 1e-9);
  // Non-finite inputs: the last command, kInvalidInput.
  FilteredSignals bad = still();
  bad.w_f_B.x() = kNaN;
  const Vec4 before = out.thrust_N;
  EXPECT_EQ(loop.step(11.0, cmd, bad, &out), Status::kInvalidInput);
  EXPECT_EQ(out.thrust_N, before);
}

TEST(PidCascadeParams, ValidateNamesTheField) {
  PidCascadeParams p;
  p.rate_p.x() = -1.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("rate_p"), std::string::npos);
  }
}

}  // namespace
}  // namespace dapcf
