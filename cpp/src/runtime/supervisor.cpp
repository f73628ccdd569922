#include "dapcf/runtime/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {

constexpr std::size_t kEventCapacity = 256;
constexpr std::size_t kCrumbCapacity = 4096;  // 410 m of flown path at 0.1 m
constexpr double kHoldForever_s = 1e3;
constexpr double kCrumbFromReference_m = 0.15;  // a reference this close stands for where the vehicle was

std::string fmt(const char* f, double a) {
  char buf[96];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}

bool streamStale(double age_s, double timeout_s) { return !(age_s <= timeout_s); }

}  // namespace

Vec3 tiltAcceleration(const Vec4& q_WB, double gravity_m_s2) {
  if (!q_WB.allFinite() || q_WB.norm() < 1e-9) return nanVec3();
  const Vec3 z = rotationFromWxyz<double>(Vec4(q_WB.normalized())).col(2);
  const double up = std::max(z.z(), 0.5);  // 60°: past it no thrust holds the height
  return Vec3(gravity_m_s2 * z.x() / up, gravity_m_s2 * z.y() / up, 0.0);
}

bool streamsHealthy(const StreamHealth& s, const MissionParams& p) {
  return !s.odometry_nonfinite && !s.odometry_jumped && !s.imu_saturated && !streamStale(s.odometry_age_s, p.odometry_timeout_s) &&
         !streamStale(s.imu_age_s, p.imu_timeout_s) && !streamStale(s.rotor_speed_age_s, p.rotor_speed_timeout_s);
}

Supervisor::Supervisor(const MissionParams& params, const MissionGeometry& geometry, double collision_radius_m,
                       double collision_height_m)
    : p_(params),
      g_(geometry),
      radius_m_(collision_radius_m),
      height_m_(collision_height_m),
      crumbs_(kCrumbCapacity),
      events_(kEventCapacity) {
  params.validate();
  requirePositive("vehicle.collision_radius_m", collision_radius_m);
  requirePositive("vehicle.collision_height_m", collision_height_m);
}

void Supervisor::reset(std::shared_ptr<const PolynomialTrajectory> first, MissionPhase phase) {
  if (!first || first->empty()) throw ConfigError("trajectory", "the first trajectory must not be empty");
  d_ = SupervisorDecision{};
  d_.trajectory = std::move(first);
  d_.phase = phase;
  t_ = phase_since_ = 0.0;
  mpc_fail_count_ = adopted_ = 0;
  plan_seen_ = 0;
  no_path_since_ = kNaN;
  level_trim_since_ = kNaN;
  healthy_since_ = kNaN;
  lidar_hold_ = false;
  refusing_ = returning_ = false;
  refusal_.clear();
  crumbs_.clear();
  events_.clear();
}

bool Supervisor::popEvent(SupervisorEvent* out) {
  if (events_.empty()) return false;
  *out = events_.front();
  events_.pop();
  return true;
}

void Supervisor::event(const std::string& text, const char* source) {
  SupervisorEvent e;
  e.t_s = t_;
  std::strncpy(e.source.data(), source, e.source.size() - 1);
  std::strncpy(e.text.data(), text.c_str(), e.text.size() - 1);
  events_.push(e);
}

void Supervisor::setPhase(MissionPhase phase, const std::string& reason) {
  if (d_.phase == phase) return;
  event(std::string(toString(d_.phase)) + " -> " + toString(phase) + ": " + reason);
  // The trim belongs to the take-off's hover: whatever ends it (an emergency too) ends the trim.
  if (d_.phase == MissionPhase::kTakeoff) d_.level_trim = false;
  d_.phase = phase;
  phase_since_ = t_;
}

void Supervisor::finish(bool aborted, const std::string& reason) {
  if (d_.done) return;
  d_.done = true;
  d_.aborted = aborted;
  d_.reason = reason;
  event((aborted ? "abort: " : "done: ") + reason);
}

void Supervisor::follow(PolynomialTrajectory traj) {
  d_.trajectory = std::make_shared<const PolynomialTrajectory>(std::move(traj));
}

Vec3 Supervisor::referenceNow() const { return d_.trajectory->sample(t_).p; }

bool Supervisor::flyingPhase() const {
  return d_.phase == MissionPhase::kApproach || d_.phase == MissionPhase::kTraverse || d_.phase == MissionPhase::kExit;
}

