// World geometry: analytic signed distance and surface queries for tunnels and rooms, a
// triangle mesh of the tunnel walls with a bounding-volume hierarchy for ray casts.
#include "dapcf/sim/world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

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

// Rethrow a nested struct's ConfigError with the path of the struct in front of its field.
template <typename F>
void withPrefix(const std::string& prefix, F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    const std::string msg = what.size() > e.field().size() + 2 ? what.substr(e.field().size() + 2) : what;
    throw ConfigError(prefix + "." + e.field(), msg);
  }
}

SurfaceKind classify(const Vec3& n) {
  if (n.z() > 0.7) return SurfaceKind::kFloor;
  if (n.z() < -0.7) return SurfaceKind::kCeiling;
  return SurfaceKind::kWall;
}

void push(LocalSurfaces* out, const Vec3& n, double d) {
  if (out->count >= kMaxSurfaces) return;
  SurfacePatch& s = out->patch[static_cast<std::size_t>(out->count++)];
  s.normal = n;
  s.distance_m = d;
  s.kind = classify(n);
}

double boxSignedDistance(const BoxSpec& b, const Vec3& p) {
  const Vec3 c = 0.5 * (b.min_m + b.max_m);
  const Vec3 h = 0.5 * (b.max_m - b.min_m);
  const Vec3 q = (p - c).cwiseAbs() - h;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return outside + inside;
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

void BoxSpec::validate() const {
  requireFinite("min_m", min_m);
  requireFinite("max_m", max_m);
  for (int i = 0; i < 3; ++i)
    if (!(max_m(i) > min_m(i)))
      throw ConfigError("max_m", "must exceed min_m in every axis (axis " + detail::str(i) + ")");
}

void FanSpec::validate() const {
  requireFinite("position_m", position_m);
  requireFinite("axis", axis);
  if (!(axis.norm() > 1e-9)) throw ConfigError("axis", "must be a non-zero direction");
  requireNonNegative("speed_m_s", speed_m_s);
  requirePositive("diameter_m", diameter_m);
}

void OpeningSpec::validate() const {
  requireFinite("s_start_m", s_start_m);
  requireFinite("s_end_m", s_end_m);
  if (!(s_end_m > s_start_m)) throw ConfigError("s_end_m", "must exceed s_start_m");
  requireNonNegative("bottom_m", bottom_m);
  requireFinite("top_m", top_m);
  if (!(top_m > bottom_m)) throw ConfigError("top_m", "must exceed bottom_m");
}

void WallSpec::validate() const {
  requireFinite("point_m", point_m);
  requireFinite("normal", normal);
  if (!(normal.norm() > 1e-9)) throw ConfigError("normal", "must be a non-zero direction");
}

void RoomSpec::validate() const {
  requireFinite("floor_z_m", floor_z_m);
  requireFinite("ceiling_z_m", ceiling_z_m);
  if (has_floor && has_ceiling && !(ceiling_z_m > floor_z_m))
    throw ConfigError("ceiling_z_m", "must be above floor_z_m (" + detail::str(floor_z_m) + ")");
  for (std::size_t i = 0; i < walls.size(); ++i)
    withPrefix("walls[" + std::to_string(i) + "]", [&] { walls[i].validate(); });
  for (std::size_t i = 0; i < boxes.size(); ++i)
    withPrefix("boxes[" + std::to_string(i) + "]", [&] { boxes[i].validate(); });
  for (std::size_t i = 0; i < fans.size(); ++i)
    withPrefix("fans[" + std::to_string(i) + "]", [&] { fans[i].validate(); });
}

// ------------------------------------------------------------------------------------------
// Tunnel geometry
// ------------------------------------------------------------------------------------------
namespace detail {

struct Piece {
  PieceKind kind = PieceKind::kStraight;
  double s0 = 0.0, len = 0.0;
  Vec3 start = Vec3::Zero();
  double psi0 = 0.0;
  // straight / sloped
  Vec3 t = Vec3::UnitX(), lat = Vec3::UnitY(), up = Vec3::UnitZ();
  // arc
  Vec2 c = Vec2::Zero();
  double r = 0.0, sigma = 1.0, phi0 = 0.0, alpha = 0.0;
  Vec2 dir0 = Vec2::UnitX(), dir1 = Vec2::UnitX();  // (cos, sin) of the angle at the arc's start and end
};

struct Frame {
  Vec3 pos, t, lat, up;
};

struct Local {
  double s = 0.0, l = 0.0, u = 0.0;
  Vec3 t, lat, up;
  int piece = 0;
};

struct TunnelGeometry {
  std::vector<Piece> pieces;
  double L = 0.0;
  std::vector<ProfilePoint> profile;  // never empty
  std::vector<OpeningSpec> openings;

  void profileAt(double s, double* w, double* h, double* dw, double* dh) const noexcept {
    const std::size_t n = profile.size();
    if (n == 1 || s <= profile.front().s_m) {
      *w = profile.front().width_m;
      *h = profile.front().height_m;
      *dw = *dh = 0.0;
      return;
    }
    if (s >= profile.back().s_m) {
      *w = profile.back().width_m;
      *h = profile.back().height_m;
      *dw = *dh = 0.0;
      return;
    }
    std::size_t k = 1;
    while (k < n - 1 && profile[k].s_m < s) ++k;
    const ProfilePoint& a = profile[k - 1];
    const ProfilePoint& b = profile[k];
    const double ds = b.s_m - a.s_m;
    const double f = (s - a.s_m) / ds;
    *dw = (b.width_m - a.width_m) / ds;
    *dh = (b.height_m - a.height_m) / ds;
    *w = a.width_m + f * (b.width_m - a.width_m);
    *h = a.height_m + f * (b.height_m - a.height_m);
  }

  int pieceAt(double s) const noexcept {
    int k = 0;
    while (k + 1 < static_cast<int>(pieces.size()) && s > pieces[static_cast<std::size_t>(k)].s0 + pieces[static_cast<std::size_t>(k)].len) ++k;
    return k;
  }

  // Frame of piece k at arc length s (extrapolated along the end tangents beyond the piece).
  Frame frame(int k, double s) const noexcept {
    const Piece& pc = pieces[static_cast<std::size_t>(k)];
    Frame f;
    const double a = s - pc.s0;
    if (pc.kind != PieceKind::kArc) {
      f.pos = pc.start + a * pc.t;
      f.t = pc.t;
      f.lat = pc.lat;
      f.up = pc.up;
      return f;
    }
    const double phi = std::clamp(a / pc.r, 0.0, pc.alpha);
    const double ang = pc.phi0 + pc.sigma * phi;
    const double hd = pc.psi0 + pc.sigma * phi;
    f.t = Vec3(std::cos(hd), std::sin(hd), 0.0);
    f.lat = Vec3(-std::sin(hd), std::cos(hd), 0.0);
    f.up = Vec3::UnitZ();
    f.pos = Vec3(pc.c.x() + pc.r * std::cos(ang), pc.c.y() + pc.r * std::sin(ang), pc.start.z());
    const double over = a - pc.r * phi;  // beyond an end: along its tangent
    f.pos += over * f.t;
    return f;
  }

  Frame frameAt(double s) const noexcept { return frame(pieceAt(s), s); }

  // Nearest centre-line point of p: arc length, lateral and vertical offsets in that frame.
  // The first and last pieces extend beyond the open ends along their tangents.
  Local locate(const Vec3& p) const noexcept {
    Local best;
    double best_d2 = kInf;
    const int n = static_cast<int>(pieces.size());
    for (int k = 0; k < n; ++k) {
      const Piece& pc = pieces[static_cast<std::size_t>(k)];
      const bool first = k == 0, last = k == n - 1;
      Local loc;
      loc.piece = k;
      Vec3 foot;
      if (pc.kind != PieceKind::kArc) {
        const Vec3 q = p - pc.start;
        double a = q.dot(pc.t);
        double ac = std::clamp(a, 0.0, pc.len);
        if (first && a < 0.0) ac = a;
        if (last && a > pc.len) ac = a;
        foot = pc.start + ac * pc.t;
        loc.s = pc.s0 + ac;
        loc.t = pc.t;
        loc.lat = pc.lat;
        loc.up = pc.up;
      } else {
        const Vec2 d(p.x() - pc.c.x(), p.y() - pc.c.y());
        double phi = pc.sigma * (std::atan2(d.y(), d.x()) - pc.phi0);
        phi = 0.5 * pc.alpha + wrapPi(phi - 0.5 * pc.alpha);
        const double phic = std::clamp(phi, 0.0, pc.alpha);
        // Direction from the centre to the foot: p's own direction on the arc, an end's
        // beyond it (no sin/cos per call: this runs for every collision sample and beam).
        const double dn = d.norm();
        // (At the centre itself every foot is as near: take the start's.)
        const Vec2 e = phic != phi ? (phic == 0.0 ? pc.dir0 : pc.dir1) : dn > 0.0 ? Vec2(d / dn) : pc.dir0;
        // Heading = angle + σ·π/2: tangent σ·(−sin, cos), lateral (left) −σ·(cos, sin).
        loc.t = Vec3(-pc.sigma * e.y(), pc.sigma * e.x(), 0.0);
        loc.lat = Vec3(-pc.sigma * e.x(), -pc.sigma * e.y(), 0.0);
        loc.up = Vec3::UnitZ();
        foot = Vec3(pc.c.x() + pc.r * e.x(), pc.c.y() + pc.r * e.y(), pc.start.z());
        loc.s = pc.s0 + pc.r * phic;
        // Beyond an open end of an arc the tube continues along the end tangent.
        if ((first && phi < 0.0) || (last && phi > pc.alpha)) {
          const double a = (p - foot).dot(loc.t);
          if ((first && phi < 0.0 && a < 0.0) || (last && phi > pc.alpha && a > 0.0)) {
            foot += a * loc.t;
            loc.s += a;
          }
        }
      }
      const Vec3 q = p - foot;
      const double d2 = q.squaredNorm();
      if (d2 < best_d2) {
        best_d2 = d2;
        loc.l = q.dot(loc.lat);
        loc.u = q.dot(loc.up);
        best = loc;
      }
    }
    return best;
  }

  bool inOpening(WallSide side, double s, double u) const noexcept {
    for (const OpeningSpec& o : openings)
      if (o.side == side && s >= o.s_start_m && s <= o.s_end_m && u >= o.bottom_m && u <= o.top_m) return true;
    return false;
  }

  double signedDistance(const Vec3& p) const noexcept {
    const Local loc = locate(p);
    const double sc = std::clamp(loc.s, 0.0, L);
    double w, h, dw, dh;
    profileAt(sc, &w, &h, &dw, &dh);
    if (loc.s < 0.0 || loc.s > L) {
      // In front of an open face: distance to the face plane, or to the rim of the mouth.
      const double depth = loc.s < 0.0 ? -loc.s : loc.s - L;
      const bool window = std::abs(loc.l) < 0.5 * w && loc.u > 0.0 && loc.u < h;
      if (!window) return depth;
      const double rim = std::min({0.5 * w - std::abs(loc.l), loc.u, h - loc.u});
      return std::sqrt(depth * depth + rim * rim);
    }
    const double kw = 1.0 / std::sqrt(1.0 + 0.25 * dw * dw);
    const double kh = 1.0 / std::sqrt(1.0 + dh * dh);
    const double gl = (0.5 * w - loc.l) * kw;
    const double gr = (0.5 * w + loc.l) * kw;
    const double gf = loc.u;
    const double gc = (h - loc.u) * kh;
    double sd = std::min({gl, gr, gf, gc});
    if (sd < 0.0) {
      // Inside the solid around the tube: the way out is back into the tube or out of a face.
      const double el = std::max({0.0, -gl, -gr});
      const double eu = std::max({0.0, -gf, -gc});
      sd = -std::min({std::sqrt(el * el + eu * eu), loc.s, L - loc.s});
    }
    for (const OpeningSpec& o : openings) {
      // The hole and the free space beyond it, as a prism reaching back to the opposite wall.
      const double across = o.side == WallSide::kLeft ? gr : gl;
      const double prism = std::min({loc.s - o.s_start_m, o.s_end_m - loc.s, loc.u - o.bottom_m, o.top_m - loc.u, across});
      sd = std::max(sd, prism);
    }
    return sd;
  }

  // Appends the tube's surfaces around p; returns whether p lies within [0, L] along the tube.
  bool surfaces(const Vec3& p, LocalSurfaces* out, Local* where) const noexcept {
    const Local loc = locate(p);
    *where = loc;
    const double sc = std::clamp(loc.s, 0.0, L);
    double w, h, dw, dh;
    profileAt(sc, &w, &h, &dw, &dh);
    if (loc.s < 0.0 || loc.s > L) {
      const bool window = std::abs(loc.l) < 0.5 * w && loc.u > 0.0 && loc.u < h;
      if (!window) push(out, loc.s < 0.0 ? Vec3(-loc.t) : loc.t, loc.s < 0.0 ? -loc.s : loc.s - L);
      return false;
    }
    push(out, loc.up, loc.u);
    {
      const Vec3 g = dh * loc.t - loc.up;
      const double gn = g.norm();
      push(out, g / gn, (h - loc.u) / gn);
    }
    if (!inOpening(WallSide::kLeft, loc.s, loc.u)) {
      const Vec3 g = 0.5 * dw * loc.t - loc.lat;
      const double gn = g.norm();
      push(out, g / gn, (0.5 * w - loc.l) / gn);
    }
    if (!inOpening(WallSide::kRight, loc.s, loc.u)) {
      const Vec3 g = 0.5 * dw * loc.t + loc.lat;
      const double gn = g.norm();
      push(out, g / gn, (0.5 * w + loc.l) / gn);
    }
    return true;
  }

  // Corners of the cross-section at s for the mesh; at a pitch junction the ceiling corners
  // sit on the mitre of the two pieces' ceilings.
  Vec3 point(int k, double s, double l, double u) const noexcept {
    const Frame f = frame(k, s);
    Vec3 up = f.up;
    const Piece& pc = pieces[static_cast<std::size_t>(k)];
    const Piece* other = nullptr;
    if (std::abs(s - pc.s0) < 1e-12 && k > 0) other = &pieces[static_cast<std::size_t>(k - 1)];
    if (std::abs(s - (pc.s0 + pc.len)) < 1e-12 && k + 1 < static_cast<int>(pieces.size()))
      other = &pieces[static_cast<std::size_t>(k + 1)];
    if (other != nullptr && other->kind != PieceKind::kArc && pc.kind != PieceKind::kArc) {
      const Vec3 m = (pc.up + other->up).normalized();
      up = m / m.dot(pc.up);
    }
    return f.pos + l * f.lat + u * up;
  }
};

// ------------------------------------------------------------------------------------------
// Triangle mesh with a uniform grid for ray casts. A tunnel's rays start inside the tube and
// cross empty cells until they meet a wall a few cells on, so a grid walked front to back (Amanatides
// & Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987) stops at the first
// wall; bounding-box trees fit a curved tube loosely and test every box the ray's interior path lies in.
// ------------------------------------------------------------------------------------------
struct TriangleMesh {
  struct Tri {
    Vec3 a, e1, e2, n;
  };
  std::vector<Tri> tris;
  // Cells (x fastest) list the triangles whose bounding box overlaps them (CSR arrays). The few
  // triangles far larger than the rest (a tunnel's entry and exit faces, 200 m across) are kept
  // out of the grid, which would otherwise have to span them, and tested for every ray.
  std::vector<int> large;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  double cell = 1.0;
  int nx = 0, ny = 0, nz = 0;
  std::vector<int> cell_start, cell_tris;

  void addQuad(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    addTri(a, b, c);
    addTri(a, c, d);
  }
  void addTri(const Vec3& a, const Vec3& b, const Vec3& c) {
    Tri t;
    t.a = a;
    t.e1 = b - a;
    t.e2 = c - a;
    const Vec3 n = t.e1.cross(t.e2);
    if (n.norm() < 1e-14) return;
    t.n = n.normalized();
    tris.push_back(t);
  }

  void triBounds(const Tri& t, Vec3* tlo, Vec3* thi) const {
    const Vec3 b = t.a + t.e1, c = t.a + t.e2;
    *tlo = t.a.cwiseMin(b).cwiseMin(c) - Vec3::Constant(1e-9);
    *thi = t.a.cwiseMax(b).cwiseMax(c) + Vec3::Constant(1e-9);
  }
  Eigen::Vector3i cellOf(const Vec3& p) const {
    const Vec3 q = (p - lo) / cell;
    return Eigen::Vector3i(std::clamp(static_cast<int>(std::floor(q.x())), 0, nx - 1),
                           std::clamp(static_cast<int>(std::floor(q.y())), 0, ny - 1),
                           std::clamp(static_cast<int>(std::floor(q.z())), 0, nz - 1));
  }

  void build() {
    cell_start.clear();
    cell_tris.clear();
    large.clear();
    if (tris.empty()) return;
    std::vector<double> extent(tris.size());
    for (std::size_t i = 0; i < tris.size(); ++i) {
      Vec3 tlo, thi;
      triBounds(tris[i], &tlo, &thi);
      extent[i] = (thi - tlo).maxCoeff();
    }
    std::vector<double> sorted = extent;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double large_extent = 20.0 * sorted[sorted.size() / 2];
    std::vector<bool> in_grid(tris.size());
    lo = Vec3::Constant(kInf);
    hi = Vec3::Constant(-kInf);
    for (std::size_t i = 0; i < tris.size(); ++i) {
      in_grid[i] = extent[i] <= large_extent;
      if (!in_grid[i]) {
        large.push_back(static_cast<int>(i));
        continue;
      }
      Vec3 tlo, thi;
      triBounds(tris[i], &tlo, &thi);
      lo = lo.cwiseMin(tlo);
      hi = hi.cwiseMax(thi);
    }
    // About two triangles per cell of the bounding volume, at most 2e6 cells.
    const Vec3 ext = (hi - lo).cwiseMax(Vec3::Constant(1e-6));
    const double n_grid = static_cast<double>(tris.size() - large.size());
    cell = std::max(std::cbrt(ext.prod() / (2.0 * n_grid)), std::cbrt(ext.prod() / 2.0e6));
    cell = std::min(cell, ext.maxCoeff());
    nx = std::max(1, static_cast<int>(std::ceil(ext.x() / cell)));
    ny = std::max(1, static_cast<int>(std::ceil(ext.y() / cell)));
    nz = std::max(1, static_cast<int>(std::ceil(ext.z() / cell)));
    const std::size_t cells = static_cast<std::size_t>(nx) * ny * nz;
    cell_start.assign(cells + 1, 0);
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<int> fill;
      if (pass == 1) {
        for (std::size_t c = 0; c < cells; ++c) cell_start[c + 1] += cell_start[c];
        cell_tris.resize(static_cast<std::size_t>(cell_start[cells]));
        fill.assign(cell_start.begin(), cell_start.end() - 1);
      }
      for (std::size_t i = 0; i < tris.size(); ++i) {
        if (!in_grid[i]) continue;
        Vec3 tlo, thi;
        triBounds(tris[i], &tlo, &thi);
        const Eigen::Vector3i a = cellOf(tlo), b = cellOf(thi);
        for (int z = a.z(); z <= b.z(); ++z)
          for (int y = a.y(); y <= b.y(); ++y)
            for (int x = a.x(); x <= b.x(); ++x) {
              const std::size_t c = x + static_cast<std::size_t>(nx) * (y + static_cast<std::size_t>(ny) * z);
              if (pass == 0)
                ++cell_start[c + 1];
              else
                cell_tris[static_cast<std::size_t>(fill[c]++)] = static_cast<int>(i);
            }
      }
    }
  }

  // Möller–Trumbore; the ray parameter of a hit in (1e-12, tmax), or +inf.
  static double intersect(const Tri& t, const Vec3& o, const Vec3& d, double tmax) noexcept {
    const Vec3 pv = d.cross(t.e2);
    const double det = t.e1.dot(pv);
    if (std::abs(det) < 1e-14) return kInf;
    const double idet = 1.0 / det;
    const Vec3 tv = o - t.a;
    const double u = tv.dot(pv) * idet;
    if (u < -1e-9 || u > 1.0 + 1e-9) return kInf;  // tolerance: rays through a shared edge
    const Vec3 qv = tv.cross(t.e1);
    const double v = d.dot(qv) * idet;
    if (v < -1e-9 || u + v > 1.0 + 1e-9) return kInf;
    const double tt = t.e2.dot(qv) * idet;
    return (tt > 1e-12 && tt < tmax) ? tt : kInf;
  }

  // Closest hit in (0, tmax] for a unit direction d; returns the triangle index or -1.
  int raycast(const Vec3& o, const Vec3& d, double* tmax) const noexcept {
    if (tris.empty()) return -1;
    int hit = -1;
    for (const int ti : large) {
      const double tt = intersect(tris[static_cast<std::size_t>(ti)], o, d, *tmax);
      if (tt < *tmax) {
        *tmax = tt;
        hit = ti;
      }
    }
    if (cell_start.empty()) return hit;
    // Clip the ray to the grid's box.
    double t0 = 0.0, t1 = *tmax;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(d(i)) < 1e-300) {
        if (o(i) < lo(i) || o(i) > hi(i)) return hit;
        continue;
      }
      double ta = (lo(i) - o(i)) / d(i), tb = (hi(i) - o(i)) / d(i);
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) return hit;
    }
    Eigen::Vector3i c = cellOf(o + t0 * d);
    Eigen::Vector3i step;
    Vec3 t_next, t_delta;
    for (int i = 0; i < 3; ++i) {
      if (d(i) > 0.0) {
        step(i) = 1;
        t_next(i) = (lo(i) + (c(i) + 1) * cell - o(i)) / d(i);
        t_delta(i) = cell / d(i);
      } else if (d(i) < 0.0) {
        step(i) = -1;
        t_next(i) = (lo(i) + c(i) * cell - o(i)) / d(i);
        t_delta(i) = -cell / d(i);
      } else {
        step(i) = 0;
        t_next(i) = kInf;
        t_delta(i) = kInf;
      }
    }
    const int dims[3] = {nx, ny, nz};
    for (;;) {
      const std::size_t ci = c.x() + static_cast<std::size_t>(nx) * (c.y() + static_cast<std::size_t>(ny) * c.z());
      for (int k = cell_start[ci]; k < cell_start[ci + 1]; ++k) {
        const int ti = cell_tris[static_cast<std::size_t>(k)];
        const double tt = intersect(tris[static_cast<std::size_t>(ti)], o, d, *tmax);
        if (tt < *tmax) {
          *tmax = tt;
          hit = ti;
        }
      }
      int axis = 0;
      t_next.minCoeff(&axis);
      const double t_exit = t_next(axis);
      // A hit inside this cell (or an earlier one) is the closest: every triangle the ray meets
      // before t_exit overlaps a cell visited so far.
      if (*tmax <= t_exit || t_exit > t1) break;
      c(axis) += step(axis);
      if (c(axis) < 0 || c(axis) >= dims[axis]) break;
      t_next(axis) += t_delta(axis);
    }
    return hit;
  }
};

}  // namespace detail

