#include "dapcf/planning/voxel_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"

namespace dapcf {

void VoxelGridParams::validate() const {
  requirePositive("resolution_m", resolution_m);
  requireFinite("origin_W", origin_W);
  requireAllPositive("size_m", size_m);
  requirePositive("max_distance_m", max_distance_m);
  for (int a = 0; a < 3; ++a)
    if (size_m(a) / resolution_m > 4096.0) throw ConfigError("size_m", "more than 4096 voxels along an axis");
}

VoxelGrid::VoxelGrid(const VoxelGridParams& params) { reset(params); }

void VoxelGrid::reset(const VoxelGridParams& params) {
  params.validate();
  params_ = params;
  for (int a = 0; a < 3; ++a) n_[a] = static_cast<int>(std::ceil(params.size_m(a) / params.resolution_m - 1e-9));
  max_W_ = params.origin_W + params.resolution_m * Vec3(n_[0], n_[1], n_[2]);
  const std::size_t total = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];
  cells_.assign(total, Occupancy::kUnknown);
  nearest_.assign(total, -1);
  edt_current_ = false;
  ++revision_;
}

void VoxelGrid::fill(Occupancy state) {
  std::fill(cells_.begin(), cells_.end(), state);
  edt_current_ = false;
  ++revision_;
}

void VoxelGrid::setCell(int i, int j, int k, Occupancy state) {
  DAPCF_CHECK(i >= 0 && i < n_[0] && j >= 0 && j < n_[1] && k >= 0 && k < n_[2]);
  cells_[index(i, j, k)] = state;
  edt_current_ = false;
  ++revision_;
}

void VoxelGrid::setPoint(const Vec3& p_W, Occupancy state) {
  int i, j, k;
  if (cellOf(p_W, &i, &j, &k)) setCell(i, j, k, state);
}

void VoxelGrid::setBox(const Vec3& min_W, const Vec3& max_W, Occupancy state) {
  const double r = params_.resolution_m;
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    // Cells whose centre lies inside [min, max].
    lo[a] = std::max(0, static_cast<int>(std::ceil((min_W(a) - params_.origin_W(a)) / r - 0.5)));
    hi[a] = std::min(n_[a] - 1, static_cast<int>(std::floor((max_W(a) - params_.origin_W(a)) / r - 0.5)));
  }
  for (int k = lo[2]; k <= hi[2]; ++k)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int i = lo[0]; i <= hi[0]; ++i) cells_[index(i, j, k)] = state;
  edt_current_ = false;
  ++revision_;
}

Occupancy VoxelGrid::cell(int i, int j, int k) const {
  DAPCF_CHECK(i >= 0 && i < n_[0] && j >= 0 && j < n_[1] && k >= 0 && k < n_[2]);
  return cells_[index(i, j, k)];
}

Vec3 VoxelGrid::cellCentre(int i, int j, int k) const {
  return params_.origin_W + params_.resolution_m * (Vec3(i, j, k) + Vec3::Constant(0.5));
}

bool VoxelGrid::cellOf(const Vec3& p_W, int* i, int* j, int* k) const noexcept {
  if (!p_W.allFinite()) return false;
  const Vec3 f = (p_W - params_.origin_W) / params_.resolution_m;
  int c[3];
  for (int a = 0; a < 3; ++a) {
    if (!(f(a) >= 0.0)) return false;
    c[a] = static_cast<int>(std::floor(f(a)));
    if (c[a] >= n_[a]) return false;
  }
  *i = c[0];
  *j = c[1];
  *k = c[2];
  return true;
}

bool VoxelGrid::isObstacle(std::size_t idx) const {
  const Occupancy o = cells_[idx];
  return o == Occupancy::kOccupied || (o == Occupancy::kUnknown && params_.unknown_is_occupied);
}

