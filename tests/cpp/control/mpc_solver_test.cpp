// Conformance suite of the MpcSolver interface, run over every back end of makeMpcSolver:
// hover is a fixed point, bounds hold, bad input is rejected without touching the solution,
// and the back ends agree on the optimum when run to convergence.
#include <gtest/gtest.h>

#include <cmath>

#include "dapcf/control/ipopt_backend.hpp"
#include "dapcf/control/mpc_solver.hpp"
#include "dapcf/control/rti_backend.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

ReferenceState hoverRef(const VehicleParams& v, const Vec3& p, double t) {
  ReferenceState r;
  r.t_s = t;
  r.p_W = p;
  r.q_WB = Vec4(1, 0, 0, 0);
  r.v_W.setZero();
  r.w_B.setZero();
  r.w_dot_B.setZero();
  r.thrust_N.setConstant(v.hoverThrustPerRotorN());
  r.collective_thrust_N = 4.0 * v.hoverThrustPerRotorN();
  return r;
}

MpcReference hoverReference(const MpcParams& p, const VehicleParams& v, const Vec3& pos) {
  MpcReference ref;
  ref.resize(p.horizon_steps);
  for (int k = 0; k <= p.horizon_steps; ++k) ref.states[k] = hoverRef(v, pos, k * p.dt_s);
  for (int k = 0; k < p.horizon_steps; ++k) ref.inputs[k].setConstant(v.hoverThrustPerRotorN());
  return ref;
}

StateVector hoverState(const VehicleParams& v, const Vec3& p) { return VehicleState::hover(p, v.hoverThrustPerRotorN()).toVector(); }

class SolverConformance : public ::testing::TestWithParam<std::string> {
 protected:
  VehicleParams vehicle;
  MpcParams params;
  // Deadlines are not under test here (a loaded CI machine must not turn them into failures).
  void SetUp() override { params.ipopt_max_wall_time_s = 20.0; }
  std::unique_ptr<MpcSolver> make() { return makeMpcSolver(GetParam(), params, vehicle); }
};

TEST_P(SolverConformance, NameMatchesFactory) { EXPECT_EQ(make()->name(), GetParam()); }

TEST_P(SolverConformance, HoverIsAFixedPoint) {
  auto solver = make();
  const Vec3 p(0.5, -0.2, 1.0);
  const MpcReference ref = hoverReference(params, vehicle, p);
  MpcSolution sol;
  sol.resize(params.horizon_steps);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(solver->solve(0.01 * i, hoverState(vehicle, p), ref, ExternalWrench{}, &sol), Status::kOk);
    for (int k = 0; k < params.horizon_steps; ++k)
      EXPECT_LT((sol.u[k] - ref.inputs[k]).cwiseAbs().maxCoeff(), 1e-5) << "node " << k;
    for (int k = 0; k <= params.horizon_steps; ++k)
      EXPECT_LT((sol.x[k] - hoverState(vehicle, p)).cwiseAbs().maxCoeff(), 1e-5) << "node " << k;
    EXPECT_LT(sol.cost, 1e-8);
  }
}

TEST_P(SolverConformance, ExternalForceIsCompensatedInTheModel) {
  // A 1 N push along +y held over the horizon: hovering in place needs a tilt against it, so
  // the optimal first input must differ across the rotors that roll the vehicle.
  auto solver = make();
  const Vec3 p(0, 0, 1);
  const MpcReference ref = hoverReference(params, vehicle, p);
  ExternalWrench w;
  w.f_ext_W = Vec3(0.0, 1.0, 0.0);
  MpcSolution sol;
  sol.resize(params.horizon_steps);
  ASSERT_EQ(solver->solve(0.0, hoverState(vehicle, p), ref, w, &sol), Status::kOk);
  // Rolling towards −y (positive roll about x tilts z_B to −y) needs more thrust on the left
  // rotors (1 rear-left, 2 front-left: +y) than on the right ones (0, 3).
  const InputVector& u = sol.u[0];
  EXPECT_GT(u(1) + u(2), u(0) + u(3) + 0.01);
}

TEST_P(SolverConformance, InputBoundsHoldForAFarReference) {
  auto solver = make();
  const MpcReference ref = hoverReference(params, vehicle, Vec3(0, 0, 30.0));
  MpcSolution sol;
  sol.resize(params.horizon_steps);
  ASSERT_TRUE(isUsable(solver->solve(0.0, hoverState(vehicle, Vec3(0, 0, 1)), ref, ExternalWrench{}, &sol)));
  bool at_upper = false;
  for (const auto& u : sol.u) {
    ASSERT_TRUE(u.allFinite());
    EXPECT_GE(u.minCoeff(), vehicle.rotor_thrust_min_N - 1e-12);
    EXPECT_LE(u.maxCoeff(), vehicle.rotor_thrust_max_N + 1e-12);
    at_upper = at_upper || u.maxCoeff() > vehicle.rotor_thrust_max_N - 0.05;
  }
  EXPECT_TRUE(at_upper) << "a 29 m climb must saturate the thrust";
}

