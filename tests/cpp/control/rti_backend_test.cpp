// RTI back end: the two phases compose to solve(), repeated real-time iterations converge
// to the SQP optimum (which no feasible perturbation improves), and a solve allocates nothing.
#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "dapcf/control/rti_backend.hpp"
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

StateVector tiltedState(const VehicleParams& v) {
  VehicleState s = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN());
  s.q_WB = quatToWxyz(Quat(Eigen::AngleAxisd(0.4, Vec3(1, 0.5, 0).normalized())));
  s.w_B = Vec3(0.8, -0.5, 0.4);
  s.v_W = Vec3(0.3, -0.2, 0.1);
  return s.toVector();
}

// Cost of the dynamically consistent rollout of u from x0.
double rolloutCost(const MdnmpcProblem& prob, const StateVector& x0, const std::vector<InputVector>& u,
                   const MpcReference& ref) {
  std::vector<StateVector> x(u.size() + 1);
  x[0] = x0;
  for (std::size_t k = 0; k < u.size(); ++k) x[k + 1] = prob.discreteStep(x[k], u[k], ExternalWrench{});
  return prob.trajectoryCost(x, u, ref);
}

TEST(RtiBackend, PreparePlusFeedbackEqualsSolve) {
  VehicleParams v;
  MpcParams p;
  RtiBackend a(p, v), b(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.5, 0, 1));
  MpcSolution sa, sb;
  sa.resize(p.horizon_steps);
  sb.resize(p.horizon_steps);
  for (int i = 0; i < 3; ++i) {
    const double t = 0.01 * i;
    ASSERT_EQ(a.solve(t, tiltedState(v), ref, ExternalWrench{}, &sa), Status::kOk);
    ASSERT_EQ(b.prepare(t, ref, ExternalWrench{}), Status::kOk);
    ASSERT_EQ(b.feedback(tiltedState(v), &sb), Status::kOk);
    // feedback() alone does not commit the warm start; solve() does. Compare the first
    // sample only, where both start cold.
    if (i == 0)
      for (int k = 0; k < p.horizon_steps; ++k) EXPECT_LT((sa.u[k] - sb.u[k]).norm(), 1e-12);
    b.reset();
  }
  EXPECT_EQ(b.feedback(tiltedState(v), &sb), Status::kNotReady);
}

TEST(RtiBackend, RepeatedRealTimeIterationsReachTheSqpOptimum) {
  VehicleParams v;
  MpcParams p1;
  MpcParams pk = p1;
  pk.rti_iterations_per_sample = 50;
  RtiBackend rti(p1, v), sqp(pk, v);
  const MpcReference ref = hoverReference(p1, v, Vec3(0.5, -0.3, 1.2));
  const StateVector x0 = tiltedState(v);
  MpcSolution s1, sk;
  s1.resize(p1.horizon_steps);
  sk.resize(pk.horizon_steps);
  ASSERT_EQ(sqp.solve(0.0, x0, ref, ExternalWrench{}, &sk), Status::kOk);
  // One iteration per call at the same time instant: the warm start is not shifted, so the
  // calls are the SQP iterations.
  double first_gap = 0.0, gap = 0.0;
  for (int i = 0; i < 30; ++i) {
    ASSERT_EQ(rti.solve(0.0, x0, ref, ExternalWrench{}, &s1), Status::kOk);
    gap = 0.0;
    for (int k = 0; k < p1.horizon_steps; ++k) gap = std::max(gap, (s1.u[k] - sk.u[k]).cwiseAbs().maxCoeff());
    if (i == 0) first_gap = gap;
  }
  EXPECT_GT(first_gap, 1e-3);
  EXPECT_LT(gap, 1e-6);
  EXPECT_EQ(s1.iterations, 1);
  EXPECT_GT(sk.iterations, 2);

  // Optimality: random feasible perturbations of the inputs never lower the rollout cost.
  const double best = rolloutCost(sqp.problem(), x0, sk.u, ref);
  EXPECT_NEAR(best, sk.cost, 1e-6 * best);
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 0.05);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<InputVector> u = sk.u;
    for (auto& uk : u)
      for (int i = 0; i < kNu; ++i)
        uk(i) = std::clamp(uk(i) + n(rng), v.rotor_thrust_min_N, v.rotor_thrust_max_N);
    EXPECT_GE(rolloutCost(sqp.problem(), x0, u, ref), best - 1e-9);
  }
}

