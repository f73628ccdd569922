// World geometry: the tube around a corridor and rooms, with analytic signed distance and surface
// queries, and a triangle mesh of the tunnel walls in a uniform grid for ray casts.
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
// Longest stretch of tube wall one mesh quad covers (see the mesh's ray-cast grid).
constexpr double kMeshSegmentM = 0.2;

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
// The tube around the corridor
// ------------------------------------------------------------------------------------------
namespace {

// Corners of the cross-section at s for the mesh; at a pitch junction the ceiling corners sit
// on the mitre of the two pieces' ceilings.
Vec3 meshPoint(const Corridor& c, int k, double s, double l, double u) noexcept {
  const CorridorFrame f = c.frame(k, s);
  Vec3 up = f.up;
  const std::vector<CorridorPiece>& pieces = c.pieces();
  const CorridorPiece& pc = pieces[static_cast<std::size_t>(k)];
  const CorridorPiece* other = nullptr;
  if (std::abs(s - pc.s0_m) < 1e-12 && k > 0) other = &pieces[static_cast<std::size_t>(k - 1)];
  if (std::abs(s - (pc.s0_m + pc.length_m)) < 1e-12 && k + 1 < static_cast<int>(pieces.size()))
    other = &pieces[static_cast<std::size_t>(k + 1)];
  if (other != nullptr && other->kind != PieceKind::kArc && pc.kind != PieceKind::kArc) {
    const Vec3 m = (pc.up + other->up).normalized();
    up = m / m.dot(pc.up);
  }
  return f.floor_W + l * f.lateral + u * up;
}

}  // namespace

bool World::inOpening(WallSide side, double s, double u) const noexcept {
  for (const OpeningSpec& o : openings_)
    if (o.side == side && s >= o.s_start_m && s <= o.s_end_m && u >= o.bottom_m && u <= o.top_m) return true;
  return false;
}

double World::tubeDistance(const Vec3& p) const noexcept {
  const CorridorLocation loc = corridor_->locate(p);
  const double L = corridor_->length();
  const CorridorSection sec = corridor_->section(std::clamp(loc.s_m, 0.0, L));
  const double w = sec.width_m, h = sec.height_m, dw = sec.width_slope, dh = sec.height_slope;
  if (loc.s_m < 0.0 || loc.s_m > L) {
    // In front of an open face: distance to the face plane, or to the rim of the mouth.
    const double depth = loc.s_m < 0.0 ? -loc.s_m : loc.s_m - L;
    const bool window = std::abs(loc.lateral_m) < 0.5 * w && loc.up_m > 0.0 && loc.up_m < h;
    if (!window) return depth;
    const double rim = std::min({0.5 * w - std::abs(loc.lateral_m), loc.up_m, h - loc.up_m});
    return std::sqrt(depth * depth + rim * rim);
  }
  const double kw = 1.0 / std::sqrt(1.0 + 0.25 * dw * dw);
  const double kh = 1.0 / std::sqrt(1.0 + dh * dh);
  const double gl = (0.5 * w - loc.lateral_m) * kw;
  const double gr = (0.5 * w + loc.lateral_m) * kw;
  const double gf = loc.up_m;
  const double gc = (h - loc.up_m) * kh;
  double sd = std::min({gl, gr, gf, gc});
  if (sd < 0.0) {
    // Inside the solid around the tube: the way out is back into the tube or out of a face.
    const double el = std::max({0.0, -gl, -gr});
    const double eu = std::max({0.0, -gf, -gc});
    sd = -std::min({std::sqrt(el * el + eu * eu), loc.s_m, L - loc.s_m});
  }
  for (const OpeningSpec& o : openings_) {
    // The hole and the free space beyond it, as a prism reaching back to the opposite wall.
    const double across = o.side == WallSide::kLeft ? gr : gl;
    const double prism =
        std::min({loc.s_m - o.s_start_m, o.s_end_m - loc.s_m, loc.up_m - o.bottom_m, o.top_m - loc.up_m, across});
    sd = std::max(sd, prism);
  }
  return sd;
}

