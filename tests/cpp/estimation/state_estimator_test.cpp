#include "dapcf/estimation/state_estimator.hpp"

#include <gtest/gtest.h>

#include <cmath>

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


// eskf: the pose and velocity are the filter's (here a hover with a 0.01 rad/s gyro bias the
// filter learns), the rate is the filtered gyro minus the filter's gyro bias, and the odometry's
// degenerate count and the position uncertainty come through. Odometry without velocity or
// rates is usable.
TEST(StateEstimator, EskfStateIsTheFiltersAndCarriesItsDegeneracy) {
  StateEstimator e{VehicleParams{}, EstimatorKind::kEskf};
  ASSERT_NE(e.filter(), nullptr);
  const double g = VehicleParams{}.gravity_m_s2;
  OdometrySample o = odom(0.0, Vec3(1, 2, 0.5), Vec3::Zero());
  o.w_B = nanVec3();
  o.v_W = nanVec3();
  EXPECT_TRUE(e.usable(o));
  EXPECT_FALSE(StateEstimator::finite(o));
  StateEstimate out;
  for (int k = 0; k <= 3000; ++k) {  // 3 s at 1 kHz, odometry at 100 Hz
    ImuSample m;
    m.t_s = 0.001 * k;
    m.specific_force_B = Vec3(0, 0, g);
    m.gyro_B = Vec3(0, 0, 0.01);  // all bias: the odometry attitude stays level and still
    e.addImu(m);
    if (k % 10 == 0) {
      o.t_s = m.t_s;
      e.addOdometry(o);
    }
  }
  RotorSpeedSample rpm;
  rpm.t_s = 3.0;
  rpm.rpm = Vec4::Constant(13000.0);
  e.addRotorSpeed(rpm);
  StateEstimatorInputs in;
  in.w_B_filtered = Vec3(0.0, 0.0, 0.01);
  ASSERT_EQ(e.step(3.0005, in, &out), Status::kOk);
  FilterState x;
  ASSERT_EQ(e.filter()->stateAt(3.0005, &x), Status::kOk);
  EXPECT_EQ(out.state.p_W, x.p_W);
  EXPECT_EQ(out.state.q_WB, x.q_WB);
  EXPECT_NEAR(out.state.p_W.x(), 1.0, 1e-3);
  EXPECT_NEAR(x.gyro_bias_B.z(), 0.01, 0.002);
  EXPECT_NEAR(out.state.w_B.z(), 0.01 - x.gyro_bias_B.z(), 1e-12);
  EXPECT_LT(std::abs(out.state.w_B.z()), 0.002);
  EXPECT_GT(out.position_std_max_m, 0.0);
  EXPECT_LT(out.position_std_max_m, 0.003);
  EXPECT_EQ(out.degenerate_directions, 0);
  // A degenerate sample (no information along x) is reported as such.
  o.t_s = 3.0005;  // between two IMU samples, after the last update
  o.position_information_W = Vec3(0.0, 1e4, 1e4).asDiagonal();
  o.degenerate_directions = 1;
  ImuSample m;
  m.t_s = 3.001;
  m.specific_force_B = Vec3(0, 0, g);
  m.gyro_B = Vec3(0, 0, 0.01);
  e.addImu(m);
  e.addOdometry(o);
  ASSERT_EQ(e.step(3.002, in, &out), Status::kOk);
  EXPECT_EQ(out.degenerate_directions, 1);
  EXPECT_NEAR(out.odometry_age_s, 0.0015, 1e-12);
}

TEST(StateEstimator, ObserverPredictionReportsTheOdometrysOwnDegeneracy) {
  StateEstimator e{VehicleParams{}};
  EXPECT_EQ(e.filter(), nullptr);
  OdometrySample o = odom(0.0, Vec3::Zero(), Vec3::Zero());
  o.degenerate_directions = 2;
  e.addOdometry(o);
  StateEstimate out;
  e.step(0.01, StateEstimatorInputs{}, &out);
  EXPECT_EQ(out.degenerate_directions, 2);
  EXPECT_TRUE(std::isnan(out.position_std_max_m));
}

}  // namespace
}  // namespace dapcf
