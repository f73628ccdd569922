#include "dapcf/planning/obstacle_map.hpp"

#include <algorithm>
#include <cmath>

namespace dapcf {

double segmentClearance(const ObstacleMap& map, const Vec3& a_W, const Vec3& b_W, double step_m) noexcept {
  if (!a_W.allFinite() || !b_W.allFinite() || !(step_m > 0.0)) return 0.0;
  const double len = (b_W - a_W).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step_m)));
  double d = map.distance(a_W);
  for (int i = 1; i <= n; ++i) d = std::min(d, map.distance(a_W + (b_W - a_W) * (static_cast<double>(i) / n)));
  return d;
}

}  // namespace dapcf
