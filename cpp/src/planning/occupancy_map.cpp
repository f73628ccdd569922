#include "dapcf/planning/occupancy_map.hpp"

#include <dynamicEDT3D/dynamicEDT3D.h>
#include <octomap/octomap.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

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
  requireInRange("hysteresis_log_odds", hysteresis_log_odds, 0.0, 1.5);
  if (free_space_commit_scans < 1 || free_space_commit_scans > 10)
    throw ConfigError("free_space_commit_scans", "must be in [1, 10]");
  const double cells = ((bounds_max_W - bounds_min_W) / resolution_m).prod();
  if (cells > 2.0e8) throw ConfigError("bounds_max_W", "distance field would exceed 2e8 voxels");
}

namespace {

// dynamicEDT3D's incremental distance transform, fed directly with the voxels whose class
// changed (DynamicEDTOctomap feeds it from OctoMap's change-detection set instead: a hash-set
// insert per changed node and a tree search per change). Every voxel
// starts unknown, i.e. an obstacle surrounded by obstacles, which DynamicEDTOctomap's
// initialisation also writes directly as a processed obstacle cell.
class DistanceGrid final : public DynamicEDT3D {
 public:
  DistanceGrid(int max_dist_cells, int sx, int sy, int sz) : DynamicEDT3D(max_dist_cells * max_dist_cells) {
    initializeEmpty(sx, sy, sz, false);
    for (int x = 0; x < sx; ++x)
      for (int y = 0; y < sy; ++y)
        for (int z = 0; z < sz; ++z) {
          dataCell& c = data[x][y][z];
          c.obstX = x;
          c.obstY = y;
          c.obstZ = z;
          c.sqdist = 0;
          c.dist = 0.0f;
          c.queueing = fwProcessed;
          c.needsRaise = false;
        }
  }
  void setObstacleAt(int x, int y, int z) { setObstacle(x, y, z); }
  void removeObstacleAt(int x, int y, int z) { removeObstacle(x, y, z); }
};

// A voxel's class, from its log-odds (what occupancy() reports once the field has it).
enum : std::uint8_t { kClassUnknown = 0, kClassFree = 1, kClassOccupied = 2 };
// A voxel as the distance field holds it: an obstacle (unknown or occupied), free, or free but
// waiting for the next commit (still an obstacle there).
enum : std::uint8_t { kEdtObstacle = 0, kEdtFree = 1, kEdtPending = 2 };

}  // namespace

struct OccupancyMap::Impl {
  octomap::OcTree tree;
  std::unique_ptr<DistanceGrid> edt;
  int max_dist_cells = 0;
  // Class of every voxel in the bounds (kClass*).
  std::vector<std::uint8_t> cls;
  // What the distance field holds for each voxel (kEdt*): free space enters it only at a
  // commit (every free_space_commit_scans scans), obstacles at once. Voxels waiting for the
  // next commit are listed in pending_free (possibly changed back since).
  std::vector<std::uint8_t> edt_state;
  std::vector<std::int64_t> pending_free;
  int scans_since_commit = 0;
  bool defer_free = false;
  // The tree's log-odds of every voxel in the bounds (NaN: no node), so that updates OctoMap
  // would drop anyway (a voxel already clamped in the update's direction, most of what a scan
  // carves) skip its two tree descents.
  std::vector<float> log_odds;
  // Per-scan bookkeeping over the voxels inside the bounds (dense, reused, no hashing): the
  // scan epoch in which a voxel was last updated (2e: free, 2e + 1: occupied or declared) and
  // in which a ray to it was last cast. OctoMap's own insertPointCloud collects the same sets
  // in hash sets, which cost about half of a scan here (allocation and hashing).
  std::vector<std::uint32_t> cell_stamp, ray_stamp;
  std::uint32_t epoch = 0;
  octomap::OcTreeKey key_min;
  int nx = 0, ny = 0, nz = 0;
  octomap::KeyRay ray;
  std::vector<octomap::OcTreeKey> free_keys, occupied_keys, clear_keys;
  std::vector<octomap::point3d> ray_ends;
  // beam_vote: per-voxel returns and pass-throughs of the current scan, and the voxels tallied.
  std::vector<std::uint32_t> beam_hits, beam_passes;
  std::vector<octomap::OcTreeKey> voted_keys;

  // Sub-voxel surfaces. The field's nearest obstacle is a voxel, and its face lies anywhere up to
  // a voxel in front of the surface that made it (and range noise adds voxels in front), so
  // the distance to a flat wall reads short by up to a voxel or more. Every return is kept as
  // running moments (count, sum, sum of outer products, relative to its voxel's centre) in
  // the voxel it lands in, whatever the voxel's class. After each update, every obstacle voxel
  // near a change gets a plane fitted to the returns of its 3 × 3 × 3 block (the block spans
  // the noise on both sides of a voxel boundary, so the mean is not truncated), kept only
  // where the block looks like one flat surface (see refreshSurface). nearest() then measures
  // to that plane, bounded below by the voxel's face and above by one voxel beyond it.
  struct HitMoments {
    double n = 0.0;
    double s[3] = {0.0, 0.0, 0.0};
    double ss[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // xx, xy, xz, yy, yz, zz
  };
  struct Surface {
    Vec3 point = Vec3::Zero();   // a point of the fitted plane (the block's mean return), W
    Vec3 normal = Vec3::Zero();  // unit, toward the block's free voxels
    double margin = 0.0;         // subtracted from the plane distance (fit uncertainty)
    bool valid = false;
  };
  std::vector<std::int32_t> hit_slot, surface_slot;  // per voxel: index into the vectors below, -1 none
  std::vector<HitMoments> hits;
  std::vector<Surface> surfaces;
  // Voxels whose moments or field state changed since the last update, and the update stamps
  // that visit each voxel's surface once per update.
  std::vector<std::int64_t> touched;
  std::vector<std::uint32_t> touch_stamp, refresh_stamp;
  std::uint32_t update_epoch = 1;
  double res = 0.05;
  Vec3 min_W = Vec3::Zero();

