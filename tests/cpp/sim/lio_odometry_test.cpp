// LIO odometry model: the frame's information and its degenerate directions (straight tunnel:
// the axis; a room: none), the axis error dead-reckoned as the IMU errors predict while the
// lateral error stays at the registration's, and the latency.
#include "dapcf/sim/lio_odometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

struct Frame {
  Eigen::Matrix3Xd normals;
  Eigen::VectorXd sigma;
  int count = 0;
};

// One Mid-360 frame (decimated 4×) from a vehicle at rest at p.
Frame frameAt(const std::shared_ptr<World>& w, const Vec3& p) {
  LidarParams lp;
  lp.model = LidarModel::kMid360;
  lp.mid360.decimation = 4;
  Lidar lidar(w, lp);
  LidarScan scan;
  lidar.reset(3, &scan);
  lidar.scanNow(0.0, VehicleState::hover(p, 2.5), &scan);
  return {lidar.lastNormalsW(), lidar.lastRangeSigma(), scan.count};
}

std::shared_ptr<World> straightTunnel() {
  TunnelSpec t;
  t.pieces[0].length_m = 30.0;
  return std::make_shared<World>(t);
}

std::shared_ptr<World> room() {
  RoomSpec r;
  r.has_ceiling = true;
  r.ceiling_z_m = 2.5;
  r.walls = {WallSpec{Vec3(-3, 0, 0), Vec3(1, 0, 0)}, WallSpec{Vec3(4, 0, 0), Vec3(-1, 0, 0)},
             WallSpec{Vec3(0, -3.5, 0), Vec3(0, 1, 0)}, WallSpec{Vec3(0, 3, 0), Vec3(0, -1, 0)}};
  return std::make_shared<World>(r);
}

TEST(LioOdometry, InformationIsTheSumOfNormalOuterProducts) {
  Eigen::Matrix3Xd n(3, 4);
  n << 1, 1, 0, 0,  //
      0, 0, 1, 0,   //
      0, 0, 0, kNaN;
  Eigen::VectorXd s(4);
  s << 0.02, 0.01, 0.02, 0.02;
  int used = 0;
  const Mat3 H = LioOdometry::information(n, s, 4, &used);
  EXPECT_EQ(used, 3);  // the NaN normal (a no-return point) is skipped
  EXPECT_NEAR(H(0, 0), 1 / 4e-4 + 1 / 1e-4, 1e-6);
  EXPECT_NEAR(H(1, 1), 1 / 4e-4, 1e-6);
  EXPECT_EQ(H(2, 2), 0.0);
  EXPECT_EQ(H(0, 1), 0.0);
}

// In a straight tunnel the frame constrains the lateral and vertical position but not the
// axis: one degenerate direction, along x, and no information reported along it.
TEST(LioOdometry, StraightTunnelIsDegenerateAlongItsAxis) {
  const Frame f = frameAt(straightTunnel(), Vec3(15.0, 0.05, 0.3));
  LioOdometry lio(LioOdometryParams{});
  lio.reset(1);
  VehicleState truth = VehicleState::hover(Vec3(15.0, 0.05, 0.3), 2.5);
  ASSERT_EQ(lio.addFrame(0.0, f.normals, f.sigma, f.count, truth), Status::kOk);
  const LioFrameInfo& info = lio.lastFrame();
  EXPECT_GT(info.points, 3000);
  EXPECT_EQ(info.degenerate_directions, 1);
  EXPECT_GT(std::abs(info.eigenvectors.col(0).x()), 0.999);
  EXPECT_LT(info.eigenvalues(0), 1e-9 * info.eigenvalues(2));
  EXPECT_GT(info.eigenvalues(1), 0.01 * info.eigenvalues(2));
  OdometrySample o;
  ASSERT_TRUE(lio.poll(1.0, &o));
  EXPECT_EQ(o.degenerate_directions, 1);
  EXPECT_LT((o.position_information_W * Vec3::UnitX()).norm(), 1e-9);
  EXPECT_GT(o.position_information_W(1, 1), 1.0 / (2.0 * 0.01 * 0.01));  // floor-limited: ≈ 1/floor²
}

