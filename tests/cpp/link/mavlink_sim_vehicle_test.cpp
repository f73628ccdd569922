// The simulated MAVLink vehicle: hold before the companion takes over, the script's command
// timeout (land or cut) and recovery, absolute-deadline physics.
#include "dapcf/link/mavlink_sim_vehicle.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <memory>
#include <thread>

#include "dapcf/core/quaternion.hpp"
#include "dapcf/runtime/clock.hpp"
#include "link/link_test_util.hpp"

namespace dapcf {
namespace {

using test::CompanionEnd;
using test::eventually;
using test::keyOf;
using test::RawSocket;
using test::SimVehicleEnd;
using test::sleepS;
using test::UdpRelay;

void commandFor(CompanionLink& link, double seconds, const Vec4& thrust) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    link.sendCommandNow(thrust);
    sleepS(0.002);
  }
}

// Commands at 500 Hz until done() holds or timeout_s passes: a count, not a window, so a slow
// machine (a loaded CI host, an emulator) sends more of them instead of failing.
bool commandUntil(CompanionLink& link, double timeout_s, const Vec4& thrust, const std::function<bool()>& done) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!done()) {
    if (std::chrono::steady_clock::now() > end) return false;
    link.sendCommandNow(thrust);
    sleepS(0.002);
  }
  return true;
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
  ASSERT_TRUE(comp.bind());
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
  ASSERT_TRUE(comp.bind());
  commandFor(*comp.link, 0.1, Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN()));
  ASSERT_TRUE(eventually(0.3, [&] { return veh.vehicle->mode() == SimVehicleMode::kFailsafeCut; }));
  sleepS(0.2);
  const VehicleState s = veh.vehicle->state();
  EXPECT_LT(s.v_W.z(), -0.5);  // falling
  EXPECT_LT(s.thrust_N.maxCoeff(), 0.5);
  // Disarmed: later valid commands do not hand the motors back.
  const std::uint64_t rejected = veh.vehicle->record().commands_rejected;
  commandFor(*comp.link, 0.1, Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN()));
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kFailsafeCut);
  EXPECT_GT(veh.vehicle->record().commands_rejected, rejected);
}

// The land detector's classification of a first contact: the floor, slow and upright is a
// touchdown; a wall, a fast floor contact or a lean past the crash check's 30° is a collision.
TEST(MavlinkSimVehicle, OnlyASlowUprightFloorContactIsATouchdown) {
  const MavlinkSimVehicleParams p;
  CollisionReport floor;
  floor.collided = true;
  floor.normal_W = Vec3::UnitZ();
  VehicleState s = VehicleState::hover(Vec3(1.0, 0.0, 0.06), 2.0);
  s.v_W = Vec3(0.1, 0.0, -0.5);  // LAND's 0.5 m/s
  EXPECT_TRUE(isTouchdown(floor, s, p));
  CollisionReport wall = floor;
  wall.normal_W = Vec3(0.0, 1.0, 0.0);
  EXPECT_FALSE(isTouchdown(wall, s, p));
  CollisionReport slope = floor;  // a floor sloped 20°: still the floor
  slope.normal_W = Vec3(0.0, std::sin(0.35), std::cos(0.35));
  EXPECT_TRUE(isTouchdown(slope, s, p));
  VehicleState fast = s;
  fast.v_W = Vec3(0.0, 0.0, -1.2);  // past the land detector's 1 m/s
  EXPECT_FALSE(isTouchdown(floor, fast, p));
  VehicleState leaning = s;
  leaning.q_WB = quatFromRotationVector(Vec3(0.6, 0.0, 0.0));  // 34°
  EXPECT_FALSE(isTouchdown(floor, leaning, p));
  VehicleState nan = s;
  nan.v_W = nanVec3();
  EXPECT_FALSE(isTouchdown(floor, nan, p));
}

// Motors cut at 0.3 m: it falls onto the floor at ≈ 2 m/s, past the land detector's 1 m/s: a
// collision.
TEST(MavlinkSimVehicle, AFallOntoTheFloorIsACollision) {
  const SigningKey key = keyOf(13);
  MavlinkSimVehicleParams p;
  p.failsafe = VehicleFailsafe::kCut;
  SimVehicleEnd veh(key, p);
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  ASSERT_TRUE(comp.bind());
  commandFor(*comp.link, 0.1, Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN()));
  ASSERT_TRUE(eventually(1.5, [&] { return veh.vehicle->record().collided; }));
  EXPECT_FALSE(veh.vehicle->record().touched_down);
}

