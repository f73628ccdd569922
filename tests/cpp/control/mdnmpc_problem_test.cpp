// The OCP definition: parameter validation, zero cost at hover, the quaternion error (sign,
// double cover, monotonicity), exact derivatives against finite differences, sub-stepping.
#include <gtest/gtest.h>

#include <random>

#include "dapcf/control/mdnmpc_problem.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

ReferenceState hoverRef(const VehicleParams& v, const Vec3& p) {
  ReferenceState r;
  r.p_W = p;
  r.q_WB = Vec4(1, 0, 0, 0);
  r.v_W.setZero();
  r.w_B.setZero();
  r.thrust_N.setConstant(v.hoverThrustPerRotorN());
  return r;
}

StateVector randomState(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  StateVector x;
  for (int i = 0; i < kNx; ++i) x(i) = n(rng);
  x.segment<4>(sx::kQ).normalize();
  x.segment<4>(sx::kT) = x.segment<4>(sx::kT).cwiseAbs() + Vec4::Constant(1.0);
  return x;
}

TEST(MpcParams, ValidateNamesTheField) {
  auto expectField = [](MpcParams p, const std::string& field) {
    try {
      p.validate();
      ADD_FAILURE() << "no error for " << field;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.field(), field);
    }
  };
  MpcParams ok;
  EXPECT_NO_THROW(ok.validate());
  MpcParams p = ok;
  p.horizon_steps = 0;
  expectField(p, "horizon_steps");
  p = ok;
  p.dt_s = 0.0;
  expectField(p, "dt_s");
  p = ok;
  p.rk4_substeps = 0;
  expectField(p, "rk4_substeps");
  p = ok;
  p.q_input(2) = 0.0;
  expectField(p, "q_input");
  p = ok;
  p.q_position(0) = -1.0;
  expectField(p, "q_position");
  p = ok;
  p.ipopt_max_wall_time_s = kNaN;
  expectField(p, "ipopt_max_wall_time_s");
  p = ok;
  p.fallback_max_steps = -1;
  expectField(p, "fallback_max_steps");
}

TEST(MdnmpcProblem, DefaultsAreTableII) {
  MpcParams p;
  EXPECT_EQ(p.horizon_steps, 20);
  EXPECT_DOUBLE_EQ(p.dt_s, 0.05);
  EXPECT_EQ(p.q_position, Vec3(300, 300, 800));
  EXPECT_EQ(p.q_attitude, Vec4::Constant(20));
  EXPECT_EQ(p.q_thrust, Vec4::Constant(0.5));
  EXPECT_EQ(p.q_input, Vec4::Constant(1));
  EXPECT_EQ(p.q_cross_track, 0.0);  // the cross-track weight is off: Q_p in the world frame
  VehicleParams v;
  MdnmpcProblem prob(p, v);
  EXPECT_EQ(prob.inputLower(), InputVector::Constant(v.rotor_thrust_min_N));
  EXPECT_EQ(prob.inputUpper(), InputVector::Constant(v.rotor_thrust_max_N));
  EXPECT_DOUBLE_EQ(prob.yawRateMax(), v.yaw_rate_max_rad_s);
}

TEST(MdnmpcProblem, HoverCostsNothingAndOffsetsCostTheirWeight) {
  VehicleParams v;
  MdnmpcProblem prob(MpcParams{}, v);
  const Vec3 p(1, 2, 3);
  const StateVector x = VehicleState::hover(p, v.hoverThrustPerRotorN()).toVector();
  EXPECT_DOUBLE_EQ(prob.stateCost(x, hoverRef(v, p)), 0.0);
  const InputVector u = InputVector::Constant(v.hoverThrustPerRotorN());
  EXPECT_DOUBLE_EQ(prob.inputCost(u, u), 0.0);
  StateVector y = x;
  y(sx::kP + 2) += 0.1;  // 0.1 m high: Q_p,z = 800 → 8
  EXPECT_NEAR(prob.stateCost(y, hoverRef(v, p)), 800 * 0.01, 1e-12);
  EXPECT_NEAR(prob.inputCost(u + InputVector(0.5, 0, 0, 0), u), 0.25, 1e-12);
}

