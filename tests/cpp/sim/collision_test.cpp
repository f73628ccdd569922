// Collision body (cylinder r = 0.195 m, h = 0.12 m) against each wall type: touching is reported
// with time, place and depth; 1 cm clear is not.
#include "dapcf/sim/collision.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

std::shared_ptr<World> wallRoomWithBox() {
  RoomSpec r;
  r.has_ceiling = true;
  r.ceiling_z_m = 1.2;
  r.walls.push_back(WallSpec{});  // y = 0
  BoxSpec b;
  b.min_m = Vec3(2, 2, 0);
  b.max_m = Vec3(3, 3, 0.6);
  r.boxes.push_back(b);
  return std::make_shared<World>(r);
}

std::shared_ptr<World> tunnel() {
  TunnelSpec t;
  t.pieces[0].length_m = 3.6;
  return std::make_shared<World>(t);
}

VehicleState at(const Vec3& p, const Vec4& q = Vec4(1, 0, 0, 0)) {
  VehicleState s = VehicleState::hover(p, 2.5);
  s.q_WB = q;
  return s;
}

TEST(Collision, TouchingEachWallTypeIsDetectedOneCentimetreClearIsNot) {
  VehicleParams vp;
  const double r = vp.collision_radius_m, hh = 0.5 * vp.collision_height_m;
  struct Case {
    std::shared_ptr<World> w;
    Vec3 touching, clear, surface_dir;
  };
  const auto room = wallRoomWithBox();
  const auto tun = tunnel();
  const Case cases[] = {
      {room, Vec3(0, 0.6, hh - 0.003), Vec3(0, 0.6, hh + 0.01), Vec3(0, 0, -1)},            // floor
      {room, Vec3(0, 0.6, 1.2 - hh + 0.003), Vec3(0, 0.6, 1.2 - hh - 0.01), Vec3(0, 0, 1)},  // ceiling
      {room, Vec3(0, r - 0.003, 0.6), Vec3(0, r + 0.01, 0.6), Vec3(0, -1, 0)},             // room wall
      {room, Vec3(2.5, 2.5, 0.6 + hh - 0.003), Vec3(2.5, 2.5, 0.6 + hh + 0.01), Vec3(0, 0, -1)},  // box top
      {room, Vec3(2.0 - r + 0.003, 2.5, 0.3), Vec3(2.0 - r - 0.01, 2.5, 0.3), Vec3(1, 0, 0)},      // box side
      {tun, Vec3(1.8, 0.3 - r + 0.003, 0.3), Vec3(1.8, 0.3 - r - 0.01, 0.3), Vec3(0, 1, 0)},       // tunnel left
      {tun, Vec3(1.8, -0.3 + r - 0.003, 0.3), Vec3(1.8, -0.3 + r + 0.01, 0.3), Vec3(0, -1, 0)},    // tunnel right
      {tun, Vec3(1.8, 0.0, 0.6 - hh + 0.003), Vec3(1.8, 0.0, 0.6 - hh - 0.01), Vec3(0, 0, 1)},     // tunnel ceiling
  };
  int i = 0;
  for (const Case& c : cases) {
    CollisionChecker cc(c.w, vp);
    CollisionReport rep;
    cc.step(0.5, at(c.clear), &rep);
    EXPECT_FALSE(rep.collided) << "case " << i;
    EXPECT_NEAR(cc.clearance(c.clear, Vec4(1, 0, 0, 0)), 0.01, 1e-3) << "case " << i;
    cc.step(1.25, at(c.touching), &rep);
    ASSERT_TRUE(rep.collided) << "case " << i;
    EXPECT_NEAR(rep.penetration_m, 0.003, 3e-4) << "case " << i;
    EXPECT_DOUBLE_EQ(rep.t_s, 1.25);
    // The deepest point lies on the side of the body facing the surface, and the normal points back.
    EXPECT_GT((rep.point_W - c.touching).normalized().dot(c.surface_dir), 0.2) << "case " << i;
    EXPECT_LT(rep.normal_W.dot(c.surface_dir), -0.9) << "case " << i;
    EXPECT_TRUE(cc.collided());
    EXPECT_DOUBLE_EQ(cc.firstContact().t_s, 1.25);
    ++i;
  }
}