  explicit Impl(double r) : tree(r), res(r) {}

  Vec3 centreOf(std::int64_t idx) const { return min_W + res * Vec3(ix(idx) + 0.5, iy(idx) + 0.5, iz(idx) + 0.5); }
  void touch(std::int64_t idx) {
    std::uint32_t& t = touch_stamp[static_cast<std::size_t>(idx)];
    if (t == update_epoch) return;
    t = update_epoch;
    touched.push_back(idx);
  }
  void addHit(std::int64_t idx, const Vec3& p) {
    std::int32_t& slot = hit_slot[static_cast<std::size_t>(idx)];
    if (slot < 0) {
      slot = static_cast<std::int32_t>(hits.size());
      hits.emplace_back();
    }
    HitMoments& h = hits[static_cast<std::size_t>(slot)];
    const Vec3 d = p - centreOf(idx);
    h.n += 1.0;
    for (int a = 0; a < 3; ++a) h.s[a] += d(a);
    h.ss[0] += d.x() * d.x();
    h.ss[1] += d.x() * d.y();
    h.ss[2] += d.x() * d.z();
    h.ss[3] += d.y() * d.y();
    h.ss[4] += d.y() * d.z();
    h.ss[5] += d.z() * d.z();
    touch(idx);
  }
  // Calls fn(index, i, j, l) for the in-bounds voxels of idx's 3 × 3 × 3 block (i, j, l: offsets).
  template <typename Fn>
  void forEachInBlock(std::int64_t idx, Fn&& fn) const {
    const int x = ix(idx), y = iy(idx), z = iz(idx);
    for (int l = -1; l <= 1; ++l)
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
          const int u = x + i, v = y + j, w = z + l;
          if (u < 0 || v < 0 || w < 0 || u >= nx || v >= ny || w >= nz) continue;
          fn(u + static_cast<std::int64_t>(nx) * (v + static_cast<std::int64_t>(ny) * w), i, j, l);
        }
  }
  void refreshSurface(std::int64_t idx);
  // Distance from p to the surface fitted around obstacle voxel idx, where it has one and the
  // foot of p lies within its block, bounded to one voxel beyond `face` (p's distance to the
  // voxel's face): a flat surface that made the voxel lies inside it or in the noise in front.
  // `face` where there is none (normal untouched then).
  double surfaceDistance(const Vec3& p, std::int64_t idx, double face, Vec3* normal) const {
    const std::int32_t fs = surface_slot[static_cast<std::size_t>(idx)];
    if (fs < 0 || !surfaces[static_cast<std::size_t>(fs)].valid) return face;
    const Surface& f = surfaces[static_cast<std::size_t>(fs)];
    const Vec3 c = centreOf(idx);
    // p must face the plane (within 45° of its normal, seen from the voxel) and its foot lie
    // across from the voxel (within half a voxel and 5 mm of its centre along the plane): the
    // plane is checked on this voxel's block only, and the face nearest p may end (an edge)
    // anywhere beyond this voxel. Where the foot lies across from another obstacle voxel
    // just behind the plane (the nearest voxel by centre was range noise in front of the
    // wall, off to the side), that voxel's own surface is taken instead, within the same bound.
    if ((p - c).dot(f.normal) < 0.7 * (p - c).norm()) return face;
    const double t = (p - f.point).dot(f.normal);
    const Vec3 foot = p - t * f.normal;
    Vec3 lateral = foot - c;
    lateral -= lateral.dot(f.normal) * f.normal;
    if ((lateral.cwiseAbs().array() <= 0.5 * res + 0.005).all()) {
      const double d = std::min(t - f.margin, face + res);
      if (d <= face) return face;
      *normal = f.normal;
      return d;
    }
    // The voxel holding the foot, or the one just behind or in front of it (the plane may lie
    // on a voxel boundary).
    for (const double k : {0.0, -0.4, 0.4}) {
      const Vec3 at = foot + k * res * f.normal;
      if (((at - min_W).array() < 0.0).any()) continue;
      const Eigen::Array3i ijk = ((at - min_W) / res).array().floor().cast<int>();
      if (ijk(0) >= nx || ijk(1) >= ny || ijk(2) >= nz) continue;
      const std::int64_t across = ijk(0) + static_cast<std::int64_t>(nx) * (ijk(1) + static_cast<std::int64_t>(ny) * ijk(2));
      if (across == idx || edt_state[static_cast<std::size_t>(across)] == kEdtFree) continue;
      const std::int32_t fa = surface_slot[static_cast<std::size_t>(across)];
      if (fa < 0 || !surfaces[static_cast<std::size_t>(fa)].valid) continue;
      const Surface& g = surfaces[static_cast<std::size_t>(fa)];
      const Vec3 ca = centreOf(across);
      if ((p - ca).dot(g.normal) < 0.7 * (p - ca).norm()) continue;
      const double ta = (p - g.point).dot(g.normal);
      Vec3 lat_a = (p - ta * g.normal) - ca;
      lat_a -= lat_a.dot(g.normal) * g.normal;
      if (!(lat_a.cwiseAbs().array() <= 0.5 * res + 0.005).all()) continue;
      const double d = std::min(ta - g.margin, face + res);
      if (d <= face) return face;
      *normal = g.normal;
      return d;
    }
    return face;
  }
  void refreshSurfaces() {
    for (const std::int64_t t : touched)
      forEachInBlock(t, [&](std::int64_t v, int, int, int) {
        std::uint32_t& r = refresh_stamp[static_cast<std::size_t>(v)];
        if (r == update_epoch) return;
        r = update_epoch;
        refreshSurface(v);
      });
    touched.clear();
    if (++update_epoch == 0) {  // wrapped: stamps from 2^32 updates ago would alias
      std::fill(touch_stamp.begin(), touch_stamp.end(), 0u);
      std::fill(refresh_stamp.begin(), refresh_stamp.end(), 0u);
      update_epoch = 1;
    }
  }

