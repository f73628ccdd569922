#include "dapcf/estimation/dual_loop_observer.hpp"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/model/allocation.hpp"

namespace dapcf {
namespace {

// Synthetic level hover at 1 kHz IMU / 500 Hz rpm / 100 Hz odometry with a constant external
// force: the accelerometer reads (T e3 + f_ext)/m + bias and the vehicle is held still. A
// held vehicle under a force is not what the IMU propagation of the odometry assumes, so tests
// that apply one turn propagation off (noPropagation()).
struct Feed {
  VehicleParams vp;
  Vec3 f_ext = Vec3::Zero();
  Vec3 accel_bias = Vec3::Zero();
  double t = 0.0;

  ImuSample imu() const {
    ImuSample s;
    s.t_s = t;
    const double T = 4.0 * vp.hoverThrustPerRotorN();
    s.specific_force_B = (Vec3(0, 0, T) + f_ext) / vp.mass_kg + accel_bias;
    s.gyro_B.setZero();
    return s;
  }
  RotorSpeedSample rpm() const {
    RotorSpeedSample s;
    s.t_s = t;
    s.rpm = Allocation(vp).rpmFromThrust(Vec4::Constant(vp.hoverThrustPerRotorN()));
    return s;
  }
  OdometrySample odom() const {
    OdometrySample s;
    s.t_s = t;
    s.p_W.setZero();
    s.q_WB = Vec4(1, 0, 0, 0);
    s.v_W.setZero();
    s.w_B.setZero();
    return s;
  }
  // Advances 2 ms: two IMU samples, one rpm sample, odometry every 10 ms, then one step.
  Status run(DualLoopObserver& obs, ObserverOutput* out, int k) {
    for (int i = 0; i < 2; ++i) {
      t = (2 * k + i + 1) * 1e-3;
      obs.addImu(imu());
    }
    obs.addRotorSpeed(rpm());
    if (k % 5 == 0) obs.addOdometry(odom());
    return obs.step(t, out);
  }
};

ObserverParams noPropagation() {
  ObserverParams p;
  p.propagate_attitude = false;
  return p;
}

TEST(DualLoopObserver, NotReadyUntilEveryStreamHasDelivered) {
  Feed f;
  DualLoopObserver obs(f.vp, ObserverParams{});
  ObserverOutput out;
  f.t = 0.001;
  obs.addImu(f.imu());
  obs.addRotorSpeed(f.rpm());
  EXPECT_EQ(obs.step(0.002, &out), Status::kNotReady);
  EXPECT_TRUE(std::isnan(out.estimate.f_ext_W.x()));
  obs.addOdometry(f.odom());
  EXPECT_EQ(obs.step(0.002, &out), Status::kOk);
  EXPECT_TRUE(out.estimate.f_ext_W.allFinite());
  EXPECT_TRUE(out.filtered.tau_f_B.allFinite());
  // A stream silent beyond the timeout: outputs hold, status says so.
  EXPECT_EQ(obs.step(0.2, &out), Status::kNotReady);
}

TEST(DualLoopObserver, EstimatesAConstantForceWithIntensityAndPeak) {
  Feed f;
  f.f_ext = Vec3(0.3, -0.4, 1.2);
  DualLoopObserver obs(f.vp, noPropagation());
  ObserverOutput out;
  for (int k = 0; k < 200; ++k) ASSERT_EQ(f.run(obs, &out, k), Status::kOk) << k;
  EXPECT_LT((out.estimate.f_ext_W - f.f_ext).norm(), 1e-9);
  EXPECT_LT(out.estimate.tau_ext_B.norm(), 1e-9);
  EXPECT_NEAR(out.estimate.intensity, f.f_ext.norm(), 1e-9);
  EXPECT_NEAR(out.estimate.peak_intensity, f.f_ext.norm(), 1e-9);
  EXPECT_DOUBLE_EQ(out.estimate.t_s, f.t);
  EXPECT_TRUE(out.filtered.thrust_f_N.isApprox(Vec4::Constant(f.vp.hoverThrustPerRotorN()), 1e-12));
}

TEST(DualLoopObserver, HoverCalibrationRemovesTheAccelerometerBias) {
  Feed f;
  f.accel_bias = Vec3(0.05, -0.03, 0.08);
  ObserverParams p = noPropagation();
  p.calibration_duration_s = 0.5;
  DualLoopObserver obs(f.vp, p);
  ObserverOutput out;
  for (int k = 0; k < 50; ++k) f.run(obs, &out, k);
  EXPECT_NEAR((out.estimate.f_ext_W - f.vp.mass_kg * f.accel_bias).norm(), 0.0, 1e-9);  // bias seen as force
  obs.startCalibration();
  int k = 50;
  for (; obs.calibrating(); ++k) f.run(obs, &out, k);
  EXPECT_TRUE(obs.calibrated());
  EXPECT_NEAR(f.t, 0.1 + 0.5, 0.005);
  f.run(obs, &out, k++);
  EXPECT_LT(out.estimate.f_ext_W.norm(), 1e-9);
  f.f_ext = Vec3(0, 1.0, 0);
  for (int i = 0; i < 200; ++i) f.run(obs, &out, k++);
  EXPECT_LT((out.estimate.f_ext_W - f.f_ext).norm(), 1e-6);
  // reset() keeps the offsets; clearCalibration() drops them.
  obs.reset();
  for (int i = 0; i < 200; ++i) f.run(obs, &out, k++);
  EXPECT_LT((out.estimate.f_ext_W - f.f_ext).norm(), 1e-6);
  obs.clearCalibration();
  f.run(obs, &out, k++);
  EXPECT_GT((out.estimate.f_ext_W - f.f_ext).norm(), 0.05);
}

// The level trim takes only the body-x/y force offsets: the accelerometer bias's horizontal
// part is removed, its vertical part (indistinguishable at hover from a thrust error, which the
// controller must keep compensating) stays in the estimate.
TEST(DualLoopObserver, LevelTrimRemovesOnlyTheHorizontalForceOffset) {
  Feed f;
  f.accel_bias = Vec3(0.05, -0.03, 0.08);
  ObserverParams p = noPropagation();
  p.calibration_duration_s = 0.5;
  DualLoopObserver obs(f.vp, p);
  ObserverOutput out;
  int k = 0;
  for (; k < 50; ++k) f.run(obs, &out, k);
  obs.startCalibration(CalibrationScope::levelTrim());
  for (; obs.calibrating(); ++k) f.run(obs, &out, k);
  f.run(obs, &out, k++);
  EXPECT_NEAR(out.estimate.f_ext_W.x(), 0.0, 1e-9);
  EXPECT_NEAR(out.estimate.f_ext_W.y(), 0.0, 1e-9);
  EXPECT_NEAR(out.estimate.f_ext_W.z(), f.vp.mass_kg * 0.08, 1e-9);
  EXPECT_NEAR(obs.forceOffsetB().z(), 0.0, 1e-12);
}

TEST(DualLoopObserver, RejectsNonFiniteAndOutOfOrderSamples) {
  Feed f;
  DualLoopObserver obs(f.vp, ObserverParams{});
  ObserverOutput out;
  for (int k = 0; k < 20; ++k) f.run(obs, &out, k);
  const ObserverOutput before = out;
  ImuSample imu = f.imu();
  imu.t_s += 0.001;
  imu.specific_force_B.y() = kNaN;
  EXPECT_EQ(obs.addImu(imu), Status::kInvalidInput);
  imu = f.imu();
  imu.t_s -= 0.5;
  EXPECT_EQ(obs.addImu(imu), Status::kInvalidInput);
  RotorSpeedSample r = f.rpm();
  r.rpm(0) = kNaN;
  EXPECT_EQ(obs.addRotorSpeed(r), Status::kInvalidInput);
  r = f.rpm();
  r.rpm(1) = -5.0;
  EXPECT_EQ(obs.addRotorSpeed(r), Status::kInvalidInput);
  OdometrySample o = f.odom();
  o.q_WB.setZero();
  EXPECT_EQ(obs.addOdometry(o), Status::kInvalidInput);
  o = f.odom();
  o.v_W.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(obs.addOdometry(o), Status::kInvalidInput);
  EXPECT_EQ(obs.step(kNaN, &out), Status::kInvalidInput);
  EXPECT_EQ(obs.step(f.t - 1.0, &out), Status::kInvalidInput);
  EXPECT_TRUE(out.estimate.f_ext_W.isApprox(before.estimate.f_ext_W));
  // The rejected samples left no trace: the next step is as if they never came.
  EXPECT_EQ(f.run(obs, &out, 20), Status::kOk);
  EXPECT_LT(out.estimate.f_ext_W.norm(), 1e-9);
}

TEST(DualLoopObserver, PropagatesAttitudeWithTheGyroBetweenOdometrySamples) {
  Feed f;
  DualLoopObserver obs(f.vp, ObserverParams{});
  OdometrySample o = f.odom();
  o.t_s = 0.0;
  obs.addOdometry(o);
  const double rate = 1.5;  // rad/s about body z
  for (int i = 1; i <= 10; ++i) {
    ImuSample s = f.imu();
    s.t_s = i * 1e-3;
    s.gyro_B = Vec3(0, 0, rate);
    obs.addImu(s);
  }
  const double yaw = rate * 0.010;
  EXPECT_NEAR(obs.attitude()(0), std::cos(yaw / 2), 1e-12);
  EXPECT_NEAR(obs.attitude()(3), std::sin(yaw / 2), 1e-12);
  // A late odometry sample (stamped 10 ms ago) is brought up to the newest IMU time.
  o.t_s = 0.0;
  o.q_WB = Vec4(1, 0, 0, 0);
  obs.addOdometry(o);
  EXPECT_NEAR(obs.attitude()(3), std::sin(yaw / 2), 1e-12);
}

TEST(DualLoopObserver, StepAndSamplesAllocateNothing) {
  Feed f;
  DualLoopObserver obs(f.vp, ObserverParams{});
  ObserverOutput out;
  for (int k = 0; k < 10; ++k) f.run(obs, &out, k);
  const long before = testing::allocationCount();
  for (int k = 10; k < 1000; ++k) f.run(obs, &out, k);
  EXPECT_EQ(testing::allocationCount(), before);
}

TEST(DualLoopObserver, ValidateNamesNestedFields) {
  ObserverParams p;
  p.torque.cutoff_hz = 240.0;  // above 0.45 · 500 Hz
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "torque.cutoff_hz");
  }
  p = ObserverParams{};
  p.intensity.window_s = -1.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "intensity.window_s");
  }
  p = ObserverParams{};
  p.calibration_duration_s = 0.0;
  EXPECT_THROW(DualLoopObserver(VehicleParams{}, p), ConfigError);
}

}  // namespace
}  // namespace dapcf
