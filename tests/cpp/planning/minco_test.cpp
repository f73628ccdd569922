#include "dapcf/planning/minco.hpp"

#include <gtest/gtest.h>

#include <random>

#include "dapcf/core/error.hpp"
#include "dapcf/planning/voxel_grid.hpp"

namespace dapcf {
namespace {

// Analytic map: one sphere obstacle. Smooth distance, so finite differences are exact up to
// rounding and any error in the adjoint shows.
class SphereMap final : public ObstacleMap {
 public:
  SphereMap(Vec3 c, double r) : c_(c), r_(r) {}
  double distance(const Vec3& p) const noexcept override { return (p - c_).norm() - r_; }
  bool nearest(const Vec3& p, ObstacleQuery* q) const noexcept override {
    const Vec3 n = (p - c_).normalized();
    q->distance_m = (p - c_).norm() - r_;
    q->nearest_W = c_ + r_ * n;
    q->normal_W = n;
    q->has_obstacle = true;
    return true;
  }
  Occupancy occupancy(const Vec3& p) const noexcept override {
    return distance(p) > 0 ? Occupancy::kFree : Occupancy::kOccupied;
  }
  double resolution() const noexcept override { return 0.05; }
  Vec3 boundsMin() const noexcept override { return Vec3::Constant(-10); }
  Vec3 boundsMax() const noexcept override { return Vec3::Constant(10); }
  double maxDistance() const noexcept override { return 100; }
  std::uint64_t revision() const noexcept override { return 0; }

