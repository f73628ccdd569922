#pragma once
// The estimated pose over the last fraction of a second, and the deskewing of a LiDAR frame
// with it (as LiDAR-inertial odometry deskews): every point p_B(tᵢ), taken in the body frame of
// its own time tᵢ (LidarScan.point_t_s), goes to the world by the estimated pose of that time,
//   p_W,i = p̂(tᵢ) + R(q̂(tᵢ)) p_B,i,
// the pose interpolated between the stored estimates (position linearly, attitude by normalised
// linear interpolation, exact to O(Δθ³) for the ≤ 2 ms spacing of a 500 Hz estimate) or, past
// the newest, extrapolated with its velocity (attitude held) over at most max_extrapolation_s.
// An estimate revised later (a delayed odometry corrected it) replaces the stored one of the same
// time. Fixed capacity, no allocation after construction.
#include <cstddef>
#include <vector>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct StampedPose {
  double t_s = kNaN;
  Vec3 p_W = nanVec3();
  Vec4 q_WB = nanVec4();
  Vec3 v_W = nanVec3();
};

class PoseHistory {
 public:
  PoseHistory(std::size_t capacity, double max_extrapolation_s);
  void clear() noexcept { head_ = size_ = 0; }
  std::size_t size() const noexcept { return size_; }
  // Appends a pose newer than the newest, or replaces the stored pose of the same time (within
  // 1 µs); older poses without a stored twin, and non-finite ones, are ignored (false).
  bool insert(const StampedPose& pose) noexcept;
  // Pose at t: kNotReady when t is older than the history or further than max_extrapolation_s
  // past its newest pose.
  Status at(double t_s, Vec3* p_W, Mat3* R_WB) const noexcept;
  // Calls revise(&pose) for every stored pose with t0 ≤ t < t1, newest first back to t0; it
  // changes the pose in place (and returns whether it did).
  template <class F>
  void reviseSince(double t0, double t1, F&& revise) {
    for (std::size_t i = size_; i-- > 0;) {
      StampedPose& s = at_index(i);
      if (s.t_s < t0) break;
      if (s.t_s < t1) revise(&s);
    }
  }
  const StampedPose& newest() const noexcept { return at_index(size_ - 1); }
  const StampedPose& oldest() const noexcept { return at_index(0); }

 private:
  const StampedPose& at_index(std::size_t i) const noexcept { return ring_[(head_ + i) % ring_.size()]; }
  StampedPose& at_index(std::size_t i) noexcept { return ring_[(head_ + i) % ring_.size()]; }
  std::vector<StampedPose> ring_;
  std::size_t head_ = 0, size_ = 0;
  double max_extrapolation_s_;
};

// Deskews the first scan.count points of `scan` into points_W (its first columns; it must have
// at least that many): each by the history's pose at the point's own time. kNotReady (and
// nothing written) when a point's time is outside what the history covers.
Status deskewScan(const LidarScan& scan, const PoseHistory& poses, Eigen::Matrix3Xd* points_W) noexcept;

}  // namespace dapcf
