// Perception models: the LIO's degeneracy threshold ε swept on Mid-360 frames along the paper's
// straight tunnel (docs/perception.md), and the cost of the LIO model per frame.
//   build/dev/perception_bench --benchmark_filter=Degeneracy
// Frames: the vehicle at rest on the centre line 0.3 m above the floor, every 0.1 m from 0.5 m
// before the entry to 0.5 m past the exit (47 frames, full 200 000 points/s). Counters per ε:
// the share of frames with ≥ 1 and with ≥ 2 degenerate directions, over all frames and over
// those inside the tube, and the count at mid-tunnel.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/lio_odometry.hpp"
#include "dapcf/sim/world.hpp"

using namespace dapcf;

namespace {

struct SweepFrame {
  double x = 0.0;
  Eigen::Matrix3Xd normals;
  Eigen::VectorXd sigma;
  int count = 0;
};

const std::vector<SweepFrame>& straightTunnelFrames() {
  static const std::vector<SweepFrame> frames = [] {
    TunnelSpec t;
    t.pieces[0].length_m = 3.6;  // configs/tunnels/straight.yaml: 3.6 × 0.6 × 0.6 m
    auto w = std::make_shared<World>(t);
    LidarParams p;
    p.model = LidarModel::kMid360;
    Lidar lidar(w, p);
    LidarScan scan;
    lidar.reset(11, &scan);
    std::vector<SweepFrame> out;
    for (int k = 0; k <= 46; ++k) {
      const double x = -0.5 + 0.1 * k;
      lidar.scanNow(0.1 * k, VehicleState::hover(Vec3(x, 0.0, 0.3), 2.5), &scan);
      out.push_back({x, lidar.lastNormalsW(), lidar.lastRangeSigma(), scan.count});
    }
    return out;
  }();
  return frames;
}

void BM_LioDegeneracySweep(benchmark::State& st) {
  const auto& frames = straightTunnelFrames();
  LioOdometryParams p;
  p.degeneracy_ratio = st.range(0) * 1e-4;
  int one = 0, two = 0, inside = 0, inside_one = 0, mid = -1;
  for (auto _ : st) {
    LioOdometry lio(p);
    lio.reset(1);
    one = two = inside = inside_one = 0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const SweepFrame& f = frames[k];
      lio.addFrame(0.1 * k, f.normals, f.sigma, f.count, VehicleState::hover(Vec3(f.x, 0.0, 0.3), 2.5));
      const int d = lio.lastFrame().degenerate_directions;
      one += d >= 1;
      two += d >= 2;
      const bool in = f.x > 0.0 && f.x < 3.6;
      inside += in;
      inside_one += in && d >= 1;
      if (std::abs(f.x - 1.8) < 1e-9) mid = d;
    }
  }
  const double n = static_cast<double>(frames.size());
  st.counters["epsilon"] = p.degeneracy_ratio;
  st.counters["frames"] = n;
  st.counters["degenerate_fraction"] = one / n;
  st.counters["two_degenerate_fraction"] = two / n;
  st.counters["inside_degenerate_fraction"] = inside ? static_cast<double>(inside_one) / inside : 0.0;
  st.counters["mid_tunnel_degenerate_dirs"] = mid;
}
BENCHMARK(BM_LioDegeneracySweep)->Arg(1)->Arg(10)->Arg(100)->Arg(300)->Arg(1000)->Arg(3000)->Iterations(1)->Unit(benchmark::kMillisecond);

// The LIO model's own cost for one full-rate Mid-360 frame (information, eigen-decomposition,
// error draws), next to the frame's ray casts in world_bench BM_Mid360Frame.
void BM_LioFrame(benchmark::State& st) {
  const SweepFrame& f = straightTunnelFrames()[23];
  LioOdometry lio(LioOdometryParams{});
  lio.reset(2);
  double t = 0.0;
  OdometrySample o;
  for (auto _ : st) {
    lio.addFrame(t, f.normals, f.sigma, f.count, VehicleState::hover(Vec3(f.x, 0.0, 0.3), 2.5));
    lio.poll(t + 1.0, &o);
    t += 0.1;
  }
  st.counters["points"] = f.count;
}
BENCHMARK(BM_LioFrame)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
