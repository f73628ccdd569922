#include "dapcf/runtime/flight_params.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void LoopRates::validate() const {
  requirePositive("vehicle_hz", vehicle_hz);
  requirePositive("inner_hz", inner_hz);
  requirePositive("mpc_hz", mpc_hz);
  requirePositive("risk_hz", risk_hz);
  requirePositive("supervisor_hz", supervisor_hz);
  requirePositive("planner_hz", planner_hz);
  requirePositive("mapping_hz", mapping_hz);
  for (double r : {inner_hz, mpc_hz, risk_hz, supervisor_hz, planner_hz, mapping_hz})
    if (r > vehicle_hz) throw ConfigError("vehicle_hz", "must be the fastest loop rate");
}

void FaultParams::validate() const {
  requireFinite("planner_failure_after_s", planner_failure_after_s);
  requireFinite("odometry_nan_after_s", odometry_nan_after_s);
  requireFinite("odometry_jump_after_s", odometry_jump_after_s);
  requireFinite("lidar_blackout_after_s", lidar_blackout_after_s);
  requireFinite("imu_saturation_after_s", imu_saturation_after_s);
  requireFinite("mpc_failure_after_s", mpc_failure_after_s);
  requireFinite("rotor_loss_after_s", rotor_loss_after_s);
  requireNonNegative("planner_failure_duration_s", planner_failure_duration_s);
  requireNonNegative("odometry_nan_duration_s", odometry_nan_duration_s);
  requireNonNegative("lidar_blackout_duration_s", lidar_blackout_duration_s);
  requireNonNegative("imu_saturation_duration_s", imu_saturation_duration_s);
  requireNonNegative("mpc_failure_duration_s", mpc_failure_duration_s);
  for (int i = 0; i < 3; ++i) requireFinite("odometry_jump_m", odometry_jump_m[i]);
  if (rotor_loss_index < 0 || rotor_loss_index > 3) throw ConfigError("rotor_loss_index", "must be 0-3");
  requireInRange("rotor_loss_thrust_ratio", rotor_loss_thrust_ratio, 0.0, 1.0);
}

void FlightParams::validate() const {
  if (static_cast<int>(controller) < 0 || static_cast<int>(controller) > static_cast<int>(ControllerKind::kPidCascade))
    throw ConfigError("controller", "must be mdnmpc-indi, mdnmpc, mdnmpc-integral, se3, se3-integral or pid-cascade");
  requireInRange("fixed_speed_m_s", fixed_speed_m_s, 0.05, 10.0);
  requireInRange("realtime_priority", realtime_priority, 0, 80);
  validateNested("rates", [&] { rates.validate(); });
  validateNested("vehicle", [&] { vehicle.validate(); });
  validateNested("sim", [&] { sim.validate(); });
  validateNested("observer", [&] { observer.validate(); });
  if (estimator != EstimatorKind::kObserverPrediction && estimator != EstimatorKind::kEskf)
    throw ConfigError("estimator", "must be observer_prediction or eskf");
  validateNested("eskf", [&] { eskf.validate(); });
  validateNested("indi", [&] { indi.validate(); });
  validateNested("mpc", [&] { mpc.validate(); });
  validateNested("fallback", [&] { fallback.validate(); });
  validateNested("se3", [&] { se3.validate(); });
  validateNested("pid", [&] { pid.validate(); });
  validateNested("integrator", [&] { integrator.validate(); });
  validateNested("emergency", [&] { emergency.validate(); });
  validateNested("speed", [&] { speed.validate(); });
  validateNested("planner", [&] { planner.validate(); });
  validateNested("map", [&] { map.validate(); });
  requireInRange("map_margin_m", map_margin_m, 0.0, 10.0);
  validateNested("geofence", [&] { geofence.validate(); });
  validateNested("mission", [&] { mission.validate(); });
  // The trim hover must cover the observer's averaging window, or the approach starts mid-average.
  if (mission.level_trim_s > 0.0 && mission.level_trim_s < observer.calibration_duration_s)
    throw ConfigError("mission.level_trim_s", "must be 0 or at least observer.calibration_duration_s");
  validateNested("faults", [&] { faults.validate(); });
  if (std::abs(sim.simulator.physics_rate_hz - rates.vehicle_hz) > 1e-9)
    throw ConfigError("rates.vehicle_hz", "must equal sim.simulator.physics_rate_hz (one physics step per IO period)");
}

}  // namespace dapcf
