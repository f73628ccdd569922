#include "dapcf/planning/astar.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;
using testing::TunnelKind;

class AStarTunnel : public ::testing::TestWithParam<TunnelKind> {};

TEST_P(AStarTunnel, FindsTheCentreLine) {
  Tunnel t;
  t.kind = GetParam();
  const VoxelGrid grid = testing::makeGrid(t);
  AStarFrontEnd astar;
  FrontEndResult r;
  ASSERT_EQ(astar.search(grid, t.start(), t.goal(), &r), Status::kOk);
  EXPECT_TRUE(r.reached_goal);
  ASSERT_GE(r.waypoints.size(), 2u);
  EXPECT_LT((r.waypoints.front() - t.start()).norm(), 1e-12);
  EXPECT_LT((r.waypoints.back() - t.goal()).norm(), 1e-12);
  // The raw path stays within about one voxel of the cross-section centre (laterally; in the
  // tall part of the sloped tunnel the vertical centring is weaker and bounded by the walls).
  const auto& raw = astar.rawPath();
  for (std::size_t i = 1; i + 1 < raw.size(); ++i) {  // ends are the exact start and goal
    const Vec3& p = raw[i];
    double s, lat;
    t.project(p, &s, &lat);
    EXPECT_LT(std::abs(lat), 0.051) << p.transpose();
    EXPECT_GE(grid.distance(p), AStarParams().required_clearance_m - 1e-9);
  }
  // Pruned segments keep their clearance.
  for (std::size_t i = 1; i < r.waypoints.size(); ++i) {
    EXPECT_GE(segmentClearance(grid, r.waypoints[i - 1], r.waypoints[i], 0.01), 0.205 - 0.03);
    EXPECT_LE((r.waypoints[i] - r.waypoints[i - 1]).norm(), 0.6 + 1e-9);
  }
  EXPECT_GT(r.path_length_m, t.length());
}

INSTANTIATE_TEST_SUITE_P(PaperTunnels, AStarTunnel,
                         ::testing::Values(TunnelKind::kStraight, TunnelKind::kSloped, TunnelKind::kCurved));

TEST(AStar, ClearanceTermPullsToTheCentre) {
  Tunnel t;
  VoxelGrid grid = testing::makeGrid(t);
  // Without the clearance term the path may hug any cell with the required clearance; with it,
  // the mean lateral offset must be smaller.
  AStarParams p0;
  p0.clearance_weight = 0.0;
  p0.required_clearance_m = 0.1;
  AStarParams p1 = p0;
  p1.clearance_weight = 4.0;
  const Vec3 start(-0.2, 0.15, 0.3), goal(3.8, -0.15, 0.3);
  auto meanOffset = [&](const AStarParams& p) {
    AStarFrontEnd a(p);
    FrontEndResult r;
    EXPECT_EQ(a.search(grid, start, goal, &r), Status::kOk);
    double sum = 0.0;
    for (const Vec3& q : a.rawPath()) sum += t.offCentre(q);
    return sum / a.rawPath().size();
  };
  EXPECT_LT(meanOffset(p1), 0.6 * meanOffset(p0));
}

TEST(AStar, UnreachableGoalGivesClosestReachablePoint) {
  Tunnel t;
  VoxelGrid grid = testing::makeGrid(t);
  grid.setBox(Vec3(2.0, -0.5, -0.2), Vec3(2.1, 0.5, 1.0), Occupancy::kUnknown);  // unmapped slab
  grid.updateDistanceField();
  AStarFrontEnd astar;
  FrontEndResult r;
  ASSERT_EQ(astar.search(grid, t.start(), t.goal(), &r), Status::kOk);
  EXPECT_FALSE(r.reached_goal);
  EXPECT_GT(r.waypoints.back().x(), 1.6);
  EXPECT_LT(r.waypoints.back().x(), 2.0 - 0.2);
  // Search data reused: a second search on the unchanged map gives the same answer.
  FrontEndResult r2;
  ASSERT_EQ(astar.search(grid, t.start(), t.goal(), &r2), Status::kOk);
  ASSERT_EQ(r2.waypoints.size(), r.waypoints.size());
  EXPECT_LT((r2.waypoints.back() - r.waypoints.back()).norm(), 1e-12);
}

TEST(AStar, DetourBoundKeepsTheAnswerAndSkipsTheMappedSpaceBehind) {
  // Goal in unmapped space ahead, vehicle mid-tunnel: the bounded search ends at the same
  // closest point without expanding the tunnel behind the vehicle.
  Tunnel t;
  VoxelGrid grid = testing::makeGrid(t);
  grid.setBox(Vec3(2.6, -0.5, -0.2), Vec3(5.0, 0.5, 1.0), Occupancy::kUnknown);
  grid.updateDistanceField();
  const Vec3 start(1.4, 0.0, 0.3);
  AStarParams bounded;
  bounded.max_detour_m = 0.3;
  AStarFrontEnd a, b(bounded);
  FrontEndResult ra, rb;
  ASSERT_EQ(a.search(grid, start, t.goal(), &ra), Status::kOk);
  ASSERT_EQ(b.search(grid, start, t.goal(), &rb), Status::kOk);
  EXPECT_FALSE(rb.reached_goal);
  EXPECT_LT((rb.waypoints.back() - ra.waypoints.back()).norm(), 1e-12);
  EXPECT_LT(rb.expansions, ra.expansions / 2);
}

TEST(AStar, AWayThatFirstLeadsAwayIsStillFound) {
  // Free room with a wall between start and goal, open only 3 m to the side: the path must
  // first move ≈ 3 m away from the goal, beyond the bound, so the bounded search does not
  // reach it and the search is repeated without the bound.
  VoxelGridParams gp;
  gp.size_m = Vec3(4, 4.5, 1);
  VoxelGrid grid(gp);
  grid.setBox(Vec3(0.1, 0.1, 0.1), Vec3(3.9, 4.4, 0.9), Occupancy::kFree);
  grid.setBox(Vec3(1.9, 0.0, 0.0), Vec3(2.1, 3.5, 1.0), Occupancy::kOccupied);
  grid.updateDistanceField();
  AStarParams p;
  p.required_clearance_m = 0.2;
  p.max_detour_m = 0.5;
  AStarFrontEnd astar(p);
  FrontEndResult r;
  const Vec3 start(1.2, 0.7, 0.5), goal(2.8, 0.7, 0.5);
  ASSERT_EQ(astar.search(grid, start, goal, &r), Status::kOk);
  EXPECT_TRUE(r.reached_goal);
  double max_y = 0.0;
  for (const Vec3& q : r.waypoints) max_y = std::max(max_y, q.y());
  EXPECT_GT(max_y, 3.5);  // around the end of the wall
}

TEST(AStar, RejectsBadInput) {
  Tunnel t;
  VoxelGrid grid = testing::makeGrid(t);
  AStarFrontEnd astar;
  FrontEndResult r;
  EXPECT_EQ(astar.search(grid, Vec3(kNaN, 0, 0), t.goal(), &r), Status::kInvalidInput);
  EXPECT_EQ(astar.search(grid, Vec3(50, 0, 0), t.goal(), &r), Status::kInvalidInput);
  EXPECT_EQ(astar.search(grid, Vec3(1.0, 0.0, 0.7), t.goal(), &r), Status::kInfeasible);  // inside the ceiling
  AStarParams p;
  p.max_segment_length_m = -1;
  EXPECT_THROW(p.validate(), ConfigError);
  AStarParams q;
  q.max_detour_m = -0.1;
  EXPECT_THROW(q.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
