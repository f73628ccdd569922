// Frame conversions, TIMESYNC clock mapping and the LiDAR scan datagram of the vehicle link.
#include "dapcf/link/link_protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {
namespace {

TEST(LinkProtocol, FramesKnownCases) {
  EXPECT_EQ(enuToNed(Vec3(0.0, 1.0, 2.0)), Vec3(1.0, 0.0, -2.0));  // east stays east, up is -down
  EXPECT_EQ(fluToFrd(Vec3(1.0, 2.0, 3.0)), Vec3(1.0, -2.0, -3.0));
  // Level, facing east (ENU yaw 0) is NED yaw +90°; facing north (ENU yaw 90°) is NED yaw 0.
  EXPECT_NEAR(eulerZyx(quatFluEnuToFrdNed(Vec4(1, 0, 0, 0))).z(), M_PI / 2, 1e-12);
  const Vec4 north(std::cos(M_PI / 4), 0, 0, std::sin(M_PI / 4));
  EXPECT_NEAR(eulerZyx(quatFluEnuToFrdNed(north)).z(), 0.0, 1e-12);
  EXPECT_NEAR(eulerZyx(quatFluEnuToFrdNed(north)).x(), 0.0, 1e-12);
}

TEST(LinkProtocol, FramesRotateVectorsConsistentlyAndInvertThemselves) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 200; ++i) {
    const Vec4 q = Vec4(n(rng), n(rng), n(rng), n(rng)).normalized();
    const Vec3 v(n(rng), n(rng), n(rng));
    const Vec4 q_ned = quatFluEnuToFrdNed(q);
    EXPECT_GE(q_ned(0), 0.0);
    // R_NED←FRD · v_FRD == NED of (R_ENU←FLU · v_FLU)
    EXPECT_LT((rotationFromWxyz(q_ned) * fluToFrd(v) - enuToNed(rotationFromWxyz(q) * v)).norm(), 1e-12);
    EXPECT_LT((rotationFromWxyz(quatFluEnuToFrdNed(q_ned)) - rotationFromWxyz(q)).norm(), 1e-12);
    EXPECT_EQ(enuToNed(enuToNed(v)), v);
    EXPECT_EQ(fluToFrd(fluToFrd(v)), v);
  }
}

TEST(LinkProtocol, TimeSyncTakesTheFastestExchange) {
  TimeSync ts;
  EXPECT_FALSE(ts.synced());
  EXPECT_DOUBLE_EQ(ts.toHostSeconds(123, 2'000'000'000), 2.0);  // arrival time until synced
  const std::int64_t offset = 5'000'000'000;  // vehicle clock 5 s ahead
  for (auto [host0, rtt] : {std::pair<std::int64_t, std::int64_t>{1'000'000, 4'000'000}, {2'000'000, 200'000},
                            {3'000'000, 3'000'000}})
    ts.add(host0 + rtt / 2 + offset, host0, host0 + rtt);
  EXPECT_EQ(ts.rttNs(), 200'000);
  EXPECT_EQ(ts.offsetNs(), offset);
  EXPECT_NEAR(ts.toHostSeconds(offset + 7'000'000'000, 0), 7.0, 1e-12);
  ts.add(0, 1, 2);   // no vehicle stamp: ignored
  ts.add(5, 10, 9);  // negative round trip: ignored
  EXPECT_EQ(ts.rttNs(), 200'000);
  // The window forgets: after 20 slower exchanges the old fast one is gone.
  TimeSync w(2);
  w.add(offset + 100, 0, 200);
  w.add(offset + 1000, 0, 2000);
  w.add(offset + 1500, 0, 3000);
  EXPECT_EQ(w.rttNs(), 2000);
}

TEST(LinkProtocol, ScanDatagramsRoundTripAndAreAuthenticated) {
  SigningKey key{};
  for (std::size_t i = 0; i < key.size(); ++i) key[i] = static_cast<std::uint8_t>(i);
  Eigen::Matrix3Xd pts = Eigen::Matrix3Xd::Random(3, 100) * 5.0;
  std::vector<std::uint8_t> d;
  ASSERT_TRUE(packScan(key, 3, 1.25, pts, &d));
  EXPECT_EQ(d.size(), link::kScanHeaderBytes + 12 * 100 + link::kScanTagBytes);
  ScanHeader h;
  Eigen::Matrix3Xd back(3, 10);  // grown as needed
  ASSERT_TRUE(unpackScan(key, d.data(), d.size(), false, &h, &back));
  EXPECT_EQ(h.seq, 3u);
  EXPECT_EQ(h.t_boot_s, 1.25);
  ASSERT_EQ(h.count, 100u);
  EXPECT_LT((back.leftCols(100) - pts).cwiseAbs().maxCoeff(), 1e-5);  // float32

  SigningKey other = key;
  other[0] ^= 1;
  EXPECT_FALSE(unpackScan(other, d.data(), d.size(), false, &h, &back));
  EXPECT_TRUE(unpackScan(other, d.data(), d.size(), true, &h, &back));  // allowed unauthenticated
  EXPECT_FALSE(unpackScan(key, d.data(), d.size() - 1, false, &h, &back));
  std::vector<std::uint8_t> flipped = d;
  flipped[30] ^= 0x10;
  EXPECT_FALSE(unpackScan(key, flipped.data(), flipped.size(), false, &h, &back));
  std::vector<std::uint8_t> unsigned_;
  ASSERT_TRUE(packScan(std::nullopt, 3, 1.25, pts, &unsigned_));
  EXPECT_FALSE(unpackScan(key, unsigned_.data(), unsigned_.size(), false, &h, &back));
  EXPECT_TRUE(unpackScan(std::nullopt, unsigned_.data(), unsigned_.size(), false, &h, &back));
  // Too many points for one datagram.
  EXPECT_FALSE(packScan(key, 1, 0.0, Eigen::Matrix3Xd::Zero(3, 6000), &d));
}

}  // namespace
}  // namespace dapcf
