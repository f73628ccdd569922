#include "dapcf/sim/sensors.hpp"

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
      alloc_(alloc),
      dt_(physics_dt_s),
      odom_queue_(queueCapacity(params.odometry.rate_hz, params.odometry.latency_s)),
      rpm_queue_(queueCapacity(params.rotor_speed.rate_hz, params.rotor_speed.latency_s)) {
  p_.validate();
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
    const Vec3 f_B = R.transpose() * (accel_W - gravity_W);
    for (int i = 0; i < 3; ++i) {
      out->imu.specific_force_B(i) = f_B(i) + accel_bias_(i) + noise(p_.imu.accel_noise_m_s2);
      out->imu.gyro_B(i) = x.w_B(i) + gyro_bias_(i) + noise(p_.imu.gyro_noise_rad_s);
    }
  }

  if (due(t_s, p_.rotor_speed.rate_hz, &next_rpm_)) {
    RotorSpeedSample s;
    s.t_s = t_s;
    const Vec4 rpm = alloc_.rpmFromThrust(x.thrust_N);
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