namespace {
// One pass of the separable EDT along a line of n samples: d[q] = min_p (q − p)² + f[p], with
// the nearest site carried along (site[p] is the flat index of the obstacle p's value came from).
void edt1d(int n, const double* f, const std::int32_t* site, double* d, std::int32_t* site_out, int* v, double* z) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    double s;
    for (;;) {
      const int p = v[k];
      s = ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) / (2.0 * (q - p));
      if (s <= z[k] && k > 0) {
        --k;
        continue;
      }
      break;
    }
    if (s <= z[k]) {  // k == 0 and the new parabola dominates everywhere
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  if (k < 0) {
    for (int q = 0; q < n; ++q) {
      d[q] = kInf;
      site_out[q] = -1;
    }
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const int p = v[j];
    d[q] = static_cast<double>(q - p) * (q - p) + f[p];
    site_out[q] = site[p];
  }
}
}  // namespace

void VoxelGrid::updateDistanceField() {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const std::size_t total = cells_.size();
  std::vector<double> dist(total);
  for (std::size_t idx = 0; idx < total; ++idx) {
    const bool obs = isObstacle(idx);
    dist[idx] = obs ? 0.0 : kInf;
    nearest_[idx] = obs ? static_cast<std::int32_t>(idx) : -1;
  }
  const int nmax = std::max({n_[0], n_[1], n_[2]});
  std::vector<double> f(nmax), d(nmax), z(nmax + 1);
  std::vector<std::int32_t> s(nmax), so(nmax);
  std::vector<int> v(nmax);
  const std::size_t stride[3] = {1, static_cast<std::size_t>(n_[0]), static_cast<std::size_t>(n_[0]) * n_[1]};
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    for (int u = 0; u < n_[a1]; ++u)
      for (int w = 0; w < n_[a2]; ++w) {
        const std::size_t base = u * stride[a1] + w * stride[a2];
        const int n = n_[axis];
        for (int q = 0; q < n; ++q) {
          f[q] = dist[base + q * stride[axis]];
          s[q] = nearest_[base + q * stride[axis]];
        }
        edt1d(n, f.data(), s.data(), d.data(), so.data(), v.data(), z.data());
        for (int q = 0; q < n; ++q) {
          dist[base + q * stride[axis]] = d[q];
          nearest_[base + q * stride[axis]] = so[q];
        }
      }
  }
  edt_current_ = true;
}

double VoxelGrid::distance(const Vec3& p_W) const noexcept {
  ObstacleQuery q;
  nearest(p_W, &q);
  return q.distance_m;
}

bool VoxelGrid::nearest(const Vec3& p_W, ObstacleQuery* q) const noexcept {
  DAPCF_CHECK(edt_current_);
  int i, j, k;
  if (!cellOf(p_W, &i, &j, &k)) {
    q->distance_m = 0.0;
    q->nearest_W = p_W;
    q->normal_W.setZero();
    q->has_obstacle = true;
    return false;
  }
  const std::size_t idx = index(i, j, k);
  const std::int32_t s = nearest_[idx];
  const double half = 0.5 * params_.resolution_m;
  if (s < 0) {
    q->distance_m = params_.max_distance_m;
    q->nearest_W = p_W;
    q->normal_W.setZero();
    q->has_obstacle = false;
    return true;
  }
  const int si = s % n_[0], sj = (s / n_[0]) % n_[1], sk = s / (n_[0] * n_[1]);
  const Vec3 c = cellCentre(si, sj, sk);
  q->nearest_W = c;
  q->has_obstacle = true;
  if (static_cast<std::size_t>(s) == idx) {  // inside an obstacle voxel
    q->distance_m = -half;
    q->normal_W.setZero();
    return true;
  }
  const Vec3 diff = p_W - c;
  const double r = diff.norm();
  q->normal_W = diff / r;
  q->distance_m = std::min(r - half, params_.max_distance_m);
  return true;
}

Occupancy VoxelGrid::occupancy(const Vec3& p_W) const noexcept {
  int i, j, k;
  if (!cellOf(p_W, &i, &j, &k)) return Occupancy::kOccupied;
  return cells_[index(i, j, k)];
}

}  // namespace dapcf
