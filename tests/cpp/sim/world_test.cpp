// World geometry against closed-form answers in each paper preset, a contraction, openings,
// rooms and boxes; validation errors naming the field.
#include "dapcf/sim/world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <random>
#include <sstream>
#include <vector>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

constexpr double kPi = 3.14159265358979323846;

TunnelSpec straight() {
  TunnelSpec t;
  t.name = "straight";
  t.pieces[0].length_m = 3.6;
  return t;
}

TunnelSpec sloped() {
  TunnelSpec t = straight();
  t.name = "sloped";
  ProfilePoint a, b, c;
  a.s_m = 0.0;
  b.s_m = 1.8;
  b.height_m = 1.2;
  c.s_m = 3.6;
  t.profile = {a, b, c};
  return t;
}

TunnelSpec curved() {
  TunnelSpec t;
  t.name = "curved";
  t.pieces[0].kind = PieceKind::kArc;
  t.pieces[0].radius_m = 2.0;
  t.pieces[0].angle_deg = 103.13;
  t.pieces[0].turn = TurnDirection::kLeft;
  return t;
}

RoomSpec wallRoom() {
  RoomSpec r;
  r.has_ceiling = true;
  r.ceiling_z_m = 1.2;
  WallSpec w;
  r.walls.push_back(w);  // plane y = 0, free at y > 0
  return r;
}

std::string fieldOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.field();
  }
  return "<no error>";
}

TEST(World, StraightTunnelSignedDistanceAndRays) {
  const World w(straight());
  EXPECT_NEAR(w.signedDistance(Vec3(1.8, 0.1, 0.2)), 0.2, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(1.8, 0.0, 0.3)), 0.3, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(1.8, 0.5, 0.3)), -0.2, 1e-12);  // inside the solid beside the left wall
  EXPECT_NEAR(w.signedDistance(Vec3(1.8, 0.5, 0.9)), -std::hypot(0.2, 0.3), 1e-12);  // wall–ceiling corner
  EXPECT_NEAR(w.signedDistance(Vec3(-0.5, 1.0, 1.0)), 0.5, 1e-12);  // facing the entry face
  EXPECT_NEAR(w.signedDistance(Vec3(-0.5, 0.0, 0.3)), 0.3, 1e-12);  // facing the mouth: ground is nearer
  EXPECT_NEAR(w.signedDistance(Vec3(0.05, 0.0, 0.3)), 0.3, 1e-12);  // just inside: no entry "cap"

  RayHit h = w.raycast(Vec3(1.8, 0, 0.3), Vec3(0, 1, 0), 10.0);
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.distance_m, 0.3, 1e-9);
  EXPECT_NEAR(h.normal_W.y(), -1.0, 1e-9);
  h = w.raycast(Vec3(1.8, 0, 0.3), Vec3(0, 0, -1), 10.0);
  EXPECT_NEAR(h.distance_m, 0.3, 1e-9);
  EXPECT_NEAR(h.normal_W.z(), 1.0, 1e-9);
  h = w.raycast(Vec3(1.8, 0, 0.3), Vec3(1, 0, -0.5), 10.0);
  EXPECT_NEAR(h.distance_m, 0.3 * std::sqrt(1.25) / 0.5, 1e-9);
  EXPECT_FALSE(w.raycast(Vec3(1.8, 0, 0.3), Vec3(1, 0, 0), 10.0).hit);  // out of the open exit
  h = w.raycast(Vec3(-1.0, 0.5, 0.3), Vec3(1, 0, 0), 10.0);            // the entry face beside the mouth
  EXPECT_NEAR(h.distance_m, 1.0, 1e-9);

  EXPECT_NEAR(w.tunnelLength(), 3.6, 1e-12);
  EXPECT_TRUE(w.centerlinePoint(1.0).isApprox(Vec3(1.0, 0.0, 0.3)));
  EXPECT_TRUE(w.entryPoint().isApprox(Vec3(0, 0, 0.3)));
  EXPECT_TRUE(w.exitPoint().isApprox(Vec3(3.6, 0, 0.3)));
  const TunnelCoords c = w.project(Vec3(2.0, -0.1, 0.4));
  EXPECT_NEAR(c.s_m, 2.0, 1e-12);
  EXPECT_NEAR(c.lateral_m, -0.1, 1e-12);
  EXPECT_NEAR(c.height_m, 0.4, 1e-12);
  EXPECT_NEAR(c.vertical_offset_m, 0.1, 1e-12);
  const Aabb b = w.bounds();
  EXPECT_TRUE(b.min_m.isApprox(Vec3(0, -0.3, 0)));
  EXPECT_TRUE(b.max_m.isApprox(Vec3(3.6, 0.3, 0.6)));
}