// Signed SET_ATTITUDE_TARGET at 500 Hz for `seconds`; calls sample() after each.
void rateTargetFor(CompanionLink& link, double seconds, const Vec3& w_B, double thrust,
                   const std::function<void(double)>& sample = nullptr) {
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (t >= seconds) break;
    link.sendRateTargetNow(w_B, thrust);
    sleepS(0.002);
    if (sample) sample(t);
  }
}

MavlinkSimVehicleParams stockParams() {
  MavlinkSimVehicleParams p;
  p.firmware = SimFirmware::kStock;
  return p;
}

// Still in its own hold at the take-off point, level: the ignored or rejected targets asked
// for 3 rad/s of roll or 90 % thrust.
void expectHolding(const MavlinkSimVehicle& v) {
  const VehicleState s = v.state();
  EXPECT_LT((s.p_W - Vec3(-0.6, 0.0, 0.3)).norm(), 0.1);
  EXPECT_GT(rotationFromWxyz(s.q_WB)(2, 2), std::cos(0.15));
}

double hoverFraction() {
  const VehicleParams vp;
  return vp.hoverThrustPerRotorN() / vp.rotor_thrust_max_N;
}

// The stock rate loop tracks a body-rate step on all three axes. The step has y and z
// components, whose sign FRD ↔ FLU flips: a vehicle reading the wire's FRD rates as FLU would
// turn the other way on pitch and yaw and miss by 1.2 / 1.0 rad/s.
TEST(MavlinkSimVehicle, StockFirmwareTracksABodyRateStep) {
  const SigningKey key = keyOf(9);
  SimVehicleEnd veh(key, stockParams());
  veh.vehicle->start(30.0);
  sleepS(0.5);  // its own hold settles first
  CompanionEnd comp(veh.vehicle->localPort(), key);
  setThreadRealtimePriority(30);  // this thread plays the companion's loop (where permitted)
  Vec3 w_hold_max = Vec3::Zero();
  rateTargetFor(*comp.link, 0.4, Vec3::Zero(), hoverFraction(), [&](double t) {
    if (t > 0.2) w_hold_max = w_hold_max.cwiseMax(veh.vehicle->state().w_B.cwiseAbs());
  });
  ASSERT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  std::printf("zero-rate target: max |w| %.3f %.3f %.3f\n", w_hold_max.x(), w_hold_max.y(), w_hold_max.z());
  // The tunnel entrance's turbulent aerodynamic torque (≈ 0.018 Nm mean norm, `dapcf.world
  // probe`) moves it by up to ≈ 0.17 rad/s against the 0.05 s rate loop.
  EXPECT_LT(w_hold_max.maxCoeff(), 0.25);
  const Vec4 tgt = veh.vehicle->attitudeTarget();
  EXPECT_NEAR(tgt(0), hoverFraction(), 1e-6);

  const Vec3 step(0.8, -0.6, 0.5);  // FLU: roll right... (x), nose up (−y), yaw left (+z)
  Vec3 err_sum = Vec3::Zero(), err_max = Vec3::Zero();
  int n = 0;
  double t_reach = kNaN;
  rateTargetFor(*comp.link, 0.55, step, hoverFraction(), [&](double t) {
    const Vec3 e = veh.vehicle->state().w_B - step;
    if (std::isnan(t_reach) && e.cwiseAbs().maxCoeff() < 0.1) t_reach = t;
    if (t < 0.3) return;
    err_sum += e.cwiseAbs();
    err_max = err_max.cwiseMax(e.cwiseAbs());
    ++n;
  });
  ASSERT_GT(n, 30);
  const Vec3 err_mean = err_sum / n;
  std::printf("rate step: reached within 0.1 rad/s after %.3f s; after 0.3 s mean |e| %.3f %.3f %.3f, max %.3f %.3f %.3f\n",
              t_reach, err_mean.x(), err_mean.y(), err_mean.z(), err_max.x(), err_max.y(), err_max.z());
  EXPECT_LT(t_reach, 0.3);
  EXPECT_LT(err_mean.maxCoeff(), 0.06);
  EXPECT_LT(err_max.maxCoeff(), 0.2);
  const Vec4 tgt2 = veh.vehicle->attitudeTarget();
  EXPECT_LT((tgt2.tail<3>() - step).norm(), 1e-6);  // FRD on the wire, FLU inside
}

