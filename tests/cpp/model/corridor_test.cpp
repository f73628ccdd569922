// The corridor against closed-form centre lines (left and right arcs, a climb), a projection
// round trip in frames built independently from the centre line itself (finite differences of
// its points), continuity at the junctions, the cross-section profile, validation errors that
// name the field, and allocation-free hot queries.
#include "dapcf/model/corridor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

constexpr double kPi = 3.14159265358979323846;

TunnelPiece straightPiece(double length) {
  TunnelPiece p;
  p.kind = PieceKind::kStraight;
  p.length_m = length;
  return p;
}

TunnelPiece arcPiece(double radius, double angle_deg, TurnDirection turn) {
  TunnelPiece p;
  p.kind = PieceKind::kArc;
  p.radius_m = radius;
  p.angle_deg = angle_deg;
  p.turn = turn;
  return p;
}

TunnelPiece slopedPiece(double length, double rise) {
  TunnelPiece p;
  p.kind = PieceKind::kSloped;
  p.length_m = length;
  p.rise_m = rise;
  return p;
}

CorridorSpec single(const TunnelPiece& piece) {
  CorridorSpec c;
  c.pieces = {piece};
  return c;
}

// Every kind of piece and both turns, starting off the origin at a heading of 30°.
CorridorSpec compound() {
  CorridorSpec c;
  c.entry_m = Vec3(0.5, -0.2, 0.1);
  c.heading_deg = 30.0;
  c.pieces = {straightPiece(1.0), arcPiece(1.5, 60.0, TurnDirection::kLeft), slopedPiece(1.5, 0.3),
              arcPiece(1.2, 80.0, TurnDirection::kRight), slopedPiece(1.0, -0.2), straightPiece(1.0)};
  return c;
}

std::string fieldOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.field();
  }
  return "<no error>";
}

// The frame at s from the centre line's points alone: the tangent by central differences, the
// lateral axis horizontal and to the left of it, up completing the right-handed frame.
struct RefFrame {
  Vec3 t, lat, up;
};
RefFrame referenceFrame(const Corridor& c, double s) {
  const double h = 1e-5;
  RefFrame f;
  f.t = (c.centerlinePoint(s + h) - c.centerlinePoint(s - h)).normalized();
  f.lat = Vec3(-f.t.y(), f.t.x(), 0.0).normalized();
  f.up = f.t.cross(f.lat);
  return f;
}

TEST(Corridor, ArcsFollowTheirClosedFormCircles) {
  const double R = 2.0, h = 0.6;
  for (const TurnDirection turn : {TurnDirection::kLeft, TurnDirection::kRight}) {
    const Corridor c(single(arcPiece(R, 90.0, turn)));
    const double sg = turn == TurnDirection::kLeft ? 1.0 : -1.0;  // centre at (0, sg·R)
    EXPECT_NEAR(c.length(), R * kPi / 2.0, 1e-12);
    for (const double th : {0.0, 0.3, 0.8, kPi / 2.0}) {
      const double s = R * th;
      EXPECT_TRUE(c.centerlinePoint(s).isApprox(Vec3(R * std::sin(th), sg * R * (1.0 - std::cos(th)), 0.5 * h), 1e-12))
          << "theta " << th;
      EXPECT_TRUE(c.centerlineTangent(s).isApprox(Vec3(std::cos(th), sg * std::sin(th), 0.0), 1e-12));
      // Left of the line is toward the centre on a left turn, away from it on a right turn.
      const Vec3 p = c.centerlinePoint(s);
      const Vec3 toward = Vec3(-p.x(), sg * R - p.y(), 0.0).normalized();  // to the centre (0, sg·R)
      const TunnelCoords tc = c.project(p + 0.1 * toward);
      EXPECT_NEAR(tc.s_m, s, 1e-12);
      EXPECT_NEAR(tc.lateral_m, sg * 0.1, 1e-12) << (turn == TurnDirection::kLeft ? "left" : "right") << " turn";
      EXPECT_NEAR(c.frameAt(s).lateral.dot(toward), sg, 1e-12);
    }
    EXPECT_TRUE(c.exitPoint().isApprox(Vec3(R, sg * R, 0.5 * h), 1e-12));
  }
}

