#include "dapcf/control/position_integrator.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void PositionIntegratorParams::validate() const {
  requireAllNonNegative("gain_1_s3", gain_1_s3);
  requireAllPositive("limit_m_s2", limit_m_s2);
  requirePositive("max_step_s", max_step_s);
}

PositionIntegrator::PositionIntegrator(const PositionIntegratorParams& params) : p_(params) { p_.validate(); }

void PositionIntegrator::reset() {
  xi_.setZero();
  a_I_.setZero();
  last_t_ = kNaN;
}

Status PositionIntegrator::step(double t_s, const Vec3& e_p_W, bool saturated, Vec3* a_I_W) noexcept {
  if (!std::isfinite(t_s) || !e_p_W.allFinite()) {
    *a_I_W = a_I_;
    return Status::kInvalidInput;
  }
  const double dt = std::isfinite(last_t_) ? t_s - last_t_ : 0.0;
  last_t_ = t_s;
  if (dt > 0.0 && dt <= p_.max_step_s) {
    for (int i = 0; i < 3; ++i) {
      // Conditional integration: while saturated, only steps that unwind the state are taken.
      const double d = e_p_W[i] * dt;
      if (saturated && std::abs(xi_[i] + d) > std::abs(xi_[i])) continue;
      xi_[i] += d;
      if (p_.gain_1_s3[i] > 0.0) {
        const double xi_max = p_.limit_m_s2[i] / p_.gain_1_s3[i];
        xi_[i] = std::clamp(xi_[i], -xi_max, xi_max);
      }
    }
  }
  a_I_ = p_.gain_1_s3.cwiseProduct(xi_);
  *a_I_W = a_I_;
  return saturated ? Status::kSaturated : Status::kOk;
}

}  // namespace dapcf