// Appends the tube's surfaces around p; returns whether p lies within [0, L] along the tube.
bool World::tubeSurfaces(const Vec3& p, LocalSurfaces* out, CorridorLocation* where) const noexcept {
  const CorridorLocation loc = corridor_->locate(p);
  *where = loc;
  const double L = corridor_->length();
  const CorridorSection sec = corridor_->section(std::clamp(loc.s_m, 0.0, L));
  const double w = sec.width_m, h = sec.height_m, dw = sec.width_slope, dh = sec.height_slope;
  if (loc.s_m < 0.0 || loc.s_m > L) {
    const bool window = std::abs(loc.lateral_m) < 0.5 * w && loc.up_m > 0.0 && loc.up_m < h;
    if (!window) push(out, loc.s_m < 0.0 ? Vec3(-loc.tangent) : loc.tangent, loc.s_m < 0.0 ? -loc.s_m : loc.s_m - L);
    return false;
  }
  push(out, loc.up, loc.up_m);
  {
    const Vec3 g = dh * loc.tangent - loc.up;
    const double gn = g.norm();
    push(out, g / gn, (h - loc.up_m) / gn);
  }
  if (!inOpening(WallSide::kLeft, loc.s_m, loc.up_m)) {
    const Vec3 g = 0.5 * dw * loc.tangent - loc.lateral;
    const double gn = g.norm();
    push(out, g / gn, (0.5 * w - loc.lateral_m) / gn);
  }
  if (!inOpening(WallSide::kRight, loc.s_m, loc.up_m)) {
    const Vec3 g = 0.5 * dw * loc.tangent + loc.lateral;
    const double gn = g.norm();
    push(out, g / gn, (0.5 * w + loc.lateral_m) / gn);
  }
  return true;
}

// ------------------------------------------------------------------------------------------
// Triangle mesh with a uniform grid for ray casts. A tunnel's rays start inside the tube and
// cross empty cells until they meet a wall a few cells on, so a grid walked front to back (Amanatides
// & Woo, "A fast voxel traversal algorithm for ray tracing", Eurographics 1987) stops at the first
// wall; bounding-box trees fit a curved tube loosely and test every box the ray's interior path lies in.
// ------------------------------------------------------------------------------------------
namespace detail {

struct TriangleMesh {
  struct Tri {
    Vec3 a, e1, e2, n;
  };
  std::vector<Tri> tris;
  // Cells (x fastest) list the triangles whose bounding box overlaps them (CSR arrays). The
  // triangles far larger than the rest (a tunnel's entry and exit faces, 200 m across, which the
  // builder declares far-reaching, and any 20x the median size) are kept out of the grid, which
  // would otherwise have to span them, and tested after it against the best hit so far.
  std::vector<int> large;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  double cell = 1.0;
  int nx = 0, ny = 0, nz = 0;
  std::vector<int> cell_start, cell_tris;