const SupervisorDecision& Supervisor::update(const SupervisorInputs& in) {
  t_ = in.t_s;
  const SupervisorDecision before = d_;
  checkContact(in);
  checkEnd(in);
  checkWatchdogs(in);
  checkController(in);
  if (!d_.done) checkRateLoop(in);
  adoptPlan(in);
  if (!d_.done) stepPhase(in);
  if (!d_.done) {
    recordCrumb(in);
    checkLidar(in);
    checkImminentCollision(in);
    checkNoPassage(in);
    checkGeofence(in);
  }
  d_.changed = d_.trajectory != before.trajectory || d_.phase != before.phase || d_.planning != before.planning ||
               d_.use_fallback != before.use_fallback || d_.emergency != before.emergency ||
               d_.motors_off != before.motors_off || d_.level_trim != before.level_trim;
  return d_;
}

// Contact ends the flight at once, except the floor meeting a landing vehicle slowly: that is
// the touchdown, a little before the landing trajectory's end.
void Supervisor::checkContact(const SupervisorInputs& in) {
  if (!in.collided || d_.done) return;
  const bool touchdown = (d_.phase == MissionPhase::kLand || d_.phase == MissionPhase::kEmergency) &&
                         in.contact_normal_W.z() > 0.9 && in.contact_speed_m_s <= p_.touchdown_speed_m_s;
  if (touchdown && d_.phase == MissionPhase::kEmergency) {
    // The emergency's slow descent reached the floor: a safe stop, not the mission.
    d_.motors_off = true;
    setPhase(MissionPhase::kLanded, "touchdown in the emergency descent (floor contact)");
    finish(true, "emergency descent: landed");
    return;
  }
  if (touchdown) {
    d_.motors_off = true;
    setPhase(MissionPhase::kLanded, "touchdown (floor contact)");
    finish(false, refusing_ ? "refused: " + refusal_ : d_.reached_goal ? "mission complete" : "landed without reaching the goal");
    return;
  }
  setPhase(MissionPhase::kAborted, "collision");
  d_.collided = true;
  d_.motors_off = true;
  char buf[160];
  if (in.contact_point_W.allFinite())
    std::snprintf(buf, sizeof buf, "collision at (%f, %f, %f), penetration %f m", in.contact_point_W.x(),
                  in.contact_point_W.y(), in.contact_point_W.z(), in.contact_penetration_m);
  else
    std::snprintf(buf, sizeof buf, "collision reported by the vehicle");
  finish(true, buf);
}

void Supervisor::checkEnd(const SupervisorInputs& in) {
  if (in.stop_requested) finish(true, "stop requested");
  if (t_ > p_.max_duration_s) finish(true, "mission time limit " + std::to_string(p_.max_duration_s) + " s");
  if (in.vehicle_status == Status::kInvalidInput || in.vehicle_status == Status::kSolverFailed) {
    d_.motors_off = true;
    finish(true, std::string("vehicle cannot step (") + toString(in.vehicle_status) + ")");
  }
}