TEST(RtiBackend, ActiveBoundsAreMetExactly) {
  // A 20 m climb saturates the rotors at their maximum for the first nodes; the QP solution
  // sits on the bound (to the interior-point tolerance) and never beyond it.
  VehicleParams v;
  MpcParams p;
  RtiBackend rti(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0, 0, 21));
  MpcSolution s;
  s.resize(p.horizon_steps);
  ASSERT_EQ(rti.solve(0.0, VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN()).toVector(), ref,
                      ExternalWrench{}, &s),
            Status::kOk);
  for (const auto& u : s.u) {
    EXPECT_LE(u.maxCoeff(), v.rotor_thrust_max_N);
    EXPECT_GE(u.minCoeff(), v.rotor_thrust_min_N);
  }
  EXPECT_GT(s.u[0].minCoeff(), v.rotor_thrust_max_N - 1e-3);
  EXPECT_GT(s.qp_iterations, 2);  // the unconstrained pass overshot the box: the interior point ran
}

TEST(RtiBackend, AStepInsideTheRotorLimitsTakesOneRiccatiPass) {
  // A 5 cm step needs thrusts well inside the box: the unconstrained LQR step is the QP's
  // solution, taken in one pass; no input perturbation improves it (the model is nearly
  // linear over 5 cm, so one Gauss-Newton iteration is close to the optimum).
  VehicleParams v;
  MpcParams p;
  RtiBackend rti(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.05, 0, 1));
  const StateVector x0 = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN()).toVector();
  MpcSolution s;
  s.resize(p.horizon_steps);
  ASSERT_EQ(rti.solve(0.0, x0, ref, ExternalWrench{}, &s), Status::kOk);
  EXPECT_EQ(s.qp_iterations, 1);
  for (const auto& u : s.u) {
    EXPECT_LT(u.maxCoeff(), v.rotor_thrust_max_N);
    EXPECT_GT(u.minCoeff(), v.rotor_thrust_min_N);
  }
  EXPECT_GT((s.u[0].array() - v.hoverThrustPerRotorN()).abs().maxCoeff(), 1e-3);  // it did move
  // Same optimum as the rollout cost's: random perturbations never improve it.
  const double best = rolloutCost(rti.problem(), x0, s.u, ref);
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 0.02);
  for (int trial = 0; trial < 30; ++trial) {
    std::vector<InputVector> u = s.u;
    for (auto& uk : u)
      for (int i = 0; i < kNu; ++i) uk(i) += n(rng);
    EXPECT_GE(rolloutCost(rti.problem(), x0, u, ref), best - 1e-6 * best);
  }
}

TEST(RtiBackend, SolveAllocatesNothing) {
  VehicleParams v;
  MpcParams p;
  p.rti_iterations_per_sample = 2;
  RtiBackend rti(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.5, 0, 1));
  MpcSolution s;
  s.resize(p.horizon_steps);
  ASSERT_EQ(rti.solve(0.0, tiltedState(v), ref, ExternalWrench{}, &s), Status::kOk);
  const long before = testing::allocationCount();
  for (int i = 1; i < 20; ++i) rti.solve(0.01 * i, tiltedState(v), ref, ExternalWrench{}, &s);
  rti.prepare(0.3, ref, ExternalWrench{});
  rti.feedback(tiltedState(v), &s);
  EXPECT_EQ(testing::allocationCount(), before);
}

TEST(RtiBackend, ShiftedWarmStartTracksAMovingReference) {
  // The warm start is shifted by the elapsed time: at 100 Hz a 0.2-node shift. Re-solving a
  // time-shifted copy of the same problem from the shifted solution needs no more QP
  // iterations than a cold start.
  VehicleParams v;
  MpcParams p;
  RtiBackend warm(p, v), cold(p, v);
  const MpcReference ref = hoverReference(p, v, Vec3(0.2, 0, 1));
  MpcSolution a, b;
  a.resize(p.horizon_steps);
  b.resize(p.horizon_steps);
  const StateVector x0 = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN()).toVector();
  ASSERT_EQ(warm.solve(0.0, x0, ref, ExternalWrench{}, &a), Status::kOk);
  const StateVector x1 = a.x[1];  // where the plan says the vehicle is after dt
  ASSERT_EQ(warm.solve(p.dt_s, x1, ref, ExternalWrench{}, &a), Status::kOk);
  ASSERT_EQ(cold.solve(p.dt_s, x1, ref, ExternalWrench{}, &b), Status::kOk);
  EXPECT_LE(a.qp_iterations, b.qp_iterations);
}

}  // namespace
}  // namespace dapcf