// ------------------------------------------------------------------------------------------
// Tunnel construction and validation
// ------------------------------------------------------------------------------------------
namespace {

std::shared_ptr<detail::TunnelGeometry> buildTunnel(const TunnelSpec& spec) {
  auto g = std::make_shared<detail::TunnelGeometry>();
  Vec3 pos = spec.entry_m;
  double psi = spec.heading_deg * kDeg;
  double s = 0.0;
  for (const TunnelPiece& tp : spec.pieces) {
    detail::Piece pc;
    pc.kind = tp.kind;
    pc.s0 = s;
    pc.start = pos;
    pc.psi0 = psi;
    if (tp.kind == PieceKind::kArc) {
      pc.r = tp.radius_m;
      pc.alpha = tp.angle_deg * kDeg;
      pc.sigma = tp.turn == TurnDirection::kLeft ? 1.0 : -1.0;
      pc.len = pc.r * pc.alpha;
      // Centre on the inside of the turn; the start point sits at angle phi0 around it.
      pc.c = Vec2(pos.x() - pc.sigma * pc.r * std::sin(psi), pos.y() + pc.sigma * pc.r * std::cos(psi));
      pc.phi0 = psi - pc.sigma * 0.5 * kPi;
      const double ang = pc.phi0 + pc.sigma * pc.alpha;
      pc.dir0 = Vec2(std::cos(pc.phi0), std::sin(pc.phi0));
      pc.dir1 = Vec2(std::cos(ang), std::sin(ang));
      pos = Vec3(pc.c.x() + pc.r * pc.dir1.x(), pc.c.y() + pc.r * pc.dir1.y(), pos.z());
      psi += pc.sigma * pc.alpha;
    } else {
      double pitch = 0.0;
      if (tp.kind == PieceKind::kSloped)
        pitch = tp.rise_m != 0.0 ? std::asin(tp.rise_m / tp.length_m) : tp.pitch_deg * kDeg;
      pc.len = tp.length_m;
      pc.t = Vec3(std::cos(psi) * std::cos(pitch), std::sin(psi) * std::cos(pitch), std::sin(pitch));
      pc.lat = Vec3(-std::sin(psi), std::cos(psi), 0.0);
      pc.up = pc.t.cross(pc.lat);
      pos = pos + pc.len * pc.t;
    }
    s += pc.len;
    g->pieces.push_back(pc);
  }
  g->L = s;
  if (spec.profile.empty()) {
    ProfilePoint pp;
    pp.s_m = 0.0;
    pp.width_m = spec.width_m;
    pp.height_m = spec.height_m;
    g->profile.push_back(pp);
  } else {
    g->profile = spec.profile;
  }
  g->openings = spec.openings;
  return g;
}

}  // namespace

