#pragma once
// Error-state Kalman filter (ESKF): body IMU at its own rate fused with delayed odometry.
//
// Nominal state x = (p_W, v_W, q_WB, b_a, b_g); error state δx = (δp, δv, δθ, δb_a, δb_g) ∈ R¹⁵
// with the attitude error local to the body, q = q̂ ⊗ Exp(δθ) (the local-error ESKF of J. Solà,
// "Quaternion kinematics for the error-state Kalman filter", arXiv:1711.02508, §5 and §7).
// IMU model (model/messages.hpp ImuSample, body frame, world z up, g = (0, 0, −g)):
//   f_m = Rᵀ(a − g) + b_a + n_a,  ω_m = ω + b_g + n_g,  ḃ_a = n_ba,  ḃ_g = n_bg,
// white noises of densities σ_a [m/s²/√Hz], σ_g [rad/s/√Hz], σ_ba [m/s³/√Hz], σ_bg [rad/s²/√Hz].
// Propagation over Δt between samples k−1 and k, inputs the mean of the two samples
// (a = f̄ − b_a, ω = ω̄ − b_g, R_m the attitude at mid-interval):
//   q⁺ = q ⊗ Exp(ωΔt),  v⁺ = v + (R_m a + g)Δt,  p⁺ = p + vΔt + ½(R_m a + g)Δt²,
//   P⁺ = F P Fᵀ + Q,  F = I except F_pv = IΔt, F_pθ = −½R[a]×Δt², F_pba = −½RΔt²,
//        F_vθ = −R[a]×Δt, F_vba = −RΔt, F_θθ = Exp(ωΔt)ᵀ, F_θbg = −IΔt,
//   Q = diag(0, σ_a²Δt I, σ_g²Δt I, σ_ba²Δt I, σ_bg²Δt I).
// Odometry update (OdometrySample, stamped at its measurement time t_m, delivered later):
//   y = (z_p − p̂, Log(q̂⁻¹ ⊗ q_m), z_v − v̂), H picks δp, δθ, δv; K = P Hᵀ(H P Hᵀ + V)⁻¹,
//   δx = K y, P = (I − KH) P (I − KH)ᵀ + K V Kᵀ (Joseph form), then x ← x ⊕ δx and
//   P ← G P Gᵀ with G_θθ = I − ½[δθ]× (the reset of Solà §7.2).
//   Position noise: the source's own information Λ_W (1/m², position_information_W) when it
//   gives one, else σ_p² I. Λ_W = U diag(λ) Uᵀ: rows Uᵀδp with variance 1/λ_k; a direction the
//   source calls degenerate (its degenerate_directions smallest eigenvalues) or with λ_k below
//   min_position_information_per_m2 is not observed at all (its row is zero): the estimate there
//   is the IMU's dead reckoning and its variance grows as the IMU integration's. The velocity
//   rows are projected on the same kept directions. Attitude: the source's attitude_std_rad,
//   else σ_θ.
// Out-of-sequence by latency: a preallocated ring holds, for every IMU sample of the last
// history_s, the sample and the filter state after it. A measurement stamped t_m rolls back to
// the last node at or before t_m, propagates to t_m exactly (the IMU interpolated at t_m),
// updates, and re-propagates through every buffered sample after t_m, rewriting their states.
// Odometry samples must come in time order (one source); one older than the last applied, or
// in the same IMU interval as it, or older than the history, is refused. One newer than the
// latest IMU sample waits (one slot) until the IMU passes it.
// Real-time contract: addImu(), addOdometry() and the readers are noexcept and allocate nothing
// (every buffer is sized in the constructor).
#include <cstdint>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

using Vec15 = Eigen::Matrix<double, 15, 1>;
using Mat15 = Eigen::Matrix<double, 15, 15>;

namespace ex {  // offsets into the error state
inline constexpr int kP = 0;
inline constexpr int kV = 3;
inline constexpr int kTheta = 6;
inline constexpr int kBa = 9;
inline constexpr int kBg = 12;
}  // namespace ex

