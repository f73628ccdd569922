// The simulated vehicle's realistic perception: a Mid-360 frame taken by the LiDAR loop sweeps
// over the vehicle's recorded true states (a moving vehicle's frame is distorted exactly as its
// motion says), and with odometry_source lio the odometry is one LIO sample per frame, delivered
// by step() at the frame end plus the latency and not before.
#include "dapcf/runtime/simulated_vehicle.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

std::shared_ptr<World> tunnel() {
  TunnelSpec t;
  t.pieces[0].length_m = 12.0;
  return std::make_shared<World>(t);
}

SimulatedVehicleParams realistic() {
  SimulatedVehicleParams p;
  p.aero_enabled = false;
  p.lidar.model = LidarModel::kMid360;
  p.lidar.mid360.decimation = 20;  // 1000 points a frame: enough here, and fast
  p.lidar.mid360.range_noise_near_m = p.lidar.mid360.range_noise_far_m = 0.0;
  p.lidar.mid360.angular_noise_deg = 0.0;
  p.lidar.report_no_return = false;
  p.odometry_source = OdometrySource::kLio;
  return p;
}

TEST(SimulatedVehiclePerception, OwnLoopFrameSweepsTheRecordedTrueStates) {
  const VehicleParams vp;
  VehicleState init = VehicleState::hover(Vec3(3.0, 0.0, 0.3), vp.hoverThrustPerRotorN());
  init.v_W = Vec3(2.0, 0.0, 0.0);
  init.w_B = Vec3(0.0, 0.0, 1.0);
  const auto w = tunnel();
  SimulatedVehicle sv(w, vp, realistic(), init, LidarStepping::kOwnLoop);
  sv.reset(1);
  EXPECT_DOUBLE_EQ(sv.scanLoopRateHz(), 10.0);
  EXPECT_EQ(sv.maxScanPoints(), 1000);
  StateHistory mine(400);
  mine.push(0.0, sv.simulator().state());
  VehicleFeedback fb;
  for (int k = 1; k <= 200; ++k) {
    ASSERT_EQ(sv.step(1e-3 * k, &fb), Status::kOk);
    mine.push(sv.simulator().time(), fb.truth);
  }
  LidarScan scan;
  scan.points_B.resize(3, sv.maxScanPoints());
  scan.ranges_m.resize(sv.maxScanPoints());
  scan.point_t_s.resize(sv.maxScanPoints());
  VehicleState now;
  mine.at(0.2, &now);
  ASSERT_EQ(sv.scanAt(0.2, now, &scan), Status::kOk);
  ASSERT_GT(scan.count, 500);
  double own = 0.0, one_pose = 0.0;
  for (int i = 0; i < scan.count; ++i) {
    VehicleState si;
    mine.at(scan.point_t_s(i), &si);
    own = std::max(own, std::abs(w->signedDistance(si.p_W + rotationFromWxyz(si.q_WB) * scan.points_B.col(i))));
    one_pose = std::max(one_pose, std::abs(w->signedDistance(now.p_W + rotationFromWxyz(now.q_WB) * scan.points_B.col(i))));
  }
  EXPECT_LT(own, 1e-6);
  EXPECT_GT(one_pose, 0.05);
}

// In-step LiDAR: frames at 0.001, 0.1, 0.2, … ; each LIO sample stamped at its frame end comes
// out of step() at the first physics step at or after stamp + latency, never earlier, and the
// sensor suite's 100 Hz truth-plus-noise odometry no longer arrives.
TEST(SimulatedVehiclePerception, LioSamplesArriveOncePerFrameAfterTheLatency) {
  const VehicleParams vp;
  const VehicleState init = VehicleState::hover(Vec3(6.0, 0.0, 0.3), vp.hoverThrustPerRotorN());
  const SimulatedVehicleParams p = realistic();
  SimulatedVehicle sv(tunnel(), vp, p, init, LidarStepping::kInStep);
  sv.reset(2);
  VehicleFeedback fb;
  int samples = 0, frames = 0;
  for (int k = 1; k <= 999; ++k) {
    const double t = 1e-3 * k;
    ASSERT_EQ(sv.step(t, &fb), Status::kOk);
    frames += fb.has_scan;
    if (!fb.sensors.has_odometry) continue;
    ++samples;
    const OdometrySample& o = fb.sensors.odometry;
    EXPECT_GE(t + 1e-9, o.t_s + p.lio.latency_s);          // not before its availability
    EXPECT_LT(t, o.t_s + p.lio.latency_s + 1e-3 + 1e-9);    // delivered at the first step after
    EXPECT_EQ(o.degenerate_directions, 1);                  // the tunnel's axis
    EXPECT_TRUE(o.position_information_W.allFinite());
  }
  EXPECT_EQ(frames, 10);
  EXPECT_EQ(samples, 10);  // one per frame (the last frame's sample, at 0.9 s, is due at 0.925 s)
  SimulatedVehicleParams bad = p;
  bad.lidar_enabled = false;
  EXPECT_THROW(SimulatedVehicle(tunnel(), vp, bad, init), ConfigError);
}

}  // namespace
}  // namespace dapcf
