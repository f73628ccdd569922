// CompanionLink against the simulated MAVLink vehicle on loopback: signed round trip with frame
// conversion, wrong and missing keys, malformed/truncated/replayed packets, link-loss events.
#include "dapcf/link/companion_link.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "link/link_test_util.hpp"

namespace dapcf {
namespace {

using test::CompanionEnd;
using test::eventually;
using test::keyOf;
using test::RawSocket;
using test::UdpRelay;
using test::SimVehicleEnd;
using test::sleepS;

constexpr std::uint32_t kSetActuatorControlTarget = 139;

// The vehicle loop's side of the ExternalVehicle: new commands at 500 Hz for `seconds`.
void commandFor(ExternalVehicle& ev, double seconds, const Vec4& thrust) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 1; std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(seconds); ++k) {
    RotorCommand c;
    c.t_s = 0.002 * k;
    c.thrust_N = thrust;
    ev.sendRotorCommand(c);
    sleepS(0.002);
  }
}

// The same until done() holds (a count, not a window: a slow machine sends more), or timeout_s.
bool commandUntil(ExternalVehicle& ev, double timeout_s, const Vec4& thrust, const std::function<bool()>& done) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 1; !done(); ++k) {
    if (std::chrono::steady_clock::now() - t0 > std::chrono::duration<double>(timeout_s)) return false;
    RotorCommand c;
    c.t_s = 0.002 * k;
    c.thrust_N = thrust;
    ev.sendRotorCommand(c);
    sleepS(0.002);
  }
  return true;
}

TEST(CompanionLink, SignedRoundTripDeliversTelemetryInOurFramesAndCommandsExactly) {
  const SigningKey key = keyOf(1);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  comp.link->start();
  ASSERT_TRUE(comp.link->waitHeartbeat(3.0));

  const Vec4 thrust(2.5, 2.7, 2.5, 2.6);
  ASSERT_TRUE(commandUntil(*comp.external, 20.0, thrust, [&] {
    const CompanionLinkStats s = comp.link->stats();
    return s.commands_sent > 200u && s.imu_rx > 200u && s.rotor_speed_rx > 200u && s.odometry_rx > 40u;
  }));
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  // Fractions of T_max travel as float32.
  EXPECT_LT((veh.vehicle->commandThrust() - thrust).cwiseAbs().maxCoeff(), 1e-5);

  // What the flight loops see: ENU position at the vehicle's true one, its attitude, +g along z_B.
  VehicleFeedback fb;
  comp.external->step(0.0, &fb);
  const double e0 = comp.external->stats().epoch_monotonic_s;
  // Still commanding: the vehicle's own failsafe takes over 50 ms after the last command, and
  // its hold transient is not what this checks.
  commandFor(*comp.external, 0.05, thrust);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  comp.external->step(ExternalVehicle::steadySeconds() - e0, &fb);
  ASSERT_TRUE(fb.sensors.has_odometry);
  ASSERT_TRUE(fb.sensors.has_imu);
  const VehicleState truth = veh.vehicle->state();
  EXPECT_LT((fb.sensors.odometry.p_W - truth.p_W).norm(), 0.1);
  EXPECT_GT(std::abs(fb.sensors.odometry.q_WB.dot(truth.q_WB)), 0.99);
  EXPECT_GT(fb.sensors.imu.specific_force_B.z(), 7.0);
  EXPECT_LT(fb.sensors.imu.specific_force_B.z(), 12.5);
  EXPECT_FALSE(fb.has_truth);

  // Acknowledgements still in flight when the commands stop arrive shortly after.
  EXPECT_TRUE(eventually(2.0, [&] {
    const CompanionLinkStats s = comp.link->stats();
    return s.acks > s.commands_sent * 9 / 10;
  }));
  const CompanionLinkStats s = comp.link->stats();
  EXPECT_TRUE(s.timesync_valid);
  EXPECT_EQ(s.mavlink.rejected_signature + s.mavlink.rejected_unsigned + s.mavlink.malformed, 0u);
  EXPECT_TRUE(eventually(1.0, [&] { return comp.link->stats().scans_rx >= 2; }));
  const std::vector<double> rtt = comp.link->takeRoundTrips();
  ASSERT_FALSE(rtt.empty());
  // Round trips in seconds on loopback, not clock offsets; how short they are is a benchmark's
  // business (bench link), not a test's.
  for (double r : rtt) {
    EXPECT_GT(r, 0.0);
    EXPECT_LT(r, 1.0);
  }

  EXPECT_TRUE(comp.external->lastScan().count > 0 || fb.has_scan || comp.link->stats().scans_rx > 0);
}

