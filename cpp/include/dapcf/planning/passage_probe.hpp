#pragma once
// How wide a passage is, as the planner's map sees it: in each cross-section of the corridor
// ahead, the largest free ball (the maximum of the distance field over a grid of the section),
// and the narrowest of those along the way. The planner needs a ball of its required clearance
// to pass, so 2 × this radius is the passage's usable width, reported against 2 × the required
// clearance when the supervisor refuses a passage.
#include <vector>

#include "dapcf/model/corridor.hpp"
#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

struct PassageSection {
  Vec3 center_W = nanVec3();   // middle of the section
  Vec3 lateral_W = nanVec3();  // unit, across the section
  Vec3 up_W = nanVec3();       // unit, floor to ceiling
  double width_m = kNaN;
  double height_m = kNaN;
};

struct PassageReport {
  double free_width_m = kNaN;  // 2 × the smallest largest-free-ball radius over the sections
  int narrowest = -1;          // index of that section
};

// grid_m: spacing of the samples across each section (the map's resolution is a good choice).
PassageReport probePassage(const ObstacleMap& map, const std::vector<PassageSection>& sections, double grid_m);

// The corridor's sections from s_from_m ahead, every two voxels up to range_m or the map's
// frontier (the first section whose middle is still unknown: beyond it the map knows nothing),
// probed at the map's resolution.
PassageReport probeCorridorPassage(const ObstacleMap& map, const Corridor& corridor, double s_from_m, double range_m);

}  // namespace dapcf
