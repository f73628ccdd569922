// Corridor: building the centre line from its pieces, its checks, projection and frames.
#include "dapcf/model/corridor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dapcf/core/error.hpp"

namespace dapcf {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeg = kPi / 180.0;

double wrapPi(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0.0) a += 2.0 * kPi;
  return a - kPi;
}

std::string indexed(const char* list, std::size_t i) { return std::string(list) + "[" + std::to_string(i) + "]"; }

void checkFields(const CorridorSpec& spec) {
  requireFinite("entry_m", spec.entry_m);
  requireFinite("heading_deg", spec.heading_deg);
  if (spec.profile.empty()) {
    requirePositive("width_m", spec.width_m);
    requirePositive("height_m", spec.height_m);
  }
  if (spec.pieces.empty()) throw ConfigError("pieces", "a tunnel needs at least one piece");
  for (std::size_t i = 0; i < spec.pieces.size(); ++i)
    validateNested(indexed("pieces", i), [&] { spec.pieces[i].validate(); });
  for (std::size_t i = 0; i < spec.profile.size(); ++i) {
    validateNested(indexed("profile", i), [&] { spec.profile[i].validate(); });
    if (i > 0 && !(spec.profile[i].s_m > spec.profile[i - 1].s_m))
      throw ConfigError(indexed("profile", i) + ".s_m", "profile points must be in increasing s");
  }
}

// An arc tighter than half the widest cross-section folds its inner wall; the tube comes back
// onto itself where a far-away part of the line crosses the cross-section plane at another
// point within the cross-section.
void checkCentreLine(const CorridorSpec& spec, const Corridor& c) {
  double w_max = 0.0, h_max = 0.0;
  for (const ProfilePoint& pp : c.profile()) {
    w_max = std::max(w_max, pp.width_m);
    h_max = std::max(h_max, pp.height_m);
  }
  for (std::size_t i = 0; i < spec.pieces.size(); ++i)
    if (spec.pieces[i].kind == PieceKind::kArc && !(spec.pieces[i].radius_m > 0.5 * w_max))
      throw ConfigError(indexed("pieces", i) + ".radius_m",
                        "must exceed half the tunnel width (" + detail::str(0.5 * w_max) +
                            " m), or the inner wall folds onto itself");

  const double L = c.length();
  const double ds = std::max(0.02, L / 800.0);
  const int n = std::max(2, static_cast<int>(std::ceil(L / ds)) + 1);
  std::vector<CorridorFrame> fr(static_cast<std::size_t>(n));
  std::vector<double> ss(fr.size()), ww(fr.size()), hh(fr.size());
  for (std::size_t i = 0; i < fr.size(); ++i) {
    ss[i] = L * static_cast<double>(i) / (n - 1);
    fr[i] = c.frameAt(ss[i]);
    const CorridorSection sec = c.section(ss[i]);
    ww[i] = sec.width_m;
    hh[i] = sec.height_m;
  }
  const double gap = 2.0 * std::max(w_max, h_max);
  for (std::size_t i = 0; i < fr.size(); ++i) {
    const CorridorFrame& a = fr[i];
    for (std::size_t j = 0; j < fr.size(); ++j) {
      if (std::abs(ss[i] - ss[j]) < gap) continue;
      // A far-away centre-line sample inside the slab of cross-section i (one sample spacing
      // thick) and within the two cross-sections' extent: the tube runs into itself there.
      const Vec3 x = fr[j].floor_W - a.floor_W;
      if (std::abs(x.dot(a.tangent)) > 0.5 * ds + 1e-9) continue;
      const double wl = 0.5 * (ww[i] + ww[j]);
      if (std::abs(x.dot(a.lateral)) < wl && x.dot(a.up) < hh[i] && x.dot(a.up) > -hh[j])
        throw ConfigError("pieces", "the centre line comes back into its own tube (s = " + detail::str(ss[i]) +
                                        " m and s = " + detail::str(ss[j]) + " m): self-intersecting tunnel");
    }
  }
}
}  // namespace