  int ix(std::int64_t idx) const { return static_cast<int>(idx % nx); }
  int iy(std::int64_t idx) const { return static_cast<int>((idx / nx) % ny); }
  int iz(std::int64_t idx) const { return static_cast<int>(idx / (static_cast<std::int64_t>(nx) * ny)); }

  // Reclassifies an updated voxel from its log-odds: the first observation decides by OctoMap's
  // threshold (p = 0.5); afterwards a class changes only once the log-odds cross the far side
  // of the ±h band. Tells the distance field about changes (unknown is an obstacle there).
  void classify(std::int64_t idx, float log_odds, float h) {
    const std::uint8_t c = cls[static_cast<std::size_t>(idx)];
    if (c == kClassUnknown)
      setClass(idx, log_odds >= 0.0f ? kClassOccupied : kClassFree);
    else if (c == kClassFree)
      setClass(idx, log_odds >= h ? kClassOccupied : kClassFree);
    else
      setClass(idx, log_odds < -h ? kClassFree : kClassOccupied);
  }
  void setClass(std::int64_t idx, std::uint8_t next) {
    const std::size_t i = static_cast<std::size_t>(idx);
    cls[i] = next;
    std::uint8_t& e = edt_state[i];
    if (next != kClassFree) {
      if (e == kEdtFree) {
        edt->setObstacleAt(ix(idx), iy(idx), iz(idx));
        touch(idx);
      }
      e = kEdtObstacle;  // a pending entry is dropped at the commit
    } else if (e == kEdtObstacle) {
      if (defer_free) {
        e = kEdtPending;
        pending_free.push_back(idx);
      } else {
        e = kEdtFree;
        edt->removeObstacleAt(ix(idx), iy(idx), iz(idx));
        touch(idx);
      }
    }
  }
  // Hands the pending free voxels that are still free to the distance field.
  void commitFree() {
    for (const std::int64_t idx : pending_free) {
      std::uint8_t& e = edt_state[static_cast<std::size_t>(idx)];
      if (e != kEdtPending) continue;
      e = kEdtFree;
      edt->removeObstacleAt(ix(idx), iy(idx), iz(idx));
      touch(idx);
    }
    pending_free.clear();
    scans_since_commit = 0;
  }

  // Calls fn(key) for every voxel whose centre lies in [lo, hi) (res: the voxel size).
  template <typename Fn>
  void forEachVoxelIn(const Vec3& lo, const Vec3& hi, double res, Fn&& fn) const {
    for (double x = std::floor(lo.x() / res) * res + 0.5 * res; x < hi.x(); x += res)
      for (double y = std::floor(lo.y() / res) * res + 0.5 * res; y < hi.y(); y += res)
        for (double z = std::floor(lo.z() / res) * res + 0.5 * res; z < hi.z(); z += res) {
          octomap::OcTreeKey k;
          if (x < lo.x() || y < lo.y() || z < lo.z() || !tree.coordToKeyChecked(x, y, z, k)) continue;
          fn(k);
        }
  }

  // Voxels that scans may update (empty: all in the bounds); see OccupancyMap::setRegion.
  std::vector<std::uint8_t> region;

  // Dense index of an in-bounds key, -1 outside the bounds.
  std::int64_t boundsIndex(const octomap::OcTreeKey& k) const {
    const int i = static_cast<int>(k[0]) - key_min[0], j = static_cast<int>(k[1]) - key_min[1],
              l = static_cast<int>(k[2]) - key_min[2];
    if (i < 0 || j < 0 || l < 0 || i >= nx || j >= ny || l >= nz) return -1;
    return i + static_cast<std::int64_t>(nx) * (j + static_cast<std::int64_t>(ny) * l);
  }
  // The same for voxels a scan may update: -1 outside the bounds or the region.
  std::int64_t index(const octomap::OcTreeKey& k) const {
    const std::int64_t idx = boundsIndex(k);
    return (idx < 0 || region.empty() || region[static_cast<std::size_t>(idx)]) ? idx : -1;
  }
  // Starts a scan; the stamps are cleared only when the epoch counter wraps.
  void beginScan() {
    if (++epoch >= (1u << 30)) {
      std::fill(cell_stamp.begin(), cell_stamp.end(), 0u);
      std::fill(ray_stamp.begin(), ray_stamp.end(), 0u);
      epoch = 1;
    }
    free_keys.clear();
    occupied_keys.clear();
    clear_keys.clear();
    ray_ends.clear();
  }

  // Where a return's ray ends: the return within max_range (hit), else the point at max_range
  // along it (free space only). False for a point outside OctoMap's key range.
  bool rayEnd(const Vec3& origin, const Vec3& p, double max_range, octomap::point3d* end, octomap::OcTreeKey* key,
                bool* hit) const {
    const Vec3 d = p - origin;
    const double len = d.norm();
    *hit = len <= max_range;
    const Vec3 e = *hit ? p : Vec3(origin + d * (max_range / len));
    *end = octomap::point3d(static_cast<float>(e.x()), static_cast<float>(e.y()), static_cast<float>(e.z()));
    return tree.coordToKeyChecked(*end, *key);
  }

