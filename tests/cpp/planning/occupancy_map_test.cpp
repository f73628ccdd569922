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

// A box-section tunnel along x (floor z = 0, ceiling z = height, side walls y = ±half_width,
// closed at x = x_end) with optional solid boxes, scanned by an exact ray caster with Gaussian
// range noise: the planes sit anywhere between voxel boundaries, unlike the fixture's marched
// rays, which overshoot a surface by up to their 5 mm step.
struct BoxTunnel {
  double half_width = 0.245, height = 0.6, x_end = 3.0;
  std::vector<Eigen::AlignedBox3d> boxes;
  // Distance from p (inside) to the nearest surface.
  double trueDistance(const Vec3& p) const {
    double d = std::min({half_width - p.y(), half_width + p.y(), p.z(), height - p.z(), x_end - p.x()});
    for (const Eigen::AlignedBox3d& b : boxes) d = std::min(d, std::sqrt(b.squaredExteriorDistance(p)));
    return d;
  }
  double rayHit(const Vec3& o, const Vec3& u) const {
    double t = 1e9;
    const auto plane = [&](double oc, double uc, double at) {
      if (std::abs(uc) < 1e-12) return;
      const double s = (at - oc) / uc;
      if (s > 1e-9) t = std::min(t, s);
    };
    plane(o.y(), u.y(), half_width);
    plane(o.y(), u.y(), -half_width);
    plane(o.z(), u.z(), 0.0);
    plane(o.z(), u.z(), height);
    plane(o.x(), u.x(), x_end);
    for (const Eigen::AlignedBox3d& b : boxes) {  // slab test
      double lo = 0.0, hi = 1e9;
      for (int a = 0; a < 3; ++a) {
        if (std::abs(u(a)) < 1e-12) {
          if (o(a) < b.min()(a) || o(a) > b.max()(a)) lo = hi + 1.0;
          continue;
        }
        double t0 = (b.min()(a) - o(a)) / u(a), t1 = (b.max()(a) - o(a)) / u(a);
        if (t0 > t1) std::swap(t0, t1);
        lo = std::max(lo, t0);
        hi = std::min(hi, t1);
      }
      if (lo <= hi && lo > 1e-9) t = std::min(t, lo);
    }
    return t;
  }
  std::vector<Vec3> scan(const Vec3& o, double sigma, std::mt19937& rng) const {
    std::normal_distribution<double> noise(0.0, sigma);
    std::vector<Vec3> pts;
    for (int e = 0; e < 64; ++e) {
      const double el = -1.2 + 2.4 * e / 63.0;
      for (int a = 0; a < 360; ++a) {
        const double az = 2.0 * M_PI * (a + 0.37 * e) / 360.0;
        const Vec3 u(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        pts.push_back(o + (rayHit(o, u) + noise(rng)) * u);
      }
    }
    return pts;
  }
  OccupancyMapParams params() const {
    OccupancyMapParams p;
    p.bounds_min_W = Vec3(-0.6, -0.5, -0.2);
    p.bounds_max_W = Vec3(x_end + 0.3, 0.5, height + 0.2);
    p.max_range_m = 2.0;
    p.max_distance_m = 0.6;
    p.hysteresis_log_odds = 0.5;
    p.free_space_commit_scans = 2;
    p.sub_voxel_surfaces = true;
    return p;
  }
  void scanAlong(OccupancyMap* map, double sigma, unsigned seed) const {
    std::mt19937 rng(seed);
    for (double x = 0.0; x <= x_end - 0.3; x += 0.1) {
      const Vec3 o(x, 0.0, 0.5 * height);
      ASSERT_EQ(map->insertScan(o, scan(o, sigma, rng)), Status::kOk);
    }
  }
};

// The same scans into two maps: with the surfaces and the voxel field alone (the default).
struct MapPair {
  std::unique_ptr<OccupancyMap> surfaces, faces;
  explicit MapPair(const BoxTunnel& t, unsigned seed) {
    OccupancyMapParams p = t.params();
    surfaces = std::make_unique<OccupancyMap>(p);
    p.sub_voxel_surfaces = false;
    faces = std::make_unique<OccupancyMap>(p);
    t.scanAlong(surfaces.get(), 0.01, seed);
    t.scanAlong(faces.get(), 0.01, seed);
  }
};

// The distance to a flat wall is read from the returns, not from the voxel faces: wherever the
// wall lies between two voxel boundaries and with 1 cm range noise (which marks voxels in
// front of a wall occupied), most points read within 5 mm of the true distance, where the
// voxel faces alone read up to a voxel and more short; and the surfaces never read more than
// 1 mm beyond both the true distance and the voxel field. (Where grazing beams' range noise
// has carved a wall voxel free, the voxel field itself reads beyond the wall.)
TEST(OccupancyMap, ReadsAFlatWallWithinMillimetresAtAnySubVoxelOffset) {
  int total = 0, total_close = 0, total_close_faces = 0;
  for (const double half_width : {0.2505, 0.2625, 0.2745, 0.2875, 0.2995}) {
    BoxTunnel t;
    t.half_width = half_width;
    const MapPair maps(t, 7);
    int n = 0, close = 0, close_faces = 0;
    for (double x = 0.4; x < 2.2; x += 0.023)
      for (const double y : {-0.031, 0.0, 0.017, 0.043})
        for (const double z : {0.27, 0.3, 0.33}) {
          const Vec3 p(x, y, z);
          const double truth = t.trueDistance(p), d = maps.surfaces->distance(p), f = maps.faces->distance(p);
          EXPECT_LE(d, std::max(truth + 0.001, f + 1e-9)) << half_width << " at " << p.transpose();
          ++n;
          if (std::abs(d - truth) <= 0.005) ++close;
          if (std::abs(f - truth) <= 0.005) ++close_faces;
        }
    // 0.2625 m: grazing beams carve a quarter of the wall voxels free, where the field reads
    // beyond the wall by itself and the surfaces are not used; elsewhere over 80 %.
    EXPECT_GE(close, (half_width == 0.2625 ? 0.25 : 0.8) * n) << half_width << ": " << close << " of " << n;
    total += n;
    total_close += close;
    total_close_faces += close_faces;
  }
  EXPECT_LE(total_close_faces, 0.05 * total);  // the voxel field alone: short nearly everywhere
}

// Near the edges and corners of a box (two or three faces in one voxel block) the fitted planes
// are rejected: the distance there never reads more than 1 mm beyond both the true distance
// and the voxel field's.
TEST(OccupancyMap, ReadsBoxEdgesAndCornersNoFartherThanTheVoxelField) {
  BoxTunnel t;
  t.half_width = 0.3;
  t.boxes.emplace_back(Vec3(1.2134, 0.0872, -0.1), Vec3(1.5271, 0.4, 0.2417));  // edges at sub-voxel offsets
  const MapPair maps(t, 11);
  int n = 0;
  for (double x = 0.9; x < 1.9; x += 0.011)
    for (double y = -0.25; y < 0.08; y += 0.013)
      for (const double z : {0.26, 0.3, 0.35}) {
        const Vec3 p(x, y, z);
        const double truth = t.trueDistance(p);
        if (truth < 0.1 || truth > 0.35) continue;
        ++n;
        const double d = maps.surfaces->distance(p), bound = std::max(truth, maps.faces->distance(p));
        EXPECT_LE(d, bound + 0.001) << p.transpose() << " true " << truth;
      }
  EXPECT_GT(n, 1000);
}

// A passage of the vehicle's width plus 5 cm a side (0.49 m for the 0.39 m dapcf-250) leaves
// the centre line 0.245 m from the walls, 4 cm more than A* and the certifier need (0.205 m):
// planned and certified from a scanned map with range noise. The voxel faces read 0.203 m there.
TEST(OccupancyMap, PlannerPassesAGapOfTheVehicleWidthPlusFiveCentimetresASide) {
  BoxTunnel t;
  t.half_width = 0.245;
  t.x_end = 3.6;
  OccupancyMap map(t.params());
  t.scanAlong(&map, 0.01, 3);
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  BoundaryState start;
  start.p_W = Vec3(0.3, 0.0, 0.3);
  ASSERT_EQ(planner.plan(0.0, start, Vec3(2.6, 0.0, 0.3), 0.5, map, &out), Status::kOk)
      << toString(out.certificate.failure);
  EXPECT_TRUE(out.reaches_goal);
  EXPECT_TRUE(out.certificate.certified);
  const PolynomialTrajectory& tr = planner.trajectory();
  for (double s = tr.startTime(); s <= tr.endTime(); s += 0.01) {
    const Vec3 p = tr.sample(s).p;
    EXPECT_GE(t.trueDistance(p), 0.205) << p.transpose();
  }
}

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
