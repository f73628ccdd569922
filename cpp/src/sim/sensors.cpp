#include "dapcf/sim/sensors.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void ImuParams::validate() const {
  requirePositive("rate_hz", rate_hz);
  requireNonNegative("accel_noise_m_s2", accel_noise_m_s2);
  requireNonNegative("gyro_noise_rad_s", gyro_noise_rad_s);
  requireNonNegative("accel_bias_m_s2", accel_bias_m_s2);
  requireNonNegative("gyro_bias_rad_s", gyro_bias_rad_s);
}

void ImuErrorParams::validate() const {
  requireInRange("accel_scale_factor_std", accel_scale_factor_std, 0.0, 0.1);
  requireInRange("gyro_scale_factor_std", gyro_scale_factor_std, 0.0, 0.1);
  requireInRange("accel_cross_axis_std", accel_cross_axis_std, 0.0, 0.1);
  requireInRange("gyro_cross_axis_std", gyro_cross_axis_std, 0.0, 0.1);
  requireNonNegative("accel_bias_temp_coeff_m_s2_K", accel_bias_temp_coeff_m_s2_K);
  requireNonNegative("gyro_bias_temp_coeff_rad_s_K", gyro_bias_temp_coeff_rad_s_K);
  requireInRange("scale_temp_coeff_per_K", scale_temp_coeff_per_K, 0.0, 1e-3);
  requireInRange("temperature_change_std_K", temperature_change_std_K, 0.0, 50.0);
  requireNonNegative("accel_noise_density_m_s2_rtHz", accel_noise_density_m_s2_rtHz);
  requireNonNegative("gyro_noise_density_rad_s_rtHz", gyro_noise_density_rad_s_rtHz);
}

namespace {
// A normal clipped at ±3σ (as the vehicle realisation's spreads); a zero spread draws nothing,
// so an all-zero profile leaves the stream and the values exact.
double gauss(std::mt19937_64& rng, double sigma) {
  return sigma > 0.0 ? sigma * std::clamp(std::normal_distribution<double>(0.0, 1.0)(rng), -3.0, 3.0) : 0.0;
}
double uniformPm(std::mt19937_64& rng, double bound) {
  return bound > 0.0 ? std::uniform_real_distribution<double>(-bound, bound)(rng) : 0.0;
}
Mat3 sensorMatrix(std::mt19937_64& rng, double scale_std, double cross_std, double scale_temp, double dT) {
  Mat3 m = Mat3::Identity();
  for (int i = 0; i < 3; ++i) m(i, i) += gauss(rng, scale_std) + uniformPm(rng, scale_temp) * dT;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (i != j) m(i, j) = gauss(rng, cross_std);
  return m;
}
}  // namespace

ImuErrors drawImuErrors(const ImuErrorParams& p, std::mt19937_64& rng) {
  p.validate();
  ImuErrors e;
  e.temperature_change_K = gauss(rng, p.temperature_change_std_K);
  const double dT = e.temperature_change_K;
  e.accel_matrix = sensorMatrix(rng, p.accel_scale_factor_std, p.accel_cross_axis_std, p.scale_temp_coeff_per_K, dT);
  e.gyro_matrix = sensorMatrix(rng, p.gyro_scale_factor_std, p.gyro_cross_axis_std, p.scale_temp_coeff_per_K, dT);
  for (int i = 0; i < 3; ++i) e.accel_bias_m_s2(i) = uniformPm(rng, p.accel_bias_temp_coeff_m_s2_K) * dT;
  for (int i = 0; i < 3; ++i) e.gyro_bias_rad_s(i) = uniformPm(rng, p.gyro_bias_temp_coeff_rad_s_K) * dT;
  e.accel_noise_density_m_s2_rtHz = p.accel_noise_density_m_s2_rtHz;
  e.gyro_noise_density_rad_s_rtHz = p.gyro_noise_density_rad_s_rtHz;
  return e;
}

void RotorSpeedParams::validate() const {
  requirePositive("rate_hz", rate_hz);
  requireNonNegative("noise_rpm", noise_rpm);
  requireNonNegative("quantisation_rpm", quantisation_rpm);
  requireInRange("latency_s", latency_s, 0.0, 1.0);
}

void OdometryParams::validate() const {
  requirePositive("rate_hz", rate_hz);
  requireInRange("latency_s", latency_s, 0.0, 1.0);
  requireNonNegative("position_noise_m", position_noise_m);
  requireNonNegative("velocity_noise_m_s", velocity_noise_m_s);
  requireNonNegative("attitude_noise_rad", attitude_noise_rad);
  requireNonNegative("rate_noise_rad_s", rate_noise_rad_s);
}

void SensorParams::validate() const {
  validateNested("imu", [&] { imu.validate(); });
  validateNested("rotor_speed", [&] { rotor_speed.validate(); });
  validateNested("odometry", [&] { odometry.validate(); });
}

namespace {
// Queue room for every sample that can be in flight during the latency, plus slack.
std::size_t queueCapacity(double rate_hz, double latency_s) {
  return static_cast<std::size_t>(std::ceil(rate_hz * latency_s)) + 4;
}
}  // namespace

SensorSuite::SensorSuite(const SensorParams& params, const Allocation& alloc, double physics_dt_s)
    : p_(params),
      dt_(physics_dt_s),
      odom_queue_(queueCapacity(params.odometry.rate_hz, params.odometry.latency_s)),
      rpm_queue_(queueCapacity(params.rotor_speed.rate_hz, params.rotor_speed.latency_s)) {
  p_.validate();
  setPlant(ImuErrors{}, Vec4::Constant(alloc.thrustFromRpm(1.0)));
}

