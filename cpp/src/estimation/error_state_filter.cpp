#include "dapcf/estimation/error_state_filter.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void ErrorStateFilterParams::validate() const {
  requirePositive("accel_noise_density", accel_noise_density);
  requirePositive("gyro_noise_density", gyro_noise_density);
  requireNonNegative("accel_bias_walk", accel_bias_walk);
  requireNonNegative("gyro_bias_walk", gyro_bias_walk);
  requirePositive("initial_accel_bias_std", initial_accel_bias_std);
  requirePositive("initial_gyro_bias_std", initial_gyro_bias_std);
  requirePositive("initial_velocity_std_m_s", initial_velocity_std_m_s);
  requirePositive("odometry_position_std_m", odometry_position_std_m);
  requirePositive("odometry_attitude_std_rad", odometry_attitude_std_rad);
  requirePositive("odometry_velocity_std_m_s", odometry_velocity_std_m_s);
  requirePositive("min_position_information_per_m2", min_position_information_per_m2);
  requireNonNegative("degenerate_velocity_std_m_s", degenerate_velocity_std_m_s);
  requireInRange("history_s", history_s, 1e-3, 10.0);
  requireInRange("max_imu_rate_hz", max_imu_rate_hz, 1.0, 1e5);
}

namespace {

// Rotation vector of a unit quaternion (the inverse of quatFromRotationVector), shortest way.
Vec3 rotationVectorOf(Vec4 q) {
  q.normalize();
  if (q(0) < 0.0) q = -q;
  const Vec3 u = q.tail<3>();
  const double n = u.norm();
  if (n < 1e-12) return 2.0 * u;
  return (2.0 * std::atan2(n, q(0)) / n) * u;
}

ImuSample interpolate(const ImuSample& a, const ImuSample& b, double t) {
  const double s = (t - a.t_s) / (b.t_s - a.t_s);
  ImuSample m;
  m.t_s = t;
  m.specific_force_B = a.specific_force_B + s * (b.specific_force_B - a.specific_force_B);
  m.gyro_B = a.gyro_B + s * (b.gyro_B - a.gyro_B);
  return m;
}

bool finite(const ImuSample& m) {
  return std::isfinite(m.t_s) && m.specific_force_B.allFinite() && m.gyro_B.allFinite();
}

// The position rows of an odometry sample: eigen-directions U of its information (or the axes)
// with their variances; keep[k] false for a direction that must not be corrected.
struct PositionRows {
  Mat3 U = Mat3::Identity();
  Vec3 variance = Vec3::Zero();
  bool keep[3] = {true, true, true};
  int dropped = 0;
};

PositionRows positionRows(const OdometrySample& m, const ErrorStateFilterParams& p) {
  PositionRows r;
  if (!m.position_information_W.allFinite()) {
    r.variance.setConstant(p.odometry_position_std_m * p.odometry_position_std_m);
    return r;
  }
  const Mat3 info = 0.5 * (m.position_information_W + m.position_information_W.transpose());
  const Eigen::SelfAdjointEigenSolver<Mat3> es(info);  // eigenvalues ascending
  r.U = es.eigenvectors();
  const int source_degenerate = std::clamp(m.degenerate_directions, 0, 3);
  for (int k = 0; k < 3; ++k) {
    const double lambda = es.eigenvalues()(k);
    r.keep[k] = k >= source_degenerate && lambda >= p.min_position_information_per_m2;
    r.variance(k) = r.keep[k] ? 1.0 / lambda : 1.0 / p.min_position_information_per_m2;
    if (!r.keep[k]) ++r.dropped;
  }
  return r;
}

double attitudeVariance(const OdometrySample& m, const ErrorStateFilterParams& p) {
  const double s = std::isfinite(m.attitude_std_rad) && m.attitude_std_rad > 0.0 ? m.attitude_std_rad
                                                                                  : p.odometry_attitude_std_rad;
  return s * s;
}

}  // namespace