TEST(World, SurfacesAndCrossSectionInsideTheTube) {
  const World w(straight());
  LocalSurfaces ls;
  w.surfaces(Vec3(1.8, 0.1, 0.2), 3.0, &ls);
  ASSERT_EQ(ls.count, 4);  // floor, ceiling, left, right; the ground plane is not repeated
  int floors = 0;
  for (int i = 0; i < ls.count; ++i) floors += ls.patch[static_cast<std::size_t>(i)].kind == SurfaceKind::kFloor;
  EXPECT_EQ(floors, 1);
  const CrossSectionDistances cs = w.crossSection(Vec3(1.8, 0.1, 0.2), 3.0);
  EXPECT_NEAR(cs.floor_m, 0.2, 1e-12);
  EXPECT_NEAR(cs.ceiling_m, 0.4, 1e-12);
  EXPECT_NEAR(cs.left_m, 0.2, 1e-12);
  EXPECT_NEAR(cs.right_m, 0.4, 1e-12);
  Vec3 q, n;
  w.nearestSurface(Vec3(1.8, 0.25, 0.3), &q, &n);
  EXPECT_TRUE(q.isApprox(Vec3(1.8, 0.3, 0.3), 1e-6));
  EXPECT_TRUE(n.isApprox(Vec3(0, -1, 0), 1e-6));
}

TEST(World, SlopedTunnelCeilingRisesAndFalls) {
  const World w(sloped());
  EXPECT_NEAR(w.crossSectionSize(0.9).y(), 0.9, 1e-12);
  EXPECT_NEAR(w.crossSectionSize(1.8).y(), 1.2, 1e-12);
  EXPECT_NEAR(w.crossSectionSize(3.0).y(), 0.8, 1e-12);
  // Distance to the tilted ceiling plane h(s) = 0.6 + s/3 at s = 0.9, 0.1 m below it.
  EXPECT_NEAR(w.signedDistance(Vec3(0.9, 0, 0.8)), 0.1 / std::sqrt(1.0 + 1.0 / 9.0), 1e-12);
  const RayHit h = w.raycast(Vec3(0.9, 0, 0.45), Vec3(0, 0, 1), 10.0);
  EXPECT_NEAR(h.distance_m, 0.45, 1e-9);
  EXPECT_NEAR(w.centerlinePoint(1.8).z(), 0.6, 1e-12);
}

