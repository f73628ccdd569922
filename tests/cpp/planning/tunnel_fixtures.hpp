#pragma once
// Test geometry for the planning layer (which may not use the simulator's world): the three
// paper tunnels as implicit free-space functions, floor at z = 0, open at both ends with the
// tube continued 0.6 m beyond them. straight: 3.6 m, 0.6 × 0.6 m; sloped: 3.6 m, 0.6 m wide,
// ceiling 0.6 → 1.2 m at mid-length → 0.6 m; curved: 90° arc of radius 2.0 m, 0.6 × 0.6 m.
#include <cmath>
#include <vector>

#include "dapcf/planning/voxel_grid.hpp"

namespace dapcf::testing {

enum class TunnelKind { kStraight, kSloped, kCurved };

struct Tunnel {
  TunnelKind kind = TunnelKind::kStraight;
  double width = 0.6, ext = 0.6, radius = 2.0;

  double height(double s) const {
    if (kind != TunnelKind::kSloped) return 0.6;
    const double u = std::clamp(s / 3.6, 0.0, 1.0);
    return 0.6 + 0.6 * (1.0 - std::abs(2.0 * u - 1.0));
  }
  // Floor centre-line point and arc length of the horizontal projection closest to p, with the
  // lateral offset.
  void project(const Vec3& p, double* s, double* lateral) const {
    if (kind != TunnelKind::kCurved) {
      *s = p.x();
      *lateral = p.y();
      return;
    }
    // Arc centred at (0, R), starting at the origin heading +x, turning left by 90°.
    const double dx = p.x(), dy = p.y() - radius;
    double th = std::atan2(dx, -dy);  // 0 at the origin, π/2 at (R, R)
    if (p.x() < 0.0 && p.y() < radius) th = p.x() / radius;  // entry extension (straight, −x)
    if (th <= 0.0) {
      *s = p.x();
      *lateral = p.y();
      return;
    }
    if (th >= M_PI / 2) {  // exit extension heading +y at x = R
      *s = radius * M_PI / 2 + (p.y() - radius);
      *lateral = radius - p.x();
      return;
    }
    *s = radius * th;
    *lateral = radius - std::hypot(dx, dy);
  }
  double length() const { return kind == TunnelKind::kCurved ? radius * M_PI / 2 : 3.6; }
  bool inside(const Vec3& p) const {
    double s, lat;
    project(p, &s, &lat);
    if (s < -ext || s > length() + ext) return false;
    return std::abs(lat) < 0.5 * width && p.z() > 0.0 && p.z() < height(s);
  }
  Vec3 centreAt(double s) const {  // middle of the cross-section
    const double z = 0.5 * height(s);
    if (kind != TunnelKind::kCurved || s <= 0.0) return Vec3(s, 0.0, z);
    const double L = length();
    if (s >= L) return Vec3(radius, radius + (s - L), z);
    const double th = s / radius;
    return Vec3(radius * std::sin(th), radius - radius * std::cos(th), z);
  }
  // Distance of p from the cross-section centre (lateral and vertical).
  double offCentre(const Vec3& p) const {
    double s, lat;
    project(p, &s, &lat);
    return std::hypot(lat, p.z() - 0.5 * height(s));
  }
  Vec3 boundsMin() const { return Vec3(-0.8, -0.5, -0.2); }
  Vec3 boundsMax() const {
    return kind == TunnelKind::kCurved ? Vec3(2.5, 2.8, 0.8) : Vec3(4.4, 0.5, kind == TunnelKind::kSloped ? 1.4 : 0.8);
  }
  Vec3 start() const { return centreAt(-0.2); }
  Vec3 goal() const { return centreAt(length() + 0.2); }
};

inline VoxelGrid makeGrid(const Tunnel& t, double res = 0.05) {
  VoxelGridParams p;
  p.resolution_m = res;
  p.origin_W = t.boundsMin();
  p.size_m = t.boundsMax() - t.boundsMin();
  VoxelGrid g(p);
  for (int k = 0; k < g.nz(); ++k)
    for (int j = 0; j < g.ny(); ++j)
      for (int i = 0; i < g.nx(); ++i)
        g.setCell(i, j, k, t.inside(g.cellCentre(i, j, k)) ? Occupancy::kFree : Occupancy::kOccupied);
  g.updateDistanceField();
  return g;
}

// A synthetic LiDAR: rays on an azimuth × elevation grid, marched until they leave free space.
// Rays that stay free up to max_range return a point at max_range (no return).
inline std::vector<Vec3> syntheticScan(const Tunnel& t, const Vec3& origin, double max_range, int n_az = 180,
                                       int n_el = 32) {
  std::vector<Vec3> pts;
  pts.reserve(n_az * n_el);
  for (int e = 0; e < n_el; ++e) {
    const double el = -M_PI / 4 + (M_PI / 2) * e / (n_el - 1);
    for (int a = 0; a < n_az; ++a) {
      const double az = 2 * M_PI * a / n_az;
      const Vec3 d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double r = 0.0;
      while (r < max_range && t.inside(origin + r * d)) r += 0.005;
      pts.push_back(origin + std::min(r, max_range) * d);
    }
  }
  return pts;
}

}  // namespace dapcf::testing