ErrorStateFilter::ErrorStateFilter(double gravity_m_s2, const ErrorStateFilterParams& params)
    : p_(params), g_W_(0.0, 0.0, -gravity_m_s2) {
  p_.validate();
  requirePositive("gravity_m_s2", gravity_m_s2);
  ring_.resize(static_cast<std::size_t>(std::ceil(p_.history_s * p_.max_imu_rate_hz)) + 2);
  reset();
}

void ErrorStateFilter::reset() noexcept {
  head_ = size_ = 0;
  initialized_ = has_pending_ = false;
  last_update_t_ = kNaN;
  refused_ = 0;
  last_degenerate_ = 0;
}

const FilterState& ErrorStateFilter::state() const noexcept {
  return initialized_ && size_ > 0 ? node(size_ - 1).x : empty_;
}

const Mat15& ErrorStateFilter::covariance() const noexcept {
  return initialized_ && size_ > 0 ? node(size_ - 1).P : empty_P_;
}

Vec3 ErrorStateFilter::bodyRate() const noexcept {
  if (size_ == 0) return nanVec3();
  const Node& n = node(size_ - 1);
  return initialized_ ? Vec3(n.imu.gyro_B - n.x.gyro_bias_B) : n.imu.gyro_B;
}

DegeneracyIndicator ErrorStateFilter::degeneracy() const noexcept {
  DegeneracyIndicator d;
  d.degenerate_directions = last_degenerate_;
  d.last_update_t_s = last_update_t_;
  if (!initialized_ || size_ == 0) return d;
  const Mat3 Ppp = covariance().block<3, 3>(ex::kP, ex::kP);
  const Eigen::SelfAdjointEigenSolver<Mat3> es(0.5 * (Ppp + Ppp.transpose()));
  d.position_std_max_m = std::sqrt(std::max(0.0, es.eigenvalues()(2)));
  d.least_constrained_W = es.eigenvectors().col(2);
  return d;
}

std::ptrdiff_t ErrorStateFilter::lastNodeAtOrBefore(double t) const noexcept {
  if (size_ == 0 || t < node(0).imu.t_s) return -1;
  std::size_t lo = 0, hi = size_ - 1;  // node(lo).t ≤ t; find the last such
  while (lo < hi) {
    const std::size_t mid = (lo + hi + 1) / 2;
    if (node(mid).imu.t_s <= t) lo = mid;
    else hi = mid - 1;
  }
  return static_cast<std::ptrdiff_t>(lo);
}

void ErrorStateFilter::propagate(const FilterState& x0, const Mat15& P0, const ImuSample& a, const ImuSample& b,
                                 double dt, FilterState* x1, Mat15* P1) const noexcept {
  const Vec3 f = 0.5 * (a.specific_force_B + b.specific_force_B) - x0.accel_bias_B;
  const Vec3 w = 0.5 * (a.gyro_B + b.gyro_B) - x0.gyro_bias_B;
  const Mat3 Rm = rotationFromWxyz<double>(quatMultiply(x0.q_WB, quatFromRotationVector(0.5 * dt * w)));
  const Vec3 acc = Rm * f + g_W_;
  x1->t_s = x0.t_s + dt;
  x1->p_W = x0.p_W + x0.v_W * dt + 0.5 * dt * dt * acc;
  x1->v_W = x0.v_W + acc * dt;
  x1->q_WB = quatMultiply(x0.q_WB, quatFromRotationVector(dt * w)).normalized();
  x1->accel_bias_B = x0.accel_bias_B;
  x1->gyro_bias_B = x0.gyro_bias_B;

  const Mat3 Rf = Rm * skew(f);
  Mat15 F = Mat15::Identity();
  F.block<3, 3>(ex::kP, ex::kV) = Mat3::Identity() * dt;
  F.block<3, 3>(ex::kP, ex::kTheta) = -0.5 * dt * dt * Rf;
  F.block<3, 3>(ex::kP, ex::kBa) = -0.5 * dt * dt * Rm;
  F.block<3, 3>(ex::kV, ex::kTheta) = -dt * Rf;
  F.block<3, 3>(ex::kV, ex::kBa) = -dt * Rm;
  F.block<3, 3>(ex::kTheta, ex::kTheta) = rotationFromWxyz<double>(quatFromRotationVector(dt * w)).transpose();
  F.block<3, 3>(ex::kTheta, ex::kBg) = -Mat3::Identity() * dt;
  Mat15 FP;
  FP.noalias() = F * P0;
  P1->noalias() = FP * F.transpose();
  const double qa = p_.accel_noise_density * p_.accel_noise_density * dt;
  const double qg = p_.gyro_noise_density * p_.gyro_noise_density * dt;
  const double qba = p_.accel_bias_walk * p_.accel_bias_walk * dt;
  const double qbg = p_.gyro_bias_walk * p_.gyro_bias_walk * dt;
  for (int i = 0; i < 3; ++i) {
    (*P1)(ex::kV + i, ex::kV + i) += qa;
    (*P1)(ex::kTheta + i, ex::kTheta + i) += qg;
    (*P1)(ex::kBa + i, ex::kBa + i) += qba;
    (*P1)(ex::kBg + i, ex::kBg + i) += qbg;
  }
  *P1 = 0.5 * (*P1 + P1->transpose());
}

