#pragma once
// Cascaded PID flight control of the structure PX4 flies (mc_pos_control → mc_att_control →
// mc_rate_control): our stand-in for a commercial autopilot, a baseline for the ablation.
//   position  v_sp = v_ref + K_p ∘ (p_ref − p̂)                                  (P)
//   velocity  a_sp = a_ref + K_vp ∘ e_v + ξ_v − K_vd ∘ v̇̂_f,  ξ̇_v = K_vi ∘ e_v    (PID, D on the
//             measurement, v̇̂ the finite-difference velocity derivative low-passed at f_vd)
//   thrust    f = m (a_sp + g e_z), tilt of f ≤ max_tilt, T = ‖f‖; R_sp from f and ψ_ref
//   attitude  q_e = q̂⁻¹ ⊗ q_sp,  ω_sp = 2 sign(q_e,w) q_e,xyz ∘ K_att               (P)
//   rate      u = K_rp ∘ e_ω + ξ_ω − K_rd ∘ ω̇_f,  ξ̇_ω = K_ri ∘ e_ω,  τ = u ∘ τ_full  (PID, D on
//             the measurement), e_ω = ω_sp − ω_f
// The first four run in PidCascade::step at the controller rate, the rate PID in PidRateLoop at
// the inner-loop rate, both on the state estimate and the observers' filtered signals.
// Anti-windup: both integrators are clamped, and frozen against a saturated output (tilt or
// thrust limit outside, rotor saturation inside) while the error would grow them.
//
// Default gains: PX4's parameter defaults for a 250-class frame, the "Generic 250 Racer" airframe
// (PX4-Autopilot ROMFS/px4fmu_common/init.d/airframes/4050_generic_250: MC_ROLL_P 8, MC_YAW_P 4,
// MC_ROLLRATE_P 0.08, _I 0.25, _D 0.001, MC_YAWRATE_P 0.2, _I 0.1, _D 0) and, for what it
// leaves at the defaults, mc_pos_control's gain parameters (multicopter_position_control_gain_
// params.yaml: MPC_XY_P 0.95, MPC_Z_P 1.0, MPC_XY_VEL_P_ACC 1.8, _I 0.4, _D 0.2, MPC_Z_VEL_P_ACC
// 4.0, _I 2.0, _D 0). The vehicle is itself 250-class (0.25 m motor-to-motor diagonal, 5-inch
// propellers). PX4's rate PID outputs a normalised torque; here u = 1 is τ_full, the torque of
// every rotor's thrust range (T_max − T_min) used differentially, Σ_j |M_t,ij| (T_max − T_min)/2,
// which is what a normalised allocation of this vehicle's rotors reads it as (up to PX4's row
// normalisation; the tuning of docs/baselines.md takes up what remains).
#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct PidCascadeParams {
  Vec3 position_p_1_s = Vec3(0.95, 0.95, 1.0);         // MPC_XY_P, MPC_Z_P
  Vec3 velocity_p_1_s = Vec3(1.8, 1.8, 4.0);           // MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC
  Vec3 velocity_i_1_s2 = Vec3(0.4, 0.4, 2.0);          // MPC_XY_VEL_I_ACC, MPC_Z_VEL_I_ACC
  Vec3 velocity_d = Vec3(0.2, 0.2, 0.0);               // MPC_XY_VEL_D_ACC, MPC_Z_VEL_D_ACC
  Vec3 velocity_integral_limit_m_s2 = Vec3(2.0, 2.0, 3.0);  // chosen: PX4 bounds it by its thrust limits
  double velocity_derivative_cutoff_hz = 5.0;          // MPC_VELD_LP (PX4's velocity-derivative filter)
  double max_tilt_rad = 0.785;                         // MPC_TILTMAX_AIR 45°
  Vec3 attitude_p_1_s = Vec3(8.0, 8.0, 4.0);           // MC_ROLL_P, MC_PITCH_P, MC_YAW_P (250 Racer)
  double rate_max_rad_s = 27.9;                        // MC_ROLLRATE_MAX 1600°/s (250 Racer); yaw: the vehicle's
  Vec3 rate_p = Vec3(0.08, 0.08, 0.2);                 // MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P (250 Racer)
  Vec3 rate_i = Vec3(0.25, 0.25, 0.1);                 // MC_*RATE_I (250 Racer)
  Vec3 rate_d = Vec3(0.001, 0.001, 0.0);               // MC_*RATE_D (250 Racer)
  Vec3 rate_integral_limit = Vec3(0.3, 0.3, 0.3);      // MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("position_p_1_s", &PidCascadeParams::position_p_1_s, "position P: velocity per metre of error, 1/s (PX4 MPC_XY_P, MPC_Z_P)");
    v.field("velocity_p_1_s", &PidCascadeParams::velocity_p_1_s, "velocity P: acceleration per m/s of error, 1/s (MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC)");
    v.field("velocity_i_1_s2", &PidCascadeParams::velocity_i_1_s2, "velocity I, 1/s² (MPC_XY_VEL_I_ACC, MPC_Z_VEL_I_ACC)");
    v.field("velocity_d", &PidCascadeParams::velocity_d, "velocity D on the measured acceleration, dimensionless (MPC_XY_VEL_D_ACC, MPC_Z_VEL_D_ACC)");
    v.field("velocity_integral_limit_m_s2", &PidCascadeParams::velocity_integral_limit_m_s2, "bound on the velocity integral per axis, m/s² (chosen)");
    v.field("velocity_derivative_cutoff_hz", &PidCascadeParams::velocity_derivative_cutoff_hz, "low-pass cut-off of the velocity derivative, Hz (MPC_VELD_LP)");
    v.field("max_tilt_rad", &PidCascadeParams::max_tilt_rad, "largest tilt of the thrust vector, rad (MPC_TILTMAX_AIR)");
    v.field("attitude_p_1_s", &PidCascadeParams::attitude_p_1_s, "attitude P: rate per radian of error, 1/s (MC_ROLL_P, MC_PITCH_P, MC_YAW_P)");
    v.field("rate_max_rad_s", &PidCascadeParams::rate_max_rad_s, "roll/pitch rate set-point bound, rad/s (MC_ROLLRATE_MAX); yaw: vehicle.yaw_rate_max_rad_s");
    v.field("rate_p", &PidCascadeParams::rate_p, "rate P: normalised torque per rad/s (MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P)");
    v.field("rate_i", &PidCascadeParams::rate_i, "rate I: normalised torque per rad (MC_*RATE_I)");
    v.field("rate_d", &PidCascadeParams::rate_d, "rate D on the filtered angular acceleration: normalised torque per rad/s² (MC_*RATE_D)");
    v.field("rate_integral_limit", &PidCascadeParams::rate_integral_limit, "bound on the rate integral, normalised torque (MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM)");
  }
  void validate() const;
};

