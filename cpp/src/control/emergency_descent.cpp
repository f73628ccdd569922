#include "dapcf/control/emergency_descent.hpp"

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void EmergencyDescentParams::validate() const {
  requireInRange("descent_thrust_ratio", descent_thrust_ratio, 0.5, 1.0);
  for (int i = 0; i < 3; ++i) requireNonNegative("attitude_gain_1_s", attitude_gain_1_s[i]);
  requirePositive("rate_gain_1_s", rate_gain_1_s);
}

EmergencyDescent::EmergencyDescent(const VehicleParams& vehicle, const EmergencyDescentParams& params)
    : v_(vehicle), p_(params), alloc_(vehicle) {
  params.validate();
}

void EmergencyDescent::reset(const Vec4& q_WB) {
  q_WB_ = q_WB.allFinite() ? q_WB : Vec4(1, 0, 0, 0);
  started_ = true;
}

Status EmergencyDescent::step(double t_s, const Vec3& gyro_B, double dt_s, RateCommand* out) noexcept {
  if (!started_) reset(Vec4(1, 0, 0, 0));
  const Vec3 gyro = gyro_B.allFinite() ? gyro_B : Vec3::Zero();
  q_WB_ = quatMultiply(q_WB_, quatFromRotationVector(gyro * dt_s)).normalized();
  const Mat3 R = rotationFromWxyz<double>(q_WB_);
  // Rotating about e3 × (world up in B) turns the body z axis toward world up.
  const Vec3 level_axis = Vec3(0, 0, 1).cross(R.transpose() * Vec3(0, 0, 1));
  out->t_s = t_s;
  out->collective_thrust_N = p_.descent_thrust_ratio * v_.mass_kg * v_.gravity_m_s2;
  out->w_des_B = p_.attitude_gain_1_s.cwiseProduct(level_axis);
  out->w_des_B.z() = 0.0;
  out->w_dot_des_B.setZero();
  const Vec3 J = v_.inertia_kg_m2;
  const Vec3 tau = J.cwiseProduct(p_.rate_gain_1_s * (out->w_des_B - gyro)) + gyro.cross(J.cwiseProduct(gyro));
  Vec4 wrench;
  wrench << out->collective_thrust_N, tau;
  out->thrust_ff_N = alloc_.thrusts(wrench);
  return Status::kOk;
}

}  // namespace dapcf
