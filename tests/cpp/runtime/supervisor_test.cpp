// The supervisor's rules, scripted one input at a time (each test drives one transition or
// fault and checks the decision and its event).
#include "dapcf/runtime/supervisor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

constexpr double kRadius = 0.195, kHeight = 0.12;

MissionGeometry straightTunnel() {
  MissionGeometry g;  // 3.6 m along +x, floor at z = 0, axis at 0.3 m
  g.ground_start_W = Vec3(-0.6, 0.0, 0.15);
  g.start_W = Vec3(-0.6, 0.0, 0.3);
  g.goal_W = Vec3(4.2, 0.0, 0.3);
  g.yaw_rad = 0.0;
  g.ground_z_m = 0.0;
  g.tunnel_length_m = 3.6;
  return g;
}

std::shared_ptr<const PolynomialTrajectory> line(const Vec3& a, const Vec3& b, double t0, double T) {
  return std::make_shared<PolynomialTrajectory>(restToRest(a, b, T, t0, 0.0));
}

class SupervisorTest : public ::testing::Test {
 protected:
  explicit SupervisorTest(const MissionParams& params = MissionParams{})
      : p(params), g(straightTunnel()), sup(p, g, kRadius, kHeight) {}

  void SetUp() override { sup.reset(line(g.ground_start_W, g.start_W, 0.0, 1.0), MissionPhase::kTakeoff); }

  // A healthy vehicle at p, centred in a 0.6 m tunnel.
  SupervisorInputs at(double t, const Vec3& p) const {
    SupervisorInputs in;
    in.t_s = t;
    in.state_valid = true;
    in.p_W = p;
    in.v_W = Vec3::Zero();
    in.a_W = Vec3::Zero();  // level
    in.streams.odometry_age_s = in.streams.imu_age_s = in.streams.rotor_speed_age_s = 0.005;
    in.mpc_status = Status::kOk;
    in.indi_status = Status::kOk;
    in.planner = planner;
    in.tunnel_s_m = p.x();
    in.map_distance_m = 0.3;
    in.away_from_obstacle_W = Vec3(0, 1, 0);
    in.geofence_slack_m = 0.4;
    in.disturbance = 1.0;
    return in;
  }
  const SupervisorDecision& step(const SupervisorInputs& in) { return sup.update(in); }

  // Through the take-off into the approach, planning.
  void toApproach() {
    step(at(0.5, Vec3(-0.6, 0, 0.22)));
    ASSERT_EQ(step(at(1.02, g.start_W)).phase, MissionPhase::kApproach);
  }
  // A planner trajectory along the axis, adopted.
  void plan(double t0, const Vec3& a, const Vec3& b, double T, bool reaches_goal = false) {
    planner.trajectory = line(a, b, t0, T);
    ++planner.plan_count;
    planner.reaches_goal = reaches_goal;
  }
  std::vector<std::string> events() {
    std::vector<std::string> out;
    SupervisorEvent e;
    while (sup.popEvent(&e)) out.emplace_back(e.text.data());
    return out;
  }
  bool hasEvent(const std::string& part) {
    for (const std::string& e : events())
      if (e.find(part) != std::string::npos) return true;
    return false;
  }

  MissionParams p;
  MissionGeometry g;
  Supervisor sup;
  PlannerReport planner;
};

TEST_F(SupervisorTest, TakeoffEndsWhenSettledAtTheStart) {
  EXPECT_EQ(step(at(0.5, Vec3(-0.6, 0, 0.22))).phase, MissionPhase::kTakeoff);
  EXPECT_EQ(step(at(1.02, Vec3(-0.6, 0, 0.2))).phase, MissionPhase::kTakeoff);  // 10 cm low: not settled
  const SupervisorDecision& d = step(at(1.03, g.start_W));
  EXPECT_EQ(d.phase, MissionPhase::kApproach);
  EXPECT_TRUE(d.planning);
  EXPECT_TRUE(d.changed);
  EXPECT_LT((d.trajectory->sample(5.0).p - g.start_W).norm(), 1e-12);  // holds the start until a plan
  EXPECT_TRUE(hasEvent("takeoff -> approach"));
}