TEST(Corridor, SlopedPieceClimbsWithItsFloorUnderTheTiltedUpAxis) {
  CorridorSpec spec = single(slopedPiece(2.0, 0.5));
  spec.height_m = 0.8;
  const Corridor c(spec);
  const double th = std::asin(0.25);
  const Vec3 t(std::cos(th), 0.0, std::sin(th)), up(-std::sin(th), 0.0, std::cos(th));
  EXPECT_TRUE(c.centerlineTangent(1.0).isApprox(t, 1e-12));
  EXPECT_TRUE(c.centerlinePoint(1.0).isApprox(1.0 * t + 0.4 * up, 1e-12));
  EXPECT_TRUE(c.exitPoint().isApprox(2.0 * t + 0.4 * up, 1e-12));
  const TunnelCoords tc = c.project(1.2 * t + 0.1 * up + Vec3(0.0, -0.05, 0.0));
  EXPECT_NEAR(tc.s_m, 1.2, 1e-12);
  EXPECT_NEAR(tc.lateral_m, -0.05, 1e-12);
  EXPECT_NEAR(tc.height_m, 0.1, 1e-12);
  EXPECT_NEAR(tc.vertical_offset_m, 0.1 - 0.4, 1e-12);
}

TEST(Corridor, ProjectionRoundTripsOnEveryPiece) {
  const CorridorSpec spec = compound();
  const Corridor c(spec);
  ASSERT_EQ(c.pieces().size(), spec.pieces.size());
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t k = 0; k < c.pieces().size(); ++k) {
    const CorridorPiece& pc = c.pieces()[k];
    int n = 0;
    for (int i = 0; i < 200; ++i) {
      // Inside the piece, away from its junctions, where the nearest centre-line point is unique.
      const double s = pc.s0_m + 0.15 + (pc.length_m - 0.3) * 0.5 * (1.0 + u(rng));
      const double l = 0.25 * u(rng), v = 0.25 * u(rng);
      const double h = c.crossSectionSize(s).y();
      const RefFrame f = referenceFrame(c, s);
      const Vec3 p = c.centerlinePoint(s) + l * f.lat + v * f.up;
      const TunnelCoords tc = c.project(p);
      ASSERT_NEAR(tc.s_m, s, 1e-9) << "piece " << k;
      ASSERT_NEAR(tc.lateral_m, l, 1e-9) << "piece " << k;
      ASSERT_NEAR(tc.height_m, 0.5 * h + v, 1e-9) << "piece " << k;
      ASSERT_NEAR(tc.vertical_offset_m, v, 1e-9) << "piece " << k;
      const CorridorLocation loc = c.locate(p);
      EXPECT_EQ(loc.piece, static_cast<int>(k));
      EXPECT_TRUE(loc.tangent.isApprox(f.t, 1e-8)) << "piece " << k;
      EXPECT_TRUE(loc.lateral.isApprox(f.lat, 1e-8)) << "piece " << k;
      EXPECT_TRUE(loc.up.isApprox(f.up, 1e-8)) << "piece " << k;
      const CorridorFrame fr = c.frameAt(s);
      EXPECT_TRUE(fr.tangent.isApprox(f.t, 1e-8)) << "piece " << k;
      EXPECT_TRUE(fr.lateral.isApprox(f.lat, 1e-8)) << "piece " << k;
      EXPECT_TRUE(fr.up.isApprox(f.up, 1e-8)) << "piece " << k;
      EXPECT_TRUE((fr.floor_W + 0.5 * h * fr.up).isApprox(c.centerlinePoint(s), 1e-12));
      ++n;
    }
    EXPECT_EQ(n, 200);
  }
  // Beyond the open ends the line continues along the end tangents.
  const double L = c.length();
  const RefFrame e0 = referenceFrame(c, 1e-4), e1 = referenceFrame(c, L - 1e-4);
  TunnelCoords tc = c.project(c.entryPoint() - 0.4 * e0.t + 0.1 * e0.lat);
  EXPECT_NEAR(tc.s_m, -0.4, 1e-9);
  EXPECT_NEAR(tc.lateral_m, 0.1, 1e-9);
  tc = c.project(c.exitPoint() + 0.7 * e1.t - 0.2 * e1.lat + 0.1 * e1.up);
  EXPECT_NEAR(tc.s_m, L + 0.7, 1e-9);
  EXPECT_NEAR(tc.lateral_m, -0.2, 1e-9);
  EXPECT_NEAR(tc.vertical_offset_m, 0.1, 1e-9);
}

