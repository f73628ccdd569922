// Conformance suite of the PathFrontEnd interface over A* and the OMPL front end.
#include "dapcf/planning/front_end.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "dapcf/planning/astar.hpp"
#include "dapcf/planning/ompl_front_end.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;
using testing::TunnelKind;

std::unique_ptr<PathFrontEnd> make(int which) {
  if (which == 0) return std::make_unique<AStarFrontEnd>();
  OmplFrontEnd::setGlobalSeed(5);
  OmplFrontEndParams p;
  p.time_limit_s = 0.5;  // generous: the machine may be loaded
  return std::make_unique<OmplFrontEnd>(p);
}

class FrontEndConformance : public ::testing::TestWithParam<int> {};

TEST_P(FrontEndConformance, CollisionFreePathThroughTheCurvedTunnel) {
  Tunnel t;
  t.kind = TunnelKind::kCurved;
  const VoxelGrid grid = testing::makeGrid(t);
  auto fe = make(GetParam());
  FrontEndResult r;
  ASSERT_EQ(fe->search(grid, t.start(), t.goal(), &r), Status::kOk);
  EXPECT_TRUE(r.reached_goal);
  ASSERT_GE(r.waypoints.size(), 3u);
  EXPECT_LT((r.waypoints.front() - t.start()).norm(), 1e-9);
  EXPECT_LT((r.waypoints.back() - t.goal()).norm(), 1e-9);
  double len = 0.0;
  for (std::size_t i = 1; i < r.waypoints.size(); ++i) {
    EXPECT_GE(segmentClearance(grid, r.waypoints[i - 1], r.waypoints[i], 0.01), 0.17);
    EXPECT_LE((r.waypoints[i] - r.waypoints[i - 1]).norm(), 0.6 + 1e-9);
    len += (r.waypoints[i] - r.waypoints[i - 1]).norm();
  }
  EXPECT_NEAR(r.path_length_m, len, 1e-9);
  EXPECT_LT(len, 1.3 * (t.length() + 0.4));
}

TEST_P(FrontEndConformance, BadInput) {
  Tunnel t;
  const VoxelGrid grid = testing::makeGrid(t);
  auto fe = make(GetParam());
  FrontEndResult r;
  EXPECT_EQ(fe->search(grid, Vec3(kNaN, 0, 0), t.goal(), &r), Status::kInvalidInput);
  EXPECT_EQ(fe->search(grid, Vec3(40, 0, 0), t.goal(), &r), Status::kInvalidInput);
  EXPECT_EQ(fe->search(grid, Vec3(1.0, 0.0, 0.7), t.goal(), &r), Status::kInfeasible);
}

INSTANTIATE_TEST_SUITE_P(Implementations, FrontEndConformance, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& i) { return i.param == 0 ? "AStar" : "Ompl"; });

}  // namespace
}  // namespace dapcf
