#include "dapcf/planning/speed_scheduler.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void SpeedSchedulerParams::validate() const {
  requirePositive("v_nom_m_s", v_nom_m_s);
  requirePositive("v_min_m_s", v_min_m_s);
  if (v_min_m_s > v_nom_m_s)
    throw ConfigError("v_min_m_s", "must be <= v_nom_m_s (" + detail::str(v_nom_m_s) + "), got " + detail::str(v_min_m_s));
  requireNonNegative("alpha_v", alpha_v);
  requireNonNegative("change_threshold_m_s", change_threshold_m_s);
}

SpeedScheduler::SpeedScheduler(const SpeedSchedulerParams& params) { reset(params); }

void SpeedScheduler::reset(const SpeedSchedulerParams& params) {
  params.validate();
  params_ = params;
  committed_ = kNaN;
}

double SpeedScheduler::limit(double d) const noexcept {
  if (!std::isfinite(d) || d < 0.0) return params_.v_min_m_s;
  return std::max(params_.v_min_m_s, std::min(params_.v_nom_m_s - params_.alpha_v * d, params_.v_nom_m_s));
}

Status SpeedScheduler::step(double t_s, double peak_intensity, SpeedLimit* out) noexcept {
  const bool bad = !std::isfinite(t_s) || !std::isfinite(peak_intensity) || peak_intensity < 0.0;
  out->t_s = t_s;
  out->v_max_m_s = limit(bad ? kNaN : peak_intensity);
  out->changed = !std::isfinite(committed_) || std::abs(out->v_max_m_s - committed_) > params_.change_threshold_m_s;
  return bad ? Status::kInvalidInput : Status::kOk;
}

}  // namespace dapcf
