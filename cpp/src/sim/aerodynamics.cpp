// Near-wall aerodynamics of AERO.md. Comments say why; the model itself is in the header and in
// docs/aerodynamics.md.
#include "dapcf/sim/aerodynamics.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// A factor 1/(1 − x) clipped to ≤ f_max (x ≥ 1 − 1/f_max would blow up).
double inverseFactor(double x, double f_max) {
  const double den = 1.0 - x;
  return den > 1.0 / f_max ? 1.0 / den : f_max;
}
}  // namespace

void WindParams::validate() const {
  requireFinite("constant_m_s", constant_m_s);
  requireNonNegative("gust_std_m_s", gust_std_m_s);
  requirePositive("gust_time_constant_s", gust_time_constant_s);
  requireNonNegative("fan_turbulence", fan_turbulence);
}

void AeroParams::validate() const {
  requireNonNegative("ground_gain", ground_gain);
  requireNonNegative("body_coeff", body_coeff);
  requirePositive("induced_velocity_m_s", induced_velocity_m_s);
  requirePositive("ceiling_k1", ceiling_k1);
  requireNonNegative("ceiling_k2_m", ceiling_k2_m);
  requireNonNegative("wall_suction", wall_suction);
  requireFinite("wall_range_radii", wall_range_radii);
  if (!(wall_range_radii > 1.0)) throw ConfigError("wall_range_radii", "must be > 1, got " + detail::str(wall_range_radii));
  requireInRange("wall_thrust_loss", wall_thrust_loss, 0.0, 0.5);
  requirePositive("wall_loss_decay", wall_loss_decay);
  requireFinite("factor_max", factor_max);
  if (!(factor_max > 1.0)) throw ConfigError("factor_max", "must be > 1, got " + detail::str(factor_max));
  requirePositive("min_distance_radii", min_distance_radii);
  requireNonNegative("turbulence_sigma0", turbulence_sigma0);
  requirePositive("confinement_ref", confinement_ref);
  requireNonNegative("confinement_exp", confinement_exp);
  requirePositive("confinement_range_m", confinement_range_m);
  requireNonNegative("surface_boost", surface_boost);
  requirePositive("surface_decay_m", surface_decay_m);
  requireInRange("rotor_correlation", rotor_correlation, 0.0, 1.0);
  requireNonNegative("buffet_lateral", buffet_lateral);
  requireNonNegative("buffet_longitudinal", buffet_longitudinal);
  requirePositive("speed_ref_m_s", speed_ref_m_s);
  requireNonNegative("speed_exp", speed_exp);
  requirePositive("correlation_length_m", correlation_length_m);
  requireNonNegative("recirculation_speed_m_s", recirculation_speed_m_s);
  requireNonNegative("frontal_area_m2", frontal_area_m2);
  requireInRange("blockage_max", blockage_max, 0.0, 0.95);
  requirePositive("surface_range_m", surface_range_m);
  try {
    wind.validate();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    throw ConfigError("wind." + e.field(), what.substr(e.field().size() + 2));
  }
}

AerodynamicEffect::AerodynamicEffect(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                                     const AeroParams& params)
    : world_(std::move(world)), vehicle_(vehicle), p_(params), alloc_(vehicle) {
  if (!world_) throw ConfigError("world", "an aerodynamic effect needs a world");
  vehicle_.validate();
  p_.validate();
  R_ = vehicle_.propeller_radius_m;
  a_ = alloc_.rotorOffsetM();
  d_ = 2.0 * a_;                 // adjacent rotors (FR–FL etc.)
  b_ = 2.0 * std::sqrt(2.0) * a_;  // diagonal rotors
  reset(0);
}

void AerodynamicEffect::reset(std::uint64_t seed) {
  rng_.seed(seed);
  normal_.reset();
  // Start the unit OU processes in their stationary distribution, so statistics hold from t = 0.
  noise_.u0 = normal();
  for (int i = 0; i < 4; ++i) noise_.u(i) = normal();
  for (int i = 0; i < 2; ++i) noise_.ub(i) = normal();
  for (int i = 0; i < 3; ++i) noise_.gust(i) = normal();
  details_ = AeroDetails{};
  status_ = Status::kOk;
}

