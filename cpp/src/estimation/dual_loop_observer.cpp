#include "dapcf/estimation/dual_loop_observer.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {
template <typename F>
void nested(const std::string& prefix, F&& validate) {
  try {
    validate();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    const std::string msg = what.substr(std::min(what.size(), e.field().size() + 2));
    throw ConfigError(prefix + "." + e.field(), msg);
  }
}

ButterworthParams filterCheck(double cutoff_hz, double fs) {
  ButterworthParams b;
  b.cutoff_hz = cutoff_hz;
  b.sample_rate_hz = fs;
  return b;
}

Status worst(Status a, Status b) {
  auto rank = [](Status s) {
    switch (s) {
      case Status::kOk: return 0;
      case Status::kSaturated: return 1;
      case Status::kNotReady: return 2;
      default: return 3;
    }
  };
  return rank(a) >= rank(b) ? a : b;
}
}  // namespace

void ObserverParams::validate() const {
  requirePositive("step_rate_hz", step_rate_hz);
  nested("force", [&] {
    force.validate();
    filterCheck(force.cutoff_hz, step_rate_hz).validate();
  });
  nested("torque", [&] {
    torque.validate();
    filterCheck(torque.cutoff_hz, step_rate_hz).validate();
  });
  nested("intensity", [&] { intensity.validate(); });
  requirePositive("calibration_duration_s", calibration_duration_s);
  requirePositive("sensor_timeout_s", sensor_timeout_s);
}

DualLoopObserver::DualLoopObserver(const VehicleParams& vehicle, const ObserverParams& params)
    : p_((params.validate(), params)),
      gravity_(vehicle.gravity_m_s2),
      force_(vehicle, params.force, params.step_rate_hz),
      torque_(vehicle, params.torque, params.step_rate_hz),
      intensity_(params.intensity) {
  reset();
}

void DualLoopObserver::reset() {
  force_.reset();
  torque_.reset();
  intensity_.reset();
  imu_f_sum_.setZero();
  imu_w_sum_.setZero();
  imu_count_ = 0;
  imu_last_ = ImuSample{};
  rpm_last_ = RotorSpeedSample{};
  odom_last_t_ = kNaN;
  q_WB_ = nanVec4();
  v_W_ = nanVec3();
  t_att_ = kNaN;
  t_last_step_ = kNaN;
  last_ = ObserverOutput{};
  calibrating_ = false;
  cal_start_ = kNaN;
  cal_f_sum_.setZero();
  cal_tau_sum_.setZero();
  cal_count_ = 0;
}

void DualLoopObserver::propagate(double t_s, const Vec3& gyro_B, const Vec3& specific_force_B) noexcept {
  if (!p_.propagate_attitude || !std::isfinite(t_att_)) return;
  const double dt = t_s - t_att_;
  // Only short gaps: beyond the sensor timeout the held attitude is stale anyway and
  // integrating a held rate over it would invent motion.
  if (!(dt > 0.0) || dt > p_.sensor_timeout_s) return;
  const Mat3 R = rotationFromWxyz<double>(q_WB_);
  v_W_ += (R * specific_force_B + Vec3(0.0, 0.0, -gravity_)) * dt;
  q_WB_ = quatMultiply(q_WB_, quatFromRotationVector(gyro_B * dt)).normalized();
  t_att_ = t_s;
}

Status DualLoopObserver::addImu(const ImuSample& s) noexcept {
  if (!std::isfinite(s.t_s) || !s.specific_force_B.allFinite() || !s.gyro_B.allFinite()) return Status::kInvalidInput;
  if (std::isfinite(imu_last_.t_s) && s.t_s < imu_last_.t_s) return Status::kInvalidInput;
  imu_last_ = s;
  imu_f_sum_ += s.specific_force_B;
  imu_w_sum_ += s.gyro_B;
  ++imu_count_;
  propagate(s.t_s, s.gyro_B, s.specific_force_B);
  return Status::kOk;
}

Status DualLoopObserver::addRotorSpeed(const RotorSpeedSample& s) noexcept {
  if (!std::isfinite(s.t_s) || !s.rpm.allFinite() || (s.rpm.array() < 0.0).any()) return Status::kInvalidInput;
  if (std::isfinite(rpm_last_.t_s) && s.t_s < rpm_last_.t_s) return Status::kInvalidInput;
  rpm_last_ = s;
  return Status::kOk;
}

Status DualLoopObserver::addOdometry(const OdometrySample& s) noexcept {
  if (!std::isfinite(s.t_s) || !s.q_WB.allFinite() || !s.v_W.allFinite() || !(s.q_WB.norm() > 0.5))
    return Status::kInvalidInput;
  if (std::isfinite(odom_last_t_) && s.t_s < odom_last_t_) return Status::kInvalidInput;
  odom_last_t_ = s.t_s;
  q_WB_ = s.q_WB.normalized();
  v_W_ = s.v_W;
  t_att_ = s.t_s;
  // Odometry arrives after its latency: bring it up to the newest IMU sample, holding that
  // sample over the gap.
  if (std::isfinite(imu_last_.t_s)) propagate(imu_last_.t_s, imu_last_.gyro_B, imu_last_.specific_force_B);
  return Status::kOk;
}

