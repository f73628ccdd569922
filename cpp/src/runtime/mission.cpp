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

void MissionParams::validate() const {
  requireNonNegative("start_before_entry_m", start_before_entry_m);
  requireNonNegative("goal_beyond_exit_m", goal_beyond_exit_m);
  requirePositive("takeoff_height_m", takeoff_height_m);
  requirePositive("takeoff_speed_m_s", takeoff_speed_m_s);
  requireInRange("initial_free_half_width_m", initial_free_half_width_m, 0.0, 5.0);
  requireNonNegative("hover_time_s", hover_time_s);
  requirePositive("land_speed_m_s", land_speed_m_s);
  requirePositive("touchdown_speed_m_s", touchdown_speed_m_s);
  requirePositive("goal_tolerance_m", goal_tolerance_m);
  requirePositive("settle_tolerance_m", settle_tolerance_m);
  requirePositive("hold_timeout_s", hold_timeout_s);
  requireInRange("max_duration_s", max_duration_s, 1.0, 3600.0);
  requireNonNegative("geofence_margin_m", geofence_margin_m);
  requireNonNegative("collision_stop_margin_m", collision_stop_margin_m);
  requirePositive("odometry_timeout_s", odometry_timeout_s);
  requirePositive("imu_timeout_s", imu_timeout_s);
  requirePositive("rotor_speed_timeout_s", rotor_speed_timeout_s);
  requireInRange("emergency_descent_thrust_ratio", emergency_descent_thrust_ratio, 0.5, 1.0);
  if (mpc_fail_limit < 1) throw ConfigError("mpc_fail_limit", "must be >= 1");
}

PolynomialTrajectory restToRest(const Vec3& a, const Vec3& b, double duration_s, double t0_s, double yaw_rad) {
  requirePositive("duration_s", duration_s);
  // p(τ) = a + (b − a)(10 s³ − 15 s⁴ + 6 s⁵), s = τ/T: zero velocity and acceleration at both ends.
  TrajectoryPiece piece;
  piece.duration_s = duration_s;
  const Vec3 d = b - a;
  const double T = duration_s;
  piece.coeffs.col(0) = a;
  piece.coeffs.col(3) = 10.0 * d / std::pow(T, 3);
  piece.coeffs.col(4) = -15.0 * d / std::pow(T, 4);
  piece.coeffs.col(5) = 6.0 * d / std::pow(T, 5);
  return PolynomialTrajectory({piece}, t0_s, yaw_rad);
}

PolynomialTrajectory holdAt(const Vec3& p, double t0_s, double duration_s, double yaw_rad) {
  TrajectoryPiece piece;
  piece.duration_s = duration_s;
  piece.coeffs.col(0) = p;
  return PolynomialTrajectory({piece}, t0_s, yaw_rad);
}

MissionGeometry tunnelMissionGeometry(const World& world, const MissionParams& p) {
  if (!world.hasTunnel()) throw ConfigError("mission.kind", "tunnel missions need a tunnel world");
  MissionGeometry g;
  const Vec3 entry = world.entryPoint();
  const Vec3 t_in = world.centerlineTangent(0.0).normalized();
  const double L = world.tunnelLength();
  const Vec3 exit = world.exitPoint();
  const Vec3 t_out = world.centerlineTangent(L).normalized();
  // Horizontal axis directions, so approach and departure stay level outside the tube.
  Vec3 h_in(t_in.x(), t_in.y(), 0.0), h_out(t_out.x(), t_out.y(), 0.0);
  h_in.normalize();
  h_out.normalize();
  g.tunnel_length_m = L;
  g.yaw_rad = std::atan2(h_in.y(), h_in.x());
  g.ground_z_m = entry.z() - 0.5 * world.crossSectionSize(0.0).y();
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
