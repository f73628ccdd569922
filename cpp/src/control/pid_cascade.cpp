#include "dapcf/control/pid_cascade.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/control/so3_attitude.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void PidCascadeParams::validate() const {
  requireAllPositive("position_p_1_s", position_p_1_s);
  requireAllPositive("velocity_p_1_s", velocity_p_1_s);
  requireAllNonNegative("velocity_i_1_s2", velocity_i_1_s2);
  requireAllNonNegative("velocity_d", velocity_d);
  requireAllPositive("velocity_integral_limit_m_s2", velocity_integral_limit_m_s2);
  requirePositive("velocity_derivative_cutoff_hz", velocity_derivative_cutoff_hz);
  requireInRange("max_tilt_rad", max_tilt_rad, 0.05, 1.4);
  requireAllPositive("attitude_p_1_s", attitude_p_1_s);
  requirePositive("rate_max_rad_s", rate_max_rad_s);
  requireAllPositive("rate_p", rate_p);
  requireAllNonNegative("rate_i", rate_i);
  requireAllNonNegative("rate_d", rate_d);
  requireAllPositive("rate_integral_limit", rate_integral_limit);
}

namespace {

// Conditional integration with a clamp: a step that would grow the state is skipped while the
// output is saturated.
void integrate(Vec3* xi, const Vec3& rate, double dt, bool saturated, const Vec3& limit) {
  for (int i = 0; i < 3; ++i) {
    const double d = rate[i] * dt;
    if (saturated && std::abs((*xi)[i] + d) > std::abs((*xi)[i])) continue;
    (*xi)[i] = std::clamp((*xi)[i] + d, -limit[i], limit[i]);
  }
}

constexpr double kMaxStepS = 0.1;  // a longer gap integrates and differentiates nothing

}  // namespace

PidCascade::PidCascade(const VehicleParams& vehicle, const PidCascadeParams& params) : v_(vehicle), p_(params) {
  v_.validate();
  p_.validate();
}

void PidCascade::reset() {
  xi_v_.setZero();
  v_dot_f_.setZero();
  last_t_ = kNaN;
  saturated_ = false;
}

Status PidCascade::step(double t_s, const VehicleState& s, const FlatOutput& ref, RateCommand* out) noexcept {
  const double hover_total = v_.mass_kg * v_.gravity_m_s2;
  out->t_s = t_s;
  out->w_dot_des_B.setZero();
  if (!std::isfinite(t_s) || !s.finite() || !ref.p.allFinite() || !ref.v.allFinite() || !ref.a.allFinite() ||
      !std::isfinite(ref.yaw)) {
    out->collective_thrust_N = hover_total;
    out->w_des_B.setZero();
    out->thrust_ff_N = Vec4::Constant(hover_total / 4.0);
    return Status::kInvalidInput;
  }
  const double dt = std::isfinite(last_t_) ? t_s - last_t_ : 0.0;
  const bool stepped = dt > 0.0 && dt <= kMaxStepS;
  if (stepped) {
    // First-order low-pass of the finite-difference derivative (D on the measurement).
    const double alpha = dt / (dt + 1.0 / (2.0 * M_PI * p_.velocity_derivative_cutoff_hz));
    v_dot_f_ += alpha * ((s.v_W - v_prev_) / dt - v_dot_f_);
  } else {
    v_dot_f_.setZero();
  }
  last_t_ = t_s;
  v_prev_ = s.v_W;

  const Vec3 v_sp = ref.v + p_.position_p_1_s.cwiseProduct(ref.p - s.p_W);
  const Vec3 e_v = v_sp - s.v_W;
  if (stepped) integrate(&xi_v_, p_.velocity_i_1_s2.cwiseProduct(e_v), dt, saturated_, p_.velocity_integral_limit_m_s2);
  const Vec3 a_sp = ref.a + p_.velocity_p_1_s.cwiseProduct(e_v) + xi_v_ - p_.velocity_d.cwiseProduct(v_dot_f_);
  Vec3 f = v_.mass_kg * (a_sp + Vec3(0.0, 0.0, v_.gravity_m_s2));
  // Tilt and minimum-thrust limits, vertical component kept (PX4 gives altitude priority too).
  saturated_ = false;
  if (f.z() < 0.1 * hover_total) {
    f.z() = 0.1 * hover_total;
    saturated_ = true;
  }
  const double horiz = f.head<2>().norm(), max_h = f.z() * std::tan(p_.max_tilt_rad);
  if (horiz > max_h) {
    f.head<2>() *= max_h / horiz;
    saturated_ = true;
  }
  const double T_max = 4.0 * v_.rotor_thrust_max_N;
  if (f.norm() > T_max) {
    f *= T_max / f.norm();
    saturated_ = true;
  }
  const Mat3 R = rotationFromWxyz<double>(s.q_WB);
  const Mat3 R_sp = attitudeTarget(f, ref.yaw, R).R_des;
  // PX4's quaternion attitude error, shortest rotation.
  const Quat q_e(R.transpose() * R_sp);
  const double sign = q_e.w() >= 0.0 ? 1.0 : -1.0;
  Vec3 w_sp = 2.0 * sign * p_.attitude_p_1_s.cwiseProduct(q_e.vec());
  w_sp.head<2>() = w_sp.head<2>().cwiseMax(-p_.rate_max_rad_s).cwiseMin(p_.rate_max_rad_s);
  w_sp.z() = std::clamp(w_sp.z(), -v_.yaw_rate_max_rad_s, v_.yaw_rate_max_rad_s);
  out->collective_thrust_N = f.norm();
  out->w_des_B = w_sp;
  out->thrust_ff_N = Vec4::Constant(f.norm() / 4.0).cwiseMax(v_.rotor_thrust_min_N).cwiseMin(v_.rotor_thrust_max_N);
  return saturated_ ? Status::kSaturated : Status::kOk;
}

