#include "dapcf/runtime/flight_site.hpp"

#include <algorithm>
#include <limits>

#include "dapcf/core/error.hpp"

namespace dapcf {

FlightSite FlightSite::fromCorridor(std::shared_ptr<const Corridor> corridor, const std::string& name) {
  if (!corridor) throw ConfigError("site.corridor", "must not be null");
  FlightSite site;
  site.name = name;
  site.corridor = corridor;
  const double inf = std::numeric_limits<double>::infinity();
  Vec3 lo = Vec3::Constant(inf), hi = Vec3::Constant(-inf);
  const double L = corridor->length();
  for (double s = 0.0; s <= L + 1e-9; s += std::min(0.05, L)) {
    const CorridorFrame f = corridor->frameAt(s);
    const Vec2 size = corridor->crossSectionSize(s);
    for (double a : {-0.5, 0.5})
      for (double b : {0.0, 1.0}) {
        const Vec3 q = f.floor_W + a * size.x() * f.lateral + b * size.y() * f.up;
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
  }
  site.bounds_min_W = lo;
  site.bounds_max_W = hi;
  return site;
}

}  // namespace dapcf