TEST(World, CurvedTunnelAnalyticAndMesh) {
  const World w(curved());
  EXPECT_NEAR(w.tunnelLength(), 2.0 * 103.13 * kPi / 180.0, 1e-12);
  const double a = -kPi / 4.0;  // 45° into the arc, seen from the centre (0, 2)
  const Vec3 p(2.1 * std::cos(a), 2.0 + 2.1 * std::sin(a), 0.2);
  EXPECT_NEAR(w.signedDistance(p), 0.2, 1e-12);  // outer (right) wall at radius 2.3
  const TunnelCoords c = w.project(p);
  EXPECT_NEAR(c.s_m, 2.0 * kPi / 4.0, 1e-12);
  EXPECT_NEAR(c.lateral_m, -0.1, 1e-12);
  const Vec3 on(2.0 * std::cos(a), 2.0 + 2.0 * std::sin(a), 0.3);
  const RayHit h = w.raycast(on, Vec3(std::cos(a), std::sin(a), 0.0), 10.0);  // radially out
  ASSERT_TRUE(h.hit);
  EXPECT_NEAR(h.distance_m, 0.3, 2e-4);  // 1° facets: sagitta ≤ 0.1 mm
  const RayHit hi = w.raycast(on, -Vec3(std::cos(a), std::sin(a), 0.0), 10.0);
  EXPECT_NEAR(hi.distance_m, 0.3, 2e-4);
  EXPECT_TRUE(w.centerlineTangent(0.0).isApprox(Vec3(1, 0, 0)));
  const double ex = 103.13 * kPi / 180.0;
  EXPECT_TRUE(w.centerlineTangent(w.tunnelLength()).isApprox(Vec3(std::cos(ex), std::sin(ex), 0), 1e-9));
}

TEST(World, RightTurnArcProjectsOntoItsFrameAndBeyondItsEnd) {
  // The mirror of the left turn: centre on the right at (0, −2); left of the centre line is
  // outward. Checks the arc's frame signs and the extension along the end tangent.
  TunnelSpec spec = curved();
  spec.pieces[0].turn = TurnDirection::kRight;
  const World w(spec);
  const double a = kPi / 4.0;  // 45° into the arc, seen from the centre
  const Vec3 p(2.1 * std::cos(a), -2.0 + 2.1 * std::sin(a), 0.25);
  const TunnelCoords c = w.project(p);
  EXPECT_NEAR(c.s_m, 2.0 * kPi / 4.0, 1e-12);
  EXPECT_NEAR(c.lateral_m, 0.1, 1e-12);
  EXPECT_NEAR(w.signedDistance(p), 0.2, 1e-12);  // outer (left) wall at radius 2.3
  EXPECT_TRUE(w.centerlineTangent(c.s_m).isApprox(Vec3(std::sin(a), -std::cos(a), 0.0), 1e-12));
  // Beyond the exit: along the end tangent, offsets in the end frame.
  const double L = w.tunnelLength();
  const Vec3 t = w.centerlineTangent(L), lat = Vec3::UnitZ().cross(t);
  const Vec3 q = w.centerlinePoint(L) + 0.5 * t + 0.1 * lat;
  const TunnelCoords e = w.project(q);
  EXPECT_NEAR(e.s_m, L + 0.5, 1e-9);
  EXPECT_NEAR(e.lateral_m, 0.1, 1e-9);
}

TEST(World, ContractionFromAProfile) {
  TunnelSpec t;
  t.pieces[0].length_m = 4.0;
  ProfilePoint a, b, c;
  a.s_m = 0.0;
  a.width_m = 0.8;
  a.height_m = b.height_m = c.height_m = 1.0;
  b.s_m = 2.0;
  b.width_m = 0.5;
  c.s_m = 4.0;
  c.width_m = 0.8;
  t.profile = {a, b, c};
  const World w(t);
  // Half-width 0.4 − 0.075 s: distance from the centre line at s = 1 to that tilted wall line.
  EXPECT_NEAR(w.signedDistance(Vec3(1.0, 0.0, 0.5)), 0.325 / std::sqrt(1.0 + 0.075 * 0.075), 1e-12);
  EXPECT_NEAR(w.crossSectionSize(2.0).x(), 0.5, 1e-12);
  EXPECT_LT(w.signedDistance(Vec3(2.0, 0.3, 0.3)), 0.0);
  EXPECT_GT(w.signedDistance(Vec3(0.2, 0.3, 0.3)), 0.0);
  const RayHit h = w.raycast(Vec3(2.0, 0.0, 0.3), Vec3(0, 1, 0), 5.0);
  EXPECT_NEAR(h.distance_m, 0.25, 1e-9);
}

