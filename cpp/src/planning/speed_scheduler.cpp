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
  requireNonNegative("clearance_low_m", clearance_low_m);
  if (!(clearance_high_m > clearance_low_m))
    throw ConfigError("clearance_high_m", "must be > clearance_low_m (" + detail::str(clearance_low_m) + "), got " +
                                              detail::str(clearance_high_m));
  requireNonNegative("reaction_latency_s", reaction_latency_s);
  requirePositive("brake_decel_m_s2", brake_decel_m_s2);
  requirePositive("degenerate_v_max_m_s", degenerate_v_max_m_s);
}

SpeedScheduler::SpeedScheduler(const SpeedSchedulerParams& params) { reset(params); }

void SpeedScheduler::reset(const SpeedSchedulerParams& params) {
  params.validate();
  params_ = params;
  committed_ = kNaN;
}

double SpeedScheduler::limit(double d, const SpeedContext& ctx) const noexcept {
  const SpeedSchedulerParams& p = params_;
  if (!std::isfinite(d) || d < 0.0) return p.v_min_m_s;
  double v = std::min(p.v_nom_m_s - p.alpha_v * d, p.v_nom_m_s);
  if (p.clearance_term) {
    const double c = ctx.clearance_m;
    const double f = std::isfinite(c) ? std::clamp((c - p.clearance_low_m) / (p.clearance_high_m - p.clearance_low_m), 0.0, 1.0)
                                      : 0.0;  // unknown clearance: the safe side
    v = std::min(v, p.v_min_m_s + (p.v_nom_m_s - p.v_min_m_s) * f);
  }
  if (p.perception_term) {
    const double L = ctx.free_ahead_m, a = p.brake_decel_m_s2, tau = p.reaction_latency_s;
    if (std::isfinite(L)) v = std::min(v, a * (std::sqrt(tau * tau + 2.0 * std::max(L, 0.0) / a) - tau));
    if (ctx.degenerate) v = std::min(v, p.degenerate_v_max_m_s);
  }
  return std::max(p.v_min_m_s, v);
}

Status SpeedScheduler::step(double t_s, double peak_intensity, SpeedLimit* out, const SpeedContext& ctx) noexcept {
  const bool bad = !std::isfinite(t_s) || !std::isfinite(peak_intensity) || peak_intensity < 0.0;
  out->t_s = t_s;
  out->v_max_m_s = limit(bad ? kNaN : peak_intensity, ctx);
  out->changed = !std::isfinite(committed_) || std::abs(out->v_max_m_s - committed_) > params_.change_threshold_m_s;
  return bad ? Status::kInvalidInput : Status::kOk;
}

}  // namespace dapcf