TEST(MavlinkSimVehicle, EachFirmwareIgnoresTheOtherCommand) {
  const SigningKey key = keyOf(10);
  const double hover = VehicleParams{}.hoverThrustPerRotorN();
  {
    SimVehicleEnd stock(key, stockParams());
    stock.vehicle->start(30.0);
    CompanionEnd comp(stock.vehicle->localPort(), key);
    commandFor(*comp.link, 0.15, Vec4::Constant(hover));  // SET_ACTUATOR_CONTROL_TARGET
    ASSERT_TRUE(eventually(0.5, [&] { return stock.vehicle->record().commands_ignored > 30; }));
    const MavlinkSimVehicleRecord r = stock.vehicle->record();
    EXPECT_EQ(r.commands_accepted, 0u);
    EXPECT_EQ(r.firmware, SimFirmware::kStock);
    EXPECT_EQ(stock.vehicle->mode(), SimVehicleMode::kHold);
    EXPECT_EQ(r.mavlink.rejected_signature + r.mavlink.rejected_unsigned, 0u);
  }
  {
    SimVehicleEnd lua(key);
    lua.vehicle->start(30.0);
    CompanionEnd comp(lua.vehicle->localPort(), key);
    rateTargetFor(*comp.link, 0.15, Vec3(1.0, 0.0, 0.0), 0.9);
    ASSERT_TRUE(eventually(0.5, [&] { return lua.vehicle->record().commands_ignored > 30; }));
    EXPECT_EQ(lua.vehicle->record().commands_accepted, 0u);
    EXPECT_EQ(lua.vehicle->mode(), SimVehicleMode::kHold);
    EXPECT_TRUE(lua.vehicle->attitudeTarget().hasNaN());
    expectHolding(*lua.vehicle);
  }
}

TEST(MavlinkSimVehicle, StockRejectsUnsignedAndWrongKeyAttitudeTargets) {
  const SigningKey key = keyOf(11);
  SimVehicleEnd veh(key, stockParams());
  veh.vehicle->start(30.0);
  {
    CompanionEnd forger(veh.vehicle->localPort(), keyOf(12));
    rateTargetFor(*forger.link, 0.15, Vec3(3.0, 0.0, 0.0), 1.0);
    CompanionEnd unsigned_(veh.vehicle->localPort(), std::nullopt);
    rateTargetFor(*unsigned_.link, 0.15, Vec3(3.0, 0.0, 0.0), 1.0);
  }
  ASSERT_TRUE(eventually(0.5, [&] {
    const MavlinkSimVehicleRecord r = veh.vehicle->record();
    return r.mavlink.rejected_signature > 30 && r.mavlink.rejected_unsigned > 30;
  }));
  const MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_EQ(r.commands_accepted, 0u);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kHold);
  EXPECT_TRUE(veh.vehicle->attitudeTarget().hasNaN());
  expectHolding(*veh.vehicle);
}

TEST(MavlinkSimVehicle, StockFirmwareTimesOutToItsFailsafeAndRecovers) {
  const SigningKey key = keyOf(13);
  SimVehicleEnd veh(key, stockParams());
  veh.vehicle->start(30.0);
  CompanionEnd comp(veh.vehicle->localPort(), key);
  setThreadRealtimePriority(30);
  rateTargetFor(*comp.link, 0.2, Vec3::Zero(), hoverFraction());
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  const double t_stop = veh.vehicle->bootSeconds();
  ASSERT_TRUE(eventually(0.5, [&] { return veh.vehicle->mode() == SimVehicleMode::kFailsafeLand; }));
  const LinkEvent fs = lastEvent(*veh.vehicle, "command timeout");
  ASSERT_TRUE(std::isfinite(fs.t_mono_s));
  EXPECT_LE(fs.t_mono_s, t_stop + 0.05 + 0.03);
  double silence_ms = 0.0;
  ASSERT_EQ(std::sscanf(fs.text.c_str(), "command timeout (%lf ms", &silence_ms), 1) << fs.text;
  EXPECT_GE(silence_ms, 50.0);
  EXPECT_LE(silence_ms, 50.0 + 30.0);
  const double z0 = veh.vehicle->state().p_W.z();
  sleepS(0.8);
  EXPECT_LT(veh.vehicle->state().p_W.z(), z0 - 0.05);  // its own descent
  rateTargetFor(*comp.link, 0.05, Vec3::Zero(), hoverFraction());
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  EXPECT_TRUE(std::isfinite(lastEvent(*veh.vehicle, "commands back").t_mono_s));
}

