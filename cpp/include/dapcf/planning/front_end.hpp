#pragma once
// Front-end role of the planner (paper §III-C, "front-end path generation"): a collision-free
// geometric path from the start to the goal through the obstacle map, returned as waypoints
// for the MINCO back end. If the goal is not reachable through known free space, the path ends
// at the reachable point closest to the goal and reached_goal is false.
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

struct FrontEndResult {
  std::vector<Vec3> waypoints;  // W frame, first = start, last = goal or the closest reachable point
  bool reached_goal = false;
  double path_length_m = 0.0;   // of the pruned waypoint polyline
  int expansions = 0;           // nodes expanded / states sampled
};

class PathFrontEnd {
 public:
  virtual ~PathFrontEnd() = default;
  // kOk with a path, kInfeasible when the start is blocked or nothing can be reached,
  // kInvalidInput for non-finite input or a start outside the map.
  virtual Status search(const ObstacleMap& map, const Vec3& start_W, const Vec3& goal_W, FrontEndResult* out) = 0;
};

}  // namespace dapcf
