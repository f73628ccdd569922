#pragma once
// Integral action on the position error for the baseline controllers that have none of their
// own (SE3 "se3-integral", MDNMPC "mdnmpc-integral"):
//   ξ̇ = e_p = p_ref − p,   a_I = K_I ∘ ξ,   |a_I,i| ≤ a_max,i            (world frame)
// The controllers take it as a fictitious external force f = −m a_I in the place of the
// disturbance estimate, so the model cancels it and adds m a_I of thrust toward the reference.
// Anti-windup, two ways: the state is clamped so that |a_I| never exceeds its limit, and it
// is frozen (conditional integration) while the controller reports a saturated command and the
// error would grow it further.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

struct PositionIntegratorParams {
  Vec3 gain_1_s3 = Vec3(1.0, 1.0, 2.0);           // K_I, a chosen start (tuned: configs/controllers/, docs/baselines.md)
  Vec3 limit_m_s2 = Vec3(1.5, 1.5, 2.0);          // |a_I| bound: ≈ 15–20 % of g, a chosen value
  double max_step_s = 0.1;                        // a larger gap between steps restarts the clock
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("gain_1_s3", &PositionIntegratorParams::gain_1_s3, "K_I: integral gain on the position error, 1/s³");
    v.field("limit_m_s2", &PositionIntegratorParams::limit_m_s2, "bound on the integral acceleration K_I ξ per axis, m/s² (anti-windup clamp)");
    v.field("max_step_s", &PositionIntegratorParams::max_step_s, "a gap between steps longer than this integrates nothing (restart)");
  }
  void validate() const;
};

class PositionIntegrator {
 public:
  explicit PositionIntegrator(const PositionIntegratorParams& params);
  void reset();
  // Integrates e_p since the last call and returns a_I = K_I ξ [m/s², world]. saturated: the
  // controller's last command was clipped (the state then only shrinks). Non-finite input:
  // kInvalidInput and the state is kept.
  Status step(double t_s, const Vec3& e_p_W, bool saturated, Vec3* a_I_W) noexcept;
  const Vec3& acceleration() const noexcept { return a_I_; }

 private:
  PositionIntegratorParams p_;
  Vec3 xi_ = Vec3::Zero();
  Vec3 a_I_ = Vec3::Zero();
  double last_t_ = kNaN;
};

}  // namespace dapcf
