// Ipopt back end: a dynamically consistent optimum, the deadline (a timed-out solve reports
// kTimeout and does not poison the next solve), max_iter, and the shifted warm start.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <utility>

#include "dapcf/control/ipopt_backend.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

MpcReference hoverReference(const MpcParams& p, const VehicleParams& v, const Vec3& pos) {
  MpcReference ref;
  ref.resize(p.horizon_steps);
  for (auto& r : ref.states) {
    r.p_W = pos;
    r.q_WB = Vec4(1, 0, 0, 0);
    r.v_W.setZero();
    r.w_B.setZero();
    r.thrust_N.setConstant(v.hoverThrustPerRotorN());
  }
  for (auto& u : ref.inputs) u.setConstant(v.hoverThrustPerRotorN());
  return ref;
}

StateVector start(const VehicleParams& v) {
  VehicleState s = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN());
  s.q_WB = quatToWxyz(Quat(Eigen::AngleAxisd(0.3, Vec3(0, 1, 0))));
  s.w_B = Vec3(0.0, 0.5, 0.2);
  return s.toVector();
}

MpcParams generous() {
  MpcParams p;
  p.ipopt_max_wall_time_s = 30.0;  // deadlines are tested explicitly below
  return p;
}

TEST(IpoptBackend, SolutionIsDynamicallyConsistentAndInBounds) {
  VehicleParams v;
  const MpcParams p = generous();
  IpoptBackend ipopt(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.5, 0, 1.5));
  MpcSolution s;
  s.resize(p.horizon_steps);
  ExternalWrench w;
  w.f_ext_W = Vec3(0.5, -0.3, 0.0);
  ASSERT_EQ(ipopt.solve(0.0, start(v), ref, w, &s), Status::kOk);
  EXPECT_LT((s.x[0] - start(v)).norm(), 1e-8);
  for (int k = 0; k < p.horizon_steps; ++k) {
    EXPECT_LT((s.x[k + 1] - ipopt.problem().discreteStep(s.x[k], s.u[k], w)).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_GE(s.u[k].minCoeff(), v.rotor_thrust_min_N);
    EXPECT_LE(s.u[k].maxCoeff(), v.rotor_thrust_max_N);
  }
  EXPECT_GT(s.iterations, 0);
  EXPECT_NEAR(s.cost, ipopt.problem().trajectoryCost(s.x, s.u, ref), 1e-9 * s.cost);
}

TEST(IpoptBackend, ExactAndLimitedMemoryHessiansReachTheSameOptimum) {
  VehicleParams v;
  MpcParams exact = generous();
  exact.ipopt_tolerance = 1e-9;
  MpcParams lbfgs = exact;
  lbfgs.ipopt_exact_hessian = false;
  lbfgs.ipopt_max_iter = 3000;
  IpoptBackend a(exact, v), b(lbfgs, v);
  const MpcReference ref = hoverReference(exact, v, Vec3(0.5, 0, 1.5));
  MpcSolution sa, sb;
  sa.resize(exact.horizon_steps);
  sb.resize(exact.horizon_steps);
  ASSERT_EQ(a.solve(0.0, start(v), ref, ExternalWrench{}, &sa), Status::kOk);
  ASSERT_EQ(b.solve(0.0, start(v), ref, ExternalWrench{}, &sb), Status::kOk);
  EXPECT_NEAR(sa.cost, sb.cost, 1e-6 * sa.cost);
  for (int k = 0; k < exact.horizon_steps; ++k) EXPECT_LT((sa.u[k] - sb.u[k]).norm(), 1e-3) << "node " << k;
  // Newton on the exact Hessian converges in far fewer iterations than the quasi-Newton.
  EXPECT_LT(2 * sa.iterations, sb.iterations);
}

