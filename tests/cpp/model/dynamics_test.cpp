#include "dapcf/model/dynamics.hpp"

#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

VehicleParams params() { return VehicleParams{}; }

StateVector hoverState(const QuadrotorModel& m) {
  return VehicleState::hover(Vec3(1, 2, 3), m.params().hoverThrustPerRotorN()).toVector();
}

StateVector randomState(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  StateVector x;
  for (int i = 0; i < kNx; ++i) x(i) = u(rng);
  x.segment<4>(sx::kQ).normalize();
  for (int i = 0; i < 4; ++i) x(sx::kT + i) = 2.6 + u(rng);
  x.segment<3>(sx::kW) *= 3.0;
  x.segment<3>(sx::kV) *= 2.0;
  return x;
}

TEST(Dynamics, HoverIsAnEquilibrium) {
  QuadrotorModel m(params());
  const StateVector x = hoverState(m);
  const InputVector u = x.segment<4>(sx::kT);
  const StateVector xd = m.derivative(x, u, ExternalWrench{});
  EXPECT_LT(xd.norm(), 1e-12);
  StateVector xn = x;
  for (int i = 0; i < 10000; ++i) xn = m.rk4Step(xn, u, ExternalWrench{}, 1e-3);
  EXPECT_LT((xn - x).norm(), 1e-9);
}

TEST(Dynamics, FreeFallWithRotorsAtZeroThrust) {
  QuadrotorModel m(params());
  StateVector x = VehicleState::hover(Vec3::Zero(), 0.0).toVector();
  const InputVector u = InputVector::Zero();
  const double dt = 1e-3;
  for (int i = 0; i < 1000; ++i) x = m.rk4Step(x, u, ExternalWrench{}, dt);
  // Drag opposes the fall: z slightly above the vacuum value −g t²/2, vz above −g t.
  const double g = m.params().gravity_m_s2;
  const double kz = m.params().rotor_drag_kg_s.z() / m.params().mass_kg;
  const double vz = -g / kz * (1.0 - std::exp(-kz * 1.0));
  const double z = -g / kz * (1.0 - (1.0 - std::exp(-kz * 1.0)) / kz);
  EXPECT_NEAR(x(sx::kV + 2), vz, 1e-9);
  EXPECT_NEAR(x(sx::kP + 2), z, 1e-9);
  EXPECT_GT(x(sx::kV + 2), -g);
}

TEST(Dynamics, TorqueFreeTumblingConservesMomentumAndEnergy) {
  VehicleParams p = params();
  p.rotor_drag_kg_s.setZero();
  QuadrotorModel m(p);
  StateVector x = VehicleState::hover(Vec3::Zero(), 0.0).toVector();
  x.segment<3>(sx::kW) = Vec3(3.0, -2.0, 5.0);
  const Mat3 J = p.inertia_kg_m2.asDiagonal();
  auto momentumW = [&](const StateVector& s) {
    return Vec3(rotationFromWxyz<double>(Vec4(s.segment<4>(sx::kQ))) * (J * s.segment<3>(sx::kW)));
  };
  auto energy = [&](const StateVector& s) {
    const Vec3 w = s.segment<3>(sx::kW);
    return 0.5 * w.dot(J * w);
  };
  const Vec3 L0 = momentumW(x);
  const double E0 = energy(x);
  for (int i = 0; i < 5000; ++i) x = m.rk4Step(x, InputVector::Zero(), ExternalWrench{}, 1e-3);
  EXPECT_LT((momentumW(x) - L0).norm(), 1e-8 * L0.norm());
  EXPECT_NEAR(energy(x), E0, 1e-8 * E0);
  EXPECT_GT((x.segment<3>(sx::kW) - Vec3(3.0, -2.0, 5.0)).norm(), 0.1);  // it did tumble
}

// Raising one rotor's thrust must roll/pitch/yaw the vehicle as M_t says: rotor 0 is
// front-right (+x, −y), yaw sign −1.
TEST(Dynamics, SingleRotorThrustStepSigns) {
  QuadrotorModel m(params());
  const StateVector x = hoverState(m);
  const struct { int rotor; double roll, pitch, yaw; } cases[] = {
      {0, -1, -1, -1},  // FR: right side up → roll −; front up → pitch − (nose up is a −y rotation)
      {1, +1, +1, -1},  // RL
      {2, +1, -1, +1},  // FL
      {3, -1, +1, +1},  // RR
  };
  for (const auto& c : cases) {
    StateVector xs = x;
    xs(sx::kT + c.rotor) += 0.5;
    const StateVector xd = m.derivative(xs, xs.segment<4>(sx::kT), ExternalWrench{});
    const Vec3 wd = xd.segment<3>(sx::kW);
    EXPECT_EQ(wd.x() > 0 ? 1 : -1, c.roll) << "rotor " << c.rotor;
    EXPECT_EQ(wd.y() > 0 ? 1 : -1, c.pitch) << "rotor " << c.rotor;
    EXPECT_EQ(wd.z() > 0 ? 1 : -1, c.yaw) << "rotor " << c.rotor;
    EXPECT_GT(xd(sx::kV + 2), 0.0);
  }
}

