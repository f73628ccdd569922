// LiDAR-inertial odometry model: registration error from the frame's information, IMU dead
// reckoning along the directions the frame did not constrain (lio_odometry.hpp).
#include "dapcf/sim/lio_odometry.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void LioOdometryParams::validate() const {
  requireNonNegative("latency_s", latency_s);
  requireFinite("latency_s", latency_s);
  if (!(latency_tail_s >= latency_s)) throw ConfigError("latency_tail_s", "must be >= latency_s");
  requirePositive("latency_gamma_shape", latency_gamma_shape);
  requireInRange("degeneracy_ratio", degeneracy_ratio, 0.0, 1.0);
  requireNonNegative("position_floor_m", position_floor_m);
  requireNonNegative("velocity_std_m_s", velocity_std_m_s);
  requireNonNegative("accel_noise_density", accel_noise_density);
  requireNonNegative("gyro_noise_density", gyro_noise_density);
  requireNonNegative("accel_bias_residual_m_s2", accel_bias_residual_m_s2);
  requirePositive("gyro_rate_bandwidth_hz", gyro_rate_bandwidth_hz);
  requireInRange("attitude_std_rad", attitude_std_rad, 0.0, 0.5);
  if (max_pending < 1 || max_pending > 1000) throw ConfigError("max_pending", "must be in [1, 1000], got " + detail::str(max_pending));
}

LioOdometry::LioOdometry(const LioOdometryParams& params) : p_(params), pending_(static_cast<std::size_t>(std::max(params.max_pending, 1))) {
  p_.validate();
  gamma_ = std::gamma_distribution<double>(p_.latency_gamma_shape, p_.latency_s / p_.latency_gamma_shape);
  reset(0);
}

void LioOdometry::reset(std::uint64_t seed) {
  rng_.seed(seed);
  normal_.reset();
  gamma_.reset();
  accel_bias_B_ = p_.accel_bias_residual_m_s2 * gauss3();
  drift_W_.setZero();
  vel_err_W_.setZero();
  tilt_W_.setZero();
  last_t_ = kNaN;
  pending_.clear();
  info_ = LioFrameInfo{};
}

Mat3 LioOdometry::information(const Eigen::Matrix3Xd& normals_W, const Eigen::VectorXd& sigma_m, int count, int* used) noexcept {
  Mat3 H = Mat3::Zero();
  int n = 0;
  const int m = std::min<int>({count, static_cast<int>(normals_W.cols()), static_cast<int>(sigma_m.size())});
  for (int i = 0; i < m; ++i) {
    const Vec3 nv = normals_W.col(i);
    // A noiseless return (σ = 0) is taken at 1 µm: its information is then far above the
    // floor's, which bounds the error; a NaN σ or normal is a no-return point.
    const double s = std::max(sigma_m(i), 1e-6);
    if (!nv.allFinite() || !std::isfinite(sigma_m(i)) || !(sigma_m(i) >= 0.0)) continue;
    H.noalias() += nv * nv.transpose() / (s * s);
    ++n;
  }
  if (used) *used = n;
  return H;
}

double LioOdometry::drawLatency() noexcept {
  if (!p_.latency_jitter || p_.latency_s <= 0.0) return p_.latency_s;
  return std::min(gamma_(rng_), p_.latency_tail_s);
}

// IMU dead reckoning of the error over dt: the acceleration error is the residual bias plus the
// last frame's tilt error times gravity (R̂ = exp(δθ) R turns the specific force f ≈ (0, 0, g)
// by δθ × f), plus white noise of density σ_a, whose integral over dt is sampled exactly
// (Var δv = σ²dt, Var δp = σ²dt³/3, Cov = σ²dt²/2).
void LioOdometry::propagate(double dt, const Mat3& R_WB, Vec3* dp) noexcept {
  const Vec3 a_err = R_WB * accel_bias_B_ + tilt_W_.cross(Vec3(0.0, 0.0, 9.80665));
  const double s = p_.accel_noise_density;
  const Vec3 x1 = gauss3(), x2 = gauss3();
  const Vec3 dv_noise = s * std::sqrt(dt) * x1;
  const Vec3 dp_noise = s * dt * std::sqrt(dt) * (0.5 * x1 + x2 / (2.0 * std::sqrt(3.0)));
  *dp = vel_err_W_ * dt + 0.5 * a_err * dt * dt + dp_noise;
  vel_err_W_ += a_err * dt + dv_noise;
}