TEST(World, RayHitsLieOnTheSurfaceInEveryPreset) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const TunnelSpec& spec : {straight(), sloped(), curved()}) {
    const World w(spec);
    int hits = 0;
    for (int k = 0; k < 400; ++k) {
      const double s = 0.2 + (w.tunnelLength() - 0.4) * 0.5 * (1.0 + u(rng));
      const Vec3 o = w.centerlinePoint(s) + Vec3(0.0, 0.0, 0.1 * u(rng));
      const Vec3 d(u(rng), u(rng), u(rng));
      const RayHit h = w.raycast(o, d, 20.0);
      if (!h.hit) continue;
      ++hits;
      EXPECT_NEAR(w.signedDistance(h.point_W), 0.0, 2e-4) << spec.name;
      EXPECT_GE(h.distance_m, w.signedDistance(o) - 1e-9) << spec.name;  // never inside the free ball
      // The closest hit: the ray stays inside the free space all the way to it.
      const Vec3 dn = d.normalized();
      for (double t = 0.005; t < h.distance_m - 2e-3; t += 0.005)
        ASSERT_GT(w.signedDistance(o + t * dn), -1e-6) << spec.name << " passes a wall before its hit at " << t;
    }
    EXPECT_GT(hits, 300) << spec.name;
  }
}

TEST(World, SideOpeningLetsSpaceThrough) {
  TunnelSpec t = straight();
  OpeningSpec o;
  o.side = WallSide::kLeft;
  o.s_start_m = 1.0;
  o.s_end_m = 1.5;
  o.bottom_m = 0.1;
  o.top_m = 0.5;
  t.openings.push_back(o);
  const World w(t);
  EXPECT_GT(w.signedDistance(Vec3(1.25, 0.5, 0.3)), 0.0);   // in the hole's prism, outside the wall
  EXPECT_LT(w.signedDistance(Vec3(0.5, 0.5, 0.3)), 0.0);    // wall elsewhere
  EXPECT_FALSE(w.raycast(Vec3(1.25, 0, 0.3), Vec3(0, 1, 0), 10.0).hit);
  EXPECT_NEAR(w.raycast(Vec3(1.25, 0, 0.55), Vec3(0, 1, 0), 10.0).distance_m, 0.3, 1e-9);  // above it
  LocalSurfaces ls;
  w.surfaces(Vec3(1.25, 0.1, 0.3), 3.0, &ls);
  EXPECT_EQ(ls.count, 3);  // the left wall is missing
}

TEST(World, RoomsAndBoxes) {
  RoomSpec r = wallRoom();
  BoxSpec b;
  b.min_m = Vec3(1, 1, 0);
  b.max_m = Vec3(2, 2, 0.6);
  r.boxes.push_back(b);
  const World w(r);
  EXPECT_NEAR(w.signedDistance(Vec3(0, 0.3, 0.2)), 0.2, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(0, 0.3, 1.0)), 0.2, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(0, 0.1, 0.6)), 0.1, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(1.5, 1.5, 1.0)), 0.2, 1e-12);  // ceiling is nearer than the box
  EXPECT_NEAR(w.signedDistance(Vec3(1.5, 1.5, 0.7)), 0.1, 1e-12);
  EXPECT_NEAR(w.signedDistance(Vec3(1.5, 1.5, 0.5)), -0.1, 1e-12);
  RayHit h = w.raycast(Vec3(1.5, 1.5, 1.0), Vec3(0, 0, -1), 10.0);
  EXPECT_NEAR(h.distance_m, 0.4, 1e-12);
  EXPECT_NEAR(h.normal_W.z(), 1.0, 1e-12);
  h = w.raycast(Vec3(0, 0.3, 0.6), Vec3(0, -1, 0), 10.0);
  EXPECT_NEAR(h.distance_m, 0.3, 1e-12);
  const CrossSectionDistances cs = w.crossSection(Vec3(0, 0.3, 0.2), 3.0);
  EXPECT_NEAR(cs.floor_m, 0.2, 1e-12);
  EXPECT_NEAR(cs.ceiling_m, 1.0, 1e-12);
  EXPECT_NEAR(cs.right_m, 0.3, 1e-12);
  EXPECT_TRUE(std::isinf(cs.left_m));
  LocalSurfaces ls;
  w.surfaces(Vec3(1.5, 1.5, 0.8), 3.0, &ls);
  int floors = 0;
  for (int i = 0; i < ls.count; ++i) floors += ls.patch[static_cast<std::size_t>(i)].kind == SurfaceKind::kFloor;
  EXPECT_EQ(floors, 2);  // the room floor and the box top
}

