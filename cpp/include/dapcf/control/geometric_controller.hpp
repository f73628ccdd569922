#pragma once
// Fallback position controller for the supervisor ("NMPC failure → fallback
// controller"): a geometric tracking law on SE(3) after Lee, Leok & McClamroch (CDC 2010) in
// its rate-command form (the inner INDI loop closes the rates):
//   f_des = m (a_ref + K_p e_p + K_v e_v − g) − f̂_ext + R Γ Rᵀ v      (world frame)
//   T     = f_des · z_B,   z_B,des = f_des/‖f_des‖, heading ψ_ref
//   ω_des = −K_R e_R,  e_R = ½ vee(R_desᵀ R − Rᵀ R_des)
// thrust_ff_N holds rotor thrusts of a rate-damping torque for a pass-through rate loop.
// with e_p = p_ref − p, e_v = v_ref − v. The tilt of z_B,des is limited to max_tilt_rad.
#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct GeometricControllerParams {
  Vec3 position_gain_1_s2 = Vec3(6.0, 6.0, 10.0);   // K_p
  Vec3 velocity_gain_1_s = Vec3(4.0, 4.0, 6.0);     // K_v
  Vec3 attitude_gain_1_s = Vec3(8.0, 8.0, 3.0);     // K_R
  double max_tilt_rad = 0.6;
  // Rate gain of the torque folded into thrust_ff_N, for rate loops that pass it through.
  double pass_through_rate_gain_1_s = 20.0;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("position_gain_1_s2", &GeometricControllerParams::position_gain_1_s2, "K_p");
    v.field("velocity_gain_1_s", &GeometricControllerParams::velocity_gain_1_s, "K_v");
    v.field("attitude_gain_1_s", &GeometricControllerParams::attitude_gain_1_s, "K_R");
    v.field("max_tilt_rad", &GeometricControllerParams::max_tilt_rad, "largest commanded tilt, rad");
    v.field("pass_through_rate_gain_1_s", &GeometricControllerParams::pass_through_rate_gain_1_s, "Rate gain of the torque folded into thrust_ff_N, for rate loops that pass it through.");
  }
  void validate() const;
};

class GeometricController {
 public:
  GeometricController(const VehicleParams& vehicle, const GeometricControllerParams& params);
  void reset() {}
  // reference: flat output at t (p, v, a, yaw); f_ext_W: disturbance estimate or zero.
  Status step(double t_s, const VehicleState& state, const FlatOutput& reference, const Vec3& f_ext_W,
              RateCommand* out) const noexcept;

 private:
  VehicleParams v_;
  GeometricControllerParams p_;
  Allocation alloc_;
};

}  // namespace dapcf
