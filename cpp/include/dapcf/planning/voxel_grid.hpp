#pragma once
// Dense voxel grid implementing ObstacleMap, with an exact Euclidean distance transform over the
// grid (separable lower-envelope EDT of Felzenszwalb & Huttenlocher, 2012, tracking the nearest
// occupied voxel). Used by tests and benchmarks where the map is given rather than sensed.
// Voxel (i, j, k) covers origin + res·[i, i+1) × [j, j+1) × [k, k+1), centre at +res/2.
#include <vector>

#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

struct VoxelGridParams {
  double resolution_m = 0.05;
  Vec3 origin_W = Vec3::Zero();         // minimum corner of the grid
  Vec3 size_m = Vec3(4.0, 2.0, 2.0);    // extent along x, y, z (rounded up to whole voxels)
  double max_distance_m = 2.0;          // distance clamp
  bool unknown_is_occupied = true;      // planning semantics; false only for diagnostics
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("resolution_m", &VoxelGridParams::resolution_m, "voxel edge, m");
    v.field("origin_W", &VoxelGridParams::origin_W, "minimum corner of the grid");
    v.field("size_m", &VoxelGridParams::size_m, "extent along x, y, z (rounded up to whole voxels)");
    v.field("max_distance_m", &VoxelGridParams::max_distance_m, "distance clamp");
    v.field("unknown_is_occupied", &VoxelGridParams::unknown_is_occupied, "planning semantics; false only for diagnostics");
  }
  void validate() const;
};

class VoxelGrid final : public ObstacleMap {
 public:
  explicit VoxelGrid(const VoxelGridParams& params = VoxelGridParams());
  void reset(const VoxelGridParams& params);

  // Editing. Every cell starts kUnknown. Edits mark the distance field stale; call
  // updateDistanceField() before querying distances (queries on a stale field abort).
  void fill(Occupancy state);
  void setCell(int i, int j, int k, Occupancy state);
  void setPoint(const Vec3& p_W, Occupancy state);  // ignored outside the grid
  void setBox(const Vec3& min_W, const Vec3& max_W, Occupancy state);  // cells whose centre is inside
  void updateDistanceField();
  bool distanceFieldCurrent() const { return edt_current_; }

  int nx() const { return n_[0]; }
  int ny() const { return n_[1]; }
  int nz() const { return n_[2]; }
  Occupancy cell(int i, int j, int k) const;
  Vec3 cellCentre(int i, int j, int k) const;
  bool cellOf(const Vec3& p_W, int* i, int* j, int* k) const noexcept;

  double distance(const Vec3& p_W) const noexcept override;
  bool nearest(const Vec3& p_W, ObstacleQuery* q) const noexcept override;
  Occupancy occupancy(const Vec3& p_W) const noexcept override;
  double resolution() const noexcept override { return params_.resolution_m; }
  Vec3 boundsMin() const noexcept override { return params_.origin_W; }
  Vec3 boundsMax() const noexcept override { return max_W_; }
  double maxDistance() const noexcept override { return params_.max_distance_m; }
  std::uint64_t revision() const noexcept override { return revision_; }

 private:
  std::size_t index(int i, int j, int k) const { return (static_cast<std::size_t>(k) * n_[1] + j) * n_[0] + i; }
  bool isObstacle(std::size_t idx) const;

  VoxelGridParams params_;
  int n_[3] = {0, 0, 0};
  Vec3 max_W_ = Vec3::Zero();
  std::vector<Occupancy> cells_;
  std::vector<std::int32_t> nearest_;  // flat index of the nearest obstacle voxel, −1 if none
  bool edt_current_ = false;
  std::uint64_t revision_ = 0;
};

}  // namespace dapcf