  // fn(end, key, hit) for every finite return whose ray end lies in OctoMap's key range.
  template <typename Fn>
  void forEachRayEnd(const Vec3& origin, const Eigen::Ref<const Eigen::Matrix3Xd>& pts, double max_range, Fn&& fn) const {
    for (Eigen::Index i = 0; i < pts.cols(); ++i) {
      if (!pts.col(i).allFinite()) continue;
      octomap::point3d end;
      octomap::OcTreeKey k;
      bool hit = false;
      if (rayEnd(origin, pts.col(i), max_range, &end, &k, &hit)) fn(end, k, hit);
    }
  }

  void anyHitScan(const octomap::point3d& o, const Vec3& origin, const Eigen::Ref<const Eigen::Matrix3Xd>& pts,
                  double max_range, std::uint32_t free_stamp, std::uint32_t done_stamp) {
    // Returns within max_range mark their voxel occupied (occupied wins over free, as in
    // OctoMap's update); one ray per end voxel carves free space (OctoMap's "discretize").
    forEachRayEnd(origin, pts, max_range, [&](const octomap::point3d& end, const octomap::OcTreeKey& k, bool hit) {
      const std::int64_t bidx = boundsIndex(k);
      if (bidx >= 0) {
        if (ray_stamp[bidx] == epoch) return;  // a ray to this voxel was cast already
        ray_stamp[bidx] = epoch;
        const std::int64_t idx = index(k);
        if (hit && idx >= 0 && cell_stamp[idx] != done_stamp) {
          cell_stamp[idx] = done_stamp;
          occupied_keys.push_back(k);
        }
      }
      ray_ends.push_back(end);
    });
    for (const octomap::point3d& end : ray_ends) {
      if (!tree.computeRayKeys(o, end, ray)) continue;
      for (const octomap::OcTreeKey& k : ray) {
        const std::int64_t idx = index(k);
        if (idx < 0 || cell_stamp[idx] >= free_stamp) continue;  // outside, or already updated
        cell_stamp[idx] = free_stamp;
        free_keys.push_back(k);
      }
    }
  }

  void voteScan(const octomap::point3d& o, const Vec3& origin, const Eigen::Ref<const Eigen::Matrix3Xd>& pts,
                double max_range, std::uint32_t done_stamp) {
    // Tally every beam: its return's voxel gets a hit, the voxels its ray passes a pass-through.
    // ray_stamp marks the voxels tallied in this scan (voted_keys lists them).
    voted_keys.clear();
    const auto tally = [&](const octomap::OcTreeKey& k, bool hit) {
      const std::int64_t idx = index(k);
      if (idx < 0 || cell_stamp[idx] == done_stamp) return;  // outside, or declared clear
      const std::size_t i = static_cast<std::size_t>(idx);
      if (ray_stamp[i] != epoch) {
        ray_stamp[i] = epoch;
        beam_hits[i] = beam_passes[i] = 0;
        voted_keys.push_back(k);
      }
      ++(hit ? beam_hits[i] : beam_passes[i]);
    };
    forEachRayEnd(origin, pts, max_range, [&](const octomap::point3d& end, const octomap::OcTreeKey& k, bool hit) {
      if (hit) tally(k, true);
      if (!tree.computeRayKeys(o, end, ray)) return;
      for (const octomap::OcTreeKey& kr : ray) tally(kr, false);
    });
    const float l_hit = tree.getProbHitLog(), l_miss = tree.getProbMissLog();
    for (const octomap::OcTreeKey& k : voted_keys) {
      const std::size_t i = static_cast<std::size_t>(index(k));
      const float vote = static_cast<float>(beam_hits[i]) * l_hit + static_cast<float>(beam_passes[i]) * l_miss;
      (beam_hits[i] > 0 && vote > 0.0f ? occupied_keys : free_keys).push_back(k);
    }
  }
};

namespace {
// A block's plane needs this many returns, and each half of it that holds at least a tenth of
// them is checked against the plane.
constexpr double kMinSurfaceHits = 20.0;
}  // namespace

