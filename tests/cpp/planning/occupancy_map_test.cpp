#include "dapcf/planning/occupancy_map.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "dapcf/core/error.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

using testing::Tunnel;
using testing::TunnelKind;

// The default map over the tunnel fixture's bounds.
OccupancyMapParams paramsFor(const Tunnel& t) {
  OccupancyMapParams p;
  p.bounds_min_W = t.boundsMin();
  p.bounds_max_W = t.boundsMax();
  return p;
}

std::unique_ptr<OccupancyMap> mapFromScans(const Tunnel& t, double spacing = 0.3) {
  const OccupancyMapParams p = paramsFor(t);
  auto map = std::make_unique<OccupancyMap>(p);
  for (double s = -0.4; s <= t.length() + 0.4; s += spacing) {
    const Vec3 o = t.centreAt(s);
    EXPECT_EQ(map->insertScan(o, testing::syntheticScan(t, o, p.max_range_m)), Status::kOk);
  }
  return map;
}

TEST(OccupancyMap, StartsUnknownAndScansCarveFreeSpace) {
  Tunnel t;
  const OccupancyMapParams p = paramsFor(t);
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

// The declared-clear box (the vehicle's own body) wins over returns inside it, in the same
// update, and leaves the rest of the scan as it is.
TEST(OccupancyMap, ClearBoxWinsOverReturnsInside) {
  Tunnel t;
  const OccupancyMapParams p = paramsFor(t);
  OccupancyMap with_box(p), without_box(p);
  const Vec3 o(1.0, 0.0, 0.3);
  std::vector<Vec3> pts = testing::syntheticScan(t, o, 8.0);
  const Vec3 self(1.12, 0.02, 0.28);  // a return from the vehicle itself, 0.12 m from the sensor
  pts.push_back(self);
  const Eigen::AlignedBox3d body(o - Vec3(0.14, 0.14, 0.06), o + Vec3(0.14, 0.14, 0.06));
  ASSERT_EQ(without_box.insertScan(o, pts), Status::kOk);
  ASSERT_EQ(with_box.insertScan(o, pts, &body), Status::kOk);
  EXPECT_EQ(without_box.occupancy(self), Occupancy::kOccupied);
  EXPECT_EQ(with_box.occupancy(self), Occupancy::kFree);
  EXPECT_EQ(with_box.occupancy(o + Vec3(-0.12, 0.12, -0.05)), Occupancy::kFree);  // box corner
  EXPECT_GT(with_box.distance(o), 0.0);
  EXPECT_LE(without_box.distance(o), 0.15);  // the self-return sits next to the sensor
  // Outside the box both maps agree.
  for (const Vec3& q : {Vec3(1.0, 0.32, 0.3), Vec3(2.0, 0.0, 0.3), Vec3(1.0, 0.45, 0.3), Vec3(1.5, 0.0, 0.58)})
    EXPECT_EQ(with_box.occupancy(q), without_box.occupancy(q)) << q.transpose();
}

// setFreeWhere frees only the voxels of its box that the predicate accepts, at once (in the
// distance field too), and later returns there still turn a voxel occupied: after three scans,
// as for a box setBox declared free (saturated log-odds, hysteresis 0.5 as in flight).
TEST(OccupancyMap, SetFreeWhereFreesTheAcceptedVoxelsAndReturnsStillMarkThemOccupied) {
  Tunnel t;
  OccupancyMapParams p = paramsFor(t);
  p.hysteresis_log_odds = 0.5;
  p.free_space_commit_scans = 2;
  OccupancyMap map(p);
  const Vec3 lo(1.0, -0.3, 0.0), hi(2.0, 0.3, 0.6);
  // A ball of radius 0.25 around (1.5, 0, 0.3) inside the box.
  const Vec3 c(1.5, 0.0, 0.3);
  map.setFreeWhere(lo, hi, [&](const Vec3& q) { return (q - c).norm() <= 0.25; });
  EXPECT_EQ(map.occupancy(c), Occupancy::kFree);
  EXPECT_EQ(map.occupancy(c + Vec3(0.2, 0.0, 0.0)), Occupancy::kFree);
  EXPECT_EQ(map.occupancy(c + Vec3(0.2, 0.2, 0.0)), Occupancy::kUnknown);  // in the box, outside the ball
  EXPECT_EQ(map.occupancy(Vec3(2.3, 0.0, 0.3)), Occupancy::kUnknown);     // outside the box
  // The field sees the unknown shell around the ball: about 0.25 m from the centre.
  EXPECT_NEAR(map.distance(c), 0.25, 0.06);
  const Vec3 o(1.0, 0.0, 0.3), target(1.5251, 0.0251, 0.3251);
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{target}), Status::kOk);
    EXPECT_EQ(map.occupancy(target), Occupancy::kFree) << i;  // −2 + 0.85 k stays below the band
  }
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{target}), Status::kOk);
  EXPECT_EQ(map.occupancy(target), Occupancy::kOccupied);
  EXPECT_LE(map.distance(target), 0.0);
}

