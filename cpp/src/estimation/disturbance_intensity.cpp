#include "dapcf/estimation/disturbance_intensity.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void DisturbanceIntensityParams::validate() const {
  requireNonNegative("force_weight", force_weight);
  requireNonNegative("torque_weight_1_m", torque_weight_1_m);
  requirePositive("window_s", window_s);
  requirePositive("max_sample_rate_hz", max_sample_rate_hz);
  if (window_s * max_sample_rate_hz > 1e7)
    throw ConfigError("window_s", "window_s * max_sample_rate_hz must be <= 1e7 samples");
}

SlidingWindowMax::SlidingWindowMax(double window_s, std::size_t capacity)
    : window_(window_s), t_(capacity > 0 ? capacity : 1), v_(capacity > 0 ? capacity : 1) {
  requireNonNegative("window_s", window_s);
}

void SlidingWindowMax::reset() noexcept {
  head_ = size_ = 0;
  last_t_ = -std::numeric_limits<double>::infinity();
}

double SlidingWindowMax::peak() const noexcept { return size_ > 0 ? v_[head_] : kNaN; }

Status SlidingWindowMax::push(double t_s, double value, double* peak) noexcept {
  if (!std::isfinite(t_s) || !std::isfinite(value) || t_s < last_t_) {
    *peak = this->peak();
    return Status::kInvalidInput;
  }
  last_t_ = t_s;
  // Values not larger than the new one can never be the peak again: they leave before it.
  while (size_ > 0 && v_[index(size_ - 1)] <= value) --size_;
  if (size_ == t_.size()) {  // more samples than the storage was sized for: oldest goes first
    head_ = index(1);
    --size_;
  }
  const std::size_t back = index(size_);
  t_[back] = t_s;
  v_[back] = value;
  ++size_;
  const double oldest = t_s - window_;
  while (t_[head_] < oldest) {  // the newest entry is always inside, so this stops
    head_ = index(1);
    --size_;
  }
  *peak = v_[head_];
  return Status::kOk;
}

DisturbanceIntensity::DisturbanceIntensity(const DisturbanceIntensityParams& params)
    : p_((params.validate(), params)),
      window_(params.window_s, static_cast<std::size_t>(std::ceil(params.window_s * params.max_sample_rate_hz)) + 2) {}

Status DisturbanceIntensity::step(double t_s, const Vec3& f_ext_W, const Vec3& tau_ext_B, double* intensity,
                                  double* peak) noexcept {
  if (!f_ext_W.allFinite() || !tau_ext_B.allFinite()) {
    *intensity = kNaN;
    *peak = window_.peak();
    return Status::kInvalidInput;
  }
  const double d = this->intensity(f_ext_W, tau_ext_B);
  const Status s = window_.push(t_s, d, peak);
  *intensity = s == Status::kOk ? d : kNaN;
  return s;
}

}  // namespace dapcf