void TunnelSpec::validate() const {
  requireFinite("entry_m", entry_m);
  requireFinite("heading_deg", heading_deg);
  if (profile.empty()) {
    requirePositive("width_m", width_m);
    requirePositive("height_m", height_m);
  }
  if (pieces.empty()) throw ConfigError("pieces", "a tunnel needs at least one piece");
  for (std::size_t i = 0; i < pieces.size(); ++i)
    withPrefix("pieces[" + std::to_string(i) + "]", [&] { pieces[i].validate(); });
  for (std::size_t i = 0; i < profile.size(); ++i) {
    withPrefix("profile[" + std::to_string(i) + "]", [&] { profile[i].validate(); });
    if (i > 0 && !(profile[i].s_m > profile[i - 1].s_m))
      throw ConfigError("profile[" + std::to_string(i) + "].s_m", "profile points must be in increasing s");
  }
  for (std::size_t i = 0; i < boxes.size(); ++i)
    withPrefix("boxes[" + std::to_string(i) + "]", [&] { boxes[i].validate(); });
  for (std::size_t i = 0; i < fans.size(); ++i)
    withPrefix("fans[" + std::to_string(i) + "]", [&] { fans[i].validate(); });

  const auto g = buildTunnel(*this);
  double w_max = 0.0, h_max = 0.0;
  for (const ProfilePoint& pp : g->profile) {
    w_max = std::max(w_max, pp.width_m);
    h_max = std::max(h_max, pp.height_m);
  }
  for (std::size_t i = 0; i < openings.size(); ++i) {
    withPrefix("openings[" + std::to_string(i) + "]", [&] { openings[i].validate(); });
    if (openings[i].s_start_m < 0.0 || openings[i].s_end_m > g->L)
      throw ConfigError("openings[" + std::to_string(i) + "].s_end_m",
                        "opening must lie within the tunnel length [0, " + detail::str(g->L) + "]");
  }
  for (std::size_t i = 0; i < pieces.size(); ++i)
    if (pieces[i].kind == PieceKind::kArc && !(pieces[i].radius_m > 0.5 * w_max))
      throw ConfigError("pieces[" + std::to_string(i) + "].radius_m",
                        "must exceed half the tunnel width (" + detail::str(0.5 * w_max) +
                            " m), or the inner wall folds onto itself");

  // Sample the centre line; the tube comes back onto itself where a far-away part of the line
  // crosses the cross-section plane at another point within the cross-section.
  const double ds = std::max(0.02, g->L / 800.0);
  const int n = std::max(2, static_cast<int>(std::ceil(g->L / ds)) + 1);
  std::vector<detail::Frame> fr(static_cast<std::size_t>(n));
  std::vector<double> ss(static_cast<std::size_t>(n)), ww(static_cast<std::size_t>(n)), hh(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double si = g->L * i / (n - 1);
    ss[static_cast<std::size_t>(i)] = si;
    fr[static_cast<std::size_t>(i)] = g->frameAt(si);
    double dw, dh;
    g->profileAt(si, &ww[static_cast<std::size_t>(i)], &hh[static_cast<std::size_t>(i)], &dw, &dh);
    if (ground_outside && fr[static_cast<std::size_t>(i)].pos.z() < entry_m.z() - 1e-9)
      throw ConfigError("pieces", "the tunnel floor goes below the ground (z = " + detail::str(entry_m.z()) +
                                      ") at s = " + detail::str(si) + "; set ground_outside: false");
  }
  const double gap = 2.0 * std::max(w_max, h_max);
  for (int i = 0; i < n; ++i) {
    const detail::Frame& a = fr[static_cast<std::size_t>(i)];
    for (int j = 0; j < n; ++j) {
      if (std::abs(ss[static_cast<std::size_t>(i)] - ss[static_cast<std::size_t>(j)]) < gap) continue;
      // A far-away centre-line sample inside the slab of cross-section i (one sample spacing
      // thick) and within the two cross-sections' extent: the tube runs into itself there.
      const Vec3 x = fr[static_cast<std::size_t>(j)].pos - a.pos;
      if (std::abs(x.dot(a.t)) > 0.5 * ds + 1e-9) continue;
      const double wl = 0.5 * (ww[static_cast<std::size_t>(i)] + ww[static_cast<std::size_t>(j)]);
      if (std::abs(x.dot(a.lat)) < wl && x.dot(a.up) < hh[static_cast<std::size_t>(i)] &&
          x.dot(a.up) > -hh[static_cast<std::size_t>(j)])
        throw ConfigError("pieces", "the centre line comes back into its own tube (s = " +
                                        detail::str(ss[static_cast<std::size_t>(i)]) + " m and s = " +
                                        detail::str(ss[static_cast<std::size_t>(j)]) + " m): self-intersecting tunnel");
    }
  }
  // The open regions beyond the entry and exit faces must not reach back into the tube.
  const detail::Frame e0 = g->frameAt(0.0), e1 = g->frameAt(g->L);
  for (int i = 0; i < n; ++i) {
    const detail::Frame& f = fr[static_cast<std::size_t>(i)];
    for (double side : {-1.0, 1.0}) {
      const Vec3 c = f.pos + side * 0.5 * ww[static_cast<std::size_t>(i)] * f.lat;
      if ((c - e0.pos).dot(e0.t) < -1e-6)
        throw ConfigError("pieces", "the tunnel curls back behind its entry face (s = " +
                                        detail::str(ss[static_cast<std::size_t>(i)]) + " m)");
      if ((c - e1.pos).dot(e1.t) > 1e-6)
        throw ConfigError("pieces", "the tunnel reaches beyond its exit face (s = " +
                                        detail::str(ss[static_cast<std::size_t>(i)]) + " m)");
    }
  }
}

