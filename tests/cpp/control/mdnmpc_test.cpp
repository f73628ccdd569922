// Mdnmpc component: safe outputs on bad input, the RateCommand, the baseline flag, the
// bounded fallback and a 1000-case fault injection; step allocates nothing with rti.
#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "dapcf/control/ipopt_backend.hpp"
#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

PolynomialTrajectory holdAt(const Vec3& p) {
  TrajectoryPiece piece;
  piece.duration_s = 100.0;
  piece.coeffs.col(0) = p;
  return PolynomialTrajectory({piece}, 0.0, 0.0);
}

MdnmpcInput inputAt(const VehicleParams& v, const Vec3& p, const PolynomialTrajectory* traj) {
  MdnmpcInput in;
  in.state = VehicleState::hover(p, v.hoverThrustPerRotorN());
  in.trajectory = traj;
  in.disturbance.f_ext_W.setZero();
  in.disturbance.tau_ext_B.setZero();
  return in;
}

void expectSafe(const VehicleParams& v, const MdnmpcOutput& out) {
  ASSERT_TRUE(out.thrust_N.allFinite());
  EXPECT_GE(out.thrust_N.minCoeff(), v.rotor_thrust_min_N);
  EXPECT_LE(out.thrust_N.maxCoeff(), v.rotor_thrust_max_N);
  EXPECT_TRUE(std::isfinite(out.rate.collective_thrust_N));
  EXPECT_TRUE(out.rate.w_des_B.allFinite());
  EXPECT_TRUE(out.rate.w_dot_des_B.allFinite());
  EXPECT_EQ(out.rate.thrust_ff_N, out.thrust_N);
}

TEST(MdnmpcParams, ValidateNamesTheField) {
  MdnmpcParams p;
  EXPECT_NO_THROW(p.validate());
  p.solver = "acados";
  try {
    p.validate();
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "solver");
  }
  p = MdnmpcParams{};
  p.rate_lookahead_s = 1.0;
  EXPECT_THROW(p.validate(), ConfigError);
  p = MdnmpcParams{};
  p.mpc.dt_s = -1.0;
  EXPECT_THROW(p.validate(), ConfigError);
}

TEST(Mdnmpc, HoverOutputsHoverThrustAndZeroRates) {
  VehicleParams v;
  Mdnmpc mpc(v, MdnmpcParams{});
  const auto traj = holdAt(Vec3(0, 0, 1));
  MdnmpcOutput out;
  ASSERT_EQ(mpc.step(0.0, inputAt(v, Vec3(0, 0, 1), &traj), &out), Status::kOk);
  expectSafe(v, out);
  EXPECT_LT((out.thrust_N - Vec4::Constant(v.hoverThrustPerRotorN())).norm(), 1e-5);
  EXPECT_NEAR(out.rate.collective_thrust_N, v.mass_kg * v.gravity_m_s2, 1e-4);
  EXPECT_LT(out.rate.w_des_B.norm(), 1e-6);
  EXPECT_LT(out.rate.w_dot_des_B.norm(), 1e-4);
  EXPECT_EQ(out.solver_status, Status::kOk);
  EXPECT_GT(out.qp_iterations, 0);
  EXPECT_TRUE(std::isfinite(out.solve_time_ms));
}

TEST(Mdnmpc, RateCommandPitchesTowardsAForwardTarget) {
  VehicleParams v;
  Mdnmpc mpc(v, MdnmpcParams{});
  const auto traj = holdAt(Vec3(1, 0, 1));
  MdnmpcOutput out;
  ASSERT_EQ(mpc.step(0.0, inputAt(v, Vec3(0, 0, 1), &traj), &out), Status::kOk);
  // Accelerating along +x needs z_B tilted to +x: a positive rotation about body y.
  EXPECT_GT(out.rate.w_dot_des_B.y(), 1.0);
  EXPECT_GT(out.rate.w_des_B.y(), 0.0);
  EXPECT_NEAR(out.rate.collective_thrust_N, out.thrust_N.sum(), 1e-12);
}

