// Closed-loop, simulator-driven tests of the dual-loop observers and the inner INDI loop
//. The vehicle is held by the ObserverRig's harness controller (true state) or,
// where stated, by the INDI rate loop on the observer's filtered signals.
//
// Settling times the filter cut-offs predict (butterworth.hpp): a step of the true wrench
// reaches the estimate through the observer's Butterworth H(z) only, so it is within 5 % after
// 0.466 / f_c: 46.6 ms for the force observer (10 Hz), 15.5 ms for the torque observer (30 Hz).
// We allow two 500 Hz samples on top for the sampling of the step and the sensor timing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "dapcf/core/quaternion.hpp"
#include "observer_profile_rig.hpp"
#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {
namespace {

constexpr double kStepAt = 1.5;

SensorParams noiseFree() {
  SensorParams s;
  s.imu.accel_noise_m_s2 = s.imu.gyro_noise_rad_s = s.imu.accel_bias_m_s2 = s.imu.gyro_bias_rad_s = 0.0;
  s.rotor_speed.noise_rpm = s.rotor_speed.quantisation_rpm = 0.0;
  s.odometry.position_noise_m = s.odometry.velocity_noise_m_s = 0.0;
  s.odometry.attitude_noise_rad = s.odometry.rate_noise_rad_s = 0.0;
  return s;
}

struct Trace {
  std::vector<RigSample> s;
  std::function<void(const RigSample&)> tap() {
    return [this](const RigSample& r) { s.push_back(r); };
  }
};

// Hover, calibrate (0.5–1.5 s), then the wrench switches on at kStepAt.
Trace stepRun(const Vec3& f, const Vec3& tau, bool noisy, double yaw = 0.0, std::uint64_t seed = 3) {
  ObserverRigParams p;
  if (!noisy) p.sim.sensors = noiseFree();
  p.start_yaw_rad = yaw;
  p.seed = seed;
  ObserverRig rig(VehicleParams{}, p);
  rig.addEffect(std::make_shared<ConstantWrenchEffect>(f, tau, kStepAt));
  rig.run(0.5);
  rig.observer().startCalibration();
  Trace tr;
  rig.run(kStepAt + 0.8 - 0.5, tr.tap());
  EXPECT_TRUE(rig.observer().calibrated());
  return tr;
}

TEST(ObserverClosedLoop, ForceStepOnEachAxisSettlesAsTheCutoffPredicts) {
  const double ts = butterworthSettlingTime5pct(ObserverParams{}.force.cutoff_hz) + 2.0 / 500.0;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 f = Vec3::Zero();
    f(axis) = 1.0;
    const Trace tr = stepRun(f, Vec3::Zero(), false);
    double last_outside = 0.0;
    for (const RigSample& r : tr.s) {
      if (r.t_s < kStepAt) continue;
      ASSERT_LT((r.truth.force_W - f).norm(), 1e-12);
      if ((r.estimate.f_ext_W - f).norm() > 0.05) last_outside = r.t_s - kStepAt;
    }
    EXPECT_LE(last_outside, ts) << "axis " << axis;
    EXPECT_GT(last_outside, 0.5 * ts) << "axis " << axis;  // the estimate is filtered, not the truth copied
  }
}

TEST(ObserverClosedLoop, ForceStepWithSensorNoiseIsWithinFivePercentOnAverage) {
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 f = Vec3::Zero();
    f(axis) = 1.0;
    const Trace tr = stepRun(f, Vec3::Zero(), true, 0.0, 10 + axis);
    Vec3 mean = Vec3::Zero();
    double sq = 0.0;
    int n = 0;
    for (const RigSample& r : tr.s)
      if (r.t_s > kStepAt + 0.1) {
        mean += r.estimate.f_ext_W;
        sq += (r.estimate.f_ext_W - f).squaredNorm();
        ++n;
      }
    mean /= n;
    EXPECT_LT((mean - f).norm(), 0.05) << "axis " << axis << " mean " << mean.transpose();
    EXPECT_LT(std::sqrt(sq / n), 0.05) << "axis " << axis;
  }
}

TEST(ObserverClosedLoop, TorqueStepOnEachAxisSettlesAsTheCutoffPredicts) {
  const double ts = butterworthSettlingTime5pct(ObserverParams{}.torque.cutoff_hz) + 2.0 / 500.0;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 tau = Vec3::Zero();
    tau(axis) = 0.02;
    const Trace tr = stepRun(Vec3::Zero(), tau, false);
    double last_outside = 0.0;
    for (const RigSample& r : tr.s) {
      if (r.t_s < kStepAt) continue;
      if ((r.estimate.tau_ext_B - tau).norm() > 0.05 * 0.02) last_outside = r.t_s - kStepAt;
    }
    EXPECT_LE(last_outside, ts) << "axis " << axis;
    EXPECT_GT(last_outside, 0.5 * ts) << "axis " << axis;
  }
}