// ------------------------------------------------------------------------------------------
// World
// ------------------------------------------------------------------------------------------
World::World(const TunnelSpec& spec) : name_(spec.name) {
  spec.validate();
  auto g = buildTunnel(spec);
  tunnel_ = g;
  if (spec.ground_outside) planes_.push_back(Plane{Vec3::UnitZ(), spec.entry_m.z()});
  boxes_ = spec.boxes;
  fans_ = spec.fans;

  // Mesh: quads between cross-sections at every piece boundary, profile point, opening edge
  // and every degree of arc.
  auto mesh = std::make_shared<detail::TriangleMesh>();
  std::vector<double> cuts{0.0, g->L};
  for (const detail::Piece& pc : g->pieces) {
    cuts.push_back(pc.s0);
    if (pc.kind == PieceKind::kArc) {
      const int m = std::max(1, static_cast<int>(std::ceil(pc.alpha / kDeg)));
      for (int i = 1; i < m; ++i) cuts.push_back(pc.s0 + pc.len * i / m);
    }
  }
  for (const ProfilePoint& pp : g->profile)
    if (pp.s_m > 0.0 && pp.s_m < g->L) cuts.push_back(pp.s_m);
  for (const OpeningSpec& o : g->openings) {
    cuts.push_back(o.s_start_m);
    cuts.push_back(o.s_end_m);
  }
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end(), [](double a, double b) { return std::abs(a - b) < 1e-9; }),
             cuts.end());
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double sa = cuts[i], sb = cuts[i + 1];
    const double sm = 0.5 * (sa + sb);
    const int k = g->pieceAt(sm);
    double wa, ha, wb, hb, dw, dh;
    g->profileAt(sa, &wa, &ha, &dw, &dh);
    g->profileAt(sb, &wb, &hb, &dw, &dh);
    auto P = [&](double s, double l, double u) { return g->point(k, s, l, u); };
    // floor (normal up), ceiling, left wall, right wall
    mesh->addQuad(P(sa, 0.5 * wa, 0), P(sa, -0.5 * wa, 0), P(sb, -0.5 * wb, 0), P(sb, 0.5 * wb, 0));
    mesh->addQuad(P(sa, 0.5 * wa, ha), P(sb, 0.5 * wb, hb), P(sb, -0.5 * wb, hb), P(sa, -0.5 * wa, ha));
    for (WallSide side : {WallSide::kLeft, WallSide::kRight}) {
      const double sg = side == WallSide::kLeft ? 0.5 : -0.5;
      std::vector<std::pair<double, double>> bands{{0.0, kInf}};
      for (const OpeningSpec& o : g->openings) {
        if (o.side != side || sm < o.s_start_m || sm > o.s_end_m) continue;
        std::vector<std::pair<double, double>> next;
        for (auto [lo, hi] : bands) {
          if (o.bottom_m > lo) next.emplace_back(lo, std::min(hi, o.bottom_m));
          if (o.top_m < hi) next.emplace_back(std::max(lo, o.top_m), hi);
        }
        bands = next;
      }
      for (auto [lo, hi] : bands) {
        const double ua0 = std::min(lo, ha), ua1 = std::min(hi, ha);
        const double ub0 = std::min(lo, hb), ub1 = std::min(hi, hb);
        if (ua1 - ua0 < 1e-9 && ub1 - ub0 < 1e-9) continue;
        mesh->addQuad(P(sa, sg * wa, ua0), P(sb, sg * wb, ub0), P(sb, sg * wb, ub1), P(sa, sg * wa, ua1));
      }
    }
  }
  // The entry and exit faces of the solid block around the tube, with the mouth cut out. Each
  // face reaches out (to 200 m) but stops where the other end's open half-space begins, so a
  // curved tunnel's entry face does not wall off the air beyond its exit.
  const double E = 200.0;
  for (int end = 0; end < 2; ++end) {
    const double s = end == 0 ? 0.0 : g->L;
    const int k = end == 0 ? 0 : static_cast<int>(g->pieces.size()) - 1;
    double w, h, dw, dh;
    g->profileAt(s, &w, &h, &dw, &dh);
    const detail::Frame other = g->frameAt(end == 0 ? g->L : 0.0);
    const Vec3 n_other = end == 0 ? other.t : Vec3(-other.t);  // outward normal of the other face
    auto P = [&](double l, double u) { return g->point(k, s, l, u); };
    auto reach = [&](const Vec3& from, const Vec3& dir) {
      const double den = (dir).dot(n_other);
      const double c0 = (from - other.pos).dot(n_other);
      if (den > 1e-12) return std::clamp(-c0 / den, 0.0, E);
      return E;
    };
    const Vec3 mid = P(0.0, 0.5 * h);
    const Vec3 dl = P(1.0, 0.5 * h) - mid, du = P(0.0, 0.5 * h + 1.0) - mid;
    const double el = std::max(0.5 * w, reach(P(0.5 * w, 0.5 * h), dl) + 0.5 * w);
    const double er = std::max(0.5 * w, reach(P(-0.5 * w, 0.5 * h), -dl) + 0.5 * w);
    const double eu = std::max(h, reach(P(0.0, h), du) + h);
    mesh->addQuad(P(-er, -E), P(el, -E), P(el, 0), P(-er, 0));
    mesh->addQuad(P(-er, h), P(el, h), P(el, eu), P(-er, eu));
    mesh->addQuad(P(0.5 * w, 0), P(el, 0), P(el, h), P(0.5 * w, h));
    mesh->addQuad(P(-er, 0), P(-0.5 * w, 0), P(-0.5 * w, h), P(-er, h));
  }
  mesh->build();
  mesh_ = mesh;
  finishSetup();
}

