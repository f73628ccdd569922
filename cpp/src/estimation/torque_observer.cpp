#include "dapcf/estimation/torque_observer.hpp"

#include "dapcf/core/error.hpp"

namespace dapcf {

void TorqueObserverParams::validate() const {
  requirePositive("cutoff_hz", cutoff_hz);
  requirePositive("max_torque_Nm", max_torque_Nm);
}

TorqueObserver::TorqueObserver(const VehicleParams& vehicle, const TorqueObserverParams& params,
                               double sample_rate_hz)
    : p_(params),
      alloc_(vehicle),
      J_(vehicle.inertia_kg_m2.asDiagonal()),
      M_tau_(alloc_.torqueMatrix()),
      gyro_f_(butterworthParamsFor(params, sample_rate_hz)),
      rpm_f_(butterworthParamsFor(params, sample_rate_hz)) {}

void TorqueObserver::reset() noexcept {
  gyro_f_.clear();
  rpm_f_.clear();
  last_ = TorqueObserverOutput{};
}

Status TorqueObserver::step(const TorqueObserverInput& in, TorqueObserverOutput* out) noexcept {
  if (!in.gyro_B.allFinite() || !in.rpm.allFinite()) {
    *out = last_;
    return Status::kInvalidInput;
  }
  gyro_f_.step(in.gyro_B);
  const Vec4& rpm_f = rpm_f_.step(in.rpm);

  TorqueObserverOutput o;
  o.w_f_B = gyro_f_.value();
  o.w_dot_f_B = gyro_f_.derivative();
  o.thrust_f_N = alloc_.thrustFromRpm(rpm_f);
  o.tau_f_B = M_tau_ * o.thrust_f_N;
  o.tau_ext_raw_B = -o.tau_f_B + J_ * o.w_dot_f_B + o.w_f_B.cross(J_ * o.w_f_B);
  o.tau_ext_B = o.tau_ext_raw_B - offset_B_;
  Status s = Status::kOk;
  const double n = o.tau_ext_B.norm();
  if (n > p_.max_torque_Nm) {
    o.tau_ext_B *= p_.max_torque_Nm / n;
    s = Status::kSaturated;
  }
  last_ = o;
  *out = o;
  return s;
}

}  // namespace dapcf
