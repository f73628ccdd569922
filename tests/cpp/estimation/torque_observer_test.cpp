#include "dapcf/estimation/torque_observer.hpp"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

constexpr double kFs = 500.0;

Vec4 hoverRpm(const VehicleParams& vp) { return Allocation(vp).rpmFromThrust(Vec4::Constant(vp.hoverThrustPerRotorN())); }

TEST(TorqueObserver, GyroscopicTermHasTheSignOfEquationThree) {
  // Steady spin about a non-principal axis with zero rotor torque needs τ_ext = ω × Jω
  // (J ω̇ = τ − ω × Jω + τ_ext = 0); a flipped or missing gyroscopic term fails this.
  const VehicleParams vp;
  TorqueObserver obs(vp, TorqueObserverParams{}, kFs);
  const Vec3 w(2.0, -1.0, 3.0);
  const Mat3 J = vp.inertia_kg_m2.asDiagonal();
  TorqueObserverInput in;
  in.gyro_B = w;
  in.rpm = hoverRpm(vp);
  TorqueObserverOutput out;
  for (int k = 0; k < 20; ++k) ASSERT_EQ(obs.step(in, &out), Status::kOk);
  EXPECT_LT((out.tau_ext_B - w.cross(J * w)).norm(), 1e-12);
  EXPECT_GT(w.cross(J * w).norm(), 1e-3);
  EXPECT_TRUE(out.w_f_B.isApprox(w, 1e-12));
  EXPECT_LT(out.w_dot_f_B.norm(), 1e-9);
}

TEST(TorqueObserver, RotorTorqueIsSubtracted) {
  const VehicleParams vp;
  const Allocation alloc(vp);
  TorqueObserver obs(vp, TorqueObserverParams{}, kFs);
  TorqueObserverInput in;
  in.gyro_B.setZero();
  const Vec4 thrust(2.4, 2.7, 2.5, 2.8);
  in.rpm = alloc.rpmFromThrust(thrust);
  TorqueObserverOutput out;
  for (int k = 0; k < 20; ++k) obs.step(in, &out);
  // Rotors push a torque but the body does not rotate: something external holds it.
  const Vec3 tau_rot = alloc.torqueMatrix() * thrust;
  EXPECT_GT(tau_rot.head<2>().norm(), 0.01);
  EXPECT_LT((out.tau_ext_B + tau_rot).norm(), 1e-12);
  EXPECT_LT((out.tau_f_B - tau_rot).norm(), 1e-12);
  EXPECT_LT((out.thrust_f_N - thrust).norm(), 1e-12);
}

TEST(TorqueObserver, TorqueStepSettlesWithinFivePercentAtTheFilterSettlingTime) {
  // Rigid body at rest from t = 0 under a constant external torque about each axis and hover
  // rotor thrusts: ω(t) = J⁻¹ τ_ext t (single axis: no gyroscopic coupling).
  const VehicleParams vp;
  TorqueObserverParams p;
  const double ts = butterworthSettlingTime5pct(p.cutoff_hz);  // 15.5 ms at 30 Hz
  for (int axis = 0; axis < 3; ++axis) {
    TorqueObserver obs(vp, p, kFs);
    Vec3 tau = Vec3::Zero();
    tau(axis) = 0.02;
    TorqueObserverInput in;
    in.rpm = hoverRpm(vp);
    in.gyro_B.setZero();
    TorqueObserverOutput out;
    for (int k = 0; k < 20; ++k) obs.step(in, &out);
    double last_outside = -1.0;
    for (int k = 0; k < 100; ++k) {
      in.gyro_B = vp.inertia_kg_m2.cwiseInverse().cwiseProduct(tau) * (k / kFs);
      obs.step(in, &out);
      if ((out.tau_ext_B - tau).norm() > 0.05 * 0.02) last_outside = k / kFs;
    }
    // A ramp starting at sample 0 is the integral of a step starting half a sample earlier
    // (trapezoid), hence the half-sample allowance.
    EXPECT_LE(last_outside, ts + 1.0 / kFs) << "axis " << axis;
    EXPECT_GE(last_outside, ts - 2.0 / kFs) << "axis " << axis;
    EXPECT_LT((out.tau_ext_B - tau).norm(), 1e-9);
  }
}

TEST(TorqueObserver, ClampsRejectsNonFiniteAllocatesNothing) {
  const VehicleParams vp;
  TorqueObserverParams p;
  p.max_torque_Nm = 0.1;
  TorqueObserver obs(vp, p, kFs);
  TorqueObserverInput in;
  in.rpm = Allocation(vp).rpmFromThrust(Vec4(8.0, 0.1, 0.1, 8.0));  // large pure pitch/yaw torque
  in.gyro_B.setZero();
  TorqueObserverOutput out;
  EXPECT_EQ(obs.step(in, &out), Status::kSaturated);
  EXPECT_NEAR(out.tau_ext_B.norm(), 0.1, 1e-12);
  TorqueObserverInput bad = in;
  bad.gyro_B.x() = std::numeric_limits<double>::infinity();
  TorqueObserverOutput held;
  EXPECT_EQ(obs.step(bad, &held), Status::kInvalidInput);
  EXPECT_TRUE(held.tau_ext_B.isApprox(out.tau_ext_B));
  obs.setOffsetB(Vec3(0.01, 0, 0));
  in.rpm = hoverRpm(vp);
  obs.reset();
  obs.step(in, &out);
  EXPECT_TRUE(out.tau_ext_B.isApprox(Vec3(-0.01, 0, 0), 1e-9));
  const long before = testing::allocationCount();
  for (int k = 0; k < 100; ++k) obs.step(in, &out);
  EXPECT_EQ(testing::allocationCount(), before);
  TorqueObserverParams q;
  q.max_torque_Nm = -1;
  EXPECT_THROW(q.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
