// Per-step cost of the dual-loop observers and the inner INDI loop at 500 Hz (target:
// both observers plus the inner loop ≤ 1 µs per step). Inputs are a recorded-like synthetic
// hover stream with noise, so branches and filter states are realistic.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "dapcf/control/indi_rate_loop.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/model/allocation.hpp"

namespace {
using namespace dapcf;

struct Stream {
  std::vector<ImuSample> imu;  // two per step
  std::vector<RotorSpeedSample> rpm;
  std::vector<OdometrySample> odom;  // one per 5 steps
};

Stream makeStream(int steps) {
  const VehicleParams vp;
  const Allocation alloc(vp);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  Stream s;
  for (int k = 0; k < steps; ++k) {
    for (int i = 0; i < 2; ++i) {
      ImuSample m;
      m.t_s = (2 * k + i + 1) * 1e-3;
      m.specific_force_B = Vec3(0.05 * n(rng), 0.05 * n(rng), vp.gravity_m_s2 + 0.05 * n(rng));
      m.gyro_B = Vec3(0.01 * n(rng), 0.01 * n(rng), 0.01 * n(rng));
      s.imu.push_back(m);
    }
    RotorSpeedSample r;
    r.t_s = (2 * k + 2) * 1e-3;
    r.rpm = alloc.rpmFromThrust(Vec4::Constant(vp.hoverThrustPerRotorN())) + 30.0 * Vec4(n(rng), n(rng), n(rng), n(rng));
    s.rpm.push_back(r);
    OdometrySample o;
    o.t_s = r.t_s;
    o.p_W.setZero();
    o.q_WB = Vec4(1, 0, 0, 0);
    o.v_W = Vec3(0.01 * n(rng), 0, 0);
    o.w_B.setZero();
    s.odom.push_back(o);
  }
  return s;
}

void BM_ObserversAndIndi(benchmark::State& state) {
  const VehicleParams vp;
  const int steps = 5000;
  const Stream s = makeStream(steps);
  DualLoopObserver obs(vp, ObserverParams{});
  IndiRateLoop indi(vp, IndiParams{});
  RateCommand cmd;
  cmd.collective_thrust_N = vp.mass_kg * vp.gravity_m_s2;
  cmd.w_des_B = Vec3(0.1, -0.1, 0.05);
  cmd.w_dot_des_B.setZero();
  cmd.thrust_ff_N.setConstant(vp.hoverThrustPerRotorN());
  ObserverOutput out;
  RotorCommand rc;
  int k = 0;
  double t_offset = 0.0;
  for (auto _ : state) {
    const double t = s.rpm[k].t_s + t_offset;
    ImuSample a = s.imu[2 * k], b = s.imu[2 * k + 1];
    a.t_s += t_offset;
    b.t_s += t_offset;
    obs.addImu(a);
    obs.addImu(b);
    RotorSpeedSample r = s.rpm[k];
    r.t_s = t;
    obs.addRotorSpeed(r);
    if (k % 5 == 0) {
      OdometrySample o = s.odom[k];
      o.t_s = t;
      obs.addOdometry(o);
    }
    obs.step(t, &out);
    indi.step(t, cmd, out.filtered, &rc);
    benchmark::DoNotOptimize(rc);
    if (++k == steps) k = 0, t_offset += steps * 2e-3;
  }
  state.SetLabel("per 500 Hz step: 2 IMU + 1 rpm (+odometry/5) + observer step + INDI step");
}
BENCHMARK(BM_ObserversAndIndi);

void BM_IndiOnly(benchmark::State& state) {
  const VehicleParams vp;
  IndiRateLoop indi(vp, IndiParams{});
  RateCommand cmd;
  cmd.collective_thrust_N = vp.mass_kg * vp.gravity_m_s2;
  cmd.w_des_B = Vec3(3.0, -2.0, 1.0);  // saturating: exercises the prioritised allocation
  cmd.w_dot_des_B.setZero();
  cmd.thrust_ff_N.setConstant(vp.hoverThrustPerRotorN());
  FilteredSignals f;
  f.w_f_B.setZero();
  f.w_dot_f_B.setZero();
  f.thrust_f_N.setConstant(vp.hoverThrustPerRotorN());
  f.tau_f_B.setZero();
  RotorCommand rc;
  double t = 0.0;
  for (auto _ : state) {
    indi.step(t, cmd, f, &rc);
    benchmark::DoNotOptimize(rc);
    t += 2e-3;
  }
}
BENCHMARK(BM_IndiOnly);

}  // namespace

BENCHMARK_MAIN();