void DualLoopObserver::startCalibration(CalibrationScope scope) noexcept {
  calibrating_ = true;
  cal_scope_ = scope;
  cal_start_ = kNaN;  // set by the next valid step
  cal_f_sum_.setZero();
  cal_tau_sum_.setZero();
  cal_count_ = 0;
}

void DualLoopObserver::clearCalibration() noexcept {
  calibrating_ = calibrated_ = false;
  force_.setOffsetB(Vec3::Zero());
  torque_.setOffsetB(Vec3::Zero());
}

Status DualLoopObserver::setCalibration(const Vec3& force_offset_B, const Vec3& torque_offset_B) noexcept {
  if (!force_offset_B.allFinite() || !torque_offset_B.allFinite()) return Status::kInvalidInput;
  force_.setOffsetB(force_offset_B);
  torque_.setOffsetB(torque_offset_B);
  calibrating_ = false;
  calibrated_ = true;
  return Status::kOk;
}

Status DualLoopObserver::step(double t_s, ObserverOutput* out) noexcept {
  if (!std::isfinite(t_s) || (std::isfinite(t_last_step_) && t_s < t_last_step_)) {
    *out = last_;
    return Status::kInvalidInput;
  }
  const bool have_all = std::isfinite(imu_last_.t_s) && std::isfinite(rpm_last_.t_s) && std::isfinite(odom_last_t_);
  const bool fresh = have_all && t_s - imu_last_.t_s <= p_.sensor_timeout_s &&
                     t_s - rpm_last_.t_s <= p_.sensor_timeout_s && t_s - odom_last_t_ <= p_.sensor_timeout_s;
  if (!fresh) {
    *out = last_;
    return Status::kNotReady;
  }
  t_last_step_ = t_s;

  ForceObserverInput fin;
  TorqueObserverInput tin;
  if (p_.average_imu && imu_count_ > 0) {
    fin.specific_force_B = imu_f_sum_ / imu_count_;
    tin.gyro_B = imu_w_sum_ / imu_count_;
  } else {
    // No new IMU sample since the last step: the held one keeps the filters at their rate.
    fin.specific_force_B = imu_last_.specific_force_B;
    tin.gyro_B = imu_last_.gyro_B;
  }
  imu_f_sum_.setZero();
  imu_w_sum_.setZero();
  imu_count_ = 0;
  fin.rpm = rpm_last_.rpm;
  fin.q_WB = q_WB_;
  fin.v_W = v_W_;
  tin.rpm = rpm_last_.rpm;

  ForceObserverOutput fo;
  TorqueObserverOutput to;
  Status s = worst(force_.step(fin, &fo), torque_.step(tin, &to));
  if (s == Status::kInvalidInput) {
    *out = last_;
    return s;
  }

  if (calibrating_) {
    if (!std::isfinite(cal_start_)) cal_start_ = t_s;
    cal_f_sum_ += fo.f_ext_raw_B;
    cal_tau_sum_ += to.tau_ext_raw_B;
    ++cal_count_;
    if (t_s - cal_start_ >= p_.calibration_duration_s - 0.5 / p_.step_rate_hz) {
      Vec3 f = force_.offsetB(), tau = torque_.offsetB();
      const Vec3 f_mean = cal_f_sum_ / cal_count_;
      if (cal_scope_.force_xy) f.head<2>() = f_mean.head<2>();
      if (cal_scope_.force_z) f.z() = f_mean.z();
      if (cal_scope_.torque) tau = cal_tau_sum_ / cal_count_;
      force_.setOffsetB(f);
      torque_.setOffsetB(tau);
      calibrating_ = false;
      calibrated_ = true;
    }
  }

  ObserverOutput o;
  o.estimate.t_s = t_s;
  o.estimate.f_ext_W = fo.f_ext_W;
  o.estimate.tau_ext_B = to.tau_ext_B;
  s = worst(s, intensity_.step(t_s, fo.f_ext_W, to.tau_ext_B, &o.estimate.intensity, &o.estimate.peak_intensity));
  o.filtered.t_s = t_s;
  o.filtered.w_f_B = to.w_f_B;
  o.filtered.w_dot_f_B = to.w_dot_f_B;
  o.filtered.thrust_f_N = to.thrust_f_N;
  o.filtered.tau_f_B = to.tau_f_B;
  last_ = o;
  *out = o;
  return s;
}

}  // namespace dapcf