PidRateLoop::PidRateLoop(const VehicleParams& vehicle, const PidCascadeParams& params)
    : p_((params.validate(), params)), alloc_(vehicle), saturation_(vehicle, IndiParams{}) {
  const double range = vehicle.rotor_thrust_max_N - vehicle.rotor_thrust_min_N;
  tau_full_ = alloc_.torqueMatrix().cwiseAbs().rowwise().sum() * (0.5 * range);
  reset();
  last_.t_s = 0.0;
  last_.thrust_N = Vec4::Constant(std::clamp(vehicle.hoverThrustPerRotorN(), vehicle.rotor_thrust_min_N, vehicle.rotor_thrust_max_N));
  last_.rpm = alloc_.rpmFromThrust(last_.thrust_N);
}

void PidRateLoop::reset() {
  xi_.setZero();
  last_t_ = kNaN;
  saturated_ = false;
}

Status PidRateLoop::step(double t_s, const RateCommand& cmd, const FilteredSignals& f, RotorCommand* out) noexcept {
  const bool ok = std::isfinite(t_s) && std::isfinite(cmd.collective_thrust_N) && cmd.w_des_B.allFinite() &&
                  f.w_f_B.allFinite() && f.w_dot_f_B.allFinite();
  if (!ok) {
    *out = last_;
    out->t_s = t_s;
    return Status::kInvalidInput;
  }
  const double dt = std::isfinite(last_t_) ? t_s - last_t_ : 0.0;
  last_t_ = t_s;
  const Vec3 e = cmd.w_des_B - f.w_f_B;
  if (dt > 0.0 && dt <= kMaxStepS) integrate(&xi_, p_.rate_i.cwiseProduct(e), dt, saturated_, p_.rate_integral_limit);
  const Vec3 u = p_.rate_p.cwiseProduct(e) + xi_ - p_.rate_d.cwiseProduct(f.w_dot_f_B);
  Vec4 wrench;
  wrench << cmd.collective_thrust_N, u.cwiseProduct(tau_full_);
  RotorCommand o;
  o.t_s = t_s;
  saturated_ = saturation_.allocate(wrench, &o.thrust_N);
  o.rpm = alloc_.rpmFromThrust(o.thrust_N);
  last_ = o;
  *out = o;
  return saturated_ ? Status::kSaturated : Status::kOk;
}

}  // namespace dapcf