namespace {
// Per-sample std of vibration noise plus a white floor of density N sampled at rate f
// (bandwidth f/2): σ² = σ_vib² + N² f / 2.
double sampleSigma(double vibration, double density, double rate_hz) {
  return density > 0.0 ? std::sqrt(vibration * vibration + density * density * 0.5 * rate_hz) : vibration;
}
}  // namespace

void SensorSuite::setPlant(const ImuErrors& imu, const Vec4& thrust_coeff_N_per_rpm2) {
  if (!imu.accel_matrix.allFinite() || !imu.gyro_matrix.allFinite() || !imu.accel_bias_m_s2.allFinite() ||
      !imu.gyro_bias_rad_s.allFinite())
    throw ConfigError("imu_errors", "must be finite");
  requireAllPositive("thrust_coeff_N_per_rpm2", thrust_coeff_N_per_rpm2);
  imu_err_ = imu;
  k_n_ = thrust_coeff_N_per_rpm2;
  accel_sigma_ = sampleSigma(p_.imu.accel_noise_m_s2, imu.accel_noise_density_m_s2_rtHz, p_.imu.rate_hz);
  gyro_sigma_ = sampleSigma(p_.imu.gyro_noise_rad_s, imu.gyro_noise_density_rad_s_rtHz, p_.imu.rate_hz);
}

void SensorSuite::reset(std::uint64_t seed) {
  rng_.seed(seed);
  normal_.reset();
  for (int i = 0; i < 3; ++i) accel_bias_(i) = noise(p_.imu.accel_bias_m_s2);
  for (int i = 0; i < 3; ++i) gyro_bias_(i) = noise(p_.imu.gyro_bias_rad_s);
  next_imu_ = next_rpm_ = next_odom_ = 0.0;
  odom_queue_.clear();
  rpm_queue_.clear();
}

bool SensorSuite::due(double t_s, double rate_hz, double* next_s) noexcept {
  // Half a physics step of tolerance keeps a 1 kHz sensor on a 1 kHz simulator every step.
  if (t_s + 0.5 * dt_ < *next_s) return false;
  const double period = 1.0 / rate_hz;
  *next_s = (std::floor(t_s / period + 0.5) + 1.0) * period;
  return true;
}

void SensorSuite::sample(double t_s, const VehicleState& x, const Vec3& accel_W, const Vec3& gravity_W,
                         SensorOutputs* out) noexcept {
  out->has_imu = out->has_rotor_speed = out->has_odometry = false;
  const Mat3 R = rotationFromWxyz<double>(x.q_WB);

  if (due(t_s, p_.imu.rate_hz, &next_imu_)) {
    out->has_imu = true;
    out->imu.t_s = t_s;
    const Vec3 f_B = imu_err_.accel_matrix * (R.transpose() * (accel_W - gravity_W));
    const Vec3 w_B = imu_err_.gyro_matrix * x.w_B;
    for (int i = 0; i < 3; ++i) {
      out->imu.specific_force_B(i) = f_B(i) + accel_bias_(i) + imu_err_.accel_bias_m_s2(i) + noise(accel_sigma_);
      out->imu.gyro_B(i) = w_B(i) + gyro_bias_(i) + imu_err_.gyro_bias_rad_s(i) + noise(gyro_sigma_);
    }
  }

  if (due(t_s, p_.rotor_speed.rate_hz, &next_rpm_)) {
    RotorSpeedSample s;
    s.t_s = t_s;
    const Vec4 rpm = x.thrust_N.cwiseMax(0.0).cwiseQuotient(k_n_).cwiseSqrt();
    for (int i = 0; i < 4; ++i) {
      double r = rpm(i) + noise(p_.rotor_speed.noise_rpm);
      if (p_.rotor_speed.quantisation_rpm > 0.0)
        r = std::round(r / p_.rotor_speed.quantisation_rpm) * p_.rotor_speed.quantisation_rpm;
      s.rpm(i) = std::max(0.0, r);
    }
    rpm_queue_.push(s);
  }
  if (!rpm_queue_.empty() && rpm_queue_.front().t_s + p_.rotor_speed.latency_s <= t_s + 0.5 * dt_) {
    out->has_rotor_speed = true;
    out->rotor_speed = rpm_queue_.front();
    rpm_queue_.pop();
  }

  if (due(t_s, p_.odometry.rate_hz, &next_odom_)) {
    OdometrySample o;
    o.t_s = t_s;
    for (int i = 0; i < 3; ++i) {
      o.p_W(i) = x.p_W(i) + noise(p_.odometry.position_noise_m);
      o.v_W(i) = x.v_W(i) + noise(p_.odometry.velocity_noise_m_s);
      o.w_B(i) = x.w_B(i) + noise(p_.odometry.rate_noise_rad_s);
    }
    Vec3 rv;
    for (int i = 0; i < 3; ++i) rv(i) = noise(p_.odometry.attitude_noise_rad);
    o.q_WB = quatMultiply(x.q_WB, quatFromRotationVector(rv)).normalized();
    odom_queue_.push(o);
  }
  if (!odom_queue_.empty() && odom_queue_.front().t_s + p_.odometry.latency_s <= t_s + 0.5 * dt_) {
    out->has_odometry = true;
    out->odometry = odom_queue_.front();
    odom_queue_.pop();
  }
}

}  // namespace dapcf
