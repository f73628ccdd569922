// Google Benchmark of the MDNMPC back ends on the 1 m/s circle in closed loop with
// the simulator at 100 Hz: RTI preparation and feedback phases (targets ≈0.17 ms + ≈0.22 ms,
// p99 ≤ 1 ms for the sum), a whole RTI sample, and a warm-started Ipopt solve (target ≤ 10 ms
// median). Each iteration is one control sample; only the measured phase is timed (manual
// time), the plant steps in between are not. Google Benchmark reports means; the per-sample
// median and p99 come from `python -m dapcf.bench mpc`.
#include <benchmark/benchmark.h>

#include <chrono>

#include "mpc_scenarios.hpp"
#include "dapcf/control/rti_backend.hpp"

namespace dapcf {
namespace {

using Clock = std::chrono::steady_clock;

struct Loop {
  VehicleParams vehicle;
  Simulator sim{vehicle, [] {
                  SimulatorParams p;
                  p.sensors_enabled = false;
                  return p;
                }()};
  mpc_scenarios::Scenario sc = mpc_scenarios::make("circle", vehicle);
  Mdnmpc refgen{vehicle, MdnmpcParams{}};  // builds the references
  MpcReference ref;
  Loop() {
    ref.resize(MpcParams{}.horizon_steps);
    sim.reset(sc.initial, 0);
  }
  // Advances the plant by one 10 ms sample under u; restarts at the end of the scenario.
  void advance(const Vec4& u) {
    sim.setRotorCommand(u);
    for (int i = 0; i < 10; ++i) sim.step();
    if (sim.time() > sc.duration_s - 1.0) sim.reset(sc.initial, 0);
  }
  const MpcReference& reference() {
    refgen.buildReference(sim.time(), sc.trajectory, Vec3::Zero(), &ref);
    return ref;
  }
};

double ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

void BM_RtiPreparation(benchmark::State& state) {
  Loop loop;
  RtiBackend rti(MpcParams{}, loop.vehicle);
  MpcSolution sol;
  sol.resize(MpcParams{}.horizon_steps);
  for (auto _ : state) {
    const MpcReference& ref = loop.reference();
    const auto t0 = Clock::now();
    rti.prepare(loop.sim.time(), ref, ExternalWrench{});
    const auto t1 = Clock::now();
    state.SetIterationTime(ms(t0, t1));
    rti.feedback(loop.sim.state().toVector(), &sol);
    loop.advance(sol.u[0]);
  }
}
BENCHMARK(BM_RtiPreparation)->UseManualTime()->Unit(benchmark::kMicrosecond)->Iterations(2000);

void BM_RtiFeedback(benchmark::State& state) {
  double qp_iterations = 0.0;
  Loop loop;
  RtiBackend rti(MpcParams{}, loop.vehicle);
  MpcSolution sol;
  sol.resize(MpcParams{}.horizon_steps);
  for (auto _ : state) {
    rti.prepare(loop.sim.time(), loop.reference(), ExternalWrench{});
    const StateVector x0 = loop.sim.state().toVector();
    const auto t0 = Clock::now();
    rti.feedback(x0, &sol);
    const auto t1 = Clock::now();
    state.SetIterationTime(ms(t0, t1));
    qp_iterations += sol.qp_iterations;
    loop.advance(sol.u[0]);
  }
  state.counters["qp_iterations"] = benchmark::Counter(qp_iterations, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_RtiFeedback)->UseManualTime()->Unit(benchmark::kMicrosecond)->Iterations(2000);

void BM_RtiSample(benchmark::State& state) {
  Loop loop;
  RtiBackend rti(MpcParams{}, loop.vehicle);
  MpcSolution sol;
  sol.resize(MpcParams{}.horizon_steps);
  for (auto _ : state) {
    const MpcReference& ref = loop.reference();
    const StateVector x0 = loop.sim.state().toVector();
    const auto t0 = Clock::now();
    rti.solve(loop.sim.time(), x0, ref, ExternalWrench{}, &sol);
    const auto t1 = Clock::now();
    state.SetIterationTime(ms(t0, t1));
    loop.advance(sol.u[0]);
  }
}
BENCHMARK(BM_RtiSample)->UseManualTime()->Unit(benchmark::kMicrosecond)->Iterations(2000)->Repetitions(3);

void BM_IpoptWarmSolve(benchmark::State& state) {
  Loop loop;
  auto ipopt = makeMpcSolver("ipopt", MpcParams{}, loop.vehicle);
  MpcSolution sol;
  sol.resize(MpcParams{}.horizon_steps);
  ipopt->solve(loop.sim.time(), loop.sim.state().toVector(), loop.reference(), ExternalWrench{}, &sol);  // cold
  int fails = 0;
  for (auto _ : state) {
    const MpcReference& ref = loop.reference();
    const StateVector x0 = loop.sim.state().toVector();
    const auto t0 = Clock::now();
    if (ipopt->solve(loop.sim.time(), x0, ref, ExternalWrench{}, &sol) != Status::kOk) ++fails;
    const auto t1 = Clock::now();
    state.SetIterationTime(ms(t0, t1));
    loop.advance(sol.u[0]);
  }
  state.counters["fails"] = fails;
}
BENCHMARK(BM_IpoptWarmSolve)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(300);

}  // namespace
}  // namespace dapcf

BENCHMARK_MAIN();
