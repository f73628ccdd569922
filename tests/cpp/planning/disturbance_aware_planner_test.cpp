#include "dapcf/planning/disturbance_aware_planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;
using testing::TunnelKind;

BoundaryState at(const Vec3& p) {
  BoundaryState s;
  s.p_W = p;
  return s;
}
BoundaryState sampleState(const PolynomialTrajectory& tr, double t) {
  const FlatOutput f = tr.sample(t);
  BoundaryState s;
  s.p_W = f.p;
  s.v_W = f.v;
  s.a_W = f.a;
  return s;
}

class PlannerTunnel : public ::testing::TestWithParam<TunnelKind> {};

TEST_P(PlannerTunnel, CertifiedTrajectoryNearTheCentreLine) {
  Tunnel t;
  t.kind = GetParam();
  const VoxelGrid grid = testing::makeGrid(t);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  ASSERT_EQ(planner.plan(0.0, at(t.start()), t.goal(), 0.6, grid, &out), Status::kOk) << toString(out.certificate.failure);
  EXPECT_EQ(out.event, PlannerEvent::kPlanned);
  EXPECT_TRUE(out.reaches_goal);
  EXPECT_TRUE(out.certificate.certified);
  const PolynomialTrajectory& tr = planner.trajectory();
  EXPECT_LT((tr.sample(tr.endTime()).p - t.goal()).norm(), 1e-6);
  double max_lat = 0.0, vmax = 0.0;
  for (double s = tr.startTime(); s <= tr.endTime(); s += 0.01) {
    const FlatOutput f = tr.sample(s);
    double arc, lat;
    t.project(f.p, &arc, &lat);
    max_lat = std::max(max_lat, std::abs(lat));
    vmax = std::max(vmax, f.v.norm());
    EXPECT_GE(grid.distance(f.p), 0.2);
  }
  EXPECT_LT(max_lat, 0.09);
  EXPECT_LT(vmax, 0.6 * 1.03);
  EXPECT_GT(vmax, 0.6 * 0.8);
}

INSTANTIATE_TEST_SUITE_P(PaperTunnels, PlannerTunnel,
                         ::testing::Values(TunnelKind::kStraight, TunnelKind::kSloped, TunnelKind::kCurved));

TEST(Planner, HalvingVmaxRetimesKeepingTopology) {
  Tunnel t;
  t.kind = TunnelKind::kCurved;
  const VoxelGrid grid = testing::makeGrid(t);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  ASSERT_EQ(planner.plan(0.0, at(t.start()), t.goal(), 0.8, grid, &out), Status::kOk);
  const PolynomialTrajectory before = planner.trajectory();
  const std::vector<Vec3> via_before = planner.viaPoints();
  const double t1 = 1.5;
  const BoundaryState cur = sampleState(before, t1);
  ASSERT_EQ(planner.step(t1, cur, 0.4, false, grid, &out), Status::kOk)
      << toString(out.certificate.failure) << " t=" << out.certificate.failure_time_s << " v=" << cur.v_W.norm()
      << " ratio=" << out.certificate.max_speed_ratio << " acc=" << out.certificate.max_acc_m_s2
      << " clr=" << out.certificate.min_clearance_m << " pieces=" << out.pieces;
  EXPECT_EQ(out.event, PlannerEvent::kRetimed);
  const PolynomialTrajectory& after = planner.trajectory();
  // No jump: the new trajectory starts at the current reference state.
  const FlatOutput a0 = after.sample(t1);
  EXPECT_NEAR(after.startTime(), t1, 1e-12);
  EXPECT_LT((a0.p - cur.p_W).norm(), 1e-9);
  EXPECT_LT((a0.v - cur.v_W).norm(), 1e-9);
  EXPECT_LT((a0.a - cur.a_W).norm(), 1e-8);
  // Same topology: the remaining via-points are the old ones (warm start), moved by less than a
  // quarter of the tunnel's width (the slower trajectory may cut the bend a little tighter).
  const std::vector<Vec3> via_after = planner.viaPoints();
  ASSERT_GE(via_after.size(), 2u);
  ASSERT_LE(via_after.size(), via_before.size());
  const std::size_t offset = via_before.size() - via_after.size();
  for (std::size_t i = 0; i < via_after.size(); ++i) EXPECT_LT((via_after[i] - via_before[i + offset]).norm(), 0.15);
  // Half the speed: the remaining part takes about twice as long.
  const double remaining_before = before.endTime() - t1;
  const double remaining_after = after.endTime() - t1;
  EXPECT_GT(remaining_after, 1.6 * remaining_before);
  EXPECT_LT(remaining_after, 2.6 * remaining_before);
  EXPECT_TRUE(out.certificate.certified);
  EXPECT_LT(out.certificate.max_speed_ratio, 1.03);
  // A small change is ignored.
  ASSERT_EQ(planner.step(t1 + 0.1, sampleState(after, t1 + 0.1), 0.42, false, grid, &out), Status::kOk);
  EXPECT_EQ(out.event, PlannerEvent::kNone);
}