TEST(Dynamics, ExternalWrenchEntersAsInEquations1And3) {
  QuadrotorModel m(params());
  const StateVector x = hoverState(m);
  ExternalWrench w;
  w.f_ext_W = Vec3(1.05, -2.1, 0.0);
  w.tau_ext_B = Vec3(0.0, 0.0, 5.44e-3);
  const StateVector xd = m.derivative(x, x.segment<4>(sx::kT), w);
  EXPECT_NEAR(xd(sx::kV + 0), 1.0, 1e-12);
  EXPECT_NEAR(xd(sx::kV + 1), -2.0, 1e-12);
  EXPECT_NEAR(xd(sx::kW + 2), 1.0, 1e-12);
}

TEST(Dynamics, RotorDragOpposesBodyVelocity) {
  QuadrotorModel m(params());
  StateVector x = hoverState(m);
  x.segment<3>(sx::kV) = Vec3(2.0, 0.0, 0.0);
  const StateVector xd = m.derivative(x, x.segment<4>(sx::kT), ExternalWrench{});
  EXPECT_NEAR(xd(sx::kV), -0.48 * 2.0 / 1.05, 1e-12);
}

TEST(Dynamics, ThrustLagIsFirstOrder) {
  QuadrotorModel m(params());
  StateVector x = hoverState(m);
  InputVector u = x.segment<4>(sx::kT);
  u(0) += 1.0;
  const double t0 = x(sx::kT);
  for (int i = 0; i < 35; ++i) x = m.rk4Step(x, u, ExternalWrench{}, 1e-3);  // one σ
  EXPECT_NEAR(x(sx::kT) - t0, 1.0 - std::exp(-1.0), 1e-6);
}

void expectJacobiansMatchFiniteDifferences(const VehicleParams& p) {
  QuadrotorModel m(p);
  std::mt19937_64 rng(7);
  ExternalWrench w;
  w.f_ext_W = Vec3(0.3, -0.2, 0.5);
  w.tau_ext_B = Vec3(0.01, 0.02, -0.01);
  for (int trial = 0; trial < 20; ++trial) {
    const StateVector x = randomState(rng);
    InputVector u;
    for (int i = 0; i < 4; ++i) u(i) = 2.0 + 0.3 * i;
    StateMatrix A;
    InputMatrix B;
    m.jacobians(x, u, w, &A, &B);
    const double h = 1e-6;
    for (int j = 0; j < kNx; ++j) {
      StateVector xp = x, xm = x;
      xp(j) += h;
      xm(j) -= h;
      const StateVector fd = (m.derivative(xp, u, w) - m.derivative(xm, u, w)) / (2 * h);
      EXPECT_LT((fd - A.col(j)).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + fd.norm())) << "column " << j;
    }
    for (int j = 0; j < kNu; ++j) {
      InputVector up = u, um = u;
      up(j) += h;
      um(j) -= h;
      const StateVector fd = (m.derivative(x, up, w) - m.derivative(x, um, w)) / (2 * h);
      EXPECT_LT((fd - B.col(j)).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + fd.norm())) << "input " << j;
    }
    // Discrete RK4 map, renormalisation included.
    StateVector xn;
    StateMatrix Ad;
    InputMatrix Bd;
    const double dt = 0.05;
    m.rk4StepWithJacobians(x, u, w, dt, &xn, &Ad, &Bd);
    EXPECT_LT((xn - m.rk4Step(x, u, w, dt)).norm(), 1e-14);
    for (int j = 0; j < kNx; ++j) {
      StateVector xp = x, xm = x;
      xp(j) += h;
      xm(j) -= h;
      const StateVector fd = (m.rk4Step(xp, u, w, dt) - m.rk4Step(xm, u, w, dt)) / (2 * h);
      EXPECT_LT((fd - Ad.col(j)).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + fd.norm())) << "discrete column " << j;
    }
    for (int j = 0; j < kNu; ++j) {
      InputVector up = u, um = u;
      up(j) += h;
      um(j) -= h;
      const StateVector fd = (m.rk4Step(x, up, w, dt) - m.rk4Step(x, um, w, dt)) / (2 * h);
      EXPECT_LT((fd - Bd.col(j)).cwiseAbs().maxCoeff(), 1e-6 * (1.0 + fd.norm())) << "discrete input " << j;
    }
  }
}

TEST(Dynamics, JacobiansMatchFiniteDifferencesThrustLag) { expectJacobiansMatchFiniteDifferences(params()); }

TEST(Dynamics, JacobiansMatchFiniteDifferencesSpeedLag) {
  VehicleParams p = params();
  p.motor_model = MotorModel::kSpeedLag;
  expectJacobiansMatchFiniteDifferences(p);
}

TEST(Dynamics, StepsAllocateNothing) {
  QuadrotorModel m(params());
  StateVector x = hoverState(m);
  const InputVector u = x.segment<4>(sx::kT);
  StateVector xn;
  StateMatrix Ad;
  InputMatrix Bd;
  const long before = testing::allocationCount();
  for (int i = 0; i < 100; ++i) {
    x = m.rk4Step(x, u, ExternalWrench{}, 1e-3);
    m.rk4StepWithJacobians(x, u, ExternalWrench{}, 0.05, &xn, &Ad, &Bd);
  }
  EXPECT_EQ(testing::allocationCount(), before);
}

}  // namespace
}  // namespace dapcf
