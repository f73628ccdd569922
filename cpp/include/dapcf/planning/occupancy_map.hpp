#pragma once
// OctoMap occupancy map built from LiDAR scans, with an incrementally updated Euclidean
// distance field (dynamicEDT3D), implementing ObstacleMap (paper §III-C: "OctoMap + distance
// field"). insertScan ray-casts free space from the sensor origin to every return (returns
// beyond max_range_m only clear space up to max_range_m) and marks the end points occupied
// (probabilistic log-odds update), then updates the distance field from the voxels whose class
// (unknown / free / occupied) changed. A voxel's first observation classifies it by OctoMap's
// threshold (p = 0.5); afterwards its class changes only when the log-odds cross the far side
// of a ±hysteresis_log_odds band, so wall voxels that range noise and grazing beams push back
// and forth around p = 0.5 do not flip the field every scan; newly free voxels may be gathered
// over free_space_commit_scans scans before the field (and occupancy()) takes them. Unknown
// space is an obstacle for the distance field and for occupancy(). The distance field covers the axis-aligned bounds
// (snapped outward to the voxel grid), distances are clamped at max_distance_m. Vendor types
// stay in the .cpp (pimpl).
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

struct OccupancyMapParams {
  double resolution_m = 0.05;
  Vec3 bounds_min_W = Vec3(-1.0, -3.0, -0.5);
  Vec3 bounds_max_W = Vec3(6.0, 3.0, 2.0);
  double max_range_m = 3.0;           // free space is carved up to here (the local planning horizon)
  double max_distance_m = 1.0;
  double prob_hit = 0.7;
  double prob_miss = 0.4;
  // Band (log-odds, 0 … 1.5) a known voxel's log-odds must cross to change class; 0: OctoMap's
  // plain threshold.
  double hysteresis_log_odds = 0.0;
  // The distance field (and occupancy()) take newly free voxels only every this many scans
  // (1 … 10), new obstacles at every scan. A sparse scan pattern leaves unknown gaps among the
  // free voxels that the next scans fill; each gap is an obstacle of the field whose removal
  // re-runs a distance wave over its surroundings, so gathering two scans' free space skips
  // most of them. Free space appears up to (k − 1) scan periods later: the conservative side.
  // setBox commits at once.
  int free_space_commit_scans = 1;
  // How a scan decides a voxel it touched (each scan updates a voxel once). false: occupied if
  // any return lands in it (OctoMap's insertPointCloud), one ray per end voxel. true: the vote
  // of every beam that touched it, returns × log-odds(prob_hit) + pass-throughs ×
  // log-odds(prob_miss), each beam ray-cast. At a dense sensor's point rate (a Mid-360 frame
  // puts hundreds of returns on each wall voxel near the vehicle) "any return" lets the few
  // returns that range noise throws a voxel or two inside the surface mark those voxels
  // occupied in every scan; the vote keeps them free, since most beams pass through them.
  bool beam_vote = false;
  // Distances from the returns instead of the voxel faces alone: each voxel keeps the moments
  // of the returns that landed in it, and where the returns around the field's nearest voxel
  // form one flat surface the distance is measured to the plane fitted to them (within a
  // voxel of the voxel's face). false: the voxel field alone (the distance to the nearest
  // obstacle voxel's centre minus half a voxel). Off by default: in flight the surfaces read up
  // to 3 cm beyond a box's face (docs/tunnels.md), which the synthetic tests do not reproduce.
  bool sub_voxel_surfaces = false;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("resolution_m", &OccupancyMapParams::resolution_m, "voxel edge, m");
    v.field("bounds_min_W", &OccupancyMapParams::bounds_min_W, "lower corner of the mapped volume (unless taken from the world), m");
    v.field("bounds_max_W", &OccupancyMapParams::bounds_max_W, "upper corner of the mapped volume, m");
    v.field("max_range_m", &OccupancyMapParams::max_range_m, "free space is carved up to here (the local planning horizon)");
    v.field("max_distance_m", &OccupancyMapParams::max_distance_m, "the distance field is clamped to this, m");
    v.field("prob_hit", &OccupancyMapParams::prob_hit, "occupancy probability of a LiDAR return");
    v.field("prob_miss", &OccupancyMapParams::prob_miss, "occupancy probability of a beam passing through");
    v.field("hysteresis_log_odds", &OccupancyMapParams::hysteresis_log_odds, "Band (log-odds, 0 … 1.5) a known voxel's log-odds must cross to change class; 0: OctoMap's plain threshold.");
    v.field("free_space_commit_scans", &OccupancyMapParams::free_space_commit_scans, "The distance field (and occupancy()) take newly free voxels only every this many scans (1 … 10), new obstacles at every scan. A sparse scan pattern leaves unknown gaps among the free voxels that the next scans fill; each gap is an obstacle of the field whose removal re-runs a distance wave over its surroundings, so gathering two scans' free space skips most of them. Free space appears up to (k − 1) scan periods later: the conservative side. setBox commits at once.");
    v.field("beam_vote", &OccupancyMapParams::beam_vote, "How a scan decides a voxel it touched (each scan updates a voxel once). false: occupied if any return lands in it (OctoMap's insertPointCloud), one ray per end voxel. true: the vote of every beam that touched it, returns × log-odds(prob_hit) + pass-throughs × log-odds(prob_miss), each beam ray-cast; keeps the voxels that range noise reaches inside a surface free at a dense sensor's point rate.");
    v.field("sub_voxel_surfaces", &OccupancyMapParams::sub_voxel_surfaces, "Distances from the returns instead of the voxel faces alone: where the returns around the field's nearest obstacle voxel form one flat surface, the distance to the plane fitted to them (at most one voxel beyond the voxel's face). false (the default): the voxel field alone (distance to the nearest obstacle voxel's centre minus half a voxel); off by default because in flight the surfaces read up to 3 cm beyond a box face (docs/tunnels.md).");
  }
  void validate() const;
};

