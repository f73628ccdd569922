#include "dapcf/planning/voxel_grid.hpp"

#include <gtest/gtest.h>

#include <random>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

VoxelGrid emptyGrid() {
  VoxelGridParams p;
  p.resolution_m = 0.1;
  p.origin_W = Vec3(-1, -1, -1);
  p.size_m = Vec3(2, 2, 2);
  p.max_distance_m = 5.0;
  VoxelGrid g(p);
  g.fill(Occupancy::kFree);
  return g;
}

TEST(VoxelGrid, ExactEdtAgainstBruteForce) {
  VoxelGrid g = emptyGrid();
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> u(0, 19);
  std::vector<Vec3> obs;
  for (int n = 0; n < 25; ++n) {
    const int i = u(rng), j = u(rng), k = u(rng);
    g.setCell(i, j, k, Occupancy::kOccupied);
    obs.push_back(g.cellCentre(i, j, k));
  }
  g.updateDistanceField();
  std::uniform_real_distribution<double> up(-0.99, 0.99);
  for (int n = 0; n < 300; ++n) {
    const Vec3 p(up(rng), up(rng), up(rng));
    int i, j, k;
    ASSERT_TRUE(g.cellOf(p, &i, &j, &k));
    const Vec3 c = g.cellCentre(i, j, k);
    double best = 1e9;
    for (const Vec3& o : obs) best = std::min(best, (o - c).norm());
    ObstacleQuery q;
    ASSERT_TRUE(g.nearest(p, &q));
    if (g.cell(i, j, k) == Occupancy::kOccupied) continue;
    // The nearest obstacle of the voxel centre is exact; the distance is from p itself.
    EXPECT_NEAR((q.nearest_W - c).norm(), best, 1e-9);
    EXPECT_NEAR(q.distance_m, (p - q.nearest_W).norm() - 0.05, 1e-9);
    EXPECT_NEAR(q.normal_W.norm(), 1.0, 1e-9);
    EXPECT_GT(q.normal_W.dot(p - q.nearest_W), 0.0);  // outward, toward free space
  }
}

TEST(VoxelGrid, UnknownAndOutsideCountAsObstacles) {
  VoxelGrid g = emptyGrid();
  g.setBox(Vec3(0.3, -1, -1), Vec3(1, 1, 1), Occupancy::kUnknown);
  g.updateDistanceField();
  EXPECT_EQ(g.occupancy(Vec3(0.5, 0, 0)), Occupancy::kUnknown);
  EXPECT_FALSE(g.isFree(Vec3(0.5, 0, 0)));
  EXPECT_EQ(g.occupancy(Vec3(5, 0, 0)), Occupancy::kOccupied);
  // Unknown starts at x = 0.3 (first unknown centre 0.35, surface 0.3).
  EXPECT_NEAR(g.distance(Vec3(0.05, 0.05, 0.05)), 0.25, 1e-9);
  EXPECT_LE(g.distance(Vec3(5, 0, 0)), 0.0);
}

TEST(VoxelGrid, ValidateNamesField) {
  VoxelGridParams p;
  p.resolution_m = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "resolution_m");
  }
}

}  // namespace
}  // namespace dapcf