  void addQuad(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d, bool far_reaching = false) {
    for (const auto& [p, q] : {std::pair<Vec3, Vec3>{b, c}, std::pair<Vec3, Vec3>{c, d}}) {
      const std::size_t before = tris.size();
      addTri(a, p, q);
      if (far_reaching && tris.size() > before) large.push_back(static_cast<int>(before));
    }
  }
  // Out of line: inlined, the rounding of the normal (how the cross product is contracted into
  // FMAs) would change with the code around each caller, and every ray's normal with it.
  [[gnu::noinline]] void addTri(const Vec3& a, const Vec3& b, const Vec3& c) {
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
    std::vector<bool> far(tris.size(), false);
    for (const int i : large) far[static_cast<std::size_t>(i)] = true;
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
      in_grid[i] = !far[i] && extent[i] <= large_extent;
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

  // Whether the ray can meet the triangle's plane in (0, tmax], with a margin for rounding: two
  // dot products reject the walls a ray moves away from or reaches only beyond its best hit
  // before the full test (whose result alone is used).
  static bool planeMayHit(const Tri& t, const Vec3& o, const Vec3& d, double tmax) noexcept {
    const double den = t.n.dot(d), num = t.n.dot(t.a - o);
    if (num * den <= 0.0) return std::abs(num) <= 1e-9;  // behind the origin, or parallel
    return std::abs(num) <= (tmax * (1.0 + 1e-9) + 1e-9) * std::abs(den);
  }

  // Closest hit in (0, tmax] for a unit direction d; returns the triangle index or -1.
  int raycast(const Vec3& o, const Vec3& d, double* tmax) const noexcept {
    if (tris.empty()) return -1;
    int hit = gridRaycast(o, d, tmax);
    // The large faces after the grid, each first against its plane: a ray that has met a wall
    // of the tube rarely reaches one (it lies beyond the tube's ends).
    for (const int ti : large) {
      const Tri& t = tris[static_cast<std::size_t>(ti)];
      if (!planeMayHit(t, o, d, *tmax)) continue;
      const double tt = intersect(t, o, d, *tmax);
      if (tt < *tmax) {
        *tmax = tt;
        hit = ti;
      }
    }
    return hit;
  }

  int gridRaycast(const Vec3& o, const Vec3& d, double* tmax) const noexcept {
    int hit = -1;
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
        const Tri& t = tris[static_cast<std::size_t>(ti)];
        if (!planeMayHit(t, o, d, *tmax)) continue;
        const double tt = intersect(t, o, d, *tmax);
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
// Tunnel validation
// ------------------------------------------------------------------------------------------
CorridorSpec TunnelSpec::corridor() const {
  CorridorSpec c;
  c.entry_m = entry_m;
  c.heading_deg = heading_deg;
  c.width_m = width_m;
  c.height_m = height_m;
  c.pieces = pieces;
  c.profile = profile;
  return c;
}

namespace {

// The tunnel's corridor, built once the whole spec has passed: the corridor's own checks in its
// constructor, then the world's (boxes, fans, openings, the ground, the open ends).
std::shared_ptr<const Corridor> checkedCorridor(const TunnelSpec& spec) {
  auto c = std::make_shared<const Corridor>(spec.corridor());
  for (std::size_t i = 0; i < spec.boxes.size(); ++i)
    withPrefix("boxes[" + std::to_string(i) + "]", [&] { spec.boxes[i].validate(); });
  for (std::size_t i = 0; i < spec.fans.size(); ++i)
    withPrefix("fans[" + std::to_string(i) + "]", [&] { spec.fans[i].validate(); });
  const double L = c->length();
  for (std::size_t i = 0; i < spec.openings.size(); ++i) {
    withPrefix("openings[" + std::to_string(i) + "]", [&] { spec.openings[i].validate(); });
    if (spec.openings[i].s_start_m < 0.0 || spec.openings[i].s_end_m > L)
      throw ConfigError("openings[" + std::to_string(i) + "].s_end_m",
                        "opening must lie within the tunnel length [0, " + detail::str(L) + "]");
  }
  // Sampled at the spacing of the corridor's own checks.
  const double ds = std::max(0.02, L / 800.0);
  const int n = std::max(2, static_cast<int>(std::ceil(L / ds)) + 1);
  std::vector<CorridorFrame> fr(static_cast<std::size_t>(n));
  std::vector<double> ss(fr.size()), ww(fr.size());
  for (std::size_t i = 0; i < fr.size(); ++i) {
    ss[i] = L * static_cast<double>(i) / (n - 1);
    fr[i] = c->frameAt(ss[i]);
    ww[i] = c->section(ss[i]).width_m;
    if (spec.ground_outside && fr[i].floor_W.z() < spec.entry_m.z() - 1e-9)
      throw ConfigError("pieces", "the tunnel floor goes below the ground (z = " + detail::str(spec.entry_m.z()) +
                                      ") at s = " + detail::str(ss[i]) + "; set ground_outside: false");
  }
  // The open regions beyond the entry and exit faces must not reach back into the tube.
  const CorridorFrame e0 = c->frameAt(0.0), e1 = c->frameAt(L);
  for (std::size_t i = 0; i < fr.size(); ++i) {
    const CorridorFrame& f = fr[i];
    for (double side : {-1.0, 1.0}) {
      const Vec3 q = f.floor_W + side * 0.5 * ww[i] * f.lateral;
      if ((q - e0.floor_W).dot(e0.tangent) < -1e-6)
        throw ConfigError("pieces", "the tunnel curls back behind its entry face (s = " + detail::str(ss[i]) + " m)");
      if ((q - e1.floor_W).dot(e1.tangent) > 1e-6)
        throw ConfigError("pieces", "the tunnel reaches beyond its exit face (s = " + detail::str(ss[i]) + " m)");
    }
  }
  return c;
}

}  // namespace

void TunnelSpec::validate() const { checkedCorridor(*this); }

// ------------------------------------------------------------------------------------------
// World
// ------------------------------------------------------------------------------------------
World::World(const TunnelSpec& spec) : name_(spec.name) {
  corridor_ = checkedCorridor(spec);
  openings_ = spec.openings;
  const Corridor& g = *corridor_;
  const double L = g.length();
  if (spec.ground_outside) planes_.push_back(Plane{Vec3::UnitZ(), spec.entry_m.z()});
  boxes_ = spec.boxes;
  fans_ = spec.fans;

  // Mesh: quads between cross-sections at every piece boundary, profile point, opening edge
  // and every degree of arc.
  auto mesh = std::make_shared<detail::TriangleMesh>();
  std::vector<double> cuts{0.0, L};
  for (const CorridorPiece& pc : g.pieces()) {
    cuts.push_back(pc.s0_m);
    // Straight and sloped pieces too are cut every kMeshSegmentM: the ray-cast grid lists a
    // triangle in every cell its bounding box overlaps, and a wall's two triangles metres long
    // would sit in every cell of the tube.
    const int by_length = static_cast<int>(std::ceil(pc.length_m / kMeshSegmentM));
    const int m = std::max({1, by_length, pc.kind == PieceKind::kArc ? static_cast<int>(std::ceil(pc.angle_rad / kDeg)) : 1});
    for (int i = 1; i < m; ++i) cuts.push_back(pc.s0_m + pc.length_m * i / m);
  }
  for (const ProfilePoint& pp : g.profile())
    if (pp.s_m > 0.0 && pp.s_m < L) cuts.push_back(pp.s_m);
  for (const OpeningSpec& o : openings_) {
    cuts.push_back(o.s_start_m);
    cuts.push_back(o.s_end_m);
  }
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end(), [](double a, double b) { return std::abs(a - b) < 1e-9; }),
             cuts.end());
  for (std::size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double sa = cuts[i], sb = cuts[i + 1];
    const double sm = 0.5 * (sa + sb);
    const int k = g.pieceAt(sm);
    const CorridorSection ca = g.section(sa), cb = g.section(sb);
    const double wa = ca.width_m, ha = ca.height_m, wb = cb.width_m, hb = cb.height_m;
    auto P = [&](double s, double l, double u) { return meshPoint(g, k, s, l, u); };
    // floor (normal up), ceiling, left wall, right wall
    mesh->addQuad(P(sa, 0.5 * wa, 0), P(sa, -0.5 * wa, 0), P(sb, -0.5 * wb, 0), P(sb, 0.5 * wb, 0));
    mesh->addQuad(P(sa, 0.5 * wa, ha), P(sb, 0.5 * wb, hb), P(sb, -0.5 * wb, hb), P(sa, -0.5 * wa, ha));
    for (WallSide side : {WallSide::kLeft, WallSide::kRight}) {
      const double sg = side == WallSide::kLeft ? 0.5 : -0.5;
      std::vector<std::pair<double, double>> bands{{0.0, kInf}};
      for (const OpeningSpec& o : openings_) {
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
    const double s = end == 0 ? 0.0 : L;
    const int k = end == 0 ? 0 : static_cast<int>(g.pieces().size()) - 1;
    const CorridorSection sec = g.section(s);
    const double w = sec.width_m, h = sec.height_m;
    const CorridorFrame other = g.frameAt(end == 0 ? L : 0.0);
    const Vec3 n_other = end == 0 ? other.tangent : Vec3(-other.tangent);  // outward normal of the other face
    auto P = [&](double l, double u) { return meshPoint(g, k, s, l, u); };
    auto reach = [&](const Vec3& from, const Vec3& dir) {
      const double den = (dir).dot(n_other);
      const double c0 = (from - other.floor_W).dot(n_other);
      if (den > 1e-12) return std::clamp(-c0 / den, 0.0, E);
      return E;
    };
    const Vec3 mid = P(0.0, 0.5 * h);
    const Vec3 dl = P(1.0, 0.5 * h) - mid, du = P(0.0, 0.5 * h + 1.0) - mid;
    const double el = std::max(0.5 * w, reach(P(0.5 * w, 0.5 * h), dl) + 0.5 * w);
    const double er = std::max(0.5 * w, reach(P(-0.5 * w, 0.5 * h), -dl) + 0.5 * w);
    const double eu = std::max(h, reach(P(0.0, h), du) + h);
    mesh->addQuad(P(-er, -E), P(el, -E), P(el, 0), P(-er, 0), true);
    mesh->addQuad(P(-er, h), P(el, h), P(el, eu), P(-er, eu), true);
    mesh->addQuad(P(0.5 * w, 0), P(el, 0), P(el, h), P(0.5 * w, h), true);
    mesh->addQuad(P(-er, 0), P(-0.5 * w, 0), P(-0.5 * w, h), P(-er, h), true);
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
  if (corridor_) d = std::min(d, tubeDistance(p));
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
  CorridorLocation loc;
  surfacesAt(p, range, out, &loc);
}

bool World::surfacesAt(const Vec3& p, double range, LocalSurfaces* out, CorridorLocation* loc) const noexcept {
  out->count = 0;
  if (!p.allFinite()) return false;
  bool in_tube = false;
  if (corridor_) in_tube = tubeSurfaces(p, out, loc);
  // The ground plane outside a tunnel is replaced by the tunnel's own floor inside it.
  for (std::size_t i = 0; i < planes_.size(); ++i) {
    if (corridor_ && in_tube && i == 0) continue;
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
  CorridorLocation loc;
  if (surfacesAt(p, range, &ls, &loc)) {
    cs.tangent = loc.tangent;
    cs.lateral = loc.lateral;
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

double World::tunnelLength() const noexcept { return corridor_ ? corridor_->length() : 0.0; }
Vec3 World::centerlinePoint(double s) const noexcept { return corridor_ ? corridor_->centerlinePoint(s) : nanVec3(); }
Vec3 World::centerlineTangent(double s) const noexcept {
  return corridor_ ? corridor_->centerlineTangent(s) : nanVec3();
}
Vec2 World::crossSectionSize(double s) const noexcept {
  return corridor_ ? corridor_->crossSectionSize(s) : Vec2(kNaN, kNaN);
}
TunnelCoords World::project(const Vec3& p) const noexcept { return corridor_ ? corridor_->project(p) : TunnelCoords{}; }
Vec3 World::entryPoint() const noexcept { return corridor_ ? corridor_->entryPoint() : nanVec3(); }
Vec3 World::exitPoint() const noexcept { return corridor_ ? corridor_->exitPoint() : nanVec3(); }

Aabb World::computeBounds() const noexcept {
  Aabb b;
  Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
  if (corridor_) {
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      const double s = corridor_->length() * i / n;
      const int k = corridor_->pieceAt(s);
      const CorridorSection sec = corridor_->section(s);
      const double w = sec.width_m, h = sec.height_m;
      for (double l : {-0.5 * w, 0.5 * w})
        for (double u : {0.0, h}) {
          const Vec3 q = meshPoint(*corridor_, k, s, l, u);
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
  if (!corridor_) {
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