EffectOutput AerodynamicEffect::evaluate(double, const VehicleState& s, double dt) noexcept {
  if (!s.finite() || !std::isfinite(dt) || !(dt > 0.0)) {
    status_ = Status::kInvalidInput;
    return EffectOutput{};
  }
  // Exact OU discretisation, x ← e^{−Δt/τ} x + √(1 − e^{−2Δt/τ}) ξ, so the process keeps unit
  // variance whatever the step and whatever τ does as the speed changes.
  const double speed = s.v_W.norm();
  const double tau_c = p_.correlation_length_m / (p_.recirculation_speed_m_s + speed);
  if (p_.turbulence_enabled) {
    const double a = std::exp(-dt / std::max(tau_c, 1e-6));
    const double b = std::sqrt(std::max(0.0, 1.0 - a * a));
    noise_.u0 = a * noise_.u0 + b * normal();
    for (int i = 0; i < 4; ++i) noise_.u(i) = a * noise_.u(i) + b * normal();
    for (int i = 0; i < 2; ++i) noise_.ub(i) = a * noise_.ub(i) + b * normal();
  }
  {
    const double a = std::exp(-dt / p_.wind.gust_time_constant_s);
    const double b = std::sqrt(std::max(0.0, 1.0 - a * a));
    for (int i = 0; i < 3; ++i) noise_.gust(i) = a * noise_.gust(i) + b * normal();
  }
  Noise nz = noise_;
  if (!p_.turbulence_enabled) {
    nz.u0 = 0.0;
    nz.u.setZero();
    nz.ub.setZero();
  }
  EffectOutput out = compute(s, nz, &details_);
  details_.tau_c_s = tau_c;
  const bool ok = out.delta_thrust_N.allFinite() && out.force_W.allFinite() && out.torque_B.allFinite() &&
                  out.v_air_W.allFinite() && std::isfinite(out.drag_gain);
  status_ = ok ? Status::kOk : Status::kInvalidInput;
  return ok ? out : EffectOutput{};
}

EffectOutput AerodynamicEffect::evaluateSteady(const VehicleState& s, AeroDetails* details) const noexcept {
  AeroDetails local;
  AeroDetails* d = details ? details : &local;
  if (!s.finite()) return EffectOutput{};
  Noise zero;
  EffectOutput out = compute(s, zero, d);
  d->tau_c_s = p_.correlation_length_m / (p_.recirculation_speed_m_s + s.v_W.norm());
  return out;
}

// One rotor's surroundings: the distances along ∓n to the nearest up- and down-facing
// surfaces, the ground and ceiling thrust factors they give, the product of the side walls'
// thrust losses, their suction force and the surface proximity that boosts the turbulence.
AerodynamicEffect::RotorNearWall AerodynamicEffect::rotorNearWall(const Vec3& p_i, const Vec3& n, double thrust_N,
                                                                  double ff, LocalSurfaces* ls) const noexcept {
  const double dmin = p_.min_distance_radii * R_;
  const double R2 = R_ * R_;
  const double d2 = d_ * d_, b2 = b_ * b_;
  world_->surfaces(p_i, p_.surface_range_m, ls);
  double z = kInf, h = kInf, eta_w = 1.0, near = 0.0;
  Vec3 fw_i = Vec3::Zero();
  for (int k = 0; k < ls->count; ++k) {
    const SurfacePatch& sp = ls->patch[static_cast<std::size_t>(k)];
    const double dist = std::max(sp.distance_m, 0.0);
    if (dist < 10.0 * p_.surface_decay_m) near += std::exp(-dist / p_.surface_decay_m);
    const double c = sp.normal.dot(n);
    if (c > 0.5) {
      z = std::min(z, dist / c);  // along −n to an up-facing surface
    } else if (c < -0.5) {
      h = std::min(h, dist / -c);  // along +n to a down-facing surface
    } else {
      const double x = std::max(dist, dmin) / R_;
      eta_w *= 1.0 - p_.wall_thrust_loss * std::exp(-(x - 1.0) / p_.wall_loss_decay);
      const double pull = std::clamp((p_.wall_range_radii - x) / (p_.wall_range_radii - 1.0), 0.0, 1.0);
      if (pull > 0.0) fw_i -= p_.wall_suction * pull * thrust_N * sp.normal;
    }
  }
  double eta_g = 1.0, eta_c = 1.0;
  if (std::isfinite(z)) {
    const double zz = std::max(z, dmin);
    const double z2 = 4.0 * zz * zz;
    const double self = R_ / (4.0 * zz);
    const double sg = self * self * ff + R2 * zz / std::pow(d2 + z2, 1.5) +
                      0.5 * R2 * zz / std::pow(2.0 * d2 + z2, 1.5) +
                      2.0 * p_.body_coeff * R2 * zz / std::pow(b2 + z2, 1.5);
    eta_g = inverseFactor(p_.ground_gain * sg, p_.factor_max);
  }
  if (std::isfinite(h)) {
    const double hh = std::max(h, dmin) + p_.ceiling_k2_m;
    eta_c = inverseFactor((R2 / (hh * hh)) / p_.ceiling_k1, p_.factor_max);
  }
  RotorNearWall out;
  out.floor_m = z;
  out.ceiling_m = h;
  out.eta_ground = eta_g;
  out.eta_ceiling = eta_c;
  out.eta_wall = eta_w;
  out.near = near;
  out.suction_W = fw_i;
  return out;
}