// A wide room-like corridor where there is space to go around a box.
VoxelGrid corridor() {
  VoxelGridParams p;
  p.resolution_m = 0.05;
  p.origin_W = Vec3(-0.5, -1.0, 0.0);
  p.size_m = Vec3(5.0, 2.0, 1.0);
  VoxelGrid g(p);
  g.fill(Occupancy::kFree);
  g.setBox(Vec3(-1, -2, -1), Vec3(6, 2, 0.05), Occupancy::kOccupied);  // floor
  g.updateDistanceField();
  return g;
}

TEST(Planner, BoxAppearingTriggersReplanAroundIt) {
  VoxelGrid grid = corridor();
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  const Vec3 start(0.0, 0.0, 0.5), goal(4.0, 0.0, 0.5);
  ASSERT_EQ(planner.plan(0.0, at(start), goal, 0.8, grid, &out), Status::kOk);
  const PolynomialTrajectory first = planner.trajectory();
  // Unchanged map: nothing happens.
  ASSERT_EQ(planner.step(0.5, sampleState(first, 0.5), 0.8, true, grid, &out), Status::kOk);
  EXPECT_EQ(out.event, PlannerEvent::kNone);
  // A box on the straight path, seen at t = 1 s.
  grid.setBox(Vec3(2.3, -0.25, 0.0), Vec3(2.7, 0.25, 1.0), Occupancy::kOccupied);
  grid.updateDistanceField();
  const double t1 = 1.0;
  const BoundaryState cur = sampleState(first, t1);
  ASSERT_EQ(planner.step(t1, cur, 0.8, true, grid, &out), Status::kOk);
  EXPECT_EQ(out.event, PlannerEvent::kReplanned);
  const PolynomialTrajectory& tr = planner.trajectory();
  EXPECT_LT((tr.sample(t1).p - cur.p_W).norm(), 1e-9);
  EXPECT_LT((tr.sample(t1).v - cur.v_W).norm(), 1e-9);
  double max_lat = 0.0;
  for (double s = t1; s <= tr.endTime(); s += 0.01) {
    const Vec3 p = tr.sample(s).p;
    EXPECT_GE(grid.distance(p), 0.2);
    max_lat = std::max(max_lat, std::abs(p.y()));
  }
  EXPECT_GT(max_lat, 0.25 + 0.195);  // went around the box
  EXPECT_LT((tr.sample(tr.endTime()).p - goal).norm(), 1e-6);
}

// A partial plan (the map known up to x = 2) is extended when its remainder runs short and the
// map has grown, not on every map change; +inf restores extension on every change.
TEST(Planner, PartialPlanIsExtendedWhenItRunsShortNotOnEveryMapChange) {
  for (const double within : {1.5, std::numeric_limits<double>::infinity()}) {
    VoxelGrid grid = corridor();
    grid.setBox(Vec3(2.0, -2.0, 0.06), Vec3(6.0, 2.0, 2.0), Occupancy::kUnknown);
    grid.updateDistanceField();
    PlannerParams pp;
    pp.extend_partial_within_s = within;
    DisturbanceAwarePlanner planner(pp);
    PlannerOutput out;
    const Vec3 start(0.0, 0.0, 0.5), goal(4.0, 0.0, 0.5);
    ASSERT_EQ(planner.plan(0.0, at(start), goal, 0.8, grid, &out), Status::kOk);
    ASSERT_FALSE(out.reaches_goal);
    const PolynomialTrajectory first = planner.trajectory();
    ASSERT_GT(first.endTime(), 2.0);  // ≈ 2 m at ≤ 0.8 m/s, rest to rest
    // The map grows (more is known) early in the plan.
    grid.setBox(Vec3(2.0, -2.0, 0.06), Vec3(3.0, 2.0, 2.0), Occupancy::kFree);
    grid.updateDistanceField();
    ASSERT_EQ(planner.step(0.3, sampleState(first, 0.3), 0.8, true, grid, &out), Status::kOk);
    if (std::isinf(within)) {
      EXPECT_EQ(out.event, PlannerEvent::kReplanned);
      continue;
    }
    EXPECT_EQ(out.event, PlannerEvent::kNone) << "plenty of the plan remains: keep it";
    // No map change since: nothing to extend with, even when short.
    const double t_short = first.endTime() - 1.0;
    ASSERT_EQ(planner.step(t_short - 0.1, sampleState(first, t_short - 0.1), 0.8, false, grid, &out), Status::kOk);
    EXPECT_EQ(out.event, PlannerEvent::kReplanned) << "the map grew at t = 0.3 s and the plan now runs short";
    EXPECT_GT(planner.trajectory().sample(planner.trajectory().endTime()).p.x(),
              first.sample(first.endTime()).p.x() + 0.5);
    const PolynomialTrajectory second = planner.trajectory();
    ASSERT_EQ(planner.step(t_short, sampleState(second, t_short), 0.8, false, grid, &out), Status::kOk);
    EXPECT_EQ(out.event, PlannerEvent::kNone) << "extended once; the map has not grown since";
  }
}