class OccupancyMap final : public ObstacleMap {
 public:
  explicit OccupancyMap(const OccupancyMapParams& params = OccupancyMapParams());
  ~OccupancyMap() override;
  OccupancyMap(const OccupancyMap&) = delete;
  OccupancyMap& operator=(const OccupancyMap&) = delete;
  void reset(const OccupancyMapParams& params);  // clears the map (everything unknown)
  const OccupancyMapParams& params() const { return params_; }

  // One scan: sensor origin and returns in the world frame. kInvalidInput (map unchanged) for a
  // non-finite origin; non-finite returns are skipped. Only voxels inside the bounds are
  // updated. clear_box (optional): voxels marked free whatever the scan says (the vehicle's own
  // body, which the LiDAR cannot see), in the same update. Updates the distance field once.
  Status insertScan(const Vec3& sensor_origin_W, const std::vector<Vec3>& points_W,
                    const Eigen::AlignedBox3d* clear_box = nullptr);
  Status insertScan(const Vec3& sensor_origin_W, const Eigen::Ref<const Eigen::Matrix3Xd>& points_W,
                    const Eigen::AlignedBox3d* clear_box = nullptr);
  // Restricts what scans map to a region, e.g. a mission's geofence, outside of which the
  // planner treats everything as an obstacle anyway: scans update only voxels whose centre
  // `inside` accepts (rays still pass through the rest), the others stay unknown. Saves the
  // distance-field work of carving open space around a tunnel. Empty function: the whole map.
  // Called once (it visits every voxel of the bounds); reset() forgets it; setBox is not
  // restricted.
  void setRegion(const std::function<bool(const Vec3&)>& inside);
  // Marks a box (e.g. the known structure at start-up) free or occupied and updates the field.
  void setBox(const Vec3& min_W, const Vec3& max_W, Occupancy state);
  // Marks free the voxels of a box whose centres `inside` accepts (a declared clear volume that
  // is not an axis-aligned box, e.g. a tunnel mission's goal area), as setBox does: saturated
  // free log-odds, committed at once; later returns still turn a voxel occupied.
  void setFreeWhere(const Vec3& min_W, const Vec3& max_W, const std::function<bool(const Vec3&)>& inside);

  double distance(const Vec3& p_W) const noexcept override;
  bool nearest(const Vec3& p_W, ObstacleQuery* q) const noexcept override;
  Occupancy occupancy(const Vec3& p_W) const noexcept override;
  double resolution() const noexcept override { return params_.resolution_m; }
  Vec3 boundsMin() const noexcept override { return min_; }
  Vec3 boundsMax() const noexcept override { return max_; }
  double maxDistance() const noexcept override { return params_.max_distance_m; }
  std::uint64_t revision() const noexcept override { return revision_; }
  std::size_t numLeafNodes() const;
  // Centres of the occupied voxels inside the bounds (for logs and visualisation; allocates).
  std::vector<Vec3> occupiedCenters() const;

 private:
  struct Impl;
  Status finishUpdate(bool commit_free);
  // Dense index of the voxel holding p (-1 outside the bounds) and a voxel's centre.
  std::int64_t voxelIndex(const Vec3& p_W) const noexcept;
  Vec3 voxelCenter(std::int64_t index) const;
  OccupancyMapParams params_;
  Vec3 min_ = Vec3::Zero(), max_ = Vec3::Zero();
  std::unique_ptr<Impl> impl_;
  std::uint64_t revision_ = 0;
};

}  // namespace dapcf