// A reference at speed along a horizontal direction, from p at t = 0.
PolynomialTrajectory cruise(const Vec3& p, const Vec3& v) {
  TrajectoryPiece piece;
  piece.duration_s = 100.0;
  piece.coeffs.col(0) = p;
  piece.coeffs.col(1) = v;
  return PolynomialTrajectory({piece}, 0.0, 0.0);
}

TEST(Mdnmpc, CrossTrackDirectionIsAcrossTheTravelAndHeldAtRest) {
  VehicleParams v;
  MdnmpcParams params;
  params.mpc.q_cross_track = 3000.0;
  Mdnmpc mpc(v, params);
  const Vec3 dir = Vec3(3, 4, 0) / 5.0;
  const auto moving = cruise(Vec3(0, 0, 1), 0.5 * dir);
  MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &moving);
  in.state.v_W = 0.5 * dir;
  MdnmpcOutput out;
  ASSERT_EQ(mpc.step(0.0, in, &out), Status::kOk);
  for (const ReferenceState& r : mpc.reference().states) {
    EXPECT_NEAR(r.cross_track_W.norm(), 1.0, 1e-12);
    EXPECT_NEAR(r.cross_track_W.dot(dir), 0.0, 1e-12);
    EXPECT_EQ(r.cross_track_W.z(), 0.0);
  }
  // Stopped (a hold): the last direction of travel still says what is across.
  const auto hold = holdAt(Vec3(0.5, 0.5, 1));
  ASSERT_EQ(mpc.step(0.01, inputAt(v, Vec3(0.5, 0.5, 1), &hold), &out), Status::kOk);
  EXPECT_NEAR(std::abs(mpc.reference().states.front().cross_track_W.dot(Vec3(-dir.y(), dir.x(), 0))), 1.0, 1e-12);
  // A fresh controller holding has no direction: Table II's world-frame weight.
  mpc.reset();
  ASSERT_EQ(mpc.step(0.02, inputAt(v, Vec3(0.5, 0.5, 1), &hold), &out), Status::kOk);
  EXPECT_EQ(mpc.reference().states.front().cross_track_W, Vec3::Zero());
}

TEST(Mdnmpc, CrossTrackWeightStiffensOnlyTheCorrectionAcrossThePath) {
  VehicleParams v;
  MdnmpcParams paper, cross;
  cross.mpc.q_cross_track = 3000.0;
  const auto moving = cruise(Vec3(0, 0, 1), Vec3(0.5, 0, 0));
  auto commandFor = [&](const MdnmpcParams& p, const Vec3& offset) {
    Mdnmpc mpc(v, p);
    MdnmpcInput in = inputAt(v, Vec3(0, 0, 1) + offset, &moving);
    in.state.v_W = Vec3(0.5, 0, 0);
    MdnmpcOutput out;
    EXPECT_EQ(mpc.step(0.0, in, &out), Status::kOk);
    return out.rate.w_dot_des_B;
  };
  // 5 cm to +y of a reference flying +x: back toward −y needs z_B tilted to −y, a positive
  // roll acceleration, and the cross-track weight asks for more of it.
  const Vec3 across_paper = commandFor(paper, Vec3(0, 0.05, 0));
  const Vec3 across_cross = commandFor(cross, Vec3(0, 0.05, 0));
  EXPECT_GT(across_paper.x(), 0.0);
  EXPECT_GT(across_cross.x(), 2.0 * across_paper.x());
  // 5 cm ahead along the path: the same pitch command with or without it.
  const Vec3 along_paper = commandFor(paper, Vec3(0.05, 0, 0));
  const Vec3 along_cross = commandFor(cross, Vec3(0.05, 0, 0));
  EXPECT_LT(along_paper.y(), 0.0);
  EXPECT_NEAR(along_cross.y(), along_paper.y(), 0.05 * std::abs(along_paper.y()));
}

