#include "dapcf/planning/astar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"

namespace dapcf {

void AStarParams::validate() const {
  requireNonNegative("required_clearance_m", required_clearance_m);
  if (!(max_detour_m >= 0.0)) throw ConfigError("max_detour_m", "must be >= 0 (inf: no bound)");
  requirePositive("preferred_clearance_m", preferred_clearance_m);
  requireNonNegative("clearance_weight", clearance_weight);
  if (max_expansions < 1) throw ConfigError("max_expansions", "must be >= 1");
  requireNonNegative("prune_tolerance_m", prune_tolerance_m);
  requirePositive("max_segment_length_m", max_segment_length_m);
}

AStarFrontEnd::AStarFrontEnd(const AStarParams& params) { reset(params); }

void AStarFrontEnd::reset(const AStarParams& params) {
  params.validate();
  params_ = params;
  map_revision_ = ~0ull;  // the clearance cache depends on nothing in params, but start clean
  map_id_ = nullptr;
}

void AStarFrontEnd::prepareGrid(const ObstacleMap& map) {
  const Vec3 lo = map.boundsMin(), hi = map.boundsMax();
  const double res = map.resolution();
  int n[3];
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, static_cast<int>(std::floor((hi(a) - lo(a)) / res + 1e-6)));
  const bool resized = n[0] != n_[0] || n[1] != n_[1] || n[2] != n_[2] || res != res_ || lo != origin_;
  if (resized) {
    origin_ = lo;
    res_ = res;
    for (int a = 0; a < 3; ++a) n_[a] = n[a];
    const std::size_t total = static_cast<std::size_t>(n_[0]) * n_[1] * n_[2];
    g_.assign(total, 0.0f);
    parent_.assign(total, -1);
    seen_.assign(total, 0);
    closed_.assign(total, 0);
    clear_.assign(total, std::numeric_limits<float>::quiet_NaN());
    heap_.reserve(total);
    generation_ = 0;
  } else if (map.revision() != map_revision_ || &map != map_id_) {
    std::fill(clear_.begin(), clear_.end(), std::numeric_limits<float>::quiet_NaN());
  }
  map_revision_ = map.revision();
  map_id_ = &map;
  if (++generation_ == 0) {  // wrapped: stamps from 2^32 searches ago would alias
    std::fill(seen_.begin(), seen_.end(), 0u);
    generation_ = 1;
  }
}

Vec3 AStarFrontEnd::centre(std::int32_t idx) const {
  const int i = idx % n_[0], j = (idx / n_[0]) % n_[1], k = idx / (n_[0] * n_[1]);
  return origin_ + res_ * (Vec3(i, j, k) + Vec3::Constant(0.5));
}

float AStarFrontEnd::clearance(const ObstacleMap& map, std::int32_t idx) {
  float& c = clear_[idx];
  if (std::isnan(c)) {
    // The distance field counts unknown and occupied space as obstacles (ObstacleMap), so a
    // positive distance means a free cell: no separate occupancy lookup (an octree descent).
    const double d = map.distance(centre(idx));
    c = d > 0.0 ? static_cast<float>(d) : -1.0f;
  }
  return c;
}

int AStarFrontEnd::expand(const ObstacleMap& map, std::int32_t s_idx, std::int32_t g_idx, const Vec3& goal_W,
                          double max_detour_m) {
  const float req = static_cast<float>(params_.required_clearance_m);
  const double dp = params_.preferred_clearance_m, wc = params_.clearance_weight;
  heap_.clear();
  g_[s_idx] = 0.0f;
  parent_[s_idx] = -1;
  seen_[s_idx] = generation_;
  closed_[s_idx] = 0;
  heap_.push_back({static_cast<float>((centre(s_idx) - goal_W).norm()), s_idx});
  best_ = s_idx;
  reached_ = false;
  double best_h = (centre(s_idx) - goal_W).norm();
  const double h_limit = best_h + max_detour_m;
  int expansions = 0;
  const int stride[3] = {1, n_[0], n_[0] * n_[1]};
  while (!heap_.empty() && expansions < params_.max_expansions) {
    std::pop_heap(heap_.begin(), heap_.end());
    const HeapItem it = heap_.back();
    heap_.pop_back();
    const std::int32_t u = it.idx;
    if (closed_[u]) continue;
    closed_[u] = 1;
    ++expansions;
    const Vec3 pu = centre(u);
    const double h = (pu - goal_W).norm();
    if (h < best_h) {
      best_h = h;
      best_ = u;
    }
    if (u == g_idx) {
      reached_ = true;
      break;
    }
    const int ui = u % n_[0], uj = (u / n_[0]) % n_[1], uk = u / (n_[0] * n_[1]);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          const int vi = ui + dx, vj = uj + dy, vk = uk + dz;
          if (vi < 0 || vj < 0 || vk < 0 || vi >= n_[0] || vj >= n_[1] || vk >= n_[2]) continue;
          const std::int32_t v = u + dx * stride[0] + dy * stride[1] + dz * stride[2];
          const bool fresh = seen_[v] != generation_;
          if (!fresh && closed_[v]) continue;
          const double hv = (centre(v) - goal_W).norm();
          if (hv > h_limit) continue;
          const float d = clearance(map, v);
          if (d < req) continue;
          const double len = res_ * std::sqrt(static_cast<double>(dx * dx + dy * dy + dz * dz));
          const double cost = len * (1.0 + wc * (1.0 - std::min(static_cast<double>(d), dp) / dp));
          const float ng = static_cast<float>(g_[u] + cost);
          if (fresh || ng < g_[v]) {
            if (fresh) closed_[v] = 0;
            seen_[v] = generation_;
            g_[v] = ng;
            parent_[v] = u;
            heap_.push_back({ng + static_cast<float>(hv), v});
            std::push_heap(heap_.begin(), heap_.end());
          }
        }
  }
  return expansions;
}

