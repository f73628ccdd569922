#pragma once
// Obstacle queries for the planner (paper §III-C): the one small interface that the front end,
// the MINCO back end (collision term J_c) and the certifier use. World frame W, metres.
//
// distance(p) is the distance from p to the nearest obstacle *surface*, approximated as the
// distance to the centre of the nearest occupied voxel minus half a voxel (OccupancyMap: or to
// a plane fitted to the returns there, see occupancy_map.hpp), clamped to maxDistance(). Unknown space counts as occupied (DESIGN: unknown is an obstacle for planning),
// so the distance is also the distance to the frontier of mapped space. Points outside the
// bounds are occupied.
//
// nearest(p) gives the hyperplane of J_c: the nearest obstacle point s^o and the outward normal
// n^o pointing from s^o toward free space (toward p), with ∂d_o/∂p = n^o. s^o is a voxel centre
// (then d_o(p) = (p − s^o)ᵀ n^o − res/2) or the point at distance_m from p along the normal (a
// fitted surface, the geofence; then d_o(p) = (p − s^o)ᵀ n^o); in both cases a nearby point p'
// lies about |p' − s^o| − (|p − s^o| − distance_m) from the obstacle (MINCO's stencil).
#include <cstdint>

#include "dapcf/core/types.hpp"

namespace dapcf {

enum class Occupancy : std::uint8_t { kFree = 0, kOccupied = 1, kUnknown = 2 };

struct ObstacleQuery {
  double distance_m = kNaN;  // distance to the nearest obstacle surface (clamped)
  Vec3 nearest_W = nanVec3();  // nearest obstacle point s^o (a voxel centre, or the point at distance_m along the normal)
  Vec3 normal_W = nanVec3();   // outward unit normal n^o (toward free space); zero if no obstacle in range
  bool has_obstacle = false;   // false: nothing within maxDistance(), normal is zero
};

class ObstacleMap {
 public:
  virtual ~ObstacleMap() = default;

  virtual double distance(const Vec3& p_W) const noexcept = 0;
  // Returns false (and leaves q with distance 0 and zero normal) for non-finite p or p outside
  // the bounds.
  virtual bool nearest(const Vec3& p_W, ObstacleQuery* q) const noexcept = 0;
  virtual Occupancy occupancy(const Vec3& p_W) const noexcept = 0;
  virtual double resolution() const noexcept = 0;  // voxel edge, m
  virtual Vec3 boundsMin() const noexcept = 0;     // axis-aligned bounds of the map, W
  virtual Vec3 boundsMax() const noexcept = 0;
  virtual double maxDistance() const noexcept = 0;  // distances are clamped to this, m
  // Monotonic counter bumped by every change of the map (lets planners detect updates).
  virtual std::uint64_t revision() const noexcept = 0;

  bool inBounds(const Vec3& p_W) const noexcept {
    return (p_W.array() >= boundsMin().array()).all() && (p_W.array() < boundsMax().array()).all();
  }
  // Planning treats unknown as occupied.
  bool isFree(const Vec3& p_W) const noexcept { return occupancy(p_W) == Occupancy::kFree; }
};

// Smallest distance() along the segment a→b sampled every step_m (end points included).
double segmentClearance(const ObstacleMap& map, const Vec3& a_W, const Vec3& b_W, double step_m) noexcept;

}  // namespace dapcf
