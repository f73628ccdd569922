#pragma once
// Inner INDI observer: external torque, paper eq. (inner) (after Tal & Karaman, 2021)
//   τ̂_ext = −τ_f + J ω̇_f + [ω_f]× J ω_f,
// the rearranged rotational dynamics of paper eq. (3), J ω̇ = τ − ω × Jω + τ_ext, with every
// term filtered by the same second-order Butterworth H(z) (butterworth.hpp):
//   ω_f = H ω_gyro, ω̇_f = the matched derivative of H ω_gyro (no extra delay),
//   t_f = k_n (H Ω)² per rotor, τ_f = M_t[1:3] t_f (the torque rows of the allocation).
// The modelled torque thus carries the same filter delay as the measured angular
// acceleration, and in steady state τ̂_ext = H τ_ext: a step settles within 5 % after
// 0.466 / cutoff_hz. ω_f, ω̇_f, t_f and τ_f are also what the inner INDI rate loop needs
// (FilteredSignals in model/messages.hpp).
//
// Frames and units: gyro ω [rad/s, B], Ω [rpm], output τ̂_ext [N·m, B], clamped in norm to
// max_torque_Nm.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"
#include "dapcf/estimation/butterworth.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct TorqueObserverParams {
  double cutoff_hz = 30.0;     // Butterworth cut-off for gyro and rotor speeds (also the INDI filter)
  double max_torque_Nm = 1.0;  // clamp on ‖τ̂_ext‖ (≈ 1.5× the full roll authority of this frame)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("cutoff_hz", &TorqueObserverParams::cutoff_hz, "Butterworth cut-off for gyro and rotor speeds (also the INDI filter)");
    v.field("max_torque_Nm", &TorqueObserverParams::max_torque_Nm, "clamp on ‖τ̂_ext‖ (≈ 1.5× the full roll authority of this frame)");
  }
  void validate() const;
};

struct TorqueObserverInput {
  Vec3 gyro_B = nanVec3();  // body rate [rad/s]
  Vec4 rpm = nanVec4();     // measured rotor speeds [rpm]
};

struct TorqueObserverOutput {
  Vec3 tau_ext_B = nanVec3();      // clamped estimate, offset removed [N·m]
  Vec3 tau_ext_raw_B = nanVec3();  // unclamped, before the offset
  Vec3 w_f_B = nanVec3();          // ω_f [rad/s]
  Vec3 w_dot_f_B = nanVec3();      // ω̇_f [rad/s²]
  Vec4 thrust_f_N = nanVec4();     // k_n Ω_f² per rotor [N]
  Vec3 tau_f_B = nanVec3();        // M_t torque rows · thrust_f_N [N·m]
};

class TorqueObserver {
 public:
  TorqueObserver(const VehicleParams& vehicle, const TorqueObserverParams& params, double sample_rate_hz);

  void reset() noexcept;
  void setOffsetB(const Vec3& offset_B) noexcept { offset_B_ = offset_B; }
  const Vec3& offsetB() const noexcept { return offset_B_; }

  // kInvalidInput (output = last valid values) for non-finite input; kSaturated if clamped.
  Status step(const TorqueObserverInput& in, TorqueObserverOutput* out) noexcept;

  const TorqueObserverParams& params() const noexcept { return p_; }

 private:
  TorqueObserverParams p_;
  Allocation alloc_;
  Mat3 J_;
  Eigen::Matrix<double, 3, 4> M_tau_;
  ButterworthWithDerivative<3> gyro_f_;
  ButterworthLowPass<4> rpm_f_;
  Vec3 offset_B_ = Vec3::Zero();
  TorqueObserverOutput last_;
};

}  // namespace dapcf
