#pragma once
// Missions: their kinds, phases and parameters, and the geometry of a tunnel mission (start,
// goal, heading, floor). The rules that move a mission between phases are the supervisor's
// (supervisor.hpp).
#include <string>

#include "dapcf/core/status.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/model/corridor.hpp"

namespace dapcf {

enum class MissionKind { kTunnel = 0, kTrajectory = 1 };
// After a refused passage: land behind it, or fly back along the flown path and land at the start.
enum class NoPassageAction { kLand = 0, kReturn = 1 };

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
const char* toString(NoPassageAction a);

struct MissionParams {
  MissionKind kind = MissionKind::kTunnel;
  double start_before_entry_m = 0.6;  // start point this far before the entry, on the axis
  double goal_beyond_exit_m = 0.6;    // goal this far beyond the exit
  double takeoff_height_m = 0.15;     // CoM height above the ground at the start
  double takeoff_speed_m_s = 0.3;     // mean climb speed of the take-off
  // Half-width of the volume around the take-off point that the operator declares clear: the
  // map starts with it free, since the LiDAR cannot see its own surroundings below ±30°.
  double initial_free_half_width_m = 0.4;
  // Half-width of the volume around the goal that the operator declares clear: beyond the
  // tunnel's exit face, along the exit axis to this far past the goal, this far to each side,
  // from the ground to this far above the goal. The map starts with it free: open air beyond
  // the exit returns nothing, and a real LiDAR (a Livox Mid-360) reports its beams without a
  // return without their direction, so no scan can show it free. 0 (the default): none declared;
  // a declaration is the operator's word that the space is clear (docs/vehicle-setup.md 12.5).
  double goal_free_half_width_m = 0.0;
  // Length of the tube's exit end, before its exit face, that the operator declares clear as
  // part of the goal area (inside the corridor's cross-section less one map voxel all round). A
  // LiDAR looking out of the tube sees open air through that end: its beams there return
  // nothing, and only steep beams from close by show its upper part free. 0 (the default): none.
  double exit_free_length_m = 0.0;
  double hover_time_s = 1.5;          // hover at the goal before landing
  // Level trim: after the take-off, hover this long at its end point while the force observer
  // averages its body-x/y offset (what the accelerometer's bias and misalignment make of a
  // hover), as a flight controller's level calibration does; 0 = off. At least the observer's
  // calibration_duration_s.
  double level_trim_s = 0.0;
  double land_speed_m_s = 0.3;
  // Floor contact during the landing at up to this speed is the touchdown, not a collision
  // (ArduPilot's final-descent LAND_SPEED default is 0.5 m/s).
  double touchdown_speed_m_s = 0.5;
  double goal_tolerance_m = 0.15;
  double settle_tolerance_m = 0.08;   // take-off done when this close to its end point
  double hold_timeout_s = 6.0;        // hold (planner failure) longer than this → land
  double max_duration_s = 60.0;
  double geofence_margin_m = 0.3;     // beyond the geofence (or the world bounds) by more → stop
  // Map distance at the estimate below collision radius + this → stop. Negative: the map's walls
  // lie up to a voxel inside the true ones (voxels straddle the surface), so the map distance
  // underestimates the clearance by 0 … resolution (docs/runtime.md: the nominal flights' minimum).
  double collision_stop_margin_m = -0.03;
  double brake_decel_m_s2 = 2.0;      // imminent-collision stop: mean deceleration to rest
  // No passage: the planner finding no traversable path for this long refuses the passage.
  double no_passage_timeout_s = 1.5;
  double no_passage_backoff_m = 1.0;  // look this far back along the flown path for the hold point
  double hold_clearance_m = 0.05;     // a good hold point: map distance ≥ collision radius + this
  double back_off_speed_m_s = 0.3;    // peak speed of the back-off and the return
  double refusal_hold_s = 2.0;        // hold behind a refused passage before the action
  NoPassageAction no_passage_action = NoPassageAction::kLand;
  double crumb_spacing_m = 0.1;       // flown-path record for the back-off and the return
  double land_target_above_floor_m = 0.03;  // the landing aims this far above floor contact
  double emergency_duration_s = 3.0;  // emergency descent, then the flight ends
  // Watchdogs: a stream silent for longer than its timeout trips the supervisor.
  double odometry_timeout_s = 0.05;
  double imu_timeout_s = 0.02;
  double rotor_speed_timeout_s = 0.02;
  int mpc_fail_limit = 3;             // consecutive failed MPC outputs → fallback controller
  double indi_fallback_timeout_s = 0.5;  // INDI in pass-through this long while flying → hold
  // Every stream healthy again for this long leaves the emergency: brake to rest, hold, replan.
  double emergency_recovery_s = 0.2;
  // An odometry sample this far from the last accepted one, predicted by its velocity, is a
  // jump (a relocalisation, a wrong loop closure): refused like a non-finite one.
  double odometry_jump_gate_m = 0.1;
  // The flight controller IMU's full scale (ICM-42688-P: ±16 g, ±2000 °/s): a sample at it is
  // saturated, carries no usable measurement and is dropped.
  double imu_accel_range_m_s2 = 16.0 * 9.80665;
  double imu_gyro_range_rad_s = 2000.0 * 3.14159265358979323846 / 180.0;
  // No LiDAR scan for this long while flying → brake and hold (the map stops growing); scans
  // again → replan.
  double lidar_timeout_s = 0.35;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("kind", &MissionParams::kind, "tunnel mission or a user trajectory");
    v.field("start_before_entry_m", &MissionParams::start_before_entry_m, "start point this far before the entry, on the axis");
    v.field("goal_beyond_exit_m", &MissionParams::goal_beyond_exit_m, "goal this far beyond the exit");
    v.field("takeoff_height_m", &MissionParams::takeoff_height_m, "CoM height above the ground at the start");
    v.field("takeoff_speed_m_s", &MissionParams::takeoff_speed_m_s, "mean climb speed of the take-off");
    v.field("initial_free_half_width_m", &MissionParams::initial_free_half_width_m, "Half-width of the volume around the take-off point that the operator declares clear: the map starts with it free, since the LiDAR cannot see its own surroundings below ±30°.");
    v.field("goal_free_half_width_m", &MissionParams::goal_free_half_width_m, "Half-width of the volume around the goal that the operator declares clear: beyond the tunnel's exit face, along the exit axis to this far past the goal, this far to each side, from the ground to this far above the goal. The map starts with it free: open air beyond the exit returns nothing, and a real LiDAR (a Livox Mid-360) reports its beams without a return without their direction, so no scan can show it free. 0 (the default): none declared; a declaration is the operator's word that the space is clear (docs/vehicle-setup.md 12.5).");
    v.field("exit_free_length_m", &MissionParams::exit_free_length_m, "Length of the tube's exit end, before its exit face, that the operator declares clear as part of the goal area (inside the corridor's cross-section less one map voxel all round). A LiDAR looking out of the tube sees open air through that end: its beams there return nothing, and only steep beams from close by show its upper part free. 0 (the default): none.");
    v.field("hover_time_s", &MissionParams::hover_time_s, "hover at the goal before landing");
    v.field("level_trim_s", &MissionParams::level_trim_s, "level trim: hover this long after the take-off while the force observer averages its body-x/y offset (the accelerometer's bias and misalignment at hover); 0 = off, else ≥ observer.calibration_duration_s");
    v.field("land_speed_m_s", &MissionParams::land_speed_m_s, "peak descent speed of the landing, m/s");
    v.field("touchdown_speed_m_s", &MissionParams::touchdown_speed_m_s, "Floor contact during the landing at up to this speed is the touchdown, not a collision (ArduPilot's final-descent LAND_SPEED default is 0.5 m/s).");
    v.field("goal_tolerance_m", &MissionParams::goal_tolerance_m, "the goal is reached within this distance, m");
    v.field("settle_tolerance_m", &MissionParams::settle_tolerance_m, "take-off done when this close to its end point");
    v.field("hold_timeout_s", &MissionParams::hold_timeout_s, "hold (planner failure) longer than this → land");
    v.field("max_duration_s", &MissionParams::max_duration_s, "the flight ends (failed) after this much simulated time, s");
    v.field("geofence_margin_m", &MissionParams::geofence_margin_m, "beyond the geofence (or the world bounds) by more → stop");
    v.field("collision_stop_margin_m", &MissionParams::collision_stop_margin_m, "map distance at the estimate below collision radius + this → stop (negative: the map underestimates the clearance by up to a voxel)");
    v.field("brake_decel_m_s2", &MissionParams::brake_decel_m_s2, "imminent-collision stop: mean deceleration to rest");
    v.field("no_passage_timeout_s", &MissionParams::no_passage_timeout_s, "No passage: the planner finding no traversable path for this long refuses the passage.");
    v.field("no_passage_backoff_m", &MissionParams::no_passage_backoff_m, "look this far back along the flown path for the hold point");
    v.field("hold_clearance_m", &MissionParams::hold_clearance_m, "a good hold point: map distance ≥ collision radius + this");
    v.field("back_off_speed_m_s", &MissionParams::back_off_speed_m_s, "peak speed of the back-off and the return");
    v.field("refusal_hold_s", &MissionParams::refusal_hold_s, "hold behind a refused passage before the action");
    v.field("no_passage_action", &MissionParams::no_passage_action, "after a refused passage: land behind it, or return to the start and land");
    v.field("crumb_spacing_m", &MissionParams::crumb_spacing_m, "flown-path record for the back-off and the return");
    v.field("land_target_above_floor_m", &MissionParams::land_target_above_floor_m, "the landing aims this far above floor contact");
    v.field("emergency_duration_s", &MissionParams::emergency_duration_s, "emergency descent, then the flight ends");
    v.field("odometry_timeout_s", &MissionParams::odometry_timeout_s, "Watchdogs: a stream silent for longer than its timeout trips the supervisor.");
    v.field("imu_timeout_s", &MissionParams::imu_timeout_s, "IMU silent this long trips the watchdog, s");
    v.field("rotor_speed_timeout_s", &MissionParams::rotor_speed_timeout_s, "rotor-speed telemetry silent this long trips the watchdog, s");
    v.field("mpc_fail_limit", &MissionParams::mpc_fail_limit, "consecutive failed MPC outputs → fallback controller");
    v.field("indi_fallback_timeout_s", &MissionParams::indi_fallback_timeout_s, "INDI in pass-through this long while flying → hold");
    v.field("emergency_recovery_s", &MissionParams::emergency_recovery_s, "every stream healthy again for this long leaves the emergency (brake to rest, hold, replan), s");
    v.field("odometry_jump_gate_m", &MissionParams::odometry_jump_gate_m, "an odometry sample this far from the last accepted one (predicted by its velocity) is a jump and refused, m");
    v.field("imu_accel_range_m_s2", &MissionParams::imu_accel_range_m_s2, "accelerometer full scale (ICM-42688-P: 16 g); a sample at it is saturated and dropped, m/s²");
    v.field("imu_gyro_range_rad_s", &MissionParams::imu_gyro_range_rad_s, "gyro full scale (ICM-42688-P: 2000 °/s); a sample at it is saturated and dropped, rad/s");
    v.field("lidar_timeout_s", &MissionParams::lidar_timeout_s, "no LiDAR scan this long while flying → brake and hold until scans return, s");
  }
  void validate() const;
};

