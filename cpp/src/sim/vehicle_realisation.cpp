#include "dapcf/sim/vehicle_realisation.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void BatteryProfile::validate() const {
  requireInRange("cells_series", cells_series, 1, 14);
  requirePositive("capacity_Ah", capacity_Ah);
  requireInRange("cell_resistance_ohm", cell_resistance_ohm, 0.0, 1.0);
  requireInRange("cell_resistance_rel_std", cell_resistance_rel_std, 0.0, 0.3);
  requireInRange("initial_soc_min", initial_soc_min, 0.05, 1.0);
  requireInRange("initial_soc_max", initial_soc_max, initial_soc_min, 1.0);
  requireNonNegative("hover_power_W", hover_power_W);
  requireInRange("reference_cell_voltage_V", reference_cell_voltage_V, 3.0, 4.4);
}

void RealisationProfile::validate() const {
  // Up to 30 % relative: clipped at 3σ a drawn factor stays above 0.1.
  requireInRange("mass_rel_std", mass_rel_std, 0.0, 0.3);
  requireInRange("inertia_rel_std", inertia_rel_std, 0.0, 0.3);
  requireInRange("com_offset_std_m", com_offset_std_m, 0.0, 0.02);
  requireInRange("thrust_coeff_rel_std", thrust_coeff_rel_std, 0.0, 0.3);
  requireInRange("motor_gain_rel_std", motor_gain_rel_std, 0.0, 0.3);
  requireInRange("motor_time_constant_rel_std", motor_time_constant_rel_std, 0.0, 0.3);
  requireInRange("yaw_torque_coeff_rel_std", yaw_torque_coeff_rel_std, 0.0, 0.3);
  requireInRange("arm_position_std_m", arm_position_std_m, 0.0, 0.01);
  requireInRange("rotor_tilt_std_rad", rotor_tilt_std_rad, 0.0, 0.1);
  requireInRange("rotor_drag_rel_std", rotor_drag_rel_std, 0.0, 0.3);
  validateNested("battery", [&] { battery.validate(); });
  validateNested("imu", [&] { imu.validate(); });
}

