#pragma once
// Inner INDI rate loop, paper §III-B (after Tal & Karaman, 2021), 500 Hz:
//   ω̇_d = ω̇_des + K_ω (ω_des − ω_f)             (MPC feed-forward plus rate feedback)
//   τ_d = τ_f + J (ω̇_d − ω̇_f)                   (incremental: τ_f is the torque the rotors
//                                                 produce now, filtered like ω̇_f)
//   u   = M_t⁻¹ [T; τ_d]                          (M_t square and invertible: its pseudo-inverse)
// then saturation to [rotor_thrust_min_N, rotor_thrust_max_N] and thrust → rpm
// (Ω = √(T/k_n), rpm). The increment τ_f − J ω̇_f carries the external torque and the
// gyroscopic term implicitly, so the loop needs no model of them.
//
// Saturation, when u leaves the box (priority roll/pitch > collective > yaw):
//   1. roll/pitch alone: per-rotor deltas δ = M_t⁻¹[0; τx; τy; 0]; if no collective can fit
//      them in the box, scale (τx, τy) by the largest λ ∈ [0, 1] that fits (direction kept);
//   2. collective: clip T to the interval that keeps every u_i = c_i T + λ δ_i in the box
//      (c = M_t⁻¹ e_0, the collective column);
//   3. yaw: scale τz by the largest s ∈ [0, 1] that keeps u = c T + λ δ + s M_t⁻¹[0; 0; 0; τz]
//      in the box.
// Every step is a closed-form interval computation on 4 rotors; the result always lies in
// the box, and status is kSaturated whenever a choice had to be made.
//
// Pass-through mode (the paper's "mdnmpc" baseline): the NMPC's rotor thrusts thrust_ff_N are
// clipped to the box and sent, with no INDI and no filtered signals needed.
//
// Inputs are messages of model/messages.hpp only (RateCommand from the MDNMPC, FilteredSignals
// from the estimation layer): this layer includes no estimation type.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

enum class RateLoopMode { kIndi = 0, kPassThrough = 1 };

struct IndiParams {
  RateLoopMode mode = RateLoopMode::kIndi;
  Vec3 rate_gain_1_s = Vec3(25.0, 25.0, 12.0);  // K_ω, diagonal [1/s]
  bool use_acceleration_feedforward = true;      // add the MPC's ω̇_des to ω̇_d
  double yaw_rate_max_rad_s = 2.0;               // |ω_des,z| is clipped to this [rad/s]
  double angular_accel_max_rad_s2 = 200.0;       // ‖ω̇_d‖ per axis clipped to this [rad/s²]
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("mode", &IndiParams::mode, "INDI (paper) or pass-through of the MPC's thrusts");
    v.field("rate_gain_1_s", &IndiParams::rate_gain_1_s, "K_ω, diagonal [1/s]");
    v.field("use_acceleration_feedforward", &IndiParams::use_acceleration_feedforward, "add the MPC's ω̇_des to ω̇_d");
    v.field("yaw_rate_max_rad_s", &IndiParams::yaw_rate_max_rad_s, "|ω_des,z| is clipped to this [rad/s]");
    v.field("angular_accel_max_rad_s2", &IndiParams::angular_accel_max_rad_s2, "‖ω̇_d‖ per axis clipped to this [rad/s²]");
  }
  void validate() const;
};

// Role: the rate-level controller between the MDNMPC and the rotors.
class RateController {
 public:
  virtual ~RateController() = default;
  virtual void reset() = 0;
  virtual Status step(double t_s, const RateCommand& cmd, const FilteredSignals& filtered, RotorCommand* out) noexcept = 0;
};

class IndiRateLoop final : public RateController {
 public:
  IndiRateLoop(const VehicleParams& vehicle, const IndiParams& params);

  // Output held after reset: every rotor at hover thrust.
  void reset() override;

  // kOk; kSaturated when the allocation was clipped; kFallback when INDI mode got non-finite
  // filtered signals and sent the clipped thrust_ff_N instead; kInvalidInput when the command
  // itself is unusable (output = last valid command, initially hover).
  Status step(double t_s, const RateCommand& cmd, const FilteredSignals& filtered, RotorCommand* out) noexcept override;

  // The saturation of the header comment, on a desired wrench [T; τ]: writes rotor thrusts in
  // the box and returns true if it had to modify the wrench.
  bool allocate(const Vec4& wrench, Vec4* thrust_N) const noexcept;

  const IndiParams& params() const noexcept { return p_; }
  // Torque τ_d of the last INDI step [N·m, body].
  const Vec3& desiredTorque() const noexcept { return tau_d_; }

 private:
  IndiParams p_;
  Allocation alloc_;
  Mat3 J_;
  double u_min_, u_max_, hover_;
  Vec4 c_;                              // collective column of M_t⁻¹
  Eigen::Matrix<double, 4, 2> rp_;      // roll/pitch columns
  Vec4 yaw_;                            // yaw column
  RotorCommand last_;
  Vec3 tau_d_ = Vec3::Zero();
};

}  // namespace dapcf