TEST(MdnmpcProblem, CrossTrackWeightTakesOnlyTheErrorAcrossThePath) {
  VehicleParams v;
  MpcParams p;
  p.q_cross_track = 5000.0;
  MdnmpcProblem prob(p, v);
  const Vec3 c(1, 2, 3);
  const StateVector x = VehicleState::hover(c, v.hoverThrustPerRotorN()).toVector();
  ReferenceState ref = hoverRef(v, c);
  auto costOf = [&](const Vec3& e, const ReferenceState& r) {
    StateVector y = x;
    y.segment<3>(sx::kP) += e;
    return prob.stateCost(y, r);
  };
  // Travel along +x: across is y; along (x) and vertical (z) keep Table II's weights.
  ref.cross_track_W = Vec3(0, 1, 0);
  EXPECT_NEAR(costOf(Vec3(0, 0.1, 0), ref), 5000 * 0.01, 1e-9);
  EXPECT_NEAR(costOf(Vec3(0.1, 0, 0), ref), 300 * 0.01, 1e-9);
  EXPECT_NEAR(costOf(Vec3(0, 0, 0.1), ref), 800 * 0.01, 1e-9);
  // Travel along the diagonal: the error across it, not world y, gets the weight.
  ref.cross_track_W = Vec3(-1, 1, 0) / std::sqrt(2.0);
  EXPECT_NEAR(costOf(Vec3(-0.1, 0.1, 0) / std::sqrt(2.0), ref), 5000 * 0.01, 1e-9);
  EXPECT_NEAR(costOf(Vec3(0.1, 0.1, 0) / std::sqrt(2.0), ref), 300 * 0.01, 1e-9);
  // No direction known (or the weight off): the world-frame Q_p of Table II.
  ref.cross_track_W.setZero();
  EXPECT_NEAR(costOf(Vec3(0, 0.1, 0), ref), 300 * 0.01, 1e-9);
  ref.cross_track_W = Vec3(0, 1, 0);
  MdnmpcProblem paper(MpcParams{}, v);
  StateVector y = x;
  y(sx::kP + 1) += 0.1;
  EXPECT_NEAR(paper.stateCost(y, ref), 300 * 0.01, 1e-9);
}

TEST(MdnmpcProblem, QuaternionErrorSignDoubleCoverAndMonotonicity) {
  VehicleParams v;
  MdnmpcProblem prob(MpcParams{}, v);
  const ReferenceState ref = hoverRef(v, Vec3::Zero());
  StateVector x = VehicleState::hover(Vec3::Zero(), v.hoverThrustPerRotorN()).toVector();
  const double th = 0.4;
  x.segment<4>(sx::kQ) = quatFromRotationVector(Vec3(th, 0, 0));
  ResidualVector y;
  prob.residual(x, ref, &y);
  // q_ref ⊗ q⁻¹ with q_ref = identity is the inverse rotation: −θ about x.
  EXPECT_NEAR(y(3), std::cos(th / 2) - 1.0, 1e-12);
  EXPECT_NEAR(y(4), -std::sin(th / 2), 1e-12);
  EXPECT_NEAR(y(5), 0.0, 1e-12);
  EXPECT_NEAR(y(6), 0.0, 1e-12);
  StateVector xm = x;
  xm.segment<4>(sx::kQ) *= -1.0;
  EXPECT_NEAR(prob.stateCost(xm, ref), prob.stateCost(x, ref), 1e-12);
  double last = -1.0;
  for (double a = 0.0; a < M_PI; a += 0.1) {
    x.segment<4>(sx::kQ) = quatFromRotationVector(Vec3(0, a, 0));
    const double c = prob.stateCost(x, ref);
    EXPECT_GT(c, last);
    last = c;
  }
}