namespace {

// Normal clipped at ±3σ; a zero σ draws nothing, so the all-zero profile is the nominal exactly.
double clippedGauss(std::mt19937_64& rng, double sigma) {
  if (!(sigma > 0.0)) return 0.0;
  const double z = std::normal_distribution<double>(0.0, 1.0)(rng);
  return sigma * std::clamp(z, -3.0, 3.0);
}

// SplitMix64 finaliser: neighbouring flight seeds give unrelated realisation streams.
std::uint64_t mixSeed(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

void drawBody(const RealisationProfile& p, std::mt19937_64& rng, VehicleRealisation* r) {
  r->body.mass_kg *= 1.0 + clippedGauss(rng, p.mass_rel_std);
  for (int a = 0; a < 3; ++a) r->body.inertia_kg_m2(a) *= 1.0 + clippedGauss(rng, p.inertia_rel_std);
  for (int a = 0; a < 3; ++a) r->body.rotor_drag_kg_s(a) *= 1.0 + clippedGauss(rng, p.rotor_drag_rel_std);
  for (int a = 0; a < 2; ++a) r->com_offset_B_m(a) = clippedGauss(rng, p.com_offset_std_m);
}

void drawRotors(const RealisationProfile& p, std::mt19937_64& rng, VehicleRealisation* r) {
  for (int i = 0; i < 4; ++i) {
    r->thrust_coeff_N_per_rpm2(i) *= 1.0 + clippedGauss(rng, p.thrust_coeff_rel_std);
    r->motor_gain(i) = 1.0 + clippedGauss(rng, p.motor_gain_rel_std);
    r->motor_time_constant_s(i) *= 1.0 + clippedGauss(rng, p.motor_time_constant_rel_std);
    r->yaw_torque_coeff_m(i) *= 1.0 + clippedGauss(rng, p.yaw_torque_coeff_rel_std);
    for (int a = 0; a < 2; ++a) r->rotor_position_B_m(a, i) += clippedGauss(rng, p.arm_position_std_m);
    const double tx = clippedGauss(rng, p.rotor_tilt_std_rad);
    const double ty = clippedGauss(rng, p.rotor_tilt_std_rad);
    if (tx != 0.0 || ty != 0.0)
      r->rotor_axis_B.col(i) = Eigen::AngleAxisd(tx, Vec3::UnitX()) * (Eigen::AngleAxisd(ty, Vec3::UnitY()) * Vec3::UnitZ());
  }
}

}  // namespace

VehicleRealisation nominalRealisation(const VehicleParams& nominal) {
  nominal.validate();
  VehicleRealisation r;
  r.body = nominal;
  const Allocation alloc(nominal);
  r.thrust_coeff_N_per_rpm2.setConstant(nominal.thrust_coeff_N_per_rpm2);
  r.motor_time_constant_s.setConstant(nominal.motor_time_constant_s);
  r.yaw_torque_coeff_m.setConstant(nominal.yaw_torque_coeff_m);
  for (int i = 0; i < 4; ++i) {
    r.rotor_position_B_m.col(i) = alloc.rotorPositionB(i);
    r.rotor_axis_B.col(i) = Vec3::UnitZ();
  }
  r.cell_resistance_ohm = r.battery.cell_resistance_ohm;
  r.initial_soc = r.battery.initial_soc_max;
  return r;
}

VehicleRealisation drawRealisation(const VehicleParams& nominal, const RealisationProfile& profile, std::uint64_t seed) {
  profile.validate();
  VehicleRealisation r = nominalRealisation(nominal);
  std::mt19937_64 rng(mixSeed(seed ^ 0x7265616c69736174ULL));
  // A fixed draw order: adding a spread to a profile does not move the others' streams.
  drawBody(profile, rng, &r);
  drawRotors(profile, rng, &r);
  r.battery = profile.battery;
  const BatteryProfile& b = profile.battery;
  r.initial_soc = b.initial_soc_max > b.initial_soc_min
                      ? std::uniform_real_distribution<double>(b.initial_soc_min, b.initial_soc_max)(rng)
                      : b.initial_soc_max;
  r.cell_resistance_ohm = b.cell_resistance_ohm * (1.0 + clippedGauss(rng, b.cell_resistance_rel_std));
  r.imu = drawImuErrors(profile.imu, rng);
  r.body.validate();
  return r;
}

double lipoOpenCircuitVoltage(double soc) {
  const double s = std::clamp(soc, 0.0, 1.0);
  return -1.031 * std::exp(-35.0 * s) + 3.685 + 0.2156 * s - 0.1178 * s * s + 0.3201 * s * s * s;
}

void Battery::reset(const VehicleRealisation& r, double nominal_weight_N) {
  p_ = r.battery;
  resistance_ = r.cell_resistance_ohm;
  weight_N_ = nominal_weight_N;
  soc_ = r.initial_soc;
  current_ = 0.0;
  v_cell_ = lipoOpenCircuitVoltage(soc_);
  factor_ = 1.0;
  if (p_.enabled) step(nominal_weight_N, 0.0);  // the loaded voltage at take-off thrust
}

double Battery::step(double total_thrust_N, double dt_s) noexcept {
  if (!p_.enabled) return factor_;
  const double power_cell_W = p_.hover_power_W * std::pow(std::max(total_thrust_N, 0.0) / weight_N_, 1.5) / p_.cells_series;
  const double ocv = lipoOpenCircuitVoltage(soc_);
  // P = (OCV − I R) I: the smaller root; past the pack's peak power it delivers OCV/(2R).
  if (resistance_ > 0.0) {
    const double disc = ocv * ocv - 4.0 * resistance_ * power_cell_W;
    current_ = disc > 0.0 ? (ocv - std::sqrt(disc)) / (2.0 * resistance_) : ocv / (2.0 * resistance_);
  } else {
    current_ = power_cell_W / ocv;
  }
  v_cell_ = ocv - current_ * resistance_;
  soc_ = std::max(0.0, soc_ - current_ * dt_s / (3600.0 * p_.capacity_Ah));
  const double ratio = v_cell_ / p_.reference_cell_voltage_V;
  factor_ = ratio * ratio;
  return factor_;
}

RealisedPlant::RealisedPlant(const VehicleRealisation& r) : r_(r), body_(r.body) {
  requireAllPositive("thrust_coeff_N_per_rpm2", r.thrust_coeff_N_per_rpm2);
  requireAllPositive("motor_gain", r.motor_gain);
  requireAllPositive("motor_time_constant_s", r.motor_time_constant_s);
  requireAllPositive("yaw_torque_coeff_m", r.yaw_torque_coeff_m);
  const Allocation& alloc = body_.allocation();
  const Eigen::Matrix<double, 3, 4> m_tau = alloc.torqueMatrix();
  for (int i = 0; i < 4; ++i) {
    gain_(i) = r.thrust_coeff_N_per_rpm2(i) / r.body.thrust_coeff_N_per_rpm2 * r.motor_gain(i) * r.motor_gain(i);
    const Vec3 n = r.rotor_axis_B.col(i).normalized();
    const Vec3 arm = r.rotor_position_B_m.col(i) - r.com_offset_B_m;
    d_force_B_.col(i) = n - Vec3::UnitZ();
    d_torque_B_.col(i) = arm.cross(n) + alloc.yawSign(i) * r.yaw_torque_coeff_m(i) * n - m_tau.col(i);
  }
}

StateVector RealisedPlant::derivative(const StateVector& x, const Vec4& u_eff, const ExternalWrench& w) const noexcept {
  const Vec4 t = x.segment<4>(sx::kT);
  const Mat3 R = rotationFromWxyz<double>(x.segment<4>(sx::kQ));
  ExternalWrench we;
  we.f_ext_W = w.f_ext_W + R * (d_force_B_ * t);
  we.tau_ext_B = w.tau_ext_B + d_torque_B_ * t;
  StateVector xd = body_.derivative(x, u_eff, we);
  const Vec4& sigma = r_.motor_time_constant_s;
  if (r_.body.motor_model == MotorModel::kThrustLag) {
    xd.segment<4>(sx::kT) = (u_eff - t).cwiseQuotient(sigma);
  } else {
    // The nominal model's speed lag (dynamics.cpp), with each rotor's own σ_i.
    for (int i = 0; i < 4; ++i) {
      const double ti = std::max(t(i), 1e-6);
      const double ui = std::max(u_eff(i), 0.0);
      xd(sx::kT + i) = 2.0 * (std::sqrt(ti * ui) - ti) / sigma(i);
    }
  }
  return xd;
}

StateVector RealisedPlant::rk4Step(const StateVector& x, const Vec4& u_eff, const ExternalWrench& w,
                                   double dt) const noexcept {
  const StateVector k1 = derivative(x, u_eff, w);
  const StateVector k2 = derivative(x + 0.5 * dt * k1, u_eff, w);
  const StateVector k3 = derivative(x + 0.5 * dt * k2, u_eff, w);
  const StateVector k4 = derivative(x + dt * k3, u_eff, w);
  StateVector xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  xn.segment<4>(sx::kQ).normalize();
  return xn;
}

}  // namespace dapcf