// Fits the plane of idx's block (least squares: the mean return and the direction of least
// spread) and keeps it only where the block is one flat surface seen from one side:
// - the returns spread over at least half a voxel in two directions;
// - the two halves of the block's returns on either side of the mean (whole voxels, split
//   across each tangent direction) have their means on the plane within 2 mm plus three
//   standard errors: at an edge or a corner the two faces pull the halves to opposite sides,
//   even where range noise thickens the faces as much as the corner does, while a curved wall
//   moves both halves alike (the plane through the mean takes that) and noise that crosses
//   a voxel boundary along the normal stays in its column;
// - the middle voxel band and the two outer bands across each tangent direction have their
//   means within 4 mm plus three standard errors of each other: a symmetric edge (a V, both
//   halves alike) puts the middle a centimetre or more behind the outer bands, a 1 m radius
//   wall about 2 mm;
// - no free voxel lies wholly behind the plane (a quarter of a voxel of slack) and no
//   obstacle voxel lies more than half a voxel wholly in front of it: what is in front and
//   closer than that is taken for range noise, which the mean averages out (the field's own
//   nearest voxel bounds the distance anyway, see nearest()).
// The margin is three standard errors of the mean's offset plus 2 mm (the curvature of a
// 1 m radius wall over a block moves the fitted plane by about 1 mm).
void OccupancyMap::Impl::refreshSurface(std::int64_t idx) {
  std::int32_t& slot = surface_slot[static_cast<std::size_t>(idx)];
  const auto invalidate = [&] {
    if (slot >= 0) surfaces[static_cast<std::size_t>(slot)].valid = false;
  };
  if (edt_state[static_cast<std::size_t>(idx)] == kEdtFree) return invalidate();
  // Pooled moments about this voxel's centre.
  double n = 0.0;
  Vec3 s = Vec3::Zero();
  Eigen::Matrix3d ss = Eigen::Matrix3d::Zero();
  bool any_free = false;
  forEachInBlock(idx, [&](std::int64_t v, int i, int j, int l) {
    if (edt_state[static_cast<std::size_t>(v)] == kEdtFree) any_free = true;
    const std::int32_t hs = hit_slot[static_cast<std::size_t>(v)];
    if (hs < 0) return;
    const HitMoments& h = hits[static_cast<std::size_t>(hs)];
    const Vec3 o = res * Vec3(i, j, l);  // this voxel's centre relative to idx's
    const Vec3 hs3(h.s[0], h.s[1], h.s[2]);
    Eigen::Matrix3d m;
    m << h.ss[0], h.ss[1], h.ss[2], h.ss[1], h.ss[3], h.ss[4], h.ss[2], h.ss[4], h.ss[5];
    n += h.n;
    s += hs3 + h.n * o;
    ss += m + o * hs3.transpose() + hs3 * o.transpose() + h.n * o * o.transpose();
  });
  if (!any_free || n < kMinSurfaceHits) return invalidate();
  const Vec3 mu = s / n;
  const Eigen::Matrix3d cov = ss / n - mu * mu.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(cov);
  const Eigen::Vector3d lam = eig.eigenvalues();  // ascending
  if (!lam.allFinite() || lam(1) < res * res / 48.0) return invalidate();
  Vec3 normal = eig.eigenvectors().col(0).normalized();
  const Vec3 t1 = eig.eigenvectors().col(1).normalized(), t2 = normal.cross(t1);
  // Orient toward the block's free voxels.
  double side = 0.0;
  forEachInBlock(idx, [&](std::int64_t v, int i, int j, int l) {
    if (edt_state[static_cast<std::size_t>(v)] == kEdtFree) side += (res * Vec3(i, j, l) - mu).dot(normal);
  });
  if (side == 0.0) return invalidate();
  if (side < 0.0) normal = -normal;
  const double half_extent = 0.5 * res * normal.cwiseAbs().sum();  // a voxel's half-width along the normal
  const double lam0 = std::max(lam(0), 0.0);
  // Returns and their summed offsets from the plane, per part of the block across each tangent
  // direction k: [4 k + 0 / 1]: the halves below / above the mean, [4 k + 2 / 3]: the middle
  // voxel band / the two outer bands.
  double qn[8] = {0.0}, qoff[8] = {0.0};
  // ... and per lateral column of the block (a 5 × 5 grid of voxel-sized cells across the plane,
  // each voxel by its centre): the plane is moved to the most forward column mean.
  double cn[25] = {0.0}, coff[25] = {0.0};
  bool ok = true;
  forEachInBlock(idx, [&](std::int64_t v, int i, int j, int l) {
    if (!ok) return;
    const Vec3 c = res * Vec3(i, j, l) - mu;  // voxel centre relative to the mean
    const double t = c.dot(normal);
    const bool free = edt_state[static_cast<std::size_t>(v)] == kEdtFree;
    if (free && t + half_extent < -0.25 * res) ok = false;
    if (!free && t - half_extent > 0.5 * res) ok = false;
    const std::int32_t hs = hit_slot[static_cast<std::size_t>(v)];
    if (hs < 0) return;
    const HitMoments& h = hits[static_cast<std::size_t>(hs)];
    const double off = (Vec3(h.s[0], h.s[1], h.s[2]) + h.n * c).dot(normal);
    const int ca = std::clamp(static_cast<int>(std::lround(c.dot(t1) / res)) + 2, 0, 4);
    const int cb = std::clamp(static_cast<int>(std::lround(c.dot(t2) / res)) + 2, 0, 4);
    cn[5 * ca + cb] += h.n;
    coff[5 * ca + cb] += off;
    for (int k = 0; k < 2; ++k) {
      const double u = c.dot(k == 0 ? t1 : t2);
      for (const int part : {4 * k + (u >= 0.0 ? 1 : 0), 4 * k + (std::abs(u) <= 0.5 * res ? 2 : 3)}) {
        qn[part] += h.n;
        qoff[part] += off;
      }
    }
  });
  if (!ok) return invalidate();
  const auto se = [&](double count) { return std::sqrt(lam0 / count); };  // standard error of a part's mean
  for (int k = 0; k < 2; ++k) {
    for (int part = 4 * k; part < 4 * k + 2; ++part)
      if (qn[part] >= 0.1 * n && std::abs(qoff[part] / qn[part]) > 0.002 + 3.0 * se(qn[part])) return invalidate();
    const int mid = 4 * k + 2, out = 4 * k + 3;
    if (qn[mid] >= 0.1 * n && qn[out] >= 0.1 * n &&
        std::abs(qoff[out] / qn[out] - qoff[mid] / qn[mid]) > 0.004 + 3.0 * (se(qn[mid]) + se(qn[out])))
      return invalidate();
  }
  if (slot < 0) {
    slot = static_cast<std::int32_t>(surfaces.size());
    surfaces.emplace_back();
  }
  // Where two faces share the block (an edge the checks above let through), the mean lies
  // between them, behind the nearer one: the plane goes through the most forward column with
  // at least a twentieth of the returns instead. On one flat surface that costs the noise of
  // the column means (about a millimetre at a few hundred returns each).
  double forward = 0.0;
  for (int cc = 0; cc < 25; ++cc)
    if (cn[cc] >= 0.05 * n) forward = std::max(forward, coff[cc] / cn[cc]);
  Surface& f = surfaces[static_cast<std::size_t>(slot)];
  f.point = centreOf(idx) + mu + forward * normal;
  f.normal = normal;
  f.margin = 0.002 + 3.0 * std::sqrt(lam0 / n);
  f.valid = true;
}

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
  impl_->min_W = min_;
  impl_->tree.setProbHit(params.prob_hit);
  impl_->tree.setProbMiss(params.prob_miss);
  const double h0 = 0.5 * r;
  octomap::OcTreeKey kmax;
  if (!impl_->tree.coordToKeyChecked(min_.x() + h0, min_.y() + h0, min_.z() + h0, impl_->key_min) ||
      !impl_->tree.coordToKeyChecked(max_.x() - h0, max_.y() - h0, max_.z() - h0, kmax))
    throw ConfigError("bounds_max_W", "bounds exceed the OctoMap key range at this resolution");
  impl_->nx = kmax[0] - impl_->key_min[0] + 1;
  impl_->ny = kmax[1] - impl_->key_min[1] + 1;
  impl_->nz = kmax[2] - impl_->key_min[2] + 1;
  const std::size_t cells = static_cast<std::size_t>(impl_->nx) * impl_->ny * impl_->nz;
  impl_->cell_stamp.assign(cells, 0u);
  impl_->ray_stamp.assign(cells, 0u);
  impl_->cls.assign(cells, kClassUnknown);
  impl_->edt_state.assign(cells, kEdtObstacle);
  impl_->defer_free = params.free_space_commit_scans > 1;
  impl_->log_odds.assign(cells, std::numeric_limits<float>::quiet_NaN());
  impl_->hit_slot.assign(cells, -1);
  impl_->surface_slot.assign(cells, -1);
  impl_->touch_stamp.assign(cells, 0u);
  impl_->refresh_stamp.assign(cells, 0u);
  if (params.beam_vote) {
    impl_->beam_hits.assign(cells, 0u);
    impl_->beam_passes.assign(cells, 0u);
  }
  // DynamicEDTOctomap's distance cap: distances are exact up to ⌊d_max / r + 1⌋ voxels.
  impl_->max_dist_cells = static_cast<int>(params.max_distance_m / r + 1.0);
  impl_->edt = std::make_unique<DistanceGrid>(impl_->max_dist_cells, impl_->nx, impl_->ny, impl_->nz);
  impl_->edt->update();
  ++revision_;
}