TEST(IpoptBackend, TimedOutSolveDoesNotPoisonTheNext) {
  VehicleParams v;
  const MpcParams p = generous();
  IpoptBackend a(p, v), b(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.5, 0, 1.5));
  MpcSolution sa, sb;
  sa.resize(p.horizon_steps);
  sb.resize(p.horizon_steps);
  ASSERT_EQ(a.solve(0.0, start(v), ref, ExternalWrench{}, &sa), Status::kOk);
  ASSERT_EQ(b.solve(0.0, start(v), ref, ExternalWrench{}, &sb), Status::kOk);
  const MpcSolution before = sa;

  // Zero time limit: the deadline check stops Ipopt at its first iterate.
  a.setWallTimeLimit(0.0);
  EXPECT_EQ(a.solve(0.01, sa.x[0], ref, ExternalWrench{}, &sa), Status::kTimeout);
  for (int k = 0; k < p.horizon_steps; ++k) EXPECT_EQ(sa.u[k], before.u[k]);

  // The next solve (deadline restored) equals that of a back end that never timed out.
  a.setWallTimeLimit(p.ipopt_max_wall_time_s);
  ASSERT_EQ(a.solve(0.02, before.x[0], ref, ExternalWrench{}, &sa), Status::kOk);
  ASSERT_EQ(b.solve(0.02, before.x[0], ref, ExternalWrench{}, &sb), Status::kOk);
  for (int k = 0; k < p.horizon_steps; ++k) EXPECT_LT((sa.u[k] - sb.u[k]).norm(), 1e-9) << "node " << k;
  EXPECT_EQ(sa.iterations, sb.iterations);
}

TEST(IpoptBackend, DeadlineIsPerSolveNotCumulative) {
  // Warm solves under a deadline of 5x the longest one measured here, repeated until their total
  // is twice the deadline: a budget that kept counting across solves (Ipopt 3.11's max_cpu_time
  // does under ReOptimizeTNLP) would start timing out, while each single solve stays far inside
  // it. The deadline follows this machine's speed, so the test holds under emulation too.
  VehicleParams v;
  const MpcParams p = generous();
  IpoptBackend ipopt(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.2, 0, 1.1));
  MpcSolution s;
  s.resize(p.horizon_steps);
  StateVector x = start(v);
  double t = 0.0;
  auto warmSolve = [&] {
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = ipopt.solve(t, x, ref, ExternalWrench{}, &s);
    const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    x = ipopt.problem().model().rk4Step(x, s.u[0], ExternalWrench{}, 0.01);
    t += 0.01;
    return std::make_pair(st, took);
  };
  double longest = 0.0;
  for (int i = 0; i < 6; ++i) {  // the first is cold; the warm ones set the scale
    const auto [st, took] = warmSolve();
    ASSERT_EQ(st, Status::kOk) << "calibration solve " << i;
    if (i > 0) longest = std::max(longest, took);
  }
  const double deadline = 5.0 * longest;
  ipopt.setWallTimeLimit(deadline);
  double total = 0.0;
  int n = 0;
  for (; total < 2.0 * deadline || n < 20; ++n) {
    const auto [st, took] = warmSolve();
    ASSERT_EQ(st, Status::kOk) << "solve " << n << " after " << total << " s under a " << deadline << " s deadline";
    total += took;
  }
  EXPECT_GT(total, deadline);
}

TEST(IpoptBackend, MaxIterZeroIsAFailureNotACommand) {
  VehicleParams v;
  MpcParams p = generous();
  p.ipopt_max_iter = 0;
  IpoptBackend ipopt(p, v);
  MpcSolution s;
  s.resize(p.horizon_steps);
  const Status st = ipopt.solve(0.0, start(v), hoverReference(p, v, Vec3(1, 0, 1)), ExternalWrench{}, &s);
  EXPECT_FALSE(isUsable(st));
  for (const auto& u : s.u) EXPECT_FALSE(u.allFinite());  // never written: still NaN
}

TEST(IpoptBackend, WarmStartNeedsFewerIterations) {
  VehicleParams v;
  const MpcParams p = generous();
  IpoptBackend ipopt(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.5, 0, 1.5));
  MpcSolution s;
  s.resize(p.horizon_steps);
  ASSERT_EQ(ipopt.solve(0.0, start(v), ref, ExternalWrench{}, &s), Status::kOk);
  const int cold = s.iterations;
  // Next sample 10 ms later from the predicted state: the shifted solution is nearly optimal.
  const StateVector x1 = ipopt.problem().model().rk4Step(s.x[0], s.u[0], ExternalWrench{}, 0.01);
  ASSERT_EQ(ipopt.solve(0.01, x1, ref, ExternalWrench{}, &s), Status::kOk);
  EXPECT_LT(s.iterations, cold);
  ipopt.reset();
  ASSERT_EQ(ipopt.solve(0.01, x1, ref, ExternalWrench{}, &s), Status::kOk);
  EXPECT_GE(s.iterations, cold / 2);
}

}  // namespace
}  // namespace dapcf
