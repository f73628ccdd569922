#pragma once
// Disturbance-aware speed limit (paper §III-C, eq. (v_max)):
//   v_max(t) = F(v_nom − α_v d̂_p(t), v_min, v_nom),  F(b0, b1, b2) = max(b1, min(b0, b2)),
// with d̂_p the sliding-window peak of the disturbance intensity d(t) = w_f‖f̂‖ + w_τ‖τ̂‖
// (DisturbanceEstimate::peak_intensity, computed by the estimation layer; arrives here as a number).
//
// Defaults (ours; the paper gives no values): v_nom = 1.05 m/s, v_min = 0.3 m/s, α_v = 0.3 m/s
// per unit intensity. In our simulator the intensity in the 0.6 m tunnel is ≈2.5 at 0.3 m/s,
// ≈1.9 at 0.6 m/s and ≈1.5 at 1.0 m/s (/work/shared/AERO.md), so the limit settles near
// 0.45–0.6 m/s inside the tunnels, like the paper's Table III averages (0.47 / 0.64 / 0.50 m/s
// at mean intensities 1.80 / 1.50 / 1.91: 1.05 − 0.3·d gives 0.51 / 0.60 / 0.48 m/s), and
// reaches v_nom ≈ the paper's maxima (0.93–1.05 m/s) in open air.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

struct SpeedSchedulerParams {
  double v_nom_m_s = 1.05;
  double v_min_m_s = 0.3;
  double alpha_v = 0.3;                  // m/s per unit of disturbance intensity
  double change_threshold_m_s = 0.08;    // |Δv_max| that triggers a re-timing (planner)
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
