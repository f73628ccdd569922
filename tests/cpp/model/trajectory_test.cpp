#include "dapcf/model/trajectory.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(Trajectory, SamplesPiecesAndDerivatives) {
  TrajectoryPiece a, b;
  a.duration_s = 1.0;
  b.duration_s = 2.0;
  // x(τ) = τ² on piece a; piece b: x(τ) = 1 + 2τ + τ³.
  a.coeffs(0, 2) = 1.0;
  b.coeffs(0, 0) = 1.0;
  b.coeffs(0, 1) = 2.0;
  b.coeffs(0, 3) = 1.0;
  PolynomialTrajectory tr({a, b}, 10.0, 0.5);
  EXPECT_DOUBLE_EQ(tr.duration(), 3.0);
  EXPECT_DOUBLE_EQ(tr.endTime(), 13.0);
  FlatOutput f = tr.sample(10.5);
  EXPECT_DOUBLE_EQ(f.p.x(), 0.25);
  EXPECT_DOUBLE_EQ(f.v.x(), 1.0);
  EXPECT_DOUBLE_EQ(f.a.x(), 2.0);
  f = tr.sample(12.0);  // τ = 1 on piece b
  EXPECT_DOUBLE_EQ(f.p.x(), 4.0);
  EXPECT_DOUBLE_EQ(f.v.x(), 5.0);
  EXPECT_DOUBLE_EQ(f.a.x(), 6.0);
  EXPECT_DOUBLE_EQ(f.j.x(), 6.0);
  EXPECT_DOUBLE_EQ(f.s.x(), 0.0);
  EXPECT_DOUBLE_EQ(f.yaw, 0.5);
  f = tr.sample(20.0);  // beyond the end: hold the final point
  EXPECT_DOUBLE_EQ(f.p.x(), 1.0 + 4.0 + 8.0);
  EXPECT_DOUBLE_EQ(f.v.x(), 0.0);
  f = tr.sample(0.0);  // before the start: the first point
  EXPECT_DOUBLE_EQ(f.p.x(), 0.0);
}

TEST(Trajectory, RejectsBadPieces) {
  TrajectoryPiece a;
  a.duration_s = -1.0;
  EXPECT_THROW(PolynomialTrajectory({a}, 0.0, 0.0), ConfigError);
}

}  // namespace
}  // namespace dapcf

namespace dapcf {
namespace {

TEST(QuinticPiece, MatchesBothEndsAndRestToRestIsItsSpecialCase) {
  const Vec3 p0(0.1, -0.2, 0.3), v0(1.0, 0.5, -0.2), a0(0.3, -0.1, 0.2);
  const Vec3 p1(1.0, 0.4, 0.2), v1(-0.2, 0.0, 0.1), a1(0.0, 0.2, -0.3);
  const PolynomialTrajectory t({quinticPiece(p0, v0, a0, p1, v1, a1, 0.8)}, 2.0, 0.0);
  const FlatOutput s = t.sample(2.0), e = t.sample(2.8 - 1e-12);
  EXPECT_LT((s.p - p0).norm() + (s.v - v0).norm() + (s.a - a0).norm(), 1e-12);
  EXPECT_LT((e.p - p1).norm() + (e.v - v1).norm() + (e.a - a1).norm(), 1e-8);
  const PolynomialTrajectory r = restToRest(p0, p1, 2.0, 0.0, 0.0);
  const FlatOutput m = r.sample(1.0);
  EXPECT_LT((m.p - 0.5 * (p0 + p1)).norm(), 1e-12);
  EXPECT_NEAR(m.v.norm(), 1.875 * (p1 - p0).norm() / 2.0, 1e-12);
  EXPECT_NEAR(restToRestDuration(0.3, 0.3, 1.0), 1.875, 1e-12);
  EXPECT_NEAR(restToRestDuration(0.1, 0.3, 1.0), 1.0, 1e-12);
}

}  // namespace
}  // namespace dapcf