TEST(LioOdometry, RoomHasNoDegenerateDirection) {
  const Frame f = frameAt(room(), Vec3(0.2, 0.1, 1.0));
  LioOdometryParams p;
  LioOdometry lio(p);
  lio.reset(2);
  const VehicleState truth = VehicleState::hover(Vec3(0.2, 0.1, 1.0), 2.5);
  double max_err = 0.0;
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(lio.addFrame(0.1 * k, f.normals, f.sigma, f.count, truth), Status::kOk);
    EXPECT_EQ(lio.lastFrame().degenerate_directions, 0);
    EXPECT_EQ(lio.lastFrame().drift_W.norm(), 0.0);
    max_err = std::max(max_err, lio.lastFrame().position_error_W.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(lio.lastFrame().eigenvalues(0), 0.05 * lio.lastFrame().eigenvalues(2));
  EXPECT_LT(max_err, 5.0 * p.position_floor_m);  // bounded: registration noise only
}

// Tunnel, at rest for 10 s. Along the axis the error is what the IMU integrates: with only an
// initial velocity error it grows linearly (ratio 2 between 5 s and 10 s), with only the
// residual bias quadratically (ratio 4); with the defaults it grows past the lateral error,
// which stays at the registration's 1σ. A model that registered the axis, or dropped a term,
// fails one of these.
struct DriftRun {
  double axis_5 = 0, axis_10 = 0, lateral_max = 0, axis_2 = 0;
};
DriftRun runTunnel(const LioOdometryParams& p, std::uint64_t seed, const Frame& f) {
  LioOdometry lio(p);
  lio.reset(seed);
  const VehicleState truth = VehicleState::hover(Vec3(15.0, 0.05, 0.3), 2.5);
  DriftRun r;
  for (int k = 0; k <= 100; ++k) {
    lio.addFrame(0.1 * k, f.normals, f.sigma, f.count, truth);
    const Vec3 e = lio.lastFrame().position_error_W;
    r.lateral_max = std::max(r.lateral_max, std::max(std::abs(e.y()), std::abs(e.z())));
    if (k == 20) r.axis_2 = e.x();
    if (k == 50) r.axis_5 = e.x();
    if (k == 100) r.axis_10 = e.x();
  }
  return r;
}

TEST(LioOdometry, AxisErrorDriftsAsTheImuIntegratesLateralStaysBounded) {
  const Frame f = frameAt(straightTunnel(), Vec3(15.0, 0.05, 0.3));
  LioOdometryParams only_v;
  only_v.accel_bias_residual_m_s2 = only_v.accel_noise_density = only_v.attitude_std_rad = 0.0;
  only_v.velocity_std_m_s = 0.05;
  const DriftRun a = runTunnel(only_v, 4, f);
  EXPECT_NEAR(a.axis_10 / a.axis_5, 2.0, 1e-9);
  EXPECT_GT(std::abs(a.axis_10), 1e-3);
  LioOdometryParams only_b = only_v;
  only_b.velocity_std_m_s = 0.0;
  only_b.accel_bias_residual_m_s2 = 0.01;
  const DriftRun b = runTunnel(only_b, 4, f);
  EXPECT_NEAR(b.axis_10 / b.axis_5, 4.0, 1e-9);
  // Defaults, 24 seeds: the axis RMS grows (≈ T² once the bias dominates) and passes the
  // lateral 1σ many times over; the lateral error never leaves 5σ of the registration's.
  const LioOdometryParams def;
  double rms2 = 0, rms10 = 0, lat = 0;
  for (int seed = 0; seed < 24; ++seed) {
    const DriftRun r = runTunnel(def, 100 + seed, f);
    rms2 += r.axis_2 * r.axis_2 / 24;
    rms10 += r.axis_10 * r.axis_10 / 24;
    lat = std::max(lat, r.lateral_max);
  }
  EXPECT_GT(std::sqrt(rms10), 5.0 * std::sqrt(rms2));
  EXPECT_GT(std::sqrt(rms10), 10.0 * def.position_floor_m);
  EXPECT_LT(lat, 5.0 * def.position_floor_m * 1.01);
}

TEST(LioOdometry, SampleIsDeliveredAtStampPlusLatencyNotBefore) {
  const Frame f = frameAt(room(), Vec3(0.2, 0.1, 1.0));
  LioOdometryParams p;
  LioOdometry lio(p);
  lio.reset(3);
  const VehicleState truth = VehicleState::hover(Vec3(0.2, 0.1, 1.0), 2.5);
  ASSERT_EQ(lio.addFrame(1.0, f.normals, f.sigma, f.count, truth), Status::kOk);
  OdometrySample o;
  EXPECT_FALSE(lio.poll(1.0, &o));
  EXPECT_FALSE(lio.poll(1.0 + p.latency_s - 1e-6, &o));
  ASSERT_TRUE(lio.poll(1.0 + p.latency_s, &o));
  EXPECT_DOUBLE_EQ(o.t_s, 1.0);  // stamped at the frame end, not at delivery
  EXPECT_DOUBLE_EQ(o.attitude_std_rad, p.attitude_std_rad);
  EXPECT_FALSE(lio.poll(2.0, &o));
  EXPECT_EQ(lio.addFrame(1.0, f.normals, f.sigma, f.count, truth), Status::kInvalidInput);  // not after the last
  // Jittered latency: gamma with the mean, cut at the tail.
  p.latency_jitter = true;
  LioOdometry j(p);
  j.reset(4);
  double sum = 0, mx = 0;
  const int n = 400;
  for (int k = 0; k < n; ++k) {
    const double t = 0.1 * k;
    j.addFrame(t, f.normals, f.sigma, 0, truth);
    double lat = -1;
    for (int s = 0; s <= 80; ++s)
      if (j.poll(t + 1e-3 * s, &o)) {
        lat = 1e-3 * s;
        break;
      }
    ASSERT_GE(lat, 0.0);
    sum += lat;
    mx = std::max(mx, lat);
  }
  EXPECT_NEAR(sum / n, p.latency_s, 0.004);  // 1 ms polling grid, 400 draws
  EXPECT_LE(mx, p.latency_tail_s + 1e-3);
  EXPECT_GT(mx, 0.05);
}

TEST(LioOdometry, NoReturnsMeansEveryDirectionDrifts) {
  LioOdometry lio(LioOdometryParams{});
  lio.reset(5);
  const Eigen::Matrix3Xd n(3, 0);
  const Eigen::VectorXd s(0);
  ASSERT_EQ(lio.addFrame(0.0, n, s, 0, VehicleState::hover(Vec3::Zero(), 2.5)), Status::kOk);
  EXPECT_EQ(lio.lastFrame().degenerate_directions, 3);
  LioOdometryParams bad;
  bad.latency_s = 0.1;
  bad.latency_tail_s = 0.05;
  EXPECT_THROW(LioOdometry{bad}, ConfigError);
}

}  // namespace
}  // namespace dapcf
