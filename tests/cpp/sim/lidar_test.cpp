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


// --- Livox Mid-360 preset -------------------------------------------------------------------

LidarParams mid360(int decimation) {
  LidarParams p;
  p.model = LidarModel::kMid360;
  p.mid360.decimation = decimation;
  return p;
}

// A room around the origin: floor, ceiling at 2.5 m and four walls 3-4 m away.
std::shared_ptr<World> room() {
  RoomSpec r;
  r.has_ceiling = true;
  r.ceiling_z_m = 2.5;
  r.walls = {WallSpec{Vec3(-3, 0, 0), Vec3(1, 0, 0)}, WallSpec{Vec3(4, 0, 0), Vec3(-1, 0, 0)},
             WallSpec{Vec3(0, -3.5, 0), Vec3(0, 1, 0)}, WallSpec{Vec3(0, 3, 0), Vec3(0, -1, 0)}};
  return std::make_shared<World>(r);
}

// Constant velocity and yaw rate, sampled at 1 kHz over [t0, t1]: linear position and slerped
// attitude between samples are exact for this motion.
StateHistory movingHistory(const Vec3& p0, const Vec3& v, double yaw_rate, double t0, double t1) {
  StateHistory h(static_cast<std::size_t>((t1 - t0) * 1000.0) + 4);
  for (int k = 0; t0 + k * 1e-3 <= t1 + 1e-12; ++k) {
    const double t = t0 + k * 1e-3;
    VehicleState s = VehicleState::hover(p0 + v * t, 2.5);
    s.v_W = v;
    s.w_B = Vec3(0, 0, yaw_rate);
    s.q_WB = quatFromRotationVector(Vec3(0, 0, 0.3 + yaw_rate * t));
    h.push(t, s);
  }
  return h;
}

TEST(LidarMid360, FrameFiguresTimesAndFieldOfView) {
  LidarParams p = mid360(1);
  EXPECT_EQ(p.maxPoints(), 20000);  // 200 000 points/s in 10 Hz frames
  EXPECT_DOUBLE_EQ(p.frameRateHz(), 10.0);
  p.mid360.decimation = 4;
  p.mid360.angular_noise_deg = 0.0;
  p.report_no_return = false;
  const auto w = room();
  Lidar lidar(w, p);
  EXPECT_EQ(lidar.beamCount(), 5000);
  LidarScan scan;
  lidar.reset(2, &scan);
  const VehicleState s = VehicleState::hover(Vec3(0.2, 0.1, 1.0), 2.5);
  ASSERT_EQ(lidar.scanNow(1.0, s, &scan), Status::kOk);
  EXPECT_GT(scan.count, 4900);
  EXPECT_DOUBLE_EQ(scan.t_s, 1.0);
  EXPECT_DOUBLE_EQ(scan.point_t_s(scan.count - 1), 1.0);  // the last point ends the frame
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  double el_min = 1e9, el_max = -1e9;
  for (int i = 0; i < scan.count; ++i) {
    EXPECT_GE(scan.point_t_s(i), 1.0 - 0.1);
    if (i > 0) {  // kept points 4 firing periods apart (5 µs each)
      const double k = (scan.point_t_s(i) - scan.point_t_s(i - 1)) / (4.0 / 200000.0);
      EXPECT_NEAR(k, std::round(k), 1e-6);
      EXPECT_GE(std::round(k), 1.0);
    }
    EXPECT_GE(scan.ranges_m(i), p.mid360.min_range_m);
    const Vec3 d = (scan.points_B.col(i) - p.mount_position_B).normalized();
    el_min = std::min(el_min, std::asin(d.z()) / kDeg);
    el_max = std::max(el_max, std::asin(d.z()) / kDeg);
  }
  // Range noise moves a point along its ray only: the elevations span −7°…+52°.
  EXPECT_GT(el_min, -7.0 - 1e-6);
  EXPECT_LT(el_min, -6.5);
  EXPECT_LT(el_max, 52.0 + 1e-6);
  EXPECT_GT(el_max, 51.5);
}

// A frame swept while the vehicle moves and yaws: every point transformed by the pose at its
// own time lies on the surface; the same points transformed by any one pose (the frame end) or
// with their times reversed do not. A scan taken from one pose would fail the first check.
TEST(LidarMid360, MotionDistortionFollowsThePointTimes) {
  LidarParams p = mid360(5);
  p.mid360.range_noise_near_m = p.mid360.range_noise_far_m = 0.0;
  p.mid360.angular_noise_deg = 0.0;
  p.report_no_return = false;
  const auto w = room();
  Lidar lidar(w, p);
  LidarScan scan;
  lidar.reset(5, &scan);
  const Vec3 v(1.5, -0.6, 0.2);
  const StateHistory h = movingHistory(Vec3(0, 0, 1.0), v, 1.2, 0.0, 0.2);
  ASSERT_EQ(lidar.scanSweep(0.2, h, &scan), Status::kOk);
  ASSERT_GT(scan.count, 3000);
  double own = 0.0, at_end = 0.0, reversed = 0.0;
  VehicleState end;
  h.at(0.2, &end);
  for (int i = 0; i < scan.count; ++i) {
    VehicleState si, sr;
    h.at(scan.point_t_s(i), &si);
    h.at(0.2 - (scan.point_t_s(i) - 0.1), &sr);
    const auto world_point = [&](const VehicleState& x) {
      return Vec3(x.p_W + rotationFromWxyz(x.q_WB) * scan.points_B.col(i));
    };
    own = std::max(own, std::abs(w->signedDistance(world_point(si))));
    at_end = std::max(at_end, std::abs(w->signedDistance(world_point(end))));
    reversed = std::max(reversed, std::abs(w->signedDistance(world_point(sr))));
  }
  EXPECT_LT(own, 1e-6);
  EXPECT_GT(at_end, 0.1);    // ≥ |v|·0.1 s of translation and 0.12 rad of yaw
  EXPECT_GT(reversed, 0.1);
}