TEST(Mdnmpc, RejectsNonFiniteAndNonUnitStates) {
  VehicleParams v;
  Mdnmpc mpc(v, MdnmpcParams{});
  const auto traj = holdAt(Vec3(0, 0, 1));
  MdnmpcOutput out;
  MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &traj);
  in.state.w_B.x() = kNaN;
  EXPECT_EQ(mpc.step(0.0, in, &out), Status::kInvalidInput);
  expectSafe(v, out);
  EXPECT_EQ(out.thrust_N, Vec4::Constant(v.hoverThrustPerRotorN()));
  in = inputAt(v, Vec3(0, 0, 1), &traj);
  in.state.q_WB = Vec4(0.0, 0.0, 0.0, 0.0);
  EXPECT_EQ(mpc.step(0.0, in, &out), Status::kInvalidInput);
  expectSafe(v, out);
  in = inputAt(v, Vec3(0, 0, 1), &traj);
  EXPECT_EQ(mpc.step(kNaN, in, &out), Status::kInvalidInput);
  in.trajectory = nullptr;
  EXPECT_EQ(mpc.step(0.0, in, &out), Status::kNotReady);
  expectSafe(v, out);
}

TEST(Mdnmpc, BaselineIgnoresTheEstimateAndFullUsesIt) {
  VehicleParams v;
  MdnmpcParams base;
  base.use_disturbance_estimate = false;
  Mdnmpc full(v, MdnmpcParams{}), baseline(v, base);
  const auto traj = holdAt(Vec3(0, 0, 1));
  MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &traj);
  in.disturbance.f_ext_W = Vec3(0, 0, -2.0);  // pushed down by 2 N
  MdnmpcOutput a, b;
  ASSERT_EQ(full.step(0.0, in, &a), Status::kOk);
  ASSERT_EQ(baseline.step(0.0, in, &b), Status::kOk);
  // The full controller adds the 2 N in its reference and its model: at the end of the
  // horizon (rotor lag settled) the rotors carry 2 N more; u_0 leads by more (thrust lag).
  EXPECT_NEAR(full.solution().u.back().sum() - baseline.solution().u.back().sum(), 2.0, 0.05);
  EXPECT_GT(a.thrust_N.sum() - b.thrust_N.sum(), 2.0);
  EXPECT_LT((b.thrust_N - Vec4::Constant(v.hoverThrustPerRotorN())).norm(), 1e-5);
  // The baseline does not even look at the estimate; the full controller rejects a bad one.
  in.disturbance.f_ext_W.x() = kNaN;
  EXPECT_EQ(baseline.step(0.01, in, &b), Status::kOk);
  EXPECT_EQ(full.step(0.01, in, &a), Status::kInvalidInput);
  expectSafe(v, a);
}

TEST(Mdnmpc, BoundedFallbackThenSolverFailedThenRecovery) {
  VehicleParams v;
  MdnmpcParams p;
  p.solver = "ipopt";
  p.mpc.ipopt_max_wall_time_s = 30.0;
  p.mpc.fallback_max_steps = 3;
  Mdnmpc mpc(v, p);
  auto& ipopt = dynamic_cast<IpoptBackend&>(mpc.solver());
  const auto traj = holdAt(Vec3(0.3, 0, 1));
  MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &traj);
  MdnmpcOutput out;
  ASSERT_EQ(mpc.step(0.0, in, &out), Status::kOk);
  const MpcSolution good = mpc.solution();
  ipopt.setWallTimeLimit(0.0);  // every solve now times out
  for (int i = 1; i <= 3; ++i) {
    EXPECT_EQ(mpc.step(0.01 * i, in, &out), Status::kFallback) << i;
    EXPECT_EQ(out.solver_status, Status::kTimeout);
    EXPECT_EQ(out.fallback_steps, i);
    expectSafe(v, out);
  }
  // 30 ms into the old plan with dt = 50 ms: still its first input.
  EXPECT_LT((out.thrust_N - good.u[0]).norm(), 1e-12);
  EXPECT_EQ(mpc.step(0.04, in, &out), Status::kSolverFailed);
  expectSafe(v, out);
  EXPECT_EQ(out.thrust_N, Vec4::Constant(v.hoverThrustPerRotorN()));
  ipopt.setWallTimeLimit(30.0);
  EXPECT_EQ(mpc.step(0.05, in, &out), Status::kOk);
  EXPECT_EQ(out.fallback_steps, 0);
}