EffectOutput AerodynamicEffect::compute(const VehicleState& s, const Noise& nz, AeroDetails* det) const noexcept {
  EffectOutput out;
  const Mat3 R = rotationFromWxyz(Vec4(s.q_WB.normalized()));
  const Vec3 n = R.col(2);
  const Vec4 T = s.thrust_N.cwiseMax(0.0);
  const double speed = s.v_W.norm();
  const double vi_ratio = speed / p_.induced_velocity_m_s;
  const double ff = 1.0 / (1.0 + vi_ratio * vi_ratio);  // Cheeseman–Bennett forward-flight factor

  // Confinement and speed factor from the cross-section at the vehicle centre.
  const CrossSectionDistances cs = world_->crossSection(s.p_W, p_.surface_range_m);
  const double L = p_.confinement_range_m;
  const double a_open = std::max(1e-4, (std::min(cs.floor_m, L) + std::min(cs.ceiling_m, L)) *
                                           (std::min(cs.left_m, L) + std::min(cs.right_m, L)));
  const double fp = 2.0 * (a_ + R_);
  const double gamma = fp * fp / a_open;
  const double speed_factor = 1.0 / (1.0 + std::pow(speed / p_.speed_ref_m_s, p_.speed_exp));
  const double sigma_base = p_.turbulence_sigma0 * std::pow(gamma / p_.confinement_ref, p_.confinement_exp) * speed_factor;

  Vec3 wall_force = Vec3::Zero();
  Vec3 torque = Vec3::Zero();
  double sum_st = 0.0, sum_st2 = 0.0;
  const double sqrt_rho = std::sqrt(p_.rotor_correlation), sqrt_1rho = std::sqrt(1.0 - p_.rotor_correlation);
  LocalSurfaces ls;
  for (int i = 0; i < 4; ++i) {
    const Vec3 r_i = alloc_.rotorPositionB(i);
    const Vec3 p_i = s.p_W + R * r_i;
    const RotorNearWall rw = rotorNearWall(p_i, n, T(i), ff, &ls);
    const double z = rw.floor_m, h = rw.ceiling_m, eta_g = rw.eta_ground, eta_c = rw.eta_ceiling, near = rw.near;
    double eta_w = rw.eta_wall;
    const Vec3 fw_i = rw.suction_W;
    eta_w = std::min(eta_w, p_.factor_max);
    const double sigma_i = sigma_base * (1.0 + p_.surface_boost * near);
    const double eps = sigma_i * (sqrt_rho * nz.u0 + sqrt_1rho * nz.u(i));
    const double t_eff = T(i) * eta_g * eta_c * eta_w * (1.0 + eps);
    out.delta_thrust_N(i) = t_eff - T(i);
    wall_force += fw_i;
    torque += r_i.cross(R.transpose() * fw_i);
    sum_st += sigma_i * T(i);
    sum_st2 += (sigma_i * T(i)) * (sigma_i * T(i));
    det->eta_ground(i) = eta_g;
    det->eta_ceiling(i) = eta_c;
    det->eta_wall(i) = eta_w;
    det->floor_distance_m(i) = z;
    det->ceiling_distance_m(i) = h;
    det->sigma_rel(i) = sigma_i;
    det->epsilon(i) = eps;
  }
  // Horizontal buffeting in the local tunnel frame, scaled by the vertical force spread.
  const double sigma_fz = std::sqrt((1.0 - p_.rotor_correlation) * sum_st2 + p_.rotor_correlation * sum_st * sum_st);
  const Vec3 buffet = sigma_fz * (p_.buffet_longitudinal * nz.ub(0) * cs.tangent + p_.buffet_lateral * nz.ub(1) * cs.lateral);
  const Vec3 r_rotor(0.0, 0.0, vehicle_.rotor_plane_offset_m);
  torque += r_rotor.cross(R.transpose() * buffet);

  out.force_W = wall_force + buffet;
  out.torque_B = torque;
  const double beta = std::min(p_.frontal_area_m2 / a_open, p_.blockage_max);
  out.drag_gain = 1.0 / ((1.0 - beta) * (1.0 - beta));

  Vec3 v_air = p_.wind.constant_m_s;
  Vec3 fan = Vec3::Zero();
  if (p_.wind.fans_enabled) fan = world_->fanVelocity(s.p_W);
  v_air += fan + (p_.wind.gust_std_m_s + p_.wind.fan_turbulence * fan.norm()) * nz.gust;
  out.v_air_W = v_air;

  det->confinement = gamma;
  det->speed_factor = speed_factor;
  det->blockage = beta;
  det->sigma_fz_N = sigma_fz;
  det->wall_force_W = wall_force;
  det->buffet_force_W = buffet;
  det->cross_section = cs;
  return out;
}

ExternalWrench AerodynamicEffect::totalWrench(const EffectOutput& out, const VehicleState& s) const noexcept {
  ExternalWrench w;
  const Mat3 R = rotationFromWxyz(Vec4(s.q_WB.normalized()));
  const Vec4 wr = alloc_.wrench(out.delta_thrust_N);
  w.f_ext_W = out.force_W + R.col(2) * wr(0);
  w.tau_ext_B = out.torque_B + wr.tail<3>();
  return w;
}

}  // namespace dapcf
