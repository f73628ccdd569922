#pragma once
// Observer test rig and the standard observer profile (`python -m dapcf.bench
// observer`). The rig flies the simulator at 1 kHz with a simple hover/velocity controller
// on the true state (a test harness, not a flight controller: PD position loop, geometric
// attitude loop), feeds every sensor sample to a DualLoopObserver stepped at 500 Hz and, if
// asked, closes the rate loop through the IndiRateLoop on the observer's FilteredSignals.
// The standard profile scores the observers against the simulator's TrueDisturbance:
// hover calibration, 1 N force steps and 0.02 N·m torque steps on each axis, force and torque
// ramps, then hover on the centre line of a 0.6 × 0.6 m tunnel with the near-wall
// aerodynamics (AerodynamicEffect, AERO.md) for recirculation turbulence.
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/sim/simulator.hpp"

namespace dapcf {

struct ObserverRigParams {
  Vec3 start_p_W = Vec3(0.0, 0.0, 1.0);
  double start_yaw_rad = 0.0;
  bool use_indi = false;            // rate loop: IndiRateLoop on FilteredSignals (else a PD torque law on truth)
  double control_rate_hz = 500.0;   // observer and controller rate (physics 1 kHz)
  Vec3 position_gain_1_s2 = Vec3(9.0, 9.0, 12.0);
  Vec3 velocity_gain_1_s = Vec3(6.0, 6.0, 7.0);
  double attitude_gain_1_s2 = 250.0;  // PD torque law (J-scaled), no-INDI mode
  double rate_damping_1_s = 30.0;
  double attitude_rate_gain_1_s = 12.0;  // INDI mode: ω_des = −k e_R
  ObserverParams observer;
  IndiParams indi;
  SimulatorParams sim;
  std::uint64_t seed = 1;
  void validate() const;
};

// One 500 Hz step of the rig.
struct RigSample {
  double t_s = kNaN;
  Status observer_status = Status::kNotReady;
  DisturbanceEstimate estimate;
  FilteredSignals filtered;
  TrueDisturbance truth;
  VehicleState state;
  Vec3 p_ref_W = nanVec3();
};

class ObserverRig {
 public:
  ObserverRig(const VehicleParams& vehicle, const ObserverRigParams& params);

  void addEffect(std::shared_ptr<ExternalEffect> effect) { sim_.addEffect(std::move(effect)); }
  // Held reference: position, velocity, acceleration (world) and yaw.
  void setReference(const Vec3& p_W, const Vec3& v_W = Vec3::Zero(), const Vec3& a_W = Vec3::Zero(), double yaw = 0.0);
  // Advances duration_s of simulated time; on_step (optional) sees every controller step.
  // reference (optional) is called before each controller step to move the reference.
  void run(double duration_s, const std::function<void(const RigSample&)>& on_step = {},
           const std::function<void(double t_s, ObserverRig& rig)>& reference = {});

  // Optional taps (recording for replays): every physics step's sensor outputs, and every
  // controller step's rate command with the filtered signals it was computed from.
  void setTaps(std::function<void(const SensorOutputs&)> sensors,
               std::function<void(double, const RateCommand&, const FilteredSignals&)> commands) {
    sensor_tap_ = std::move(sensors);
    command_tap_ = std::move(commands);
  }

  Simulator& sim() { return sim_; }
  DualLoopObserver& observer() { return obs_; }
  const ObserverRigParams& params() const { return p_; }
  double time() const { return sim_.time(); }

 private:
  void control(double t_s, const ObserverOutput& o) noexcept;

  VehicleParams vp_;
  ObserverRigParams p_;
  Simulator sim_;
  DualLoopObserver obs_;
  IndiRateLoop indi_;
  Allocation alloc_;
  int physics_per_step_;
  long physics_count_ = 0;
  Vec3 p_ref_ = Vec3::Zero(), v_ref_ = Vec3::Zero(), a_ref_ = Vec3::Zero();
  double yaw_ref_ = 0.0;
  std::function<void(const SensorOutputs&)> sensor_tap_;
  std::function<void(double, const RateCommand&, const FilteredSignals&)> command_tap_;
};

struct ObserverProfileParams {
  std::uint64_t seed = 1;
  bool use_indi = true;             // close the rate loop through INDI during the profile
  bool include_tunnel = true;       // tunnel turbulence segment (AerodynamicEffect)
  double tunnel_duration_s = 6.0;
  int timing_repeats = 20;          // replays of the recorded sensor stream for step_ns
  ObserverParams observer;
  IndiParams indi;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("seed", &ObserverProfileParams::seed, "random seed");
    v.field("use_indi", &ObserverProfileParams::use_indi, "close the rate loop through INDI during the profile");
    v.field("include_tunnel", &ObserverProfileParams::include_tunnel, "tunnel turbulence segment (AerodynamicEffect)");
    v.field("tunnel_duration_s", &ObserverProfileParams::tunnel_duration_s, "length of the tunnel hover segment, s");
    v.field("timing_repeats", &ObserverProfileParams::timing_repeats, "replays of the recorded sensor stream for step_ns");
    v.field("observer", &ObserverProfileParams::observer, "observers under test");
    v.field("indi", &ObserverProfileParams::indi, "inner INDI loop (rate-loop mode)");
  }
  void validate() const;
};

struct ObserverProfileResult {
  double step_ns = kNaN;              // observer (samples + step) + INDI step, per 500 Hz step
  double observer_step_ns = kNaN;
  double indi_step_ns = kNaN;
  double force_rms_error_N = kNaN;    // RMS ‖f̂ − f_true‖ over the scored part of the profile
  double torque_rms_error_Nm = kNaN;
  double force_delay_s = kNaN;        // lag minimising the RMS of f̂(t) − f_true(t − lag)
  double torque_delay_s = kNaN;
  double force_rms_error_delay_comp_N = kNaN;  // at that lag
  double tunnel_force_rms_error_N = kNaN;      // tunnel segment only (NaN if not flown)
  double tunnel_mean_intensity = kNaN;
  int steps = 0;                      // scored controller steps
  double duration_s = 0.0;            // simulated time
};

// Runs the standard profile; deterministic for a seed apart from the timings.
ObserverProfileResult runObserverProfile(const VehicleParams& vehicle, const ObserverProfileParams& params);

}  // namespace dapcf
