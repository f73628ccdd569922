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

// The quintic Hermite piece on [0, T] that matches position, velocity and acceleration at both
// ends: c0 = p0, c1 = v0, c2 = a0/2 and, with d = p1 − (c0 + c1 T + c2 T²), e = v1 − (c1 + 2 c2 T),
// f = a1 − 2 c2,
//   c3 = (10 d − 4 e T + f T²/2) / T³,  c4 = (−15 d + 7 e T − f T²) / T⁴,  c5 = (6 d − 3 e T + f T²/2) / T⁵.
// The one primitive behind take-off, landing, holds, braking and the experiments' references.
TrajectoryPiece quinticPiece(const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& p1, const Vec3& v1,
                             const Vec3& a1, double duration_s);
// Rest-to-rest from a to b in duration_s starting at t0 (zero velocity and acceleration at both
// ends: p = a + (b − a)(10 σ³ − 15 σ⁴ + 6 σ⁵), σ = τ/T; its peak speed is 1.875 × the mean).
PolynomialTrajectory restToRest(const Vec3& a, const Vec3& b, double duration_s, double t0_s, double yaw_rad);
// Duration of a rest-to-rest move of `distance_m` whose mean speed is speed_m_s / 1.875, so that
// its peak speed is speed_m_s; at least min_duration_s.
double restToRestDuration(double distance_m, double speed_m_s, double min_duration_s);
// Holds p from t0 for duration_s.
PolynomialTrajectory holdAt(const Vec3& p, double t0_s, double duration_s, double yaw_rad);

}  // namespace dapcf
