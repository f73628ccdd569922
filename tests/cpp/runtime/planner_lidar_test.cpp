// From the map alone (simulated LiDAR → OctoMap → distance field) the planner finds a certified
// trajectory through each paper tunnel that stays near the centre line. Links the
// runtime target because it needs the simulator's world and LiDAR and the planning layer.
#include <gtest/gtest.h>

#include <memory>

#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/occupancy_map.hpp"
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

}  // namespace
}  // namespace dapcf
