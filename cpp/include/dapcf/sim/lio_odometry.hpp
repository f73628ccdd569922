#pragma once
// Odometry model of LiDAR-inertial odometry (FAST-LIO2 / FAST-LIVO2 class): one pose per LiDAR
// frame, stamped at the frame end and delivered after the processing latency, whose error
// follows from what the frame saw (docs/perception.md):
//  - translational information of the frame H = Σ nᵢnᵢᵀ/σᵢ² over its returns (nᵢ the surface
//    normal at the hit, σᵢ the range noise there): the Gauss-Newton information of point-to-plane
//    registration for the translation;
//  - eigen-directions of H with λ_k/λ_max ≥ ε are registered: the error there is drawn from
//    N(0, 1/λ_k + floor²) about the LIO's own map;
//  - eigen-directions below ε (a straight featureless tunnel's axis, open air) are not corrected:
//    the position there is dead-reckoned from the IMU (residual accelerometer bias, white
//    accelerometer noise, tilt error times gravity, and the velocity error it started with), and
//    what it drifts stays in the map, so registration later does not remove it (no loop closure);
//  - attitude: a small white error (attitude_std_rad), body rate: gyro white noise.
// The sample reports position_information_W (zero along degenerate directions), attitude σ and
// the number of degenerate directions. Preallocated; addFrame() and poll() allocate nothing.
#include <cstdint>
#include <random>

#include "dapcf/core/ring_buffer.hpp"
#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct LioOdometryParams {
  // Processing latency: frame end to availability. Mean and tail are the figures issue 18 gives
  // for FAST-LIVO2-class code (Zheng et al., "FAST-LIVO2", IEEE T-RO 2024; 25 ms mean, 75 ms
  // tail). latency_jitter off: every sample takes the mean. On: gamma-distributed with the mean
  // and shape latency_gamma_shape (2.6: its 99th percentile is 2.97× the mean, ≈ the tail/mean
  // ratio above), cut at the tail.
  double latency_s = 0.025;
  double latency_tail_s = 0.075;
  bool latency_jitter = false;
  double latency_gamma_shape = 2.6;
  // Degeneracy threshold on λ_k/λ_max (no published value; chosen, swept in docs/perception.md).
  double degeneracy_ratio = 0.01;
  // Floor added (in quadrature) to the registration error of a constrained direction: what the
  // point-to-plane information of thousands of points does not capture (map noise, voxel
  // downsampling, plane-fit error). Chosen.
  double position_floor_m = 0.01;
  // Velocity error 1σ of a registered direction (the filter's velocity after an update). Chosen.
  double velocity_std_m_s = 0.01;
  // IMU-class errors of the dead-reckoned directions. The Mid-360's built-in IMU is an
  // ICM-40609 (TDK DS-000330: accelerometer noise 100 µg/√Hz, gyro 4.5 mdps/√Hz).
  double accel_noise_density = 9.81e-4;      // m/s²/√Hz (100 µg/√Hz)
  double gyro_noise_density = 7.85e-5;       // rad/s/√Hz (4.5 mdps/√Hz), for the rate output
  double accel_bias_residual_m_s2 = 0.01;    // 1σ of the bias the LIO has not estimated, drawn at reset (chosen, ≈ 1 mg)
  double gyro_rate_bandwidth_hz = 100.0;     // bandwidth of the reported body rate (its white-noise σ = density·√bw); chosen
  // Attitude error 1σ per axis (white per frame). Chosen: 0.1°, the class of LIO/AHRS roll-pitch figures.
  double attitude_std_rad = 0.00175;
  int max_pending = 8;  // samples waiting for their latency (more are dropped, oldest first)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("latency_s", &LioOdometryParams::latency_s, "processing latency, frame end to availability (mean), s (FAST-LIVO2 class: 25 ms)");
    v.field("latency_tail_s", &LioOdometryParams::latency_tail_s, "longest latency, s (FAST-LIVO2 class: 75 ms)");
    v.field("latency_jitter", &LioOdometryParams::latency_jitter, "draw each latency from a gamma distribution with the mean, cut at the tail (off: every sample takes the mean)");
    v.field("latency_gamma_shape", &LioOdometryParams::latency_gamma_shape, "shape of the latency's gamma distribution (2.6: 99th percentile = 3× the mean)");
    v.field("degeneracy_ratio", &LioOdometryParams::degeneracy_ratio, "ε: an eigen-direction of the frame's information with λ_k/λ_max below it is degenerate (chosen, swept in docs/perception.md)");
    v.field("position_floor_m", &LioOdometryParams::position_floor_m, "registration error floor of a constrained direction, 1σ, m (chosen)");
    v.field("velocity_std_m_s", &LioOdometryParams::velocity_std_m_s, "velocity error 1σ of a registered direction, m/s (chosen)");
    v.field("accel_noise_density", &LioOdometryParams::accel_noise_density, "accelerometer white noise of the dead-reckoned directions, m/s²/√Hz (ICM-40609: 100 µg/√Hz)");
    v.field("gyro_noise_density", &LioOdometryParams::gyro_noise_density, "gyro white noise, rad/s/√Hz (ICM-40609: 4.5 mdps/√Hz)");
    v.field("accel_bias_residual_m_s2", &LioOdometryParams::accel_bias_residual_m_s2, "1σ per axis of the accelerometer bias left unestimated, drawn at reset, m/s² (chosen)");
    v.field("gyro_rate_bandwidth_hz", &LioOdometryParams::gyro_rate_bandwidth_hz, "bandwidth of the reported body rate, Hz (chosen)");
    v.field("attitude_std_rad", &LioOdometryParams::attitude_std_rad, "attitude error 1σ per axis, white per frame, rad (chosen: 0.1°)");
    v.field("max_pending", &LioOdometryParams::max_pending, "samples waiting for their latency");
  }
  void validate() const;
};

