#pragma once
// Sensor models: noise, bias, rate and latency, all seeded. Defaults describe a flight
// controller IMU (ICM-42688-class noise densities plus airframe vibration), ESC rpm telemetry
// and LiDAR-inertial odometry at 100 Hz with 10 ms latency.
#include <cstdint>
#include <random>

#include "dapcf/core/ring_buffer.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct ImuParams {
  double rate_hz = 1000.0;
  double accel_noise_m_s2 = 0.05;     // white noise std per sample (vibration dominated)
  double gyro_noise_rad_s = 0.003;    // white noise std per sample
  double accel_bias_m_s2 = 0.02;      // std of the constant per-axis bias drawn at reset
  double gyro_bias_rad_s = 0.001;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("rate_hz", &ImuParams::rate_hz, "IMU sample rate, Hz");
    v.field("accel_noise_m_s2", &ImuParams::accel_noise_m_s2, "white noise std per sample (vibration dominated)");
    v.field("gyro_noise_rad_s", &ImuParams::gyro_noise_rad_s, "white noise std per sample");
    v.field("accel_bias_m_s2", &ImuParams::accel_bias_m_s2, "std of the constant per-axis bias drawn at reset");
    v.field("gyro_bias_rad_s", &ImuParams::gyro_bias_rad_s, "std of the constant per-axis gyro bias drawn at reset, rad/s");
  }
  void validate() const;
};

// Per-flight IMU errors of the ICM-42688-P (TDK DS-000347 rev 1.7, the IMU of Kakute H7-class
// flight controllers), drawn by the vehicle realisation. The residual bias left by the boot
// calibration is ImuParams' accel/gyro_bias (today's model); these add what that calibration does
// not remove: the scale-factor error (±0.5 % gyro and accel, DS-000347 Tables 1, 2), the
// cross-axis sensitivity (±1.25 %, Table 1), the bias and scale drift with the change of
// temperature since calibration (gyro ZRO ±0.005 dps/°C, accel zero-g ±0.15 mg/°C, sensitivity
// ±0.005 %/°C) and the sensor's white-noise floor (gyro 2.8 mdps/√Hz, accel 70 µg/√Hz), added in
// quadrature to ImuParams' vibration noise. Zero everywhere: the perfect IMU of ImuParams alone.
struct ImuErrorParams {
  double accel_scale_factor_std = 0.0;      // relative, per axis
  double gyro_scale_factor_std = 0.0;
  double accel_cross_axis_std = 0.0;        // relative, per off-diagonal term
  double gyro_cross_axis_std = 0.0;
  double accel_bias_temp_coeff_m_s2_K = 0.0;  // bound; drawn uniform in ±bound per axis
  double gyro_bias_temp_coeff_rad_s_K = 0.0;
  double scale_temp_coeff_per_K = 0.0;      // bound; drawn uniform in ±bound per axis and sensor
  double temperature_change_std_K = 0.0;    // std of the IMU's temperature change since calibration
  double accel_noise_density_m_s2_rtHz = 0.0;  // white-noise floor, (m/s²)/√Hz
  double gyro_noise_density_rad_s_rtHz = 0.0;  // (rad/s)/√Hz
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("accel_scale_factor_std", &ImuErrorParams::accel_scale_factor_std, "std of the accelerometer's relative scale-factor error per axis");
    v.field("gyro_scale_factor_std", &ImuErrorParams::gyro_scale_factor_std, "std of the gyroscope's relative scale-factor error per axis");
    v.field("accel_cross_axis_std", &ImuErrorParams::accel_cross_axis_std, "std of each off-diagonal accelerometer cross-axis term (relative)");
    v.field("gyro_cross_axis_std", &ImuErrorParams::gyro_cross_axis_std, "std of each off-diagonal gyroscope cross-axis term (relative)");
    v.field("accel_bias_temp_coeff_m_s2_K", &ImuErrorParams::accel_bias_temp_coeff_m_s2_K, "bound of the accelerometer bias drift per kelvin (drawn uniform in ±bound), m/s²/K");
    v.field("gyro_bias_temp_coeff_rad_s_K", &ImuErrorParams::gyro_bias_temp_coeff_rad_s_K, "bound of the gyroscope bias drift per kelvin (drawn uniform in ±bound), rad/s/K");
    v.field("scale_temp_coeff_per_K", &ImuErrorParams::scale_temp_coeff_per_K, "bound of the relative scale-factor drift per kelvin (drawn uniform in ±bound)");
    v.field("temperature_change_std_K", &ImuErrorParams::temperature_change_std_K, "std of the IMU's temperature change since its calibration, K");
    v.field("accel_noise_density_m_s2_rtHz", &ImuErrorParams::accel_noise_density_m_s2_rtHz, "accelerometer white-noise density, (m/s²)/√Hz, added in quadrature to the vibration noise");
    v.field("gyro_noise_density_rad_s_rtHz", &ImuErrorParams::gyro_noise_density_rad_s_rtHz, "gyroscope white-noise density, (rad/s)/√Hz, added in quadrature to the vibration noise");
  }
  void validate() const;
};

