#pragma once
// The corridor of a site: a centre line, the projection of points onto it and the cross-section
// along it. The simulator's world builds its tube on it; a mission, a geofence or a supervisor
// needs only this, so a real flight is described by a corridor file (the tunnel YAML of
// configs/tunnels/, whose boxes, fans and openings belong to the simulated world).
//
// Frames and units: world frame W (z up), metres, arc length s in metres from the entry.
//
// The centre line runs along the middle of the corridor's FLOOR, starting at `entry_m` with
// heading `heading_deg` (from +x toward +y). It is a chain of pieces that join tangentially in
// heading and in position:
//   straight  horizontal segment of length_m;
//   arc       horizontal circular arc of radius_m swept by angle_deg, turning left (centre on
//             the left of the direction of travel) or right, seen from above;
//   sloped    straight segment of length_m measured along the slope, climbing by rise_m
//             (pitch asin(rise_m / length_m)) or at pitch_deg.
// The local frame at s is (tangent t, lateral l, up u), right-handed with l = left:
//   straight/sloped  t = (cos ψ cos θ, sin ψ cos θ, sin θ), l = (−sin ψ, cos ψ, 0), u = t × l
//                    (heading ψ, pitch θ; u tilts back on a climb);
//   arc              t = (cos ψ(s), sin ψ(s), 0), l = (−sin ψ(s), cos ψ(s), 0), u = z,
//                    ψ(s) = ψ0 + σ·(s − s0)/r with σ = +1 turning left, −1 turning right.
// Beyond the entry (s < 0) and the exit (s > L) the line continues along the end tangents, so a
// point before the entry projects to s < 0.
//
// The cross-section is a rectangle of width w(s), centred on the line along l, and height h(s)
// above the floor along u. w and h are piecewise linear between `profile` points and constant
// before the first and after the last; without a profile they are width_m and height_m. The
// centre-line POINT of the queries below is the middle of the cross-section, h(s)/2 above the
// floor; the projection's height is measured from the floor.
//
// Projection: the nearest point of the centre line (over all pieces; the first and last extended
// beyond the ends), giving s and the offsets along l and u of that point's frame. Exact on each
// piece; where two pieces' nearest points are equally near (the outside of a junction) the
// earlier piece wins.
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "dapcf/core/types.hpp"

namespace dapcf {

enum class PieceKind { kStraight = 0, kArc = 1, kSloped = 2 };
enum class TurnDirection { kLeft = 0, kRight = 1 };

// One piece of a centre line; consecutive pieces join tangentially in heading.
struct TunnelPiece {
  PieceKind kind = PieceKind::kStraight;
  double length_m = 3.6;     // straight, sloped: length along the centre line (along the slope)
  double radius_m = 2.0;     // arc: radius of the centre line
  double angle_deg = 90.0;   // arc: swept angle, (0, 360)
  TurnDirection turn = TurnDirection::kLeft;  // arc: turning direction seen from above
  double rise_m = 0.0;       // sloped: height gained over the piece (or give pitch_deg)
  double pitch_deg = 0.0;    // sloped: climb angle, (-60, 60) degrees
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("kind", &TunnelPiece::kind, "straight, arc or sloped");
    v.field("length_m", &TunnelPiece::length_m, "straight, sloped: length along the centre line (along the slope)");
    v.field("radius_m", &TunnelPiece::radius_m, "arc: radius of the centre line");
    v.field("angle_deg", &TunnelPiece::angle_deg, "arc: swept angle, (0, 360)");
    v.field("turn", &TunnelPiece::turn, "arc: turning direction seen from above");
    v.field("rise_m", &TunnelPiece::rise_m, "sloped: height gained over the piece (or give pitch_deg)");
    v.field("pitch_deg", &TunnelPiece::pitch_deg, "sloped: climb angle, (-60, 60) degrees");
  }
  void validate() const;     // field names relative to the piece
};