void ErrorStateFilter::initialize(const OdometrySample& m, FilterState* x, Mat15* P) const noexcept {
  const PositionRows rows = positionRows(m, p_);
  x->t_s = m.t_s;
  x->p_W = m.p_W;
  x->q_WB = m.q_WB.normalized();
  x->v_W = m.v_W.allFinite() ? m.v_W : Vec3::Zero();
  x->accel_bias_B.setZero();
  x->gyro_bias_B.setZero();
  P->setZero();
  P->block<3, 3>(ex::kP, ex::kP) = rows.U * rows.variance.asDiagonal() * rows.U.transpose();
  const double sv = p_.initial_velocity_std_m_s, sa = p_.initial_accel_bias_std, sg = p_.initial_gyro_bias_std;
  P->block<3, 3>(ex::kV, ex::kV) = Mat3::Identity() * sv * sv;
  P->block<3, 3>(ex::kTheta, ex::kTheta) = Mat3::Identity() * attitudeVariance(m, p_);
  P->block<3, 3>(ex::kBa, ex::kBa) = Mat3::Identity() * sa * sa;
  P->block<3, 3>(ex::kBg, ex::kBg) = Mat3::Identity() * sg * sg;
}

void ErrorStateFilter::update(const OdometrySample& m, FilterState* x, Mat15* P) noexcept {
  using Mat9x15 = Eigen::Matrix<double, 9, 15>;
  using Vec9 = Eigen::Matrix<double, 9, 1>;
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  // Rows 0-2 position, 3-5 attitude, 6-8 velocity. A row not measured stays zero with unit
  // variance and zero residual: it adds nothing to the gain.
  Mat9x15 H = Mat9x15::Zero();
  Vec9 y = Vec9::Zero(), r = Vec9::Ones();
  const PositionRows rows = positionRows(m, p_);
  const bool velocity = p_.use_odometry_velocity && m.v_W.allFinite();
  const double rv = p_.odometry_velocity_std_m_s * p_.odometry_velocity_std_m_s;
  const double dv = p_.degenerate_velocity_std_m_s;
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = rows.U.col(k);
    if (rows.keep[k]) {
      H.block<1, 3>(k, ex::kP) = u.transpose();
      y(k) = u.dot(m.p_W - x->p_W);
      r(k) = rows.variance(k);
    }
    if (velocity && (rows.keep[k] || dv > 0.0)) {
      H.block<1, 3>(6 + k, ex::kV) = u.transpose();
      y(6 + k) = u.dot(m.v_W - x->v_W);
      r(6 + k) = rows.keep[k] ? rv : dv * dv;
    }
  }
  H.block<3, 3>(3, ex::kTheta).setIdentity();
  y.segment<3>(3) = rotationVectorOf(quatMultiply(quatConjugate(x->q_WB), m.q_WB));
  r.segment<3>(3).setConstant(attitudeVariance(m, p_));
  last_degenerate_ = rows.dropped;

  const Eigen::Matrix<double, 9, 15> HP = H * (*P);
  Mat9 S = HP * H.transpose();
  S.diagonal() += r;
  const Eigen::Matrix<double, 15, 9> K = S.ldlt().solve(HP).transpose();
  const Vec15 dx = K * y;
  const Mat15 IKH = Mat15::Identity() - K * H;
  Mat15 Pn = IKH * (*P) * IKH.transpose();
  Pn.noalias() += K * r.asDiagonal() * K.transpose();

  // Inject the error into the nominal state, then reset the error's covariance (Solà §7.2).
  const Vec3 dtheta = dx.segment<3>(ex::kTheta);
  x->p_W += dx.segment<3>(ex::kP);
  x->v_W += dx.segment<3>(ex::kV);
  x->q_WB = quatMultiply(x->q_WB, quatFromRotationVector(dtheta)).normalized();
  x->accel_bias_B += dx.segment<3>(ex::kBa);
  x->gyro_bias_B += dx.segment<3>(ex::kBg);
  Mat15 G = Mat15::Identity();
  G.block<3, 3>(ex::kTheta, ex::kTheta) -= 0.5 * skew(dtheta);
  *P = G * Pn * G.transpose();
  *P = 0.5 * (*P + P->transpose());
}