TEST(MdnmpcProblem, CostDerivativesMatchFiniteDifferences) {
  VehicleParams v;
  MpcParams p;
  p.q_cross_track = 4000.0;  // on the nodes that carry a direction (every third)
  MdnmpcProblem prob(p, v);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    StateVector x = randomState(rng);
    ReferenceState ref = hoverRef(v, Vec3(0.3, -0.2, 1.0));
    ref.q_WB = quatFromRotationVector(Vec3(0.1, -0.2, 0.3 * trial));
    if (trial % 3 == 0) ref.cross_track_W = Vec3(std::cos(0.7 * trial), std::sin(0.7 * trial), 0.0);
    if (trial % 2) x(sx::kW + 2) = 3.0;  // yaw-rate bound violated: penalty active
    StateVector g;
    StateMatrix H;
    const double c = prob.stateCostDerivatives(x, ref, true, &g, &H);
    EXPECT_NEAR(c, prob.stateCost(x, ref, true), 1e-9 * (1 + c));
    const double h = 1e-6;
    for (int i = 0; i < kNx; ++i) {
      StateVector xp = x, xm = x;
      xp(i) += h;
      xm(i) -= h;
      const double fd = (prob.stateCost(xp, ref) - prob.stateCost(xm, ref)) / (2 * h);
      EXPECT_NEAR(g(i), fd, 1e-5 * (1 + std::abs(fd))) << "entry " << i;
      StateVector gp, gm;
      StateMatrix Hd;
      prob.stateCostDerivatives(xp, ref, true, &gp, &Hd);
      prob.stateCostDerivatives(xm, ref, true, &gm, &Hd);
      const StateVector col = (gp - gm) / (2 * h);
      EXPECT_LT((H.col(i) - col).cwiseAbs().maxCoeff(), 1e-4 * (1 + col.cwiseAbs().maxCoeff())) << "column " << i;
    }
  }
}

TEST(MdnmpcProblem, YawRatePenaltyOnlyBeyondTheBound) {
  VehicleParams v;
  MpcParams p;
  MdnmpcProblem prob(p, v);
  const ReferenceState ref = hoverRef(v, Vec3::Zero());
  StateVector x = VehicleState::hover(Vec3::Zero(), v.hoverThrustPerRotorN()).toVector();
  x(sx::kW + 2) = 1.9;
  EXPECT_NEAR(prob.stateCost(x, ref), 1.9 * 1.9 * p.q_rate.z(), 1e-12);
  x(sx::kW + 2) = -2.5;
  EXPECT_NEAR(prob.stateCost(x, ref), 2.5 * 2.5 * p.q_rate.z() + p.yaw_rate_penalty * 0.25, 1e-9);
  EXPECT_NEAR(prob.stateCost(x, ref, false), 2.5 * 2.5 * p.q_rate.z(), 1e-12);
}

TEST(MdnmpcProblem, SubstepJacobiansMatchFiniteDifferences) {
  VehicleParams v;
  MpcParams p;
  p.rk4_substeps = 3;
  MdnmpcProblem prob(p, v);
  MdnmpcProblem single(MpcParams{}, v);
  std::mt19937 rng(3);
  ExternalWrench w;
  w.f_ext_W = Vec3(0.3, -0.5, 0.2);
  w.tau_ext_B = Vec3(0.01, 0.0, -0.02);
  const StateVector x = randomState(rng);
  const InputVector u(2.0, 3.0, 2.5, 3.5);
  StateVector xn;
  StateMatrix A;
  InputMatrix B;
  prob.discreteStep(x, u, w, &xn, &A, &B);
  EXPECT_LT((xn - prob.discreteStep(x, u, w)).norm(), 1e-14);
  // Three sub-steps of dt/3 differ from one step of dt (so sub-stepping is really applied);
  // they stay close, though not very (dt = 50 ms is 1.4 thrust-lag time constants σ).
  const double diff = (xn - single.discreteStep(x, u, w)).norm();
  EXPECT_GT(diff, 1e-6);
  EXPECT_LT(diff, 0.5);
  const double h = 1e-6;
  for (int i = 0; i < kNx; ++i) {
    StateVector xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    const StateVector col = (prob.discreteStep(xp, u, w) - prob.discreteStep(xm, u, w)) / (2 * h);
    EXPECT_LT((A.col(i) - col).cwiseAbs().maxCoeff(), 1e-6) << "state column " << i;
  }
  for (int i = 0; i < kNu; ++i) {
    InputVector up = u, um = u;
    up(i) += h;
    um(i) -= h;
    const StateVector col = (prob.discreteStep(x, up, w) - prob.discreteStep(x, um, w)) / (2 * h);
    EXPECT_LT((B.col(i) - col).cwiseAbs().maxCoeff(), 1e-6) << "input column " << i;
  }
}