// A stale, non-finite, jumping or saturated stream means the estimate cannot be trusted: the
// emergency descent. Every stream healthy again for emergency_recovery_s leaves it: brake to
// rest from the estimate, hold, and let the planner resume from there.
void Supervisor::checkWatchdogs(const SupervisorInputs& in) {
  // The streams get until their slowest timeout to deliver a first sample (LIO odometry comes
  // once per 10 Hz frame, its first one after a frame and its latency).
  const double grace_s = std::max({0.1, p_.odometry_timeout_s, p_.imu_timeout_s, p_.rotor_speed_timeout_s});
  if (d_.done || t_ <= grace_s) return;
  const StreamHealth& s = in.streams;
  const char* why = nullptr;
  if (s.odometry_nonfinite) why = "odometry non-finite";
  else if (s.odometry_jumped) why = "odometry jump";
  else if (streamStale(s.odometry_age_s, p_.odometry_timeout_s)) why = "odometry silent";
  else if (s.imu_saturated) why = "IMU saturated";
  else if (streamStale(s.imu_age_s, p_.imu_timeout_s)) why = "IMU silent";
  else if (streamStale(s.rotor_speed_age_s, p_.rotor_speed_timeout_s)) why = "rotor speed telemetry silent";
  if (d_.phase == MissionPhase::kEmergency) {
    if (why != nullptr || !in.state_valid) {
      healthy_since_ = kNaN;
      return;
    }
    if (std::isnan(healthy_since_)) healthy_since_ = t_;
    if (t_ - healthy_since_ < p_.emergency_recovery_s) return;
    healthy_since_ = kNaN;
    d_.emergency = false;
    event("streams healthy again: leaving the emergency", "watchdog");
    // The emergency's brake leaves the vehicle tilted (up to its max_tilt_rad): the stop
    // starts at the acceleration of that attitude, so the controllers taking over unwind the
    // tilt along the reference instead of answering a step of up to 20° in attitude (which,
    // with the observers and INDI just restarted, swung the vehicle into a wall). It stops on
    // the corridor's centre line: the emergency held wherever the stall had carried the vehicle,
    // up to 9 cm toward a wall of a 0.6 m section, where the hold's swings met the wall.
    brakeToRest(in, in.to_centre_W.allFinite() ? in.to_centre_W : Vec3::Zero(), Vec3::Zero(), true);
    setPhase(MissionPhase::kHold, "streams healthy again");
    // Replanning resumes from the stop point (the planner starts from the reference) in a
    // tunnel mission; a user trajectory is not resumed: the hold ends in a landing.
    d_.planning = g_.tunnel_length_m > 0.0 && !refusing_;
    plan_seen_ = in.planner.plan_count;
    return;
  }
  if (why == nullptr) return;
  event(why, "watchdog");
  setPhase(MissionPhase::kEmergency, why);
  d_.emergency = true;
  d_.planning = false;
  healthy_since_ = kNaN;
}

// Consecutive unusable MDNMPC outputs, or the INDI loop falling back to pass-through (its
// filtered signals are not usable), hand the vehicle to the fallback controller.
void Supervisor::checkController(const SupervisorInputs& in) {
  if (d_.use_fallback || d_.emergency || d_.done) return;
  if (in.mpc_status == Status::kSolverFailed || in.mpc_status == Status::kInvalidInput) ++mpc_fail_count_;
  else if (isUsable(in.mpc_status)) mpc_fail_count_ = 0;
  if (mpc_fail_count_ >= p_.mpc_fail_limit) {
    d_.use_fallback = true;
    event(std::string("MDNMPC failing (") + toString(in.mpc_status) + "): fallback controller");
  }
}

void Supervisor::checkRateLoop(const SupervisorInputs& in) {
  const bool fallback = in.indi_status == Status::kFallback;
  if (fallback && std::isnan(indi_fallback_since_)) {
    indi_fallback_since_ = t_;
    event("INDI rate loop in pass-through (filtered signals unusable)");
  } else if (!fallback && std::isfinite(indi_fallback_since_)) {
    indi_fallback_since_ = kNaN;
    event("INDI rate loop back");
  }
  if (!fallback || !flyingPhase() || t_ - indi_fallback_since_ < p_.indi_fallback_timeout_s) return;
  d_.planning = false;
  follow(holdAt(referenceNow(), t_, kHoldForever_s, g_.yaw_rad));
  setPhase(MissionPhase::kHold, "INDI rate loop in pass-through");
}

void Supervisor::adoptPlan(const SupervisorInputs& in) {
  const PlannerReport& pr = in.planner;
  if (pr.plan_count == plan_seen_ || !pr.trajectory || !d_.planning || !flyingPhase()) return;
  d_.trajectory = pr.trajectory;
  plan_seen_ = pr.plan_count;
  ++adopted_;
}

void Supervisor::landAt(const Vec3& p, const std::string& reason) {
  Vec3 down = p;
  down.z() = g_.ground_z_m + 0.5 * height_m_ + p_.land_target_above_floor_m;
  d_.planning = false;
  follow(restToRest(p, down, restToRestDuration((p - down).norm(), p_.land_speed_m_s, 1.0), t_, g_.yaw_rad));
  setPhase(MissionPhase::kLand, reason);
}

