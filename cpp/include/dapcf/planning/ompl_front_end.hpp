#pragma once
// OMPL alternative to the A* front end, behind the same PathFrontEnd interface:
// an informed or batch asymptotically optimal planner (Informed RRT* or BIT*) in R³ over the
// map bounds, minimising path length under a wall-clock limit. A state is valid when the
// distance field is ≥ required_clearance_m; motions are checked at the voxel size (OMPL's
// validity-checking resolution is set to resolution / extent of the space). OMPL's output is
// shortened and then split so that no segment exceeds max_segment_length_m. OMPL stays behind
// this adapter (only the .cpp includes it). OMPL's random generator is process-wide: set its
// seed once through setGlobalSeed() before the first search for reproducible runs.
#include <memory>

#include "dapcf/planning/front_end.hpp"

namespace dapcf {

enum class OmplPlannerKind : std::uint8_t { kInformedRrtStar = 0, kBitStar = 1 };

struct OmplFrontEndParams {
  OmplPlannerKind planner = OmplPlannerKind::kInformedRrtStar;
  double time_limit_s = 0.1;           // wall-clock budget per search
  double required_clearance_m = 0.205;
  double range_m = 0.3;                // RRT* extension length (ignored by BIT*)
  double max_segment_length_m = 0.6;
  bool simplify = true;                // OMPL path shortcutting before returning
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("planner", &OmplFrontEndParams::planner, "OMPL planner used");
    v.field("time_limit_s", &OmplFrontEndParams::time_limit_s, "wall-clock budget per search");
    v.field("required_clearance_m", &OmplFrontEndParams::required_clearance_m, "states closer to an obstacle are invalid, m");
    v.field("range_m", &OmplFrontEndParams::range_m, "RRT* extension length (ignored by BIT*)");
    v.field("max_segment_length_m", &OmplFrontEndParams::max_segment_length_m, "longest straight segment of the path, m");
    v.field("simplify", &OmplFrontEndParams::simplify, "OMPL path shortcutting before returning");
  }
  void validate() const;
};

class OmplFrontEnd final : public PathFrontEnd {
 public:
  explicit OmplFrontEnd(const OmplFrontEndParams& params = OmplFrontEndParams());
  ~OmplFrontEnd() override;
  void reset(const OmplFrontEndParams& params);
  const OmplFrontEndParams& params() const { return params_; }
  Status search(const ObstacleMap& map, const Vec3& start_W, const Vec3& goal_W, FrontEndResult* out) override;
  // Seeds OMPL's process-wide RNG; effective only before OMPL draws its first random number.
  static void setGlobalSeed(std::uint32_t seed);

 private:
  OmplFrontEndParams params_;
};

}  // namespace dapcf
