#include "dapcf/control/geometric_controller.hpp"

#include <cmath>

#include "dapcf/control/so3_attitude.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void GeometricControllerParams::validate() const {
  requireAllPositive("position_gain_1_s2", position_gain_1_s2);
  requireAllPositive("velocity_gain_1_s", velocity_gain_1_s);
  requireAllPositive("attitude_gain_1_s", attitude_gain_1_s);
  requireInRange("max_tilt_rad", max_tilt_rad, 0.05, 1.4);
  requirePositive("pass_through_rate_gain_1_s", pass_through_rate_gain_1_s);
}

GeometricController::GeometricController(const VehicleParams& vehicle, const GeometricControllerParams& params)
    : v_(vehicle), p_(params), alloc_(vehicle) {
  v_.validate();
  p_.validate();
}

Status GeometricController::step(double t_s, const VehicleState& s, const FlatOutput& ref, const Vec3& f_ext_W,
                                 RateCommand* out) const noexcept {
  const double hover_total = v_.mass_kg * v_.gravity_m_s2;
  out->t_s = t_s;
  if (!s.finite() || !ref.p.allFinite() || !ref.v.allFinite() || !ref.a.allFinite() || !std::isfinite(ref.yaw) ||
      !f_ext_W.allFinite()) {
    // Level, hover thrust: the least harmful command without a usable state.
    out->collective_thrust_N = hover_total;
    out->w_des_B.setZero();
    out->w_dot_des_B.setZero();
    out->thrust_ff_N = Vec4::Constant(hover_total / 4.0);
    return Status::kInvalidInput;
  }
  const Mat3 R = rotationFromWxyz<double>(s.q_WB);
  const Vec3 g(0.0, 0.0, -v_.gravity_m_s2);
  const Vec3 e_p = ref.p - s.p_W;
  const Vec3 e_v = ref.v - s.v_W;
  const Vec3 drag = R * v_.rotor_drag_kg_s.asDiagonal() * R.transpose() * s.v_W;
  Vec3 f_des = v_.mass_kg * (ref.a + p_.position_gain_1_s2.cwiseProduct(e_p) + p_.velocity_gain_1_s.cwiseProduct(e_v) - g) -
               f_ext_W + drag;
  Status status = Status::kOk;
  // Limit the tilt of the thrust direction, keeping its vertical component.
  const double horiz = f_des.head<2>().norm();
  const double max_h = std::max(f_des.z(), 0.1 * hover_total) * std::tan(p_.max_tilt_rad);
  if (f_des.z() < 0.1 * hover_total) {
    f_des.z() = 0.1 * hover_total;
    status = Status::kSaturated;
  }
  if (horiz > max_h) {
    f_des.head<2>() *= max_h / horiz;
    status = Status::kSaturated;
  }
  const Vec3 e_R = attitudeTarget(f_des, ref.yaw, R).e_R;
  const double T = f_des.dot(R.col(2));
  out->collective_thrust_N = std::max(T, 4.0 * v_.rotor_thrust_min_N);
  out->w_des_B = -p_.attitude_gain_1_s.cwiseProduct(e_R);
  out->w_des_B.z() = std::clamp(out->w_des_B.z(), -v_.yaw_rate_max_rad_s, v_.yaw_rate_max_rad_s);
  out->w_dot_des_B.setZero();
  // Thrusts for a pass-through rate loop: a proportional rate law folded into the rotors.
  const Vec3 tau = v_.inertia_kg_m2.cwiseProduct(p_.pass_through_rate_gain_1_s * (out->w_des_B - s.w_B)) +
                   s.w_B.cross(v_.inertia_kg_m2.cwiseProduct(s.w_B));
  Vec4 wrench;
  wrench << out->collective_thrust_N, tau;
  out->thrust_ff_N = alloc_.thrusts(wrench).cwiseMax(v_.rotor_thrust_min_N).cwiseMin(v_.rotor_thrust_max_N);
  return status;
}

}  // namespace dapcf