// With a level trim the settled vehicle hovers at the start for level_trim_s with the trim flag
// up (the observer averages then), and only then approaches; the flag comes down with it.
class LevelTrimTest : public SupervisorTest {
 protected:
  LevelTrimTest() : SupervisorTest(withTrim()) {}
  static MissionParams withTrim() {
    MissionParams m;
    m.level_trim_s = 1.0;
    return m;
  }
};

TEST_F(LevelTrimTest, TheTakeoffHoversForTheTrimThenApproaches) {
  EXPECT_FALSE(step(at(0.5, Vec3(-0.6, 0, 0.22))).level_trim);  // still climbing
  const SupervisorDecision& d0 = step(at(1.02, g.start_W));
  EXPECT_EQ(d0.phase, MissionPhase::kTakeoff);
  EXPECT_TRUE(d0.level_trim);
  EXPECT_TRUE(d0.changed);
  EXPECT_FALSE(d0.planning);
  EXPECT_TRUE(step(at(1.9, g.start_W)).level_trim);
  EXPECT_EQ(sup.decision().phase, MissionPhase::kTakeoff);
  const SupervisorDecision& d1 = step(at(2.03, g.start_W));
  EXPECT_EQ(d1.phase, MissionPhase::kApproach);
  EXPECT_FALSE(d1.level_trim);
  EXPECT_TRUE(d1.planning);
}

TEST_F(LevelTrimTest, AnEmergencyDuringTheTrimEndsTheTrim) {
  ASSERT_TRUE(step(at(1.02, g.start_W)).level_trim);
  SupervisorInputs in = at(1.5, g.start_W);
  in.streams.imu_age_s = p.imu_timeout_s + 0.01;
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kEmergency);
  EXPECT_FALSE(d.level_trim);
  EXPECT_TRUE(d.changed);
}

TEST_F(SupervisorTest, PlansAreAdoptedOnlyWhilePlanning) {
  plan(0.5, g.start_W, Vec3(1, 0, 0.3), 2.0);
  const SupervisorDecision& d0 = step(at(0.5, Vec3(-0.6, 0, 0.22)));
  EXPECT_NE(d0.trajectory, planner.trajectory);  // take-off: not planning
  toApproach();
  plan(1.1, g.start_W, Vec3(1, 0, 0.3), 2.0);
  EXPECT_EQ(step(at(1.1, g.start_W)).trajectory, planner.trajectory);
  EXPECT_EQ(sup.adoptedPlans(), 1);
  EXPECT_FALSE(step(at(1.11, g.start_W)).changed);  // the same plan again: nothing new
}

TEST_F(SupervisorTest, TunnelProgressMovesTraverseAndExit) {
  toApproach();
  EXPECT_EQ(step(at(2.0, Vec3(-0.1, 0, 0.3))).phase, MissionPhase::kApproach);
  EXPECT_EQ(step(at(2.1, Vec3(0.01, 0, 0.3))).phase, MissionPhase::kTraverse);
  EXPECT_EQ(step(at(5.0, Vec3(3.61, 0, 0.3))).phase, MissionPhase::kExit);
}

TEST_F(SupervisorTest, GoalHoverLandTouchdownCompletesTheMission) {
  toApproach();
  plan(1.1, g.start_W, g.goal_W, 6.0, true);
  step(at(1.1, g.start_W));
  EXPECT_NE(step(at(7.0, g.goal_W)).phase, MissionPhase::kHover);  // before the plan's end
  const SupervisorDecision& hover = step(at(7.2, g.goal_W + Vec3(0.05, 0, 0)));
  EXPECT_EQ(hover.phase, MissionPhase::kHover);
  EXPECT_TRUE(hover.reached_goal);
  EXPECT_FALSE(hover.planning);
  EXPECT_EQ(step(at(7.2 + p.hover_time_s + 0.01, g.goal_W)).phase, MissionPhase::kLand);
  SupervisorInputs touch = at(9.5, Vec3(4.2, 0, 0.09));
  touch.collided = true;
  touch.contact_normal_W = Vec3(0, 0, 1);
  touch.contact_speed_m_s = 0.2;
  const SupervisorDecision& d = step(touch);
  EXPECT_EQ(d.phase, MissionPhase::kLanded);
  EXPECT_TRUE(d.done);
  EXPECT_FALSE(d.aborted);
  EXPECT_FALSE(d.collided);
  EXPECT_TRUE(d.motors_off);
  EXPECT_EQ(d.reason, "mission complete");
}