TEST(MdnmpcProblem, DiscreteStepHessianMatchesFiniteDifferencesOfTheJacobian) {
  // ∇²(μᵀ f_d) against central differences of the exact gradient [A B]ᵀμ, for both motor laws.
  for (MotorModel motor : {MotorModel::kThrustLag, MotorModel::kSpeedLag}) {
    VehicleParams v;
    v.motor_model = motor;
    MdnmpcProblem prob(MpcParams{}, v);
    std::mt19937 rng(5);
    std::normal_distribution<double> n(0.0, 1.0);
    ExternalWrench w;
    w.f_ext_W = Vec3(0.4, -0.2, 0.3);
    w.tau_ext_B = Vec3(0.01, -0.02, 0.005);
    for (int trial = 0; trial < 5; ++trial) {
      const StateVector x = randomState(rng);
      const InputVector u(2.0 + 0.5 * trial, 3.0, 2.5, 3.5);
      StateVector mu;
      for (int i = 0; i < kNx; ++i) mu(i) = n(rng);
      MdnmpcProblem::StageHessian H;
      ASSERT_TRUE(prob.discreteStepHessian(x, u, w, mu, &H));
      auto grad = [&](const StateVector& xx, const InputVector& uu) {
        StateVector xn;
        StateMatrix A;
        InputMatrix B;
        prob.discreteStep(xx, uu, w, &xn, &A, &B);
        Eigen::Matrix<double, kNx + kNu, 1> g;
        g << A.transpose() * mu, B.transpose() * mu;
        return g;
      };
      const double h = 1e-6;
      for (int i = 0; i < kNx + kNu; ++i) {
        StateVector xp = x, xm = x;
        InputVector up = u, um = u;
        if (i < kNx) {
          xp(i) += h;
          xm(i) -= h;
        } else {
          up(i - kNx) += h;
          um(i - kNx) -= h;
        }
        const Eigen::Matrix<double, kNx + kNu, 1> col = (grad(xp, up) - grad(xm, um)) / (2 * h);
        EXPECT_LT((H.col(i) - col).cwiseAbs().maxCoeff(), 1e-5 * (1 + col.cwiseAbs().maxCoeff()))
            << "motor " << static_cast<int>(motor) << " trial " << trial << " column " << i;
      }
    }
  }
  MpcParams sub;
  sub.rk4_substeps = 2;
  MdnmpcProblem prob2(sub, VehicleParams{});
  MdnmpcProblem::StageHessian H;
  EXPECT_FALSE(prob2.discreteStepHessian(StateVector::Zero(), InputVector::Ones(), ExternalWrench{},
                                         StateVector::Ones(), &H));
}

TEST(MdnmpcProblem, TrajectoryCostSumsStagesAndSkipsYawPenaltyAtNodeZero) {
  VehicleParams v;
  MpcParams p;
  p.horizon_steps = 3;
  MdnmpcProblem prob(p, v);
  MpcReference ref;
  ref.resize(3);
  for (auto& s : ref.states) s = hoverRef(v, Vec3::Zero());
  for (auto& u : ref.inputs) u.setConstant(v.hoverThrustPerRotorN());
  std::vector<StateVector> x(4, VehicleState::hover(Vec3::Zero(), v.hoverThrustPerRotorN()).toVector());
  std::vector<InputVector> u(ref.inputs);
  x[0](sx::kW + 2) = 3.0;  // node 0 is x̂: its yaw penalty is a constant the solvers drop
  x[2](sx::kP) = 0.1;
  u[1](0) += 1.0;
  EXPECT_NEAR(prob.trajectoryCost(x, u, ref), 9.0 * p.q_rate.z() + 300 * 0.01 + 1.0, 1e-9);
}

}  // namespace
}  // namespace dapcf