// ------------------------------------------------------------------------------------------
// Parameter validation
// ------------------------------------------------------------------------------------------
void TunnelPiece::validate() const {
  switch (kind) {
    case PieceKind::kStraight:
      requirePositive("length_m", length_m);
      break;
    case PieceKind::kArc:
      requirePositive("radius_m", radius_m);
      requireFinite("angle_deg", angle_deg);
      if (!(angle_deg > 0.0 && angle_deg < 360.0))
        throw ConfigError("angle_deg", "must be in (0, 360), got " + detail::str(angle_deg));
      break;
    case PieceKind::kSloped: {
      requirePositive("length_m", length_m);
      requireFinite("rise_m", rise_m);
      requireInRange("pitch_deg", pitch_deg, -60.0, 60.0);
      if (rise_m == 0.0 && pitch_deg == 0.0)
        throw ConfigError("rise_m", "a sloped piece needs rise_m or pitch_deg (both are 0)");
      if (std::abs(rise_m) >= length_m)
        throw ConfigError("rise_m", "must be smaller in magnitude than length_m (" + detail::str(length_m) +
                                        "), got " + detail::str(rise_m));
      if (rise_m != 0.0 && pitch_deg != 0.0 &&
          std::abs(rise_m - length_m * std::sin(pitch_deg * kDeg)) > 1e-6)
        throw ConfigError("pitch_deg", "disagrees with rise_m; give only one of them");
      break;
    }
  }
}

void ProfilePoint::validate() const {
  requireFinite("s_m", s_m);
  requirePositive("width_m", width_m);
  requirePositive("height_m", height_m);
}

// The centre-line checks need the built line, so validating is building.
void CorridorSpec::validate() const {
  const Corridor built(*this);
  (void)built;
}

// ------------------------------------------------------------------------------------------
// Construction
// ------------------------------------------------------------------------------------------
Corridor::Corridor(const CorridorSpec& spec) {
  checkFields(spec);
  Vec3 pos = spec.entry_m;
  double psi = spec.heading_deg * kDeg;
  double s = 0.0;
  pieces_.reserve(spec.pieces.size());
  for (const TunnelPiece& tp : spec.pieces) {
    CorridorPiece pc;
    pc.kind = tp.kind;
    pc.s0_m = s;
    pc.start_W = pos;
    pc.heading0_rad = psi;
    if (tp.kind == PieceKind::kArc) {
      pc.radius_m = tp.radius_m;
      pc.angle_rad = tp.angle_deg * kDeg;
      pc.sigma = tp.turn == TurnDirection::kLeft ? 1.0 : -1.0;
      pc.length_m = pc.radius_m * pc.angle_rad;
      // Centre on the inside of the turn; the start point sits at angle phi0 around it.
      pc.centre_W = Vec2(pos.x() - pc.sigma * pc.radius_m * std::sin(psi), pos.y() + pc.sigma * pc.radius_m * std::cos(psi));
      pc.phi0_rad = psi - pc.sigma * 0.5 * kPi;
      const double ang = pc.phi0_rad + pc.sigma * pc.angle_rad;
      pc.dir0 = Vec2(std::cos(pc.phi0_rad), std::sin(pc.phi0_rad));
      pc.dir1 = Vec2(std::cos(ang), std::sin(ang));
      pos = Vec3(pc.centre_W.x() + pc.radius_m * pc.dir1.x(), pc.centre_W.y() + pc.radius_m * pc.dir1.y(), pos.z());
      psi += pc.sigma * pc.angle_rad;
    } else {
      double pitch = 0.0;
      if (tp.kind == PieceKind::kSloped)
        pitch = tp.rise_m != 0.0 ? std::asin(tp.rise_m / tp.length_m) : tp.pitch_deg * kDeg;
      pc.length_m = tp.length_m;
      pc.tangent = Vec3(std::cos(psi) * std::cos(pitch), std::sin(psi) * std::cos(pitch), std::sin(pitch));
      pc.lateral = Vec3(-std::sin(psi), std::cos(psi), 0.0);
      pc.up = pc.tangent.cross(pc.lateral);
      pos = pos + pc.length_m * pc.tangent;
    }
    s += pc.length_m;
    pieces_.push_back(pc);
  }
  length_ = s;
  if (spec.profile.empty()) {
    ProfilePoint pp;
    pp.s_m = 0.0;
    pp.width_m = spec.width_m;
    pp.height_m = spec.height_m;
    profile_.push_back(pp);
  } else {
    profile_ = spec.profile;
  }
  checkCentreLine(spec, *this);
}

// ------------------------------------------------------------------------------------------
// Queries
// ------------------------------------------------------------------------------------------
int Corridor::pieceAt(double s) const noexcept {
  int k = 0;
  const int n = static_cast<int>(pieces_.size());
  while (k + 1 < n && s > pieces_[static_cast<std::size_t>(k)].s0_m + pieces_[static_cast<std::size_t>(k)].length_m) ++k;
  return k;
}