TEST_F(SupervisorTest, ContactWhileFlyingAbortsWithMotorsOff) {
  toApproach();
  SupervisorInputs in = at(2.0, Vec3(0.5, 0.1, 0.3));
  in.collided = true;
  in.contact_normal_W = Vec3(0, -1, 0);
  in.contact_point_W = Vec3(0.5, 0.3, 0.3);
  in.contact_penetration_m = 0.004;
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kAborted);
  EXPECT_TRUE(d.done && d.aborted && d.collided && d.motors_off);
  EXPECT_NE(d.reason.find("collision"), std::string::npos);
}

TEST_F(SupervisorTest, FastFloorContactWhileLandingIsACollision) {
  toApproach();
  plan(1.1, g.start_W, g.goal_W, 6.0, true);
  step(at(1.1, g.start_W));
  step(at(7.2, g.goal_W));
  step(at(7.2 + p.hover_time_s + 0.01, g.goal_W));
  SupervisorInputs touch = at(9.0, Vec3(4.2, 0, 0.09));
  touch.collided = true;
  touch.contact_normal_W = Vec3(0, 0, 1);
  touch.contact_speed_m_s = p.touchdown_speed_m_s + 0.1;
  EXPECT_TRUE(step(touch).collided);
}

TEST_F(SupervisorTest, TimeLimitAndStopRequestEndTheFlight) {
  toApproach();
  EXPECT_FALSE(step(at(p.max_duration_s - 0.1, g.start_W)).done);
  const SupervisorDecision& d = step(at(p.max_duration_s + 0.01, g.start_W));
  EXPECT_TRUE(d.done && d.aborted);
  EXPECT_NE(d.reason.find("time limit"), std::string::npos);
  SetUp();
  SupervisorInputs in = at(0.2, g.ground_start_W);
  in.stop_requested = true;
  EXPECT_EQ(step(in).reason, "stop requested");
}

TEST_F(SupervisorTest, AVehicleThatCannotStepEndsTheFlight) {
  toApproach();
  SupervisorInputs in = at(2.0, g.start_W);
  in.vehicle_status = Status::kInvalidInput;
  const SupervisorDecision& d = step(in);
  EXPECT_TRUE(d.done && d.aborted && d.motors_off);
  EXPECT_NE(d.reason.find("vehicle cannot step"), std::string::npos);
}

TEST_F(SupervisorTest, EachStaleStreamStartsTheEmergencyDescent) {
  for (int stream = 0; stream < 4; ++stream) {
    SetUp();
    toApproach();
    SupervisorInputs in = at(2.0, g.start_W);
    if (stream == 0) in.streams.odometry_age_s = p.odometry_timeout_s + 0.01;
    if (stream == 1) in.streams.imu_age_s = p.imu_timeout_s + 0.01;
    if (stream == 2) in.streams.rotor_speed_age_s = kNaN;  // never arrived
    if (stream == 3) in.streams.odometry_nonfinite = true;
    const SupervisorDecision& d = step(in);
    EXPECT_EQ(d.phase, MissionPhase::kEmergency) << stream;
    EXPECT_TRUE(d.emergency) << stream;
    EXPECT_FALSE(d.planning) << stream;
    bool watchdog = false;
    SupervisorEvent e;
    while (sup.popEvent(&e)) watchdog |= std::string(e.source.data()) == "watchdog";
    EXPECT_TRUE(watchdog) << stream;
  }
  SupervisorInputs stale = at(2.0 + p.emergency_duration_s + 0.01, g.start_W);
  stale.streams.odometry_nonfinite = true;
  const SupervisorDecision& end = step(stale);
  EXPECT_TRUE(end.done && end.aborted);
}