TEST(ObserverClosedLoop, TorqueStepWithSensorNoiseIsWithinFivePercentOnAverage) {
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 tau = Vec3::Zero();
    tau(axis) = 0.02;
    const Trace tr = stepRun(Vec3::Zero(), tau, true, 0.0, 20 + axis);
    Vec3 mean = Vec3::Zero();
    int n = 0;
    for (const RigSample& r : tr.s)
      if (r.t_s > kStepAt + 0.1) mean += r.estimate.tau_ext_B, ++n;
    mean /= n;
    EXPECT_LT((mean - tau).norm(), 0.05 * 0.02) << "axis " << axis << " mean " << mean.transpose();
  }
}

TEST(ObserverClosedLoop, UnbiasedInDisturbanceFreeHover) {
  // Sensor noise on, biases off: the mean estimate is zero to within what the noise allows
  // over 3 s (force noise ≈ 0.015 N per sample, correlated over ~20 ms).
  ObserverRigParams p;
  p.sim.sensors.imu.accel_bias_m_s2 = p.sim.sensors.imu.gyro_bias_rad_s = 0.0;
  ObserverRig rig(VehicleParams{}, p);
  rig.run(0.5);
  Vec3 f = Vec3::Zero(), tau = Vec3::Zero();
  int n = 0;
  rig.run(3.0, [&](const RigSample& r) {
    f += r.estimate.f_ext_W;
    tau += r.estimate.tau_ext_B;
    ++n;
  });
  f /= n;
  tau /= n;
  EXPECT_LT(f.cwiseAbs().maxCoeff(), 0.01) << f.transpose();
  EXPECT_LT(tau.cwiseAbs().maxCoeff(), 3e-4) << tau.transpose();
}

TEST(ObserverClosedLoop, DragAtTwoMetresPerSecondIsNotMistakenForDisturbance) {
  for (const Vec3& dir : {Vec3(1, 0, 0), Vec3(1, 1, 0).normalized()}) {
    ObserverRigParams p;
    ObserverRig rig(VehicleParams{}, p);
    rig.run(0.5);
    rig.observer().startCalibration();
    rig.run(1.0);
    // Smooth speed-up to 2 m/s over 1.5 s (cosine ramp), then cruise.
    const Vec3 p0 = p.start_p_W;
    const double t0 = rig.time(), T = 1.5, v = 2.0;
    auto ref = [&](double t, ObserverRig& r) {
      const double s = std::min(t - t0, T);
      const double dist = v * (0.5 * s - T / (2 * M_PI) * std::sin(M_PI * s / T)) + v * std::max(0.0, t - t0 - T);
      const double vel = s < T ? 0.5 * v * (1 - std::cos(M_PI * s / T)) : v;
      const double acc = s < T ? 0.5 * v * M_PI / T * std::sin(M_PI * s / T) : 0.0;
      r.setReference(p0 + dir * dist, dir * vel, dir * acc);
    };
    double max_cruise = 0.0, sq = 0.0, drag = 0.0;
    int n = 0;
    rig.run(4.0, [&](const RigSample& r) {
      sq += r.estimate.f_ext_W.squaredNorm();
      ++n;
      if (r.t_s > t0 + T + 0.5) {
        max_cruise = std::max(max_cruise, r.estimate.f_ext_W.norm());
        const Mat3 R = rotationFromWxyz<double>(r.state.q_WB);
        drag = (R * VehicleParams{}.rotor_drag_kg_s.asDiagonal() * R.transpose() * r.state.v_W).norm();
        EXPECT_NEAR(r.state.v_W.norm(), 2.0, 0.1);
      }
    }, ref);
    EXPECT_GT(drag, 0.9);  // the drag the observer must not report
    EXPECT_LT(max_cruise, 0.06) << dir.transpose();
    EXPECT_LT(std::sqrt(sq / n), 0.04) << dir.transpose();  // speed-up included
  }
}

TEST(ObserverClosedLoop, PushAlongPlusYGivesPlusYForAYawedVehicle) {
  const Trace tr = stepRun(Vec3(0, 1.0, 0), Vec3(0.02, 0, 0), true, M_PI / 2, 5);
  const RigSample& r = tr.s.back();
  EXPECT_GT(r.estimate.f_ext_W.y(), 0.9);
  EXPECT_LT(std::abs(r.estimate.f_ext_W.x()), 0.1);
  EXPECT_LT(std::abs(r.estimate.f_ext_W.z()), 0.1);
  EXPECT_GT(r.estimate.tau_ext_B.x(), 0.015);  // body +x torque, whatever the heading
}