Status LioOdometry::addFrame(double t_end, const Eigen::Matrix3Xd& normals_W, const Eigen::VectorXd& sigma_m, int count,
                             const VehicleState& truth) noexcept {
  if (!std::isfinite(t_end) || !truth.finite() || !(truth.q_WB.norm() > 0.0) || count < 0) return Status::kInvalidInput;
  if (std::isfinite(last_t_) && !(t_end > last_t_)) return Status::kInvalidInput;
  const Mat3 R = rotationFromWxyz(Vec4(truth.q_WB.normalized()));
  Vec3 dp = Vec3::Zero();
  if (std::isfinite(last_t_)) {
    propagate(t_end - last_t_, R, &dp);
  } else {
    vel_err_W_ = p_.velocity_std_m_s * gauss3();  // what the filter starts with
  }
  last_t_ = t_end;

  int used = 0;
  const Mat3 H = information(normals_W, sigma_m, count, &used);
  const Eigen::SelfAdjointEigenSolver<Mat3> es(H);
  const Vec3 lambda = es.eigenvalues();  // ascending
  const Mat3 V = es.eigenvectors();
  const double lmax = lambda(2);
  Mat3 P_deg = Mat3::Zero(), info = Mat3::Zero();
  Vec3 registration = Vec3::Zero();
  int degenerate = 0;
  const double floor2 = p_.position_floor_m * p_.position_floor_m;
  for (int k = 0; k < 3; ++k) {
    const Vec3 v = V.col(k);
    if (lmax > 0.0 && lambda(k) > 0.0 && lambda(k) >= p_.degeneracy_ratio * lmax) {
      const double var = 1.0 / lambda(k) + floor2;
      registration += std::sqrt(var) * gauss() * v;
      info.noalias() += v * v.transpose() / var;
    } else {
      P_deg.noalias() += v * v.transpose();
      ++degenerate;
    }
  }
  // Degenerate directions keep what the IMU integrated; registered ones are reset by the update.
  drift_W_ += P_deg * dp;
  vel_err_W_ = P_deg * vel_err_W_ + (Mat3::Identity() - P_deg) * (p_.velocity_std_m_s * gauss3());
  tilt_W_ = p_.attitude_std_rad * gauss3();
  const Vec3 error = drift_W_ + registration;

  Pending out;
  OdometrySample& o = out.sample;
  o.t_s = t_end;
  o.p_W = truth.p_W + error;
  o.q_WB = quatMultiply(quatFromRotationVector(tilt_W_), Vec4(truth.q_WB.normalized()));
  o.v_W = truth.v_W + vel_err_W_;
  o.w_B = truth.w_B + p_.gyro_noise_density * std::sqrt(p_.gyro_rate_bandwidth_hz) * gauss3();
  o.position_information_W = info;
  o.attitude_std_rad = p_.attitude_std_rad;
  o.degenerate_directions = degenerate;
  out.available_s = t_end + drawLatency();
  pending_.push(out);

  info_.t_s = t_end;
  info_.points = used;
  info_.eigenvalues = lambda;
  info_.eigenvectors = V;
  info_.degenerate_directions = degenerate;
  info_.drift_W = drift_W_;
  info_.position_error_W = error;
  return Status::kOk;
}

bool LioOdometry::poll(double t_s, OdometrySample* out) noexcept {
  if (pending_.empty() || !(pending_.front().available_s <= t_s + 1e-9)) return false;
  *out = pending_.front().sample;
  pending_.pop();
  return true;
}

}  // namespace dapcf