// A region (a mission's geofence in flight) limits what scans map: outside it voxels stay
// unknown even where beams pass or end; inside, the map is what it would be without a region.
TEST(OccupancyMap, ScansMapOnlyTheRegion) {
  Tunnel t;
  const OccupancyMapParams p = paramsFor(t);
  OccupancyMap whole(p), part(p);
  part.setRegion([](const Vec3& q) { return q.x() < 2.0; });
  const Vec3 o(1.0, 0.0, 0.3);
  const std::vector<Vec3> scan = testing::syntheticScan(t, o, 8.0);
  ASSERT_EQ(whole.insertScan(o, scan), Status::kOk);
  ASSERT_EQ(part.insertScan(o, scan), Status::kOk);
  for (const Vec3& q : {Vec3(1.5, 0.0, 0.3), Vec3(1.9, 0.1, 0.2), Vec3(1.0, 0.32, 0.3), Vec3(0.5, 0.0, 0.58)})
    EXPECT_EQ(part.occupancy(q), whole.occupancy(q)) << q.transpose();
  EXPECT_EQ(whole.occupancy(Vec3(2.5, 0.0, 0.3)), Occupancy::kFree);
  EXPECT_EQ(part.occupancy(Vec3(2.5, 0.0, 0.3)), Occupancy::kUnknown);
  // Walls beyond the region: mapped in the whole map only.
  auto beyond = [](const std::vector<Vec3>& pts) {
    return std::count_if(pts.begin(), pts.end(), [](const Vec3& q) { return q.x() > 2.0; });
  };
  EXPECT_GT(beyond(whole.occupiedCenters()), 50);
  EXPECT_EQ(beyond(part.occupiedCenters()), 0);
  // Away from the region's edge the distance field is the same.
  EXPECT_NEAR(part.distance(Vec3(1.0, 0.0, 0.3)), whole.distance(Vec3(1.0, 0.0, 0.3)), 1e-9);
  part.setRegion({});  // the whole map again
  ASSERT_EQ(part.insertScan(o, scan), Status::kOk);
  EXPECT_EQ(part.occupancy(Vec3(2.5, 0.0, 0.3)), Occupancy::kFree);
}

// Returns in one voxel count once per scan (OctoMap's discretised update): a voxel carved free
// by three scans (log-odds 3 × −0.405) stays free after one scan with two returns in it (+0.847
// once), and would turn occupied if both returns counted.
TEST(OccupancyMap, ReturnsInOneVoxelCountOncePerScan) {
  Tunnel t;
  const OccupancyMapParams p = paramsFor(t);
  OccupancyMap map(p);
  const Vec3 o(1.0, 0.0, 0.3), target(1.5251, 0.0251, 0.3251), beyond(2.0, 0.05, 0.35);
  for (int i = 0; i < 3; ++i) ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{beyond}), Status::kOk);
  ASSERT_EQ(map.occupancy(target), Occupancy::kFree);
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{target, target + Vec3(0.01, 0.01, 0.01)}), Status::kOk);
  EXPECT_EQ(map.occupancy(target), Occupancy::kFree);
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{target}), Status::kOk);  // a second scan does count
  EXPECT_EQ(map.occupancy(target), Occupancy::kOccupied);
}

