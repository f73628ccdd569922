#pragma once
// The mission supervisor as a pure decision: update(inputs) → decision, no threads, mailboxes,
// clocks or logs (DESIGN §4.12). The flight system gathers the inputs from its loops, applies
// the decision (active reference, controller and motor mode) and records the events.
//
// Phases (MissionPhase): take-off → approach → traverse → exit → hover → land → landed, or a
// user trajectory; holds, the emergency descent and the abort on the way. Rules, in the order
// they are checked at every update:
//   contact          floor contact while landing slowly is the touchdown; any other contact
//                    aborts (motors off);
//   stop, time limit the operator's stop request or max_duration_s end the flight;
//   vehicle          a vehicle that cannot step (Status::kInvalidInput, kSolverFailed) ends it;
//   watchdogs        a stale, non-finite, jumping (odometry) or saturated (IMU) stream →
//                    emergency descent (brake on what is left, hold, sink to the floor; floor
//                    contact at touchdown speed ends it landed); every stream healthy again for
//                    emergency_recovery_s → brake to rest from the vehicle's attitude, held
//                    on the corridor's centre line, and replan;
//   LiDAR            no scan for lidar_timeout_s while flying → brake and hold; scans again →
//                    replan;
//   controller       mpc_fail_limit consecutive unusable MDNMPC outputs → the fallback
//                    controller; the INDI loop in pass-through (its filtered signals unusable)
//                    for indi_fallback_timeout_s while flying → hold (the disturbance rejection
//                    the tunnel needs is gone), then land at the hold timeout;
//   plan adoption    a new planner trajectory is followed while planning;
//   phase rules      the state machine below;
//   imminent         map distance at the estimate below collision radius +
//   collision        collision_stop_margin_m → brake to rest, moved toward the free side until
//                    the margin holds again ("stop"), then hold;
//   no passage       the planner has found no traversable path for no_passage_timeout_s →
//                    back off along the flown path to the last point with good clearance and low
//                    disturbance, hold there, report the passage's free width against the needed
//                    one, then land there or fly back to the start (no_passage_action); a
//                    rejected gap is never entered;
//   geofence         beyond the fence by more than geofence_margin_m → hold.
// Every transition is an event with its reason, written into a preallocated ring.
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "dapcf/core/ring_buffer.hpp"
#include "dapcf/core/status.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/runtime/mission.hpp"

namespace dapcf {

struct StreamHealth {
  double odometry_age_s = kNaN;   // since the last finite odometry sample
  double imu_age_s = kNaN;
  double rotor_speed_age_s = kNaN;
  bool odometry_nonfinite = false;
  bool odometry_jumped = false;   // the newest odometry sample was refused as a jump
  bool imu_saturated = false;     // the newest IMU sample was at full scale (dropped)
};

// What the planner loop last reported.
struct PlannerReport {
  std::shared_ptr<const PolynomialTrajectory> trajectory;
  std::uint64_t plan_count = 0;   // increments with every new trajectory
  bool reaches_goal = false;      // the current plan ends at the goal
  bool stop_and_hover = false;    // no certified trajectory that is safe
  bool no_path = false;           // the last (re)planning found no traversable path
  double passage_width_m = kNaN;  // free width of the narrowest section ahead (2 × largest free ball)
  double needed_width_m = kNaN;   // 2 × the planner's required clearance
};

struct SupervisorInputs {
  double t_s = kNaN;
  // The controllers' state estimate; `state_valid` when every stream is fresh and finite.
  bool state_valid = false;
  Vec3 p_W = nanVec3();
  Vec3 v_W = nanVec3();
  // The horizontal acceleration the estimated attitude gives at a thrust that holds the height
  // (tiltAcceleration): where a stop starts from, so a hold taken over from a tilted vehicle
  // does not begin with a step in attitude.
  Vec3 a_W = nanVec3();
  // From the estimate across the corridor to its centre line (horizontal; NaN: no corridor).
  Vec3 to_centre_W = nanVec3();
  StreamHealth streams;
  // Contact reported by the vehicle (simulated vehicles; a real one reports none).
  bool collided = false;
  Vec3 contact_point_W = nanVec3();
  Vec3 contact_normal_W = nanVec3();
  double contact_penetration_m = kNaN;
  double contact_speed_m_s = kNaN;
  bool stop_requested = false;
  Status vehicle_status = Status::kOk;
  Status mpc_status = Status::kNotReady;
  Status indi_status = Status::kNotReady;  // kFallback: INDI gave way to pass-through
  PlannerReport planner;
  double tunnel_s_m = kNaN;       // progress along the corridor (NaN: no corridor)
  // Map distance at the estimate (planner's map with its fence) and the unit direction away
  // from the nearest obstacle (NaN when unknown).
  double map_distance_m = kNaN;
  Vec3 away_from_obstacle_W = nanVec3();
  double geofence_slack_m = kNaN;  // signed, > 0 inside (NaN: no fence)
  double disturbance = kNaN;       // intensity d(t)
  double scan_age_s = kNaN;        // since the newest registered LiDAR scan (NaN: none yet)
};

struct SupervisorDecision {
  std::shared_ptr<const PolynomialTrajectory> trajectory;  // the active reference
  MissionPhase phase = MissionPhase::kTakeoff;
  bool planning = false;       // the planner may run and its trajectory is followed
  bool use_fallback = false;   // MDNMPC replaced by the geometric controller
  bool emergency = false;      // no odometry: level attitude, slow descent
  bool motors_off = false;
  bool level_trim = false;     // the take-off's level-trim hover: the observer averages now
  bool changed = false;        // any of the above changed in this update
  bool done = false;           // the flight is over
  bool aborted = false;
  bool collided = false;
  bool reached_goal = false;
  bool refused = false;        // ended by the no-passage rule
  std::string reason;          // why the flight ended (set with done)
};

// g tan(tilt) toward where the body z axis leans (z 0): the acceleration of a vehicle at attitude
// q_WB whose thrust holds its height. NaN for a non-finite q_WB; clamped at 60° of tilt.
Vec3 tiltAcceleration(const Vec4& q_WB, double gravity_m_s2);

// Every stream fresh (within its watchdog timeout) and the odometry finite.
bool streamsHealthy(const StreamHealth& s, const MissionParams& p);

struct SupervisorEvent {
  double t_s = kNaN;
  std::array<char, 16> source{};  // "supervisor" or "watchdog", NUL-terminated
  std::array<char, 200> text{};   // NUL-terminated
};

class Supervisor {
 public:
  Supervisor(const MissionParams& params, const MissionGeometry& geometry, double collision_radius_m,
             double collision_height_m);
  // Starts a tunnel mission (take-off trajectory, kTakeoff) or a user trajectory (kTrajectory).
  void reset(std::shared_ptr<const PolynomialTrajectory> first, MissionPhase phase);
  const SupervisorDecision& update(const SupervisorInputs& in);
  const SupervisorDecision& decision() const { return d_; }
  MissionPhase phase() const { return d_.phase; }
  int adoptedPlans() const { return adopted_; }
  // Oldest event first; false when none is pending.
  bool popEvent(SupervisorEvent* out);

