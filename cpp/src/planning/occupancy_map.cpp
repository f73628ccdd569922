#include "dapcf/planning/occupancy_map.hpp"

#include <dynamicEDT3D/dynamicEDTOctomap.h>
#include <octomap/octomap.h>

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void OccupancyMapParams::validate() const {
  requirePositive("resolution_m", resolution_m);
  requireFinite("bounds_min_W", bounds_min_W);
  requireFinite("bounds_max_W", bounds_max_W);
  for (int a = 0; a < 3; ++a)
    if (!(bounds_max_W(a) > bounds_min_W(a) + resolution_m))
      throw ConfigError("bounds_max_W", "must exceed bounds_min_W by more than one voxel on every axis");
  requirePositive("max_range_m", max_range_m);
  requirePositive("max_distance_m", max_distance_m);
  requireInRange("prob_hit", prob_hit, 0.5 + 1e-6, 1.0);
  requireInRange("prob_miss", prob_miss, 0.0, 0.5 - 1e-6);
  const double cells = ((bounds_max_W - bounds_min_W) / resolution_m).prod();
  if (cells > 2.0e8) throw ConfigError("bounds_max_W", "distance field would exceed 2e8 voxels");
}

struct OccupancyMap::Impl {
  octomap::OcTree tree;
  std::unique_ptr<DynamicEDTOctomap> edt;
  octomap::Pointcloud cloud;
  explicit Impl(double res) : tree(res) {}
};

OccupancyMap::OccupancyMap(const OccupancyMapParams& params) { reset(params); }
OccupancyMap::~OccupancyMap() = default;

void OccupancyMap::reset(const OccupancyMapParams& params) {
  params.validate();
  params_ = params;
  const double r = params.resolution_m;
  // OctoMap voxels are aligned to multiples of the resolution; snap the bounds outward so the
  // planner's grid and the distance field share voxel boundaries.
  for (int a = 0; a < 3; ++a) {
    min_(a) = std::floor(params.bounds_min_W(a) / r + 1e-9) * r;
    max_(a) = std::ceil(params.bounds_max_W(a) / r - 1e-9) * r;
  }
  impl_ = std::make_unique<Impl>(r);
  impl_->tree.setProbHit(params.prob_hit);
  impl_->tree.setProbMiss(params.prob_miss);
  const double h = 0.5 * r;  // bounding box of voxel centres
  impl_->edt = std::make_unique<DynamicEDTOctomap>(
      static_cast<float>(params.max_distance_m), &impl_->tree,
      octomap::point3d(min_.x() + h, min_.y() + h, min_.z() + h),
      octomap::point3d(max_.x() - h, max_.y() - h, max_.z() - h), true);
  impl_->edt->update();
  ++revision_;
}

Status OccupancyMap::finishUpdate() {
  impl_->edt->update();
  ++revision_;
  return Status::kOk;
}

Status OccupancyMap::insertScan(const Vec3& origin, const std::vector<Vec3>& pts) {
  // Vec3 is three packed doubles, so the vector is a 3 × N column-major matrix already.
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be unpadded");
  const Eigen::Map<const Eigen::Matrix3Xd> m(pts.empty() ? nullptr : pts.front().data(), 3,
                                             static_cast<Eigen::Index>(pts.size()));
  return insertScan(origin, Eigen::Ref<const Eigen::Matrix3Xd>(m));
}

Status OccupancyMap::insertScan(const Vec3& origin, const Eigen::Ref<const Eigen::Matrix3Xd>& pts) {
  if (!origin.allFinite()) return Status::kInvalidInput;
  octomap::Pointcloud& c = impl_->cloud;
  c.clear();
  c.reserve(pts.cols());
  for (Eigen::Index i = 0; i < pts.cols(); ++i)
    if (pts.col(i).allFinite())
      c.push_back(static_cast<float>(pts(0, i)), static_cast<float>(pts(1, i)), static_cast<float>(pts(2, i)));
  // Discretised update: rays ending in the same voxel are cast once (≈35 % cheaper here).
  impl_->tree.insertPointCloud(c, octomap::point3d(origin.x(), origin.y(), origin.z()), params_.max_range_m, false,
                               true);
  return finishUpdate();
}