Status AStarFrontEnd::search(const ObstacleMap& map, const Vec3& start_W, const Vec3& goal_W, FrontEndResult* out) {
  out->waypoints.clear();
  out->reached_goal = false;
  out->path_length_m = 0.0;
  out->expansions = 0;
  raw_.clear();
  if (!start_W.allFinite() || !goal_W.allFinite()) return Status::kInvalidInput;
  if (!map.inBounds(start_W)) return Status::kInvalidInput;
  prepareGrid(map);
  auto cellOf = [&](const Vec3& p, std::int32_t* idx) {
    int c[3];
    for (int a = 0; a < 3; ++a) {
      const double f = (p(a) - origin_(a)) / res_;
      if (!(f >= 0.0)) return false;
      c[a] = static_cast<int>(std::floor(f));
      if (c[a] >= n_[a]) return false;
    }
    *idx = (c[2] * n_[1] + c[1]) * n_[0] + c[0];
    return true;
  };
  std::int32_t s_idx, g_idx = -1;
  if (!cellOf(start_W, &s_idx)) return Status::kInvalidInput;
  const bool goal_in = cellOf(goal_W, &g_idx);
  // The vehicle is where it is: the start cell is allowed below the required clearance
  // (the back end pushes away from the wall), but not inside an obstacle.
  if (clearance(map, s_idx) < 0.0f) return Status::kInfeasible;

  int expansions = expand(map, s_idx, goal_in ? g_idx : -1, goal_W, params_.max_detour_m);
  // Not reached inside the detour bound although the goal cell is traversable (the way there
  // first leads away from it), or no progress at all: search again without the bound. A goal
  // in unknown or occupied space cannot be reached; then the bounded answer stands.
  const bool goal_traversable = goal_in && clearance(map, g_idx) >= static_cast<float>(params_.required_clearance_m);
  if (!reached_ && (goal_traversable || best_ == s_idx) && std::isfinite(params_.max_detour_m)) {
    prepareGrid(map);
    expansions += expand(map, s_idx, goal_in ? g_idx : -1, goal_W, std::numeric_limits<double>::infinity());
  }
  const bool reached = reached_;
  const std::int32_t best = best_;
  out->expansions = expansions;
  const std::int32_t end = reached ? g_idx : best;
  if (end == s_idx && !reached) {
    // Nothing better than the start is reachable.
    out->waypoints = {start_W};
    return Status::kInfeasible;
  }
  cells_.clear();
  for (std::int32_t c = end; c >= 0; c = parent_[c]) cells_.push_back(c);
  std::reverse(cells_.begin(), cells_.end());
  raw_.resize(cells_.size());
  raw_clear_.resize(cells_.size());
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    raw_[i] = centre(cells_[i]);
    raw_clear_[i] = clearance(map, cells_[i]);
  }
  const Vec3 end_p = reached ? goal_W : raw_.back();
  raw_.front() = start_W;
  raw_.back() = end_p;
  raw_clear_.front() = map.distance(start_W);
  raw_clear_.back() = map.distance(end_p);
  out->reached_goal = reached;
  prune(map, start_W, end_p, out);
  return Status::kOk;
}

void AStarFrontEnd::prune(const ObstacleMap& map, const Vec3& start, const Vec3& end, FrontEndResult* out) {
  const int n = static_cast<int>(raw_.size());
  out->waypoints.push_back(start);
  const double step = 0.5 * res_;
  int a = 0;
  while (a < n - 1) {
    int best = a + 1;
    double min_raw = std::min(raw_clear_[a], raw_clear_[a + 1]);
    for (int j = a + 2; j < n; ++j) {
      min_raw = std::min(min_raw, raw_clear_[j]);
      if ((raw_[j] - raw_[a]).norm() > params_.max_segment_length_m) break;
      const double need = std::max(std::min(params_.required_clearance_m, min_raw), min_raw - params_.prune_tolerance_m);
      if (segmentClearance(map, raw_[a], raw_[j], step) < need) break;
      best = j;
    }
    a = best;
    out->waypoints.push_back(a == n - 1 ? end : raw_[a]);
  }
  out->path_length_m = 0.0;
  for (std::size_t i = 1; i < out->waypoints.size(); ++i)
    out->path_length_m += (out->waypoints[i] - out->waypoints[i - 1]).norm();
}

}  // namespace dapcf