TEST(World, ValidationNamesTheField) {
  TunnelSpec t = straight();
  t.width_m = 0.0;
  EXPECT_EQ(fieldOf([&] { World w(t); }), "width_m");
  t = curved();
  t.pieces[0].radius_m = 0.25;
  EXPECT_EQ(fieldOf([&] { World w(t); }), "pieces[0].radius_m");
  t = straight();
  t.pieces[0].length_m = -1.0;
  EXPECT_EQ(fieldOf([&] { World w(t); }), "pieces[0].length_m");
  t = sloped();
  t.profile[1].s_m = 0.0;
  EXPECT_EQ(fieldOf([&] { World w(t); }), "profile[1].s_m");
  t = sloped();
  t.profile[2].width_m = -0.6;
  EXPECT_EQ(fieldOf([&] { World w(t); }), "profile[2].width_m");
  // Self-intersecting: a 270° loop brings the last straight back across the first.
  t = straight();
  t.pieces[0].length_m = 3.0;
  TunnelPiece loop;
  loop.kind = PieceKind::kArc;
  loop.radius_m = 1.0;
  loop.angle_deg = 270.0;
  TunnelPiece back;
  back.length_m = 3.0;
  t.pieces.push_back(loop);
  t.pieces.push_back(back);
  try {
    World w(t);
    FAIL() << "accepted a self-intersecting tunnel";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "pieces");
    EXPECT_NE(std::string(e.what()).find("self-intersecting"), std::string::npos);
  }
  TunnelPiece slope;
  slope.kind = PieceKind::kSloped;
  slope.length_m = 1.0;
  EXPECT_EQ(fieldOf([&] { slope.validate(); }), "rise_m");
  RoomSpec r = wallRoom();
  r.ceiling_z_m = -1.0;
  EXPECT_EQ(fieldOf([&] { World w(r); }), "ceiling_z_m");
  r = wallRoom();
  r.walls[0].normal = Vec3::Zero();
  EXPECT_EQ(fieldOf([&] { World w(r); }), "walls[0].normal");
}

TEST(World, SlopedPiecesClimbAndMitre) {
  TunnelSpec t = straight();
  t.pieces[0].length_m = 1.0;
  TunnelPiece up;
  up.kind = PieceKind::kSloped;
  up.length_m = 2.0;
  up.rise_m = 0.5;
  TunnelPiece flat;
  flat.length_m = 1.0;
  t.pieces = {t.pieces[0], up, flat};
  const World w(t);
  EXPECT_NEAR(w.tunnelLength(), 4.0, 1e-12);
  EXPECT_NEAR(w.centerlinePoint(4.0).z(), 0.5 + 0.3, 1e-12);
  // Halfway up the slope, 0.1 m above its floor (measured perpendicular to the slope).
  const double th = std::asin(0.25);
  const Vec3 foot(1.0 + std::cos(th), 0.0, std::sin(th));
  const Vec3 upv(-std::sin(th), 0.0, std::cos(th));
  EXPECT_NEAR(w.signedDistance(foot + 0.1 * upv), 0.1, 1e-12);
  const RayHit h = w.raycast(foot + 0.3 * upv, -upv, 5.0);
  EXPECT_NEAR(h.distance_m, 0.3, 1e-9);
}