// A point of the cross-section profile: width and height at arc length s, linear in between,
// constant beyond the first and last points.
struct ProfilePoint {
  double s_m = 0.0;
  double width_m = 0.6;
  double height_m = 0.6;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("s_m", &ProfilePoint::s_m, "arc length of this profile point, m");
    v.field("width_m", &ProfilePoint::width_m, "cross-section width there, m");
    v.field("height_m", &ProfilePoint::height_m, "cross-section height there, m");
  }
  void validate() const;
};

// Position relative to the centre line.
struct TunnelCoords {
  double s_m = kNaN;             // arc length of the nearest centre-line point (< 0 before the entry)
  double lateral_m = kNaN;       // to the left of the centre line
  double height_m = kNaN;        // above the floor
  double vertical_offset_m = kNaN;  // above the middle of the cross-section
};

struct CorridorSpec {
  Vec3 entry_m = Vec3(0.0, 0.0, 0.0);   // floor centre of the entry face
  double heading_deg = 0.0;             // initial heading, from +x toward +y
  double width_m = 0.6;                 // cross-section when `profile` is empty
  double height_m = 0.6;
  std::vector<TunnelPiece> pieces{TunnelPiece{}};
  std::vector<ProfilePoint> profile;    // optional varying cross-section
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("entry_m", &CorridorSpec::entry_m, "floor centre of the entry face");
    v.field("heading_deg", &CorridorSpec::heading_deg, "initial heading, from +x toward +y");
    v.field("width_m", &CorridorSpec::width_m, "cross-section when `profile` is empty");
    v.field("height_m", &CorridorSpec::height_m, "cross-section height when profile is empty, m");
    v.field("pieces", &CorridorSpec::pieces, "the centre line's pieces, in order");
    v.field("profile", &CorridorSpec::profile, "optional varying cross-section");
  }
  // Throws ConfigError naming the field: non-finite entry or heading, non-positive sizes, no
  // pieces, an invalid piece, an unsorted profile, an arc tighter than half the widest
  // cross-section (its inner wall would fold), a centre line that comes back within a
  // cross-section of itself.
  void validate() const;
};

// A built piece of the centre line (what the world meshes): the TunnelPiece with its start and
// its arc-length range resolved.
struct CorridorPiece {
  PieceKind kind = PieceKind::kStraight;
  double s0_m = 0.0;           // arc length at the piece's start
  double length_m = 0.0;       // along the centre line (r·α for an arc)
  Vec3 start_W = Vec3::Zero();  // floor centre at the start
  double heading0_rad = 0.0;   // heading at the start
  // straight / sloped: the constant frame
  Vec3 tangent = Vec3::UnitX(), lateral = Vec3::UnitY(), up = Vec3::UnitZ();
  // arc: centre (x, y) at the start's height, radius, σ (+1 left, −1 right), the angle of the
  // start point seen from the centre, the swept angle, and (cos, sin) of the angles of the
  // start and end points seen from the centre
  Vec2 centre_W = Vec2::Zero();
  double radius_m = 0.0, sigma = 1.0, phi0_rad = 0.0, angle_rad = 0.0;
  Vec2 dir0 = Vec2::UnitX(), dir1 = Vec2::UnitX();
};

// The frame of the centre line at some s: the floor-centre point and (tangent, lateral, up).
struct CorridorFrame {
  Vec3 floor_W, tangent, lateral, up;
};

// Where a point lies relative to the centre line: its projection (s, offsets along the lateral
// and up axes of the nearest point's frame, from the floor centre), that frame and its piece.
struct CorridorLocation {
  double s_m = 0.0, lateral_m = 0.0, up_m = 0.0;
  Vec3 tangent, lateral, up;
  int piece = 0;
};

// Width and height at s and their rates of change along s (dimensionless, m per m).
struct CorridorSection {
  double width_m = kNaN, height_m = kNaN, width_slope = kNaN, height_slope = kNaN;
};

class Corridor {
 public:
  explicit Corridor(const CorridorSpec& spec);  // validates the spec (throws ConfigError)

