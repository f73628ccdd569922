#include "dapcf/planning/trajectory_certifier.hpp"

#include <gtest/gtest.h>

#include "planning/tunnel_fixtures.hpp"

namespace dapcf {
namespace {

// Straight-line quintic rest-to-rest from a to b in time T (minimum-jerk profile).
PolynomialTrajectory line(const Vec3& a, const Vec3& b, double T) {
  TrajectoryPiece p;
  p.duration_s = T;
  const Vec3 d = b - a;
  p.coeffs.col(0) = a;
  p.coeffs.col(3) = 10.0 * d / std::pow(T, 3);
  p.coeffs.col(4) = -15.0 * d / std::pow(T, 4);
  p.coeffs.col(5) = 6.0 * d / std::pow(T, 5);
  return PolynomialTrajectory({p}, 0.0, 0.0);
}

class CertifierTest : public ::testing::Test {
 protected:
  testing::Tunnel tunnel;
  VoxelGrid grid = testing::makeGrid(tunnel);
  TrajectoryCertifier cert;
  KinematicLimits lim;
  void SetUp() override { lim.v_max = SpeedLimitProfile::constant(1.0); }
};

TEST_F(CertifierTest, PassesTheCentreLine) {
  CertificateReport r;
  // Peak speed of the min-jerk profile is 1.875 d/T: 3.6 m in 8 s → 0.84 m/s.
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 8.0), grid, lim, &r), Status::kOk);
  EXPECT_TRUE(r.certified);
  EXPECT_NEAR(r.min_clearance_m, 0.3, 0.03);
  EXPECT_NEAR(r.max_speed_m_s, 1.875 * 3.6 / 8.0, 0.01);
}

TEST_F(CertifierTest, CatchesAWallGraze) {
  CertificateReport r;
  // 0.12 m off the centre line: the distance field at the CoM is 0.18 m < 0.2 m.
  EXPECT_EQ(cert.certify(line(Vec3(0, 0.12, 0.3), Vec3(3.6, 0.12, 0.3), 8.0), grid, lim, &r), Status::kInfeasible);
  EXPECT_FALSE(r.certified);
  EXPECT_EQ(r.failure, CertificateFailure::kClearance);
  EXPECT_LT(r.min_clearance_m, cert.requiredClearance());
}

TEST_F(CertifierTest, CatchesSpeedAccelerationAndJerk) {
  CertificateReport r;
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 5.0), grid, lim, &r), Status::kInfeasible);
  EXPECT_EQ(r.failure, CertificateFailure::kSpeed);
  KinematicLimits loose = lim;
  loose.v_max = SpeedLimitProfile::constant(5.0);
  loose.a_max_m_s2 = 0.3;
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 5.0), grid, loose, &r), Status::kInfeasible);
  EXPECT_EQ(r.failure, CertificateFailure::kAcceleration);
  loose.a_max_m_s2 = 10.0;
  loose.j_max_m_s3 = 0.5;
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 5.0), grid, loose, &r), Status::kInfeasible);
  EXPECT_EQ(r.failure, CertificateFailure::kJerk);
  // Clearance-only mode ignores the kinematics.
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 5.0), grid, lim, &r, -1e300, false), Status::kOk);
}

TEST_F(CertifierTest, UnknownSpaceFails) {
  grid.setBox(Vec3(1.5, -0.3, 0.0), Vec3(1.6, 0.3, 0.6), Occupancy::kUnknown);
  grid.updateDistanceField();
  CertificateReport r;
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 8.0), grid, lim, &r), Status::kInfeasible);
  EXPECT_EQ(r.failure, CertificateFailure::kClearance);
  // Checking only the part after the unknown slab passes.
  EXPECT_EQ(cert.certify(line(Vec3(0, 0, 0.3), Vec3(3.6, 0, 0.3), 8.0), grid, lim, &r, 6.0), Status::kOk);
}

TEST_F(CertifierTest, EmptyTrajectoryIsInvalid) {
  CertificateReport r;
  EXPECT_EQ(cert.certify(PolynomialTrajectory(), grid, lim, &r), Status::kInvalidInput);
  EXPECT_FALSE(r.certified);
}

}  // namespace
}  // namespace dapcf
