// The simulated MAVLink vehicle: hold before the companion takes over, the script's command
// timeout (land or cut) and recovery, absolute-deadline physics.
#include "dapcf/runtime/mavlink_sim_vehicle.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "dapcf/runtime/clock.hpp"
#include "runtime/link_test_util.hpp"

namespace dapcf {
namespace {

using test::CompanionEnd;
using test::eventually;
using test::keyOf;
using test::SimVehicleEnd;
using test::sleepS;

void commandFor(CompanionLink& link, double seconds, const Vec4& thrust) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    link.sendCommandNow(thrust);
    sleepS(0.002);
  }
}

// The last event containing `what` (its vehicle boot time and text).
LinkEvent lastEvent(const MavlinkSimVehicle& v, const std::string& what) {
  LinkEvent out{kNaN, ""};
  for (const LinkEvent& e : v.events())
    if (e.text.find(what) != std::string::npos) out = e;
  return out;
}

TEST(MavlinkSimVehicle, HoldsUntilCommandedThenLandsOnSilenceAndRecovers) {
  const SigningKey key = keyOf(7);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  sleepS(0.5);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kHold);
  // Its own hold loop (PD, no integrator: ground effect at 0.3 m pulls it a few centimetres).
  EXPECT_LT((veh.vehicle->state().p_W - Vec3(-0.6, 0.0, 0.3)).norm(), 0.08);
  EXPECT_LT(veh.vehicle->state().v_W.norm(), 0.2);

  CompanionEnd comp(veh.vehicle->localPort(), key);
  const double hover = VehicleParams{}.hoverThrustPerRotorN();
  setThreadRealtimePriority(30);  // this thread plays the flight loop (where permitted)
  commandFor(*comp.link, 0.2, Vec4::Constant(hover));
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  const double t_stop = veh.vehicle->bootSeconds();
  ASSERT_TRUE(eventually(0.5, [&] { return veh.vehicle->mode() == SimVehicleMode::kFailsafeLand; }));
  const LinkEvent fs = lastEvent(*veh.vehicle, "command timeout");
  ASSERT_TRUE(std::isfinite(fs.t_mono_s));
  EXPECT_GE(fs.t_mono_s, t_stop - 0.01);
  EXPECT_LE(fs.t_mono_s, t_stop + 0.05 + 0.03);
  // The silence the vehicle measured: past the 50 ms bound by at most its 1 kHz tick plus slack.
  double silence_ms = 0.0;
  ASSERT_EQ(std::sscanf(fs.text.c_str(), "command timeout (%lf ms", &silence_ms), 1) << fs.text;
  EXPECT_GE(silence_ms, 50.0);
  EXPECT_LE(silence_ms, 50.0 + 30.0);
  const double z0 = veh.vehicle->state().p_W.z();
  sleepS(0.8);
  EXPECT_LT(veh.vehicle->state().p_W.z(), z0 - 0.05);  // its own descent
  commandFor(*comp.link, 0.05, Vec4::Constant(hover));
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  EXPECT_TRUE(std::isfinite(lastEvent(*veh.vehicle, "commands back").t_mono_s));

  const MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_GT(r.physics_steps, 1000u);
  EXPECT_NEAR(r.sim_time_s, veh.vehicle->bootSeconds(), 0.05);  // physics keeps the wall clock
  EXPECT_FALSE(r.collided);
}

TEST(MavlinkSimVehicle, CutFailsafeStopsTheMotors) {
  const SigningKey key = keyOf(8);
  MavlinkSimVehicleParams p;
  p.failsafe = VehicleFailsafe::kCut;
  p.command_timeout_s = 0.03;
  SimVehicleEnd veh(key, p);
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  commandFor(*comp.link, 0.1, Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN()));
  ASSERT_TRUE(eventually(0.3, [&] { return veh.vehicle->mode() == SimVehicleMode::kFailsafeCut; }));
  sleepS(0.2);
  const VehicleState s = veh.vehicle->state();
  EXPECT_LT(s.v_W.z(), -0.5);  // falling
  EXPECT_LT(s.thrust_N.maxCoeff(), 0.5);
}

TEST(MavlinkSimVehicle, StopsAtItsDuration) {
  SimVehicleEnd veh(std::nullopt);
  veh.vehicle->start(0.3);
  EXPECT_TRUE(veh.vehicle->wait(2.0));
  EXPECT_NEAR(veh.vehicle->record().sim_time_s, 0.3, 1e-6);
}

TEST(MavlinkSimVehicle, ParamsNameTheField) {
  MavlinkSimVehicleParams p;
  p.hold_p_W = Vec3::Zero();
  p.ground_z_m = 0.0;
  p.command_timeout_s = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "command_timeout_s");
  }
}

}  // namespace
}  // namespace dapcf