Status ErrorStateFilter::addImu(const ImuSample& m) noexcept {
  if (!finite(m)) return Status::kInvalidInput;
  if (size_ > 0 && !(m.t_s > node(size_ - 1).imu.t_s)) return Status::kInvalidInput;
  if (size_ == ring_.size()) {  // drop the oldest
    head_ = (head_ + 1) % ring_.size();
    --size_;
  }
  Node& n = node(size_);
  ++size_;
  n.imu = m;
  if (initialized_ && size_ >= 2) {
    const Node& prev = node(size_ - 2);
    propagate(prev.x, prev.P, prev.imu, m, m.t_s - prev.imu.t_s, &n.x, &n.P);
    n.x.t_s = m.t_s;
  } else {
    n.x = FilterState{};
  }
  if (has_pending_ && pending_.t_s <= m.t_s) {
    has_pending_ = false;
    apply(pending_);
  }
  return Status::kOk;
}

Status ErrorStateFilter::addOdometry(const OdometrySample& m) noexcept {
  if (!(std::isfinite(m.t_s) && m.p_W.allFinite() && m.q_WB.allFinite() && m.q_WB.norm() > 0.5) ||
      (std::isfinite(last_update_t_) && !(m.t_s > last_update_t_))) {
    ++refused_;
    return Status::kInvalidInput;
  }
  if (size_ == 0 || m.t_s > node(size_ - 1).imu.t_s) {  // the IMU has not reached it yet
    if (has_pending_) ++refused_;  // the newer sample replaces the one still waiting
    pending_ = m;
    has_pending_ = true;
    return Status::kOk;
  }
  return apply(m);
}

