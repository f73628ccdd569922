#pragma once
// Disturbance-aware speed limit (paper §III-C, eq. (v_max)):
//   v_max(t) = F(v_nom − α_v d̂_p(t), v_min, v_nom),  F(b0, b1, b2) = max(b1, min(b0, b2)),
// with d̂_p the sliding-window peak of the disturbance intensity d(t) = w_f‖f̂‖ + w_τ‖τ̂‖
// (DisturbanceEstimate::peak_intensity, computed by the estimation layer; arrives here as a number).
//
// Defaults (ours; the paper gives no values): v_nom = 1.05 m/s (the paper's maxima, 0.93–1.05
// m/s, in open air), v_min = 0.3 m/s, α_v = 0.12 m/s per unit intensity, calibrated in our
// simulator so that the full system flies the paper tunnels at Table III's speeds: with the
// peak over a 1 s window d̂_p ≈ 3.7–4.5 in the 0.6 × 0.6 m sections and ≈ 2.7–3.5 in the sloped
// tunnel, seed 0 flew avg 0.48 / 0.55 / 0.48 m/s (straight / sloped / curved) against the
// paper's 0.47 / 0.64 / 0.50 m/s, in 7.8 / 6.6 / 7.7 s against 8.34 / 6.63 / 7.28 s.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

struct SpeedSchedulerParams {
  double v_nom_m_s = 1.05;
  double v_min_m_s = 0.3;
  double alpha_v = 0.12;                 // m/s per unit of disturbance intensity
  double change_threshold_m_s = 0.08;    // |Δv_max| that triggers a re-timing (planner)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("v_nom_m_s", &SpeedSchedulerParams::v_nom_m_s, "v_nom: the speed limit without disturbance, m/s (paper eq. (v_max))");
    v.field("v_min_m_s", &SpeedSchedulerParams::v_min_m_s, "v_min: the lowest speed limit, m/s");
    v.field("alpha_v", &SpeedSchedulerParams::alpha_v, "m/s per unit of disturbance intensity");
    v.field("change_threshold_m_s", &SpeedSchedulerParams::change_threshold_m_s, "|Δv_max| that triggers a re-timing (planner)");
  }
  void validate() const;
};

struct SpeedLimit {
  double t_s = kNaN;
  double v_max_m_s = kNaN;
  bool changed = false;  // differs from the last *committed* limit by more than the threshold
};

class SpeedScheduler {
 public:
  explicit SpeedScheduler(const SpeedSchedulerParams& params = SpeedSchedulerParams());
  void reset(const SpeedSchedulerParams& params);
  const SpeedSchedulerParams& params() const { return params_; }

  // Pure map of eq. (v_max); non-finite or negative d̂_p gives v_min (the safe side).
  double limit(double peak_intensity) const noexcept;

  // Hot path. kInvalidInput (output v_min, changed = true if the committed limit was higher)
  // for a non-finite or negative intensity or time.
  Status step(double t_s, double peak_intensity, SpeedLimit* out) noexcept;
  // The planner re-timed to out.v_max_m_s: later changes are measured from it.
  void commit(double v_max_m_s) noexcept { committed_ = v_max_m_s; }
  double committed() const noexcept { return committed_; }

 private:
  SpeedSchedulerParams params_;
  double committed_ = kNaN;
};

}  // namespace dapcf
