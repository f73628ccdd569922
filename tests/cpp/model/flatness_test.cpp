#include "dapcf/model/flatness.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/quaternion.hpp"
#include "dapcf/model/dynamics.hpp"

namespace dapcf {
namespace {

// Circle of radius r at angular rate wc: flat output and its derivatives at time t.
FlatOutput circle(double t, double r, double wc, double yaw_rate = 0.0) {
  FlatOutput f;
  f.t_s = t;
  const double c = std::cos(wc * t), s = std::sin(wc * t);
  f.p = Vec3(r * c, r * s, 1.0);
  f.v = Vec3(-r * wc * s, r * wc * c, 0.0);
  f.a = Vec3(-r * wc * wc * c, -r * wc * wc * s, 0.0);
  f.j = Vec3(r * std::pow(wc, 3) * s, -r * std::pow(wc, 3) * c, 0.0);
  f.s = Vec3(r * std::pow(wc, 4) * c, r * std::pow(wc, 4) * s, 0.0);
  f.yaw = 0.3 + yaw_rate * t;
  f.yaw_rate = yaw_rate;
  f.yaw_acc = 0.0;
  return f;
}

TEST(Flatness, HoverGivesLevelAttitudeAndEqualThrusts) {
  VehicleParams p;
  DifferentialFlatness flat(p);
  FlatOutput f;
  f.t_s = 0;
  f.p = Vec3(0, 0, 1);
  f.v = f.a = f.j = f.s = Vec3::Zero();
  f.yaw = f.yaw_rate = f.yaw_acc = 0.0;
  ReferenceState r;
  ASSERT_TRUE(flat.compute(f, &r));
  EXPECT_LT((r.q_WB - Vec4(1, 0, 0, 0)).norm(), 1e-12);
  EXPECT_LT((r.thrust_N - Vec4::Constant(p.hoverThrustPerRotorN())).norm(), 1e-9);
  EXPECT_LT(r.w_B.norm(), 1e-12);
}

// The reference must be a solution of the model: feeding its thrusts and attitude into
// derivative() reproduces the reference acceleration and angular acceleration, and ω, ω̇
// agree with finite differences of the attitude in time. With drag this only holds if the
// flat map accounts for R Γ Rᵀ v.
TEST(Flatness, ReferenceIsConsistentWithTheModelIncludingDrag) {
  VehicleParams p;
  DifferentialFlatness flat(p);
  QuadrotorModel model(p);
  const Vec3 f_ext(0.2, -0.1, 0.3);
  for (double t : {0.0, 0.7, 1.9}) {
    const FlatOutput f = circle(t, 2.0, 1.2, 0.4);
    ReferenceState r;
    ASSERT_TRUE(flat.compute(f, &r, f_ext));
    StateVector x = r.toStateVector();
    ExternalWrench w;
    w.f_ext_W = f_ext;
    const StateVector xd = model.derivative(x, r.thrust_N, w);
    EXPECT_LT((xd.segment<3>(sx::kV) - f.a).norm(), 1e-8) << t;
    EXPECT_LT((xd.segment<3>(sx::kW) - r.w_dot_B).norm(), 1e-7) << t;

    const double h = 1e-5;
    ReferenceState rp, rm;
    ASSERT_TRUE(flat.compute(circle(t + h, 2.0, 1.2, 0.4), &rp, f_ext));
    ASSERT_TRUE(flat.compute(circle(t - h, 2.0, 1.2, 0.4), &rm, f_ext));
    const Mat3 R = rotationFromWxyz<double>(r.q_WB);
    const Mat3 Rd = (rotationFromWxyz<double>(rp.q_WB) - rotationFromWxyz<double>(rm.q_WB)) / (2 * h);
    EXPECT_LT((vee(R.transpose() * Rd) - r.w_B).norm(), 1e-6);
    EXPECT_LT(((rp.w_B - rm.w_B) / (2 * h) - r.w_dot_B).norm(), 1e-5);
    // Heading ψ: x_C = [cos ψ, sin ψ, 0] lies in the x_B–z_B plane, so y_B ⟂ x_C.
    EXPECT_NEAR(R.col(1).dot(Vec3(std::cos(f.yaw), std::sin(f.yaw), 0.0)), 0.0, 1e-12);
    EXPECT_GT(R.col(0).dot(Vec3(std::cos(f.yaw), std::sin(f.yaw), 0.0)), 0.9);
  }
}

TEST(Flatness, RejectsNonFiniteAndFreeFall) {
  DifferentialFlatness flat{VehicleParams{}};
  FlatOutput f = circle(0, 1, 1);
  ReferenceState r;
  f.a(0) = kNaN;
  EXPECT_FALSE(flat.compute(f, &r));
  f = circle(0, 1, 1);
  f.v.setZero();
  f.a = Vec3(0, 0, -9.81);
  EXPECT_FALSE(flat.compute(f, &r));
}

}  // namespace
}  // namespace dapcf
