// World and aerodynamics costs: the full aerodynamic step for four rotors (geometry queries +
// model; target ≤ 2 µs), signed distance and ray casts in the paper tunnels, a LiDAR scan.
#include <benchmark/benchmark.h>

#include <memory>
#include <random>

#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/world.hpp"
#include "paper_tunnels.hpp"

using namespace dapcf;

namespace {

std::shared_ptr<World> makeWorld(int which) {
  if (which == 3) {
    RoomSpec r;
    r.has_ceiling = true;
    r.ceiling_z_m = 1.2;
    r.walls.push_back(WallSpec{});
    return std::make_shared<World>(r);
  }
  return bench::paperTunnel(which);
}

const char* kNames[] = {"straight", "sloped", "curved", "wall-room"};

Vec3 inside(const World& w, int which, double f) {
  if (which == 3) return Vec3(0.0, 0.3, 0.2 + 0.8 * f);
  return w.centerlinePoint(0.1 + f * (w.tunnelLength() - 0.2)) + Vec3(0.0, 0.05, -0.1);
}

void BM_AeroStep(benchmark::State& st) {
  const int which = static_cast<int>(st.range(0));
  auto w = makeWorld(which);
  VehicleParams vp;
  AerodynamicEffect fx(w, vp, AeroParams{});
  fx.reset(1);
  VehicleState s = VehicleState::hover(inside(*w, which, 0.4), vp.hoverThrustPerRotorN());
  s.v_W = Vec3(0.5, 0.0, 0.0);
  double t = 0.0;
  for (auto _ : st) {
    EffectOutput o = fx.evaluate(t, s, 1e-3);
    benchmark::DoNotOptimize(o);
    t += 1e-3;
  }
  st.SetLabel(kNames[which]);
}
BENCHMARK(BM_AeroStep)->DenseRange(0, 3);

void BM_SignedDistance(benchmark::State& st) {
  const int which = static_cast<int>(st.range(0));
  auto w = makeWorld(which);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3> pts;
  for (int i = 0; i < 1024; ++i) pts.push_back(inside(*w, which, u(rng)) + Vec3(0, 0.2 * u(rng) - 0.1, 0.2 * u(rng)));
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(w->signedDistance(pts[k++ & 1023]));
  }
  st.SetLabel(kNames[which]);
}
BENCHMARK(BM_SignedDistance)->DenseRange(0, 3);

void BM_Raycast(benchmark::State& st) {
  const int which = static_cast<int>(st.range(0));
  auto w = makeWorld(which);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<std::pair<Vec3, Vec3>> rays;
  for (int i = 0; i < 1024; ++i) rays.emplace_back(inside(*w, which, u(rng)), Vec3(n(rng), n(rng), n(rng)));
  std::size_t k = 0;
  for (auto _ : st) {
    const auto& r = rays[k++ & 1023];
    benchmark::DoNotOptimize(w->raycast(r.first, r.second, 20.0));
  }
  st.SetLabel(kNames[which]);
}
BENCHMARK(BM_Raycast)->DenseRange(0, 3);

void BM_LidarScan(benchmark::State& st) {
  auto w = makeWorld(static_cast<int>(st.range(0)));
  Lidar lidar(w, LidarParams{});
  LidarScan scan;
  lidar.reset(4, &scan);
  const VehicleState s = VehicleState::hover(inside(*w, static_cast<int>(st.range(0)), 0.5), 2.5);
  for (auto _ : st) {
    lidar.scanNow(0.0, s, &scan);
    benchmark::DoNotOptimize(scan.count);
  }
  st.SetLabel(std::string(kNames[st.range(0)]) + ", " + std::to_string(lidar.beamCount()) + " beams");
}
BENCHMARK(BM_LidarScan)->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond);

// One Livox Mid-360 frame (20 000 points at the real 200 000 points/s, 10 Hz; arg 1: the
// decimation) swept from a moving vehicle's state history, as the simulated vehicle takes it.
void BM_Mid360Frame(benchmark::State& st) {
  const int which = static_cast<int>(st.range(0));
  auto w = makeWorld(which);
  LidarParams p;
  p.model = LidarModel::kMid360;
  p.mid360.decimation = static_cast<int>(st.range(1));
  Lidar lidar(w, p);
  LidarScan scan;
  lidar.reset(4, &scan);
  StateHistory h(104);
  VehicleState s = VehicleState::hover(inside(*w, which, 0.5), 2.5);
  s.v_W = Vec3(1.0, 0.0, 0.0);
  for (int k = 0; k <= 100; ++k) {
    VehicleState sk = s;
    sk.p_W += s.v_W * (k * 1e-3 - 0.1);
    h.push(k * 1e-3, sk);
  }
  for (auto _ : st) {
    lidar.scanSweep(0.1, h, &scan);
    benchmark::DoNotOptimize(scan.count);
  }
  st.counters["points"] = lidar.beamCount();
  st.counters["ns_per_point"] = benchmark::Counter(static_cast<double>(lidar.beamCount()),
                                                   benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  st.SetLabel(std::string(kNames[which]) + ", decimation " + std::to_string(p.mid360.decimation));
}
BENCHMARK(BM_Mid360Frame)->Args({0, 1})->Args({2, 1})->Args({3, 1})->Args({0, 10})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
