#pragma once
// Piecewise-polynomial trajectory handed from planning to control: the message the MINCO back
// end produces and the MDNMPC samples. Piece g is r_g(τ) = Σ_j c_j τ^j for τ ∈ [0, Δ_g].
#include <vector>

#include "dapcf/model/messages.hpp"

namespace dapcf {

inline constexpr int kTrajectoryDegree = 5;  // quintic, D = 2k − 1 with k = 3 (paper)

struct TrajectoryPiece {
  double duration_s = 0.0;
  Eigen::Matrix<double, 3, kTrajectoryDegree + 1> coeffs = Eigen::Matrix<double, 3, kTrajectoryDegree + 1>::Zero();
};

class PolynomialTrajectory {
 public:
  PolynomialTrajectory() = default;
  PolynomialTrajectory(std::vector<TrajectoryPiece> pieces, double start_time_s, double yaw_rad);

  bool empty() const { return pieces_.empty(); }
  int numPieces() const { return static_cast<int>(pieces_.size()); }
  const std::vector<TrajectoryPiece>& pieces() const { return pieces_; }
  double startTime() const { return t0_; }
  double duration() const { return total_; }
  double endTime() const { return t0_ + total_; }
  double yaw() const { return yaw_; }

  // Flat output at absolute time t (clamped to the trajectory's span; beyond the end the
  // trajectory holds its final position with zero derivatives). noexcept, no allocation.
  FlatOutput sample(double t) const noexcept;

 private:
  std::vector<TrajectoryPiece> pieces_;
  double t0_ = 0.0;
  double total_ = 0.0;
  double yaw_ = 0.0;
};

}  // namespace dapcf
