#pragma once
// Everything one flight needs besides the world and the vehicle: the loop rates, the
// components' parameters, the mission, the faults injected for tests. The defaults here are the
// flown defaults; where a flight deliberately departs from a component's own default, the
// override and its reason are next to it (the measurements behind them are in docs/).
#include <cmath>
#include <cstdint>

#include "dapcf/control/emergency_descent.hpp"
#include "dapcf/control/geometric_controller.hpp"
#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/control/pid_cascade.hpp"
#include "dapcf/control/position_integrator.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/estimation/state_estimator.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/planning/speed_scheduler.hpp"
#include "dapcf/runtime/executor.hpp"
#include "dapcf/runtime/geofence.hpp"
#include "dapcf/runtime/mission.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"

namespace dapcf {

// DAPCF (MDNMPC + INDI) and the ablation's baselines, all on the same state estimate:
// the paper's MDNMPC without INDI, with an integral term, the SE3 geometric law (with and
// without an integral term) and a PX4-structured PID cascade; none of the baselines uses INDI
// or the disturbance estimate.
enum class ControllerKind { kMdnmpcIndi = 0, kMdnmpc = 1, kMdnmpcIntegral = 2, kSe3 = 3, kSe3Integral = 4, kPidCascade = 5 };
enum class SpeedPolicy { kAdaptive = 0, kFixed = 1 };

struct LoopRates {
  double vehicle_hz = 1000.0;
  double inner_hz = 500.0;
  double mpc_hz = 100.0;
  double risk_hz = 100.0;
  double supervisor_hz = 100.0;
  double planner_hz = 10.0;
  double mapping_hz = 10.0;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("vehicle_hz", &LoopRates::vehicle_hz, "vehicle I/O and physics loop, Hz (equals the physics rate)");
    v.field("inner_hz", &LoopRates::inner_hz, "observers, state estimate and inner INDI loop, Hz");
    v.field("mpc_hz", &LoopRates::mpc_hz, "MDNMPC loop, Hz");
    v.field("risk_hz", &LoopRates::risk_hz, "disturbance risk → v_max loop, Hz");
    v.field("supervisor_hz", &LoopRates::supervisor_hz, "supervisor and telemetry loop, Hz");
    v.field("planner_hz", &LoopRates::planner_hz, "planner loop, Hz");
    v.field("mapping_hz", &LoopRates::mapping_hz, "map update loop, Hz");
  }
  void validate() const;
};

// Faults injected on purpose (the supervisor's tests, `python -m dapcf.experiments faults`).
// Each starts at its *_after_s (negative: off) and lasts *_duration_s.
struct FaultParams {
  double planner_failure_after_s = -1.0;  // the planner reports stop-and-hover
  double planner_failure_duration_s = 1e9;
  double odometry_nan_after_s = -1.0;     // odometry samples turn NaN
  double odometry_nan_duration_s = 1e9;
  double odometry_jump_after_s = -1.0;    // the reported position steps by odometry_jump_m and stays there
  Vec3 odometry_jump_m = Vec3(0.0, 0.2, 0.0);
  double lidar_blackout_after_s = -1.0;   // no LiDAR scans
  double lidar_blackout_duration_s = 1.0;
  // The flight controller IMU pinned at its full scale (mission.imu_*_range), each axis at the
  // rail of its true reading's sign: a saturating shock or vibration.
  double imu_saturation_after_s = -1.0;
  double imu_saturation_duration_s = 0.5;
  double mpc_failure_after_s = -1.0;      // the MDNMPC's solver reports failure
  double mpc_failure_duration_s = 1.0;
  // One rotor of the simulated plant gives rotor_loss_thrust_ratio of its thrust (a damaged
  // propeller); the controllers' model does not know.
  double rotor_loss_after_s = -1.0;
  int rotor_loss_index = 0;
  double rotor_loss_thrust_ratio = 0.7;
  // Whether the fault that starts at after_s and lasts duration_s is on at t.
  static bool on(double after_s, double duration_s, double t) { return after_s >= 0.0 && t >= after_s && t < after_s + duration_s; }
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("planner_failure_after_s", &FaultParams::planner_failure_after_s, "≥ 0: the planner reports stop-and-hover from then on, s");
    v.field("planner_failure_duration_s", &FaultParams::planner_failure_duration_s, "... for this long, s");
    v.field("odometry_nan_after_s", &FaultParams::odometry_nan_after_s, "≥ 0: odometry samples turn NaN from then on, s");
    v.field("odometry_nan_duration_s", &FaultParams::odometry_nan_duration_s, "... for this long, s");
    v.field("odometry_jump_after_s", &FaultParams::odometry_jump_after_s, "≥ 0: the reported position steps by odometry_jump_m then and stays stepped, s");
    v.field("odometry_jump_m", &FaultParams::odometry_jump_m, "the odometry jump (world frame), m");
    v.field("lidar_blackout_after_s", &FaultParams::lidar_blackout_after_s, "≥ 0: no LiDAR scans from then on, s");
    v.field("lidar_blackout_duration_s", &FaultParams::lidar_blackout_duration_s, "... for this long, s");
    v.field("imu_saturation_after_s", &FaultParams::imu_saturation_after_s, "≥ 0: the IMU reads its full scale (mission.imu_*_range, the sign of the true reading) from then on, s");
    v.field("imu_saturation_duration_s", &FaultParams::imu_saturation_duration_s, "... for this long, s");
    v.field("mpc_failure_after_s", &FaultParams::mpc_failure_after_s, "≥ 0: the MDNMPC solver reports failure from then on, s");
    v.field("mpc_failure_duration_s", &FaultParams::mpc_failure_duration_s, "... for this long, s");
    v.field("rotor_loss_after_s", &FaultParams::rotor_loss_after_s, "≥ 0: one rotor of the simulated plant loses thrust from then on, s");
    v.field("rotor_loss_index", &FaultParams::rotor_loss_index, "the weak rotor, 0-3");
    v.field("rotor_loss_thrust_ratio", &FaultParams::rotor_loss_thrust_ratio, "its thrust / the thrust it should give");
  }
  void validate() const;
};