Status OccupancyMap::finishUpdate(bool commit_free) {
  Impl& m = *impl_;
  if (commit_free || ++m.scans_since_commit >= params_.free_space_commit_scans) m.commitFree();
  m.edt->update();
  if (params_.sub_voxel_surfaces)
    m.refreshSurfaces();
  else
    m.touched.clear();
  ++revision_;
  return Status::kOk;
}

Status OccupancyMap::insertScan(const Vec3& origin, const std::vector<Vec3>& pts,
                                const Eigen::AlignedBox3d* clear_box) {
  // Vec3 is three packed doubles, so the vector is a 3 × N column-major matrix already.
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be unpadded");
  const Eigen::Map<const Eigen::Matrix3Xd> m(pts.empty() ? nullptr : pts.front().data(), 3,
                                             static_cast<Eigen::Index>(pts.size()));
  return insertScan(origin, Eigen::Ref<const Eigen::Matrix3Xd>(m), clear_box);
}

Status OccupancyMap::insertScan(const Vec3& origin, const Eigen::Ref<const Eigen::Matrix3Xd>& pts,
                                const Eigen::AlignedBox3d* clear_box) {
  if (!origin.allFinite()) return Status::kInvalidInput;
  Impl& m = *impl_;
  octomap::OcTree& tree = m.tree;
  m.beginScan();
  const std::uint32_t free_stamp = 2 * m.epoch, done_stamp = 2 * m.epoch + 1;
  // The declared-clear box wins over this scan's returns (the LiDAR cannot see the vehicle's
  // own surroundings; a return there is the vehicle itself or noise).
  if (clear_box && !clear_box->isEmpty()) {
    const Vec3 lo = clear_box->min().cwiseMax(min_), hi = clear_box->max().cwiseMin(max_);
    m.forEachVoxelIn(lo, hi, params_.resolution_m, [&](const octomap::OcTreeKey& k) {
      const std::int64_t idx = m.index(k);
      if (idx < 0 || m.cell_stamp[idx] == done_stamp) return;
      m.cell_stamp[idx] = done_stamp;
      m.clear_keys.push_back(k);
    });
  }
  // Every return within range enters its voxel's moments (the surfaces of nearest()), except
  // those in the declared-clear box.
  const double range2 = params_.max_range_m * params_.max_range_m;
  for (Eigen::Index i = 0; params_.sub_voxel_surfaces && i < pts.cols(); ++i) {
    const Vec3 pt = pts.col(i);
    if (!pt.allFinite() || (pt - origin).squaredNorm() > range2) continue;
    if (clear_box && !clear_box->isEmpty() && clear_box->contains(pt)) continue;
    const std::int64_t idx = voxelIndex(pt);
    if (idx < 0 || (!m.region.empty() && !m.region[static_cast<std::size_t>(idx)])) continue;
    m.addHit(idx, pt);
  }
  const octomap::point3d o(static_cast<float>(origin.x()), static_cast<float>(origin.y()),
                           static_cast<float>(origin.z()));
  if (params_.beam_vote)
    m.voteScan(o, origin, pts, params_.max_range_m, done_stamp);
  else
    m.anyHitScan(o, origin, pts, params_.max_range_m, free_stamp, done_stamp);
  // Lazy updates: OctoMap leaves only. The inner nodes (maxima of their children, what OctoMap
  // reads for coarse queries and pruning) are never read here (every query goes to the class
  // array or the distance field), so they are not refreshed: a whole-tree walk per scan.
  const float h = static_cast<float>(params_.hysteresis_log_odds);
  const float lo_min = tree.getClampingThresMinLog(), lo_max = tree.getClampingThresMaxLog();
  const auto update = [&](const octomap::OcTreeKey& k, bool occupied) {
    const std::int64_t idx = m.index(k);
    float& l = m.log_odds[static_cast<std::size_t>(idx)];
    if (occupied ? l >= lo_max : l <= lo_min) return;  // false for NaN (no node yet)
    l = tree.updateNode(k, occupied, true)->getLogOdds();
    m.classify(idx, l, h);
  };
  for (const octomap::OcTreeKey& k : m.free_keys) update(k, false);
  for (const octomap::OcTreeKey& k : m.occupied_keys) update(k, true);
  for (const octomap::OcTreeKey& k : m.clear_keys) {
    const std::int64_t idx = m.index(k);
    float& l = m.log_odds[static_cast<std::size_t>(idx)];
    if (l == lo_min) continue;
    l = tree.setNodeValue(k, lo_min, true)->getLogOdds();
    m.classify(idx, l, h);
  }
  return finishUpdate(false);
}