TEST(CompanionLink, WrongKeyOrNoKeyChangesNothingOnEitherSide) {
  const SigningKey key = keyOf(2);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  const Vec4 attack(8.0, 0.1, 8.0, 0.1);
  {
    CompanionEnd forger(veh.vehicle->localPort(), keyOf(3));
    forger.link->start();
    EXPECT_FALSE(forger.link->waitHeartbeat(0.3));  // the vehicle's telemetry is not ours either
    commandFor(*forger.external, 0.3, attack);
    // The vehicle does not answer a sender it could not authenticate (not a telemetry peer).
    EXPECT_EQ(forger.link->stats().mavlink.rx_datagrams, 0u);
    EXPECT_EQ(forger.link->stats().imu_rx, 0u);
  }
  {
    CompanionEnd unsigned_(veh.vehicle->localPort(), std::nullopt);
    unsigned_.link->start();
    commandFor(*unsigned_.external, 0.3, attack);
  }
  const MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_GT(r.mavlink.rejected_signature, 50u);
  EXPECT_GT(r.mavlink.rejected_unsigned, 50u);
  EXPECT_EQ(r.commands_accepted, 0u);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kHold);
}

TEST(CompanionLink, UnsignedTelemetryOnlyWhenAllowed) {
  SimVehicleEnd veh(std::nullopt);  // an unsigned vehicle
  veh.vehicle->start(30.0);
  CompanionEnd strict(veh.vehicle->localPort(), keyOf(4));
  strict.link->start();
  EXPECT_FALSE(strict.link->waitHeartbeat(0.5));
  EXPECT_GT(strict.link->stats().mavlink.rejected_unsigned, 100u);
  EXPECT_EQ(strict.link->stats().imu_rx, 0u);
  // A fresh vehicle: the first one streams its companion-only telemetry to `strict`.
  SimVehicleEnd veh2(std::nullopt);
  veh2.vehicle->start(30.0);
  CompanionLinkParams p;
  p.allow_unsigned_telemetry = true;
  CompanionEnd lax(veh2.vehicle->localPort(), keyOf(4), p);
  lax.link->start();
  EXPECT_TRUE(lax.link->waitHeartbeat(2.0));
  EXPECT_TRUE(eventually(1.0, [&] { return lax.link->stats().imu_rx > 50; }));
}

TEST(CompanionLink, MalformedTruncatedAndReplayedPacketsAreCountedAndDropped) {
  const SigningKey key = keyOf(5);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  const int port = veh.vehicle->localPort();
  // A genuine signed command bound to the vehicle's session, captured by a relay that does not
  // pass it on.
  std::vector<std::uint8_t> good;
  {
    UdpRelay relay(port);
    CompanionEnd comp(relay.port(), key);
    ASSERT_TRUE(comp.bind());
    relay.setForwarding(false);
    comp.link->sendCommandNow(Vec4::Constant(8.0));
    ASSERT_TRUE(eventually(1.0, [&] {
      for (const auto& d : relay.recorded())
        if (d.size() > 12 && d[0] == 0xFD && (d[7] | (d[8] << 8) | (d[9] << 16)) == kSetActuatorControlTarget) good = d;
      return !good.empty();
    }));
  }
  ASSERT_GT(good.size(), 20u);
  EXPECT_EQ(good[2] & 0x01, 0x01);  // signed
  RawSocket attacker;
  const Vec4 before = veh.vehicle->commandThrust();
  std::vector<std::uint8_t> truncated(good.begin(), good.begin() + static_cast<long>(good.size() / 2));
  std::vector<std::uint8_t> corrupt = good;
  corrupt[14] ^= 0x55;  // payload byte: CRC fails
  std::vector<std::uint8_t> junk = {0x00, 'g', 'a', 'r', 'b', 'a', 'g', 'e'};
  for (int i = 0; i < 20; ++i) {
    attacker.sendTo(port, truncated);
    attacker.sendTo(port, corrupt);
    attacker.sendTo(port, junk);
    attacker.sendTo(port, {0xFD});
    sleepS(0.002);
  }
  ASSERT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().mavlink.rx_datagrams >= 80; }));
  MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_GE(r.mavlink.truncated, 40u);
  EXPECT_GE(r.mavlink.malformed, 40u);
  EXPECT_EQ(r.commands_accepted, 0u);
  EXPECT_EQ(veh.vehicle->commandThrust(), before);

  // The genuine packet is accepted once; the same bytes again are a replay.
  attacker.sendTo(port, good);
  ASSERT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().commands_accepted == 1; }));
  EXPECT_NEAR(veh.vehicle->commandThrust()(0), 8.0, 1e-5);
  attacker.sendTo(port, good);
  ASSERT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().mavlink.rejected_signature == 1; }));
  EXPECT_EQ(veh.vehicle->record().commands_accepted, 1u);
  // A datagram of two packets: both framed (here: both replays).
  std::vector<std::uint8_t> two = good;
  two.insert(two.end(), good.begin(), good.end());
  attacker.sendTo(port, two);
  EXPECT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().mavlink.rejected_signature == 3; }));
}