// ------------------------------------------------------------------------------------------
// Golden checksums of every World query over six tunnels: they hash the exact bit patterns of
// the results, so a change meant to keep every flight the same (moving code between files or
// layers) shows that it did, down to the last rounding. They hold for one toolchain (GCC 12,
// -march=native with FMA contraction, glibc's libm): another compiler, CPU or libm may change
// the last bits, and then the values are re-recorded from a commit whose flights are known good
// (the failure message prints them).
// ------------------------------------------------------------------------------------------
#if defined(__x86_64__) && defined(__FMA__) && defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
constexpr bool kGoldenToolchain = true;
#else
constexpr bool kGoldenToolchain = false;
#endif

struct Fnv {
  std::uint64_t h = 1469598103934665603ULL;
  void add(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) {
      h ^= (v >> (8 * i)) & 0xffU;
      h *= 1099511628211ULL;
    }
  }
  void add(double d) {
    if (std::isnan(d)) d = kNaN;  // one NaN: its payload is not part of the result
    std::uint64_t v;
    std::memcpy(&v, &d, sizeof v);
    add(v);
  }
  void add(const Vec3& v) {
    for (int i = 0; i < 3; ++i) add(v(i));
  }
  void add(const Vec2& v) {
    add(v(0));
    add(v(1));
  }
};

struct WorldChecksums {
  std::uint64_t distance, surfaces, cross_section, projection, rays, centerline;
};

// Three draws in a fixed order: the order in which the arguments of Vec3(u(rng), u(rng),
// u(rng)) are evaluated is unspecified, and GCC evaluates them differently on x86-64 and aarch64.
Vec3 draw3(std::uniform_real_distribution<double>& u, std::mt19937_64& rng) {
  const double x = u(rng);
  const double y = u(rng);
  const double z = u(rng);
  return Vec3(x, y, z);
}

WorldChecksums checksums(const World& w, std::uint64_t seed, int n) {
  Fnv sd, sf, cs, pj, ry, cl;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Aabb b = w.bounds();
  const Vec3 lo = b.min_m - Vec3::Constant(0.5), hi = b.max_m + Vec3::Constant(0.5);
  const double L = w.tunnelLength();
  cl.add(b.min_m);
  cl.add(b.max_m);
  cl.add(static_cast<std::uint64_t>(w.meshTriangleCount()));
  cl.add(L);
  cl.add(w.entryPoint());
  cl.add(w.exitPoint());
  for (int i = 0; i < n; ++i) {
    // Half the points anywhere around the tube (mostly in its solid), half near the centre line
    // (in the tube, its walls and beyond its open ends).
    const double s = -0.5 + (L + 1.0) * 0.5 * (1.0 + u(rng));
    cl.add(w.centerlinePoint(s));
    cl.add(w.centerlineTangent(s));
    cl.add(w.crossSectionSize(s));
    Vec3 p;
    if (i % 2 == 0) {
      for (int k = 0; k < 3; ++k) p(k) = lo(k) + (hi(k) - lo(k)) * 0.5 * (1.0 + u(rng));
    } else {
      p = w.centerlinePoint(s) + 0.6 * draw3(u, rng);
    }
    sd.add(w.signedDistance(p));
    LocalSurfaces ls;
    w.surfaces(p, 3.0, &ls);
    sf.add(static_cast<std::uint64_t>(ls.count));
    for (int k = 0; k < ls.count; ++k) {
      const SurfacePatch& sp = ls.patch[static_cast<std::size_t>(k)];
      sf.add(sp.normal);
      sf.add(sp.distance_m);
      sf.add(static_cast<std::uint64_t>(sp.kind));
    }
    const CrossSectionDistances c = w.crossSection(p, 3.0);
    for (double d : {c.floor_m, c.ceiling_m, c.left_m, c.right_m}) cs.add(d);
    cs.add(c.tangent);
    cs.add(c.lateral);
    cs.add(c.up);
    const TunnelCoords tc = w.project(p);
    for (double d : {tc.s_m, tc.lateral_m, tc.height_m, tc.vertical_offset_m}) pj.add(d);
    const RayHit h = w.raycast(p, draw3(u, rng), 20.0);
    ry.add(static_cast<std::uint64_t>(h.hit));
    ry.add(h.distance_m);
    ry.add(h.point_W);
    ry.add(h.normal_W);
  }
  return {sd.h, sf.h, cs.h, pj.h, ry.h, cl.h};
}