// The level-trim hover at the take-off's end point (mission.level_trim_s; the reference already
// holds there): true once it is over or when it is off.
bool Supervisor::levelTrimDone() {
  if (p_.level_trim_s <= 0.0) return true;
  if (std::isnan(level_trim_since_)) {
    level_trim_since_ = t_;
    d_.level_trim = true;
    char text[64];
    std::snprintf(text, sizeof text, "level trim: hovering %.2f s at the take-off point", p_.level_trim_s);
    event(text);
    return false;
  }
  if (!d_.level_trim) return true;
  if (t_ - level_trim_since_ < p_.level_trim_s) return false;
  d_.level_trim = false;
  return true;
}

void Supervisor::stepPhase(const SupervisorInputs& in) {
  switch (d_.phase) {
    case MissionPhase::kTakeoff:
      if (in.state_valid && t_ >= d_.trajectory->endTime() && (in.p_W - g_.start_W).norm() < p_.settle_tolerance_m) {
        if (!levelTrimDone()) break;
        setPhase(MissionPhase::kApproach, "take-off complete");
        d_.planning = true;  // keep the take-off end point as reference until the first plan
        follow(holdAt(g_.start_W, t_, kHoldForever_s, g_.yaw_rad));
      }
      break;
    case MissionPhase::kApproach:
    case MissionPhase::kTraverse:
    case MissionPhase::kExit:
      stepFlying(in);
      break;
    case MissionPhase::kHold:
      stepHold(in);
      break;
    case MissionPhase::kHover:
      if (t_ - phase_since_ >= p_.hover_time_s) landAt(g_.goal_W, "hover complete");
      break;
    case MissionPhase::kLand:
      if (t_ >= d_.trajectory->endTime() + 0.5) {
        d_.motors_off = true;
        setPhase(MissionPhase::kLanded, "touchdown");
        finish(false, refusing_ ? "refused: " + refusal_ : d_.reached_goal ? "mission complete" : "landed without reaching the goal");
      }
      break;
    case MissionPhase::kTrajectory:
      if (t_ >= d_.trajectory->endTime() + p_.hover_time_s) {
        d_.reached_goal = in.state_valid && (in.p_W - g_.goal_W).norm() < p_.goal_tolerance_m;
        finish(false, "trajectory complete");
      }
      break;
    case MissionPhase::kEmergency:
      if (t_ - phase_since_ > p_.emergency_duration_s) finish(true, "emergency descent: streams lost");
      break;
    case MissionPhase::kLanded:
    case MissionPhase::kAborted:
      break;
  }
}

void Supervisor::stepFlying(const SupervisorInputs& in) {
  const PlannerReport& pr = in.planner;
  if (pr.stop_and_hover && d_.planning) {
    follow(holdAt(referenceNow(), t_, kHoldForever_s, g_.yaw_rad));
    setPhase(MissionPhase::kHold, "planner: stop and hover");
    return;
  }
  const double s_now = in.state_valid ? in.tunnel_s_m : kNaN;
  if (d_.phase == MissionPhase::kApproach && s_now >= 0.0) setPhase(MissionPhase::kTraverse, "entered the tunnel");
  if (d_.phase == MissionPhase::kTraverse && s_now >= g_.tunnel_length_m) setPhase(MissionPhase::kExit, "left the tunnel");
  if (in.state_valid && pr.reaches_goal && t_ >= d_.trajectory->endTime() &&
      (in.p_W - g_.goal_W).norm() < p_.goal_tolerance_m) {
    d_.reached_goal = true;
    d_.planning = false;
    follow(holdAt(g_.goal_W, t_, kHoldForever_s, g_.yaw_rad));
    setPhase(MissionPhase::kHover, "goal reached");
  }
}

void Supervisor::stepHold(const SupervisorInputs& in) {
  if (refusing_) {
    // Behind a refused passage: hold, then land here or fly back along the flown path.
    if (t_ < d_.trajectory->endTime() + p_.refusal_hold_s) return;
    if (p_.no_passage_action == NoPassageAction::kReturn && !returning_) {
      returning_ = true;
      backOff(in);
      return;
    }
    landAt(referenceNow(), returning_ ? "returned to the start" : "refused passage: landing behind it");
    return;
  }
  if (!in.planner.stop_and_hover && in.planner.plan_count != plan_seen_ && d_.planning) {
    setPhase(MissionPhase::kApproach, "planner recovered");
  } else if (t_ - phase_since_ > p_.hold_timeout_s) {
    landAt(referenceNow(), "hold timeout");
  }
}

