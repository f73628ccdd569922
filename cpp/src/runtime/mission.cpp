#include "dapcf/runtime/mission.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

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
  requireInRange("goal_free_half_width_m", goal_free_half_width_m, 0.0, 5.0);
  requireInRange("exit_free_length_m", exit_free_length_m, 0.0, 100.0);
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

GoalArea tunnelGoalArea(const Corridor& corridor, const MissionGeometry& g, const MissionParams& p) {
  GoalArea a;
  const double hw = p.goal_free_half_width_m;
  if (!(hw > 0.0)) return a;
  const double L = corridor.length();
  a.exit_W = corridor.exitPoint();
  a.tangent_W = corridor.centerlineTangent(L).normalized();
  a.axis_W = Vec3(a.tangent_W.x(), a.tangent_W.y(), 0.0).normalized();
  a.lateral_W = Vec3(-a.axis_W.y(), a.axis_W.x(), 0.0);
  a.length_m = (g.goal_W - a.exit_W).dot(a.axis_W) + hw;
  a.half_width_m = hw;
  a.corridor = &corridor;
  a.tube_length_m = std::min(p.exit_free_length_m, L);
  // From just above the ground (as the take-off's volume) to hw above the goal: the landing
  // descends to the ground there.
  a.z_min_m = g.ground_z_m + 0.02;
  a.z_max_m = g.goal_W.z() + hw;
  if (!(a.exit_W.allFinite() && a.axis_W.allFinite() && a.length_m > 0.0 && a.z_max_m > a.z_min_m))
    throw ConfigError("mission.goal_free_half_width_m", "gives no goal area beyond the tunnel's exit");
  return a;
}

bool GoalArea::contains(const Vec3& p) const noexcept {
  if (empty()) return false;
  const Vec3 d = p - exit_W;
  if (d.dot(tangent_W) < 0.0) {  // behind the exit face: the tube's exit end, if declared
    if (!(tube_length_m > 0.0) || !corridor) return false;
    const TunnelCoords c = corridor->project(p);
    const double L = corridor->length();
    if (!(c.s_m >= L - tube_length_m && c.s_m <= L)) return false;
    const Vec2 size = corridor->crossSectionSize(c.s_m);
    return std::abs(c.lateral_m) <= 0.5 * size.x() - tube_margin_m && c.height_m >= tube_margin_m &&
           c.height_m <= size.y() - tube_margin_m;
  }
  return d.dot(axis_W) <= length_m && std::abs(d.dot(lateral_W)) <= half_width_m && p.z() >= z_min_m &&
         p.z() <= z_max_m;
}

namespace {
// The axis-aligned box around the tube's last `length` metres (its cross-sections every 5 cm).
void growByTubeEnd(const Corridor& corridor, double length, Vec3* lo, Vec3* hi) {
  const double L = corridor.length();
  const int n = std::max(1, static_cast<int>(std::ceil(length / 0.05)));
  for (int k = 0; k <= n; ++k) {
    const double s = std::max(0.0, L - length * k / n);
    const CorridorFrame f = corridor.frameAt(s);
    const Vec2 size = corridor.crossSectionSize(s);
    for (double a : {-0.5, 0.5})
      for (double b : {0.0, 1.0}) {
        const Vec3 q = f.floor_W + a * size.x() * f.lateral + b * size.y() * f.up;
        *lo = lo->cwiseMin(q);
        *hi = hi->cwiseMax(q);
      }
  }
}
}  // namespace

Vec3 GoalArea::boundsMin() const noexcept {
  if (empty()) return Vec3::Constant(std::numeric_limits<double>::infinity());
  const Vec3 far = exit_W + length_m * axis_W;
  Vec3 lo = exit_W.cwiseMin(far) - half_width_m * lateral_W.cwiseAbs();
  lo.z() = z_min_m;
  if (tube_length_m > 0.0 && corridor) {
    Vec3 hi = lo;
    growByTubeEnd(*corridor, tube_length_m, &lo, &hi);
  }
  return lo;
}

Vec3 GoalArea::boundsMax() const noexcept {
  if (empty()) return Vec3::Constant(-std::numeric_limits<double>::infinity());
  const Vec3 far = exit_W + length_m * axis_W;
  Vec3 hi = exit_W.cwiseMax(far) + half_width_m * lateral_W.cwiseAbs();
  hi.z() = z_max_m;
  if (tube_length_m > 0.0 && corridor) {
    Vec3 lo = hi;
    growByTubeEnd(*corridor, tube_length_m, &lo, &hi);
  }
  return hi;
}

}  // namespace dapcf
