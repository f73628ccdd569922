#pragma once
#include <memory>
#include <string>

#include "dapcf/core/types.hpp"
#include "dapcf/model/corridor.hpp"

namespace dapcf {

// Where a flight happens, as the flight stack knows it: a name, the corridor (a site's tunnel
// file: centre line and cross-section; null for trajectory missions in the open) and the box
// the map covers. A simulated flight takes it from its world, a real one from the site's file.
struct FlightSite {
  std::string name = "site";
  std::shared_ptr<const Corridor> corridor;
  Vec3 bounds_min_W = nanVec3(), bounds_max_W = nanVec3();
  // The corridor's tube (its cross-sections every 5 cm) as the bounds.
  static FlightSite fromCorridor(std::shared_ptr<const Corridor> corridor, const std::string& name);
};

}  // namespace dapcf