void OccupancyMap::setRegion(const std::function<bool(const Vec3&)>& inside) {
  Impl& m = *impl_;
  if (!inside) {
    m.region.clear();
    return;
  }
  m.region.assign(m.cell_stamp.size(), 0);
  const double r = params_.resolution_m;
  for (int l = 0; l < m.nz; ++l)
    for (int j = 0; j < m.ny; ++j)
      for (int i = 0; i < m.nx; ++i) {
        const Vec3 c = min_ + r * Vec3(i + 0.5, j + 0.5, l + 0.5);
        m.region[i + static_cast<std::size_t>(m.nx) * (j + static_cast<std::size_t>(m.ny) * l)] = inside(c) ? 1 : 0;
      }
}

void OccupancyMap::setBox(const Vec3& lo, const Vec3& hi, Occupancy state) {
  Impl& m = *impl_;
  const bool occ = state == Occupancy::kOccupied;
  m.forEachVoxelIn(lo, hi, params_.resolution_m, [&](const octomap::OcTreeKey& k) {
    const std::int64_t idx = m.boundsIndex(k);
    if (idx < 0) return;
    if (state == Occupancy::kUnknown) {
      m.tree.deleteNode(k);
      m.log_odds[static_cast<std::size_t>(idx)] = std::numeric_limits<float>::quiet_NaN();
      m.setClass(idx, kClassUnknown);
    } else {
      // Saturated log-odds: later scans do not flip a declared box easily.
      m.log_odds[static_cast<std::size_t>(idx)] =
          m.tree.setNodeValue(k, occ ? m.tree.getClampingThresMaxLog() : m.tree.getClampingThresMinLog(), true)
              ->getLogOdds();
      m.setClass(idx, occ ? kClassOccupied : kClassFree);
    }
  });
  finishUpdate(true);  // a declaration holds at once
}

std::size_t OccupancyMap::numLeafNodes() const { return impl_->tree.getNumLeafNodes(); }

std::vector<Vec3> OccupancyMap::occupiedCenters() const {
  const Impl& m = *impl_;
  std::vector<Vec3> out;
  for (std::size_t i = 0; i < m.cls.size(); ++i)
    if (m.cls[i] == kClassOccupied) out.push_back(voxelCenter(static_cast<std::int64_t>(i)));
  return out;
}

Vec3 OccupancyMap::voxelCenter(std::int64_t idx) const {
  const Impl& m = *impl_;
  return min_ + params_.resolution_m * Vec3(m.ix(idx) + 0.5, m.iy(idx) + 0.5, m.iz(idx) + 0.5);
}

std::int64_t OccupancyMap::voxelIndex(const Vec3& p) const noexcept {
  if (!inBounds(p)) return -1;
  const double r = params_.resolution_m;
  const Impl& m = *impl_;
  const int i = std::min(m.nx - 1, static_cast<int>((p.x() - min_.x()) / r));
  const int j = std::min(m.ny - 1, static_cast<int>((p.y() - min_.y()) / r));
  const int l = std::min(m.nz - 1, static_cast<int>((p.z() - min_.z()) / r));
  return i + static_cast<std::int64_t>(m.nx) * (j + static_cast<std::int64_t>(m.ny) * l);
}

