#pragma once
// Missions and their supervisor (issue 7): the mission state machine (take-off, approach,
// traverse, exit, hover, land), watchdogs on every input stream and the fallbacks — NMPC
// failure → fallback controller, planner failure → hold (hover), imminent collision or
// geofence breach → stop, lost odometry → emergency descent. Every transition is reported
// with its reason.
#include <string>

#include "dapcf/core/status.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

enum class MissionKind { kTunnel = 0, kTrajectory = 1 };

enum class MissionPhase {
  kTakeoff = 0,
  kApproach,
  kTraverse,
  kExit,
  kHover,
  kLand,
  kLanded,
  kHold,       // planner failure or imminent collision: hover at the current reference
  kEmergency,  // lost odometry: level attitude, descend slowly
  kAborted,    // collision or an unrecoverable fault
  kTrajectory, // following a user trajectory (control experiments)
};
const char* toString(MissionPhase p);

struct MissionParams {
  MissionKind kind = MissionKind::kTunnel;
  double start_before_entry_m = 0.6;  // start point this far before the entry, on the axis
  double goal_beyond_exit_m = 0.6;    // goal this far beyond the exit
  double takeoff_height_m = 0.15;     // CoM height above the ground at the start
  double takeoff_speed_m_s = 0.3;     // mean climb speed of the take-off
  // Half-width of the volume around the take-off point that the operator declares clear: the
  // map starts with it free, since the LiDAR cannot see its own surroundings below ±30°.
  double initial_free_half_width_m = 0.4;
  double hover_time_s = 1.5;          // hover at the goal before landing
  double land_speed_m_s = 0.3;
  // Floor contact during the landing at up to this speed is the touchdown, not a collision
  // (ArduPilot's final-descent LAND_SPEED default is 0.5 m/s).
  double touchdown_speed_m_s = 0.5;
  double goal_tolerance_m = 0.15;
  double settle_tolerance_m = 0.08;   // take-off done when this close to its end point
  double hold_timeout_s = 6.0;        // hold (planner failure) longer than this → land
  double max_duration_s = 60.0;
  double geofence_margin_m = 0.3;     // beyond the geofence (or the world bounds) by more → stop
  double collision_stop_margin_m = 0.02;  // map distance below radius + this → stop
  // Watchdogs: a stream silent for longer than its timeout trips the supervisor.
  double odometry_timeout_s = 0.05;
  double imu_timeout_s = 0.02;
  double rotor_speed_timeout_s = 0.02;
  double emergency_descent_thrust_ratio = 0.92;  // collective / hover collective
  int mpc_fail_limit = 3;             // consecutive failed MPC outputs → fallback controller
  void validate() const;
};

// Quintic rest-to-rest segment from a to b in duration_s starting at t0.
PolynomialTrajectory restToRest(const Vec3& a, const Vec3& b, double duration_s, double t0_s, double yaw_rad);
// Holds p from t0 for duration_s.
PolynomialTrajectory holdAt(const Vec3& p, double t0_s, double duration_s, double yaw_rad);

struct MissionGeometry {
  Vec3 ground_start_W = nanVec3();  // take-off point (takeoff_height_m above the ground)
  Vec3 start_W = nanVec3();         // end of the take-off, on the tunnel axis
  Vec3 goal_W = nanVec3();
  double yaw_rad = 0.0;
  double ground_z_m = 0.0;
  double tunnel_length_m = kNaN;
};

MissionGeometry tunnelMissionGeometry(const World& world, const MissionParams& p);

}  // namespace dapcf