Status ErrorStateFilter::apply(const OdometrySample& m) noexcept {
  const std::ptrdiff_t jj = lastNodeAtOrBefore(m.t_s);
  if (jj < 0 && !initialized_ && size_ > 0) {
    // The first odometry, older than the first IMU sample: start there and hold that sample.
    FilterState x;
    Mat15 P;
    initialize(m, &x, &P);
    initialized_ = true;
    last_update_t_ = m.t_s;
    Node& n0 = node(0);
    propagate(x, P, n0.imu, n0.imu, n0.imu.t_s - m.t_s, &n0.x, &n0.P);
    n0.x.t_s = n0.imu.t_s;
    replay(0, true, n0.imu, n0.x, n0.P);
    return Status::kOk;
  }
  // Older than the history, or in the IMU interval of the last update (whose node j still holds
  // the state from before that update): refused.
  if (jj < 0 || (initialized_ && node(static_cast<std::size_t>(jj)).imu.t_s < last_update_t_)) {
    ++refused_;
    return Status::kInvalidInput;
  }
  const std::size_t j = static_cast<std::size_t>(jj);
  const Node& nj = node(j);
  const bool at_node = m.t_s <= nj.imu.t_s || j + 1 == size_;
  const ImuSample at_m = at_node ? nj.imu : interpolate(nj.imu, node(j + 1).imu, m.t_s);
  FilterState x;
  Mat15 P;
  if (!initialized_) {
    initialize(m, &x, &P);
    initialized_ = true;
  } else {
    if (at_node) {
      x = nj.x;
      P = nj.P;
    } else {
      propagate(nj.x, nj.P, nj.imu, at_m, m.t_s - nj.imu.t_s, &x, &P);
    }
    update(m, &x, &P);
  }
  x.t_s = at_node ? nj.imu.t_s : m.t_s;
  last_update_t_ = x.t_s;
  replay(j, at_node, at_m, x, P);
  return Status::kOk;
}

// Re-propagates the buffered IMU after the measurement: node j itself when the measurement was
// at its time, else node j+1 from the measurement time, then every later node.
void ErrorStateFilter::replay(std::size_t j, bool at_node, const ImuSample& at_m, const FilterState& x_m,
                              const Mat15& P_m) noexcept {
  std::size_t k = j + 1;
  if (at_node) {
    node(j).x = x_m;
    node(j).P = P_m;
  } else {
    Node& n1 = node(j + 1);
    propagate(x_m, P_m, at_m, n1.imu, n1.imu.t_s - x_m.t_s, &n1.x, &n1.P);
    n1.x.t_s = n1.imu.t_s;
    ++k;
  }
  for (; k < size_; ++k) {
    const Node& a = node(k - 1);
    Node& b = node(k);
    propagate(a.x, a.P, a.imu, b.imu, b.imu.t_s - a.imu.t_s, &b.x, &b.P);
    b.x.t_s = b.imu.t_s;
  }
}

Status ErrorStateFilter::stateAt(double t, FilterState* out) const noexcept {
  if (!initialized_ || size_ == 0 || !std::isfinite(t)) return Status::kNotReady;
  const Node& last = node(size_ - 1);
  if (t >= last.imu.t_s) {
    const double dt = t - last.imu.t_s;
    *out = last.x;
    out->t_s = t;
    out->p_W += last.x.v_W * dt;
    out->q_WB = quatMultiply(last.x.q_WB, quatFromRotationVector(dt * (last.imu.gyro_B - last.x.gyro_bias_B)));
    return Status::kOk;
  }
  const std::ptrdiff_t j = lastNodeAtOrBefore(t);
  if (j < 0) return Status::kNotReady;
  const Node& a = node(static_cast<std::size_t>(j));
  const Node& b = node(static_cast<std::size_t>(j) + 1);
  if (!a.x.p_W.allFinite()) return Status::kNotReady;  // before initialisation
  const double s = (t - a.imu.t_s) / (b.imu.t_s - a.imu.t_s);
  *out = a.x;
  out->t_s = t;
  out->p_W = a.x.p_W + s * (b.x.p_W - a.x.p_W);
  out->v_W = a.x.v_W + s * (b.x.v_W - a.x.v_W);
  const Vec4 qb = a.x.q_WB.dot(b.x.q_WB) < 0.0 ? Vec4(-b.x.q_WB) : b.x.q_WB;
  out->q_WB = (a.x.q_WB + s * (qb - a.x.q_WB)).normalized();
  return Status::kOk;
}

}  // namespace dapcf