TEST(ObserverClosedLoop, IndiRejectsATorqueDisturbanceThatAPdLoopCannot) {
  // A 0.05 N·m roll torque: the PD attitude law settles at e_R = τ/(J k_R) ≈ 0.042 rad off its
  // desired attitude, and the vehicle drifts sideways until the position loop re-tilts the
  // desired attitude; INDI on the observer's filtered signals cancels the torque through the
  // increment τ_f − J ω̇_f, so the position hardly moves.
  auto tilt = [](bool indi) {
    ObserverRigParams p;
    p.use_indi = indi;
    p.seed = 8;
    ObserverRig rig(VehicleParams{}, p);
    rig.addEffect(std::make_shared<ConstantWrenchEffect>(Vec3::Zero(), Vec3(0.05, 0, 0), 1.0));
    double worst_pos = 0.0, tilt_end = 0.0;
    rig.run(3.0, [&](const RigSample& r) {
      worst_pos = std::max(worst_pos, (r.state.p_W - r.p_ref_W).norm());
      if (r.t_s > 2.5) tilt_end = std::max(tilt_end, attitudeErrorAngle(r.state.q_WB, Vec4(1, 0, 0, 0)));
      EXPECT_TRUE(r.state.finite());
    });
    return std::make_pair(worst_pos, tilt_end);
  };
  const auto pd = tilt(false);
  const auto indi = tilt(true);
  std::printf("PD: max pos err %.3f m, tilt %.4f rad; INDI: %.3f m, %.4f rad\n", pd.first, pd.second, indi.first,
              indi.second);
  EXPECT_GT(pd.first, 0.02);
  EXPECT_LT(indi.first, 0.2 * pd.first);
  EXPECT_LT(indi.second, 0.005);
}

TEST(ObserverClosedLoop, IndiHoldsHoverWithSensorNoise) {
  ObserverRigParams p;
  p.use_indi = true;
  ObserverRig rig(VehicleParams{}, p);
  double worst = 0.0;
  rig.run(4.0, [&](const RigSample& r) {
    if (r.t_s > 1.0) worst = std::max(worst, (r.state.p_W - r.p_ref_W).norm());
  });
  EXPECT_LT(worst, 0.02);
}

// The wall-room check: hover 0.3 m from a side wall (floor at 0, ceiling at 1.2 m), the
// estimated mean |F_z| within 10 % of the world's true value, at 0.2 / 0.6 / 1.0 m.
TEST(ObserverClosedLoop, WallRoomMeanVerticalForceMatchesTheWorld) {
  RoomSpec room;
  room.name = "wall-room";
  room.has_floor = true;
  room.floor_z_m = 0.0;
  room.has_ceiling = true;
  room.ceiling_z_m = 1.2;
  WallSpec wall;
  wall.point_m = Vec3::Zero();
  wall.normal = Vec3::UnitY();
  room.walls.push_back(wall);
  auto world = std::make_shared<World>(room);
  for (double h : {0.2, 0.6, 1.0}) {
    ObserverRigParams p;
    p.use_indi = true;
    p.seed = 11;
    // Calibrate in free air with the same IMU (same seed → same bias), then carry it over.
    ObserverRigParams free_air = p;
    free_air.start_p_W = Vec3(0, 0, 1.0);
    ObserverRig cal(VehicleParams{}, free_air);
    cal.run(0.5);
    cal.observer().startCalibration();
    cal.run(1.2);
    ASSERT_TRUE(cal.observer().calibrated());

    p.start_p_W = Vec3(0.0, 0.3, h);
    ObserverRig rig(VehicleParams{}, p);
    rig.observer().setCalibration(cal.observer().forceOffsetB(), cal.observer().torqueOffsetB());
    rig.addEffect(std::make_shared<AerodynamicEffect>(world, VehicleParams{}, AeroParams{}));
    rig.run(1.0);
    // The world's true vertical force, seen through the observer's own low-pass (the best any
    // filtered estimate can do), and for reference raw and through AERO.md's 50 ms first-order
    // low-pass.
    ButterworthParams bp;
    bp.cutoff_hz = p.observer.force.cutoff_hz;
    bp.sample_rate_hz = p.observer.step_rate_hz;
    ButterworthLowPass<1> same(bp);
    const double alpha = 1.0 - std::exp(-0.002 / 0.05);
    double fz_lp = 0.0, est = 0.0, truth = 0.0, raw = 0.0, lp50 = 0.0;
    int n = 0;
    bool first = true;
    rig.run(20.0, [&](const RigSample& r) {
      const double fz = r.truth.force_W.z();
      fz_lp = first ? fz : fz_lp + alpha * (fz - fz_lp);
      first = false;
      est += std::abs(r.estimate.f_ext_W.z());
      truth += std::abs(same.step(Eigen::Matrix<double, 1, 1>::Constant(fz))(0));
      raw += std::abs(fz);
      lp50 += std::abs(fz_lp);
      ++n;
    });
    est /= n;
    truth /= n;
    raw /= n;
    lp50 /= n;
    std::printf("wall-room h = %.1f m: estimated mean |Fz| %.3f N; true %.3f N (same filter), %.3f N raw, %.3f N (50 ms)\n",
                h, est, truth, raw, lp50);
    EXPECT_NEAR(est, truth, 0.1 * truth) << "height " << h;
    EXPECT_NEAR(est, raw, 0.1 * raw) << "height " << h;
  }
}

}  // namespace
}  // namespace dapcf
