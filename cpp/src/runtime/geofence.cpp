#include "dapcf/runtime/geofence.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void TunnelGeofenceParams::validate() const {
  requirePositive("approach_length_m", approach_length_m);
  requirePositive("exit_length_m", exit_length_m);
  requirePositive("zone_half_width_m", zone_half_width_m);
  requirePositive("zone_height_m", zone_height_m);
  requireNonNegative("wall_margin_m", wall_margin_m);
}

TunnelGeofence::TunnelGeofence(std::shared_ptr<const Corridor> corridor, const TunnelGeofenceParams& params)
    : corridor_(std::move(corridor)), p_(params) {
  if (!corridor_) throw ConfigError("geofence", "needs a corridor");
  p_.validate();
  length_ = corridor_->length();
}

double TunnelGeofence::slack(const Vec3& p) const noexcept {
  const TunnelCoords c = corridor_->project(p);
  if (!std::isfinite(c.s_m)) return -1.0;
  const double lat = std::abs(c.lateral_m);
  if (c.s_m < 0.0)
    return std::min({c.s_m + p_.approach_length_m, p_.zone_half_width_m - lat, p_.zone_height_m - c.height_m});
  if (c.s_m > length_)
    return std::min({length_ + p_.exit_length_m - c.s_m, p_.zone_half_width_m - lat, p_.zone_height_m - c.height_m});
  const Vec2 size = corridor_->crossSectionSize(c.s_m);
  return std::min(0.5 * size.x() + p_.wall_margin_m - lat, size.y() + p_.wall_margin_m - c.height_m);
}

double GeofencedMap::distance(const Vec3& p) const noexcept {
  // Inside a map obstacle the distance is the map's "inside" value whatever the fence says
  // (the front end asks for thousands of cells per search, many of them unknown).
  const double d = map_.distance(p);
  return d <= 0.0 ? d : std::min(d, fence_.slack(p));
}

bool GeofencedMap::nearest(const Vec3& p, ObstacleQuery* q) const noexcept {
  const bool have = map_.nearest(p, q);
  if (!have && q->has_obstacle) return false;  // out of the map or invalid: keep the map's answer
  const double f = fence_.slack(p);
  const double d_map = have ? q->distance_m : map_.maxDistance();
  if (d_map <= f) return have;
  // The fence is nearer: its outward normal (into the flight volume) from the slack's gradient.
  const double h = 0.5 * map_.resolution();
  Vec3 g;
  for (int i = 0; i < 3; ++i) {
    Vec3 e = Vec3::Zero();
    e(i) = h;
    g(i) = (fence_.slack(p + e) - fence_.slack(p - e)) / (2.0 * h);
  }
  const double n = g.norm();
  q->distance_m = f;
  q->has_obstacle = true;
  q->normal_W = n > 1e-9 ? Vec3(g / n) : Vec3::Zero();
  q->nearest_W = p - f * q->normal_W;
  return true;
}

Occupancy GeofencedMap::occupancy(const Vec3& p) const noexcept {
  return fence_.inside(p) ? map_.occupancy(p) : Occupancy::kOccupied;
}

}  // namespace dapcf