void OccupancyMap::setBox(const Vec3& lo, const Vec3& hi, Occupancy state) {
  const double r = params_.resolution_m;
  const bool occ = state == Occupancy::kOccupied;
  for (double x = std::floor(lo.x() / r) * r + 0.5 * r; x < hi.x(); x += r)
    for (double y = std::floor(lo.y() / r) * r + 0.5 * r; y < hi.y(); y += r)
      for (double z = std::floor(lo.z() / r) * r + 0.5 * r; z < hi.z(); z += r) {
        if (x < lo.x() || y < lo.y() || z < lo.z()) continue;
        if (state == Occupancy::kUnknown) {
          impl_->tree.deleteNode(octomap::point3d(x, y, z));
        } else {
          // Saturate the log-odds so a later miss does not flip a declared box.
          octomap::OcTreeNode* n = impl_->tree.updateNode(octomap::point3d(x, y, z), occ);
          if (n) n->setLogOdds(occ ? impl_->tree.getClampingThresMaxLog() : impl_->tree.getClampingThresMinLog());
        }
      }
  finishUpdate();
}

std::size_t OccupancyMap::numLeafNodes() const { return impl_->tree.getNumLeafNodes(); }

std::vector<Vec3> OccupancyMap::occupiedCenters() const {
  std::vector<Vec3> out;
  const octomap::point3d lo(min_.x(), min_.y(), min_.z()), hi(max_.x(), max_.y(), max_.z());
  const double r = params_.resolution_m;
  for (auto it = impl_->tree.begin_leafs_bbx(lo, hi), end = impl_->tree.end_leafs_bbx(); it != end; ++it) {
    if (!impl_->tree.isNodeOccupied(*it)) continue;
    // Pruned leaves cover several voxels: expand them to voxel centres.
    const double size = it.getSize();
    const octomap::point3d c = it.getCoordinate();
    const int n = std::max(1, static_cast<int>(std::lround(size / r)));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          const Vec3 p(c.x() - 0.5 * size + (i + 0.5) * r, c.y() - 0.5 * size + (j + 0.5) * r,
                       c.z() - 0.5 * size + (k + 0.5) * r);
          if (inBounds(p)) out.push_back(p);
        }
  }
  return out;
}

bool OccupancyMap::nearest(const Vec3& p, ObstacleQuery* q) const noexcept {
  if (!inBounds(p)) {
    q->distance_m = 0.0;
    q->nearest_W = p;
    q->normal_W.setZero();
    q->has_obstacle = true;
    return false;
  }
  float d = 0.0f;
  octomap::point3d c;
  const octomap::point3d pp(p.x(), p.y(), p.z());
  impl_->edt->getDistanceAndClosestObstacle(pp, d, c);
  const double half = 0.5 * params_.resolution_m;
  if (d == DynamicEDTOctomap::distanceValue_Error) {
    q->distance_m = 0.0;
    q->nearest_W = p;
    q->normal_W.setZero();
    q->has_obstacle = true;
    return false;
  }
  if (d >= impl_->edt->getMaxDist()) {
    q->distance_m = params_.max_distance_m;
    q->nearest_W = p;
    q->normal_W.setZero();
    q->has_obstacle = false;
    return true;
  }
  const Vec3 s(c.x(), c.y(), c.z());
  q->nearest_W = s;
  q->has_obstacle = true;
  const Vec3 diff = p - s;
  const double r = diff.norm();
  if (d <= 0.0f || r < half) {  // inside an obstacle voxel
    q->distance_m = -half;
    q->normal_W.setZero();
    return true;
  }
  q->normal_W = diff / r;
  q->distance_m = std::min(r - half, params_.max_distance_m);
  return true;
}

double OccupancyMap::distance(const Vec3& p) const noexcept {
  ObstacleQuery q;
  nearest(p, &q);
  return q.distance_m;
}

Occupancy OccupancyMap::occupancy(const Vec3& p) const noexcept {
  if (!inBounds(p)) return Occupancy::kOccupied;
  const octomap::OcTreeNode* n = impl_->tree.search(p.x(), p.y(), p.z());
  if (!n) return Occupancy::kUnknown;
  return impl_->tree.isNodeOccupied(n) ? Occupancy::kOccupied : Occupancy::kFree;
}

}  // namespace dapcf