struct MissionGeometry {
  Vec3 ground_start_W = nanVec3();  // take-off point (takeoff_height_m above the ground)
  Vec3 start_W = nanVec3();         // end of the take-off, on the tunnel axis
  Vec3 goal_W = nanVec3();
  double yaw_rad = 0.0;
  double ground_z_m = 0.0;
  double tunnel_length_m = kNaN;
};

MissionGeometry tunnelMissionGeometry(const Corridor& corridor, const MissionParams& p);

// The goal area of a tunnel mission (MissionParams::goal_free_half_width_m): the points beyond
// the exit face (along the centre line's exit tangent) within `length_m` of it along the
// horizontal exit axis, `half_width_m` of it sideways, and between z_min_m and z_max_m; and
// (exit_free_length_m) the tube's last tube_length_m inside its cross-section less
// tube_margin_m. The corridor must outlive it.
struct GoalArea {
  const Corridor* corridor = nullptr;  // for the tube's exit end (exit_free_length_m)
  double tube_length_m = 0.0;          // that end's length before the exit face
  double tube_margin_m = 0.05;         // kept off the corridor's walls
  Vec3 exit_W = nanVec3();     // middle of the exit cross-section
  Vec3 tangent_W = nanVec3();  // centre line's tangent at the exit (the exit face's normal)
  Vec3 axis_W = nanVec3();     // its horizontal direction
  Vec3 lateral_W = nanVec3();  // horizontal, across the axis
  double length_m = 0.0, half_width_m = 0.0, z_min_m = kNaN, z_max_m = kNaN;
  bool empty() const noexcept { return !(half_width_m > 0.0); }
  bool contains(const Vec3& p_W) const noexcept;
  // Axis-aligned box around it (empty area: min > max).
  Vec3 boundsMin() const noexcept;
  Vec3 boundsMax() const noexcept;
};
// Empty when goal_free_half_width_m is 0.
GoalArea tunnelGoalArea(const Corridor& corridor, const MissionGeometry& g, const MissionParams& p);

}  // namespace dapcf