TEST_F(SupervisorTest, HealthyStreamsLeaveTheEmergencyWithABrakeAndReplanning) {
  toApproach();
  plan(1.1, g.start_W, Vec3(1.0, 0, 0.3), 3.0);
  step(at(1.1, g.start_W));
  SupervisorInputs lost = at(2.0, Vec3(0.3, 0.0, 0.3));
  lost.streams.odometry_age_s = p.odometry_timeout_s + 0.01;
  ASSERT_EQ(step(lost).phase, MissionPhase::kEmergency);
  // Still unhealthy: stays; one healthy sample is not enough.
  lost.t_s = 2.1;
  EXPECT_EQ(step(lost).phase, MissionPhase::kEmergency);
  SupervisorInputs back = at(2.2, Vec3(0.35, 0.0, 0.3));
  back.v_W = Vec3(0.5, 0.0, 0.0);
  EXPECT_EQ(step(back).phase, MissionPhase::kEmergency);
  back.t_s = 2.2 + p.emergency_recovery_s + 0.01;
  const SupervisorDecision& d = step(back);
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_FALSE(d.emergency);
  EXPECT_TRUE(d.planning);
  // The brake starts at the estimate with its velocity and ends at rest ahead of it.
  const FlatOutput a = d.trajectory->sample(back.t_s);
  EXPECT_NEAR((a.p - back.p_W).norm(), 0.0, 1e-9);
  EXPECT_NEAR((a.v - back.v_W).norm(), 0.0, 1e-9);
  const FlatOutput e = d.trajectory->sample(d.trajectory->endTime());
  EXPECT_GT(e.p.x(), back.p_W.x());
  EXPECT_LT(e.v.norm(), 1e-9);
  EXPECT_TRUE(hasEvent("leaving the emergency"));
  // A plan made after the stop resumes the flight.
  plan(back.t_s + 0.1, e.p, Vec3(1.5, 0, 0.3), 2.0);
  EXPECT_EQ(step(at(back.t_s + 0.1, e.p)).phase, MissionPhase::kApproach);
}

// The emergency's brake leaves the vehicle tilted and off the centre line: the stop it hands
// over starts at the acceleration of that attitude (no step in attitude for the controllers
// taking over) and ends at rest on the corridor's centre line.
TEST_F(SupervisorTest, LeavingTheEmergencyTheStopStartsFromTheTiltAndEndsOnTheCentreLine) {
  toApproach();
  plan(1.1, g.start_W, Vec3(1.0, 0, 0.3), 3.0);
  step(at(1.1, g.start_W));
  SupervisorInputs lost = at(2.0, Vec3(0.3, 0.0, 0.3));
  lost.streams.imu_age_s = p.imu_timeout_s + 0.01;
  ASSERT_EQ(step(lost).phase, MissionPhase::kEmergency);
  SupervisorInputs back = at(2.1, Vec3(0.32, -0.05, 0.28));
  back.v_W = Vec3(-0.1, 0.05, -0.1);
  // Rolled −19°: the body z axis leans toward +y.
  const Vec4 q = quatFromRotationVector(Vec3(-0.33, 0.0, 0.0));
  back.a_W = tiltAcceleration(q, 9.81);
  back.to_centre_W = Vec3(0.0, 0.05, 0.0);  // 5 cm right of the centre line
  ASSERT_NEAR(back.a_W.y(), 9.81 * std::tan(0.33), 1e-9);
  ASSERT_NEAR(back.a_W.x(), 0.0, 1e-12);
  step(back);
  back.t_s = 2.1 + p.emergency_recovery_s + 0.01;
  const SupervisorDecision& d = step(back);
  ASSERT_EQ(d.phase, MissionPhase::kHold);
  const FlatOutput s = d.trajectory->sample(back.t_s);
  EXPECT_NEAR((s.p - back.p_W).norm(), 0.0, 1e-9);
  EXPECT_NEAR((s.v - back.v_W).norm(), 0.0, 1e-9);
  EXPECT_NEAR((s.a - back.a_W).norm(), 0.0, 1e-9);
  const FlatOutput e = d.trajectory->sample(d.trajectory->endTime());
  EXPECT_LT(e.v.norm() + e.a.norm(), 1e-9);
  EXPECT_NEAR(e.p.y(), 0.0, 1e-9);  // at rest on the centre line
  // The imminent-collision stop (not after a tilted brake) still starts without acceleration.
  EXPECT_TRUE(tiltAcceleration(Vec4(1, 0, 0, 0), 9.81).isZero(1e-15));
  EXPECT_FALSE(tiltAcceleration(nanVec4(), 9.81).allFinite());
}