  double length() const noexcept { return length_; }  // L, arc length of the centre line
  // Middle of the cross-section at s (s clamped to [0, L] for the height; beyond the ends along
  // the end tangents). NaN for non-finite s.
  Vec3 centerlinePoint(double s_m) const noexcept;
  Vec3 centerlineTangent(double s_m) const noexcept;   // unit
  Vec2 crossSectionSize(double s_m) const noexcept;    // (width, height) at s
  CorridorSection section(double s_m) const noexcept;  // size and slope at s (no NaN check)
  TunnelCoords project(const Vec3& p_W) const noexcept;  // all NaN for a non-finite point
  Vec3 entryPoint() const noexcept;  // middle of the entry cross-section
  Vec3 exitPoint() const noexcept;   // middle of the exit cross-section

  // Lower-level queries for the world (which runs locate for every collision sample and LiDAR
  // beam: no allocation and no trigonometric call per piece except one atan2 on an arc).
  CorridorLocation locate(const Vec3& p_W) const noexcept;  // p must be finite
  int pieceAt(double s_m) const noexcept;  // the piece holding s (first / last beyond the ends)
  // Frame of piece k at s, extrapolated along the piece's end tangents beyond it.
  CorridorFrame frame(int k, double s_m) const noexcept;
  CorridorFrame frameAt(double s_m) const noexcept { return frame(pieceAt(s_m), s_m); }
  const std::vector<CorridorPiece>& pieces() const noexcept { return pieces_; }
  const std::vector<ProfilePoint>& profile() const noexcept { return profile_; }  // never empty

 private:
  std::vector<CorridorPiece> pieces_;
  std::vector<ProfilePoint> profile_;
  double length_ = 0.0;
};

// Inline, as the world calls them for every distance query and mesh vertex.
inline CorridorSection Corridor::section(double s) const noexcept {
  CorridorSection c;
  const std::size_t n = profile_.size();
  if (n == 1 || s <= profile_.front().s_m) {
    c.width_m = profile_.front().width_m;
    c.height_m = profile_.front().height_m;
    c.width_slope = c.height_slope = 0.0;
    return c;
  }
  if (s >= profile_.back().s_m) {
    c.width_m = profile_.back().width_m;
    c.height_m = profile_.back().height_m;
    c.width_slope = c.height_slope = 0.0;
    return c;
  }
  std::size_t k = 1;
  while (k < n - 1 && profile_[k].s_m < s) ++k;
  const ProfilePoint& a = profile_[k - 1];
  const ProfilePoint& b = profile_[k];
  const double ds = b.s_m - a.s_m;
  const double f = (s - a.s_m) / ds;
  c.width_slope = (b.width_m - a.width_m) / ds;
  c.height_slope = (b.height_m - a.height_m) / ds;
  c.width_m = a.width_m + f * (b.width_m - a.width_m);
  c.height_m = a.height_m + f * (b.height_m - a.height_m);
  return c;
}

inline CorridorFrame Corridor::frame(int k, double s) const noexcept {
  const CorridorPiece& pc = pieces_[static_cast<std::size_t>(k)];
  CorridorFrame f;
  const double a = s - pc.s0_m;
  if (pc.kind != PieceKind::kArc) {
    f.floor_W = pc.start_W + a * pc.tangent;
    f.tangent = pc.tangent;
    f.lateral = pc.lateral;
    f.up = pc.up;
    return f;
  }
  const double phi = std::clamp(a / pc.radius_m, 0.0, pc.angle_rad);
  const double ang = pc.phi0_rad + pc.sigma * phi;
  const double hd = pc.heading0_rad + pc.sigma * phi;
  f.tangent = Vec3(std::cos(hd), std::sin(hd), 0.0);
  f.lateral = Vec3(-std::sin(hd), std::cos(hd), 0.0);
  f.up = Vec3::UnitZ();
  f.floor_W = Vec3(pc.centre_W.x() + pc.radius_m * std::cos(ang), pc.centre_W.y() + pc.radius_m * std::sin(ang),
                   pc.start_W.z());
  const double over = a - pc.radius_m * phi;  // beyond an end: along its tangent
  f.floor_W += over * f.tangent;
  return f;
}

}  // namespace dapcf