 private:
  struct Crumb {
    Vec3 p_W = nanVec3();
    double clearance_m = kNaN;  // map distance − collision radius
    double disturbance = kNaN;
  };
  void event(const std::string& text, const char* source = "supervisor");
  void setPhase(MissionPhase phase, const std::string& reason);
  void finish(bool aborted, const std::string& reason);
  void follow(PolynomialTrajectory traj);
  Vec3 referenceNow() const;
  bool flyingPhase() const;
  void checkContact(const SupervisorInputs& in);
  void checkEnd(const SupervisorInputs& in);
  void checkWatchdogs(const SupervisorInputs& in);
  void checkController(const SupervisorInputs& in);
  void checkRateLoop(const SupervisorInputs& in);
  void adoptPlan(const SupervisorInputs& in);
  void stepPhase(const SupervisorInputs& in);
  bool levelTrimDone();
  void stepFlying(const SupervisorInputs& in);
  void stepHold(const SupervisorInputs& in);
  void checkImminentCollision(const SupervisorInputs& in);
  void checkNoPassage(const SupervisorInputs& in);
  void checkGeofence(const SupervisorInputs& in);
  void checkLidar(const SupervisorInputs& in);
  // A quintic from the estimate to rest (mean deceleration brake_decel_m_s2, coasting along
  // the reference's direction only), shifted by `shift`; followed from now. from_tilt: it
  // starts at the acceleration of the estimated attitude (in.a_W), else at none.
  void brakeToRest(const SupervisorInputs& in, const Vec3& shift, const Vec3& away, bool from_tilt = false);
  void recordCrumb(const SupervisorInputs& in);
  void landAt(const Vec3& p, const std::string& reason);
  void backOff(const SupervisorInputs& in);

  MissionParams p_;
  MissionGeometry g_;
  double radius_m_;
  double height_m_;
  SupervisorDecision d_;
  double t_ = 0.0;
  double phase_since_ = 0.0;
  int mpc_fail_count_ = 0;
  int adopted_ = 0;
  std::uint64_t plan_seen_ = 0;
  double no_path_since_ = kNaN;
  double indi_fallback_since_ = kNaN;
  double level_trim_since_ = kNaN;  // start of the take-off's level-trim hover
  double healthy_since_ = kNaN;   // in the emergency: since when every stream is healthy
  bool lidar_hold_ = false;       // holding because the LiDAR went silent
  bool refusing_ = false;     // holding behind a passage the planner rejected
  bool returning_ = false;    // flying back along the crumbs
  std::string refusal_;       // why (widths), for the end reason
  RingBuffer<Crumb> crumbs_;  // flown path, one crumb per crumb_spacing_m
  RingBuffer<SupervisorEvent> events_;
};

}  // namespace dapcf