// What the model made of the last frame (tests, the ε sweep, logs).
struct LioFrameInfo {
  double t_s = kNaN;
  int points = 0;                      // returns with a normal
  Vec3 eigenvalues = nanVec3();        // of H, ascending, 1/m²
  Mat3 eigenvectors = Mat3::Constant(kNaN);  // columns, world frame
  int degenerate_directions = 0;
  Vec3 drift_W = nanVec3();            // error dead-reckoned so far (part of the position error)
  Vec3 position_error_W = nanVec3();   // of the sample: estimate − truth
};

class LioOdometry {
 public:
  explicit LioOdometry(const LioOdometryParams& params);
  // Seeds the noise, draws the residual bias, forgets the drift and the pending samples.
  void reset(std::uint64_t seed);
  // One frame ending at t_end_s: the returns' world normals and range σ (the first `count`
  // columns; NaN normals are skipped) and the true state at the frame end. Queues the sample.
  // kInvalidInput for bad input (nothing queued); frames must come in time order.
  Status addFrame(double t_end_s, const Eigen::Matrix3Xd& normals_W, const Eigen::VectorXd& sigma_m, int count,
                  const VehicleState& truth_end) noexcept;
  // Pops the oldest sample available by t_s (available = stamp + latency). false: none yet.
  bool poll(double t_s, OdometrySample* out) noexcept;
  const LioFrameInfo& lastFrame() const noexcept { return info_; }
  const LioOdometryParams& params() const noexcept { return p_; }

  // H = Σ nᵢnᵢᵀ/σᵢ² over the finite normals and σ (σ below 1 µm taken as 1 µm); *used = how many entered.
  static Mat3 information(const Eigen::Matrix3Xd& normals_W, const Eigen::VectorXd& sigma_m, int count, int* used) noexcept;

 private:
  struct Pending {
    double available_s = kNaN;
    OdometrySample sample;
  };
  double gauss() noexcept { return normal_(rng_); }
  Vec3 gauss3() noexcept { return Vec3(gauss(), gauss(), gauss()); }
  double drawLatency() noexcept;
  void propagate(double dt, const Mat3& R_WB, Vec3* dp) noexcept;

  LioOdometryParams p_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::gamma_distribution<double> gamma_{2.6, 1.0};
  Vec3 accel_bias_B_ = Vec3::Zero();
  Vec3 drift_W_ = Vec3::Zero();   // dead-reckoned error, kept by the map
  Vec3 vel_err_W_ = Vec3::Zero();
  Vec3 tilt_W_ = Vec3::Zero();    // attitude error of the last frame
  double last_t_ = kNaN;
  RingBuffer<Pending> pending_;
  LioFrameInfo info_;
};

}  // namespace dapcf
