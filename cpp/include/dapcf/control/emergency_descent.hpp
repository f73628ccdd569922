#pragma once
// Emergency descent without position feedback (odometry lost): the attitude is propagated from
// the last estimate with the gyro alone, q ← q ⊗ exp(ω dt / 2), and the vehicle is levelled by
// a reduced-attitude rate law while it sinks on a fixed fraction of the hover thrust:
//   e = e3 × (Rᵀ e3)                   (B frame; zero when the body z axis points up)
//   ω_des = K_R ∘ e,  ω_des,z = 0,      T = ratio · m g
//   τ = J K_ω (ω_des − ω) + ω × J ω,    thrust_ff = M_t⁻¹ [T; τ]
// The torque is folded into the rotor thrusts so a pass-through rate loop, which needs no
// filtered signals, can fly it.
#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct EmergencyDescentParams {
  double descent_thrust_ratio = 0.92;            // collective / hover collective
  Vec3 attitude_gain_1_s = Vec3(8.0, 8.0, 3.0);  // K_R (the fallback controller's)
  double rate_gain_1_s = 20.0;                   // K_ω of the folded torque
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("descent_thrust_ratio", &EmergencyDescentParams::descent_thrust_ratio, "collective / hover collective");
    v.field("attitude_gain_1_s", &EmergencyDescentParams::attitude_gain_1_s, "K_R (the fallback controller's)");
    v.field("rate_gain_1_s", &EmergencyDescentParams::rate_gain_1_s, "K_ω of the folded torque");
  }
  void validate() const;
};

class EmergencyDescent {
 public:
  EmergencyDescent(const VehicleParams& vehicle, const EmergencyDescentParams& params);
  // Starts from this attitude estimate (unit quaternion w, x, y, z; level if not finite).
  void reset(const Vec4& q_WB);
  bool active() const { return started_; }
  // One step of dt_s with the latest gyro sample (zero rate if not finite).
  Status step(double t_s, const Vec3& gyro_B, double dt_s, RateCommand* out) noexcept;
  const Vec4& attitude() const { return q_WB_; }

 private:
  VehicleParams v_;
  EmergencyDescentParams p_;
  Allocation alloc_;
  Vec4 q_WB_ = Vec4(1, 0, 0, 0);
  bool started_ = false;
};

}  // namespace dapcf
