#pragma once
// Outer INDI observer: external force, paper eq. (outer)
//   f̂_ext = m ξ̈_f − T̂ z_B + f̂_drag − m g,   T̂ = k_n Ω_fᵀ Ω_f,   f̂_drag = R Γ Rᵀ v.
//
// Derivation and signs. Paper eq. (1): m ξ̈ = T z_B − R Γ Rᵀ v + m g + f_ext, so
//   f_ext = m ξ̈ − T z_B + R Γ Rᵀ v − m g                     (= eq. (outer) term by term).
// The accelerometer measures specific force in the body frame, a_meas = Rᵀ(ξ̈ − g), so the world
// acceleration is ξ̈ = R a_meas + g and m ξ̈ − m g = m R a_meas: gravity cancels exactly and
//   f_ext = R (m a_meas − T e3 + Γ Rᵀ v)                       (z_B = R e3).
// We evaluate the bracket in the body frame, where every term is a body-frame signal, and
// rotate the result into the world frame with the current attitude.
//
// Filtering. Every signal compared with the measurement goes through the same second-order
// Butterworth H(z) as the accelerometer (butterworth.hpp), so the three terms stay
// time-aligned: a_f = H a_meas, Ω_f = H Ω (rotor speeds in rpm, T̂ = k_n Σ Ω_f,i²), and the
// body drag H(Γ Rᵀ v). In steady state the estimate is then H applied to the true f_ext
// (expressed in the body frame): a step settles within 5 % after 0.466 / cutoff_hz.
//
// Frames and units: a_meas [m/s², B], Ω [rpm], q_WB [w,x,y,z] body→world, v_W [m/s, W],
// output f_ext_W [N, W]. The estimate is clamped in norm to max_force_N.
#include "dapcf/core/status.hpp"
#include "dapcf/core/types.hpp"
#include "dapcf/estimation/butterworth.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct ForceObserverParams {
  double cutoff_hz = 10.0;    // Butterworth cut-off for accelerometer, rotor speeds and drag
  double max_force_N = 20.0;  // clamp on ‖f̂_ext‖ (≈ 2 m g: beyond that the estimate is a fault)
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("cutoff_hz", &ForceObserverParams::cutoff_hz, "Butterworth cut-off for accelerometer, rotor speeds and drag");
    v.field("max_force_N", &ForceObserverParams::max_force_N, "clamp on ‖f̂_ext‖ (≈ 2 m g: beyond that the estimate is a fault)");
  }
  // Throws ConfigError naming the field; cutoff_hz must also fit the sample rate (see
  // ButterworthParams::validate, checked when the observer is built).
  void validate() const;
};

struct ForceObserverInput {
  Vec3 specific_force_B = nanVec3();  // accelerometer, a − g in the body frame [m/s²]
  Vec4 rpm = nanVec4();               // measured rotor speeds Ω [rpm]
  Vec4 q_WB = nanVec4();              // attitude [w, x, y, z]
  Vec3 v_W = nanVec3();               // velocity [m/s, world]
};

struct ForceObserverOutput {
  Vec3 f_ext_W = nanVec3();       // clamped estimate, hover offset removed [N, world]
  Vec3 f_ext_raw_B = nanVec3();   // unclamped body-frame estimate before the offset [N, body]
  double thrust_f_N = kNaN;       // T̂ = k_n Ω_fᵀΩ_f
};

class ForceObserver {
 public:
  ForceObserver(const VehicleParams& vehicle, const ForceObserverParams& params, double sample_rate_hz);

  // Clears the filters; the next step starts them at steady state on its input.
  void reset() noexcept;
  // Body-frame offset subtracted before rotation (hover-offset calibration: accelerometer bias,
  // thrust-coefficient error). Zero after construction; reset() keeps it.
  void setOffsetB(const Vec3& offset_B) noexcept { offset_B_ = offset_B; }
  const Vec3& offsetB() const noexcept { return offset_B_; }

  // kInvalidInput (output = last valid estimate) for non-finite input; kSaturated if clamped.
  Status step(const ForceObserverInput& in, ForceObserverOutput* out) noexcept;

  const ForceObserverParams& params() const noexcept { return p_; }

 private:
  ForceObserverParams p_;
  double mass_;
  double k_n_;
  Vec3 gamma_;
  ButterworthLowPass<3> accel_f_;
  ButterworthLowPass<4> rpm_f_;
  ButterworthLowPass<3> drag_f_;
  Vec3 offset_B_ = Vec3::Zero();
  ForceObserverOutput last_;
};

}  // namespace dapcf