// Map distance at the estimate below collision radius + margin: brake to rest, moved toward
// the free side by the missing margin, and hold; the planner may resume from there.
void Supervisor::checkImminentCollision(const SupervisorInputs& in) {
  if (!in.state_valid || !flyingPhase() || !std::isfinite(in.map_distance_m)) return;
  const double need = radius_m_ + p_.collision_stop_margin_m;
  if (in.map_distance_m >= need) return;
  const Vec3 n = in.away_from_obstacle_W.allFinite() && in.away_from_obstacle_W.norm() > 0.5
                     ? Vec3(in.away_from_obstacle_W.normalized())
                     : Vec3::Zero();
  brakeToRest(in, (need - in.map_distance_m) * n, n);
  event(fmt("imminent collision: map distance %.3f m", in.map_distance_m) + fmt(" < %.3f m: stop", need));
  setPhase(MissionPhase::kHold, "imminent collision");
  // A new plan is taken only from the stop point on (the planner starts from the reference).
  plan_seen_ = in.planner.plan_count;
}

void Supervisor::brakeToRest(const SupervisorInputs& in, const Vec3& shift, const Vec3& away, bool from_tilt) {
  const Vec3 v = in.v_W.allFinite() ? in.v_W : Vec3::Zero();
  const Vec3 a0 = from_tilt && in.a_W.allFinite() ? in.a_W : Vec3::Zero();
  // (From a0 to rest in T the path strays at most 0.017 a0 T² from the stop's line: 6 mm at
  // 20° of tilt and 0.3 s.)
  const double T = std::max(0.3, 2.0 * v.norm() / p_.brake_decel_m_s2);
  // The vehicle coasts to rest along its reference's direction (mean speed v/2 over the brake);
  // across it the stop point is shifted, and never toward the obstacle `away` points from.
  const Vec3 v_ref = d_.trajectory->sample(t_).v;
  const Vec3 u = v_ref.allFinite() && v_ref.norm() > 0.05 ? Vec3(v_ref.normalized()) : Vec3::Zero();
  Vec3 along = 0.5 * T * v.dot(u) * u;
  along -= along.dot(away) * away;
  const Vec3 stop = in.p_W + along + shift;
  const Vec3 z = Vec3::Zero();
  follow(PolynomialTrajectory({quinticPiece(in.p_W, v, a0, stop, z, z, T)}, t_, g_.yaw_rad));
}

// No scan for lidar_timeout_s while flying: the map stops growing, so the plan may run into
// space it never saw. Brake and hold; scans again → planning resumes from the stop point.
void Supervisor::checkLidar(const SupervisorInputs& in) {
  if (!std::isfinite(in.scan_age_s)) return;  // no LiDAR (yet)
  const bool silent = in.scan_age_s > p_.lidar_timeout_s;
  if (silent && !lidar_hold_ && flyingPhase() && in.state_valid) {
    lidar_hold_ = true;
    event(fmt("LiDAR silent for %.2f s", in.scan_age_s), "watchdog");
    brakeToRest(in, Vec3::Zero(), Vec3::Zero());
    d_.planning = false;
    setPhase(MissionPhase::kHold, "LiDAR silent");
  } else if (!silent && lidar_hold_) {
    lidar_hold_ = false;
    event("LiDAR back", "watchdog");
    if (d_.phase == MissionPhase::kHold && !refusing_) {
      d_.planning = true;
      plan_seen_ = in.planner.plan_count;
    }
  }
}

// A crumb is the reference where the vehicle was (the planner certified it against the map),
// not the estimate: a path flown back along the estimates repeats the tracking error of the
// way in and adds that of the way back, which in a narrow section is what touches the wall.
// The estimate is kept where the reference is far from it (it is not where the vehicle was).
void Supervisor::recordCrumb(const SupervisorInputs& in) {
  if (!in.state_valid || !flyingPhase() || returning_) return;
  const Vec3 ref = referenceNow();
  const Vec3 at = ref.allFinite() && (ref - in.p_W).norm() <= kCrumbFromReference_m ? ref : in.p_W;
  if (!crumbs_.empty() && (at - crumbs_.back().p_W).norm() < p_.crumb_spacing_m) return;
  Crumb c;
  c.p_W = at;
  c.clearance_m = in.map_distance_m - radius_m_;
  c.disturbance = in.disturbance;
  crumbs_.push(c);
}

