#include "dapcf/estimation/force_observer.hpp"

#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/model/allocation.hpp"

namespace dapcf {
namespace {

constexpr double kFs = 500.0;

// Accelerometer reading consistent with paper eq. (1) for the given rotor speeds, attitude,
// velocity and external force: a_meas = Rᵀ(ξ̈ − g), m ξ̈ = T z_B − R Γ Rᵀ v + m g + f_ext.
ForceObserverInput consistent(const VehicleParams& vp, const Vec4& rpm, const Vec4& q, const Vec3& v,
                              const Vec3& f_ext_W) {
  const Allocation alloc(vp);
  const Mat3 R = rotationFromWxyz<double>(q);
  const Vec3 g(0, 0, -vp.gravity_m_s2);
  const double T = alloc.thrustFromRpm(rpm).sum();
  const Vec3 acc = (T * R.col(2) - R * vp.rotor_drag_kg_s.asDiagonal() * R.transpose() * v + vp.mass_kg * g + f_ext_W) /
                   vp.mass_kg;
  ForceObserverInput in;
  in.specific_force_B = R.transpose() * (acc - g);
  in.rpm = rpm;
  in.q_WB = q;
  in.v_W = v;
  return in;
}

Vec4 hoverRpm(const VehicleParams& vp) { return Allocation(vp).rpmFromThrust(Vec4::Constant(vp.hoverThrustPerRotorN())); }

TEST(ForceObserver, RecoversTheForceOfEquationOneForAnyAttitudeAndVelocity) {
  const VehicleParams vp;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    ForceObserver obs(vp, ForceObserverParams{}, kFs);
    const Vec4 q = quatFromRotationVector(Vec3(0.5 * u(rng), 0.5 * u(rng), 3.0 * u(rng)));
    const Vec3 v(3 * u(rng), 3 * u(rng), u(rng));  // drag of up to ~1.5 N: a missing term fails
    const Vec3 f(2 * u(rng), 2 * u(rng), 2 * u(rng));
    const Vec4 rpm = hoverRpm(vp) + 1500.0 * Vec4(u(rng), u(rng), u(rng), u(rng));
    const ForceObserverInput in = consistent(vp, rpm, q, v, f);
    ForceObserverOutput out;
    for (int k = 0; k < 10; ++k) ASSERT_EQ(obs.step(in, &out), Status::kOk);
    EXPECT_LT((out.f_ext_W - f).norm(), 1e-9) << "trial " << trial;
    EXPECT_NEAR(out.thrust_f_N, Allocation(vp).thrustFromRpm(rpm).sum(), 1e-9);
  }
}

TEST(ForceObserver, PushAlongPlusYGivesPlusYInAYawedVehicle) {
  const VehicleParams vp;
  ForceObserver obs(vp, ForceObserverParams{}, kFs);
  const Vec4 q = quatFromRotationVector(Vec3(0, 0, M_PI / 2));  // body x points along world +y
  ForceObserverOutput out;
  obs.step(consistent(vp, hoverRpm(vp), q, Vec3::Zero(), Vec3::Zero()), &out);
  for (int k = 0; k < 200; ++k) obs.step(consistent(vp, hoverRpm(vp), q, Vec3::Zero(), Vec3(0, 1.0, 0)), &out);
  EXPECT_NEAR(out.f_ext_W.y(), 1.0, 1e-6);
  EXPECT_NEAR(out.f_ext_W.x(), 0.0, 1e-6);
  EXPECT_NEAR(out.f_ext_W.z(), 0.0, 1e-6);
}

TEST(ForceObserver, StepSettlesWithinFivePercentAtTheFilterSettlingTime) {
  const VehicleParams vp;
  ForceObserverParams p;
  p.cutoff_hz = 10.0;
  const double ts = butterworthSettlingTime5pct(p.cutoff_hz);  // 46.6 ms
  for (int axis = 0; axis < 3; ++axis) {
    ForceObserver obs(vp, p, kFs);
    const Vec4 q = quatFromRotationVector(Vec3(0.1, -0.2, 0.3));
    const Vec3 v(1.0, -0.5, 0.2);
    Vec3 f = Vec3::Zero();
    ForceObserverOutput out;
    for (int k = 0; k < 50; ++k) obs.step(consistent(vp, hoverRpm(vp), q, v, f), &out);
    f(axis) = 1.0;
    double last_outside = -1.0;
    for (int k = 0; k < 250; ++k) {
      obs.step(consistent(vp, hoverRpm(vp), q, v, f), &out);
      if ((out.f_ext_W - f).norm() > 0.05) last_outside = k / kFs;
    }
    EXPECT_LE(last_outside, ts + 1.0 / kFs) << "axis " << axis;
    EXPECT_GE(last_outside, ts - 2.0 / kFs) << "axis " << axis;  // and not faster than H allows
    EXPECT_LT((out.f_ext_W - f).norm(), 1e-6);
  }
}

TEST(ForceObserver, ClampsRejectsNonFiniteAndSubtractsOffset) {
  const VehicleParams vp;
  ForceObserverParams p;
  p.max_force_N = 5.0;
  ForceObserver obs(vp, p, kFs);
  const Vec4 q(1, 0, 0, 0);
  ForceObserverOutput out;
  EXPECT_EQ(obs.step(consistent(vp, hoverRpm(vp), q, Vec3::Zero(), Vec3(30, 0, 0)), &out), Status::kSaturated);
  EXPECT_NEAR(out.f_ext_W.norm(), 5.0, 1e-9);
  EXPECT_GT(out.f_ext_W.x(), 0.0);
  EXPECT_NEAR(out.f_ext_raw_B.x(), 30.0, 1e-9);

  ForceObserverInput bad = consistent(vp, hoverRpm(vp), q, Vec3::Zero(), Vec3::Zero());
  bad.rpm(2) = kNaN;
  ForceObserverOutput held;
  EXPECT_EQ(obs.step(bad, &held), Status::kInvalidInput);
  EXPECT_TRUE(held.f_ext_W.isApprox(out.f_ext_W));
  bad = consistent(vp, hoverRpm(vp), q, Vec3::Zero(), Vec3::Zero());
  bad.q_WB.setZero();
  EXPECT_EQ(obs.step(bad, &held), Status::kInvalidInput);

  obs.reset();
  obs.setOffsetB(Vec3(0.1, 0.0, -0.2));
  const Vec4 yawed = quatFromRotationVector(Vec3(0, 0, M_PI / 2));
  EXPECT_EQ(obs.step(consistent(vp, hoverRpm(vp), yawed, Vec3::Zero(), Vec3::Zero()), &out), Status::kOk);
  // Offset is body-frame: body x is world +y here.
  EXPECT_TRUE(out.f_ext_W.isApprox(Vec3(0.0, -0.1, 0.2), 1e-9));

  const long before = testing::allocationCount();
  const ForceObserverInput in = consistent(vp, hoverRpm(vp), yawed, Vec3(1, 0, 0), Vec3(0, 0, 1));
  for (int k = 0; k < 100; ++k) obs.step(in, &out);
  EXPECT_EQ(testing::allocationCount(), before);
}

TEST(ForceObserver, ValidateNamesTheField) {
  ForceObserverParams p;
  p.max_force_N = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "max_force_N");
  }
  p = ForceObserverParams{};
  p.cutoff_hz = 400.0;
  EXPECT_THROW(ForceObserver(VehicleParams{}, p, 500.0), ConfigError);
}

}  // namespace
}  // namespace dapcf
