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
  // true_accel_W: true world acceleration of this step (for the accelerometer).
  void sample(double t_s, const VehicleState& truth, const Vec3& true_accel_W, const Vec3& gravity_W,
              SensorOutputs* out) noexcept;

 private:
  double noise(double sigma) noexcept { return sigma > 0.0 ? sigma * normal_(rng_) : 0.0; }
  bool due(double t_s, double rate_hz, double* next_s) noexcept;

  SensorParams p_;
  Allocation alloc_;
  double dt_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Vec3 accel_bias_ = Vec3::Zero();
  Vec3 gyro_bias_ = Vec3::Zero();
  double next_imu_ = 0.0, next_rpm_ = 0.0, next_odom_ = 0.0;
  RingBuffer<OdometrySample> odom_queue_;
  RingBuffer<RotorSpeedSample> rpm_queue_;
};

}  // namespace dapcf