// Range noise 1σ follows the preset: ≈ 3 cm at 0.2-0.5 m (inside a 0.6 m tunnel), 2 cm beyond
// 10 m (a hall with walls 12-15 m away): the datasheet's figures, measured as the reported range
// minus the true range along each point's ray, over three frames each.
struct RangeStats {
  double near2 = 0, far2 = 0, norm2 = 0;
  int n_near = 0, n_far = 0, n = 0;
};
void rangeResiduals(const std::shared_ptr<World>& w, const Vec3& at, RangeStats* st) {
  LidarParams p = mid360(1);
  p.mid360.angular_noise_deg = 0.0;
  p.report_no_return = false;
  Lidar lidar(w, p);
  LidarScan scan;
  lidar.reset(7, &scan);
  const VehicleState s = VehicleState::hover(at, 2.5);
  for (int f = 0; f < 3; ++f) {
    ASSERT_EQ(lidar.scanNow(0.1 * f, s, &scan), Status::kOk);
    for (int i = 0; i < scan.count; ++i) {
      const Vec3 d_B = (scan.points_B.col(i) - p.mount_position_B).normalized();
      const RayHit hit = w->raycast(s.p_W + p.mount_position_B, d_B, 50.0);
      ASSERT_TRUE(hit.hit);
      const double e = scan.ranges_m(i) - hit.distance_m;
      st->norm2 += e * e / std::pow(p.mid360.rangeNoise(hit.distance_m), 2);
      ++st->n;
      if (hit.distance_m > 0.2 && hit.distance_m < 0.5) st->near2 += e * e, ++st->n_near;
      if (hit.distance_m > 10.0) st->far2 += e * e, ++st->n_far;
    }
  }
}

TEST(LidarMid360, RangeNoiseGrowsTowardsTheBlindZone) {
  RangeStats st;
  TunnelSpec t;
  t.pieces[0].length_m = 8.0;
  rangeResiduals(std::make_shared<World>(t), Vec3(4.0, 0.05, 0.25), &st);
  RoomSpec hall;
  hall.walls = {WallSpec{Vec3(-12, 0, 0), Vec3(1, 0, 0)}, WallSpec{Vec3(15, 0, 0), Vec3(-1, 0, 0)},
                WallSpec{Vec3(0, -13, 0), Vec3(0, 1, 0)}, WallSpec{Vec3(0, 14, 0), Vec3(0, -1, 0)}};
  rangeResiduals(std::make_shared<World>(hall), Vec3(0.0, 0.0, 1.0), &st);
  ASSERT_GT(st.n_near, 2000);
  ASSERT_GT(st.n_far, 2000);
  EXPECT_NEAR(std::sqrt(st.near2 / st.n_near), 0.0297, 0.0297 * 0.05);
  EXPECT_NEAR(std::sqrt(st.far2 / st.n_far), 0.02, 0.02 * 0.05);
  EXPECT_NEAR(std::sqrt(st.norm2 / st.n), 1.0, 0.03);
}

TEST(LidarMid360, NonRepetitiveMountAndNoAllocation) {
  LidarParams p = mid360(10);
  p.mid360.angular_noise_deg = 0.0;
  p.mid360.range_noise_near_m = p.mid360.range_noise_far_m = 0.0;
  const auto w = room();
  const VehicleState s = VehicleState::hover(Vec3(0.2, 0.1, 1.0), 2.5);
  LidarScan a, b;
  Lidar lidar(w, p);
  lidar.reset(1, &a);
  lidar.reset(1, &b);
  lidar.scanNow(0.0, s, &a);
  const long before = g_allocs.load();
  lidar.scanNow(0.1, s, &b);
  EXPECT_EQ(g_allocs.load(), before);
  ASSERT_EQ(a.count, b.count);  // every point returns in a closed room
  EXPECT_GT((a.points_B - b.points_B).cwiseAbs().maxCoeff(), 0.01);  // a new pattern each frame
  p.non_repetitive = false;
  Lidar fixed(w, p);
  fixed.reset(1, &a);
  fixed.reset(1, &b);
  fixed.scanNow(0.0, s, &a);
  fixed.scanNow(0.1, s, &b);
  EXPECT_EQ((a.points_B - b.points_B).norm(), 0.0);
  // Mounted upside down (roll 180°): the same world points, seen through the flipped sensor.
  p.mount_rpy_deg = Vec3(180, 0, 0);
  Lidar flipped(w, p);
  flipped.reset(1, &a);
  flipped.scanNow(0.0, s, &a);
  double below = 0;
  for (int i = 0; i < a.count; ++i) {
    EXPECT_NEAR(w->signedDistance(s.p_W + a.points_B.col(i)), 0.0, 1e-6);
    below += (a.points_B(2, i) - p.mount_position_B.z()) < 0.0;
  }
  EXPECT_GT(below / a.count, 0.8);  // now looking mostly down (+7°…−52°)
}
}  // namespace
}  // namespace dapcf
