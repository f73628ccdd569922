#pragma once
// Disturbance intensity, paper eq. (disturbance intensity):
//   d(t) = w_f ‖f̂_ext(t)‖ + w_τ ‖τ̂_ext(t)‖,
// and its peak d̂_p(t) = max of d over the past ΔT seconds, the effective disturbance the speed
// scheduler uses (paper §III-C). Defaults w_f = 1, w_τ = 10 m⁻¹ (AERO.md; the paper gives no
// weights), so d is in newtons.
//
// The peak is a monotonic deque (values strictly decreasing front to back) over storage
// allocated at construction: each sample is pushed and popped at most once, so a push costs
// O(1) amortised and never allocates.
#include <cstddef>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

struct DisturbanceIntensityParams {
  double force_weight = 1.0;          // w_f [-]
  double torque_weight_1_m = 10.0;    // w_τ [1/m]
  double window_s = 1.0;              // ΔT of the sliding-window peak [s]
  double max_sample_rate_hz = 1000.0; // sizes the window storage (samples per second, upper bound)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("force_weight", &DisturbanceIntensityParams::force_weight, "w_f [-]");
    v.field("torque_weight_1_m", &DisturbanceIntensityParams::torque_weight_1_m, "w_τ [1/m]");
    v.field("window_s", &DisturbanceIntensityParams::window_s, "ΔT of the sliding-window peak [s]");
    v.field("max_sample_rate_hz", &DisturbanceIntensityParams::max_sample_rate_hz, "sizes the window storage (samples per second, upper bound)");
  }
  void validate() const;
};

// Maximum of a time series over the window [t − window_s, t].
class SlidingWindowMax {
 public:
  // capacity: most samples the window can hold; beyond it the oldest drop out early.
  SlidingWindowMax(double window_s, std::size_t capacity);

  void reset() noexcept;
  // Pushes (t, v) and returns the peak over [t − window, t]. Times must not decrease:
  // a sample older than the last one, or a non-finite one, is rejected (kInvalidInput) and
  // *peak is the current peak (NaN when empty).
  Status push(double t_s, double value, double* peak) noexcept;
  double peak() const noexcept;
  std::size_t size() const noexcept { return size_; }
  std::size_t capacity() const noexcept { return t_.size(); }
  double window() const noexcept { return window_; }

 private:
  std::size_t index(std::size_t i) const noexcept { return (head_ + i) % t_.size(); }

  double window_;
  std::vector<double> t_;
  std::vector<double> v_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  double last_t_ = -std::numeric_limits<double>::infinity();
};

class DisturbanceIntensity {
 public:
  explicit DisturbanceIntensity(const DisturbanceIntensityParams& params);

  void reset() noexcept { window_.reset(); }
  // d(t) of one estimate.
  double intensity(const Vec3& f_ext_W, const Vec3& tau_ext_B) const noexcept {
    return p_.force_weight * f_ext_W.norm() + p_.torque_weight_1_m * tau_ext_B.norm();
  }
  // d(t) and the sliding-window peak; non-finite input or time going backwards → kInvalidInput,
  // *intensity NaN and *peak the last peak.
  Status step(double t_s, const Vec3& f_ext_W, const Vec3& tau_ext_B, double* intensity, double* peak) noexcept;

  const DisturbanceIntensityParams& params() const noexcept { return p_; }

 private:
  DisturbanceIntensityParams p_;
  SlidingWindowMax window_;
};

}  // namespace dapcf
