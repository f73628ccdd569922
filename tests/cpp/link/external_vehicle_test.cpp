#include "dapcf/link/external_vehicle.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <limits>
#include <thread>

#include "../alloc_counter.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

// A host clock the test moves by hand: flight time 0 is monotonic 100 s.
struct FakeClock {
  std::atomic<double> now{100.0};
  ExternalVehicle::MonotonicClock fn() {
    return [this] { return now.load(); };
  }
};

ImuSample imuAt(double t, double fz = 9.81) {
  ImuSample s;
  s.t_s = t;
  s.specific_force_B = Vec3(0.0, 0.0, fz);
  s.gyro_B = Vec3(0.1, -0.2, 0.3);
  return s;
}

TEST(ExternalVehicle, RestampsMonotonicSamplesIntoFlightTime) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  ASSERT_EQ(v.step(0.0, &fb), Status::kOk);  // anchors flight time 0 at monotonic 100 s
  EXPECT_FALSE(fb.sensors.has_imu);
  EXPECT_FALSE(fb.has_truth);
  ASSERT_TRUE(v.pushImu(imuAt(100.0105)));
  clock.now = 100.011;
  ASSERT_EQ(v.step(0.011, &fb), Status::kOk);
  ASSERT_TRUE(fb.sensors.has_imu);
  EXPECT_NEAR(fb.sensors.imu.t_s, 0.0105, 1e-9);
  EXPECT_EQ(fb.sensors.imu.gyro_B, Vec3(0.1, -0.2, 0.3));
  EXPECT_NEAR(v.monotonicFromFlightTime(0.5), 100.5, 1e-12);
  // Delivered once: the next step has nothing new.
  clock.now = 100.012;
  v.step(0.012, &fb);
  EXPECT_FALSE(fb.sensors.has_imu);
}

// The vehicle's records of its first contact: a touchdown is a floor contact at the reported
// speed (for the supervisor's own touchdown rule); a collision is a contact without geometry.
TEST(ExternalVehicle, ReportsATouchdownAsAFloorContactAtItsSpeed) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  v.step(0.0, &fb);
  EXPECT_FALSE(fb.collided);
  v.reportTouchdown(0.42);
  v.step(0.001, &fb);
  ASSERT_TRUE(fb.collided);
  EXPECT_EQ(fb.contact.normal_W, Vec3::UnitZ());
  EXPECT_DOUBLE_EQ(fb.contact.speed_m_s, 0.42);
  v.reportCollision();  // a collision after it: no floor geometry claimed any more
  v.step(0.002, &fb);
  EXPECT_TRUE(fb.collided);
  EXPECT_FALSE(fb.contact.normal_W.allFinite());
}

// A late step (now − t larger) must not move flight time 0: the epoch is the smallest offset.
TEST(ExternalVehicle, EpochIsTheEarliestStepOffset) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  clock.now = 100.003;  // the first step ran 3 ms late
  v.step(0.0, &fb);
  clock.now = 100.0015;
  v.step(0.001, &fb);   // on time: epoch 100.0005
  clock.now = 100.010;
  v.step(0.002, &fb);   // 8 ms late: ignored
  EXPECT_NEAR(v.stats().epoch_monotonic_s, 100.0005, 1e-12);
}

TEST(ExternalVehicle, DeliversTheNewestSampleOfEachStreamPerStep) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  v.step(0.0, &fb);
  v.pushImu(imuAt(100.002, 9.0));
  v.pushImu(imuAt(100.004, 9.5));
  v.pushImu(imuAt(100.003, 9.2));  // out of order: older than the newest
  RotorSpeedSample r;
  r.t_s = 100.004;
  r.rpm = Vec4(13000, 13100, 13200, 13300);
  v.pushRotorSpeed(r);
  OdometrySample o;
  o.t_s = 100.001;
  o.p_W = Vec3(1, 2, 3);
  o.q_WB = Vec4(1, 0, 0, 0);
  o.v_W = Vec3(0.1, 0, 0);
  o.w_B = Vec3::Zero();
  v.pushOdometry(o);
  clock.now = 100.005;
  v.step(0.005, &fb);
  ASSERT_TRUE(fb.sensors.has_imu && fb.sensors.has_rotor_speed && fb.sensors.has_odometry);
  EXPECT_NEAR(fb.sensors.imu.t_s, 0.004, 1e-9);
  EXPECT_DOUBLE_EQ(fb.sensors.imu.specific_force_B.z(), 9.5);
  EXPECT_EQ(fb.sensors.rotor_speed.rpm, r.rpm);
  EXPECT_NEAR(fb.sensors.odometry.t_s, 0.001, 1e-9);
  EXPECT_EQ(fb.sensors.odometry.p_W, Vec3(1, 2, 3));
  const ExternalVehicleStats st = v.stats();
  EXPECT_EQ(st.imu_pushed, 3u);
  EXPECT_EQ(st.rotor_speed_pushed, 1u);
  EXPECT_EQ(st.odometry_pushed, 1u);
}

TEST(ExternalVehicle, RejectsNonFiniteAndFutureSamples) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  v.step(0.0, &fb);
  ImuSample bad = imuAt(100.001);
  bad.gyro_B.x() = kNaN;
  EXPECT_FALSE(v.pushImu(bad));
  RotorSpeedSample r;
  r.t_s = 100.001;
  r.rpm = Vec4(1, 2, std::numeric_limits<double>::infinity(), 4);
  EXPECT_FALSE(v.pushRotorSpeed(r));
  EXPECT_FALSE(v.pushImu(imuAt(kNaN)));
  // Stamped 1 s ahead of flight time: a broken time sync, not delivered.
  EXPECT_TRUE(v.pushImu(imuAt(101.0)));
  clock.now = 100.002;
  v.step(0.002, &fb);
  EXPECT_FALSE(fb.sensors.has_imu);
  EXPECT_FALSE(fb.sensors.has_rotor_speed);
  const ExternalVehicleStats st = v.stats();
  EXPECT_EQ(st.rejected_nonfinite, 3u);
  EXPECT_EQ(st.rejected_future, 1u);
  // Odometry with NaNs is delivered so the supervisor's non-finite watchdog sees it.
  OdometrySample o;
  o.t_s = 100.002;
  EXPECT_TRUE(v.pushOdometry(o));
  clock.now = 100.003;
  v.step(0.003, &fb);
  ASSERT_TRUE(fb.sensors.has_odometry);
  EXPECT_FALSE(fb.sensors.odometry.p_W.allFinite());
}

