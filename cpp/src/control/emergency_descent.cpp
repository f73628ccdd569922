#include "dapcf/control/emergency_descent.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void EmergencyDescentParams::validate() const {
  requireInRange("descent_thrust_ratio", descent_thrust_ratio, 0.5, 1.0);
  for (int i = 0; i < 3; ++i) requireNonNegative("attitude_gain_1_s", attitude_gain_1_s[i]);
  requirePositive("rate_gain_1_s", rate_gain_1_s);
  requireNonNegative("brake_gain_1_s", brake_gain_1_s);
  requireNonNegative("hold_gain_1_s2", hold_gain_1_s2);
  requireNonNegative("descent_speed_m_s", descent_speed_m_s);
  requireInRange("max_tilt_rad", max_tilt_rad, 0.0, 1.2);
}

EmergencyDescent::EmergencyDescent(const VehicleParams& vehicle, const EmergencyDescentParams& params)
    : v_(vehicle), p_(params), alloc_(vehicle) {
  params.validate();
}

void EmergencyDescent::reset(const Vec4& q_WB) { reset(q_WB, nanVec3(), nanVec3()); }

void EmergencyDescent::reset(const Vec4& q_WB, const Vec3& p_W, const Vec3& v_W, const Vec3& f_ext_W,
                             const Vec3& accel_bias_W) {
  accel_bias_W_ = accel_bias_W.allFinite() ? accel_bias_W : Vec3::Zero();
  f_ext_W_ = f_ext_W.allFinite() ? f_ext_W : Vec3::Zero();
  q_WB_ = q_WB.allFinite() ? q_WB : Vec4(1, 0, 0, 0);
  v_W_ = v_W.allFinite() ? v_W : nanVec3();
  hold_W_ = p_W.allFinite() ? p_W : nanVec3();
  p_W_ = hold_W_;
  started_ = true;
}

Status EmergencyDescent::command(double t_s, const Vec3& z_des_W, double collective_N, const Vec3& gyro,
                                 RateCommand* out) noexcept {
  const Mat3 R = rotationFromWxyz<double>(q_WB_);
  // Rotating about e3 × (z_des in B) turns the body z axis toward z_des.
  const Vec3 axis = Vec3(0, 0, 1).cross(R.transpose() * z_des_W);
  out->t_s = t_s;
  out->collective_thrust_N = collective_N;
  out->w_des_B = p_.attitude_gain_1_s.cwiseProduct(axis);
  out->w_des_B.z() = 0.0;
  out->w_dot_des_B.setZero();
  const Vec3 J = v_.inertia_kg_m2;
  // Without a measured rate no torque: a rate law on an unmeasured rate is a constant torque,
  // which spins the vehicle up (open loop) instead of levelling it.
  const Vec3 tau = gyro.allFinite() ? Vec3(J.cwiseProduct(p_.rate_gain_1_s * (out->w_des_B - gyro)) + gyro.cross(J.cwiseProduct(gyro)))
                                    : Vec3::Zero();
  Vec4 wrench;
  wrench << out->collective_thrust_N, tau;
  out->thrust_ff_N = alloc_.thrusts(wrench);
  return Status::kOk;
}

Status EmergencyDescent::step(double t_s, const EmergencySensors& in, double dt_s, RateCommand* out) noexcept {
  if (!started_) reset(Vec4(1, 0, 0, 0));
  const bool have_gyro = in.gyro_B.allFinite();
  // Odometry's velocity and attitude alone (its position refused) still measure the motion.
  const bool have_odom_vel = in.v_W.allFinite() && in.q_WB.allFinite();
  const bool have_odom = have_odom_vel && in.p_W.allFinite();
  const Vec3 rate = have_gyro ? in.gyro_B : (have_odom_vel && in.w_B.allFinite() ? in.w_B : nanVec3());
  const Vec3 gyro = rate.allFinite() ? rate : Vec3::Zero();  // for the attitude: no rate known, none assumed
  if (have_odom_vel) q_WB_ = in.q_WB.normalized();
  else q_WB_ = quatMultiply(q_WB_, quatFromRotationVector(gyro * dt_s)).normalized();
  const Mat3 R = rotationFromWxyz<double>(q_WB_);
  const double g = v_.gravity_m_s2, m = v_.mass_kg;
  if (have_odom_vel) v_W_ = in.v_W;
  else if (v_W_.allFinite() && in.specific_force_B.allFinite()) v_W_ += (R * in.specific_force_B - Vec3(0, 0, g) - accel_bias_W_) * dt_s;
  else if (!in.specific_force_B.allFinite()) v_W_ = nanVec3();  // no accelerometer: the velocity is gone
  if (have_odom) {
    p_W_ = in.p_W;
  } else if (v_W_.allFinite() && p_W_.allFinite()) {
    p_W_ += v_W_ * dt_s;
  } else {
    // The position track is broken (every stream gone): a hold point on it is lost with it.
    // Odometry that returns re-anchors the hold where the vehicle is then, so the law brakes
    // there rather than flying blind back to a point from before the gap.
    p_W_ = nanVec3();
    hold_W_ = nanVec3();
  }
  if (!v_W_.allFinite()) return command(t_s, Vec3(0, 0, 1), p_.descent_thrust_ratio * m * g, rate, out);
  Vec3 a = -p_.brake_gain_1_s * v_W_;
  a.z() = p_.brake_gain_1_s * (-p_.descent_speed_m_s - v_W_.z());
  if (p_W_.allFinite()) {
    if (!hold_W_.allFinite()) hold_W_ = p_W_;
    a.head<2>() -= p_.hold_gain_1_s2 * (p_W_ - hold_W_).head<2>();
  }
  Vec3 F = m * (a + Vec3(0, 0, g)) - Vec3(0, 0, f_ext_W_.z());
  F.z() = std::max(F.z(), 0.5 * m * g);
  const double h = F.head<2>().norm(), h_max = F.z() * std::tan(p_.max_tilt_rad);
  if (h > h_max) {
    const Vec2 u = in.along_W.allFinite() ? Vec2(in.along_W.head<2>()) : Vec2::Zero();
    if (u.norm() > 1e-6) {
      // Across the corridor first (up to the whole budget), along it with what is left.
      const Vec2 un = u.normalized();
      const Vec2 along = F.head<2>().dot(un) * un, across = F.head<2>() - along;
      const double c = across.norm();
      F.head<2>() = c >= h_max ? Vec2(across * (h_max / c))
                               : Vec2(across + along * (std::sqrt(h_max * h_max - c * c) / along.norm()));
    } else {
      F.head<2>() *= h_max / h;
    }
  }
  const double collective = std::clamp(F.dot(R.col(2)), 0.5 * m * g, 1.5 * m * g);
  return command(t_s, F.normalized(), collective, rate, out);
}

// Gyro only: level and sink on descent_thrust_ratio of hover.
Status EmergencyDescent::step(double t_s, const Vec3& gyro_B, double dt_s, RateCommand* out) noexcept {
  if (!started_) reset(Vec4(1, 0, 0, 0));
  const Vec3 gyro = gyro_B.allFinite() ? gyro_B : Vec3::Zero();
  q_WB_ = quatMultiply(q_WB_, quatFromRotationVector(gyro * dt_s)).normalized();
  return command(t_s, Vec3(0, 0, 1), p_.descent_thrust_ratio * v_.mass_kg * v_.gravity_m_s2, gyro_B, out);
}

}  // namespace dapcf
