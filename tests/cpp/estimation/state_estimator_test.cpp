#include "dapcf/estimation/state_estimator.hpp"

#include <gtest/gtest.h>

namespace dapcf {
namespace {

OdometrySample odom(double t, const Vec3& p, const Vec3& v) {
  OdometrySample o;
  o.t_s = t;
  o.p_W = p;
  o.v_W = v;
  o.q_WB = Vec4(1, 0, 0, 0);
  o.w_B = Vec3::Zero();
  return o;
}

TEST(StateEstimator, PredictsOdometryOverItsAge) {
  StateEstimator e{VehicleParams{}};
  e.addOdometry(odom(1.0, Vec3(1, 2, 3), Vec3(0.5, 0, -0.2)));
  ImuSample imu;
  imu.t_s = 1.018;
  imu.gyro_B = Vec3(0.1, 0, 0);
  e.addImu(imu);
  RotorSpeedSample rpm;
  rpm.t_s = 1.019;
  rpm.rpm = Vec4::Constant(13000.0);
  e.addRotorSpeed(rpm);
  StateEstimate out;
  ASSERT_EQ(e.step(1.02, StateEstimatorInputs{}, &out), Status::kOk);
  EXPECT_NEAR(out.state.p_W.x(), 1.0 + 0.5 * 0.02, 1e-12);
  EXPECT_NEAR(out.state.p_W.z(), 3.0 - 0.2 * 0.02, 1e-12);
  EXPECT_NEAR(out.odometry_age_s, 0.02, 1e-12);
  EXPECT_NEAR(out.imu_age_s, 0.002, 1e-12);
  EXPECT_NEAR(out.state.w_B.x(), 0.1, 1e-12);  // raw gyro without a filtered one
  EXPECT_NEAR(out.state.thrust_N(0), VehicleParams{}.thrust_coeff_N_per_rpm2 * 13000.0 * 13000.0, 1e-9);
}

TEST(StateEstimator, PrefersTheObserversAttitudeAndVelocity) {
  StateEstimator e{VehicleParams{}};
  e.addOdometry(odom(0.0, Vec3::Zero(), Vec3(1, 0, 0)));
  StateEstimatorInputs in;
  in.q_WB_observer = Vec4(0.0, 1.0, 0.0, 0.0);
  in.v_W_observer = Vec3(0, 2, 0);
  in.w_B_filtered = Vec3(0, 0, 0.3);
  StateEstimate out;
  e.step(0.01, in, &out);
  EXPECT_EQ(out.state.q_WB, in.q_WB_observer);
  EXPECT_EQ(out.state.v_W, in.v_W_observer);
  EXPECT_EQ(out.state.w_B, in.w_B_filtered);
}

TEST(StateEstimator, NonFiniteOdometryIsReportedUntilAGoodSample) {
  StateEstimator e{VehicleParams{}};
  OdometrySample bad = odom(0.0, Vec3::Zero(), Vec3::Zero());
  bad.p_W.x() = kNaN;
  EXPECT_FALSE(StateEstimator::finite(bad));
  e.rejectOdometry();
  StateEstimate out;
  EXPECT_EQ(e.step(0.01, StateEstimatorInputs{}, &out), Status::kNotReady);
  EXPECT_TRUE(out.odometry_nonfinite);
  e.addOdometry(odom(0.02, Vec3::Zero(), Vec3::Zero()));
  e.step(0.03, StateEstimatorInputs{}, &out);
  EXPECT_FALSE(out.odometry_nonfinite);
}

}  // namespace
}  // namespace dapcf
