// Google Benchmark of the model and simulator core: one 1 kHz RK4 step (target ≤ 2 µs,
// the RK4 step with its discrete Jacobians (the NMPC's per-stage cost) and a full
// simulator step with sensors.
#include <benchmark/benchmark.h>

#include "dapcf/model/dynamics.hpp"
#include "dapcf/sim/simulator.hpp"

namespace dapcf {
namespace {

void BM_Rk4Step1kHz(benchmark::State& state) {
  QuadrotorModel m{VehicleParams{}};
  StateVector x = VehicleState::hover(Vec3::Zero(), m.params().hoverThrustPerRotorN()).toVector();
  x.segment<3>(sx::kW) = Vec3(0.3, -0.2, 0.1);
  InputVector u = InputVector::Constant(2.7);
  for (auto _ : state) {
    x = m.rk4Step(x, u, ExternalWrench{}, 1e-3);
    benchmark::DoNotOptimize(x);
  }
}
BENCHMARK(BM_Rk4Step1kHz);

void BM_Rk4StepWithJacobians(benchmark::State& state) {
  QuadrotorModel m{VehicleParams{}};
  const StateVector x = VehicleState::hover(Vec3::Zero(), m.params().hoverThrustPerRotorN()).toVector();
  StateVector xn;
  StateMatrix A;
  InputMatrix B;
  for (auto _ : state) {
    m.rk4StepWithJacobians(x, InputVector::Constant(2.7), ExternalWrench{}, 0.05, &xn, &A, &B);
    benchmark::DoNotOptimize(A);
  }
}
BENCHMARK(BM_Rk4StepWithJacobians);

void BM_SimulatorStepWithSensors(benchmark::State& state) {
  VehicleParams v;
  Simulator sim(v, SimulatorParams{});
  sim.reset(VehicleState::hover(Vec3::Zero(), v.hoverThrustPerRotorN()), 1);
  SensorOutputs out;
  for (auto _ : state) {
    sim.step(&out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_SimulatorStepWithSensors);

}  // namespace
}  // namespace dapcf

BENCHMARK_MAIN();