TEST_F(SupervisorTest, AJumpingOdometryOrASaturatedImuStartsTheEmergency) {
  for (int fault = 0; fault < 2; ++fault) {
    SetUp();
    toApproach();
    SupervisorInputs in = at(2.0, g.start_W);
    if (fault == 0) in.streams.odometry_jumped = true;
    else in.streams.imu_saturated = true;
    EXPECT_EQ(step(in).phase, MissionPhase::kEmergency) << fault;
    EXPECT_TRUE(hasEvent(fault == 0 ? "odometry jump" : "IMU saturated")) << fault;
  }
}

TEST_F(SupervisorTest, FloorContactInTheEmergencyAtTouchdownSpeedIsASafeStop) {
  toApproach();
  SupervisorInputs in = at(2.0, g.start_W);
  in.streams.odometry_nonfinite = true;
  ASSERT_EQ(step(in).phase, MissionPhase::kEmergency);
  in.t_s = 3.0;
  in.collided = true;
  in.contact_normal_W = Vec3(0, 0, 1);
  in.contact_speed_m_s = 0.2;
  const SupervisorDecision& d = step(in);
  EXPECT_TRUE(d.done && d.motors_off);
  EXPECT_FALSE(d.collided);
  EXPECT_EQ(d.phase, MissionPhase::kLanded);
  EXPECT_EQ(d.reason, "emergency descent: landed");
}

TEST_F(SupervisorTest, ASilentLidarHoldsAndItsReturnResumesPlanning) {
  toApproach();
  plan(1.1, g.start_W, Vec3(1.0, 0, 0.3), 3.0);
  SupervisorInputs in = at(1.1, g.start_W);
  in.scan_age_s = 0.05;
  step(in);
  in = at(1.5, Vec3(0.2, 0, 0.3));
  in.scan_age_s = p.lidar_timeout_s + 0.01;
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_FALSE(d.planning);
  EXPECT_TRUE(hasEvent("LiDAR silent"));
  in = at(2.0, Vec3(0.25, 0, 0.3));
  in.scan_age_s = 0.02;
  EXPECT_TRUE(step(in).planning);
  plan(2.1, Vec3(0.25, 0, 0.3), Vec3(1.5, 0, 0.3), 2.0);
  in.t_s = 2.1;
  in.planner = planner;
  EXPECT_EQ(step(in).phase, MissionPhase::kApproach);
}

TEST_F(SupervisorTest, WatchdogsWaitForTheStreamsToStart) {
  SupervisorInputs in = at(0.05, g.ground_start_W);
  in.streams.odometry_age_s = kNaN;
  EXPECT_EQ(step(in).phase, MissionPhase::kTakeoff);
}

TEST_F(SupervisorTest, ConsecutiveSolverFailuresSwitchToTheFallbackController) {
  toApproach();
  for (int i = 0; i < p.mpc_fail_limit - 1; ++i) {
    SupervisorInputs in = at(2.0 + 0.01 * i, g.start_W);
    in.mpc_status = Status::kSolverFailed;
    EXPECT_FALSE(step(in).use_fallback);
  }
  EXPECT_FALSE(step(at(2.1, g.start_W)).use_fallback);  // a good solve resets the count
  for (int i = 0; i < p.mpc_fail_limit; ++i) {
    SupervisorInputs in = at(2.2 + 0.01 * i, g.start_W);
    in.mpc_status = Status::kInvalidInput;
    step(in);
  }
  EXPECT_TRUE(sup.decision().use_fallback);
  EXPECT_TRUE(hasEvent("fallback controller"));
}