// Datagrams from more ports than the peer table holds (1-byte ones, as the attack, and
// MAVLink 2 headers with a bad checksum) before and while the companion connects: none takes a place in the table,
// so the signed companion gets its heartbeat, session and odometry and its commands fly.
TEST(MavlinkSimVehicle, PeerTableFloodDoesNotBlockASignedCompanion) {
  const SigningKey key = keyOf(14);
  MavlinkSimVehicleParams p;
  p.max_peers = 8;
  SimVehicleEnd veh(key, p);
  veh.vehicle->start(30.0);
  const int port = veh.vehicle->localPort();
  std::atomic<bool> flooding{true};
  std::thread flood([&] {
    std::vector<std::unique_ptr<RawSocket>> socks;
    for (int i = 0; i < 16; ++i) socks.push_back(std::make_unique<RawSocket>());
    const std::vector<std::uint8_t> hb = {0xFD, 9, 0, 0, 0, 42, 191, 0, 0, 0, 0, 0, 0, 0, 18, 8, 0, 0, 3, 0, 0};
    while (flooding.load()) {
      for (auto& s : socks) {
        s->sendTo(port, {0x00});
        s->sendTo(port, hb);
      }
      sleepS(0.05);
    }
  });
  sleepS(0.3);  // the table would be full by now
  CompanionEnd comp(port, key);
  const bool bound = comp.bind();
  const double hover = VehicleParams{}.hoverThrustPerRotorN();
  // The mode is read while the commands still flow: once they stop, the vehicle's command
  // timeout hands the motors back, sooner than a loaded machine joins the flood thread.
  SimVehicleMode mode = SimVehicleMode::kHold;
  if (bound) {
    commandFor(*comp.link, 0.3, Vec4::Constant(hover));
    mode = veh.vehicle->mode();
  }
  flooding = false;
  flood.join();
  ASSERT_TRUE(bound) << "no signed heartbeat and session under the flood";
  EXPECT_EQ(mode, SimVehicleMode::kCompanion);
  // Counts, not rates: a loaded CI machine delivers fewer per second, but any acknowledged command
  // and any odometry at all means the flood did not lock the companion out.
  EXPECT_GT(comp.link->stats().odometry_rx, 0u);
  EXPECT_GT(comp.link->stats().acks, 0u);
  EXPECT_GT(veh.vehicle->record().mavlink.rx_datagrams, 64u);  // the flood did arrive (≥ 2 rounds of 32)
}

// Commands recorded in one boot and replayed to the next (same key, same boot counter file): the
// signatures still hold and the timestamps are within MAVLink's one-minute window for a new
// stream, but the session is the old boot's, so none is applied.
TEST(MavlinkSimVehicle, RestartedVehicleRefusesCommandsReplayedFromTheLastBoot) {
  const SigningKey key = keyOf(15);
  char dir[] = "/tmp/dapcf_session_XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  MavlinkSimVehicleParams p;
  p.state_file = std::string(dir) + "/boot";
  std::vector<std::vector<std::uint8_t>> recorded;
  std::uint32_t first_session = 0;
  {
    SimVehicleEnd veh(key, p);
    first_session = veh.vehicle->session();
    EXPECT_EQ(first_session, 1u);  // a fresh counter
    veh.vehicle->start(30.0);
    UdpRelay relay(veh.vehicle->localPort());
    CompanionEnd comp(relay.port(), key);
    ASSERT_TRUE(comp.bind());
    EXPECT_EQ(comp.link->stats().vehicle_session, first_session);
    ASSERT_TRUE(commandUntil(*comp.link, 10.0, Vec4::Constant(VehicleParams{}.hoverThrustPerRotorN()),
                             [&] { return veh.vehicle->record().commands_accepted > 50u; }));
    EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
    recorded = relay.recorded();
  }
  SimVehicleEnd veh(key, p);  // the reboot
  EXPECT_EQ(veh.vehicle->session(), first_session + 1);
  veh.vehicle->start(30.0);
  RawSocket attacker;
  std::size_t commands = 0;
  for (const auto& d : recorded) {
    if (d.size() > 12 && d[0] == 0xFD && (d[7] | (d[8] << 8) | (d[9] << 16)) == 139) ++commands;
    attacker.sendTo(veh.vehicle->localPort(), d);
    sleepS(0.0005);
  }
  ASSERT_GT(commands, 50u);
  ASSERT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().rejected_session >= commands; }));
  const MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_EQ(r.commands_accepted, 0u);
  EXPECT_EQ(r.mavlink.rejected_signature, 0u);  // MAVLink signing alone would have let them in
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kHold);
  std::remove(p.state_file.c_str());
  ::rmdir(dir);
}

