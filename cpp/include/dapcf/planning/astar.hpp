#pragma once
// "Dynamic A*" front end (paper §III-C) on the voxel grid of the obstacle map: 26-connected,
// edge cost = length · (1 + w_c · (1 − min(d, d_pref)/d_pref)) with d the distance field at the
// target cell, so among equally long paths the one farther from the walls wins and in a tunnel
// the search follows the centre line. Cells with d < required_clearance_m (the vehicle's
// collision radius plus a margin) are not traversable; unknown space is an obstacle. The raw
// cell path is pruned to waypoints by line of sight against the clearance: a shortcut is kept
// only if its clearance stays within prune_tolerance_m of the raw path's and above the required
// clearance, and no segment is longer than max_segment_length_m (so the back end has pieces).
//
// Search data (g costs, parents, the distance-field cache) live in arrays sized to the grid,
// allocated when the grid size changes and reused across replans through generation stamps;
// the distance-field cache stays valid while the map revision is unchanged.
#include <cstdint>
#include <limits>
#include <vector>

#include "dapcf/planning/front_end.hpp"

namespace dapcf {

struct AStarParams {
  double required_clearance_m = 0.205;   // collision radius 0.195 m + 0.01 m
  double preferred_clearance_m = 0.6;    // d_pref: no clearance cost beyond this distance
  double clearance_weight = 4.0;         // w_c
  int max_expansions = 400000;
  // Cells farther from the goal than the start is, by more than this, are not entered (inf:
  // none pruned). While the goal lies beyond the known map A* cannot reach it and expands
  // every reachable cell before settling on the one nearest the goal, the whole mapped tunnel
  // behind the vehicle included; the bound keeps the search to detours of at most this length
  // (the answer is then the nearest cell reachable that way). If the goal cell is traversable
  // but was not reached inside the bound, or no cell nearer the goal was, the search is
  // repeated without it.
  double max_detour_m = std::numeric_limits<double>::infinity();
  double prune_tolerance_m = 0.02;
  double max_segment_length_m = 0.6;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("required_clearance_m", &AStarParams::required_clearance_m, "collision radius 0.195 m + 0.01 m");
    v.field("preferred_clearance_m", &AStarParams::preferred_clearance_m, "d_pref: no clearance cost beyond this distance");
    v.field("clearance_weight", &AStarParams::clearance_weight, "w_c");
    v.field("max_expansions", &AStarParams::max_expansions, "search budget in expanded cells");
    v.field("max_detour_m", &AStarParams::max_detour_m, "Cells farther from the goal than the start is, by more than this, are not entered (inf: none pruned). While the goal lies beyond the known map A* cannot reach it and expands every reachable cell before settling on the one nearest the goal, the whole mapped tunnel behind the vehicle included; the bound keeps the search to detours of at most this length (the answer is then the nearest cell reachable that way). If the goal cell is traversable but was not reached inside the bound, or no cell nearer the goal was, the search is repeated without it.");
    v.field("prune_tolerance_m", &AStarParams::prune_tolerance_m, "a shortcut may lose at most this much of the raw path's clearance, m");
    v.field("max_segment_length_m", &AStarParams::max_segment_length_m, "longest straight segment of the pruned path, m");
  }
  void validate() const;
};

class AStarFrontEnd final : public PathFrontEnd {
 public:
  explicit AStarFrontEnd(const AStarParams& params = AStarParams());
  void reset(const AStarParams& params);
  const AStarParams& params() const { return params_; }

  Status search(const ObstacleMap& map, const Vec3& start_W, const Vec3& goal_W, FrontEndResult* out) override;

  // Raw cell-centre path of the last search (before pruning), for diagnostics and tests.
  const std::vector<Vec3>& rawPath() const { return raw_; }

 private:
  struct HeapItem {
    float f;
    std::int32_t idx;
    bool operator<(const HeapItem& o) const { return f > o.f; }  // min-heap through std::push_heap
  };
  void prepareGrid(const ObstacleMap& map);
  // A* from s_idx towards goal_W (g_idx: its cell, −1 outside the grid) entering only cells at
  // most max_detour_m farther from the goal than the start; sets best_ (the expanded cell
  // nearest the goal) and reached_. Returns the number of expansions.
  int expand(const ObstacleMap& map, std::int32_t s_idx, std::int32_t g_idx, const Vec3& goal_W, double max_detour_m);
  float clearance(const ObstacleMap& map, std::int32_t idx);
  Vec3 centre(std::int32_t idx) const;
  void prune(const ObstacleMap& map, const Vec3& start, const Vec3& end, FrontEndResult* out);

  AStarParams params_;
  Vec3 origin_ = Vec3::Zero();
  double res_ = 0.0;
  int n_[3] = {0, 0, 0};
  std::uint64_t map_revision_ = ~0ull;
  const void* map_id_ = nullptr;
  std::uint32_t generation_ = 0;
  std::int32_t best_ = -1;
  bool reached_ = false;
  std::vector<float> g_;
  std::vector<std::int32_t> parent_;
  std::vector<std::uint32_t> seen_;    // generation in which g_/parent_ were written
  std::vector<std::uint8_t> closed_;   // valid when seen_ == generation_
  std::vector<float> clear_;           // cached distance field, NaN = not computed
  std::vector<HeapItem> heap_;
  std::vector<std::int32_t> cells_;
  std::vector<Vec3> raw_;
  std::vector<double> raw_clear_;
};

}  // namespace dapcf