// Flies back along the crumbs: to the best hold point within no_passage_backoff_m (good
// clearance, then the lowest disturbance), or (returning) all the way to the start. Straight
// segments replace runs of crumbs that stay within 3 cm of them.
void Supervisor::backOff(const SupervisorInputs& in) {
  const int n = static_cast<int>(crumbs_.size());
  int target = -1;
  if (returning_) {
    target = 0;
  } else {
    double back = 0.0, best = kNaN;
    Vec3 prev = referenceNow();
    for (int i = n - 1; i >= 0 && back <= p_.no_passage_backoff_m; --i) {
      const Crumb& c = crumbs_[static_cast<std::size_t>(i)];
      back += (c.p_W - prev).norm();
      prev = c.p_W;
      const bool good = c.clearance_m >= p_.hold_clearance_m;
      const double score = (good ? 0.0 : 1e3 - c.clearance_m) + (std::isfinite(c.disturbance) ? c.disturbance : 0.0);
      if (!(score >= best)) {
        best = score;
        target = i;
      }
    }
  }
  std::vector<TrajectoryPiece> pieces;
  const Vec3 z = Vec3::Zero();
  Vec3 from = referenceNow();
  int i = n - 1;
  while (target >= 0 && i >= target) {
    // The farthest crumb (toward the target) whose chord keeps every crumb in between near it.
    int j = i;
    for (int k = i - 1; k >= target; --k) {
      const Vec3 a = from, b = crumbs_[static_cast<std::size_t>(k)].p_W;
      bool straight = true;
      for (int m = i; m > k && straight; --m) {
        const Vec3 q = crumbs_[static_cast<std::size_t>(m)].p_W;
        const double L2 = (b - a).squaredNorm();
        const double u = L2 > 0.0 ? std::clamp((q - a).dot(b - a) / L2, 0.0, 1.0) : 0.0;
        straight = (a + u * (b - a) - q).norm() <= 0.03;
      }
      if (!straight) break;
      j = k;
    }
    const Vec3 to = crumbs_[static_cast<std::size_t>(j)].p_W;
    if ((to - from).norm() > 1e-3)
      pieces.push_back(quinticPiece(from, z, z, to, z, z, restToRestDuration((to - from).norm(), p_.back_off_speed_m_s, 0.3)));
    from = to;
    i = j - 1;
  }
  if (returning_ && (g_.start_W - from).norm() > 1e-3)
    pieces.push_back(quinticPiece(from, z, z, g_.start_W, z, z,
                                  restToRestDuration((g_.start_W - from).norm(), p_.back_off_speed_m_s, 0.3)));
  if (pieces.empty()) pieces.push_back(quinticPiece(from, z, z, from, z, z, 0.3));
  d_.planning = false;
  follow(PolynomialTrajectory(std::move(pieces), t_, g_.yaw_rad));
  setPhase(MissionPhase::kHold, returning_ ? "returning along the flown path" : "no passage: backing off");
}

// The planner finding no traversable path for no_passage_timeout_s refuses the passage.
void Supervisor::checkNoPassage(const SupervisorInputs& in) {
  if (refusing_ || !(flyingPhase() || d_.phase == MissionPhase::kHold) || !d_.planning) return;
  if (!in.planner.no_path) {
    no_path_since_ = kNaN;
    return;
  }
  if (std::isnan(no_path_since_)) no_path_since_ = t_;
  if (t_ - no_path_since_ < p_.no_passage_timeout_s) return;
  char buf[160];
  std::snprintf(buf, sizeof buf, "no passage: free width %.3f m, needs %.3f m", in.planner.passage_width_m,
                in.planner.needed_width_m);
  refusal_ = buf;
  refusing_ = true;
  d_.refused = true;
  event(refusal_);
  backOff(in);
}

void Supervisor::checkGeofence(const SupervisorInputs& in) {
  if (!in.state_valid || !flyingPhase() || !(in.geofence_slack_m < -p_.geofence_margin_m)) return;
  d_.planning = false;
  follow(holdAt(in.p_W, t_, kHoldForever_s, g_.yaw_rad));
  setPhase(MissionPhase::kHold, "geofence breach");
}

}  // namespace dapcf
