#pragma once
// The controllers' state estimate from the vehicle's streams, by one of two estimators:
//   observer_prediction  position from the latest odometry predicted over its age with its
//       velocity, p̂(t) = p_odo + v_odo (t − t_odo); attitude and velocity from the observer's IMU
//       propagation (dual_loop_observer.hpp) where it has them, else the odometry's; body rates
//       from the observer's filtered gyro, else the raw gyro;
//   eskf  position, velocity and attitude from the error-state Kalman filter fusing the IMU with
//       the delayed odometry (error_state_filter.hpp); body rates the observer's filtered gyro (else
//       the raw gyro) minus the filter's gyro bias; with its position covariance and degeneracy.
// Both: rotor thrusts from the ESC telemetry through the allocation's rpm → thrust map, each
// stream's age (the supervisor's watchdogs) and whether the odometry turned non-finite.
#include <memory>

#include "dapcf/core/status.hpp"
#include "dapcf/estimation/error_state_filter.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

enum class EstimatorKind { kObserverPrediction = 0, kEskf = 1 };

struct StateEstimatorInputs {
  Vec4 q_WB_observer = nanVec4();  // observer attitude (NaN before it has one)
  Vec3 v_W_observer = nanVec3();
  Vec3 w_B_filtered = nanVec3();   // low-passed gyro
};

struct StateEstimate {
  double t_s = kNaN;
  VehicleState state;
  double odometry_age_s = kNaN, imu_age_s = kNaN, rotor_speed_age_s = kNaN;
  bool odometry_nonfinite = false;
  // Uncertainty (eskf only, NaN otherwise): the largest position 1σ.
  double position_std_max_m = kNaN;
  // Position directions the odometry could not constrain: the eskf's last update, or the last
  // odometry sample's own count for observer_prediction.
  int degenerate_directions = 0;
};

class StateEstimator {
 public:
  explicit StateEstimator(const VehicleParams& vehicle, EstimatorKind kind = EstimatorKind::kObserverPrediction,
                          const ErrorStateFilterParams& eskf = {});
  void reset();
  // observer_prediction: the samples the observer accepted (the flight system feeds the same
  // samples to both); eskf: every sample (the filter checks its own).
  void addImu(const ImuSample& m) noexcept;
  void addRotorSpeed(const RotorSpeedSample& m) noexcept;
  void addOdometry(const OdometrySample& m) noexcept;
  // A non-finite odometry sample: the estimate stops trusting odometry until a finite one.
  void rejectOdometry() noexcept { odom_nonfinite_ = true; }
  static bool finite(const OdometrySample& m) noexcept;
  // Whether this estimator can use the sample: finite() for observer_prediction; for eskf a
  // finite time, position and attitude (velocity and rates may be missing).
  bool usable(const OdometrySample& m) const noexcept;
  EstimatorKind kind() const noexcept { return kind_; }
  // The filter (eskf), null otherwise.
  const ErrorStateFilter* filter() const noexcept { return filter_.get(); }
  Status step(double t_s, const StateEstimatorInputs& in, StateEstimate* out) const noexcept;
  const Vec3& lastGyro() const { return last_gyro_B_; }

 private:
  Status stepEskf(double t_s, const StateEstimatorInputs& in, StateEstimate* out) const noexcept;

  Allocation alloc_;
  EstimatorKind kind_;
  std::unique_ptr<ErrorStateFilter> filter_;
  double last_imu_t_ = kNaN, last_rpm_t_ = kNaN, last_odom_t_ = kNaN;
  OdometrySample last_odom_;
  Vec4 last_thrust_N_ = nanVec4();
  Vec3 last_gyro_B_ = nanVec3();
  bool odom_nonfinite_ = false;
};

}  // namespace dapcf
