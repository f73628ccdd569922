#pragma once
// The simulator core: steps the model at the physics rate (1 kHz default) with RK4, holding
// rotor commands between updates as a flight controller would, applies the external effects
// of the world and produces sensor samples. Ground truth stays available for evaluation.
#include <cstdint>
#include <memory>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/model/dynamics.hpp"
#include "dapcf/sim/external_effect.hpp"
#include "dapcf/sim/sensors.hpp"
#include "dapcf/sim/vehicle_realisation.hpp"

namespace dapcf {

struct SimulatorParams {
  double physics_rate_hz = 1000.0;
  bool sensors_enabled = true;  // false: perfect state only (reference comparisons)
  SensorParams sensors;
  // Parasitic (airframe) drag F_p = −drag_gain R C |v_rel| v_rel, v_rel = Rᵀ(v − v_air), with the
  // effects' summed air velocity and blockage gain, C = diag(½ ρ C_D A) per body axis (RotorPy's
  // c_Dx, c_Dy, c_Dz). Off by default: the paper's Γ was identified in flight, so it already
  // holds the airframe's drag at the speeds flown (linear drag alone fits to ≈ 4 m/s: Faessler et
  // al., RA-L 2018); switch it on with a Γ identified without it. This airframe: C ≈ (0.018,
  // 0.018, 0.024) kg/m (ρ = 1.204 kg/m³, bluff-body C_D ≈ 1.0 after Hoerner 1965, A = 0.03 m²
  // front and side, 0.04 m² from above): 0.45 N at 5 m/s, 0.02 N at 1 m/s.
  Vec3 parasitic_drag_kg_m = Vec3::Zero();
  // Spreads of the plant around the nominal vehicle, drawn at every reset(seed)
  // (sim/vehicle_realisation.hpp); the default (all zero) flies the nominal vehicle exactly.
  RealisationProfile realisation;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("physics_rate_hz", &SimulatorParams::physics_rate_hz, "physics integration rate, Hz");
    v.field("sensors_enabled", &SimulatorParams::sensors_enabled, "false: perfect state only (reference comparisons)");
    v.field("sensors", &SimulatorParams::sensors, "sensor models");
    v.field("parasitic_drag_kg_m", &SimulatorParams::parasitic_drag_kg_m, "Parasitic (airframe) drag F_p = −drag_gain R C |v_rel| v_rel, v_rel = Rᵀ(v − v_air), with the effects' summed air velocity and blockage gain, C = diag(½ ρ C_D A) per body axis (RotorPy's c_Dx, c_Dy, c_Dz). Off by default: the paper's Γ was identified in flight, so it already holds the airframe's drag at the speeds flown (linear drag alone fits to ≈ 4 m/s: Faessler et al., RA-L 2018); switch it on with a Γ identified without it. This airframe: C ≈ (0.018, 0.018, 0.024) kg/m (ρ = 1.204 kg/m³, bluff-body C_D ≈ 1.0 after Hoerner 1965, A = 0.03 m² front and side, 0.04 m² from above): 0.45 N at 5 m/s, 0.02 N at 1 m/s.");
    v.field("realisation", &SimulatorParams::realisation, "spreads of the plant around the nominal vehicle, drawn at every reset (configs/realisations.yaml, docs/vehicle.md); all zero: the nominal vehicle");
  }
  void validate() const;
};


class Simulator {
 public:
  Simulator(const VehicleParams& vehicle, const SimulatorParams& params);

  void reset(const VehicleState& initial, std::uint64_t seed);
  // Effects are summed; the simulator shares ownership so Python-created effects stay alive.
  void addEffect(std::shared_ptr<ExternalEffect> effect);
  void clearEffects();

  // Commanded rotor thrusts, clamped to the vehicle's bounds and held until the next call.
  Status setRotorCommand(const Vec4& thrust_N) noexcept;
  // One physics step. Returns kInvalidInput (and keeps the state) if the state went non-finite.
  Status step(SensorOutputs* sensors = nullptr) noexcept;

  double time() const { return t_; }
  double dt() const { return dt_; }
  const VehicleState& state() const { return state_; }
  const Vec4& rotorCommand() const { return u_; }
  const TrueDisturbance& trueDisturbance() const { return truth_; }
  const Vec3& trueAcceleration() const { return accel_W_; }
  // The nominal model the simulator was built with (what the controller assumes).
  const QuadrotorModel& model() const { return model_; }
  // The plant of this flight (drawn at reset) and its battery.
  const RealisedPlant& plant() const { return plant_; }
  const VehicleRealisation& realisation() const { return plant_.realisation(); }
  const Battery& battery() const { return battery_; }

 private:
  QuadrotorModel model_;
  SimulatorParams params_;
  RealisedPlant plant_;
  Battery battery_;
  double dt_;
  SensorSuite sensors_;
  std::vector<std::shared_ptr<ExternalEffect>> effects_;
  VehicleState state_;
  Vec4 u_;
  double t_ = 0.0;
  TrueDisturbance truth_;
  Vec3 accel_W_ = Vec3::Zero();
};

}  // namespace dapcf