struct FlightParams {
  ControllerKind controller = ControllerKind::kMdnmpcIndi;
  SpeedPolicy speed_policy = SpeedPolicy::kAdaptive;
  double fixed_speed_m_s = 0.6;
  ClockMode clock = ClockMode::kLockstep;
  // Real time: SCHED_FIFO base priority of the ≥ 100 Hz loops (rate-monotonic above it) where
  // the system permits it; 0 = default scheduler. Below a MAVLink link's threads (35, 40).
  int realtime_priority = 20;
  std::uint64_t seed = 0;
  LoopRates rates;
  VehicleParams vehicle;
  SimulatedVehicleParams sim;
  ObserverParams observer;
  // The state the controllers, the supervisor and the planner use (state_estimator.hpp).
  EstimatorKind estimator = EstimatorKind::kObserverPrediction;
  // Flight override of the filter's datasheet IMU noise: the simulated flight controller IMU's
  // vibration-dominated white noise (sim/sensors.hpp ImuParams: 0.05 m/s² and 0.003 rad/s per
  // sample at 1 kHz) as densities σ/√f; a real vehicle sets its own.
  ErrorStateFilterParams eskf = [] {
    ErrorStateFilterParams e;
    e.accel_noise_density = 0.05 / std::sqrt(1000.0);
    e.gyro_noise_density = 0.003 / std::sqrt(1000.0);
    return e;
  }();
  IndiParams indi;
  MdnmpcParams mpc;
  GeometricControllerParams fallback;
  // The baselines' own gains (the tuned ones: configs/controllers/*.yaml).
  GeometricControllerParams se3;
  PidCascadeParams pid;
  PositionIntegratorParams integrator;
  EmergencyDescentParams emergency;
  SpeedSchedulerParams speed;
  // The force observer's f̂ minus mass × the accelerometer error learnt against the odometry
  // (IMU Δv − odometry Δv, low-passed over 2 s): the phantom force of the accelerometer's bias
  // and misalignment, removed in flight (the mission's level trim needs a hover for it).
  bool observer_accel_correction = false;
  // Flight overrides of the components' defaults (the measurements: docs/runtime.md, "Flown
  // defaults"): A* detours bounded to 1 m (the search otherwise expands the mapped tunnel behind
  // the vehicle while the goal lies beyond the map) ...
  PlannerParams planner = [] {
    PlannerParams p;
    p.astar.max_detour_m = 1.0;
    return p;
  }();
  // ... and the map carves 2 m along each beam (≈ 2 s of look-ahead), keeps distances to 0.6 m
  // (A*'s preferred clearance), holds voxels with a 0.5 log-odds hysteresis and commits new
  // free space every second scan (both: fewer distance-field waves for the same map).
  OccupancyMapParams map = [] {
    OccupancyMapParams m;
    m.max_range_m = 2.0;
    m.max_distance_m = 0.6;
    m.hysteresis_log_odds = 0.5;
    m.free_space_commit_scans = 2;
    return m;
  }();
  // Map bounds from the world (its bounding box with start and goal, grown by the margin)
  // instead of map.bounds_*: the distance field costs grow with the mapped volume.
  bool map_bounds_from_world = true;
  double map_margin_m = 0.5;
  // Tunnel missions: the planner's map carries the mission geofence (geofence.hpp).
  bool geofence_enabled = true;
  // ... and scans map only the geofenced volume (the planner treats the rest as an obstacle
  // anyway): carving the open hall around a tunnel costs distance-field time for nothing.
  bool map_geofence_only = true;
  TunnelGeofenceParams geofence;
  MissionParams mission;
  FaultParams faults;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("controller", &FlightParams::controller, "mdnmpc_indi (full DAPCF), mdnmpc (the paper's baseline), mdnmpc_integral, se3, se3_integral or pid_cascade (baselines)");
    v.field("speed_policy", &FlightParams::speed_policy, "adaptive (disturbance-aware v_max) or fixed");
    v.field("fixed_speed_m_s", &FlightParams::fixed_speed_m_s, "v_max of the fixed speed policy, m/s");
    v.field("clock", &FlightParams::clock, "lockstep (simulated time, reproducible) or realtime (wall clock)");
    v.field("realtime_priority", &FlightParams::realtime_priority, "Real time: SCHED_FIFO base priority of the ≥ 100 Hz loops (rate-monotonic above it) where the system permits it; 0 = default scheduler. Below a MAVLink link's threads (35, 40).");
    v.field("seed", &FlightParams::seed, "random seed of the simulation (noise, turbulence)");
    v.field("rates", &FlightParams::rates, "loop rates");
    v.field("vehicle", &FlightParams::vehicle, "the vehicle the controllers assume (the vehicle file)");
    v.field("sim", &FlightParams::sim, "the built-in simulator");
    v.field("observer", &FlightParams::observer, "dual-loop INDI observers");
    v.field("estimator", &FlightParams::estimator, "observer_prediction (odometry predicted over its age, observer attitude) or eskf (error-state Kalman filter, IMU + delayed odometry)");
    v.field("eskf", &FlightParams::eskf, "error-state Kalman filter (estimator: eskf); IMU noise: the simulated flight controller IMU's");
    v.field("indi", &FlightParams::indi, "inner INDI rate loop");
    v.field("mpc", &FlightParams::mpc, "MDNMPC");
    v.field("fallback", &FlightParams::fallback, "geometric fallback controller");
    v.field("se3", &FlightParams::se3, "SE3 baseline controller (se3, se3_integral)");
    v.field("pid", &FlightParams::pid, "PX4-structured PID cascade baseline (pid_cascade)");
    v.field("integrator", &FlightParams::integrator, "integral action on the position error (se3_integral, mdnmpc_integral)");
    v.field("emergency", &FlightParams::emergency, "emergency descent law (no odometry)");
    v.field("speed", &FlightParams::speed, "disturbance risk function (speed scheduler)");
    v.field("observer_accel_correction", &FlightParams::observer_accel_correction, "The force observer's f̂ minus mass × the accelerometer error learnt against the odometry (IMU Δv − odometry Δv, low-passed over 2 s): the phantom force of the accelerometer's bias and misalignment, removed in flight (the mission's level trim needs a hover for it).");
    v.field("planner", &FlightParams::planner, "Flight overrides of the components' defaults (the measurements: docs/runtime.md, \"Flown defaults\"): A* detours bounded to 1 m (the search otherwise expands the mapped tunnel behind the vehicle while the goal lies beyond the map) ...");
    v.field("map", &FlightParams::map, "... and the map carves 2 m along each beam (≈ 2 s of look-ahead), keeps distances to 0.6 m (A*'s preferred clearance), holds voxels with a 0.5 log-odds hysteresis and commits new free space every second scan (both: fewer distance-field waves for the same map).");
    v.field("map_bounds_from_world", &FlightParams::map_bounds_from_world, "Map bounds from the world (its bounding box with start and goal, grown by the margin) instead of map.bounds_*: the distance field costs grow with the mapped volume.");
    v.field("map_margin_m", &FlightParams::map_margin_m, "map bounds grow the world's bounding box by this, m");
    v.field("geofence_enabled", &FlightParams::geofence_enabled, "Tunnel missions: the planner's map carries the mission geofence (geofence.hpp).");
    v.field("map_geofence_only", &FlightParams::map_geofence_only, "... and scans map only the geofenced volume (the planner treats the rest as an obstacle anyway): carving the open hall around a tunnel costs distance-field time for nothing.");
    v.field("geofence", &FlightParams::geofence, "tunnel geofence");
    v.field("mission", &FlightParams::mission, "mission and supervisor");
    v.field("faults", &FlightParams::faults, "faults injected for tests");
  }
  void validate() const;
};

}  // namespace dapcf
