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

// The goal area: beyond the exit face, around the goal along the exit axis and across it, from
// the ground to above the goal; the tube's declared exit end inside its cross-section less a
// voxel; none when its half-width is 0.
TEST(Mission, GoalAreaLiesBeyondTheExitAroundTheGoal) {
  TunnelSpec spec;  // straight 3.6 × 0.6 × 0.6 m along +x from the origin
  World w(spec);
  MissionParams p;  // goal 0.6 m beyond the exit; declared: half-width 0.4 m, the tube's last 0.5 m
  EXPECT_TRUE(tunnelGoalArea(*w.corridor(), tunnelMissionGeometry(*w.corridor(), p), p).empty());  // none by default
  p.goal_free_half_width_m = 0.4;
  p.exit_free_length_m = 0.5;
  const MissionGeometry g = tunnelMissionGeometry(*w.corridor(), p);
  const GoalArea a = tunnelGoalArea(*w.corridor(), g, p);
  ASSERT_FALSE(a.empty());
  MissionParams none = p;  // the area beyond the exit only
  none.exit_free_length_m = 0.0;
  EXPECT_TRUE(a.contains(g.goal_W));
  EXPECT_TRUE(tunnelGoalArea(*w.corridor(), g, none).contains(Vec3(3.61, 0.0, 0.3)));  // past the face
  EXPECT_FALSE(tunnelGoalArea(*w.corridor(), g, none).contains(Vec3(3.59, 0.0, 0.3)));  // inside the tube
  EXPECT_FALSE(a.contains(Vec3(3.59, 0.29, 0.3)));          // inside the tube, at its wall
  EXPECT_TRUE(a.contains(Vec3(4.59, 0.39, 0.03)));          // far corner, near the ground
  EXPECT_FALSE(a.contains(Vec3(4.61, 0.0, 0.3)));           // past goal + 0.4
  EXPECT_FALSE(a.contains(Vec3(4.2, 0.41, 0.3)));           // beside it
  EXPECT_FALSE(a.contains(Vec3(4.2, -0.41, 0.3)));
  EXPECT_FALSE(a.contains(Vec3(4.2, 0.0, 0.01)));           // the ground
  EXPECT_TRUE(a.contains(Vec3(4.2, 0.0, 0.69)));
  EXPECT_FALSE(a.contains(Vec3(4.2, 0.0, 0.71)));           // above goal + 0.4
  const GoalArea outside = tunnelGoalArea(*w.corridor(), g, none);
  EXPECT_NEAR((outside.boundsMin() - Vec3(3.6, -0.4, 0.02)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((outside.boundsMax() - Vec3(4.6, 0.4, 0.7)).norm(), 0.0, 1e-9);
  EXPECT_FALSE(tunnelGoalArea(*w.corridor(), g, none).contains(Vec3(3.4, 0.0, 0.3)));  // no tube part
  // The tube's exit end (0.5 m declared): inside the cross-section less a voxel, its last 0.5 m only.
  const GoalArea& ae = a;
  EXPECT_TRUE(ae.contains(Vec3(3.4, 0.0, 0.3)));
  EXPECT_TRUE(ae.contains(Vec3(3.11, 0.24, 0.54)));
  EXPECT_FALSE(ae.contains(Vec3(3.09, 0.0, 0.3)));           // more than 0.5 m before the exit
  EXPECT_FALSE(ae.contains(Vec3(3.4, 0.26, 0.3)));           // within 5 cm of a wall
  EXPECT_FALSE(ae.contains(Vec3(3.4, 0.0, 0.04)));           // of the floor
  EXPECT_FALSE(ae.contains(Vec3(3.4, 0.0, 0.56)));           // of the ceiling
  EXPECT_TRUE(ae.contains(g.goal_W));
  EXPECT_NEAR(ae.boundsMin().x(), 3.1, 1e-9);
  EXPECT_NEAR(ae.boundsMin().y(), -0.4, 1e-9);
  EXPECT_NEAR(ae.boundsMax().z(), 0.7, 1e-9);
  p.goal_free_half_width_m = 0.0;
  EXPECT_TRUE(tunnelGoalArea(*w.corridor(), g, p).empty());
  EXPECT_FALSE(tunnelGoalArea(*w.corridor(), g, p).contains(g.goal_W));

  // A curved exit: the area turns with the exit axis.
  TunnelSpec curved;
  TunnelPiece arc;
  arc.kind = PieceKind::kArc;
  arc.radius_m = 2.0;
  arc.angle_deg = 90.0;  // left turn: the exit axis is +y
  curved.pieces = {arc};
  World wc(curved);
  MissionParams q;
  q.goal_free_half_width_m = 0.4;
  q.exit_free_length_m = 0.0;
  const MissionGeometry gc = tunnelMissionGeometry(*wc.corridor(), q);
  const GoalArea ac = tunnelGoalArea(*wc.corridor(), gc, q);
  const Vec3 exit = wc.corridor()->exitPoint();
  EXPECT_NEAR(ac.axis_W.y(), 1.0, 1e-9);
  EXPECT_TRUE(ac.contains(gc.goal_W));
  EXPECT_TRUE(ac.contains(exit + Vec3(0.39, 0.9, 0.0)));   // across the axis is along x now
  EXPECT_FALSE(ac.contains(exit + Vec3(0.0, -0.05, 0.0))); // inside the tube
  EXPECT_FALSE(ac.contains(exit + Vec3(0.9, 0.39, 0.0)));
  for (double s = 0.0; s < wc.tunnelLength() - 0.01; s += 0.05)  // nothing of the tube's inside
    EXPECT_FALSE(ac.contains(wc.corridor()->centerlinePoint(s))) << s;
  // Its exit end follows the arc (the tangent line at the exit would cut the outer wall).
  q.exit_free_length_m = 1.0;
  const GoalArea ace = tunnelGoalArea(*wc.corridor(), gc, q);
  const Corridor& cc = *wc.corridor();
  const double Lc = cc.length();
  for (double s = Lc - 0.95; s < Lc; s += 0.1) {
    const CorridorFrame f = cc.frameAt(s);
    const Vec3 mid = cc.centerlinePoint(s);
    EXPECT_TRUE(ace.contains(mid)) << s;
    EXPECT_TRUE(ace.contains(mid + 0.24 * f.lateral)) << s;
    EXPECT_FALSE(ace.contains(mid + 0.26 * f.lateral)) << s;
    EXPECT_FALSE(ace.contains(mid - 0.26 * f.lateral)) << s;
  }
  EXPECT_FALSE(ace.contains(cc.centerlinePoint(Lc - 1.05)));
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