TEST(Mdnmpc, StepAllocatesNothingWithRti) {
  VehicleParams v;
  Mdnmpc mpc(v, MdnmpcParams{});
  const auto traj = holdAt(Vec3(0.5, 0, 1));
  MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &traj);
  MdnmpcOutput out;
  ASSERT_EQ(mpc.step(0.0, in, &out), Status::kOk);
  const long before = testing::allocationCount();
  for (int i = 1; i < 50; ++i) mpc.step(0.01 * i, in, &out);
  in.state.p_W.x() = kNaN;
  mpc.step(0.5, in, &out);
  EXPECT_EQ(testing::allocationCount(), before);
}

// 1000 random cases: NaN and wildly out-of-range states, random attitudes and rates, huge
// disturbance estimates, infeasible references (far away, violent polynomials), zero time
// limits for ipopt. Whatever the status, the command is finite and inside the rotor box.
TEST(Mdnmpc, FaultInjectionNeverYieldsABadCommand) {
  VehicleParams v;
  MdnmpcParams pr;
  MdnmpcParams pi;
  pi.solver = "ipopt";
  pi.mpc.ipopt_max_wall_time_s = 0.0;
  pi.mpc.fallback_max_steps = 2;
  Mdnmpc rti(v, pr), ipopt(v, pi);
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::uniform_int_distribution<int> kind(0, 9);
  auto wild = [&](double scale) { return Vec3(U(rng), U(rng), U(rng)) * scale; };
  const auto calm = holdAt(Vec3(0, 0, 1));
  const auto far = holdAt(Vec3(1e4, -1e4, 1e3));
  TrajectoryPiece violent;
  violent.duration_s = 1.0;
  violent.coeffs.setRandom();
  violent.coeffs *= 1e3;
  const PolynomialTrajectory wild_traj({violent}, 0.0, 0.3);
  int n_calm = 0, calm_ok = 0;
  for (int i = 0; i < 1000; ++i) {
    MdnmpcInput in = inputAt(v, Vec3(0, 0, 1), &calm);
    in.state.q_WB = Vec4(U(rng), U(rng), U(rng), U(rng)).normalized();
    in.state.w_B = wild(3.0);
    in.state.v_W = wild(2.0);
    const int k = kind(rng);
    switch (k) {
      case 0: in.state.p_W(i % 3) = kNaN; break;
      case 1: in.state.p_W = wild(1e6); in.state.v_W = wild(1e3); break;
      case 2: in.state.w_B = wild(1e3); break;
      case 3: in.state.thrust_N = Vec4(U(rng), U(rng), U(rng), U(rng)) * 1e3; break;
      case 4: in.state.q_WB *= 3.0; break;
      case 5: in.trajectory = &far; break;
      case 6: in.trajectory = &wild_traj; break;
      case 7: in.disturbance.f_ext_W = wild(1e3); in.disturbance.tau_ext_B = wild(10.0); break;
      case 8: in.disturbance.tau_ext_B(1) = std::numeric_limits<double>::infinity(); break;
      default: break;
    }
    Mdnmpc& mpc = (i % 10 == 0) ? ipopt : rti;
    MdnmpcOutput out;
    const Status s = mpc.step(0.01 * i, in, &out);
    if (&mpc == &rti && k == 9) {
      ++n_calm;
      if (s == Status::kOk) ++calm_ok;
    }
    ASSERT_TRUE(out.thrust_N.allFinite()) << "case " << i;
    ASSERT_GE(out.thrust_N.minCoeff(), v.rotor_thrust_min_N) << "case " << i;
    ASSERT_LE(out.thrust_N.maxCoeff(), v.rotor_thrust_max_N) << "case " << i;
    ASSERT_TRUE(out.rate.w_des_B.allFinite() && out.rate.w_dot_des_B.allFinite()) << "case " << i;
    ASSERT_TRUE(std::isfinite(out.rate.collective_thrust_N)) << "case " << i;
  }
  // The injection does not just reject everything: states with a finite, merely unusual
  // attitude and rates between the faults (any tilt, up to 3 rad/s) are mostly solved.
  EXPECT_GT(n_calm, 50);
  EXPECT_GT(calm_ok, 0.75 * n_calm);
}

}  // namespace
}  // namespace dapcf