bool OccupancyMap::nearest(const Vec3& p, ObstacleQuery* q) const noexcept {
  if (!inBounds(p)) {
    q->distance_m = 0.0;
    q->nearest_W = p;
    q->normal_W.setZero();
    q->has_obstacle = true;
    return false;
  }
  const Impl& m = *impl_;
  const std::int64_t idx = voxelIndex(p);
  const double half = 0.5 * params_.resolution_m;
  const int x = m.ix(idx), y = m.iy(idx), z = m.iz(idx);
  const float d = m.edt->getDistance(x, y, z);
  const INTPOINT3D o = m.edt->getClosestObstacle(x, y, z);
  if (d >= static_cast<float>(m.max_dist_cells) || o.x == DynamicEDT3D::invalidObstData) {
    q->distance_m = params_.max_distance_m;
    q->nearest_W = p;
    q->normal_W.setZero();
    q->has_obstacle = false;
    return true;
  }
  const std::int64_t oidx = o.x + static_cast<std::int64_t>(m.nx) * (o.y + static_cast<std::int64_t>(m.ny) * o.z);
  const Vec3 s = voxelCenter(oidx);
  q->nearest_W = s;
  q->has_obstacle = true;
  const Vec3 diff = p - s;
  const double r = diff.norm();
  if (d <= 0.0f || r < half) {  // inside an obstacle (or unknown) voxel
    q->distance_m = -half;
    q->normal_W.setZero();
    return true;
  }
  double dist = r - half;
  q->normal_W = diff / r;
  // The surfaces are evaluated at the centre of p's cell and carried to p along the plane's
  // normal, so that A* (cell centres), the certifier (any point) and MINCO's J_c stencil (cell
  // centres) read one function, continuous within a cell as the field is (the acceptance
  // rules, evaluated at p itself, would switch between the surface and the face inside a
  // cell, and the certifier found the dips A* and J_c never saw).
  if (params_.sub_voxel_surfaces) {
    const Vec3 cc = voxelCenter(idx);
    const double face_c = (cc - s).norm() - half;
    Vec3 normal;
    const double raised = face_c > 0.0 ? m.surfaceDistance(cc, oidx, face_c, &normal) : face_c;
    if (raised > face_c) {
      // The field's nearest voxel is nearest by centre only: another obstacle voxel a little
      // farther by centre may hold a surface nearer than the raised distance (the other face
      // at a box's edge, a box beside a wall, an unknown voxel behind a wall voxel the map
      // holds free). The nearest obstacles of the 26 neighbouring cells and of the cells one
      // and two voxels along the normal (away from the plane, toward whatever else is near:
      // the plane's own voxels fall behind there) bound it too, each by its own surface or
      // face, unless it lies on the plane (a voxel of the same surface, or noise just in front).
      const std::int32_t fs = m.surface_slot[static_cast<std::size_t>(oidx)];
      const Impl::Surface& f = m.surfaces[static_cast<std::size_t>(fs)];
      const double on_plane = 0.5 * params_.resolution_m * f.normal.cwiseAbs().sum() + half;
      double best = raised;
      // The obstacles that bound the raise (not on the plane), kept to bound p itself below.
      std::int64_t foreign[29];
      int n_foreign = 0;
      const auto bound = [&](int u, int v, int w) {
        if (u < 0 || v < 0 || w < 0 || u >= m.nx || v >= m.ny || w >= m.nz) return;
        const INTPOINT3D o2 = m.edt->getClosestObstacle(u, v, w);
        if (o2.x == DynamicEDT3D::invalidObstData || (o2.x == o.x && o2.y == o.y && o2.z == o.z)) return;
        const std::int64_t i2 = o2.x + static_cast<std::int64_t>(m.nx) * (o2.y + static_cast<std::int64_t>(m.ny) * o2.z);
        const Vec3 c2 = voxelCenter(i2);
        if ((c2 - f.point).dot(f.normal) <= on_plane) return;
        for (int k = 0; k < n_foreign; ++k)
          if (foreign[k] == i2) return;
        foreign[n_foreign++] = i2;
        const double face2 = (cc - c2).norm() - half;
        Vec3 n2;
        best = std::min(best, std::max(face2, m.surfaceDistance(cc, i2, face2, &n2)));
      };
      for (int l = -1; l <= 1; ++l)
        for (int j = -1; j <= 1; ++j)
          for (int i = -1; i <= 1; ++i)
            if (i != 0 || j != 0 || l != 0) bound(x + i, y + j, z + l);
      for (const double k : {1.0, 2.0}) {
        const Vec3 a = cc + k * params_.resolution_m * f.normal;
        if (!inBounds(a)) continue;
        const std::int64_t ia = voxelIndex(a);
        bound(m.ix(ia), m.iy(ia), m.iz(ia));
      }
      if (best > face_c) {
        // At p: the centre's distance carried along the plane's normal (exact for the plane;
        // the field's own distance would follow the nearest voxel's centre, which need not lie
        // straight across), within the field's distance and a voxel beyond it, and bounded by
        // each of those obstacles, which p may lie nearer than the centre does.
        double d_p = std::min(best + (p - cc).dot(normal), dist + params_.resolution_m);
        for (int k = 0; k < n_foreign; ++k) {
          const Vec3 c2 = voxelCenter(foreign[k]);
          const double face2 = (p - c2).norm() - half;
          Vec3 n2;
          d_p = std::min(d_p, std::max(face2, m.surfaceDistance(p, foreign[k], face2, &n2)));
        }
        if (d_p > dist) {
          dist = d_p;
          q->normal_W = normal;
          q->nearest_W = p - dist * normal;
        }
      }
    }
  }
  q->distance_m = std::min(dist, params_.max_distance_m);
  return true;
}

double OccupancyMap::distance(const Vec3& p) const noexcept {
  ObstacleQuery q;
  nearest(p, &q);
  return q.distance_m;
}

Occupancy OccupancyMap::occupancy(const Vec3& p) const noexcept {
  const std::int64_t idx = voxelIndex(p);
  if (idx < 0) return Occupancy::kOccupied;
  const std::size_t i = static_cast<std::size_t>(idx);
  switch (impl_->cls[i]) {
    case kClassFree: return impl_->edt_state[i] == kEdtFree ? Occupancy::kFree : Occupancy::kUnknown;
    case kClassOccupied: return Occupancy::kOccupied;
    default: return Occupancy::kUnknown;
  }
}

void OccupancyMap::setFreeWhere(const Vec3& lo, const Vec3& hi, const std::function<bool(const Vec3&)>& inside) {
  Impl& m = *impl_;
  const float free_log_odds = m.tree.getClampingThresMinLog();
  m.forEachVoxelIn(lo, hi, params_.resolution_m, [&](const octomap::OcTreeKey& k) {
    const std::int64_t idx = m.boundsIndex(k);
    if (idx < 0 || !inside(voxelCenter(idx))) return;
    m.log_odds[static_cast<std::size_t>(idx)] = m.tree.setNodeValue(k, free_log_odds, true)->getLogOdds();
    m.setClass(idx, kClassFree);
  });
  finishUpdate(true);
}

}  // namespace dapcf