// One flight's IMU errors: measured = M (truth) + bias + noise, M = I + scale + cross-axis.
struct ImuErrors {
  Mat3 accel_matrix = Mat3::Identity();
  Mat3 gyro_matrix = Mat3::Identity();
  Vec3 accel_bias_m_s2 = Vec3::Zero();      // temperature drift, on top of ImuParams' bias
  Vec3 gyro_bias_rad_s = Vec3::Zero();
  double temperature_change_K = 0.0;
  double accel_noise_density_m_s2_rtHz = 0.0;
  double gyro_noise_density_rad_s_rtHz = 0.0;
};

// Draws one flight's errors from the spreads (all zero: the identity, no bias, no floor).
ImuErrors drawImuErrors(const ImuErrorParams& p, std::mt19937_64& rng);

struct RotorSpeedParams {
  double rate_hz = 500.0;
  double noise_rpm = 30.0;            // white noise std
  double quantisation_rpm = 10.0;     // telemetry resolution (0 = none)
  double latency_s = 0.0;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("rate_hz", &RotorSpeedParams::rate_hz, "ESC telemetry rate, Hz");
    v.field("noise_rpm", &RotorSpeedParams::noise_rpm, "white noise std");
    v.field("quantisation_rpm", &RotorSpeedParams::quantisation_rpm, "telemetry resolution (0 = none)");
    v.field("latency_s", &RotorSpeedParams::latency_s, "telemetry latency, s");
  }
  void validate() const;
};

struct OdometryParams {
  double rate_hz = 100.0;
  double latency_s = 0.010;
  double position_noise_m = 0.002;
  double velocity_noise_m_s = 0.01;
  double attitude_noise_rad = 0.002;
  double rate_noise_rad_s = 0.003;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("rate_hz", &OdometryParams::rate_hz, "odometry rate, Hz");
    v.field("latency_s", &OdometryParams::latency_s, "odometry latency, s");
    v.field("position_noise_m", &OdometryParams::position_noise_m, "white position noise std, m");
    v.field("velocity_noise_m_s", &OdometryParams::velocity_noise_m_s, "white velocity noise std, m/s");
    v.field("attitude_noise_rad", &OdometryParams::attitude_noise_rad, "white attitude noise std, rad");
    v.field("rate_noise_rad_s", &OdometryParams::rate_noise_rad_s, "white body-rate noise std, rad/s");
  }
  void validate() const;
};

struct SensorParams {
  ImuParams imu;
  RotorSpeedParams rotor_speed;
  OdometryParams odometry;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("imu", &SensorParams::imu, "IMU");
    v.field("rotor_speed", &SensorParams::rotor_speed, "ESC rotor-speed telemetry");
    v.field("odometry", &SensorParams::odometry, "odometry");
  }
  void validate() const;
};


class SensorSuite {
 public:
  SensorSuite(const SensorParams& params, const Allocation& alloc, double physics_dt_s);
  void reset(std::uint64_t seed);
  // The plant's own IMU errors and per-rotor thrust coefficients (rpm telemetry reports the
  // true rotor speed √(T_i / k_n,i)); by default a perfect IMU and the nominal k_n.
  void setPlant(const ImuErrors& imu, const Vec4& thrust_coeff_N_per_rpm2);
  const ImuErrors& imuErrors() const { return imu_err_; }
  // true_accel_W: true world acceleration of this step (for the accelerometer).
  void sample(double t_s, const VehicleState& truth, const Vec3& true_accel_W, const Vec3& gravity_W,
              SensorOutputs* out) noexcept;

 private:
  double noise(double sigma) noexcept { return sigma > 0.0 ? sigma * normal_(rng_) : 0.0; }
  bool due(double t_s, double rate_hz, double* next_s) noexcept;

  SensorParams p_;
  double dt_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Vec3 accel_bias_ = Vec3::Zero();
  Vec3 gyro_bias_ = Vec3::Zero();
  ImuErrors imu_err_;
  Vec4 k_n_;
  double accel_sigma_ = 0.0, gyro_sigma_ = 0.0;  // per-sample white noise, vibration + floor
  double next_imu_ = 0.0, next_rpm_ = 0.0, next_odom_ = 0.0;
  RingBuffer<OdometrySample> odom_queue_;
  RingBuffer<RotorSpeedSample> rpm_queue_;
};

}  // namespace dapcf
