#include "dapcf/estimation/pose_history.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {
constexpr double kSameTime = 1e-6;  // s: a revision of a stored pose carries the same stamp
}

PoseHistory::PoseHistory(std::size_t capacity, double max_extrapolation_s)
    : ring_(capacity > 1 ? capacity : 2), max_extrapolation_s_(max_extrapolation_s) {
  requireNonNegative("max_extrapolation_s", max_extrapolation_s);
}

bool PoseHistory::insert(const StampedPose& x) noexcept {
  if (!(std::isfinite(x.t_s) && x.p_W.allFinite() && x.q_WB.allFinite() && x.v_W.allFinite())) return false;
  if (size_ == 0 || x.t_s > newest().t_s + kSameTime) {
    if (size_ == ring_.size()) {
      head_ = (head_ + 1) % ring_.size();
      --size_;
    }
    at_index(size_) = x;
    ++size_;
    return true;
  }
  // A revision: the stored pose of the same time, searched from the newest (revisions are recent).
  for (std::size_t i = size_; i-- > 0;) {
    StampedPose& s = at_index(i);
    if (std::abs(s.t_s - x.t_s) <= kSameTime) {
      s = x;
      return true;
    }
    if (s.t_s < x.t_s) break;
  }
  return false;
}

Status PoseHistory::at(double t, Vec3* p_W, Mat3* R_WB) const noexcept {
  if (size_ == 0 || !std::isfinite(t) || t < oldest().t_s - kSameTime) return Status::kNotReady;
  const StampedPose& last = newest();
  if (t >= last.t_s) {
    const double dt = t - last.t_s;
    if (dt > max_extrapolation_s_ + kSameTime) return Status::kNotReady;
    *p_W = last.p_W + last.v_W * dt;
    *R_WB = rotationFromWxyz<double>(last.q_WB);
    return Status::kOk;
  }
  std::size_t lo = 0, hi = size_ - 1;  // the last pose at or before t
  while (lo < hi) {
    const std::size_t mid = (lo + hi + 1) / 2;
    if (at_index(mid).t_s <= t) lo = mid;
    else hi = mid - 1;
  }
  const StampedPose& a = at_index(lo);
  if (t <= a.t_s || lo + 1 == size_) {
    *p_W = a.p_W;
    *R_WB = rotationFromWxyz<double>(a.q_WB);
    return Status::kOk;
  }
  const StampedPose& b = at_index(lo + 1);
  const double s = (t - a.t_s) / (b.t_s - a.t_s);
  *p_W = a.p_W + s * (b.p_W - a.p_W);
  const Vec4 qb = a.q_WB.dot(b.q_WB) < 0.0 ? Vec4(-b.q_WB) : b.q_WB;
  *R_WB = rotationFromWxyz<double>(Vec4((a.q_WB + s * (qb - a.q_WB)).normalized()));
  return Status::kOk;
}

Status deskewScan(const LidarScan& scan, const PoseHistory& poses, Eigen::Matrix3Xd* points_W) noexcept {
  const int n = scan.count;
  if (n > points_W->cols() || n > scan.points_B.cols() || n > scan.point_t_s.size()) return Status::kInvalidInput;
  Vec3 p;
  Mat3 R;
  if (n == 0) return Status::kOk;
  // Check the frame's time span first, so a refused frame writes nothing.
  const auto times = scan.point_t_s.head(n);
  if (poses.at(times.minCoeff(), &p, &R) != Status::kOk || poses.at(times.maxCoeff(), &p, &R) != Status::kOk)
    return Status::kNotReady;
  double t_pose = kNaN;
  for (int i = 0; i < n; ++i) {
    const double ti = scan.point_t_s(i);
    if (ti != t_pose) {  // consecutive points of one time (an instantaneous scan) share the pose
      if (poses.at(ti, &p, &R) != Status::kOk) return Status::kNotReady;
      t_pose = ti;
    }
    points_W->col(i) = p + R * scan.points_B.col(i);
  }
  return Status::kOk;
}

}  // namespace dapcf