// A centre line with every kind of piece and junction: straight into a left arc, a climb, a
// right arc and a straight exit, a varying cross-section and an opening on each side.
TunnelSpec compound() {
  TunnelSpec t;
  t.name = "compound";
  t.entry_m = Vec3(0.5, -0.2, 0.1);
  t.heading_deg = 30.0;
  TunnelPiece a, b, c, d, e;
  a.length_m = 1.0;
  b.kind = PieceKind::kArc;
  b.radius_m = 1.5;
  b.angle_deg = 60.0;
  b.turn = TurnDirection::kLeft;
  c.kind = PieceKind::kSloped;
  c.length_m = 1.5;
  c.rise_m = 0.3;
  d.kind = PieceKind::kArc;
  d.radius_m = 1.2;
  d.angle_deg = 80.0;
  d.turn = TurnDirection::kRight;
  e.length_m = 1.0;
  t.pieces = {a, b, c, d, e};
  ProfilePoint p0, p1, p2;
  p0.s_m = 0.0;
  p1.s_m = 2.5;
  p1.width_m = 0.8;
  p1.height_m = 0.9;
  p2.s_m = 5.0;
  p2.width_m = 0.5;
  t.profile = {p0, p1, p2};
  OpeningSpec left, right;
  left.side = WallSide::kLeft;
  left.s_start_m = 0.4;
  left.s_end_m = 0.9;
  left.bottom_m = 0.1;
  left.top_m = 0.4;
  right.side = WallSide::kRight;
  right.s_start_m = 3.0;
  right.s_end_m = 3.6;
  right.bottom_m = 0.0;
  right.top_m = 0.5;
  t.openings = {left, right};
  return t;
}

TunnelSpec climbing() {  // straight, sloped, straight: the ceiling mitres
  TunnelSpec t = straight();
  t.name = "climbing";
  t.pieces[0].length_m = 1.0;
  TunnelPiece up;
  up.kind = PieceKind::kSloped;
  up.length_m = 2.0;
  up.pitch_deg = -10.0;
  TunnelPiece flat;
  flat.length_m = 1.0;
  t.pieces = {t.pieces[0], up, flat};
  t.ground_outside = false;
  return t;
}