World::World(const RoomSpec& spec) : name_(spec.name) {
  spec.validate();
  if (spec.has_floor) planes_.push_back(Plane{Vec3::UnitZ(), spec.floor_z_m});
  if (spec.has_ceiling) planes_.push_back(Plane{-Vec3::UnitZ(), -spec.ceiling_z_m});
  for (const WallSpec& w : spec.walls) {
    const Vec3 n = w.normal.normalized();
    planes_.push_back(Plane{n, n.dot(w.point_m)});
  }
  boxes_ = spec.boxes;
  fans_ = spec.fans;
  finishSetup();
}

World::~World() = default;
World::World(const World&) = default;
World& World::operator=(const World&) = default;

void World::finishSetup() {
  fan_axis_.clear();
  for (const FanSpec& f : fans_) fan_axis_.push_back(f.axis.normalized());
  bounds_ = computeBounds();
}

double World::planesDistance(const Vec3& p) const noexcept {
  double d = kInf;
  for (const Plane& pl : planes_) d = std::min(d, pl.n.dot(p) - pl.d);
  return d;
}

double World::boxesDistance(const Vec3& p) const noexcept {
  double d = kInf;
  for (const BoxSpec& b : boxes_) d = std::min(d, boxSignedDistance(b, p));
  return d;
}

