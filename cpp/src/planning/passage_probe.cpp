#include "dapcf/planning/passage_probe.hpp"

#include <algorithm>
#include <cmath>

namespace dapcf {

PassageReport probePassage(const ObstacleMap& map, const std::vector<PassageSection>& sections, double grid_m) {
  PassageReport out;
  if (!(grid_m > 0.0)) return out;
  for (std::size_t k = 0; k < sections.size(); ++k) {
    const PassageSection& sec = sections[k];
    const int nl = std::max(1, static_cast<int>(std::ceil(sec.width_m / grid_m)));
    const int nu = std::max(1, static_cast<int>(std::ceil(sec.height_m / grid_m)));
    double best = 0.0;
    for (int i = 0; i <= nl; ++i)
      for (int j = 0; j <= nu; ++j) {
        const Vec3 q = sec.center_W + (-0.5 + static_cast<double>(i) / nl) * sec.width_m * sec.lateral_W +
                       (-0.5 + static_cast<double>(j) / nu) * sec.height_m * sec.up_W;
        const double d = map.distance(q);
        if (std::isfinite(d)) best = std::max(best, d);
      }
    if (!(2.0 * best >= out.free_width_m)) {
      out.free_width_m = 2.0 * best;
      out.narrowest = static_cast<int>(k);
    }
  }
  return out;
}

}  // namespace dapcf
