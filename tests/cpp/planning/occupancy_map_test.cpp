#include "dapcf/planning/occupancy_map.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;
using testing::TunnelKind;

std::unique_ptr<OccupancyMap> mapFromScans(const Tunnel& t, double spacing = 0.3) {
  OccupancyMapParams p;
  p.bounds_min_W = t.boundsMin();
  p.bounds_max_W = t.boundsMax();
  auto map = std::make_unique<OccupancyMap>(p);
  for (double s = -0.4; s <= t.length() + 0.4; s += spacing) {
    const Vec3 o = t.centreAt(s);
    EXPECT_EQ(map->insertScan(o, testing::syntheticScan(t, o, p.max_range_m)), Status::kOk);
  }
  return map;
}

TEST(OccupancyMap, StartsUnknownAndScansCarveFreeSpace) {
  Tunnel t;
  OccupancyMapParams p;
  p.bounds_min_W = t.boundsMin();
  p.bounds_max_W = t.boundsMax();
  OccupancyMap map(p);
  const Vec3 c(1.0, 0.0, 0.3);
  EXPECT_EQ(map.occupancy(c), Occupancy::kUnknown);
  EXPECT_LE(map.distance(c), 0.0);
  const std::uint64_t rev = map.revision();
  ASSERT_EQ(map.insertScan(Vec3(1.0, 0.0, 0.3), testing::syntheticScan(t, Vec3(1.0, 0.0, 0.3), 8.0)), Status::kOk);
  EXPECT_GT(map.revision(), rev);
  EXPECT_EQ(map.occupancy(c), Occupancy::kFree);
  EXPECT_EQ(map.occupancy(Vec3(1.0, 0.32, 0.3)), Occupancy::kOccupied);  // side wall
  EXPECT_EQ(map.occupancy(Vec3(1.0, 0.45, 0.3)), Occupancy::kUnknown);   // behind the wall
  EXPECT_EQ(map.insertScan(Vec3(kNaN, 0, 0), std::vector<Vec3>{}), Status::kInvalidInput);
  const std::vector<Vec3> occ = map.occupiedCenters();
  ASSERT_FALSE(occ.empty());
  for (const Vec3& p : occ) EXPECT_EQ(map.occupancy(p), Occupancy::kOccupied);
}

TEST(OccupancyMap, DistanceFieldMatchesTheTunnelGeometry) {
  Tunnel t;
  const auto map_ptr = mapFromScans(t);
  const OccupancyMap& map = *map_ptr;
  for (double x = 0.5; x < 3.2; x += 0.37) {
    ObstacleQuery q;
    ASSERT_TRUE(map.nearest(Vec3(x, 0.01, 0.31), &q));
    EXPECT_NEAR(q.distance_m, 0.29, 0.04) << x;  // walls, floor and ceiling 0.3 m away
    EXPECT_NEAR(q.normal_W.norm(), 1.0, 1e-9);
    // Near a side wall the normal points back into the tunnel.
    ASSERT_TRUE(map.nearest(Vec3(x, 0.2, 0.3), &q));
    EXPECT_NEAR(q.distance_m, 0.1, 0.04);
    EXPECT_LT(q.normal_W.y(), -0.9);
  }
}

class OccupancyMapTunnel : public ::testing::TestWithParam<TunnelKind> {};

// From the map alone (synthetic LiDAR scans → OctoMap → distance field) the planner finds a
// certified trajectory that stays near the centre line.
TEST_P(OccupancyMapTunnel, PlannerFindsCertifiedCentreLineTrajectory) {
  Tunnel t;
  t.kind = GetParam();
  const auto map_ptr = mapFromScans(t);
  const OccupancyMap& map = *map_ptr;
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  BoundaryState start;
  start.p_W = t.start();
  ASSERT_EQ(planner.plan(0.0, start, t.goal(), 0.6, map, &out), Status::kOk) << toString(out.certificate.failure);
  EXPECT_TRUE(out.reaches_goal);
  EXPECT_TRUE(out.certificate.certified);
  const PolynomialTrajectory& tr = planner.trajectory();
  double max_lat = 0.0;
  for (double s = tr.startTime(); s <= tr.endTime(); s += 0.01) {
    double arc, lat;
    t.project(tr.sample(s).p, &arc, &lat);
    max_lat = std::max(max_lat, std::abs(lat));
  }
  EXPECT_LT(max_lat, 0.1);
}

INSTANTIATE_TEST_SUITE_P(PaperTunnels, OccupancyMapTunnel,
                         ::testing::Values(TunnelKind::kStraight, TunnelKind::kSloped, TunnelKind::kCurved));

TEST(OccupancyMap, ValidateNamesField) {
  OccupancyMapParams p;
  p.prob_hit = 0.3;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "prob_hit");
  }
}

}  // namespace
}  // namespace dapcf
