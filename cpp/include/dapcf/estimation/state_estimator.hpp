#pragma once
// The controllers' state estimate from the vehicle's streams: position from the latest odometry
// predicted over its age with its velocity, p̂(t) = p_odo + v_odo (t − t_odo); attitude and
// velocity from the observer's IMU propagation (dual_loop_observer.hpp) where it has them, else
// the odometry's; body rates from the observer's filtered gyro, else the raw gyro; rotor thrusts
// from the ESC telemetry through the allocation's rpm → thrust map. It also reports each
// stream's age (the supervisor's watchdogs) and whether the odometry turned non-finite.
#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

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
};

class StateEstimator {
 public:
  explicit StateEstimator(const VehicleParams& vehicle);
  void reset();
  // Samples the observer accepted (the flight system feeds the same samples to both).
  void addImu(const ImuSample& m) noexcept;
  void addRotorSpeed(const RotorSpeedSample& m) noexcept;
  void addOdometry(const OdometrySample& m) noexcept;
  // A non-finite odometry sample: the estimate stops trusting odometry until a finite one.
  void rejectOdometry() noexcept { odom_nonfinite_ = true; }
  static bool finite(const OdometrySample& m) noexcept;
  Status step(double t_s, const StateEstimatorInputs& in, StateEstimate* out) const noexcept;
  const Vec3& lastGyro() const { return last_gyro_B_; }

 private:
  Allocation alloc_;
  double last_imu_t_ = kNaN, last_rpm_t_ = kNaN, last_odom_t_ = kNaN;
  OdometrySample last_odom_;
  Vec4 last_thrust_N_ = nanVec4();
  Vec3 last_gyro_B_ = nanVec3();
  bool odom_nonfinite_ = false;
};

}  // namespace dapcf
