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

PassageReport probeCorridorPassage(const ObstacleMap& map, const Corridor& corridor, double s_from_m, double range_m) {
  if (!std::isfinite(s_from_m)) return PassageReport{};
  std::vector<PassageSection> sections;
  const double res = map.resolution();
  for (double s = std::max(0.0, s_from_m); s <= std::min(s_from_m + range_m, corridor.length()); s += 2.0 * res) {
    PassageSection sec;
    const Vec2 size = corridor.crossSectionSize(s);
    const CorridorFrame f = corridor.frameAt(s);
    sec.center_W = corridor.centerlinePoint(s);
    if (map.occupancy(sec.center_W) == Occupancy::kUnknown) break;
    sec.lateral_W = f.lateral;
    sec.up_W = f.up;
    sec.width_m = size.x();
    sec.height_m = size.y();
    sections.push_back(sec);
  }
  return probePassage(map, sections, res);
}

}  // namespace dapcf