TEST_P(SolverConformance, NonFiniteStateIsRejectedAndSolutionKept) {
  auto solver = make();
  const Vec3 p(0, 0, 1);
  const MpcReference ref = hoverReference(params, vehicle, p);
  MpcSolution sol;
  sol.resize(params.horizon_steps);
  ASSERT_EQ(solver->solve(0.0, hoverState(vehicle, p), ref, ExternalWrench{}, &sol), Status::kOk);
  const InputVector u0 = sol.u[0];
  StateVector bad = hoverState(vehicle, p);
  bad(sx::kV + 1) = kNaN;
  EXPECT_EQ(solver->solve(0.01, bad, ref, ExternalWrench{}, &sol), Status::kInvalidInput);
  EXPECT_EQ(sol.u[0], u0);
  MpcReference bad_ref = ref;
  bad_ref.states[3].p_W.x() = kNaN;
  EXPECT_EQ(solver->solve(0.01, hoverState(vehicle, p), bad_ref, ExternalWrench{}, &sol), Status::kInvalidInput);
  ExternalWrench bad_w;
  bad_w.f_ext_W.z() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(solver->solve(0.01, hoverState(vehicle, p), ref, bad_w, &sol), Status::kInvalidInput);
  EXPECT_EQ(sol.u[0], u0);
}

TEST_P(SolverConformance, StepTowardsTargetMovesTheRightWay) {
  // 1 m step in +x: the vehicle must pitch forward (nose down about +y), i.e. the rear rotors
  // (1 rear-left, 3 rear-right) push harder at first, and the prediction ends nearer the target.
  auto solver = make();
  const MpcReference ref = hoverReference(params, vehicle, Vec3(1, 0, 1));
  MpcSolution sol;
  sol.resize(params.horizon_steps);
  ASSERT_EQ(solver->solve(0.0, hoverState(vehicle, Vec3(0, 0, 1)), ref, ExternalWrench{}, &sol), Status::kOk);
  EXPECT_GT(sol.u[0](1) + sol.u[0](3), sol.u[0](0) + sol.u[0](2));
  EXPECT_GT(sol.x.back().x(), 0.3);
}

INSTANTIATE_TEST_SUITE_P(AllBackEnds, SolverConformance, ::testing::Values("rti", "ipopt"));

TEST(MpcSolverFactory, UnknownNameThrowsConfigError) {
  VehicleParams v;
  MpcParams p;
  EXPECT_THROW(makeMpcSolver("acados", p, v), ConfigError);
  try {
    makeMpcSolver("osqp", p, v);
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "solver");
  }
  EXPECT_EQ(mpcSolverNames().size(), 2u);
}

TEST(MpcSolverAgreement, BothBackEndsConvergeToTheSameOptimum) {
  VehicleParams vehicle;
  MpcParams params;
  params.rti_iterations_per_sample = 100;  // full Gauss–Newton SQP
  params.qp_tolerance = 1e-10;
  params.ipopt_tolerance = 1e-10;
  params.ipopt_max_iter = 3000;
  params.ipopt_max_wall_time_s = 30.0;
  RtiBackend rti(params, vehicle);
  IpoptBackend ipopt(params, vehicle);
  // Offset, tilted, spinning start and a moving reference: an active nonlinear problem.
  const MpcReference ref = hoverReference(params, vehicle, Vec3(0.4, -0.3, 1.2));
  VehicleState s = VehicleState::hover(Vec3(0, 0, 1), vehicle.hoverThrustPerRotorN());
  s.q_WB = quatToWxyz(Quat(Eigen::AngleAxisd(0.3, Vec3(1, 1, 0).normalized())));
  s.w_B = Vec3(0.5, -0.4, 0.3);
  s.v_W = Vec3(0.2, 0.0, -0.1);
  MpcSolution a, b;
  a.resize(params.horizon_steps);
  b.resize(params.horizon_steps);
  ASSERT_EQ(rti.solve(0.0, s.toVector(), ref, ExternalWrench{}, &a), Status::kOk);
  ASSERT_EQ(ipopt.solve(0.0, s.toVector(), ref, ExternalWrench{}, &b), Status::kOk);
  EXPECT_GT(a.iterations, 2);
  EXPECT_NEAR(a.cost, b.cost, 1e-6 * b.cost);
  for (int k = 0; k < params.horizon_steps; ++k)
    EXPECT_LT((a.u[k] - b.u[k]).cwiseAbs().maxCoeff(), 2e-3) << "node " << k;
  for (int k = 0; k <= params.horizon_steps; ++k)
    EXPECT_LT((a.x[k].head<3>() - b.x[k].head<3>()).norm(), 1e-4) << "node " << k;
}

}  // namespace
}  // namespace dapcf