TEST_F(SupervisorTest, AnIndiLoopStuckInPassThroughStopsTheFlightProgressing) {
  toApproach();
  SupervisorInputs in = at(2.0, g.start_W);
  in.indi_status = Status::kFallback;
  EXPECT_EQ(step(in).phase, MissionPhase::kApproach);
  EXPECT_TRUE(hasEvent("pass-through"));
  in.t_s = 2.0 + p.indi_fallback_timeout_s + 0.01;
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_FALSE(d.planning);
  in.t_s += p.hold_timeout_s + 0.1;
  EXPECT_EQ(step(in).phase, MissionPhase::kLand);
}

TEST_F(SupervisorTest, PlannerStopAndHoverHoldsThenRecoversOrLands) {
  toApproach();
  plan(1.1, g.start_W, Vec3(1, 0, 0.3), 2.0);
  step(at(1.1, g.start_W));
  planner.stop_and_hover = true;
  const SupervisorDecision& d = step(at(1.5, Vec3(-0.3, 0, 0.3)));
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  const Vec3 held = d.trajectory->sample(1.5).p;
  EXPECT_LT((d.trajectory->sample(3.0).p - held).norm(), 1e-12);  // holds where the reference was
  planner.stop_and_hover = false;
  plan(1.7, held, Vec3(1, 0, 0.3), 2.0);
  EXPECT_EQ(step(at(1.7, held)).phase, MissionPhase::kApproach);
  // Again, and no recovery: land after the hold timeout.
  planner.stop_and_hover = true;
  step(at(2.0, held));
  EXPECT_EQ(step(at(2.0 + p.hold_timeout_s + 0.01, held)).phase, MissionPhase::kLand);
}

TEST_F(SupervisorTest, GeofenceBreachHolds) {
  toApproach();
  SupervisorInputs in = at(2.0, Vec3(0.0, 0.0, 0.3));
  in.geofence_slack_m = -p.geofence_margin_m + 0.01;
  EXPECT_EQ(step(in).phase, MissionPhase::kTraverse);
  in.geofence_slack_m = -p.geofence_margin_m - 0.01;
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_FALSE(d.planning);
}

// Map distance at the vehicle below collision radius + margin: brake to rest on the free side.
TEST_F(SupervisorTest, ImminentCollisionBrakesToRestOnTheFreeSide) {
  toApproach();
  plan(1.1, g.start_W, Vec3(3.0, 0, 0.3), 4.0);  // flying along +x
  step(at(1.1, g.start_W));
  SupervisorInputs in = at(2.0, Vec3(0.5, -0.08, 0.3));
  in.v_W = Vec3(0.8, -0.1, 0.0);
  in.map_distance_m = kRadius + p.collision_stop_margin_m + 0.005;
  EXPECT_EQ(step(in).phase, MissionPhase::kTraverse);  // margin still held
  in.t_s = 2.01;
  in.map_distance_m = kRadius + p.collision_stop_margin_m - 0.015;  // 1.5 cm short of the margin
  in.away_from_obstacle_W = Vec3(0, 1, 0);  // the wall is at −y
  const SupervisorDecision& d = step(in);
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_TRUE(hasEvent("imminent collision"));
  const FlatOutput f0 = d.trajectory->sample(2.01);
  EXPECT_LT((f0.p - in.p_W).norm(), 1e-9);   // starts where the vehicle is ...
  EXPECT_LT((f0.v - in.v_W).norm(), 1e-9);   // ... at its speed: no jump
  const FlatOutput f1 = d.trajectory->sample(d.trajectory->endTime());
  EXPECT_LT(f1.v.norm(), 1e-9);              // ends at rest
  EXPECT_GT(f1.p.y(), in.p_W.y() + 0.014);    // moved away from the wall by the missing margin
  EXPECT_GT(f1.p.x(), in.p_W.x());           // braked along its motion, did not reverse
  // Plans older than the stop are not taken; a new one resumes the flight.
  EXPECT_EQ(step(at(2.5, f1.p)).phase, MissionPhase::kHold);
  plan(3.0, f1.p, Vec3(2, 0, 0.3), 2.0);
  EXPECT_EQ(step(at(3.0, f1.p)).phase, MissionPhase::kApproach);  // resumed (tunnel progress next)
}

