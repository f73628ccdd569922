// Planner benchmark in the three paper tunnels with the flight's map (0.05 m voxels,
// 2 m carving range, 0.6 m distance field, mapping only the mission's geofence): map update per LiDAR scan (OctoMap ray casting + incremental dynamicEDT3D), A* front end, MINCO back end with the
// collision term, and a full replan (front end + back end + certificate). Targets: back end
// <= 2 ms for ~10 pieces, replan <= 20 ms, map update <= 10 ms per scan.
#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "dapcf/planning/astar.hpp"
#include "dapcf/planning/disturbance_aware_planner.hpp"
#include "dapcf/planning/minco.hpp"
#include "dapcf/planning/occupancy_map.hpp"
#include "dapcf/runtime/flight_system.hpp"
#include "dapcf/runtime/geofence.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/world.hpp"

namespace {
using namespace dapcf;

TunnelSpec paperTunnel(int kind) {
  TunnelSpec s;
  s.width_m = 0.6;
  s.height_m = 0.6;
  if (kind == 1) {
    s.name = "sloped";
    s.profile = {ProfilePoint{0.0, 0.6, 0.6}, ProfilePoint{1.8, 0.6, 1.2}, ProfilePoint{3.6, 0.6, 0.6}};
  } else if (kind == 2) {
    s.name = "curved";
    TunnelPiece arc;
    arc.kind = PieceKind::kArc;
    arc.radius_m = 2.0;
    arc.angle_deg = 103.13;
    s.pieces = {arc};
  } else {
    s.name = "straight";
  }
  return s;
}

struct Scene {
  std::shared_ptr<World> world;
  std::vector<Vec3> origins;
  std::vector<std::vector<Vec3>> scans;
  OccupancyMapParams map_params;
  std::unique_ptr<TunnelGeofence> fence;
  std::unique_ptr<OccupancyMap> map;
  // A map as the flight's: its params, restricted to the mission's geofence.
  std::unique_ptr<OccupancyMap> newMap() const {
    auto m = std::make_unique<OccupancyMap>(map_params);
    const TunnelGeofence* f = fence.get();
    m->setRegion([f](const Vec3& q) { return f->inside(q); });
    return m;
  }
  Vec3 start, goal;
};

Vec3 along(const World& w, double s) {
  const double L = w.tunnelLength();
  if (s < 0) return w.entryPoint() + s * w.centerlineTangent(0.0);
  if (s > L) return w.exitPoint() + (s - L) * w.centerlineTangent(L);
  return w.centerlinePoint(s);
}

Scene& scene(int kind) {
  static std::map<int, std::unique_ptr<Scene>> cache;
  auto& sc = cache[kind];
  if (sc) return *sc;
  sc = std::make_unique<Scene>();
  sc->world = std::make_shared<World>(paperTunnel(kind));
  LidarParams lp;
  // The flight's LiDAR: 1 cm range noise, non-repetitive pattern, no-return beams at max range.
  Lidar lidar(sc->world, lp);
  LidarScan scan;
  lidar.reset(1, &scan);
  const double L = sc->world->tunnelLength();
  for (double s = -0.4; s <= L + 0.4 + 1e-9; s += 0.1) {
    const Vec3 p = along(*sc->world, s);
    lidar.scanNow(0.0, VehicleState::hover(p, 2.575), &scan);
    std::vector<Vec3> pts(scan.count);
    for (int i = 0; i < scan.count; ++i) pts[i] = p + scan.points_B.col(i);
    sc->origins.push_back(p + lp.mount_position_B);
    sc->scans.push_back(std::move(pts));
  }
  // The flight's map: its resolution, carving range and distance-field cap, over the world's
  // box plus the flight's margin.
  const FlightParams flight;
  const Aabb box = sc->world->bounds();
  sc->map_params = flight.map;
  sc->map_params.bounds_min_W = box.min_m - Vec3::Constant(flight.map_margin_m);
  sc->map_params.bounds_max_W = box.max_m + Vec3::Constant(flight.map_margin_m);
  sc->fence = std::make_unique<TunnelGeofence>(sc->world->sharedCorridor(), flight.geofence);
  sc->map = sc->newMap();
  for (std::size_t i = 0; i < sc->scans.size(); ++i) sc->map->insertScan(sc->origins[i], sc->scans[i]);
  // Start and goal 0.3 m inside the ends: the simulated LiDAR reports no point for beams
  // without a return, so the sky outside the tunnel ends stays unknown (an obstacle).
  sc->start = along(*sc->world, 0.3);
  sc->goal = along(*sc->world, L - 0.3);
  return *sc;
}

void BM_MapUpdatePerScan(benchmark::State& state) {
  Scene& sc = scene(static_cast<int>(state.range(0)));
  auto map = sc.newMap();
  std::size_t i = 0;
  for (auto _ : state) {
    if (i == sc.scans.size()) {
      state.PauseTiming();
      map = sc.newMap();
      i = 0;
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(map->insertScan(sc.origins[i], sc.scans[i]));
    ++i;
  }
  state.counters["points"] = static_cast<double>(sc.scans[0].size());
}

void BM_FrontEndAStar(benchmark::State& state) {
  Scene& sc = scene(static_cast<int>(state.range(0)));
  AStarFrontEnd astar;
  FrontEndResult r;
  for (auto _ : state) benchmark::DoNotOptimize(astar.search(*sc.map, sc.start, sc.goal, &r));
  state.counters["expansions"] = r.expansions;
  state.counters["waypoints"] = static_cast<double>(r.waypoints.size());
}

// range(1): maximum segment length of the pruned path in cm (60: default, 32: ~10 pieces).
void BM_BackEndMinco(benchmark::State& state) {
  Scene& sc = scene(static_cast<int>(state.range(0)));
  AStarParams ap;
  ap.max_segment_length_m = 0.01 * static_cast<double>(state.range(1));
  AStarFrontEnd astar(ap);
  FrontEndResult r;
  if (astar.search(*sc.map, sc.start, sc.goal, &r) != Status::kOk) {
    state.SkipWithError("front end failed");
    return;
  }
  const int m = static_cast<int>(r.waypoints.size()) - 1;
  Eigen::Matrix3Xd W(3, m - 1);
  Eigen::VectorXd T0(m);
  const double v = 0.6;
  for (int i = 0; i < m; ++i) {
    if (i < m - 1) W.col(i) = r.waypoints[i + 1];
    T0(i) = std::max(0.08, (r.waypoints[i + 1] - r.waypoints[i]).norm() / (0.8 * v));
  }
  T0(0) += v / 2.0;
  T0(m - 1) += v / 2.0;
  BoundaryState head, tail;
  head.p_W = r.waypoints.front();
  tail.p_W = r.waypoints.back();
  MincoOptimizer opt;
  PolynomialTrajectory traj;
  MincoInfo info;
  for (auto _ : state)
    benchmark::DoNotOptimize(
        opt.optimize(head, tail, W, T0, sc.map.get(), SpeedLimitProfile::constant(v), 0.0, 0.0, &traj, &info));
  state.counters["pieces"] = m;
  state.counters["iterations"] = info.iterations;
  state.counters["evaluations"] = info.evaluations;
}

void BM_ReplanFull(benchmark::State& state) {
  Scene& sc = scene(static_cast<int>(state.range(0)));
  DisturbanceAwarePlanner planner;
  PlannerOutput out;
  BoundaryState start;
  start.p_W = sc.start;
  for (auto _ : state) benchmark::DoNotOptimize(planner.plan(0.0, start, sc.goal, 0.6, *sc.map, &out));
  state.counters["pieces"] = out.pieces;
  state.counters["certified"] = out.certificate.certified ? 1 : 0;
}

}  // namespace

// Argument: 0 straight, 1 sloped, 2 curved.
BENCHMARK(BM_MapUpdatePerScan)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FrontEndAStar)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BackEndMinco)->ArgsProduct({{0, 1, 2}, {60, 32}})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReplanFull)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