 private:
  Vec3 c_;
  double r_;
};

TEST(BandedMatrix, SolvesAndTransposeSolvesLikeDense) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  const int n = 30, kl = 4, ku = 2;
  BandedMatrix b;
  b.create(n, kl, ku);
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(n, n);
  for (int r = 0; r < n; ++r)
    for (int c = std::max(0, r - kl); c <= std::min(n - 1, r + ku); ++c) {
      // Zero diagonal on some rows forces pivoting.
      const double v = (r == c && r % 3 == 1) ? 0.0 : u(rng);
      b(r, c) = v;
      dense(r, c) = v;
    }
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Random(n, 3);
  ASSERT_TRUE(b.factorize());
  Eigen::MatrixXd x = rhs, xt = rhs;
  b.solve(x);
  b.solveTranspose(xt);
  EXPECT_LT((dense * x - rhs).norm(), 1e-9);
  EXPECT_LT((dense.transpose() * xt - rhs).norm(), 1e-9);
}

TEST(DurationMap, InverseAndDerivative) {
  for (double T : {0.05, 0.3, 1.0, 2.5, 10.0}) EXPECT_NEAR(durationFromTau(tauFromDuration(T)), T, 1e-12);
  for (double tau : {-3.0, -0.4, 0.0, 0.7, 2.0}) {
    const double h = 1e-6;
    const double fd = (durationFromTau(tau + h) - durationFromTau(tau - h)) / (2 * h);
    EXPECT_NEAR(durationFromTauDerivative(tau), fd, 1e-7);
    EXPECT_GT(durationFromTau(tau), 0.0);
  }
}

TEST(MincoQuintic, MeetsBoundaryViaPointsAndContinuity) {
  BoundaryState head, tail;
  head.p_W = Vec3(0, 0, 1);
  head.v_W = Vec3(0.3, 0.1, 0);
  head.a_W = Vec3(0.2, 0, -0.1);
  tail.p_W = Vec3(3, 1, 1.2);
  tail.v_W = Vec3(0, 0.2, 0);
  tail.a_W = Vec3::Zero();
  const int M = 5;
  Eigen::Matrix3Xd W(3, M - 1);
  W << 0.6, 1.2, 1.8, 2.4, 0.1, 0.4, 0.5, 0.8, 1.0, 1.1, 1.0, 1.2;
  Eigen::VectorXd T(M);
  T << 0.8, 0.6, 1.1, 0.7, 0.9;
  MincoQuintic mq;
  mq.setConditions(head, tail, M);
  ASSERT_TRUE(mq.generate(W, T));
  const PolynomialTrajectory traj = mq.toTrajectory(2.0, 0.0);
  ASSERT_EQ(traj.numPieces(), M);
  EXPECT_NEAR(traj.duration(), T.sum(), 1e-12);
  const FlatOutput s0 = traj.sample(2.0);
  EXPECT_LT((s0.p - head.p_W).norm(), 1e-9);
  EXPECT_LT((s0.v - head.v_W).norm(), 1e-9);
  EXPECT_LT((s0.a - head.a_W).norm(), 1e-9);
  const FlatOutput s1 = traj.sample(2.0 + T.sum() - 1e-12);
  EXPECT_LT((s1.p - tail.p_W).norm(), 1e-8);
  EXPECT_LT((s1.v - tail.v_W).norm(), 1e-8);
  EXPECT_LT((s1.a - tail.a_W).norm(), 1e-7);
  double t = 2.0;
  for (int g = 0; g < M - 1; ++g) {
    t += T(g);
    const FlatOutput l = traj.sample(t - 1e-9), r = traj.sample(t + 1e-9);
    EXPECT_LT((l.p - W.col(g)).norm(), 1e-7);
    EXPECT_LT((l.v - r.v).norm(), 1e-6);
    EXPECT_LT((l.a - r.a).norm(), 1e-5);
    EXPECT_LT((l.j - r.j).norm(), 1e-4);
    EXPECT_LT((l.s - r.s).norm(), 1e-3);  // C⁴: snap continuous
  }
}

TEST(MincoQuintic, JerkEnergyMatchesQuadrature) {
  BoundaryState head, tail;
  head.p_W = Vec3(0, 0, 0);
  tail.p_W = Vec3(2, -1, 0.5);
  MincoQuintic mq;
  mq.setConditions(head, tail, 3);
  Eigen::Matrix3Xd W(3, 2);
  W << 0.5, 1.5, 0.3, -0.6, 0.2, 0.1;
  Eigen::VectorXd T(3);
  T << 0.9, 1.3, 0.7;
  ASSERT_TRUE(mq.generate(W, T));
  const PolynomialTrajectory traj = mq.toTrajectory(0.0, 0.0);
  double e = 0.0;
  const int n = 20000;
  const double dt = traj.duration() / n;
  for (int i = 0; i < n; ++i) e += traj.sample((i + 0.5) * dt).j.squaredNorm() * dt;
  EXPECT_NEAR(mq.jerkEnergy(), e, 1e-4 * e);
}

// The full cost with every term active: velocity above a per-time limit, acceleration and
// jerk limits violated, samples inside the collision margin of the sphere.
// (Single-voxel obstacle lookup: the sphere's analytic nearest point at every sample.)
MincoParams gradientTestParams() {
  MincoParams p;
  p.a_max_m_s2 = 0.5;
  p.j_max_m_s3 = 1.0;
  p.safety_margin_m = 0.5;
  p.weight_dynamics = 50.0;
  p.weight_collision = 200.0;
  p.weight_time = 3.0;
  p.samples_per_piece = 8;
  return p;
}

void expectGradientMatchesFiniteDifferences(MincoOptimizer& opt, const ObstacleMap& map) {
  BoundaryState head, tail;
  head.p_W = Vec3(0, 0, 0);
  head.v_W = Vec3(0.4, 0, 0);
  tail.p_W = Vec3(3, 0, 0.1);
  SpeedLimitProfile vmax;
  vmax.t_s = {0.0, 1.13, 3.07};  // knots away from sample times (kinks)
  vmax.v_m_s = {0.6, 0.4, 0.8};
  const int M = 4;
  opt.setProblem(head, tail, M, &map, vmax);
  Eigen::Matrix3Xd W(3, M - 1);
  W << 0.8, 1.5, 2.2, 0.05, 0.02, -0.03, 0.0, 0.05, 0.1;
  Eigen::VectorXd T(M);
  T << 0.7, 0.6, 0.8, 0.9;
  const Eigen::VectorXd x = opt.pack(W, T);
  Eigen::VectorXd g;
  opt.cost(x, &g);
  const MincoInfo terms = opt.lastBreakdown();
  EXPECT_GT(terms.cost_dynamics, 0.0);
  EXPECT_GT(terms.cost_collision, 0.0);
  const double h = 1e-6;
  for (int i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    const double fd = (opt.cost(xp, nullptr) - opt.cost(xm, nullptr)) / (2 * h);
    EXPECT_NEAR(g(i), fd, 1e-5 * std::max(1.0, std::abs(fd))) << "variable " << i;
  }
}

TEST(MincoOptimizer, GradientMatchesFiniteDifferences) {
  MincoParams p = gradientTestParams();
  p.collision_stencil = false;
  MincoOptimizer opt(p);
  expectGradientMatchesFiniteDifferences(opt, SphereMap(Vec3(1.5, 0.35, 0.0), 0.2));
}

// The 8-voxel stencil: d_o is the minimum over the voxels' obstacle points, smooth away from
// ties between them (the sphere is placed off the voxel lattice's symmetry planes).
TEST(MincoOptimizer, GradientMatchesFiniteDifferencesWithVoxelStencil) {
  MincoParams p = gradientTestParams();
  ASSERT_TRUE(p.collision_stencil);
  MincoOptimizer opt(p);
  expectGradientMatchesFiniteDifferences(opt, SphereMap(Vec3(1.5137, 0.3411, 0.0123), 0.2));
}

// Along a line past a voxelised obstacle the single-voxel lookup jumps where the line crosses
// voxel faces (the voxel's nearest obstacle changes); the stencil's distance moves no faster
// than the line (1-Lipschitz up to rounding), so L-BFGS sees a continuous J_c.
TEST(MincoOptimizer, VoxelStencilDistanceIsContinuous) {
  VoxelGridParams gp;
  gp.origin_W = Vec3(-1, -1, -1);
  gp.size_m = Vec3(2, 2, 2);
  VoxelGrid grid(gp);
  grid.fill(Occupancy::kFree);
  // A staircase of voxels (a wall at 30° to the x axis) below the line.
  for (double x = -0.8; x < 0.8; x += 0.01) grid.setPoint(Vec3(x, -0.3 + 0.577 * x * 0.3, 0.0), Occupancy::kOccupied);
  grid.updateDistanceField();
  BoundaryState head, tail;
  head.p_W = Vec3(-0.5, 0, 0);
  tail.p_W = Vec3(0.5, 0, 0);
  double max_step[2] = {0.0, 0.0};
  for (int stencil = 0; stencil < 2; ++stencil) {
    MincoParams p;
    p.collision_stencil = stencil == 1;
    MincoOptimizer opt(p);
    opt.setProblem(head, tail, 1, &grid, SpeedLimitProfile::constant(1.0));
    const double ds = 0.0005;
    Vec3 n;
    double prev = opt.obstacleDistance(Vec3(-0.6, 0.013, 0.007), &n);
    for (double x = -0.6 + ds; x < 0.6; x += ds) {
      const double d = opt.obstacleDistance(Vec3(x, 0.013, 0.007), &n);
      max_step[stencil] = std::max(max_step[stencil], std::abs(d - prev));
      prev = d;
    }
  }
  EXPECT_GT(max_step[0], 4.0 * 0.0005);   // the single-voxel lookup jumps
  EXPECT_LE(max_step[1], 1.0001 * 0.0005);  // the stencil does not
}

// A sample inside an obstacle (or outside a geofence) is pushed out: the stencil's voxel
// centres there contribute their hyperplane, whose normal points out of the obstacle.
TEST(MincoOptimizer, VoxelStencilPushesSamplesOutOfObstacles) {
  const Vec3 c(0.0137, 0.0211, 0.0093);
  const SphereMap map(c, 0.3);
  MincoParams p;
  ASSERT_TRUE(p.collision_stencil);
  MincoOptimizer opt(p);
  BoundaryState head, tail;
  head.p_W = Vec3(-1, 0, 0);
  tail.p_W = Vec3(1, 0, 0);
  opt.setProblem(head, tail, 1, &map, SpeedLimitProfile::constant(1.0));
  for (const Vec3& q : {Vec3(0.25, 0.05, 0.02), Vec3(-0.1, -0.22, 0.1), Vec3(0.05, 0.0, -0.27)}) {
    Vec3 n;
    const double d = opt.obstacleDistance(q, &n);
    EXPECT_LT(d, 0.0) << q.transpose();
    EXPECT_NEAR(d, (q - c).norm() - 0.3, 0.01) << q.transpose();
    EXPECT_GT(n.dot((q - c).normalized()), 0.95) << q.transpose();  // outward
  }
}

TEST(MincoOptimizer, RespectsSpeedLimitAndAvoidsObstacle) {
  MincoParams p;
  MincoOptimizer opt(p);
  SphereMap map(Vec3(1.5, 0.0, 0.0), 0.15);
  BoundaryState head, tail;
  head.p_W = Vec3(0, 0, 0);
  tail.p_W = Vec3(3, 0, 0);
  const int M = 3;
  Eigen::Matrix3Xd W(3, M - 1);
  W << 1.0, 2.0, 0.45, 0.45, 0.0, 0.0;  // initial path passes beside the sphere
  Eigen::VectorXd T = Eigen::VectorXd::Constant(M, 2.0);
  PolynomialTrajectory traj;
  MincoInfo info;
  ASSERT_EQ(opt.optimize(head, tail, W, T, &map, SpeedLimitProfile::constant(0.5), 0.0, 0.0, &traj, &info),
            Status::kOk);
  double vmax = 0.0, dmin = 1e9;
  for (double t = 0; t <= traj.duration(); t += 0.01) {
    const FlatOutput s = traj.sample(t);
    vmax = std::max(vmax, s.v.norm());
    dmin = std::min(dmin, map.distance(s.p));
  }
  EXPECT_LT(vmax, 0.5 * 1.01);
  EXPECT_GT(vmax, 0.5 * 0.8);  // the time term pushes toward the limit
  EXPECT_GT(dmin, 0.2);
  EXPECT_GT(traj.duration(), 3.0 * 0.5 / 0.5 + 1.0);
  EXPECT_GT(info.iterations, 0);
}

TEST(MincoParams, ValidateNamesField) {
  MincoParams p;
  p.limit_scale = 1.5;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "limit_scale");
  }
}

}  // namespace
}  // namespace dapcf
