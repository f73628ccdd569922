#include "dapcf/runtime/geofence.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "dapcf/planning/voxel_grid.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

// A map that is free everywhere but for two obstacle voxels, one inside the straight paper
// tunnel (0.6 × 0.6 m, 3.6 m from x = 0) and one outside its fence (0.1 m beyond the walls).
struct Scene {
  std::shared_ptr<World> world = std::make_shared<World>(TunnelSpec());
  TunnelGeofence fence{world->sharedCorridor(), TunnelGeofenceParams()};
  VoxelGrid map;
  Vec3 inside_obstacle{1.825, 0.025, 0.325}, outside_obstacle{1.025, 0.725, 0.325};
  Scene() {
    VoxelGridParams p;
    p.origin_W = Vec3(-2.0, -2.0, -0.5);
    p.size_m = Vec3(8.0, 4.0, 2.5);
    map.reset(p);
    map.fill(Occupancy::kFree);
    map.setPoint(inside_obstacle, Occupancy::kOccupied);
    map.setPoint(outside_obstacle, Occupancy::kOccupied);
    map.updateDistanceField();
  }
};

TEST(GeofencedMap, DistanceIsTheNearerOfMapAndFenceAndNegativeOutsideTheFence) {
  Scene s;
  const GeofencedMap fenced(s.map, s.fence);
  // Centre of the tube: walls (unmapped here) 0.3 m away, the fence 0.4 m.
  EXPECT_NEAR(fenced.distance(Vec3(1.0, 0.0, 0.3)), 0.4, 1e-6);
  EXPECT_GT(s.map.distance(Vec3(1.0, 0.0, 0.3)), 0.7);
  // Near the obstacle voxel inside the tube the map is nearer.
  const Vec3 near_obstacle = s.inside_obstacle + Vec3(-0.2, 0.0, 0.0);
  EXPECT_DOUBLE_EQ(fenced.distance(near_obstacle), s.map.distance(near_obstacle));
  EXPECT_LT(fenced.distance(near_obstacle), 0.2);
  // Free in the map but outside the fence: negative, the fence's slack.
  EXPECT_NEAR(fenced.distance(Vec3(1.0, 0.5, 0.3)), -0.1, 1e-6);
  EXPECT_EQ(fenced.occupancy(Vec3(1.0, 0.5, 0.3)), Occupancy::kOccupied);
  // Inside a map obstacle: the map's inside value, inside the fence or not.
  for (const Vec3& p : {s.inside_obstacle, s.outside_obstacle}) {
    EXPECT_LE(fenced.distance(p), 0.0);
    EXPECT_DOUBLE_EQ(fenced.distance(p), s.map.distance(p));
  }
}

TEST(GeofencedMap, NearestGivesTheFencesInwardNormalWhereTheFenceIsNearer) {
  Scene s;
  const GeofencedMap fenced(s.map, s.fence);
  ObstacleQuery q;
  ASSERT_TRUE(fenced.nearest(Vec3(1.0, 0.2, 0.3), &q));
  EXPECT_TRUE(q.has_obstacle);
  EXPECT_NEAR(q.distance_m, 0.2, 1e-6);
  EXPECT_NEAR(q.normal_W.y(), -1.0, 1e-6);  // from the fence at y = 0.4 back into the tube
  EXPECT_NEAR(q.nearest_W.y(), 0.4, 1e-6);
}

}  // namespace
}  // namespace dapcf