TEST(World, EveryQueryIsBitIdenticalToTheRecordedGolden) {
  if (!kGoldenToolchain) {
    // Measured on the aarch64 cross build (scripts/cross-aarch64, generic armv8-a): the same
    // queries agree with the reference to 1e-13 m except at one point of the compound tunnel
    // where rounding tips the projection onto the other of two nearly equidistant pieces.
    GTEST_SKIP() << "the golden bits are those of GCC 12 on x86-64 with FMA (-march=native); "
                    "this build rounds differently";
  }
  TunnelSpec right_turn = curved();
  right_turn.name = "curved-right";
  right_turn.pieces[0].turn = TurnDirection::kRight;
  const std::vector<TunnelSpec> specs{straight(), sloped(), curved(), right_turn, compound(), climbing()};
  const std::vector<WorldChecksums> golden{
      {0x8893dd09c075ed6ULL, 0x58cf1c49b2c1a6e4ULL, 0xb1c1f141c0974355ULL, 0x19f2a1b8cadf6ac4ULL, 0x28cd26ebb53ae371ULL, 0x8adcac67e8bb118cULL},  // straight
      {0x8e17703131c12b91ULL, 0xf9618dbc703a8a0ULL, 0x6f1a0ed3f7b9b3efULL, 0xab2b70c45edc921dULL, 0x521e59db30268d1bULL, 0x5724c4201dc2990cULL},  // sloped
      {0xc041360e9dd065dcULL, 0x33c9915a828db1f8ULL, 0xfd1bd9217241a146ULL, 0x3d7495146a992aa3ULL, 0x38689d2ff45dee71ULL, 0x47e560b7dfd64682ULL},  // curved
      {0xfee479e8b1b0a38cULL, 0xbf76d0963e49911dULL, 0xae9fc41b7eb6d405ULL, 0x1f25454f93d9f859ULL, 0xe098d51f41d3ae7fULL, 0x87c05896737f5bb9ULL},  // curved-right
      {0x9853a510aa9e7412ULL, 0xddafb5c8dfed252ULL, 0x163711d97a5661d6ULL, 0x30620292f9c5d005ULL, 0x9d1fc024c22bee59ULL, 0x30e1912d8baa2bdaULL},  // compound
      {0xdc846f20e383f082ULL, 0xcea298e870756aa6ULL, 0xd1c423f881526a6fULL, 0xebf50e3f804e0edeULL, 0x7d7ac9325d9f9781ULL, 0x8c426e58b29962b2ULL},  // climbing
  };
  std::ostringstream now;
  now << std::hex;
  bool same = true;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const WorldChecksums c = checksums(World(specs[i]), 17 + i, 3000);
    now << "      {0x" << c.distance << "ULL, 0x" << c.surfaces << "ULL, 0x" << c.cross_section << "ULL, 0x"
        << c.projection << "ULL, 0x" << c.rays << "ULL, 0x" << c.centerline << "ULL},  // " << specs[i].name
        << "\n";
    const WorldChecksums& g = golden[i];
    same = same && c.distance == g.distance && c.surfaces == g.surfaces && c.cross_section == g.cross_section &&
           c.projection == g.projection && c.rays == g.rays && c.centerline == g.centerline;
  }
  EXPECT_TRUE(same) << "World queries changed; checksums now:\n" << now.str();
}


TEST(World, TunnelsBuildOnTheirCorridor) {
  TunnelSpec spec = compound();
  const World w(spec);
  ASSERT_NE(w.corridor(), nullptr);
  EXPECT_EQ(w.sharedCorridor().get(), w.corridor());
  const Corridor c(spec.corridor());
  EXPECT_EQ(c.pieces().size(), spec.pieces.size());
  EXPECT_EQ(w.tunnelLength(), c.length());
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 100; ++i) {
    const double s = c.length() * 0.5 * (1.0 + u(rng));
    EXPECT_EQ(w.centerlinePoint(s), c.centerlinePoint(s));
    EXPECT_EQ(w.centerlineTangent(s), c.centerlineTangent(s));
    EXPECT_EQ(w.crossSectionSize(s), c.crossSectionSize(s));
    const Vec3 p = c.centerlinePoint(s) + 0.3 * Vec3(u(rng), u(rng), u(rng));
    EXPECT_EQ(w.project(p).lateral_m, c.project(p).lateral_m);
  }
  EXPECT_EQ(World(wallRoom()).corridor(), nullptr);
  EXPECT_FALSE(World(wallRoom()).exitPoint().allFinite());
  // The world's own checks stay with the tunnel: the corridor knows no openings or ground.
  spec.openings[0].s_end_m = 100.0;
  EXPECT_EQ(fieldOf([&] { spec.validate(); }), "openings[0].s_end_m");
  EXPECT_EQ(fieldOf([&] { spec.corridor().validate(); }), "<no error>");
  TunnelSpec down = climbing();
  down.ground_outside = true;
  EXPECT_EQ(fieldOf([&] { down.validate(); }), "pieces");
  EXPECT_EQ(fieldOf([&] { down.corridor().validate(); }), "<no error>");
}

}  // namespace
}  // namespace dapcf
