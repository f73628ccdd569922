// Simulated LiDAR: pattern size, ranges against closed form, points on surfaces, rate, seeds,
// and no heap allocation per scan.
#include "dapcf/sim/lidar.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "dapcf/core/quaternion.hpp"
#include "dapcf/sim/aerodynamics.hpp"

namespace {
std::atomic<long> g_allocs{0};
}
void* operator new(std::size_t n) {
  ++g_allocs;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace dapcf {
namespace {

std::shared_ptr<World> tunnel() {
  TunnelSpec t;
  t.pieces[0].length_m = 3.6;
  return std::make_shared<World>(t);
}

TEST(Lidar, PatternRangesAndPointsOnSurfaces) {
  const auto w = tunnel();
  LidarParams p;
  EXPECT_EQ(Lidar(w, p).beamCount(), 2880);
  p.vertical_beams = 7;  // −30, −20, ..., 30°: includes the horizontal line
  p.horizontal_beams = 36;
  p.range_noise_m = 0.0;
  p.non_repetitive = false;   // the same beams every scan (the second scan below)
  p.report_no_return = false;  // only real returns
  Lidar lidar(w, p);
  LidarScan scan;
  lidar.reset(1, &scan);
  const VehicleState s = VehicleState::hover(Vec3(1.8, 0.0, 0.25), 2.5);  // sensor at z = 0.30
  ASSERT_EQ(lidar.scanNow(0.0, s, &scan), Status::kOk);
  EXPECT_GT(scan.count, 100);
  EXPECT_LT(scan.count, 7 * 36);  // beams along the tunnel leave through the open ends
  bool saw_left = false;
  for (int i = 0; i < scan.count; ++i) {
    const Vec3 pb = scan.points_B.col(i);
    EXPECT_NEAR(w->signedDistance(s.p_W + pb), 0.0, 1e-6);
    const Vec3 d = pb - p.mount_position_B;
    if (std::abs(d.z()) < 1e-9 && d.y() > 0 && std::abs(d.x()) < 1e-9) {
      EXPECT_NEAR(scan.ranges_m(i), 0.3, 1e-9);  // horizontal beam to the left wall
      saw_left = true;
    }
  }
  EXPECT_TRUE(saw_left);
  // Yawed 90° left: the body-frame forward beam now sees the left wall at 0.3 m.
  VehicleState yawed = s;
  yawed.q_WB = quatFromRotationVector(Vec3(0, 0, 1.5707963267948966));
  lidar.scanNow(0.0, yawed, &scan);
  bool saw_front = false;
  for (int i = 0; i < scan.count; ++i) {
    const Vec3 d = scan.points_B.col(i) - p.mount_position_B;
    if (std::abs(d.z()) < 1e-9 && d.x() > 0 && std::abs(d.y()) < 1e-9) {
      EXPECT_NEAR(scan.ranges_m(i), 0.3, 1e-9);
      saw_front = true;
    }
  }
  EXPECT_TRUE(saw_front);
}

// No-return beams come out at max range (for free-space clearing, never on a surface), and a
// non-repetitive sensor shifts its pattern every scan so successive scans fill the gaps.
TEST(Lidar, NoReturnBeamsAndNonRepetitivePattern) {
  const auto w = tunnel();
  LidarParams p;
  p.range_noise_m = 0.0;
  Lidar lidar(w, p);
  LidarScan a, b;
  lidar.reset(3, &a);
  lidar.reset(3, &b);
  const VehicleState s = VehicleState::hover(Vec3(1.8, 0.0, 0.25), 2.5);
  ASSERT_EQ(lidar.scanNow(0.0, s, &a), Status::kOk);
  EXPECT_EQ(a.count, lidar.beamCount());  // every beam reported
  int open = 0;
  for (int i = 0; i < a.count; ++i) {
    if (a.ranges_m(i) == p.max_range_m) {
      ++open;  // leaves through an open end
      EXPECT_GT(w->signedDistance(s.p_W + a.points_B.col(i)), 0.0);
    } else {
      EXPECT_NEAR(w->signedDistance(s.p_W + a.points_B.col(i)), 0.0, 1e-6);
    }
  }
  EXPECT_GT(open, 0);
  ASSERT_EQ(lidar.scanNow(0.1, s, &b), Status::kOk);
  // The second scan's directions differ from the first's by less than one beam spacing.
  double max_shift = 0.0, min_shift = 1e9;
  for (int i = 0; i < a.count; ++i) {
    const Vec3 da = (a.points_B.col(i) - p.mount_position_B).normalized();
    const Vec3 db = (b.points_B.col(i) - p.mount_position_B).normalized();
    const double ang = std::acos(std::clamp(da.dot(db), -1.0, 1.0));
    max_shift = std::max(max_shift, ang);
    min_shift = std::min(min_shift, ang);
  }
  EXPECT_GT(min_shift, 1e-4);
  EXPECT_LT(max_shift, 4.0 * 3.14159265358979 / 180.0);
  p.non_repetitive = false;
  Lidar fixed(w, p);
  fixed.reset(3, &a);
  fixed.reset(3, &b);
  fixed.scanNow(0.0, s, &a);
  fixed.scanNow(0.1, s, &b);
  EXPECT_EQ((a.points_B.leftCols(a.count) - b.points_B.leftCols(b.count)).norm(), 0.0);
}

TEST(Lidar, RateSeedsAndNoAllocationPerScan) {
  const auto w = tunnel();
  LidarParams p;
  Lidar a(w, p), b(w, p);
  LidarScan sa, sb;
  a.reset(9, &sa);
  b.reset(9, &sb);
  const VehicleState s = VehicleState::hover(Vec3(1.8, 0.05, 0.3), 2.5);
  EXPECT_EQ(a.step(0.0, s, &sa), Status::kOk);
  EXPECT_EQ(a.step(0.05, s, &sa), Status::kNotReady);
  const long before = g_allocs.load();
  EXPECT_EQ(a.step(0.1, s, &sa), Status::kOk);
  EXPECT_EQ(g_allocs.load(), before);  // the scan fills the preallocated buffer
  b.step(0.0, s, &sb);
  b.step(0.1, s, &sb);
  ASSERT_EQ(sa.count, sb.count);
  EXPECT_EQ(sa.points_B.leftCols(sa.count), sb.points_B.leftCols(sb.count));
  LidarScan unsized;
  EXPECT_EQ(a.scanNow(0.2, s, &unsized), Status::kInvalidInput);
  // Noise: ranges scatter around the true 0.3 m with the configured std.
  double m = 0, m2 = 0;
  int n = 0;
  for (int i = 0; i < sa.count; ++i) {
    const Vec3 pw = s.p_W + sa.points_B.col(i);
    const double sd = w->signedDistance(pw);
    if (std::abs(sd) < 0.05) {
      m += sd;
      m2 += sd * sd;
      ++n;
    }
  }
  ASSERT_GT(n, 1000);
  EXPECT_NEAR(std::sqrt(m2 / n), p.range_noise_m, 0.4 * p.range_noise_m);
}

TEST(Lidar, AerodynamicStepAllocatesNothing) {
  VehicleParams vp;
  AerodynamicEffect fx(tunnel(), vp, AeroParams{});
  fx.reset(3);
  const VehicleState s = VehicleState::hover(Vec3(1.8, 0.05, 0.3), vp.hoverThrustPerRotorN());
  fx.evaluate(0.0, s, 1e-3);
  const long before = g_allocs.load();
  for (int k = 1; k < 100; ++k) fx.evaluate(k * 1e-3, s, 1e-3);
  EXPECT_EQ(g_allocs.load(), before);
}

}  // namespace
}  // namespace dapcf