TEST(Corridor, ArcEndsExtendAlongTheirTangents) {
  for (const TurnDirection turn : {TurnDirection::kLeft, TurnDirection::kRight}) {
    const Corridor c(single(arcPiece(2.0, 100.0, turn)));
    const double L = c.length();
    const Vec3 t0 = c.centerlineTangent(0.0), t1 = c.centerlineTangent(L);
    const Vec3 l0(-t0.y(), t0.x(), 0.0), l1(-t1.y(), t1.x(), 0.0);
    TunnelCoords tc = c.project(c.entryPoint() - 0.5 * t0 + 0.1 * l0);
    EXPECT_NEAR(tc.s_m, -0.5, 1e-12);
    EXPECT_NEAR(tc.lateral_m, 0.1, 1e-12);
    tc = c.project(c.exitPoint() + 0.5 * t1 - 0.1 * l1);
    EXPECT_NEAR(tc.s_m, L + 0.5, 1e-12);
    EXPECT_NEAR(tc.lateral_m, -0.1, 1e-12);
    EXPECT_TRUE(c.centerlinePoint(L + 0.5).isApprox(c.exitPoint() + 0.5 * t1, 1e-12));
    EXPECT_TRUE(c.centerlinePoint(-0.5).isApprox(c.entryPoint() - 0.5 * t0, 1e-12));
  }
}

TEST(Corridor, PiecesJoinInPositionAndHeading) {
  const Corridor c(compound());
  const std::vector<CorridorPiece>& pcs = c.pieces();
  const double eps = 1e-7;
  for (std::size_t k = 0; k + 1 < pcs.size(); ++k) {
    const double sj = pcs[k + 1].s0_m;
    EXPECT_NEAR(pcs[k].s0_m + pcs[k].length_m, sj, 1e-12);
    // The end of piece k is the start of piece k + 1.
    const CorridorFrame a = c.frame(static_cast<int>(k), sj), b = c.frame(static_cast<int>(k) + 1, sj);
    EXPECT_TRUE(a.floor_W.isApprox(b.floor_W, 1e-12)) << "junction " << k;
    EXPECT_TRUE(b.floor_W.isApprox(pcs[k + 1].start_W, 1e-12)) << "junction " << k;
    // Heading is continuous everywhere; the full tangent too where neither piece is sloped.
    const Vec3 ta = c.centerlineTangent(sj - eps), tb = c.centerlineTangent(sj + eps);
    const Vec2 ha = ta.head<2>().normalized(), hb = tb.head<2>().normalized();
    EXPECT_NEAR(ha.dot(hb), 1.0, 1e-12) << "junction " << k;
    EXPECT_NEAR(ha.x() * hb.y() - ha.y() * hb.x(), 0.0, 1e-6) << "junction " << k;
    if (pcs[k].kind != PieceKind::kSloped && pcs[k + 1].kind != PieceKind::kSloped)
      EXPECT_TRUE(ta.isApprox(tb, 1e-6)) << "junction " << k;
    // No gap at the junction: from eps before it to eps after it along the two tangents.
    EXPECT_NEAR((c.frameAt(sj + eps).floor_W - c.frameAt(sj - eps).floor_W).norm(), eps * (ta + tb).norm(), 1e-13);
    EXPECT_EQ(c.pieceAt(sj - eps), static_cast<int>(k));
    EXPECT_EQ(c.pieceAt(sj + eps), static_cast<int>(k) + 1);
  }
  // Heading after the turns: 30° + 60° − 80°.
  const Vec3 t = c.centerlineTangent(c.length());
  EXPECT_NEAR(std::atan2(t.y(), t.x()), 10.0 * kPi / 180.0, 1e-12);
}

TEST(Corridor, CrossSectionInterpolatesTheProfile) {
  CorridorSpec spec = single(straightPiece(4.0));
  ProfilePoint a, b, d;
  a.s_m = 0.5;
  a.width_m = 0.8;
  a.height_m = 1.0;
  b.s_m = 2.0;
  b.width_m = 0.5;
  b.height_m = 1.3;
  d.s_m = 3.0;
  d.width_m = 0.7;
  d.height_m = 0.9;
  spec.profile = {a, b, d};
  const Corridor c(spec);
  EXPECT_TRUE(c.crossSectionSize(1.0).isApprox(Vec2(0.8 - 0.1, 1.0 + 0.1), 1e-12));
  EXPECT_TRUE(c.crossSectionSize(2.5).isApprox(Vec2(0.6, 1.1), 1e-12));
  EXPECT_TRUE(c.crossSectionSize(0.0).isApprox(Vec2(0.8, 1.0), 1e-12));  // constant before the first point
  EXPECT_TRUE(c.crossSectionSize(3.9).isApprox(Vec2(0.7, 0.9), 1e-12));  // and after the last
  const CorridorSection s1 = c.section(1.0), s0 = c.section(0.2), s3 = c.section(3.5);
  EXPECT_NEAR(s1.width_slope, -0.2, 1e-12);
  EXPECT_NEAR(s1.height_slope, 0.2, 1e-12);
  EXPECT_EQ(s0.width_slope, 0.0);
  EXPECT_EQ(s3.height_slope, 0.0);
  EXPECT_NEAR(c.section(2.5).width_slope, 0.2, 1e-12);
  // The centre-line point is the middle of the cross-section; beyond the ends it keeps the end's.
  EXPECT_NEAR(c.centerlinePoint(2.5).z(), 0.55, 1e-12);
  EXPECT_NEAR(c.centerlinePoint(-1.0).z(), 0.5, 1e-12);
  EXPECT_NEAR(c.centerlinePoint(5.0).z(), 0.45, 1e-12);
  EXPECT_NEAR(c.project(Vec3(2.5, 0.0, 0.2)).vertical_offset_m, 0.2 - 0.55, 1e-12);
  // Without a profile: width_m and height_m everywhere.
  CorridorSpec flat = single(straightPiece(2.0));
  flat.width_m = 0.9;
  flat.height_m = 0.7;
  const Corridor f(flat);
  ASSERT_EQ(f.profile().size(), 1u);
  EXPECT_TRUE(f.crossSectionSize(1.3).isApprox(Vec2(0.9, 0.7), 1e-12));
}

