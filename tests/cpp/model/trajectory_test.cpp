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
