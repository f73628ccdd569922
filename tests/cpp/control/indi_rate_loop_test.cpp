#include "dapcf/control/indi_rate_loop.hpp"

#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

RateCommand hoverCommand(const VehicleParams& vp) {
  RateCommand c;
  c.t_s = 0.0;
  c.collective_thrust_N = vp.mass_kg * vp.gravity_m_s2;
  c.w_des_B.setZero();
  c.w_dot_des_B.setZero();
  c.thrust_ff_N.setConstant(vp.hoverThrustPerRotorN());
  return c;
}

FilteredSignals still(const VehicleParams& vp) {
  FilteredSignals f;
  f.t_s = 0.0;
  f.w_f_B.setZero();
  f.w_dot_f_B.setZero();
  f.thrust_f_N.setConstant(vp.hoverThrustPerRotorN());
  f.tau_f_B.setZero();
  return f;
}

bool inBox(const VehicleParams& vp, const Vec4& u) {
  return (u.array() >= vp.rotor_thrust_min_N - 1e-12).all() && (u.array() <= vp.rotor_thrust_max_N + 1e-12).all();
}

TEST(IndiRateLoop, HoverGivesHoverThrustAndRpm) {
  const VehicleParams vp;
  IndiRateLoop loop(vp, IndiParams{});
  RotorCommand out;
  ASSERT_EQ(loop.step(0.0, hoverCommand(vp), still(vp), &out), Status::kOk);
  EXPECT_TRUE(out.thrust_N.isApprox(Vec4::Constant(vp.hoverThrustPerRotorN()), 1e-12));
  EXPECT_NEAR(out.rpm(0), std::sqrt(vp.hoverThrustPerRotorN() / vp.thrust_coeff_N_per_rpm2), 1e-6);
  EXPECT_NEAR(out.rpm(0), 13060.0, 30.0);  // DESIGN §2
}

TEST(IndiRateLoop, DesiredTorqueIsTheIncrementalLaw) {
  const VehicleParams vp;
  IndiParams p;
  p.rate_gain_1_s = Vec3(20.0, 15.0, 8.0);
  IndiRateLoop loop(vp, p);
  const Allocation alloc(vp);
  const Mat3 J = vp.inertia_kg_m2.asDiagonal();
  RateCommand c = hoverCommand(vp);
  c.w_des_B = Vec3(0.5, -0.3, 0.4);
  c.w_dot_des_B = Vec3(2.0, 1.0, -1.0);
  FilteredSignals f = still(vp);
  f.w_f_B = Vec3(0.1, 0.2, -0.1);
  f.w_dot_f_B = Vec3(-3.0, 4.0, 0.5);
  f.tau_f_B = Vec3(0.01, -0.02, 0.003);
  RotorCommand out;
  ASSERT_EQ(loop.step(0.0, c, f, &out), Status::kOk);
  const Vec3 w_dot_d = c.w_dot_des_B + p.rate_gain_1_s.cwiseProduct(c.w_des_B - f.w_f_B);
  const Vec3 tau_d = f.tau_f_B + J * (w_dot_d - f.w_dot_f_B);
  const Vec4 wrench = alloc.wrench(out.thrust_N);
  EXPECT_NEAR(wrench(0), c.collective_thrust_N, 1e-12);
  EXPECT_LT((wrench.tail<3>() - tau_d).norm(), 1e-12);
  EXPECT_LT((loop.desiredTorque() - tau_d).norm(), 1e-15);
  // Signs: a positive roll-rate error asks for positive roll torque.
  c = hoverCommand(vp);
  c.w_des_B = Vec3(1.0, 0, 0);
  loop.step(0.0, c, still(vp), &out);
  EXPECT_GT(alloc.wrench(out.thrust_N)(1), 0.0);
  // Measured angular acceleration above the demand lowers the torque (the INDI increment).
  f = still(vp);
  f.w_dot_f_B = Vec3(0, 10.0, 0);
  loop.step(0.0, hoverCommand(vp), f, &out);
  EXPECT_NEAR(alloc.wrench(out.thrust_N)(2), -J(1, 1) * 10.0, 1e-12);
}

TEST(IndiRateLoop, YawRateAndAccelerationLimits) {
  const VehicleParams vp;
  IndiParams p;
  p.rate_gain_1_s = Vec3(20.0, 20.0, 10.0);
  p.yaw_rate_max_rad_s = 2.0;
  p.use_acceleration_feedforward = false;
  IndiRateLoop loop(vp, p);
  RateCommand c = hoverCommand(vp);
  c.w_des_B = Vec3(0, 0, 5.0);
  c.w_dot_des_B = Vec3(kNaN, kNaN, kNaN);  // ignored without feed-forward
  RotorCommand out;
  ASSERT_EQ(loop.step(0.0, c, still(vp), &out), Status::kOk);
  EXPECT_NEAR(loop.desiredTorque().z(), vp.inertia_kg_m2.z() * 10.0 * 2.0, 1e-12);
  c.w_des_B = Vec3(100.0, 0, 0);  // 2000 rad/s² demanded, 200 allowed
  loop.step(0.0, c, still(vp), &out);
  EXPECT_NEAR(loop.desiredTorque().x(), vp.inertia_kg_m2.x() * 200.0, 1e-12);
}

