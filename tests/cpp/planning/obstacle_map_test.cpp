// Conformance suite of the ObstacleMap interface, run over every implementation: the dense
// voxel grid and the OctoMap occupancy map built from synthetic scans of the same tunnel.
#include "dapcf/planning/obstacle_map.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "dapcf/planning/occupancy_map.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;

std::unique_ptr<ObstacleMap> make(int which, const Tunnel& t) {
  if (which == 0) return std::make_unique<VoxelGrid>(testing::makeGrid(t));
  OccupancyMapParams p;
  p.bounds_min_W = t.boundsMin();
  p.bounds_max_W = t.boundsMax();
  auto m = std::make_unique<OccupancyMap>(p);
  for (double s = -0.4; s <= t.length() + 0.4; s += 0.3) {
    const Vec3 o = t.centreAt(s);
    m->insertScan(o, testing::syntheticScan(t, o, p.max_range_m));
  }
  return m;
}

class ObstacleMapConformance : public ::testing::TestWithParam<int> {
 protected:
  Tunnel tunnel;
  std::unique_ptr<ObstacleMap> map = make(GetParam(), tunnel);
};

TEST_P(ObstacleMapConformance, DistanceNormalAndNearestPointAgree) {
  for (double x = 0.4; x < 3.2; x += 0.3)
    for (double y : {-0.15, 0.0, 0.12})
      for (double z : {0.2, 0.3, 0.42}) {
        const Vec3 p(x, y, z);
        ObstacleQuery q;
        ASSERT_TRUE(map->nearest(p, &q));
        ASSERT_TRUE(q.has_obstacle);
        const double truth = std::min({0.3 - std::abs(y), z, 0.6 - z});
        EXPECT_NEAR(q.distance_m, truth, 0.04) << p.transpose();
        EXPECT_NEAR(map->distance(p), q.distance_m, 1e-12);
        EXPECT_NEAR(q.normal_W.norm(), 1.0, 1e-9);
        // d_o = (p − s)ᵀn − res/2: the hyperplane form of the distance.
        EXPECT_NEAR((p - q.nearest_W).dot(q.normal_W) - 0.5 * map->resolution(), q.distance_m, 1e-6);
        EXPECT_NE(map->occupancy(q.nearest_W), Occupancy::kFree);
        EXPECT_TRUE(map->isFree(p));
      }
}

TEST_P(ObstacleMapConformance, OutsideAndInvalidQueriesAreObstacles) {
  ObstacleQuery q;
  EXPECT_FALSE(map->nearest(Vec3(kNaN, 0, 0), &q));
  EXPECT_LE(q.distance_m, 0.0);
  EXPECT_FALSE(map->nearest(Vec3(100, 0, 0), &q));
  EXPECT_EQ(map->occupancy(Vec3(100, 0, 0)), Occupancy::kOccupied);
  EXPECT_FALSE(map->isFree(Vec3(1.0, 0.45, 0.3)));  // behind the wall: occupied or unknown
  EXPECT_LE(map->distance(Vec3(1.0, 0.45, 0.3)), 0.0);
  EXPECT_GT(map->resolution(), 0.0);
  EXPECT_TRUE((map->boundsMax().array() > map->boundsMin().array()).all());
}

TEST_P(ObstacleMapConformance, SegmentClearance) {
  EXPECT_NEAR(segmentClearance(*map, Vec3(0.5, 0, 0.3), Vec3(3.0, 0, 0.3), 0.02), 0.3, 0.04);
  EXPECT_LT(segmentClearance(*map, Vec3(0.5, 0, 0.3), Vec3(3.0, 0.28, 0.3), 0.02), 0.05);
}

INSTANTIATE_TEST_SUITE_P(Implementations, ObstacleMapConformance, ::testing::Values(0, 1),
                         [](const ::testing::TestParamInfo<int>& i) { return i.param == 0 ? "VoxelGrid" : "OccupancyMap"; });

}  // namespace
}  // namespace dapcf
