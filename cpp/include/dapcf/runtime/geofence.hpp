#pragma once
// Geofence of a tunnel mission, given to the planner as part of its obstacle map: the flight
// volume is the approach zone before the entry, the tube itself and the exit zone beyond it.
// Without it the planner is free to fly around a tunnel standing in an open hall (the curved
// tunnel's exit is closer around the outside than through the tube), which is not the mission.
//
// Signed slack (positive inside), in the corridor's local coordinates (Corridor::project):
//   s < 0     (approach):  min(s + approach_length, zone_half_width − |lat|, zone_height − h)
//   0 ≤ s ≤ L (tube):      min(w(s)/2 + margin − |lat|, h(s) + margin − h)
//   s > L     (exit):      min(L + exit_length − s, zone_half_width − |lat|, zone_height − h)
// The margin puts the fence just outside the tube's walls: inside the tube the LiDAR map's
// walls are always nearer, so the fence only closes the ways around the tunnel.
#include <cstdint>
#include <memory>

#include "dapcf/planning/obstacle_map.hpp"
#include "dapcf/model/corridor.hpp"

namespace dapcf {

struct TunnelGeofenceParams {
  double approach_length_m = 1.5;   // before the entry
  double exit_length_m = 1.5;       // beyond the exit
  double zone_half_width_m = 0.8;   // of the approach and exit zones
  double zone_height_m = 1.2;       // above the tunnel floor
  double wall_margin_m = 0.1;       // fence this far outside the tube's walls
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("approach_length_m", &TunnelGeofenceParams::approach_length_m, "before the entry");
    v.field("exit_length_m", &TunnelGeofenceParams::exit_length_m, "beyond the exit");
    v.field("zone_half_width_m", &TunnelGeofenceParams::zone_half_width_m, "of the approach and exit zones");
    v.field("zone_height_m", &TunnelGeofenceParams::zone_height_m, "above the tunnel floor");
    v.field("wall_margin_m", &TunnelGeofenceParams::wall_margin_m, "fence this far outside the tube's walls");
  }
  void validate() const;
};

class TunnelGeofence {
 public:
  TunnelGeofence(std::shared_ptr<const Corridor> corridor, const TunnelGeofenceParams& params);
  // Signed slack to the fence, m (positive inside the flight volume).
  double slack(const Vec3& p_W) const noexcept;
  bool inside(const Vec3& p_W) const noexcept { return slack(p_W) >= 0.0; }

 private:
  std::shared_ptr<const Corridor> corridor_;
  TunnelGeofenceParams p_;
  double length_;
};

// An obstacle map with a geofence: distance is the smaller of the map's and the fence's,
// everything outside the fence is occupied. Not owning; both must outlive it.
class GeofencedMap final : public ObstacleMap {
 public:
  GeofencedMap(const ObstacleMap& map, const TunnelGeofence& fence) : map_(map), fence_(fence) {}
  double distance(const Vec3& p_W) const noexcept override;
  bool nearest(const Vec3& p_W, ObstacleQuery* q) const noexcept override;
  Occupancy occupancy(const Vec3& p_W) const noexcept override;
  double resolution() const noexcept override { return map_.resolution(); }
  Vec3 boundsMin() const noexcept override { return map_.boundsMin(); }
  Vec3 boundsMax() const noexcept override { return map_.boundsMax(); }
  double maxDistance() const noexcept override { return map_.maxDistance(); }
  std::uint64_t revision() const noexcept override { return map_.revision(); }

 private:
  const ObstacleMap& map_;
  const TunnelGeofence& fence_;
};

}  // namespace dapcf