double World::signedDistance(const Vec3& p) const noexcept {
  if (!p.allFinite()) return kNaN;
  double d = std::min(planesDistance(p), boxesDistance(p));
  if (tunnel_) d = std::min(d, tunnel_->signedDistance(p));
  return d;
}

void World::nearestSurface(const Vec3& p, Vec3* point, Vec3* normal) const noexcept {
  const double d = signedDistance(p);
  const double h = 1e-6;
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    Vec3 a = p, b = p;
    a(i) += h;
    b(i) -= h;
    g(i) = (signedDistance(a) - signedDistance(b)) / (2.0 * h);
  }
  const double gn = g.norm();
  const Vec3 n = gn > 1e-12 ? Vec3(g / gn) : Vec3::UnitZ();
  if (normal) *normal = n;
  if (point) *point = p - d * n;
}

RayHit World::raycast(const Vec3& o, const Vec3& dir, double max_range) const noexcept {
  RayHit hit;
  const double dn = dir.norm();
  if (!o.allFinite() || !dir.allFinite() || !(dn > 0.0) || !(max_range > 0.0)) return hit;
  const Vec3 d = dir / dn;
  double best = max_range;
  Vec3 nbest = Vec3::Zero();
  bool any = false;
  for (const Plane& pl : planes_) {
    const double sd = pl.n.dot(o) - pl.d;
    const double den = pl.n.dot(d);
    if (sd <= 0.0) {  // origin already behind the plane
      best = 0.0;
      nbest = pl.n;
      any = true;
      continue;
    }
    if (den >= 0.0) continue;
    const double t = sd / -den;
    if (t < best) {
      best = t;
      nbest = pl.n;
      any = true;
    }
  }
  for (const BoxSpec& b : boxes_) {
    double t0 = 0.0, t1 = best;
    int axis = -1;
    bool ok = true;
    for (int i = 0; i < 3 && ok; ++i) {
      if (std::abs(d(i)) < 1e-15) {
        if (o(i) < b.min_m(i) || o(i) > b.max_m(i)) ok = false;
        continue;
      }
      double ta = (b.min_m(i) - o(i)) / d(i), tb = (b.max_m(i) - o(i)) / d(i);
      if (ta > tb) std::swap(ta, tb);
      if (ta > t0) {
        t0 = ta;
        axis = i;
      }
      t1 = std::min(t1, tb);
      if (t0 > t1) ok = false;
    }
    if (ok && t0 < best) {
      best = t0;
      nbest = Vec3::Zero();
      if (axis >= 0) nbest(axis) = d(axis) > 0 ? -1.0 : 1.0;
      any = true;
    }
  }
  if (mesh_) {
    double t = best;
    const int tri = mesh_->raycast(o, d, &t);
    if (tri >= 0) {
      best = t;
      nbest = mesh_->tris[static_cast<std::size_t>(tri)].n;
      any = true;
    }
  }
  if (!any) return hit;
  hit.hit = true;
  hit.distance_m = best;
  hit.point_W = o + best * d;
  hit.normal_W = nbest.dot(d) > 0.0 ? Vec3(-nbest) : nbest;
  return hit;
}

