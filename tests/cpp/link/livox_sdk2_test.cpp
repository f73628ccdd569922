// Livox SDK2 point packets: the emulated Mid-360's encoder against the companion's parser,
// hand-made packets for the layout, per-point times and the mount, and bad input.
#include "dapcf/link/livox_sdk2.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "dapcf/core/error.hpp"
#include "dapcf/sim/lidar.hpp"

namespace dapcf {
namespace {

constexpr std::int64_t kHostOffsetNs = 1'000'000'000'000;  // host clock − sensor clock
constexpr std::int64_t kLatencyNs = 700'000;               // every packet's delay

LidarParams mid360(int decimation, const Vec3& mount_p, const Vec3& mount_rpy) {
  LidarParams p;
  p.model = LidarModel::kMid360;
  p.mid360.decimation = decimation;
  p.mount_position_B = mount_p;
  p.mount_rpy_deg = mount_rpy;
  return p;
}

// A frame as the simulated Mid-360 makes it: one point per fired slot at its time, in the body
// frame, every 7th slot a no-return point at max range, every 11th dropped (blind zone).
LidarScan syntheticFrame(const LidarParams& lp, double t_end, std::uint32_t seed) {
  const Mid360Params& m = lp.mid360;
  const int n = m.pointsPerFrame();
  const double dt = m.decimation / m.points_per_s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  LidarScan s;
  s.points_B.resize(3, n);
  s.ranges_m.resize(n);
  s.point_t_s.resize(n);
  int k = 0;
  for (int j = 0; j < n; ++j) {
    if (j % 11 == 5) continue;
    const Vec3 d_S = Vec3(u(rng), u(rng), 0.5 * u(rng)).normalized();
    const bool none = j % 7 == 3;
    const double r = none ? m.max_range_m : 0.5 + 3.0 * (u(rng) + 1.0);
    s.points_B.col(k) = lp.mount_position_B + lp.mountRotation() * (r * d_S);
    s.ranges_m(k) = r;
    s.point_t_s(k) = t_end - (n - 1 - j) * dt;
    ++k;
  }
  s.count = k;
  s.t_s = t_end;
  s.origin_B = lp.mount_position_B;
  return s;
}

std::int64_t lastPointNs(const std::vector<std::uint8_t>& b) {
  LivoxPacketHeader h;
  EXPECT_EQ(checkLivoxPacket(b.data(), b.size(), &h), LivoxPacketCheck::kOk);
  return static_cast<std::int64_t>(h.timestamp_ns) + std::llround(h.time_interval * 100.0 / h.dot_num * (h.dot_num - 1));
}

LivoxSdk2Params receiverFor(const LidarParams& lp) {
  LivoxSdk2Params r;
  r.mount_position_B = lp.mount_position_B;
  r.mount_rpy_deg = lp.mount_rpy_deg;
  return r;
}

// Feeds every packet, arriving kLatencyNs after its last point; the number of frames completed.
int feed(LivoxSdk2Receiver& rx, const std::vector<std::vector<std::uint8_t>>& pk, int count, int* completed_at = nullptr) {
  int frames = 0;
  for (int i = 0; i < count; ++i) {
    const auto& b = pk[static_cast<std::size_t>(i)];
    if (rx.addPacket(b.data(), b.size(), lastPointNs(b) + kHostOffsetNs + kLatencyNs)) {
      ++frames;
      if (completed_at) *completed_at = i;
    }
  }
  return frames;
}

// Header of a hand-made type-1 packet with n points.
std::vector<std::uint8_t> handPacket(int n, std::uint16_t interval, std::uint64_t t_ns, std::uint16_t udp_cnt,
                                     const std::vector<Vec3>& mm) {
  std::vector<std::uint8_t> b(36 + 14 * static_cast<std::size_t>(n), 0);
  const auto len = static_cast<std::uint16_t>(b.size());
  std::memcpy(&b[1], &len, 2);
  std::memcpy(&b[3], &interval, 2);
  const auto dn = static_cast<std::uint16_t>(n);
  std::memcpy(&b[5], &dn, 2);
  std::memcpy(&b[7], &udp_cnt, 2);
  b[10] = 1;
  std::memcpy(&b[28], &t_ns, 8);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const auto v = static_cast<std::int32_t>(mm[static_cast<std::size_t>(i) % mm.size()](k));
      std::memcpy(&b[36 + 14 * static_cast<std::size_t>(i) + 4 * k], &v, 4);
    }
  const std::uint32_t c = livox::crc32(b.data() + 28, b.size() - 28);
  std::memcpy(&b[24], &c, 4);
  return b;
}

TEST(LivoxSdk2, Crc32IsTheProtocolsCrc32) {
  const char* s = "123456789";  // the CRC-32 check value of the catalogue
  EXPECT_EQ(livox::crc32(reinterpret_cast<const std::uint8_t*>(s), 9), 0xCBF43926u);
}

TEST(LivoxSdk2, EmulatorPacketsHaveTheMid360Layout) {
  const LidarParams lp = mid360(10, Vec3(0, 0, 0.05), Vec3::Zero());
  LivoxSdk2Emulator em(lp);
  std::vector<std::vector<std::uint8_t>> pk;
  const int n = em.encodeFrame(syntheticFrame(lp, 1.0, 1), &pk);
  const int slots = lp.mid360.pointsPerFrame();  // 2000
  ASSERT_EQ(n, (slots + 95) / 96);
  for (int i = 0; i < n; ++i) {
    const auto& b = pk[static_cast<std::size_t>(i)];
    LivoxPacketHeader h;
    ASSERT_EQ(checkLivoxPacket(b.data(), b.size(), &h), LivoxPacketCheck::kOk);
    EXPECT_EQ(h.version, 0);
    EXPECT_EQ(h.length, b.size());
    EXPECT_EQ(h.dot_num, i + 1 < n ? 96 : slots - 96 * (n - 1));
    EXPECT_EQ(h.udp_cnt, i);
    EXPECT_EQ(h.data_type, 1);
    EXPECT_EQ(h.time_type, 0);
    EXPECT_EQ(h.time_interval, h.dot_num * 500);  // 50 µs per kept point in 0.1 µs units
    // First point of packet i: slot 96 i of a frame whose last slot is at 1.0 s.
    EXPECT_EQ(h.timestamp_ns, static_cast<std::uint64_t>(1'000'000'000 - (slots - 1 - 96 * i) * 50'000));
  }
}

void roundTrip(livox::DataType type, double tol_m) {
  // A mount that is neither symmetric nor small: a sign or order error moves points by metres.
  const LidarParams lp = mid360(10, Vec3(0.12, -0.07, 0.09), Vec3(15.0, -30.0, 100.0));
  LivoxSdk2Emulator em(lp, type);
  LivoxSdk2Receiver rx(receiverFor(lp));
  const LidarScan in = syntheticFrame(lp, 2.0, 7);
  std::vector<std::vector<std::uint8_t>> pk;
  const int n = em.encodeFrame(in, &pk);
  int at = -1;
  ASSERT_EQ(feed(rx, pk, n, &at), 1);
  EXPECT_EQ(at, n - 1);  // delivered with its last packet, not when the next frame begins
  const LidarScan& out = rx.frame();
  int returns = 0;
  for (int i = 0; i < in.count; ++i) returns += in.ranges_m(i) < lp.mid360.max_range_m - 1e-6;
  ASSERT_EQ(out.count, returns);
  EXPECT_EQ(rx.stats().no_return, static_cast<std::uint64_t>(lp.mid360.pointsPerFrame() - returns));
  const double offset_s = static_cast<double>(kHostOffsetNs + kLatencyNs) * 1e-9;
  int k = 0;
  double worst = 0.0;
  for (int i = 0; i < in.count; ++i) {
    if (!(in.ranges_m(i) < lp.mid360.max_range_m - 1e-6)) continue;
    worst = std::max(worst, (out.points_B.col(k) - in.points_B.col(i)).norm());
    EXPECT_NEAR(out.point_t_s(k), in.point_t_s(i) + offset_s, 1e-8);  // per-point times, host clock
    EXPECT_NEAR(out.ranges_m(k), in.ranges_m(i), tol_m);
    ++k;
  }
  EXPECT_LT(worst, tol_m);
  EXPECT_NEAR(out.t_s, in.t_s + offset_s, 1e-8);  // the frame's end: its last fired slot
  EXPECT_EQ(out.origin_B, lp.mount_position_B);
  EXPECT_NEAR(rx.stats().clock_offset_s, offset_s, 1e-9);
  EXPECT_EQ(rx.stats().accepted, static_cast<std::uint64_t>(n));
  EXPECT_EQ(rx.stats().lost_packets, 0u);
}

TEST(LivoxSdk2, RoundTripCartesianHigh) { roundTrip(livox::DataType::kCartesianHigh, 1e-3); }
TEST(LivoxSdk2, RoundTripCartesianLow) { roundTrip(livox::DataType::kCartesianLow, 0.01); }

TEST(LivoxSdk2, AReceiverWithAnotherMountPutsThePointsElsewhere) {
  const LidarParams lp = mid360(10, Vec3(0.12, -0.07, 0.09), Vec3(15.0, -30.0, 100.0));
  LivoxSdk2Emulator em(lp);
  const LidarScan in = syntheticFrame(lp, 2.0, 7);
  std::vector<std::vector<std::uint8_t>> pk;
  const int n = em.encodeFrame(in, &pk);
  for (const Vec3& rpy : {Vec3(-15.0, 30.0, -100.0), Vec3(15.0, 30.0, 100.0), Vec3(100.0, -30.0, 15.0)}) {
    LivoxSdk2Params rp = receiverFor(lp);
    rp.mount_rpy_deg = rpy;
    LivoxSdk2Receiver rx(rp);
    ASSERT_EQ(feed(rx, pk, n), 1);
    double sum = 0.0;
    for (int k = 0, i = 0; i < in.count; ++i)
      if (in.ranges_m(i) < lp.mid360.max_range_m - 1e-6) sum += (rx.frame().points_B.col(k++) - in.points_B.col(i)).norm();
    EXPECT_GT(sum / rx.frame().count, 0.5) << rpy.transpose();
  }
}

TEST(LivoxSdk2, MountYawAndOffsetKnownCase) {
  // The sensor's x axis, yawed +90° on the body, points along the body's +y (left); the mount
  // position adds. A point 2 m ahead of the sensor is at (0.1, 2 − 0.2, 0.3) in the body.
  LivoxSdk2Params p;
  p.mount_position_B = Vec3(0.1, -0.2, 0.3);
  p.mount_rpy_deg = Vec3(0.0, 0.0, 90.0);
  LivoxSdk2Receiver rx(p);
  const auto b = handPacket(96, 4800, 5'000'000'000, 0, {Vec3(2000, 0, 0)});
  rx.addPacket(b.data(), b.size(), 9'000'000'000);
  // A second frame's start hands the first over.
  const auto c = handPacket(96, 4800, 5'000'000'000 + 100'000'000, 0, {Vec3(0, 0, 1000)});
  ASSERT_TRUE(rx.addPacket(c.data(), c.size(), 9'100'000'000));
  EXPECT_LT((rx.frame().points_B.col(0) - Vec3(0.1, 1.8, 0.3)).norm(), 1e-12);
  // Pitch +90° (z-y-x) turns the sensor's up (+z) into the body's forward (+x).
  p.mount_rpy_deg = Vec3(0.0, 90.0, 0.0);
  LivoxSdk2Receiver rx2(p);
  rx2.addPacket(c.data(), c.size(), 9'100'000'000);
  const auto d = handPacket(96, 4800, 5'000'000'000 + 200'000'000, 0, {Vec3(0, 0, 1000)});
  ASSERT_TRUE(rx2.addPacket(d.data(), d.size(), 9'200'000'000));
  EXPECT_LT((rx2.frame().points_B.col(0) - Vec3(0.1 + 1.0, -0.2, 0.3)).norm(), 1e-12);
}

TEST(LivoxSdk2, PointTimesAreEquallySpacedOverTimeInterval) {
  LivoxSdk2Receiver rx(LivoxSdk2Params{});
  const std::uint64_t t0 = 3'000'000'000;
  const auto b = handPacket(96, 4800, t0, 0, {Vec3(1000, 500, 100)});  // 480 µs over 96 points
  const std::int64_t arrival = 40'000'000'000;
  rx.addPacket(b.data(), b.size(), arrival);
  const auto c = handPacket(96, 4800, t0 + 100'000'000, 0, {Vec3(1000, 500, 100)});
  ASSERT_TRUE(rx.addPacket(c.data(), c.size(), arrival + 100'000'000));
  const LidarScan& f = rx.frame();
  ASSERT_EQ(f.count, 96);
  // offset = arrival − last point = 40 s − (3 s + 95 × 5 µs)
  const double offset = (arrival - static_cast<std::int64_t>(t0) - 95 * 5000) * 1e-9;
  for (int i = 0; i < 96; ++i) EXPECT_NEAR(f.point_t_s(i), (t0 + 5000.0 * i) * 1e-9 + offset, 1e-9) << i;
  EXPECT_NEAR(f.t_s, (t0 + 5000.0 * 95) * 1e-9 + offset, 1e-9);
  EXPECT_NEAR(f.point_t_s(1) - f.point_t_s(0), 5e-6, 1e-9);  // not 480 µs / 95
}

TEST(LivoxSdk2, BadPacketsAreCountedAndDropped) {
  LivoxSdk2Receiver rx(LivoxSdk2Params{});
  const auto good = handPacket(96, 4800, 1'000'000'000, 1, {Vec3(1000, 0, 0)});
  std::uint64_t expected = 0;
  auto give = [&](std::vector<std::uint8_t> b) {
    ++expected;
    EXPECT_FALSE(rx.addPacket(b.data(), b.size(), 2'000'000'000));
  };
  give(std::vector<std::uint8_t>(good.begin(), good.begin() + 20));    // shorter than the header
  give(std::vector<std::uint8_t>(good.begin(), good.end() - 1));       // shorter than its length
  EXPECT_EQ(rx.stats().truncated, 2u);
  auto longer = good;
  longer.push_back(0);
  give(longer);  // one byte beyond its length field
  auto more_dots = good;
  const std::uint16_t dn = 97;
  std::memcpy(&more_dots[5], &dn, 2);  // dot_num says 97, the data holds 96
  give(more_dots);
  EXPECT_EQ(rx.stats().bad_length, 2u);
  auto bad_crc = good;
  bad_crc[40] ^= 0x10;
  give(bad_crc);
  auto bad_stamp = good;
  bad_stamp[29] ^= 0x01;  // the timestamp is covered by the CRC too
  give(bad_stamp);
  EXPECT_EQ(rx.stats().bad_crc, 2u);
  auto version = good;
  version[0] = 1;
  give(version);
  auto no_dots = handPacket(0, 0, 1'000'000'000, 1, {Vec3(1, 1, 1)});
  give(no_dots);
  auto time_type = good;
  time_type[11] = 7;
  give(time_type);
  EXPECT_EQ(rx.stats().bad_header, 3u);
  // An absurd dot_num with a length that matches it: more points than a datagram can hold.
  std::vector<std::uint8_t> huge(36 + 8 * 8184, 0);
  const auto hl = static_cast<std::uint16_t>(huge.size());
  const std::uint16_t hd = 8184;
  std::memcpy(&huge[1], &hl, 2);
  std::memcpy(&huge[5], &hd, 2);
  huge[10] = 2;
  give(huge);
  EXPECT_EQ(rx.stats().bad_header, 4u);
  auto imu = good;
  imu[10] = 0;
  give(imu);
  auto spherical = good;
  spherical[10] = 3;
  give(spherical);
  EXPECT_EQ(rx.stats().imu, 1u);
  EXPECT_EQ(rx.stats().unsupported, 1u);
  EXPECT_EQ(rx.stats().accepted, 0u);
  EXPECT_EQ(rx.stats().packets, expected);
  EXPECT_TRUE(std::isnan(rx.stats().clock_offset_s));  // nothing bad reached the clock
  // Random datagrams (fixed seed): every one is refused and counted, none crashes.
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> len(0, 2000), byte(0, 255);
  for (int i = 0; i < 3000; ++i) {
    std::vector<std::uint8_t> b(static_cast<std::size_t>(len(rng)));
    for (auto& x : b) x = static_cast<std::uint8_t>(byte(rng));
    if (b.size() >= 3 && i % 2 == 0) {  // half of them with a consistent length field
      const auto l = static_cast<std::uint16_t>(b.size());
      std::memcpy(&b[1], &l, 2);
    }
    rx.addPacket(b.data(), b.size(), 2'000'000'000);
    ++expected;
  }
  const LivoxSdk2Stats& s = rx.stats();
  EXPECT_EQ(s.packets, expected);
  EXPECT_EQ(s.accepted + s.truncated + s.bad_length + s.bad_header + s.bad_crc + s.imu + s.unsupported + s.out_of_order,
            s.packets);
  EXPECT_EQ(s.accepted, 0u);
  EXPECT_EQ(s.frames, 0u);
}

TEST(LivoxSdk2, LostOutOfOrderAndOverflowingPacketsAreCounted) {
  LivoxSdk2Params p;
  p.max_frame_points = 200;
  LivoxSdk2Receiver rx(p);
  const std::uint64_t t0 = 1'000'000'000;
  std::vector<std::vector<std::uint8_t>> pk;
  for (int i = 0; i < 5; ++i) pk.push_back(handPacket(96, 4800, t0 + 480'000ull * i, static_cast<std::uint16_t>(i), {Vec3(1000, 0, 0)}));
  auto at = [](std::uint64_t t) { return static_cast<std::int64_t>(t) + 5'000'000; };
  rx.addPacket(pk[0].data(), pk[0].size(), at(t0));
  rx.addPacket(pk[2].data(), pk[2].size(), at(t0 + 960'000));  // packet 1 lost
  EXPECT_EQ(rx.stats().lost_packets, 1u);
  rx.addPacket(pk[1].data(), pk[1].size(), at(t0 + 960'000));  // arrives late: older than packet 2
  EXPECT_EQ(rx.stats().out_of_order, 1u);
  rx.addPacket(pk[3].data(), pk[3].size(), at(t0 + 3 * 480'000));
  EXPECT_EQ(rx.stats().points_dropped, 3u * 96 - 200);  // 288 points offered, room for 200
  const auto next = handPacket(96, 4800, t0 + 100'000'000, 0, {Vec3(1000, 0, 0)});
  ASSERT_TRUE(rx.addPacket(next.data(), next.size(), at(t0 + 100'000'000)));
  EXPECT_EQ(rx.frame().count, 200);
}

TEST(LivoxSdk2, AClockJumpRestartsTheMappingAndDropsTheFrame) {
  LivoxSdk2Receiver rx(LivoxSdk2Params{});
  const auto a = handPacket(96, 4800, 50'000'000'000, 0, {Vec3(1000, 0, 0)});
  rx.addPacket(a.data(), a.size(), 80'000'000'000);
  // The sensor rebooted: its clock starts again near 0 while the host's goes on.
  const auto b = handPacket(96, 4800, 2'000'000'000, 1, {Vec3(1000, 0, 0)});
  EXPECT_FALSE(rx.addPacket(b.data(), b.size(), 80'001'000'000));
  EXPECT_EQ(rx.stats().clock_resets, 1u);
  EXPECT_EQ(rx.stats().frames_dropped, 1u);
  EXPECT_EQ(rx.stats().out_of_order, 0u);
  EXPECT_NEAR(rx.stats().clock_offset_s, (80'001'000'000.0 - 2'000'000'000.0 - 95 * 5000) * 1e-9, 1e-9);
}

TEST(LivoxSdk2, NoReturnBeamsAreZeroUnlessSentAtMaxRange) {
  const LidarParams lp = mid360(10, Vec3(0, 0, 0.05), Vec3(0.0, 20.0, 0.0));
  const LidarScan in = syntheticFrame(lp, 2.0, 3);
  int none = 0;
  for (int i = 0; i < in.count; ++i) none += !(in.ranges_m(i) < lp.mid360.max_range_m - 1e-6);
  ASSERT_GT(none, 100);
  for (bool at_max : {false, true}) {
    LivoxSdk2Emulator em(lp, livox::DataType::kCartesianHigh, at_max);
    LivoxSdk2Receiver rx(receiverFor(lp));
    std::vector<std::vector<std::uint8_t>> pk;
    ASSERT_EQ(feed(rx, pk, em.encodeFrame(in, &pk)), 1);
    int far = 0;
    for (int k = 0; k < rx.frame().count; ++k) far += std::abs(rx.frame().ranges_m(k) - lp.mid360.max_range_m) < 1e-3;
    EXPECT_EQ(far, at_max ? none : 0);
    EXPECT_EQ(rx.frame().count, in.count - (at_max ? 0 : none));
    EXPECT_EQ(rx.stats().no_return, static_cast<std::uint64_t>(lp.mid360.pointsPerFrame() - rx.frame().count));
  }
}

TEST(LivoxSdk2, EmulatorRefusesTheGridModel) {
  LidarParams p;  // spinning16
  EXPECT_THROW(LivoxSdk2Emulator{p}, ConfigError);
  p.model = LidarModel::kMid360;
  EXPECT_THROW(LivoxSdk2Emulator(p, livox::DataType::kSpherical), ConfigError);
}

}  // namespace
}  // namespace dapcf