TEST(Collision, SkippingFarPatchesGivesTheNearestSampleExactly) {
  // Random poses near walls, box edges and the tunnel and far from them, any attitude:
  // clearance() equals the minimum over every body sample although it evaluates only the
  // patches that can hold it. Far from every surface too: a centre-distance-minus-bound figure
  // underestimates a level body's clearance by up to its half-diagonal.
  VehicleParams vp;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int far = 0;
  for (const auto& w : {wallRoomWithBox(), tunnel()}) {
    CollisionChecker cc(w, vp);
    for (int trial = 0; trial < 400; ++trial) {
      const Vec3 p = w->hasTunnel() ? Vec3(1.8 + u(rng), 0.2 * u(rng), 0.3 + 0.25 * u(rng))
                                    : Vec3(2.0 + 0.4 * u(rng), 2.0 + 0.4 * u(rng), 0.45 + 0.45 * u(rng));
      const Vec4 q = Vec4(u(rng), u(rng), u(rng), u(rng)).normalized();
      const Mat3 R = rotationFromWxyz(Vec4(q.normalized()));  // as clearance() does, to the last bit
      double brute = std::numeric_limits<double>::infinity();
      for (const Vec3& s : cc.samples()) brute = std::min(brute, w->signedDistance(p + R * s));
      const double c = cc.clearance(p, q);
      const double bound = std::hypot(vp.collision_radius_m, 0.5 * vp.collision_height_m);
      EXPECT_EQ(c, brute) << "trial " << trial;
      if (w->signedDistance(p) > bound + 0.01) ++far;
    }
  }
  EXPECT_GT(far, 50);  // the poses reach beyond the old broad phase's radius
}

TEST(Collision, StepReportsTheClearanceItFound) {
  VehicleParams vp;
  const auto room = wallRoomWithBox();
  CollisionChecker cc(room, vp);
  EXPECT_TRUE(std::isnan(cc.lastClearance()));
  const Vec3 p(0.0, 1.0, 0.5 * vp.collision_height_m + 0.3);  // level, 0.3 m above the floor
  CollisionReport rep;
  cc.step(0.1, at(p, Vec4(1, 0, 0, 0)), &rep);
  EXPECT_EQ(cc.lastClearance(), cc.clearance(p, Vec4(1, 0, 0, 0)));
  EXPECT_NEAR(cc.lastClearance(), room->signedDistance(p) - 0.5 * vp.collision_height_m, 1e-9);
}

TEST(Collision, TiltedBodyReachesLowerAndFirstContactIsLatched) {
  VehicleParams vp;
  const auto room = wallRoomWithBox();
  CollisionChecker cc(room, vp);
  const double tilt = 0.5;  // rad roll
  const Vec4 q = quatFromRotationVector(Vec3(tilt, 0, 0));
  const double lowest = vp.collision_radius_m * std::sin(tilt) + 0.5 * vp.collision_height_m * std::cos(tilt);
  CollisionReport rep;
  cc.step(1.0, at(Vec3(0, 1.0, lowest + 0.01), q), &rep);
  EXPECT_FALSE(rep.collided);
  cc.step(2.0, at(Vec3(0, 1.0, lowest - 0.004), q), &rep);
  EXPECT_TRUE(rep.collided);
  EXPECT_NEAR(rep.penetration_m, 0.004, 5e-4);
  cc.step(3.0, at(Vec3(0, 1.0, lowest - 0.02), q), &rep);
  EXPECT_DOUBLE_EQ(cc.firstContact().t_s, 2.0);
  EXPECT_NEAR(cc.maxPenetration(), 0.02, 1e-3);
  cc.reset();
  EXPECT_FALSE(cc.collided());
  VehicleState bad = at(Vec3(0, 1, 1));
  bad.p_W.x() = kNaN;
  EXPECT_EQ(cc.step(4.0, bad, &rep), Status::kInvalidInput);
  EXPECT_FALSE(rep.collided);
}

}  // namespace
}  // namespace dapcf