void World::surfaces(const Vec3& p, double range, LocalSurfaces* out) const noexcept {
  detail::Local loc;
  surfacesAt(p, range, out, &loc);
}

bool World::surfacesAt(const Vec3& p, double range, LocalSurfaces* out, detail::Local* loc) const noexcept {
  out->count = 0;
  if (!p.allFinite()) return false;
  bool in_tube = false;
  if (tunnel_) in_tube = tunnel_->surfaces(p, out, loc);
  // The ground plane outside a tunnel is replaced by the tunnel's own floor inside it.
  for (std::size_t i = 0; i < planes_.size(); ++i) {
    if (tunnel_ && in_tube && i == 0) continue;
    push(out, planes_[i].n, planes_[i].n.dot(p) - planes_[i].d);
  }
  for (const BoxSpec& b : boxes_) {
    for (int axis = 0; axis < 3; ++axis) {
      for (int sgn = -1; sgn <= 1; sgn += 2) {
        const double face = sgn > 0 ? b.max_m(axis) : b.min_m(axis);
        const double d = sgn * (p(axis) - face);
        if (d < -0.05 || d > range) continue;
        bool over = true;
        for (int j = 0; j < 3; ++j)
          if (j != axis && (p(j) < b.min_m(j) || p(j) > b.max_m(j))) over = false;
        if (!over) continue;
        Vec3 n = Vec3::Zero();
        n(axis) = sgn;
        push(out, n, d);
      }
    }
  }
  return in_tube;
}