// A dense, noisy scan of a wall (a Mid-360 frame's density at 3 cm range noise, its datasheet
// bound near 0.2 m): with "any return marks occupied" the returns that noise throws 5-10 cm in
// front of the wall make the second voxel layer inside occupied; with the beam vote most beams
// pass through that layer and it stays free, while the voxels at and behind the surface stay
// occupied. The voxel column in front of the wall is read at the centre of the scanned patch.
TEST(OccupancyMap, BeamVoteKeepsNoiseInFrontOfADenseWallFree) {
  Tunnel t;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.03);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vec3 o(1.0, 0.0, 0.3);
  const double wall_y = -0.3;  // a voxel boundary (0.05 m voxels)
  const auto scanOfWall = [&] {
    std::vector<Vec3> pts;
    for (int i = 0; i < 20000; ++i) {
      const Vec3 hit(o.x() + 0.6 * u(rng), wall_y, o.z() + 0.2 * u(rng));
      const Vec3 d = (hit - o).normalized();
      pts.push_back(o + d * ((hit - o).norm() + noise(rng)));
    }
    return pts;
  };
  for (const bool vote : {false, true}) {
    OccupancyMapParams p = paramsFor(t);
    p.beam_vote = vote;
    OccupancyMap map(p);
    for (int k = 0; k < 5; ++k) ASSERT_EQ(map.insertScan(o, scanOfWall()), Status::kOk);
    const auto at = [&](double y) { return map.occupancy(Vec3(o.x() + 0.025, y, o.z() + 0.025)); };
    SCOPED_TRACE(vote ? "beam vote" : "any return");
    EXPECT_EQ(at(-0.325), Occupancy::kOccupied);  // behind the surface
    EXPECT_EQ(at(-0.125), Occupancy::kFree);      // well in front of it
    EXPECT_EQ(at(-0.225), vote ? Occupancy::kFree : Occupancy::kOccupied);  // 5-10 cm in front
  }
}

// Hysteresis: a voxel seen once occupied (+0.847) stays occupied in the field through three
// misses (−0.368) with a 0.5 band and turns free at the fourth (−0.773); without the band it
// turns free at the third. Once free, one return (+0.074) flips it back only without the band.
// Its first observation classifies it by the plain threshold either way.
TEST(OccupancyMap, HysteresisKeepsAVoxelsClassUntilTheLogOddsCrossTheBand) {
  Tunnel t;
  for (const double h : {0.0, 0.5}) {
    SCOPED_TRACE(h);
    OccupancyMapParams p = paramsFor(t);
    p.hysteresis_log_odds = h;
    OccupancyMap map(p);
    const Vec3 o(1.0, 0.0, 0.3), target(1.5251, 0.0251, 0.3251), beyond(2.0, 0.05, 0.35);
    const auto scan = [&](const Vec3& end) { ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{end}), Status::kOk); };
    scan(target);
    EXPECT_EQ(map.occupancy(target), Occupancy::kOccupied);
    EXPECT_LE(map.distance(target), 0.0);
    for (int i = 0; i < 2; ++i) scan(beyond);
    EXPECT_EQ(map.occupancy(target), Occupancy::kOccupied);  // +0.037
    scan(beyond);
    EXPECT_EQ(map.occupancy(target), h > 0.0 ? Occupancy::kOccupied : Occupancy::kFree);
    EXPECT_EQ(map.distance(target) <= 0.0, h > 0.0);
    scan(beyond);
    EXPECT_EQ(map.occupancy(target), Occupancy::kFree);
    EXPECT_GT(map.distance(target), 0.0);
    scan(target);
    EXPECT_EQ(map.occupancy(target), h > 0.0 ? Occupancy::kFree : Occupancy::kOccupied);
    // A voxel first seen by one miss (−0.405) is free with or without the band.
    OccupancyMap fresh(p);
    ASSERT_EQ(fresh.insertScan(o, std::vector<Vec3>{beyond}), Status::kOk);
    EXPECT_EQ(fresh.occupancy(Vec3(1.76, 0.038, 0.338)), Occupancy::kFree);
  }
}