CorridorLocation Corridor::locate(const Vec3& p) const noexcept {
  CorridorLocation best;
  double best_d2 = kInf;
  const int n = static_cast<int>(pieces_.size());
  for (int k = 0; k < n; ++k) {
    const CorridorPiece& pc = pieces_[static_cast<std::size_t>(k)];
    const bool first = k == 0, last = k == n - 1;
    CorridorLocation loc;
    loc.piece = k;
    Vec3 foot;
    if (pc.kind != PieceKind::kArc) {
      const Vec3 q = p - pc.start_W;
      double a = q.dot(pc.tangent);
      double ac = std::clamp(a, 0.0, pc.length_m);
      if (first && a < 0.0) ac = a;
      if (last && a > pc.length_m) ac = a;
      foot = pc.start_W + ac * pc.tangent;
      loc.s_m = pc.s0_m + ac;
      loc.tangent = pc.tangent;
      loc.lateral = pc.lateral;
      loc.up = pc.up;
    } else {
      const Vec2 d(p.x() - pc.centre_W.x(), p.y() - pc.centre_W.y());
      double phi = pc.sigma * (std::atan2(d.y(), d.x()) - pc.phi0_rad);
      phi = 0.5 * pc.angle_rad + wrapPi(phi - 0.5 * pc.angle_rad);
      const double phic = std::clamp(phi, 0.0, pc.angle_rad);
      // Direction from the centre to the foot: p's own direction on the arc, an end's beyond
      // it, so no sin/cos per call. At the centre itself every foot is as near: take the start's.
      const double dn = d.norm();
      const Vec2 e = phic != phi ? (phic == 0.0 ? pc.dir0 : pc.dir1) : dn > 0.0 ? Vec2(d / dn) : pc.dir0;
      // Heading = angle + σ·π/2: tangent σ·(−sin, cos), lateral (left) −σ·(cos, sin).
      loc.tangent = Vec3(-pc.sigma * e.y(), pc.sigma * e.x(), 0.0);
      loc.lateral = Vec3(-pc.sigma * e.x(), -pc.sigma * e.y(), 0.0);
      loc.up = Vec3::UnitZ();
      foot = Vec3(pc.centre_W.x() + pc.radius_m * e.x(), pc.centre_W.y() + pc.radius_m * e.y(), pc.start_W.z());
      loc.s_m = pc.s0_m + pc.radius_m * phic;
      // Beyond an open end of an arc the line continues along the end tangent.
      if ((first && phi < 0.0) || (last && phi > pc.angle_rad)) {
        const double a = (p - foot).dot(loc.tangent);
        if ((first && phi < 0.0 && a < 0.0) || (last && phi > pc.angle_rad && a > 0.0)) {
          foot += a * loc.tangent;
          loc.s_m += a;
        }
      }
    }
    const Vec3 q = p - foot;
    const double d2 = q.squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      loc.lateral_m = q.dot(loc.lateral);
      loc.up_m = q.dot(loc.up);
      best = loc;
    }
  }
  return best;
}

Vec3 Corridor::centerlinePoint(double s) const noexcept {
  if (!std::isfinite(s)) return nanVec3();
  const CorridorSection c = section(std::clamp(s, 0.0, length_));
  const CorridorFrame f = frameAt(s);
  return f.floor_W + 0.5 * c.height_m * f.up;
}

Vec3 Corridor::centerlineTangent(double s) const noexcept {
  if (!std::isfinite(s)) return nanVec3();
  return frameAt(s).tangent;
}

Vec2 Corridor::crossSectionSize(double s) const noexcept {
  if (!std::isfinite(s)) return Vec2(kNaN, kNaN);
  const CorridorSection c = section(s);
  return Vec2(c.width_m, c.height_m);
}

TunnelCoords Corridor::project(const Vec3& p) const noexcept {
  TunnelCoords c;
  if (!p.allFinite()) return c;
  const CorridorLocation loc = locate(p);
  const CorridorSection sec = section(std::clamp(loc.s_m, 0.0, length_));
  c.s_m = loc.s_m;
  c.lateral_m = loc.lateral_m;
  c.height_m = loc.up_m;
  c.vertical_offset_m = loc.up_m - 0.5 * sec.height_m;
  return c;
}

Vec3 Corridor::entryPoint() const noexcept { return centerlinePoint(0.0); }
Vec3 Corridor::exitPoint() const noexcept { return centerlinePoint(length_); }

}  // namespace dapcf
