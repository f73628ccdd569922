// Perception models: the LIO's degeneracy threshold ε swept on Mid-360 frames along the paper's
// straight tunnel (docs/perception.md), and the cost of the LIO model per frame.
//   build/dev/perception_bench --benchmark_filter=Degeneracy
// Frames: the vehicle at rest on the centre line 0.3 m above the floor, every 0.1 m from 0.5 m
// before the entry to 0.5 m past the exit, in each paper tunnel (full 200 000 points/s).
// Counters per ε and tunnel: the share of frames with ≥ 1 and with ≥ 2 degenerate directions,
// the share inside the tube with ≥ 1, and the mean λ_min/λ_max and λ_min (1/m²) inside.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "dapcf/core/quaternion.hpp"

#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/lio_odometry.hpp"
#include "dapcf/sim/world.hpp"
#include "paper_tunnels.hpp"

using namespace dapcf;

namespace {

struct SweepFrame {
  double s = 0.0;  // along the centre line (negative: before the entry)
  VehicleState pose;
  Eigen::Matrix3Xd normals;
  Eigen::VectorXd sigma;
  int count = 0;
};

using dapcf::bench::paperTunnel;

// Frames every 0.1 m along the centre line, 0.3 m above the floor, heading along the tangent,
// from 0.5 m before the entry to 0.5 m past the exit (full-rate Mid-360, vehicle at rest).
const std::vector<SweepFrame>& tunnelFrames(int which) {
  static std::vector<SweepFrame> cache[3];
  std::vector<SweepFrame>& out = cache[which];
  if (!out.empty()) return out;
  auto w = paperTunnel(which);
  LidarParams p;
  p.model = LidarModel::kMid360;
  Lidar lidar(w, p);
  LidarScan scan;
  lidar.reset(11, &scan);
  const double L = w->tunnelLength();
  for (int k = 0;; ++k) {
    const double s = -0.5 + 0.1 * k;
    if (s > L + 0.5 + 1e-9) break;
    const double sc = std::clamp(s, 0.0, L);
    const Vec3 tan = w->centerlineTangent(sc);
    Vec3 c = w->centerlinePoint(sc) + tan * (s - sc);
    c.z() = 0.3;
    VehicleState pose = VehicleState::hover(c, 2.5);
    pose.q_WB = quatFromRotationVector(Vec3(0, 0, std::atan2(tan.y(), tan.x())));
    lidar.scanNow(0.1 * k, pose, &scan);
    out.push_back({s, pose, lidar.lastNormalsW(), lidar.lastRangeSigma(), scan.count});
  }
  return out;
}

const char* kTunnels[] = {"straight", "sloped", "curved"};

void BM_LioDegeneracySweep(benchmark::State& st) {
  const int which = static_cast<int>(st.range(1));
  const auto& frames = tunnelFrames(which);
  const double L = paperTunnel(which)->tunnelLength();
  LioOdometryParams p;
  p.degeneracy_ratio = st.range(0) * 1e-4;
  int one = 0, two = 0, inside = 0, inside_one = 0;
  double ratio_sum = 0.0, lmin_sum = 0.0;
  for (auto _ : st) {
    LioOdometry lio(p);
    lio.reset(1);
    one = two = inside = inside_one = 0;
    ratio_sum = lmin_sum = 0.0;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const SweepFrame& f = frames[k];
      lio.addFrame(0.1 * k, f.normals, f.sigma, f.count, f.pose);
      const int d = lio.lastFrame().degenerate_directions;
      one += d >= 1;
      two += d >= 2;
      const bool in = f.s > 0.0 && f.s < L;
      inside += in;
      inside_one += in && d >= 1;
      if (in) ratio_sum += lio.lastFrame().eigenvalues(0) / lio.lastFrame().eigenvalues(2);
      if (in) lmin_sum += lio.lastFrame().eigenvalues(0);
    }
  }
  const double n = static_cast<double>(frames.size());
  st.counters["epsilon"] = p.degeneracy_ratio;
  st.counters["frames"] = n;
  st.counters["degenerate_fraction"] = one / n;
  st.counters["two_degenerate_fraction"] = two / n;
  st.counters["inside_degenerate_fraction"] = inside ? static_cast<double>(inside_one) / inside : 0.0;
  st.counters["inside_mean_ratio"] = inside ? ratio_sum / inside : 0.0;
  st.counters["inside_mean_lambda_min"] = inside ? lmin_sum / inside : 0.0;
  st.SetLabel(kTunnels[which]);
}
BENCHMARK(BM_LioDegeneracySweep)
    ->ArgsProduct({{1, 10, 100, 300, 1000, 3000}, {0, 1, 2}})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// The LIO model's own cost for one full-rate Mid-360 frame (information, eigen-decomposition,
// error draws), next to the frame's ray casts in world_bench BM_Mid360Frame.
void BM_LioFrame(benchmark::State& st) {
  const SweepFrame& f = tunnelFrames(0)[23];
  LioOdometry lio(LioOdometryParams{});
  lio.reset(2);
  double t = 0.0;
  OdometrySample o;
  for (auto _ : st) {
    lio.addFrame(t, f.normals, f.sigma, f.count, f.pose);
    lio.poll(t + 1.0, &o);
    t += 0.1;
  }
  st.counters["points"] = f.count;
}
BENCHMARK(BM_LioFrame)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