// Deferred free space (free_space_commit_scans = 2): a scan's new free voxels stay obstacles of
// the distance field (and unknown to occupancy()) until the second scan, its returns are
// obstacles at once, a voxel that turns occupied before the commit never enters as free, and
// setBox commits at once. After an even number of scans the field equals the undeferred one up
// to dynamicEDT3D's own one-voxel order dependence (its incremental waves can settle on a
// neighbour of the nearest obstacle voxel).
TEST(OccupancyMap, DeferredFreeSpaceEntersTheFieldAtTheCommitAndObstaclesAtOnce) {
  Tunnel t;
  OccupancyMapParams p = paramsFor(t);
  p.free_space_commit_scans = 2;
  OccupancyMap map(p);
  const Vec3 o(1.0, 0.0, 0.3), target(1.5251, 0.0251, 0.3251), mid(1.2751, 0.0251, 0.3251);
  const Vec3 other(1.0251, 0.2251, 0.3251);
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{target}), Status::kOk);
  EXPECT_EQ(map.occupancy(target), Occupancy::kOccupied);
  EXPECT_LE(map.distance(target), 0.0);
  EXPECT_EQ(map.occupancy(mid), Occupancy::kUnknown);  // carved, waiting for the commit
  EXPECT_LE(map.distance(mid), 0.0);
  // The second scan puts a return where the first one carved: it never enters as free.
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{mid}), Status::kOk);
  EXPECT_EQ(map.occupancy(mid), Occupancy::kOccupied);
  EXPECT_LE(map.distance(mid), 0.0);
  const Vec3 between(1.1251, 0.0251, 0.3251);
  EXPECT_EQ(map.occupancy(between), Occupancy::kFree);  // committed with the second scan
  EXPECT_GT(map.distance(between), 0.0);
  ASSERT_EQ(map.insertScan(o, std::vector<Vec3>{other}), Status::kOk);
  EXPECT_EQ(map.occupancy(Vec3(1.0251, 0.1251, 0.3251)), Occupancy::kUnknown);
  map.setBox(Vec3(1.5, -0.1, 0.1), Vec3(1.7, 0.1, 0.3), Occupancy::kFree);
  EXPECT_EQ(map.occupancy(Vec3(1.0251, 0.1251, 0.3251)), Occupancy::kFree);  // setBox committed it
  EXPECT_GT(map.distance(Vec3(1.6, 0.0, 0.2)), 0.0);

  // Same scans, with and without deferral: the same field after each even scan.
  OccupancyMapParams p1 = paramsFor(t);
  OccupancyMap now(p1), later(p);
  int n = 0;
  for (double s = -0.4; s <= t.length() + 0.4; s += 0.3) {
    const Vec3 c = t.centreAt(s);
    const auto scan = testing::syntheticScan(t, c, p.max_range_m);
    ASSERT_EQ(now.insertScan(c, scan), Status::kOk);
    ASSERT_EQ(later.insertScan(c, scan), Status::kOk);
    if (++n % 2) continue;
    for (double x = 0.2; x < t.length(); x += 0.173)
      for (double y = -0.25; y < 0.26; y += 0.1) {
        const Vec3 q(x, y, 0.3);
        ASSERT_EQ(now.occupancy(q), later.occupancy(q)) << x << " " << y;
        ASSERT_NEAR(now.distance(q), later.distance(q), p.resolution_m + 1e-9) << x << " " << y;
      }
  }
  EXPECT_GE(n, 4);
}

TEST(OccupancyMap, RejectsABadCommitInterval) {
  OccupancyMapParams p;
  p.free_space_commit_scans = 0;
  EXPECT_THROW(p.validate(), ConfigError);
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