TEST(CompanionLink, TelemetrySilenceIsLoggedAsLinkLossAndItsReturn) {
  const SigningKey key = keyOf(6);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  comp.link->start();
  ASSERT_TRUE(comp.link->waitHeartbeat(3.0));
  sleepS(0.2);
  comp.link->takeEvents();
  const double t_cut = ExternalVehicle::steadySeconds();
  veh.vehicle->setTransmitEnabled(false);
  sleepS(0.2);
  EXPECT_TRUE(comp.link->stats().link_lost);
  veh.vehicle->setTransmitEnabled(true);
  ASSERT_TRUE(eventually(1.0, [&] { return !comp.link->stats().link_lost; }));
  const std::vector<LinkEvent> ev = comp.link->takeEvents();
  std::string texts;
  for (const LinkEvent& e : ev) texts += e.text + "; ";
  ASSERT_EQ(ev.size(), 2u) << texts;
  EXPECT_NE(ev[0].text.find("telemetry lost"), std::string::npos);
  EXPECT_LT(ev[0].t_mono_s - t_cut, 0.05 + 0.03);
  EXPECT_NE(ev[1].text.find("telemetry back"), std::string::npos);
  EXPECT_GT(comp.link->stats().max_gap_s, 0.15);
}

// Blind, the companion sends nothing: the vehicle's own command timeout hands its motors to its
// failsafe though the flight loop keeps producing commands, and the telemetry's return hands
// them back.
TEST(CompanionLink, NoRotorCommandGoesOutWhileTheTelemetryIsLost) {
  const SigningKey key = keyOf(7);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  ASSERT_TRUE(comp.bind());
  const Vec4 hover = Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN());
  commandFor(*comp.external, 0.3, hover);
  ASSERT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  // With the telemetry flowing almost every command goes out: a few may be withheld where a
  // slow machine (an emulator, a loaded host) leaves a gap longer than
  // command_max_telemetry_age_s between two samples.
  const CompanionLinkStats healthy = comp.link->stats();
  EXPECT_LT(healthy.commands_withheld * 10, healthy.commands_sent);
  veh.vehicle->setTransmitEnabled(false);  // one way: its receiver still hears us
  commandFor(*comp.external, 0.3, hover);
  EXPECT_TRUE(comp.link->stats().link_lost);
  EXPECT_GT(comp.link->stats().commands_withheld, healthy.commands_withheld + 50u);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kFailsafeLand);
  veh.vehicle->setTransmitEnabled(true);
  commandFor(*comp.external, 0.3, hover);
  EXPECT_FALSE(comp.link->stats().link_lost);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
}

// Stale before lost: with the telemetry silent for longer than command_max_telemetry_age_s
// (but the loss not declared: telemetry_timeout_s 10 s here) the flight loop's commands are
// computed on samples that stopped arriving, and none goes out; the vehicle's own timeout
// takes the motors. The telemetry's return hands them back.
TEST(CompanionLink, NoRotorCommandGoesOutOnStaleTelemetry) {
  const SigningKey key = keyOf(8);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  CompanionLinkParams p;
  p.telemetry_timeout_s = 10.0;
  p.command_max_telemetry_age_s = 0.02;
  CompanionEnd comp(veh.vehicle->localPort(), key, p);
  ASSERT_TRUE(comp.bind());
  const Vec4 hover = Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN());
  commandFor(*comp.external, 0.3, hover);
  ASSERT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  veh.vehicle->setTransmitEnabled(false);
  sleepS(0.1);  // older than command_max_telemetry_age_s from here on
  const std::uint64_t sent = comp.link->stats().commands_sent, withheld = comp.link->stats().commands_withheld;
  commandFor(*comp.external, 0.2, hover);
  EXPECT_FALSE(comp.link->stats().link_lost);  // not declared lost: the age alone withholds
  EXPECT_EQ(comp.link->stats().commands_sent, sent);
  EXPECT_GT(comp.link->stats().commands_withheld, withheld + 50);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kFailsafeLand);
  veh.vehicle->setTransmitEnabled(true);
  commandFor(*comp.external, 0.3, hover);
  EXPECT_GT(comp.link->stats().commands_sent, sent);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
}

TEST(CompanionLink, ParamsNameTheField) {
  CompanionLinkParams p;
  p.command_rate_hz = 0.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "command_rate_hz");
  }
  p = CompanionLinkParams{};
  p.vehicle_host = "not-an-address";
  EXPECT_THROW(CompanionEnd(14560, std::nullopt, p), ConfigError);
}

}  // namespace
}  // namespace dapcf