struct ErrorStateFilterParams {
  // IMU noise densities: TDK InvenSense ICM-42688-P datasheet (front-page highlights): gyro
  // noise 2.8 mdps/√Hz, accelerometer noise 70 µg/√Hz (low-noise mode).
  double accel_noise_density = 70e-6 * 9.80665;                  // m/s²/√Hz
  double gyro_noise_density = 0.0028 * 3.14159265358979 / 180.0;  // rad/s/√Hz
  // Bias random walks: the datasheet gives none (only temperature drift); chosen small values of
  // the order used for MEMS IMUs of this class, so biases stay estimable.
  double accel_bias_walk = 1e-4;  // m/s³/√Hz (chosen)
  double gyro_bias_walk = 1e-5;   // rad/s²/√Hz (chosen)
  // Initial bias 1σ: 2.5× and 3× the bias spread of the simulated IMU (sim/sensors.hpp
  // ImuParams: 0.02 m/s², 0.001 rad/s), chosen so a calibrated IMU's residual bias is covered;
  // position and attitude start from the first odometry with its own noise.
  double initial_accel_bias_std = 0.05;   // m/s² (chosen)
  double initial_gyro_bias_std = 0.003;   // rad/s (chosen)
  double initial_velocity_std_m_s = 0.1;                          // chosen
  // Odometry noise used when the sample does not give its own: sim/sensors.hpp OdometryParams
  // defaults (2 mm, 2 mrad, 1 cm/s white noise).
  double odometry_position_std_m = 0.002;
  double odometry_attitude_std_rad = 0.002;
  double odometry_velocity_std_m_s = 0.01;
  bool use_odometry_velocity = true;  // fuse the odometry's velocity (constrained directions only)
  // > 0: the odometry's velocity is also fused along the directions whose position is dropped
  // (degenerate), with this 1σ. A LIO dead-reckons those on its own IMU, whose biases it
  // estimates online, so its velocity there drifts slowly; the filter's own IMU integration
  // along them (the flight controller's IMU, misalignment included) drifts faster. 0: dropped.
  double degenerate_velocity_std_m_s = 0.0;
  // A position direction with less information than this is not corrected (σ ≥ 1/√λ = 1 m:
  // chosen, far above any tunnel's clearance, so such a measurement carries nothing useful).
  double min_position_information_per_m2 = 1.0;
  // Buffered IMU history: LIO latency tail 75 ms (FAST-LIVO2-class, issue 18) plus a 100 ms
  // frame, with margin (chosen); the ring holds history_s × max_imu_rate_hz samples.
  double history_s = 0.3;
  double max_imu_rate_hz = 1000.0;  // the simulated flight controller IMU (sim/sensors.hpp)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("accel_noise_density", &ErrorStateFilterParams::accel_noise_density, "accelerometer white noise density σ_a, m/s²/√Hz (ICM-42688-P: 70 µg/√Hz)");
    v.field("gyro_noise_density", &ErrorStateFilterParams::gyro_noise_density, "gyro white noise density σ_g, rad/s/√Hz (ICM-42688-P: 2.8 mdps/√Hz)");
    v.field("accel_bias_walk", &ErrorStateFilterParams::accel_bias_walk, "accelerometer bias random walk σ_ba, m/s³/√Hz (chosen)");
    v.field("gyro_bias_walk", &ErrorStateFilterParams::gyro_bias_walk, "gyro bias random walk σ_bg, rad/s²/√Hz (chosen)");
    v.field("initial_accel_bias_std", &ErrorStateFilterParams::initial_accel_bias_std, "initial accelerometer bias 1σ, m/s² (chosen: 2.5× the simulated IMU's bias spread)");
    v.field("initial_gyro_bias_std", &ErrorStateFilterParams::initial_gyro_bias_std, "initial gyro bias 1σ, rad/s (chosen: 3× the simulated IMU's bias spread)");
    v.field("initial_velocity_std_m_s", &ErrorStateFilterParams::initial_velocity_std_m_s, "initial velocity 1σ about the first odometry's velocity (0 when it gives none), m/s (chosen)");
    v.field("odometry_position_std_m", &ErrorStateFilterParams::odometry_position_std_m, "odometry position 1σ when the sample gives no information matrix, m");
    v.field("odometry_attitude_std_rad", &ErrorStateFilterParams::odometry_attitude_std_rad, "odometry attitude 1σ per axis when the sample gives none, rad");
    v.field("odometry_velocity_std_m_s", &ErrorStateFilterParams::odometry_velocity_std_m_s, "odometry velocity 1σ per axis, m/s");
    v.field("use_odometry_velocity", &ErrorStateFilterParams::use_odometry_velocity, "fuse the odometry's velocity (in its constrained directions only)");
    v.field("degenerate_velocity_std_m_s", &ErrorStateFilterParams::degenerate_velocity_std_m_s, "> 0: the odometry's velocity is also fused along the directions whose position is dropped (degenerate), with this 1σ (a LIO dead-reckons them on its own, online-calibrated IMU); 0: dropped with the position");
    v.field("min_position_information_per_m2", &ErrorStateFilterParams::min_position_information_per_m2, "a position direction with less information is not corrected (> 0), 1/m² (chosen)");
    v.field("history_s", &ErrorStateFilterParams::history_s, "buffered IMU history for delayed odometry, s (latency tail + frame, chosen)");
    v.field("max_imu_rate_hz", &ErrorStateFilterParams::max_imu_rate_hz, "IMU rate the history is sized for, Hz");
  }
  // Throws ConfigError naming the field.
  void validate() const;
};