CrossSectionDistances World::crossSection(const Vec3& p, double range) const noexcept {
  CrossSectionDistances cs;
  cs.floor_m = cs.ceiling_m = cs.left_m = cs.right_m = kInf;
  if (!p.allFinite()) return cs;
  LocalSurfaces ls;
  detail::Local loc;
  if (surfacesAt(p, range, &ls, &loc)) {
    cs.tangent = loc.t;
    cs.lateral = loc.lat;
    cs.up = loc.up;
  } else {
    // Rooms: the lateral axis faces the nearest wall, so that wall is the "right" one.
    double dmin = kInf;
    for (int i = 0; i < ls.count; ++i) {
      const SurfacePatch& s = ls.patch[static_cast<std::size_t>(i)];
      if (s.kind == SurfaceKind::kWall && s.distance_m < dmin) {
        dmin = s.distance_m;
        Vec3 lat(s.normal.x(), s.normal.y(), 0.0);
        if (lat.norm() > 1e-9) {
          cs.lateral = lat.normalized();
          cs.tangent = cs.lateral.cross(Vec3::UnitZ());
        }
      }
    }
  }
  for (int i = 0; i < ls.count; ++i) {
    const SurfacePatch& s = ls.patch[static_cast<std::size_t>(i)];
    const double d = std::max(0.0, s.distance_m);
    if (s.normal.dot(cs.up) > 0.7) cs.floor_m = std::min(cs.floor_m, d);
    else if (s.normal.dot(cs.up) < -0.7) cs.ceiling_m = std::min(cs.ceiling_m, d);
    else if (s.normal.dot(cs.lateral) > 0.7) cs.right_m = std::min(cs.right_m, d);
    else if (s.normal.dot(cs.lateral) < -0.7) cs.left_m = std::min(cs.left_m, d);
  }
  return cs;
}

// Round turbulent jet (Pope, Turbulent Flows, 2000, §5.1): beyond the potential core the
// centre-line speed decays as U_c = U_0 B D / x (B ≈ 5.8) and the profile is self-similar,
// U = U_c exp(-ln2 (r / r_½)²), with half-width r_½ = S x (spreading rate S ≈ 0.094). Inside
// the core (x < B D) we keep U_c = U_0 and r_½ = D/2, which meets the far-field law at x ≈ B D.
Vec3 World::fanVelocity(const Vec3& p) const noexcept {
  Vec3 v = Vec3::Zero();
  constexpr double B = 5.8, S = 0.094, ln2 = 0.69314718055994531;
  for (std::size_t i = 0; i < fans_.size(); ++i) {
    const FanSpec& f = fans_[i];
    const Vec3& a = fan_axis_[i];
    const Vec3 q = p - f.position_m;
    const double x = q.dot(a);
    if (x <= 0.0) continue;
    const double r = (q - x * a).norm();
    const double uc = f.speed_m_s * std::min(1.0, B * f.diameter_m / x);
    const double rh = std::max(0.5 * f.diameter_m, S * x);
    v += uc * std::exp(-ln2 * (r / rh) * (r / rh)) * a;
  }
  return v;
}

double World::tunnelLength() const noexcept { return tunnel_ ? tunnel_->L : 0.0; }

Vec3 World::centerlinePoint(double s) const noexcept {
  if (!tunnel_ || !std::isfinite(s)) return nanVec3();
  double w, h, dw, dh;
  tunnel_->profileAt(std::clamp(s, 0.0, tunnel_->L), &w, &h, &dw, &dh);
  const detail::Frame f = tunnel_->frameAt(s);
  return f.pos + 0.5 * h * f.up;
}

Vec3 World::centerlineTangent(double s) const noexcept {
  if (!tunnel_ || !std::isfinite(s)) return nanVec3();
  return tunnel_->frameAt(s).t;
}

Vec2 World::crossSectionSize(double s) const noexcept {
  if (!tunnel_ || !std::isfinite(s)) return Vec2(kNaN, kNaN);
  double w, h, dw, dh;
  tunnel_->profileAt(s, &w, &h, &dw, &dh);
  return Vec2(w, h);
}

TunnelCoords World::project(const Vec3& p) const noexcept {
  TunnelCoords c;
  if (!tunnel_ || !p.allFinite()) return c;
  const detail::Local loc = tunnel_->locate(p);
  double w, h, dw, dh;
  tunnel_->profileAt(std::clamp(loc.s, 0.0, tunnel_->L), &w, &h, &dw, &dh);
  c.s_m = loc.s;
  c.lateral_m = loc.l;
  c.height_m = loc.u;
  c.vertical_offset_m = loc.u - 0.5 * h;
  return c;
}

Vec3 World::entryPoint() const noexcept { return centerlinePoint(0.0); }
Vec3 World::exitPoint() const noexcept { return tunnel_ ? centerlinePoint(tunnel_->L) : nanVec3(); }

Aabb World::computeBounds() const noexcept {
  Aabb b;
  Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
  if (tunnel_) {
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      const double s = tunnel_->L * i / n;
      const int k = tunnel_->pieceAt(s);
      double w, h, dw, dh;
      tunnel_->profileAt(s, &w, &h, &dw, &dh);
      for (double l : {-0.5 * w, 0.5 * w})
        for (double u : {0.0, h}) {
          const Vec3 q = tunnel_->point(k, s, l, u);
          lo = lo.cwiseMin(q);
          hi = hi.cwiseMax(q);
        }
    }
  }
  for (const BoxSpec& bx : boxes_) {
    lo = lo.cwiseMin(bx.min_m);
    hi = hi.cwiseMax(bx.max_m);
  }
  for (const FanSpec& f : fans_) {
    lo = lo.cwiseMin(f.position_m);
    hi = hi.cwiseMax(f.position_m);
  }
  if (!tunnel_) {
    for (const Plane& pl : planes_) {
      if (std::abs(pl.n.z()) > 0.7) {
        const double z = pl.d / pl.n.z();
        lo.z() = std::min(lo.z(), z);
        hi.z() = std::max(hi.z(), z);
      } else {
        const Vec3 q = pl.d * pl.n;  // the plane's point nearest the origin
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
    }
    for (int i = 0; i < 2; ++i)
      if (!(hi(i) > lo(i))) {
        lo(i) = std::min(std::isfinite(lo(i)) ? lo(i) : 0.0, -2.0);
        hi(i) = std::max(std::isfinite(hi(i)) ? hi(i) : 0.0, 2.0);
      }
    if (!std::isfinite(lo.z())) lo.z() = 0.0;
    if (!(hi.z() > lo.z())) hi.z() = lo.z() + 2.0;
  }
  b.min_m = lo;
  b.max_m = hi;
  return b;
}

int World::meshTriangleCount() const noexcept { return mesh_ ? static_cast<int>(mesh_->tris.size()) : 0; }

}  // namespace dapcf
