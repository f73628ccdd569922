#include "dapcf/estimation/force_observer.hpp"

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void ForceObserverParams::validate() const {
  requirePositive("cutoff_hz", cutoff_hz);
  requirePositive("max_force_N", max_force_N);
}

ForceObserver::ForceObserver(const VehicleParams& vehicle, const ForceObserverParams& params, double sample_rate_hz)
    : p_(params),
      mass_(vehicle.mass_kg),
      k_n_(vehicle.thrust_coeff_N_per_rpm2),
      gamma_(vehicle.rotor_drag_kg_s),
      accel_f_(butterworthParamsFor(params, sample_rate_hz)),
      rpm_f_(butterworthParamsFor(params, sample_rate_hz)),
      drag_f_(butterworthParamsFor(params, sample_rate_hz)) {
  vehicle.validate();
}

void ForceObserver::reset() noexcept {
  accel_f_.clear();
  rpm_f_.clear();
  drag_f_.clear();
  last_ = ForceObserverOutput{};
}

Status ForceObserver::step(const ForceObserverInput& in, ForceObserverOutput* out) noexcept {
  if (!in.specific_force_B.allFinite() || !in.rpm.allFinite() || !in.q_WB.allFinite() || !in.v_W.allFinite() ||
      !(in.q_WB.norm() > 0.5)) {
    *out = last_;
    return Status::kInvalidInput;
  }
  const Mat3 R = rotationFromWxyz<double>(in.q_WB.normalized());
  const Vec3 drag_B = gamma_.cwiseProduct(R.transpose() * in.v_W);

  const Vec3& a_f = accel_f_.step(in.specific_force_B);
  // Filtering Ω (not Ω²) follows the paper's T̂ = k_n Ω_fᵀΩ_f; the square of a signal that
  // moves a few percent around hover differs from the filtered square by second-order terms.
  const Vec4& rpm_f = rpm_f_.step(in.rpm);
  const Vec3& drag_f = drag_f_.step(drag_B);

  const double thrust = k_n_ * rpm_f.squaredNorm();
  Vec3 f_B = mass_ * a_f + drag_f;
  f_B.z() -= thrust;

  ForceObserverOutput o;
  o.f_ext_raw_B = f_B;
  o.thrust_f_N = thrust;
  o.f_ext_W = R * (f_B - offset_B_);
  Status s = Status::kOk;
  const double n = o.f_ext_W.norm();
  if (n > p_.max_force_N) {
    o.f_ext_W *= p_.max_force_N / n;
    s = Status::kSaturated;
  }
  last_ = o;
  *out = o;
  return s;
}

}  // namespace dapcf
