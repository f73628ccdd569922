#include "dapcf/estimation/state_estimator.hpp"

#include <cmath>

namespace dapcf {

StateEstimator::StateEstimator(const VehicleParams& vehicle) : alloc_(vehicle) {}

void StateEstimator::reset() {
  last_imu_t_ = last_rpm_t_ = last_odom_t_ = kNaN;
  last_odom_ = OdometrySample{};
  last_thrust_N_ = nanVec4();
  last_gyro_B_ = nanVec3();
  odom_nonfinite_ = false;
}

bool StateEstimator::finite(const OdometrySample& m) noexcept {
  return m.p_W.allFinite() && m.q_WB.allFinite() && m.v_W.allFinite() && m.w_B.allFinite();
}

void StateEstimator::addImu(const ImuSample& m) noexcept {
  last_imu_t_ = m.t_s;
  last_gyro_B_ = m.gyro_B;
}

void StateEstimator::addRotorSpeed(const RotorSpeedSample& m) noexcept {
  last_rpm_t_ = m.t_s;
  last_thrust_N_ = alloc_.thrustFromRpm(m.rpm);
}

void StateEstimator::addOdometry(const OdometrySample& m) noexcept {
  last_odom_t_ = m.t_s;
  last_odom_ = m;
  odom_nonfinite_ = false;
}

Status StateEstimator::step(double t, const StateEstimatorInputs& in, StateEstimate* out) const noexcept {
  out->t_s = t;
  out->odometry_age_s = std::isfinite(last_odom_t_) ? t - last_odom_t_ : kNaN;
  out->imu_age_s = std::isfinite(last_imu_t_) ? t - last_imu_t_ : kNaN;
  out->rotor_speed_age_s = std::isfinite(last_rpm_t_) ? t - last_rpm_t_ : kNaN;
  out->odometry_nonfinite = odom_nonfinite_;
  if (!std::isfinite(last_odom_t_)) return Status::kNotReady;
  VehicleState& s = out->state;
  s.p_W = last_odom_.p_W + last_odom_.v_W * (t - last_odom_t_);
  s.q_WB = in.q_WB_observer.allFinite() ? in.q_WB_observer : last_odom_.q_WB;
  s.v_W = in.v_W_observer.allFinite() ? in.v_W_observer : last_odom_.v_W;
  s.w_B = in.w_B_filtered.allFinite() ? in.w_B_filtered : last_gyro_B_;
  s.thrust_N = last_thrust_N_;
  return s.finite() ? Status::kOk : Status::kInvalidInput;
}

}  // namespace dapcf
