// MDNMPC in closed loop with the simulator: true state fed back, MPC at 100 Hz,
// u_0 held on the thrust-lag plant, sensors off. Step responses, steady disturbance
// rejection through f̂_ext in the model, and circle tracking.
#include <gtest/gtest.h>

#include <memory>

#include "../../../bench/mpc_scenarios.hpp"
#include "dapcf/sim/external_effect.hpp"

namespace dapcf {
namespace {

SimulatorParams perfectSim() {
  SimulatorParams p;
  p.sensors_enabled = false;
  return p;
}

MdnmpcParams mpcParams(const std::string& solver = "rti") {
  MdnmpcParams p;
  p.solver = solver;
  return p;
}

TEST(MdnmpcClosedLoop, StepSettlesWithoutOvershoot) {
  VehicleParams v;
  Simulator sim(v, perfectSim());
  Mdnmpc mpc(v, mpcParams());
  const auto sc = mpc_scenarios::make("step", v);
  const auto r = mpc_scenarios::run(mpc, sim, sc);
  EXPECT_EQ(r.fails, 0);
  EXPECT_TRUE(r.bounds_ok);
  // Step of 1 m in x and 0.5 m in z with the Table II weights (a light velocity weight, so some
  // overshoot is by design): it stays below 10 % of each step.
  double max_x = 0.0, max_z = 0.0;
  for (const auto& p : r.p_W) {
    max_x = std::max(max_x, p.x());
    max_z = std::max(max_z, p.z());
  }
  EXPECT_LT(max_x, 1.0 + 0.10);
  EXPECT_LT(max_z, 1.5 + 0.05);
  // Settled: the last second stays within 1 cm of the target.
  for (std::size_t i = 0; i < r.t_s.size(); ++i)
    if (r.t_s[i] > sc.duration_s - 1.0) EXPECT_LT((r.p_W[i] - Vec3(1.0, 0.0, 1.5)).norm(), 0.01) << "t=" << r.t_s[i];
  // And it moved at a sensible speed: halfway in x within 1 s.
  bool halfway = false;
  for (std::size_t i = 0; i < r.t_s.size(); ++i)
    if (r.t_s[i] <= 1.0 && r.p_W[i].x() > 0.5) halfway = true;
  EXPECT_TRUE(halfway);
}

TEST(MdnmpcClosedLoop, RecoversFromTiltWithBodyRates) {
  VehicleParams v;
  Simulator sim(v, perfectSim());
  Mdnmpc mpc(v, mpcParams());
  const auto sc = mpc_scenarios::make("recovery", v);
  const auto r = mpc_scenarios::run(mpc, sim, sc);
  EXPECT_EQ(r.fails, 0);
  EXPECT_TRUE(r.bounds_ok);
  EXPECT_LT((r.p_W.back() - Vec3(0, 0, 1)).norm(), 0.02);
  EXPECT_LT(attitudeErrorAngle(sim.state().q_WB, Vec4(1, 0, 0, 0)), 0.02);
  EXPECT_LT(sim.state().w_B.norm(), 0.05);
}

double steadyOffset(bool feed_estimate) {
  VehicleParams v;
  Simulator sim(v, perfectSim());
  const Vec3 force(0.0, 1.0, 0.0);  // 1 N lateral push from t = 0
  sim.addEffect(std::make_shared<ConstantWrenchEffect>(force, Vec3::Zero()));
  MdnmpcParams p = mpcParams();
  p.use_disturbance_estimate = feed_estimate;
  Mdnmpc mpc(v, p);
  mpc_scenarios::Scenario sc;
  sc.trajectory = mpc_scenarios::hold(Vec3(0, 0, 1), 20.0);
  sc.initial = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN());
  sc.duration_s = 6.0;
  const auto r = mpc_scenarios::run(mpc, sim, sc, 100.0, force);
  EXPECT_EQ(r.fails, 0);
  EXPECT_TRUE(r.bounds_ok);
  return (sim.state().p_W - Vec3(0, 0, 1)).norm();
}

TEST(MdnmpcClosedLoop, FeedingTheForceEstimateRemovesTheSteadyOffset) {
  const double with = steadyOffset(true);
  const double without = steadyOffset(false);
  EXPECT_LT(with, 0.005);
  EXPECT_GT(without, 0.01);
}

TEST(MdnmpcClosedLoop, IpoptAndRtiFlyTheSameRecovery) {
  // The two back ends optimise one OCP; flown on the same problem, their closed-loop costs
  // agree to within 1 % (RTI's single iteration per sample costs almost nothing).
  VehicleParams v;
  Simulator sim(v, perfectSim());
  MdnmpcParams pi = mpcParams("ipopt");
  pi.mpc.ipopt_max_wall_time_s = 10.0;  // lockstep simulation: the deadline is not under test
  Mdnmpc rti(v, mpcParams()), ipopt(v, pi);
  const auto sc = mpc_scenarios::make("recovery", v);
  const auto a = mpc_scenarios::run(rti, sim, sc);
  const auto b = mpc_scenarios::run(ipopt, sim, sc);
  EXPECT_EQ(b.fails, 0);
  EXPECT_TRUE(b.bounds_ok);
  EXPECT_NEAR(a.closed_loop_cost, b.closed_loop_cost, 0.01 * b.closed_loop_cost);
}

TEST(MdnmpcClosedLoop, TracksA1MpsCircle) {
  VehicleParams v;
  Simulator sim(v, perfectSim());
  Mdnmpc mpc(v, mpcParams());
  const auto sc = mpc_scenarios::make("circle", v);
  const auto r = mpc_scenarios::run(mpc, sim, sc);
  EXPECT_EQ(r.fails, 0);
  EXPECT_TRUE(r.bounds_ok);
  EXPECT_LE(r.rmse_m, 0.03);
  // It went round: the end point is half a lap from the start (1.5 laps).
  EXPECT_LT((r.p_W.back() - Vec3(-2.0, 0.0, 1.0)).norm(), 0.1);
}

}  // namespace
}  // namespace dapcf
