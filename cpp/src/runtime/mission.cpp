#include "dapcf/runtime/mission.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

const char* toString(MissionPhase p) {
  switch (p) {
    case MissionPhase::kTakeoff: return "takeoff";
    case MissionPhase::kApproach: return "approach";
    case MissionPhase::kTraverse: return "traverse";
    case MissionPhase::kExit: return "exit";
    case MissionPhase::kHover: return "hover";
    case MissionPhase::kLand: return "land";
    case MissionPhase::kLanded: return "landed";
    case MissionPhase::kHold: return "hold";
    case MissionPhase::kEmergency: return "emergency";
    case MissionPhase::kAborted: return "aborted";
    case MissionPhase::kTrajectory: return "trajectory";
  }
  return "unknown";
}

const char* toString(NoPassageAction a) {
  switch (a) {
    case NoPassageAction::kLand: return "land";
    case NoPassageAction::kReturn: return "return";
  }
  return "unknown";
}

void MissionParams::validate() const {
  requireNonNegative("start_before_entry_m", start_before_entry_m);
  requireNonNegative("goal_beyond_exit_m", goal_beyond_exit_m);
  requirePositive("takeoff_height_m", takeoff_height_m);
  requirePositive("takeoff_speed_m_s", takeoff_speed_m_s);
  requireInRange("level_trim_s", level_trim_s, 0.0, 30.0);
  requireInRange("initial_free_half_width_m", initial_free_half_width_m, 0.0, 5.0);
  requireNonNegative("hover_time_s", hover_time_s);
  requirePositive("land_speed_m_s", land_speed_m_s);
  requirePositive("touchdown_speed_m_s", touchdown_speed_m_s);
  requirePositive("goal_tolerance_m", goal_tolerance_m);
  requirePositive("settle_tolerance_m", settle_tolerance_m);
  requirePositive("hold_timeout_s", hold_timeout_s);
  requireInRange("max_duration_s", max_duration_s, 1.0, 3600.0);
  requireNonNegative("geofence_margin_m", geofence_margin_m);
  requireInRange("collision_stop_margin_m", collision_stop_margin_m, -0.1, 0.2);
  requirePositive("odometry_timeout_s", odometry_timeout_s);
  requirePositive("imu_timeout_s", imu_timeout_s);
  requirePositive("rotor_speed_timeout_s", rotor_speed_timeout_s);
  requirePositive("indi_fallback_timeout_s", indi_fallback_timeout_s);
  if (mpc_fail_limit < 1) throw ConfigError("mpc_fail_limit", "must be >= 1");
  requirePositive("brake_decel_m_s2", brake_decel_m_s2);
  requirePositive("no_passage_timeout_s", no_passage_timeout_s);
  requireNonNegative("no_passage_backoff_m", no_passage_backoff_m);
  requireNonNegative("hold_clearance_m", hold_clearance_m);
  requirePositive("back_off_speed_m_s", back_off_speed_m_s);
  requireNonNegative("refusal_hold_s", refusal_hold_s);
  if (no_passage_action != NoPassageAction::kLand && no_passage_action != NoPassageAction::kReturn)
    throw ConfigError("no_passage_action", "must be land or return");
  requirePositive("crumb_spacing_m", crumb_spacing_m);
  requireInRange("land_target_above_floor_m", land_target_above_floor_m, 0.0, 0.5);
  requirePositive("emergency_duration_s", emergency_duration_s);
  requirePositive("emergency_recovery_s", emergency_recovery_s);
  requirePositive("odometry_jump_gate_m", odometry_jump_gate_m);
  requirePositive("imu_accel_range_m_s2", imu_accel_range_m_s2);
  requirePositive("imu_gyro_range_rad_s", imu_gyro_range_rad_s);
  requirePositive("lidar_timeout_s", lidar_timeout_s);
}

MissionGeometry tunnelMissionGeometry(const Corridor& corridor, const MissionParams& p) {
  MissionGeometry g;
  const Vec3 entry = corridor.entryPoint();
  const Vec3 t_in = corridor.centerlineTangent(0.0).normalized();
  const double L = corridor.length();
  const Vec3 exit = corridor.exitPoint();
  const Vec3 t_out = corridor.centerlineTangent(L).normalized();
  // Horizontal axis directions, so approach and departure stay level outside the tube.
  Vec3 h_in(t_in.x(), t_in.y(), 0.0), h_out(t_out.x(), t_out.y(), 0.0);
  h_in.normalize();
  h_out.normalize();
  g.tunnel_length_m = L;
  g.yaw_rad = std::atan2(h_in.y(), h_in.x());
  g.ground_z_m = entry.z() - 0.5 * corridor.crossSectionSize(0.0).y();
  g.start_W = entry - p.start_before_entry_m * h_in;
  g.ground_start_W = g.start_W;
  g.ground_start_W.z() = g.ground_z_m + p.takeoff_height_m;
  g.goal_W = exit + p.goal_beyond_exit_m * h_out;
  if (!(g.start_W.allFinite() && g.goal_W.allFinite()))
    throw ConfigError("mission", "tunnel geometry gives no finite start or goal");
  if (g.ground_start_W.z() > g.start_W.z())
    throw ConfigError("mission.takeoff_height_m", "above the tunnel's centre line at the entry");
  return g;
}

}  // namespace dapcf