TEST_F(SupervisorTest, ImminentCollisionRuleIgnoresTakeoff) {
  SupervisorInputs in = at(0.5, Vec3(-0.6, 0, 0.2));
  in.map_distance_m = 0.0;  // the floor, below the take-off
  EXPECT_EQ(step(in).phase, MissionPhase::kTakeoff);
}

// No traversable path for no_passage_timeout_s: back off to the best crumb, report, land.
class NoPassageTest : public SupervisorTest {
 protected:
  // Flies along the axis to x = 1.2 m; the disturbance is lowest around x = 0.6 m and the
  // clearance good everywhere except in the last 0.2 m.
  void flyToNarrowing() {
    toApproach();
    plan(1.1, g.start_W, Vec3(1.2, 0, 0.3), 4.0);
    double t = 1.1;
    for (double x = -0.6; x <= 1.2 + 1e-9; x += 0.05, t += 0.1) {
      SupervisorInputs in = at(t, Vec3(x, 0, 0.3));
      in.map_distance_m = x > 1.0 ? kRadius + p.collision_stop_margin_m + 0.01 : kRadius + 0.1;
      in.disturbance = 1.0 + std::abs(x - 0.6);
      step(in);
    }
    t_ = t;
    events();
  }
  SupervisorInputs blocked(double t) {
    planner.no_path = true;
    planner.passage_width_m = 0.42;
    planner.needed_width_m = 0.41 + 0.02;
    SupervisorInputs in = at(t, Vec3(1.2, 0, 0.3));
    in.map_distance_m = kRadius + p.collision_stop_margin_m + 0.01;
    in.disturbance = 1.6;
    return in;
  }
  double t_ = 0.0;
};

TEST_F(NoPassageTest, RefusesAfterTheTimeoutAndBacksOffToTheCalmestClearCrumb) {
  flyToNarrowing();
  EXPECT_EQ(step(blocked(t_)).phase, MissionPhase::kTraverse);
  EXPECT_EQ(step(blocked(t_ + p.no_passage_timeout_s - 0.05)).phase, MissionPhase::kTraverse);
  const SupervisorDecision& d = step(blocked(t_ + p.no_passage_timeout_s + 0.01));
  EXPECT_EQ(d.phase, MissionPhase::kHold);
  EXPECT_TRUE(d.refused);
  EXPECT_FALSE(d.planning);  // never creeps forward into the rejected gap
  bool reported = false;
  for (const std::string& e : events()) reported |= e.find("free width 0.420 m, needs 0.430 m") != std::string::npos;
  EXPECT_TRUE(reported);
  const Vec3 hold = d.trajectory->sample(d.trajectory->endTime()).p;
  EXPECT_NEAR(hold.x(), 0.6, 0.051);  // the lowest disturbance within the back-off distance
  // Backing off never moves toward the narrowing.
  for (double t = d.trajectory->startTime(); t <= d.trajectory->endTime(); t += 0.05)
    EXPECT_LE(d.trajectory->sample(t).p.x(), 1.2 + 1e-9);
}

TEST_F(NoPassageTest, APathFoundInTimeCancelsTheRefusal) {
  flyToNarrowing();
  step(blocked(t_));
  planner.no_path = false;
  SupervisorInputs ok = at(t_ + 0.5 * p.no_passage_timeout_s, Vec3(1.2, 0, 0.3));
  step(ok);
  EXPECT_FALSE(step(blocked(t_ + p.no_passage_timeout_s + 0.01)).refused);
}

