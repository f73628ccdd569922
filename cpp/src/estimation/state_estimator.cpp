#include "dapcf/estimation/state_estimator.hpp"

#include <cmath>

namespace dapcf {

StateEstimator::StateEstimator(const VehicleParams& vehicle, EstimatorKind kind, const ErrorStateFilterParams& eskf)
    : alloc_(vehicle), kind_(kind) {
  if (kind_ == EstimatorKind::kEskf) filter_ = std::make_unique<ErrorStateFilter>(vehicle.gravity_m_s2, eskf);
}

void StateEstimator::reset() {
  last_imu_t_ = last_rpm_t_ = last_odom_t_ = kNaN;
  last_odom_ = OdometrySample{};
  last_thrust_N_ = nanVec4();
  last_gyro_B_ = nanVec3();
  odom_nonfinite_ = false;
  if (filter_) filter_->reset();
}

bool StateEstimator::finite(const OdometrySample& m) noexcept {
  return m.p_W.allFinite() && m.q_WB.allFinite() && m.v_W.allFinite() && m.w_B.allFinite();
}

bool StateEstimator::usable(const OdometrySample& m) const noexcept {
  if (kind_ == EstimatorKind::kObserverPrediction) return finite(m);
  return std::isfinite(m.t_s) && m.p_W.allFinite() && m.q_WB.allFinite();
}

void StateEstimator::addImu(const ImuSample& m) noexcept {
  if (filter_ && filter_->addImu(m) != Status::kOk) return;
  last_imu_t_ = m.t_s;
  last_gyro_B_ = m.gyro_B;
}

void StateEstimator::addRotorSpeed(const RotorSpeedSample& m) noexcept {
  last_rpm_t_ = m.t_s;
  last_thrust_N_ = alloc_.thrustFromRpm(m.rpm);
}

void StateEstimator::addOdometry(const OdometrySample& m) noexcept {
  if (filter_ && filter_->addOdometry(m) != Status::kOk) return;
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
  if (filter_) return stepEskf(t, in, out);
  out->degenerate_directions = last_odom_.degenerate_directions;
  VehicleState& s = out->state;
  s.p_W = last_odom_.p_W + last_odom_.v_W * (t - last_odom_t_);
  s.q_WB = in.q_WB_observer.allFinite() ? in.q_WB_observer : last_odom_.q_WB;
  s.v_W = in.v_W_observer.allFinite() ? in.v_W_observer : last_odom_.v_W;
  s.w_B = in.w_B_filtered.allFinite() ? in.w_B_filtered : last_gyro_B_;
  s.thrust_N = last_thrust_N_;
  return s.finite() ? Status::kOk : Status::kInvalidInput;
}

Status StateEstimator::stepEskf(double t, const StateEstimatorInputs& in, StateEstimate* out) const noexcept {
  FilterState x;
  if (filter_->stateAt(t, &x) != Status::kOk) return Status::kNotReady;
  const DegeneracyIndicator d = filter_->degeneracy();
  out->position_std_max_m = d.position_std_max_m;
  out->degenerate_directions = d.degenerate_directions;
  VehicleState& s = out->state;
  s.p_W = x.p_W;
  s.q_WB = x.q_WB;
  s.v_W = x.v_W;
  s.w_B = in.w_B_filtered.allFinite() ? Vec3(in.w_B_filtered - x.gyro_bias_B) : filter_->bodyRate();
  s.thrust_N = last_thrust_N_;
  return s.finite() ? Status::kOk : Status::kInvalidInput;
}

}  // namespace dapcf
