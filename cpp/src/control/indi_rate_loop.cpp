#include "dapcf/control/indi_rate_loop.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void IndiParams::validate() const {
  requireAllNonNegative("rate_gain_1_s", rate_gain_1_s);
  requirePositive("yaw_rate_max_rad_s", yaw_rate_max_rad_s);
  requirePositive("angular_accel_max_rad_s2", angular_accel_max_rad_s2);
  if (mode != RateLoopMode::kIndi && mode != RateLoopMode::kPassThrough)
    throw ConfigError("mode", "must be indi or pass_through");
}

IndiRateLoop::IndiRateLoop(const VehicleParams& vehicle, const IndiParams& params)
    : p_((params.validate(), params)),
      alloc_((vehicle.validate(), vehicle)),
      J_(vehicle.inertia_kg_m2.asDiagonal()),
      u_min_(vehicle.rotor_thrust_min_N),
      u_max_(vehicle.rotor_thrust_max_N),
      hover_(std::clamp(vehicle.hoverThrustPerRotorN(), vehicle.rotor_thrust_min_N, vehicle.rotor_thrust_max_N)) {
  const Mat4& mi = alloc_.inverse();
  c_ = mi.col(0);
  rp_ = mi.middleCols<2>(1);
  yaw_ = mi.col(3);
  // The collective interval of the saturation divides by c_i: every rotor must add thrust.
  DAPCF_CHECK((c_.array() > 0.0).all());
  reset();
}

void IndiRateLoop::reset() {
  last_ = RotorCommand{};
  last_.t_s = 0.0;
  last_.thrust_N.setConstant(hover_);
  last_.rpm = alloc_.rpmFromThrust(last_.thrust_N);
  tau_d_.setZero();
}

bool IndiRateLoop::allocate(const Vec4& wrench, Vec4* thrust_N) const noexcept {
  const Vec4 u = alloc_.thrusts(wrench);
  if ((u.array() >= u_min_).all() && (u.array() <= u_max_).all()) {
    *thrust_N = u;
    return false;
  }
  // 1. Roll/pitch: largest λ ≤ 1 for which some collective fits λδ in the box. For rotors
  //    i, j the collective bounds (u_min − λδ_i)/c_i ≤ (u_max − λδ_j)/c_j are linear in λ.
  const Vec4 delta = rp_ * wrench.segment<2>(1);
  double lambda = 1.0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const double coef = delta(j) / c_(j) - delta(i) / c_(i);
      const double rhs = u_max_ / c_(j) - u_min_ / c_(i);
      if (coef > 0.0) lambda = std::min(lambda, rhs / coef);
    }
  lambda = std::max(0.0, lambda);
  const Vec4 d = lambda * delta;
  // 2. Collective: the interval every rotor allows, T clipped into it.
  double lo = -std::numeric_limits<double>::infinity(), hi = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 4; ++i) {
    lo = std::max(lo, (u_min_ - d(i)) / c_(i));
    hi = std::min(hi, (u_max_ - d(i)) / c_(i));
  }
  const double T = std::clamp(wrench(0), lo, std::max(lo, hi));
  // 3. Yaw: the largest fraction of τz that the remaining room allows.
  const Vec4 base = c_ * T + d;
  const Vec4 y = yaw_ * wrench(3);
  double s = 1.0;
  for (int i = 0; i < 4; ++i) {
    if (y(i) > 0.0) s = std::min(s, (u_max_ - base(i)) / y(i));
    if (y(i) < 0.0) s = std::min(s, (u_min_ - base(i)) / y(i));
  }
  s = std::clamp(s, 0.0, 1.0);
  // Rounding can leave a rotor a few ulps outside; the box is the hard constraint.
  *thrust_N = (base + s * y).cwiseMax(u_min_).cwiseMin(u_max_);
  return true;
}

Status IndiRateLoop::step(double t_s, const RateCommand& cmd, const FilteredSignals& f, RotorCommand* out) noexcept {
  auto passThrough = [&](Status ok_status) {
    Vec4 u = cmd.thrust_ff_N.cwiseMax(u_min_).cwiseMin(u_max_);
    RotorCommand o;
    o.t_s = t_s;
    o.thrust_N = u;
    o.rpm = alloc_.rpmFromThrust(u);
    last_ = o;
    *out = o;
    return u == cmd.thrust_ff_N ? ok_status : (ok_status == Status::kOk ? Status::kSaturated : ok_status);
  };
  auto reject = [&] {
    *out = last_;
    out->t_s = t_s;
    return Status::kInvalidInput;
  };
  if (!std::isfinite(t_s)) return reject();

  if (p_.mode == RateLoopMode::kPassThrough) {
    if (!cmd.thrust_ff_N.allFinite()) return reject();
    return passThrough(Status::kOk);
  }

  const bool cmd_ok = std::isfinite(cmd.collective_thrust_N) && cmd.w_des_B.allFinite() &&
                      (!p_.use_acceleration_feedforward || cmd.w_dot_des_B.allFinite());
  if (!cmd_ok) return reject();
  const bool filt_ok = f.w_f_B.allFinite() && f.w_dot_f_B.allFinite() && f.tau_f_B.allFinite();
  if (!filt_ok) {
    // Without the filtered rate INDI has no increment to add; the NMPC's own rotor thrusts are
    // the next best command.
    if (!cmd.thrust_ff_N.allFinite()) return reject();
    return passThrough(Status::kFallback);
  }

  Vec3 w_des = cmd.w_des_B;
  w_des.z() = std::clamp(w_des.z(), -p_.yaw_rate_max_rad_s, p_.yaw_rate_max_rad_s);
  Vec3 w_dot_d = p_.rate_gain_1_s.cwiseProduct(w_des - f.w_f_B);
  if (p_.use_acceleration_feedforward) w_dot_d += cmd.w_dot_des_B;
  w_dot_d = w_dot_d.cwiseMax(-p_.angular_accel_max_rad_s2).cwiseMin(p_.angular_accel_max_rad_s2);

  tau_d_ = f.tau_f_B + J_ * (w_dot_d - f.w_dot_f_B);
  Vec4 wrench;
  wrench << cmd.collective_thrust_N, tau_d_;
  RotorCommand o;
  o.t_s = t_s;
  const bool clipped = allocate(wrench, &o.thrust_N);
  o.rpm = alloc_.rpmFromThrust(o.thrust_N);
  last_ = o;
  *out = o;
  return clipped ? Status::kSaturated : Status::kOk;
}

}  // namespace dapcf