TEST_F(NoPassageTest, LandsBehindThePassageWithTheRefusalAsReason) {
  flyToNarrowing();
  step(blocked(t_));
  const SupervisorDecision& d = step(blocked(t_ + p.no_passage_timeout_s + 0.01));
  const double t_hold = d.trajectory->endTime() + p.refusal_hold_s + 0.01;
  const Vec3 hold = d.trajectory->sample(d.trajectory->endTime()).p;
  const SupervisorDecision& land = step(blocked(t_hold));
  EXPECT_EQ(land.phase, MissionPhase::kLand);
  const Vec3 down = land.trajectory->sample(land.trajectory->endTime()).p;
  EXPECT_NEAR(down.x(), hold.x(), 1e-9);
  EXPECT_NEAR(down.z(), g.ground_z_m + 0.5 * kHeight + p.land_target_above_floor_m, 1e-9);
  const SupervisorDecision& end = step(blocked(land.trajectory->endTime() + 0.6));
  EXPECT_TRUE(end.done);
  EXPECT_TRUE(end.refused);
  EXPECT_FALSE(end.collided);
  EXPECT_NE(end.reason.find("refused: no passage"), std::string::npos);
}

TEST_F(NoPassageTest, ReturnFliesBackAlongTheFlownPathToTheStart) {
  p.no_passage_action = NoPassageAction::kReturn;
  sup = Supervisor(p, g, kRadius, kHeight);
  SetUp();
  flyToNarrowing();
  step(blocked(t_));
  const SupervisorDecision& d = step(blocked(t_ + p.no_passage_timeout_s + 0.01));
  const SupervisorDecision& back = step(blocked(d.trajectory->endTime() + p.refusal_hold_s + 0.01));
  EXPECT_EQ(back.phase, MissionPhase::kHold);
  EXPECT_LT((back.trajectory->sample(back.trajectory->endTime()).p - g.start_W).norm(), 1e-9);
  // Along the flown path: on the axis all the way.
  for (double t = back.trajectory->startTime(); t <= back.trajectory->endTime(); t += 0.1)
    EXPECT_LT(std::abs(back.trajectory->sample(t).p.y()), 0.031);
  const SupervisorDecision& land = step(blocked(back.trajectory->endTime() + p.refusal_hold_s + 0.01));
  EXPECT_EQ(land.phase, MissionPhase::kLand);
}

// The way back follows where the reference was, not the estimates of a vehicle that strayed
// 6 cm to one side on the way in (flying those back repeats the error and adds the next one).
TEST_F(NoPassageTest, BacksOffAlongTheReferenceNotTheStrayedEstimates) {
  toApproach();
  plan(1.1, g.start_W, Vec3(1.2, 0, 0.3), 4.0);
  double t = 1.1;
  for (; t <= 5.1 + 1e-9; t += 0.1) {
    SupervisorInputs in = at(t, planner.trajectory->sample(t).p + Vec3(0, 0.06, 0));
    in.disturbance = 1.0 + std::abs(in.p_W.x() - 0.6);
    step(in);
  }
  step(blocked(t));
  const SupervisorDecision& d = step(blocked(t + p.no_passage_timeout_s + 0.01));
  ASSERT_TRUE(d.refused);
  const Vec3 hold = d.trajectory->sample(d.trajectory->endTime()).p;
  EXPECT_LT(hold.x(), 1.0);  // it did back off
  for (double u = d.trajectory->startTime(); u <= d.trajectory->endTime(); u += 0.05)
    EXPECT_LT(std::abs(d.trajectory->sample(u).p.y()), 0.031) << "at t = " << u;
}

TEST(SupervisorParams, BadNoPassageParametersNameTheField) {
  MissionParams p;
  p.no_passage_timeout_s = 0.0;
  try {
    Supervisor s(p, straightTunnel(), kRadius, kHeight);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "no_passage_timeout_s");
  }
}

}  // namespace
}  // namespace dapcf
