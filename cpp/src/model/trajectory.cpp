#include "dapcf/model/trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

PolynomialTrajectory::PolynomialTrajectory(std::vector<TrajectoryPiece> pieces, double start_time_s, double yaw_rad)
    : pieces_(std::move(pieces)), t0_(start_time_s), yaw_(yaw_rad) {
  requireFinite("trajectory.start_time_s", start_time_s);
  requireFinite("trajectory.yaw_rad", yaw_rad);
  for (std::size_t i = 0; i < pieces_.size(); ++i) {
    const std::string field = "trajectory.pieces[" + std::to_string(i) + "]";
    requirePositive(field + ".duration_s", pieces_[i].duration_s);
    requireFinite(field + ".coeffs", pieces_[i].coeffs);
    total_ += pieces_[i].duration_s;
  }
}

FlatOutput PolynomialTrajectory::sample(double t) const noexcept {
  FlatOutput f;
  f.t_s = t;
  f.yaw = yaw_;
  f.yaw_rate = 0.0;
  f.yaw_acc = 0.0;
  if (pieces_.empty() || !std::isfinite(t)) return f;  // NaN flat output: the caller rejects it
  double tau = std::max(0.0, t - t0_);
  std::size_t g = 0;
  while (g + 1 < pieces_.size() && tau > pieces_[g].duration_s) {
    tau -= pieces_[g].duration_s;
    ++g;
  }
  const bool past_end = tau > pieces_[g].duration_s;
  tau = std::min(tau, pieces_[g].duration_s);
  const auto& c = pieces_[g].coeffs;
  // Horner-free evaluation of the basis and its derivatives up to snap.
  double b[6][6] = {};
  double pw[6];
  pw[0] = 1.0;
  for (int i = 1; i < 6; ++i) pw[i] = pw[i - 1] * tau;
  for (int d = 0; d <= 4; ++d)
    for (int j = d; j <= kTrajectoryDegree; ++j) {
      double fall = 1.0;
      for (int k = 0; k < d; ++k) fall *= static_cast<double>(j - k);
      b[d][j] = fall * pw[j - d];
    }
  Vec3 out[5];
  for (int d = 0; d <= 4; ++d) {
    out[d].setZero();
    for (int j = 0; j <= kTrajectoryDegree; ++j) out[d] += c.col(j) * b[d][j];
  }
  f.p = out[0];
  if (past_end) {
    f.v.setZero();
    f.a.setZero();
    f.j.setZero();
    f.s.setZero();
  } else {
    f.v = out[1];
    f.a = out[2];
    f.j = out[3];
    f.s = out[4];
  }
  return f;
}

TrajectoryPiece quinticPiece(const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& p1, const Vec3& v1,
                             const Vec3& a1, double duration_s) {
  requirePositive("duration_s", duration_s);
  const double T = duration_s;
  const Vec3 c2 = 0.5 * a0;
  const Vec3 d = p1 - (p0 + v0 * T + c2 * T * T);
  const Vec3 e = v1 - (v0 + 2.0 * c2 * T);
  const Vec3 f = a1 - 2.0 * c2;
  TrajectoryPiece piece;
  piece.duration_s = T;
  piece.coeffs.col(0) = p0;
  piece.coeffs.col(1) = v0;
  piece.coeffs.col(2) = c2;
  piece.coeffs.col(3) = (10.0 * d - 4.0 * e * T + 0.5 * f * T * T) / std::pow(T, 3);
  piece.coeffs.col(4) = (-15.0 * d + 7.0 * e * T - f * T * T) / std::pow(T, 4);
  piece.coeffs.col(5) = (6.0 * d - 3.0 * e * T + 0.5 * f * T * T) / std::pow(T, 5);
  return piece;
}

PolynomialTrajectory restToRest(const Vec3& a, const Vec3& b, double duration_s, double t0_s, double yaw_rad) {
  const Vec3 z = Vec3::Zero();
  return PolynomialTrajectory({quinticPiece(a, z, z, b, z, z, duration_s)}, t0_s, yaw_rad);
}

double restToRestDuration(double distance_m, double speed_m_s, double min_duration_s) {
  return std::max(min_duration_s, 1.875 * distance_m / speed_m_s);
}

PolynomialTrajectory holdAt(const Vec3& p, double t0_s, double duration_s, double yaw_rad) {
  TrajectoryPiece piece;
  piece.duration_s = duration_s;
  piece.coeffs.col(0) = p;
  return PolynomialTrajectory({piece}, t0_s, yaw_rad);
}

}  // namespace dapcf