TEST(Planner, BlockedTunnelMeansStopAndHover) {
  Tunnel t;
  VoxelGrid grid = testing::makeGrid(t);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  ASSERT_EQ(planner.plan(0.0, at(t.start()), t.goal(), 0.6, grid, &out), Status::kOk);
  grid.setBox(Vec3(2.0, -0.5, -0.2), Vec3(2.2, 0.5, 1.0), Occupancy::kOccupied);
  grid.updateDistanceField();
  const BoundaryState cur = sampleState(planner.trajectory(), 1.0);
  // The A* can only reach the wall: a partial plan up to it is certified and flown; the old
  // trajectory through the wall is gone.
  const Status st = planner.step(1.0, cur, 0.6, true, grid, &out);
  if (st == Status::kOk) {
    EXPECT_EQ(out.event, PlannerEvent::kReplanned);
    EXPECT_FALSE(out.reaches_goal);
    EXPECT_LT(planner.trajectory().sample(planner.trajectory().endTime()).p.x(), 2.0 - 0.195);
  } else {
    EXPECT_EQ(out.event, PlannerEvent::kStopAndHover);
    EXPECT_TRUE(planner.stopAndHover());
  }
  // Now the vehicle is boxed in (unknown all around): no plan, no safe old trajectory.
  grid.fill(Occupancy::kUnknown);
  grid.updateDistanceField();
  EXPECT_EQ(planner.step(1.1, cur, 0.6, true, grid, &out), Status::kInfeasible);
  EXPECT_EQ(out.event, PlannerEvent::kStopAndHover);
  EXPECT_TRUE(planner.stopAndHover());
}

TEST(Planner, InvalidInputAndParams) {
  Tunnel t;
  const VoxelGrid grid = testing::makeGrid(t);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  EXPECT_EQ(planner.plan(0.0, at(t.start()), t.goal(), kNaN, grid, &out), Status::kInvalidInput);
  EXPECT_EQ(planner.step(0.0, at(t.start()), 0.5, false, grid, &out), Status::kNotReady);
  PlannerParams p;
  p.minco.safety_margin_m = 0.1;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "minco.safety_margin_m");
  }
  p = PlannerParams();
  p.astar.clearance_weight = -1;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "astar.clearance_weight");
  }
}

TEST(Planner, OmplFrontEndPlansTheStraightTunnel) {
  OmplFrontEnd::setGlobalSeed(42);
  Tunnel t;
  const VoxelGrid grid = testing::makeGrid(t);
  PlannerParams p;
  p.front_end = FrontEndKind::kOmpl;
  p.ompl.time_limit_s = 0.5;  // generous: the machine may be loaded
  DisturbanceAwarePlanner planner(p);
  PlannerOutput out;
  ASSERT_EQ(planner.plan(0.0, at(t.start()), t.goal(), 0.6, grid, &out), Status::kOk)
      << toString(out.certificate.failure) << " " << out.front_end.waypoints.size();
  EXPECT_TRUE(out.certificate.certified);
  EXPECT_TRUE(out.front_end.reached_goal);
}

}  // namespace
}  // namespace dapcf
