#pragma once
#include <cmath>
// The open interface through which the world acts on the vehicle (aerodynamics, wind, pushes
// in tests). Called once per physics step with the true state; the output is held over the step.
#include <cstdint>

#include "dapcf/core/types.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct EffectOutput {
  Vec4 delta_thrust_N = Vec4::Zero();  // per-rotor thrust change ΔT_i (acts through M_t)
  Vec3 force_W = Vec3::Zero();         // force not carried by the ΔT_i
  Vec3 torque_B = Vec3::Zero();        // torque not carried by the ΔT_i
  Vec3 v_air_W = Vec3::Zero();         // air velocity seen by the rotor-drag term
  double drag_gain = 1.0;              // multiplies the rotor drag (blockage correction)

  void add(const EffectOutput& o) {
    delta_thrust_N += o.delta_thrust_N;
    force_W += o.force_W;
    torque_B += o.torque_B;
    v_air_W += o.v_air_W;
    drag_gain *= o.drag_gain;
  }
};

class ExternalEffect {
 public:
  virtual ~ExternalEffect() = default;
  virtual void reset(std::uint64_t seed) = 0;
  // state: true vehicle state (rotor thrusts included); dt: the physics step.
  virtual EffectOutput evaluate(double t_s, const VehicleState& state, double dt_s) noexcept = 0;
};

// One rotor giving only a fraction of its thrust from a given time on (a damaged propeller):
// ΔT_i = (ratio − 1) T_i, through the plant's own mixer, so the torque follows.
class RotorLossEffect final : public ExternalEffect {
 public:
  RotorLossEffect(int rotor, double thrust_ratio, double start_time_s)
      : rotor_(rotor), ratio_(thrust_ratio), start_(start_time_s) {}
  void reset(std::uint64_t) override {}
  EffectOutput evaluate(double t_s, const VehicleState& state, double) noexcept override {
    EffectOutput o;
    if (t_s >= start_ && rotor_ >= 0 && rotor_ < 4 && std::isfinite(state.thrust_N[rotor_]))
      o.delta_thrust_N[rotor_] = (ratio_ - 1.0) * state.thrust_N[rotor_];
    return o;
  }

 private:
  int rotor_;
  double ratio_;
  double start_;
};

// A wrench that switches on at a given time: the injected disturbance of observer tests.
class ConstantWrenchEffect final : public ExternalEffect {
 public:
  ConstantWrenchEffect(const Vec3& force_W, const Vec3& torque_B, double start_time_s = 0.0)
      : force_W_(force_W), torque_B_(torque_B), start_(start_time_s) {}
  void reset(std::uint64_t) override {}
  EffectOutput evaluate(double t_s, const VehicleState&, double) noexcept override {
    EffectOutput o;
    if (t_s >= start_) {
      o.force_W = force_W_;
      o.torque_B = torque_B_;
    }
    return o;
  }

 private:
  Vec3 force_W_;
  Vec3 torque_B_;
  double start_;
};

// Steady wind: constant air velocity in the drag term.
class ConstantWindEffect final : public ExternalEffect {
 public:
  explicit ConstantWindEffect(const Vec3& v_air_W) : v_air_W_(v_air_W) {}
  void reset(std::uint64_t) override {}
  EffectOutput evaluate(double, const VehicleState&, double) noexcept override {
    EffectOutput o;
    o.v_air_W = v_air_W_;
    return o;
  }

 private:
  Vec3 v_air_W_;
};

}  // namespace dapcf