TEST(Corridor, NonFiniteQueriesGiveNaN) {
  const Corridor c(compound());
  EXPECT_FALSE(c.centerlinePoint(kNaN).allFinite());
  EXPECT_FALSE(c.centerlineTangent(std::numeric_limits<double>::infinity()).allFinite());
  EXPECT_FALSE(c.crossSectionSize(kNaN).allFinite());
  const TunnelCoords tc = c.project(Vec3(kNaN, 0.0, 0.0));
  EXPECT_TRUE(std::isnan(tc.s_m) && std::isnan(tc.lateral_m) && std::isnan(tc.height_m) &&
              std::isnan(tc.vertical_offset_m));
}

TEST(Corridor, ValidationNamesTheField) {
  CorridorSpec s = single(straightPiece(3.0));
  s.width_m = 0.0;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "width_m");
  s = single(straightPiece(3.0));
  s.height_m = -1.0;
  EXPECT_EQ(fieldOf([&] { Corridor c(s); }), "height_m");
  s = single(straightPiece(3.0));
  s.entry_m.y() = kNaN;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "entry_m");
  s = single(straightPiece(3.0));
  s.heading_deg = std::numeric_limits<double>::infinity();
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "heading_deg");
  s.heading_deg = 0.0;
  s.pieces.clear();
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces");
  s = single(straightPiece(-1.0));
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces[0].length_m");
  s = compound();
  s.pieces[1].angle_deg = 400.0;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces[1].angle_deg");
  s = compound();
  s.pieces[2].rise_m = 2.0;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces[2].rise_m");
  // An arc tighter than half the widest cross-section, the profile's included.
  s = compound();
  s.pieces[3].radius_m = 0.25;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces[3].radius_m");
  s = compound();
  ProfilePoint wide, narrow;
  wide.s_m = 0.0;
  wide.width_m = 2.6;  // half of it lies between the two arcs' radii
  narrow.s_m = 1.0;
  s.profile = {wide, narrow};
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "pieces[3].radius_m");
  s.profile[0].width_m = 0.6;
  s.profile[1].s_m = 0.0;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "profile[1].s_m");
  s.profile[1].s_m = 1.0;
  s.profile[1].height_m = 0.0;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "profile[1].height_m");
  s.profile[1].height_m = 0.6;
  EXPECT_EQ(fieldOf([&] { s.validate(); }), "<no error>");
  // A 270° loop brings the last straight back across the first.
  s = single(straightPiece(3.0));
  s.pieces.push_back(arcPiece(1.0, 270.0, TurnDirection::kLeft));
  s.pieces.push_back(straightPiece(3.0));
  try {
    s.validate();
    FAIL() << "accepted a self-intersecting corridor";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "pieces");
    EXPECT_NE(std::string(e.what()).find("self-intersecting"), std::string::npos);
  }
}

TEST(Corridor, HotQueriesAllocateNothing) {
  const Corridor c(compound());
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec3> pts(500);
  for (Vec3& p : pts) p = c.centerlinePoint(3.0 + 4.0 * u(rng)) + 0.3 * Vec3(u(rng), u(rng), u(rng));
  double sum = 0.0;
  const long before = testing::allocationCount();
  for (const Vec3& p : pts) {
    const CorridorLocation loc = c.locate(p);
    sum += loc.s_m + c.project(p).lateral_m + c.centerlinePoint(loc.s_m).z() + c.centerlineTangent(loc.s_m).x() +
           c.section(loc.s_m).width_m + c.frameAt(loc.s_m).up.z();
  }
  EXPECT_EQ(testing::allocationCount(), before);
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace dapcf
