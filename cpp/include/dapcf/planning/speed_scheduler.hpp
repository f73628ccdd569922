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
//
// Two optional terms beyond the paper (off by default; the ablation measures them), each an
// upper bound taken with the paper's v_max, never below v_min:
//   clearance   v_c = v_min + (v_nom − v_min)·clamp((c − c_lo)/(c_hi − c_lo), 0, 1), c the
//               clearance at the estimate (map distance − collision radius): narrower passages
//               are flown slower; unknown clearance gives v_min;
//   perception  the vehicle must stop inside the free space it knows although it reacts only
//               after a latency τ (odometry, mapping, planning): v τ + v²/(2 a_b) ≤ L_free, so
//               v_p = a_b (√(τ² + 2 L_free/a_b) − τ); and v ≤ v_degenerate while the state
//               estimator reports a degenerate direction.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

// What the optional terms read; NaN: not known.
struct SpeedContext {
  double clearance_m = kNaN;    // map distance at the estimate − collision radius
  double free_ahead_m = kNaN;   // known free path length ahead (inf or NaN: the plan reaches the goal)
  bool degenerate = false;      // the estimator cannot constrain a direction of its position
};

struct SpeedSchedulerParams {
  double v_nom_m_s = 1.05;
  double v_min_m_s = 0.3;
  double alpha_v = 0.12;                 // m/s per unit of disturbance intensity
  double change_threshold_m_s = 0.08;    // |Δv_max| that triggers a re-timing (planner)
  bool clearance_term = false;
  double clearance_low_m = 0.03;   // ours: at ≤ 3 cm a side fly v_min (below A*'s hard clearance margin)
  double clearance_high_m = 0.15;  // ours: from 15 cm a side v_nom (above the paper tunnels' 10.5 cm)
  bool perception_term = false;
  double reaction_latency_s = 0.2;  // ours: LIO 25-75 ms + a mapping frame 100 ms + a planner period
  double brake_decel_m_s2 = 1.0;    // a_max/2 of the planner's limits (its braking ramp)
  double degenerate_v_max_m_s = 0.5;  // ours (swept in the ablation): dead-reckoned along the axis
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("v_nom_m_s", &SpeedSchedulerParams::v_nom_m_s, "v_nom: the speed limit without disturbance, m/s (paper eq. (v_max))");
    v.field("v_min_m_s", &SpeedSchedulerParams::v_min_m_s, "v_min: the lowest speed limit, m/s");
    v.field("alpha_v", &SpeedSchedulerParams::alpha_v, "m/s per unit of disturbance intensity");
    v.field("change_threshold_m_s", &SpeedSchedulerParams::change_threshold_m_s, "|Δv_max| that triggers a re-timing (planner)");
    v.field("clearance_term", &SpeedSchedulerParams::clearance_term, "beyond the paper: also bound v_max by the clearance at the estimate, v_c = v_min + (v_nom − v_min)·clamp((c − c_lo)/(c_hi − c_lo), 0, 1)");
    v.field("clearance_low_m", &SpeedSchedulerParams::clearance_low_m, "c_lo: at this clearance or less fly v_min, m (ours)");
    v.field("clearance_high_m", &SpeedSchedulerParams::clearance_high_m, "c_hi: from this clearance the term allows v_nom, m (ours)");
    v.field("perception_term", &SpeedSchedulerParams::perception_term, "beyond the paper: stop inside the known free space after the reaction latency, v τ + v²/(2 a_b) ≤ L_free, and fly at most degenerate_v_max_m_s while the estimator is degenerate");
    v.field("reaction_latency_s", &SpeedSchedulerParams::reaction_latency_s, "τ: odometry latency + a mapping frame + a planner period, s (ours: 25-75 ms LIO, 100 ms frame, 100 ms planner)");
    v.field("brake_decel_m_s2", &SpeedSchedulerParams::brake_decel_m_s2, "a_b: braking deceleration assumed by the perception term, m/s² (the planner's a_max/2)");
    v.field("degenerate_v_max_m_s", &SpeedSchedulerParams::degenerate_v_max_m_s, "speed limit while the state estimator reports a degenerate direction, m/s (ours, swept)");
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

  // Pure map of eq. (v_max); non-finite or negative d̂_p gives v_min (the safe side). With the
  // optional terms on, also their bounds from `ctx`.
  double limit(double peak_intensity, const SpeedContext& ctx = SpeedContext()) const noexcept;

  // Hot path. kInvalidInput (output v_min, changed = true if the committed limit was higher)
  // for a non-finite or negative intensity or time.
  Status step(double t_s, double peak_intensity, SpeedLimit* out, const SpeedContext& ctx = SpeedContext()) noexcept;
  // The planner re-timed to out.v_max_m_s: later changes are measured from it.
  void commit(double v_max_m_s) noexcept { committed_ = v_max_m_s; }
  double committed() const noexcept { return committed_; }

 private:
  SpeedSchedulerParams params_;
  double committed_ = kNaN;
};

}  // namespace dapcf