TEST(IndiRateLoop, SaturationKeepsRollPitchBeforeYawAndCollective) {
  const VehicleParams vp;
  IndiRateLoop loop(vp, IndiParams{});
  const Allocation alloc(vp);
  Vec4 u;
  // Yaw gives way first: roll torque and collective kept exactly, yaw reduced.
  const double T = 4.0 * vp.hoverThrustPerRotorN();
  EXPECT_TRUE(loop.allocate(Vec4(T, 0.2, 0.0, 0.2), &u));
  Vec4 w = alloc.wrench(u);
  EXPECT_TRUE(inBox(vp, u));
  EXPECT_NEAR(w(0), T, 1e-9);
  EXPECT_NEAR(w(1), 0.2, 1e-9);
  EXPECT_GT(w(3), 0.0);
  EXPECT_LT(w(3), 0.2);
  // Collective gives way to roll near full thrust.
  EXPECT_TRUE(loop.allocate(Vec4(30.0, 0.3, -0.2, 0.0), &u));
  w = alloc.wrench(u);
  EXPECT_TRUE(inBox(vp, u));
  EXPECT_NEAR(w(1), 0.3, 1e-9);
  EXPECT_NEAR(w(2), -0.2, 1e-9);
  EXPECT_LT(w(0), 30.0);
  // Roll/pitch beyond authority: direction kept, using the full range.
  EXPECT_TRUE(loop.allocate(Vec4(T, 3.0, 1.0, 0.1), &u));
  w = alloc.wrench(u);
  EXPECT_TRUE(inBox(vp, u));
  EXPECT_NEAR(w(1) / w(2), 3.0, 1e-9);
  EXPECT_NEAR(u.maxCoeff() - u.minCoeff(), vp.rotor_thrust_max_N - vp.rotor_thrust_min_N, 1e-9);
  // Inside the box nothing changes.
  EXPECT_FALSE(loop.allocate(Vec4(T, 0.05, -0.05, 0.02), &u));
  EXPECT_LT((alloc.wrench(u) - Vec4(T, 0.05, -0.05, 0.02)).norm(), 1e-12);
}

TEST(IndiRateLoop, RandomWrenchesAlwaysLandInTheBoxAndFeasibleOnesAreExact) {
  const VehicleParams vp;
  IndiRateLoop loop(vp, IndiParams{});
  const Allocation alloc(vp);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> T(-5.0, 40.0), tr(-0.8, 0.8), ty(-0.3, 0.3);
  int exact = 0;
  for (int k = 0; k < 5000; ++k) {
    const Vec4 w(T(rng), tr(rng), tr(rng), ty(rng));
    Vec4 u;
    const bool changed = loop.allocate(w, &u);
    ASSERT_TRUE(inBox(vp, u)) << w.transpose();
    const Vec4 ideal = alloc.thrusts(w);
    if (inBox(vp, ideal)) {
      ASSERT_FALSE(changed);
      ASSERT_LT((u - ideal).norm(), 1e-12);
      ++exact;
    } else {
      ASSERT_TRUE(changed);
      // Roll/pitch feasible with some collective → kept exactly.
      const Vec4 d = alloc.thrusts(Vec4(0, w(1), w(2), 0));
      if (d.maxCoeff() - d.minCoeff() <= vp.rotor_thrust_max_N - vp.rotor_thrust_min_N) {
        const Vec4 got = alloc.wrench(u);
        ASSERT_NEAR(got(1), w(1), 1e-9);
        ASSERT_NEAR(got(2), w(2), 1e-9);
      }
    }
  }
  EXPECT_GT(exact, 100);
}

TEST(IndiRateLoop, PassThroughFallbackAndRejection) {
  const VehicleParams vp;
  IndiParams p;
  p.mode = RateLoopMode::kPassThrough;
  IndiRateLoop pass(vp, p);
  RateCommand c = hoverCommand(vp);
  c.thrust_ff_N = Vec4(1.0, 2.0, 9.0, 0.0);
  FilteredSignals nan_f;  // all NaN: pass-through does not need it
  RotorCommand out;
  EXPECT_EQ(pass.step(0.1, c, nan_f, &out), Status::kSaturated);
  EXPECT_TRUE(out.thrust_N.isApprox(Vec4(1.0, 2.0, 8.0, 0.1)));
  c.thrust_ff_N = Vec4(1.0, 2.0, 3.0, 4.0);
  EXPECT_EQ(pass.step(0.1, c, nan_f, &out), Status::kOk);
  EXPECT_TRUE(out.thrust_N.isApprox(c.thrust_ff_N));

  IndiRateLoop indi(vp, IndiParams{});
  EXPECT_EQ(indi.step(0.1, c, nan_f, &out), Status::kFallback);
  EXPECT_TRUE(out.thrust_N.isApprox(c.thrust_ff_N));
  RateCommand bad = hoverCommand(vp);
  bad.w_des_B.y() = kNaN;
  EXPECT_EQ(indi.step(0.2, bad, still(vp), &out), Status::kInvalidInput);
  EXPECT_TRUE(out.thrust_N.isApprox(c.thrust_ff_N));  // last valid command held
  indi.reset();
  EXPECT_EQ(indi.step(kNaN, hoverCommand(vp), still(vp), &out), Status::kInvalidInput);
  EXPECT_TRUE(out.thrust_N.isApprox(Vec4::Constant(vp.hoverThrustPerRotorN())));
}

TEST(IndiRateLoop, StepAllocatesNothingAndValidateNamesFields) {
  const VehicleParams vp;
  IndiRateLoop loop(vp, IndiParams{});
  RateCommand c = hoverCommand(vp);
  c.w_des_B = Vec3(3.0, -2.0, 1.0);
  RotorCommand out;
  const long before = testing::allocationCount();
  for (int k = 0; k < 1000; ++k) loop.step(k * 0.002, c, still(vp), &out);
  EXPECT_EQ(testing::allocationCount(), before);
  IndiParams p;
  p.rate_gain_1_s = Vec3(1, -1, 1);
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "rate_gain_1_s");
  }
  p = IndiParams{};
  p.yaw_rate_max_rad_s = 0.0;
  EXPECT_THROW(IndiRateLoop(vp, p), ConfigError);
}

}  // namespace
}  // namespace dapcf