// Position, velocity and attitude loops: a rate set-point and collective thrust.
class PidCascade {
 public:
  PidCascade(const VehicleParams& vehicle, const PidCascadeParams& params);
  void reset();
  // state: the estimate; reference: flat output at t. kSaturated when the tilt or thrust limit
  // clipped f; kInvalidInput (level hover command, integrator kept) on non-finite input.
  Status step(double t_s, const VehicleState& state, const FlatOutput& reference, RateCommand* out) noexcept;
  const Vec3& velocityIntegral() const noexcept { return xi_v_; }

 private:
  VehicleParams v_;
  PidCascadeParams p_;
  Vec3 xi_v_ = Vec3::Zero();
  Vec3 v_prev_ = Vec3::Zero();
  Vec3 v_dot_f_ = Vec3::Zero();
  double last_t_ = kNaN;
  bool saturated_ = false;
};

// The rate PID, at the inner-loop rate, through the INDI loop's prioritised saturation.
class PidRateLoop final : public RateController {
 public:
  PidRateLoop(const VehicleParams& vehicle, const PidCascadeParams& params);
  void reset() override;
  Status step(double t_s, const RateCommand& cmd, const FilteredSignals& filtered, RotorCommand* out) noexcept override;
  // τ_full per axis [N·m]: the torque of a normalised output of 1.
  const Vec3& fullTorque() const noexcept { return tau_full_; }
  const Vec3& integral() const noexcept { return xi_; }

 private:
  PidCascadeParams p_;
  Allocation alloc_;
  IndiRateLoop saturation_;
  Vec3 tau_full_;
  Vec3 xi_ = Vec3::Zero();
  double last_t_ = kNaN;
  bool saturated_ = false;
  RotorCommand last_;
};

}  // namespace dapcf