// A restarted companion (its sequence from 1 again, a new session) takes over once it has the
// vehicle's session; the old companion's recorded commands are refused afterwards.
TEST(MavlinkSimVehicle, RestartedCompanionRegainsControlAndTheOldStreamIsRefused) {
  const SigningKey key = keyOf(16);
  SimVehicleEnd veh(key);
  veh.vehicle->start(30.0);
  const double hover = VehicleParams{}.hoverThrustPerRotorN();
  std::vector<std::vector<std::uint8_t>> old;
  std::uint32_t old_session = 0;
  {
    UdpRelay relay(veh.vehicle->localPort());
    CompanionEnd first(relay.port(), key);
    ASSERT_TRUE(first.bind());
    old_session = first.link->stats().companion_session;
    // More than the 50 replays the end of the test needs to see refused.
    ASSERT_TRUE(commandUntil(*first.link, 10.0, Vec4::Constant(hover),
                             [&] { return veh.vehicle->record().commands_accepted > 60u; }));
    EXPECT_EQ(veh.vehicle->record().companion_session, old_session);
    old = relay.recorded();
  }
  const std::uint64_t before = veh.vehicle->record().commands_accepted;
  CompanionEnd second(veh.vehicle->localPort(), key);
  ASSERT_TRUE(second.bind());
  ASSERT_NE(second.link->stats().companion_session, old_session);
  ASSERT_TRUE(commandUntil(*second.link, 10.0, Vec4(hover, hover + 0.2, hover, hover + 0.2), [&] {
    return veh.vehicle->record().commands_accepted > before + 50 && second.link->stats().acks > 50u;
  }));
  const MavlinkSimVehicleRecord r = veh.vehicle->record();
  EXPECT_EQ(r.companion_session, second.link->stats().companion_session);
  EXPECT_EQ(veh.vehicle->mode(), SimVehicleMode::kCompanion);
  EXPECT_TRUE(std::isfinite(lastEvent(*veh.vehicle, "took over from").t_mono_s));
  // The first companion's stream replayed: its signing timestamps are older than the second's.
  RawSocket attacker;
  const std::uint64_t sig_before = veh.vehicle->record().mavlink.rejected_signature;
  for (const auto& d : old) attacker.sendTo(veh.vehicle->localPort(), d);
  ASSERT_TRUE(eventually(1.0, [&] { return veh.vehicle->record().mavlink.rejected_signature > sig_before + 50; }));
  EXPECT_EQ(veh.vehicle->record().commands_accepted, r.commands_accepted);
  EXPECT_EQ(veh.vehicle->record().companion_session, second.link->stats().companion_session);
}

TEST(MavlinkSimVehicle, BootCounterFileNamesItsProblem) {
  char dir[] = "/tmp/dapcf_session_XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string path = std::string(dir) + "/boot";
  if (std::FILE* f = std::fopen(path.c_str(), "w")) {
    std::fputs("not a number\n", f);
    std::fclose(f);
  }
  MavlinkSimVehicleParams p;
  p.state_file = path;
  try {
    SimVehicleEnd veh(std::nullopt, p);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "state_file");
  }
  std::remove(path.c_str());
  ::rmdir(dir);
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

TEST(MavlinkSimVehicle, RateLoopParamsNameTheField) {
  MavlinkSimVehicleParams p;
  p.hold_p_W = Vec3::Zero();
  p.ground_z_m = 0.0;
  p.validate();
  p.rate_pitch.imax = 2.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "rate_pitch.imax");
  }
}


