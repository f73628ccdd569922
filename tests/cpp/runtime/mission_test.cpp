#include "dapcf/runtime/mission.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

TEST(Mission, RestToRestStartsAndEndsAtRest) {
  const PolynomialTrajectory tr = restToRest(Vec3(0, 0, 0.15), Vec3(0, 0, 0.3), 2.0, 1.0, 0.2);
  FlatOutput a = tr.sample(1.0), m = tr.sample(2.0), b = tr.sample(3.0);
  EXPECT_LT((a.p - Vec3(0, 0, 0.15)).norm(), 1e-12);
  EXPECT_LT(a.v.norm() + a.a.norm(), 1e-12);
  EXPECT_LT((b.p - Vec3(0, 0, 0.3)).norm(), 1e-12);
  EXPECT_LT(b.v.norm() + b.a.norm(), 1e-9);
  EXPECT_NEAR(m.p.z(), 0.225, 1e-12);           // symmetric about the middle
  EXPECT_NEAR(m.v.z(), 1.875 * 0.15 / 2.0, 1e-12);  // quintic peak speed = 1.875 × mean
  EXPECT_DOUBLE_EQ(tr.yaw(), 0.2);
}

TEST(Mission, TunnelGeometryPutsStartBeforeEntryAndGoalBeyondExit) {
  TunnelSpec spec;  // straight 3.6 × 0.6 × 0.6 m along +x from the origin
  World w(spec);
  MissionParams p;
  const MissionGeometry g = tunnelMissionGeometry(*w.corridor(), p);
  EXPECT_NEAR(g.start_W.x(), -0.6, 1e-9);
  EXPECT_NEAR(g.start_W.z(), 0.3, 1e-9);
  EXPECT_NEAR(g.ground_start_W.z(), 0.15, 1e-9);
  EXPECT_NEAR(g.goal_W.x(), 3.6 + 0.6, 1e-9);
  EXPECT_NEAR(g.tunnel_length_m, 3.6, 1e-9);
  p.takeoff_height_m = 0.5;  // above the centre line
  EXPECT_THROW(tunnelMissionGeometry(*w.corridor(), p), ConfigError);
}

TEST(Mission, ParamsNameTheField) {
  MissionParams p;
  p.odometry_timeout_s = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "odometry_timeout_s");
  }
}

}  // namespace
}  // namespace dapcf