// The vehicle loop re-sends the latest command every tick: only new commands get a new
// sequence number, and the link thread waiting on it wakes up for each.
TEST(ExternalVehicle, CommandsGetSequenceNumbersAndWakeTheLinkThread) {
  ExternalVehicle v;
  v.reset(0);
  RotorCommand c;
  EXPECT_EQ(v.latestCommand(&c), 0u);
  EXPECT_EQ(v.waitCommand(0, 0.001, &c), 0u);  // times out
  RotorCommand a;
  a.t_s = 0.002;
  a.thrust_N = Vec4(2.5, 2.6, 2.7, 2.8);
  std::atomic<std::uint64_t> seen{0};
  RotorCommand got;
  std::thread waiter([&] { seen = v.waitCommand(0, 5.0, &got); });
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(v.sendRotorCommand(a), Status::kOk);
  waiter.join();
  EXPECT_EQ(seen.load(), 1u);
  EXPECT_EQ(got.thrust_N, a.thrust_N);
  EXPECT_EQ(v.sendRotorCommand(a), Status::kOk);  // same command again: same sequence
  EXPECT_EQ(v.latestCommand(nullptr), 1u);
  a.t_s = 0.004;
  v.sendRotorCommand(a);
  EXPECT_EQ(v.latestCommand(nullptr), 2u);
  RotorCommand nan = a;
  nan.thrust_N(2) = kNaN;
  nan.t_s = 0.006;
  EXPECT_EQ(v.sendRotorCommand(nan), Status::kInvalidInput);
  EXPECT_EQ(v.latestCommand(&c), 2u);
  EXPECT_TRUE(c.thrust_N.allFinite());
}

TEST(ExternalVehicle, ScansAreHandedOverOnceAndCutToCapacity) {
  FakeClock clock;
  ExternalVehicleParams p;
  p.max_scan_points = 100;
  ExternalVehicle v(p, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  v.step(0.0, &fb);
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Random(3, 150);
  EXPECT_FALSE(v.pushScan(100.004, pts));  // cut to 100 points
  clock.now = 100.005;
  v.step(0.005, &fb);
  ASSERT_TRUE(fb.has_scan);
  EXPECT_EQ(v.lastScan().count, 100);
  EXPECT_NEAR(v.lastScan().t_s, 0.004, 1e-9);
  EXPECT_TRUE(v.lastScan().points_B.col(99).isApprox(pts.col(99)));
  EXPECT_NEAR(v.lastScan().ranges_m(7), pts.col(7).norm(), 1e-12);
  clock.now = 100.006;
  v.step(0.006, &fb);
  EXPECT_FALSE(fb.has_scan);
}

TEST(ExternalVehicle, ProducerThreadAndVehicleLoopRunConcurrently) {
  ExternalVehicle v;
  v.reset(0);
  VehicleFeedback fb;
  v.step(0.0, &fb);
  const double t0 = v.stats().epoch_monotonic_s;
  std::atomic<bool> stop{false};
  std::thread producer([&] {
    int k = 0;
    while (!stop) {
      v.pushImu(imuAt(ExternalVehicle::steadySeconds()));
      if (++k % 2 == 0) {
        RotorSpeedSample r;
        r.t_s = ExternalVehicle::steadySeconds();
        r.rpm = Vec4::Constant(13000 + k);
        v.pushRotorSpeed(r);
      }
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  int with_imu = 0;
  double last_t = -1.0;
  for (int i = 1; i <= 200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const double t = ExternalVehicle::steadySeconds() - t0;
    v.step(t, &fb);
    if (fb.sensors.has_imu) {
      ++with_imu;
      EXPECT_GE(fb.sensors.imu.t_s, last_t);
      EXPECT_LE(fb.sensors.imu.t_s, t + 1e-6);
      last_t = fb.sensors.imu.t_s;
    }
  }
  stop = true;
  producer.join();
  EXPECT_GT(with_imu, 100);
}

TEST(ExternalVehicle, StepAndPushAllocateNothing) {
  FakeClock clock;
  ExternalVehicle v({}, clock.fn());
  v.reset(0);
  VehicleFeedback fb;
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Random(3, 500);
  RotorCommand c;
  c.thrust_N = Vec4::Constant(2.6);
  const long before = testing::allocationCount();
  for (int i = 0; i < 100; ++i) {
    const double t = 1e-3 * i;
    clock.now = 100.0 + t;
    v.pushImu(imuAt(100.0 + t));
    if (i % 10 == 0) v.pushScan(100.0 + t, pts);
    c.t_s = t;
    v.sendRotorCommand(c);
    v.step(t, &fb);
  }
  EXPECT_EQ(testing::allocationCount(), before);
}

TEST(ExternalVehicle, ParamsValidateNamesTheField) {
  ExternalVehicleParams p;
  p.imu_queue_capacity = 0;
  try {
    ExternalVehicle v(p);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("imu_queue_capacity"), std::string::npos);
  }
  p = {};
  p.max_future_stamp_s = -1.0;
  EXPECT_THROW(p.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