// The filter's estimate at one time.
struct FilterState {
  double t_s = kNaN;
  Vec3 p_W = nanVec3();
  Vec3 v_W = nanVec3();
  Vec4 q_WB = nanVec4();
  Vec3 accel_bias_B = nanVec3();
  Vec3 gyro_bias_B = nanVec3();
};

// What the last update saw of the odometry's degeneracy, and the position uncertainty now.
struct DegeneracyIndicator {
  double position_std_max_m = kNaN;  // largest position 1σ (√ of P_pp's largest eigenvalue)
  Vec3 least_constrained_W = nanVec3();  // its direction
  int degenerate_directions = 0;     // position directions the last update did not correct
  double last_update_t_s = kNaN;
};

class ErrorStateFilter {
 public:
  ErrorStateFilter(double gravity_m_s2, const ErrorStateFilterParams& params);
  void reset() noexcept;

  // kInvalidInput: non-finite or not after the previous sample.
  Status addImu(const ImuSample& m) noexcept;
  // kOk: applied, or held until the IMU reaches t_m. kInvalidInput: non-finite position or
  // attitude, out of order, or older than the history.
  Status addOdometry(const OdometrySample& m) noexcept;

  bool initialized() const noexcept { return initialized_; }
  // The latest state (at the last IMU sample).
  const FilterState& state() const noexcept;
  const Mat15& covariance() const noexcept;
  // Pose and velocity at t inside the history (linear / normalised-linear interpolation between
  // nodes), or past the last sample by constant-velocity, constant-rate extrapolation. kNotReady
  // before initialisation or before the history.
  Status stateAt(double t_s, FilterState* out) const noexcept;
  // Latest gyro sample minus the gyro bias estimate (NaN before the first sample).
  Vec3 bodyRate() const noexcept;
  DegeneracyIndicator degeneracy() const noexcept;
  // Times of the last applied odometry and how many samples were refused.
  double lastUpdateTime() const noexcept { return last_update_t_; }
  std::uint64_t refusedOdometry() const noexcept { return refused_; }
  const ErrorStateFilterParams& params() const noexcept { return p_; }

 private:
  struct Node {
    ImuSample imu;
    FilterState x;
    Mat15 P;
  };
  const Node& node(std::size_t i) const noexcept { return ring_[(head_ + i) % ring_.size()]; }
  Node& node(std::size_t i) noexcept { return ring_[(head_ + i) % ring_.size()]; }
  void push(const ImuSample& m) noexcept;
  void propagate(const FilterState& x0, const Mat15& P0, const ImuSample& a, const ImuSample& b, double dt,
                 FilterState* x1, Mat15* P1) const noexcept;
  void update(const OdometrySample& m, FilterState* x, Mat15* P) noexcept;
  void initialize(const OdometrySample& m, FilterState* x, Mat15* P) const noexcept;
  Status apply(const OdometrySample& m) noexcept;
  void replay(std::size_t j, bool at_node, const ImuSample& at_m, const FilterState& x_m, const Mat15& P_m) noexcept;
  std::ptrdiff_t lastNodeAtOrBefore(double t_s) const noexcept;

  ErrorStateFilterParams p_;
  Vec3 g_W_;
  std::vector<Node> ring_;
  std::size_t head_ = 0, size_ = 0;
  bool initialized_ = false;
  bool has_pending_ = false;
  OdometrySample pending_;
  double last_update_t_ = kNaN;
  std::uint64_t refused_ = 0;
  int last_degenerate_ = 0;
  FilterState empty_;
  Mat15 empty_P_ = Mat15::Constant(kNaN);
};

}  // namespace dapcf
