#include "dapcf/estimation/pose_history.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "dapcf/core/quaternion.hpp"

using namespace dapcf;

namespace {

// A vehicle sweeping past a wall: 2 m/s forward with a lateral weave, yawing at 1.5 rad/s.
StampedPose poseAt(double t) {
  StampedPose x;
  x.t_s = t;
  x.p_W = Vec3(2.0 * t, 0.5 * std::sin(3.0 * t), 0.4);
  x.v_W = Vec3(2.0, 1.5 * std::cos(3.0 * t), 0.0);
  x.q_WB = quatFromRotationVector(Vec3(0.0, 0.0, 1.5 * t));
  return x;
}

PoseHistory history500Hz(double t0, double t1) {
  PoseHistory h(512, 0.01);
  for (int k = 0; t0 + k * 0.002 <= t1 + 1e-12; ++k) h.insert(poseAt(t0 + k * 0.002));
  return h;
}

// A 100 ms sweeping frame ending at t_end: point i taken at its own time of fixed world points
// on a wall 3 m to the side, each in the body frame of that time.
struct Frame {
  LidarScan scan;
  Eigen::Matrix3Xd world;
};

Frame sweep(double t_end, int n) {
  Frame f;
  f.scan.t_s = t_end;
  f.scan.count = n;
  f.scan.points_B.resize(3, n);
  f.scan.point_t_s.resize(n);
  f.world.resize(3, n);
  for (int i = 0; i < n; ++i) {
    const double t = t_end - 0.1 + 0.1 * (i + 1) / n;
    const StampedPose x = poseAt(t);
    f.world.col(i) = Vec3(0.2 * i / 10.0, 3.0, 0.1 * (i % 7));
    f.scan.point_t_s(i) = t;
    f.scan.points_B.col(i) = rotationFromWxyz<double>(x.q_WB).transpose() * (f.world.col(i) - x.p_W);
  }
  return f;
}

double maxError(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, int n) {
  return (a.leftCols(n) - b.leftCols(n)).colwise().norm().maxCoeff();
}

}  // namespace

// Each point at the pose of its own time lands on its world point; the frame taken as
// instantaneous at its end (every point at t_s, as without deskewing), or with the point times
// shifted by 10 ms, is centimetres to decimetres off.
TEST(PoseHistory, DeskewUsesEachPointsOwnTime) {
  const PoseHistory h = history500Hz(0.0, 0.5);
  const int n = 2000;
  Frame f = sweep(0.5, n);
  Eigen::Matrix3Xd out(3, n);
  ASSERT_EQ(deskewScan(f.scan, h, &out), Status::kOk);
  EXPECT_LT(maxError(out, f.world, n), 1e-4);

  LidarScan at_end = f.scan;
  at_end.point_t_s.setConstant(f.scan.t_s);
  ASSERT_EQ(deskewScan(at_end, h, &out), Status::kOk);
  EXPECT_GT(maxError(out, f.world, n), 0.2);

  LidarScan late = f.scan;
  late.point_t_s.array() -= 0.01;
  ASSERT_EQ(deskewScan(late, h, &out), Status::kOk);
  EXPECT_GT(maxError(out, f.world, n), 0.02);
}

TEST(PoseHistory, RevisionReplacesTheStoredPoseOfItsTime) {
  PoseHistory h = history500Hz(0.0, 0.1);
  StampedPose x = poseAt(0.05);
  x.p_W.y() += 0.3;  // a delayed odometry moved the estimate of 50 ms
  EXPECT_TRUE(h.insert(x));
  Vec3 p;
  Mat3 R;
  ASSERT_EQ(h.at(0.05, &p, &R), Status::kOk);
  EXPECT_NEAR(p.y(), poseAt(0.05).p_W.y() + 0.3, 1e-12);
  ASSERT_EQ(h.at(0.051, &p, &R), Status::kOk);  // halfway to the unrevised neighbour
  EXPECT_NEAR(p.y(), 0.5 * (poseAt(0.05).p_W.y() + 0.3 + poseAt(0.052).p_W.y()), 1e-12);
  StampedPose stray = poseAt(0.0511);  // older than the newest, no stored twin: ignored
  EXPECT_FALSE(h.insert(stray));
  EXPECT_EQ(h.size(), 51u);
  int revised = 0;
  h.reviseSince(0.0899, 0.0999, [&](StampedPose* s) {
    s->p_W.z() = 9.0;
    ++revised;
    return true;
  });
  EXPECT_EQ(revised, 5);  // 0.090 … 0.098
  ASSERT_EQ(h.at(0.094, &p, &R), Status::kOk);
  EXPECT_EQ(p.z(), 9.0);
  ASSERT_EQ(h.at(0.1, &p, &R), Status::kOk);
  EXPECT_NEAR(p.z(), 0.4, 1e-9);
}

TEST(PoseHistory, OutsideTheHistoryIsNotReadyAndWritesNothing) {
  const PoseHistory h = history500Hz(0.2, 0.5);
  Vec3 p;
  Mat3 R;
  EXPECT_EQ(h.at(0.19, &p, &R), Status::kNotReady);
  EXPECT_EQ(h.at(0.505, &p, &R), Status::kOk);  // extrapolated 5 ms
  EXPECT_NEAR(p.x(), 2.0 * 0.505, 1e-12);
  EXPECT_EQ(h.at(0.52, &p, &R), Status::kNotReady);
  Frame f = sweep(0.35, 100);  // reaches back to 0.25: inside
  Eigen::Matrix3Xd out = Eigen::Matrix3Xd::Zero(3, 100);
  EXPECT_EQ(deskewScan(f.scan, h, &out), Status::kOk);
  Frame old = sweep(0.25, 100);  // back to 0.15: before the history
  out.setZero();
  EXPECT_EQ(deskewScan(old.scan, h, &out), Status::kNotReady);
  EXPECT_EQ(out.norm(), 0.0);
  Eigen::Matrix3Xd small(3, 10);
  EXPECT_EQ(deskewScan(f.scan, h, &small), Status::kInvalidInput);
}

TEST(PoseHistory, InsertAndDeskewAllocateNothing) {
  PoseHistory h(256, 0.01);
  Frame f = sweep(0.5, 1000);
  Eigen::Matrix3Xd out(3, 1000);
  const long before = dapcf::testing::allocationCount();
  for (int k = 0; k <= 300; ++k) h.insert(poseAt(k * 0.002));
  EXPECT_EQ(deskewScan(f.scan, h, &out), Status::kOk);
  EXPECT_EQ(dapcf::testing::allocationCount() - before, 0);
}