// The parameter table (the wire side is tested with pymavlink in test_vehicle_check.py).
TEST(MavlinkSimVehicleParamTable, TypesAsArduPilotDeclaresThem) {
  EXPECT_EQ(arduPilotParamType("SCR_ENABLE"), SimParamType::kInt8);
  EXPECT_EQ(arduPilotParamType("FRAME_CLASS"), SimParamType::kInt8);
  EXPECT_EQ(arduPilotParamType("SERIAL1_PROTOCOL"), SimParamType::kInt8);
  EXPECT_EQ(arduPilotParamType("BRD_SER2_RTSCTS"), SimParamType::kInt8);
  EXPECT_EQ(arduPilotParamType("SERVO4_FUNCTION"), SimParamType::kInt16);
  EXPECT_EQ(arduPilotParamType("SERVO16_FUNCTION"), SimParamType::kInt16);
  EXPECT_EQ(arduPilotParamType("RC7_OPTION"), SimParamType::kInt16);
  EXPECT_EQ(arduPilotParamType("SYSID_THISMAV"), SimParamType::kInt16);
  EXPECT_EQ(arduPilotParamType("SERIAL1_BAUD"), SimParamType::kInt32);
  EXPECT_EQ(arduPilotParamType("SCR_VM_I_COUNT"), SimParamType::kInt32);
  EXPECT_EQ(arduPilotParamType("MOT_SPIN_MIN"), SimParamType::kReal32);
  EXPECT_EQ(arduPilotParamType("DPC_TIMEOUT_MS"), SimParamType::kReal32);  // a script's parameter
  // Only the numbered families match, not names that merely share a prefix or suffix.
  EXPECT_EQ(arduPilotParamType("SERVO_FUNCTION"), SimParamType::kReal32);
  EXPECT_EQ(arduPilotParamType("SERVO123_FUNCTION"), SimParamType::kReal32);
  EXPECT_EQ(arduPilotParamType("SERVOX_FUNCTION"), SimParamType::kReal32);
}

TEST(MavlinkSimVehicleParamTable, StoredAsSetFloatStoresIt) {
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt16, 2.999f), 3.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt16, 2.98f), 2.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt16, -2.999f), -3.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt8, 300.0f), 127.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt8, -300.0f), -128.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt16, 1e6f), 32767.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kInt32, 921.0f), 921.0f);
  EXPECT_EQ(arduPilotStoredValue(SimParamType::kReal32, 0.15f), 0.15f);
}

TEST(MavlinkSimVehicleParamTable, ServesTheTableItWasGivenAndNamesABadEntry) {
  SimVehicleEnd veh(std::nullopt);
  veh.vehicle->setParameters({{"SCR_ENABLE", 1.0}, {"MOT_SPIN_MIN", 0.15}, {"SCHED_LOOP_RATE", 399.999}});
  const std::vector<SimParam> t = veh.vehicle->parameters();
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0].name, "SCR_ENABLE");
  EXPECT_EQ(t[0].type, SimParamType::kInt8);
  EXPECT_EQ(t[1].value, 0.15f);
  EXPECT_EQ(t[2].value, 400.0f);
  const std::vector<std::pair<std::vector<std::pair<std::string, double>>, std::string>> bad = {
      {{{"", 1.0}}, "parameters."},
      {{{"A_NAME_OF_17_CHRS", 1.0}}, "parameters.A_NAME_OF_17_CHRS"},
      {{{"lower", 1.0}}, "parameters.lower"},
      {{{"X", kNaN}}, "parameters.X"},
      {{{"X", 1.0}, {"X", 2.0}}, "parameters.X"},
  };
  for (const auto& [values, field] : bad) {
    try {
      veh.vehicle->setParameters(values);
      FAIL() << field;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.field(), field);
    }
  }
  EXPECT_EQ(veh.vehicle->parameters().size(), 3u);  // a refused table changes nothing
}

TEST(MavlinkSimVehicleParamTable, SkipEveryIsBounded) {
  MavlinkSimVehicleParams p;
  p.hold_p_W = Vec3::Zero();
  p.ground_z_m = 0.0;
  p.param_list_skip_every = -1;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "param_list_skip_every");
  }
}

}  // namespace
}  // namespace dapcf
