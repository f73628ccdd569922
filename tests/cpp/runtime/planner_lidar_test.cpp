// From the map alone (simulated LiDAR → OctoMap → distance field) the planner finds a certified
// trajectory through each paper tunnel that stays near the centre line. Links the
// runtime target because it needs the simulator's world and LiDAR and the planning layer.
#include <gtest/gtest.h>

#include <memory>

#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/runtime/mission.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

TunnelSpec paperTunnel(const std::string& name) {
  TunnelSpec s;
  s.name = name;
  if (name == "sloped") {
    s.profile = {ProfilePoint{0.0, 0.6, 0.6}, ProfilePoint{1.8, 0.6, 1.2}, ProfilePoint{3.6, 0.6, 0.6}};
  } else if (name == "curved") {
    TunnelPiece arc;
    arc.kind = PieceKind::kArc;
    arc.radius_m = 2.0;
    arc.angle_deg = 103.13;
    s.pieces = {arc};
  }
  return s;
}

Vec3 along(const World& w, double s) {
  const double L = w.tunnelLength();
  if (s < 0) return w.entryPoint() + s * w.centerlineTangent(0.0);
  if (s > L) return w.exitPoint() + (s - L) * w.centerlineTangent(L);
  return w.centerlinePoint(s);
}

class PlannerFromLidar : public ::testing::TestWithParam<std::string> {};

TEST_P(PlannerFromLidar, CertifiedTrajectoryNearTheCentreLine) {
  auto world = std::make_shared<World>(paperTunnel(GetParam()));
  LidarParams lp;
  Lidar lidar(world, lp);
  LidarScan scan;
  lidar.reset(7, &scan);
  OccupancyMapParams mp;
  const Aabb box = world->bounds();
  mp.bounds_min_W = box.min_m - Vec3(0.8, 0.8, 0.3);
  mp.bounds_max_W = box.max_m + Vec3(0.8, 0.8, 0.3);
  OccupancyMap map(mp);
  const double L = world->tunnelLength();
  // A flight along the centre line with a scan every 0.1 m (10 Hz at 1 m/s), level attitude.
  for (double s = -0.4; s <= L + 0.4 + 1e-9; s += 0.1) {
    const Vec3 p = along(*world, s);
    ASSERT_EQ(lidar.scanNow(0.0, VehicleState::hover(p, 2.575), &scan), Status::kOk);
    const Eigen::Matrix3Xd pts = scan.points_B.leftCols(scan.count).colwise() + p;
    ASSERT_EQ(map.insertScan(p + lp.mount_position_B, pts), Status::kOk);
  }
  // Start and goal 0.3 m inside the ends (beams without a return leave the sky outside unknown).
  const Vec3 start = along(*world, 0.3), goal = along(*world, L - 0.3);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  BoundaryState s0;
  s0.p_W = start;
  ASSERT_EQ(planner.plan(0.0, s0, goal, 0.6, map, &out), Status::kOk) << toString(out.certificate.failure);
  EXPECT_TRUE(out.reaches_goal);
  EXPECT_TRUE(out.certificate.certified);
  const PolynomialTrajectory& tr = planner.trajectory();
  double max_lat = 0.0, min_true_clearance = 1e9;
  for (double t = tr.startTime(); t <= tr.endTime(); t += 0.01) {
    const Vec3 p = tr.sample(t).p;
    max_lat = std::max(max_lat, std::abs(world->project(p).lateral_m));
    min_true_clearance = std::min(min_true_clearance, world->signedDistance(p));
  }
  EXPECT_LT(max_lat, 0.1);
  // Against the true geometry (not the map): the vehicle's 0.195 m radius fits everywhere.
  EXPECT_GT(min_true_clearance, 0.195);
}

INSTANTIATE_TEST_SUITE_P(PaperTunnels, PlannerFromLidar, ::testing::Values("straight", "sloped", "curved"));

// A LiDAR that drops its beams without a return (a real Livox Mid-360: they come as (0, 0, 0),
// without a direction) never shows the open air beyond the exit free: the ground outside
// returns only what lies below the sensor. From inside the tunnel, the plan to the mission's
// goal beyond the exit then stops short of it; with the goal area the mission declares clear
// (MissionParams::goal_free_half_width_m, exit_free_length_m: 0.4 m and 0.5 m) set free in the map
// it reaches the goal, certified, and clear of the true walls.
class GoalAreaFromLidar : public ::testing::TestWithParam<std::string> {};

TEST_P(GoalAreaFromLidar, WithoutNoReturnBeamsOnlyTheDeclaredGoalAreaLetsThePlanReachTheGoal) {
  auto world = std::make_shared<World>(paperTunnel(GetParam()));
  LidarParams lp;
  lp.report_no_return = false;
  Lidar lidar(world, lp);
  LidarScan scan;
  lidar.reset(7, &scan);
  MissionParams mission;
  mission.goal_free_half_width_m = 0.4;
  mission.exit_free_length_m = 0.5;
  const MissionGeometry g = tunnelMissionGeometry(*world->corridor(), mission);
  OccupancyMapParams mp;
  const Aabb box = world->bounds();
  mp.bounds_min_W = box.min_m.cwiseMin(g.goal_W) - Vec3(0.8, 0.8, 0.3);
  mp.bounds_max_W = box.max_m.cwiseMax(g.goal_W) + Vec3(0.8, 0.8, 0.3);
  OccupancyMap without_area(mp), with_area(mp);
  const GoalArea area = tunnelGoalArea(*world->corridor(), g, mission);
  ASSERT_FALSE(area.empty());
  with_area.setFreeWhere(area.boundsMin(), area.boundsMax(), [&](const Vec3& q) { return area.contains(q); });
  const double L = world->tunnelLength();
  // Flown along the centre line up to 0.4 m before the exit, a scan every 0.1 m.
  for (double s = -0.4; s <= L - 0.4 + 1e-9; s += 0.1) {
    const Vec3 p = along(*world, s);
    ASSERT_EQ(lidar.scanNow(0.0, VehicleState::hover(p, 2.575), &scan), Status::kOk);
    const Eigen::Matrix3Xd pts = scan.points_B.leftCols(scan.count).colwise() + p;
    ASSERT_EQ(without_area.insertScan(p + lp.mount_position_B, pts), Status::kOk);
    ASSERT_EQ(with_area.insertScan(p + lp.mount_position_B, pts), Status::kOk);
  }
  BoundaryState s0;
  s0.p_W = along(*world, L - 0.4);
  DisturbanceAwarePlanner before, after;
  PlannerOutput out;
  before.plan(0.0, s0, g.goal_W, 0.6, without_area, &out);
  EXPECT_FALSE(out.reaches_goal);  // at best a partial plan, ending in the known free space
  ASSERT_EQ(after.plan(0.0, s0, g.goal_W, 0.6, with_area, &out), Status::kOk) << out.failed_stage;
  EXPECT_TRUE(out.reaches_goal);
  EXPECT_TRUE(out.certificate.certified);
  const PolynomialTrajectory& tr = after.trajectory();
  EXPECT_LT((tr.sample(tr.endTime()).p - g.goal_W).norm(), 0.05);
  double min_true_clearance = 1e9;
  for (double t = tr.startTime(); t <= tr.endTime(); t += 0.01)
    min_true_clearance = std::min(min_true_clearance, world->signedDistance(tr.sample(t).p));
  EXPECT_GT(min_true_clearance, 0.195);
}

INSTANTIATE_TEST_SUITE_P(PaperTunnels, GoalAreaFromLidar, ::testing::Values("straight", "sloped", "curved"));

}  // namespace
}  // namespace dapcf
