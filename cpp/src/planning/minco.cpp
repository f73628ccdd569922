#include "dapcf/planning/minco.hpp"

#include <LBFGS.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"

namespace dapcf {

// ---------------------------------------------------------------------------------------------
double SpeedLimitProfile::at(double t, double* slope) const noexcept {
  if (slope) *slope = 0.0;
  if (t_s.empty()) return value_m_s;
  if (t <= t_s.front()) return v_m_s.front();
  if (t >= t_s.back()) return v_m_s.back();
  const auto it = std::upper_bound(t_s.begin(), t_s.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - t_s.begin());
  const double dt = t_s[i] - t_s[i - 1];
  const double s = (v_m_s[i] - v_m_s[i - 1]) / dt;
  if (slope) *slope = s;
  return v_m_s[i - 1] + s * (t - t_s[i - 1]);
}

bool SpeedLimitProfile::valid() const noexcept {
  if (t_s.empty()) return std::isfinite(value_m_s) && value_m_s > 0.0;
  if (t_s.size() != v_m_s.size()) return false;
  for (std::size_t i = 0; i < t_s.size(); ++i) {
    if (!std::isfinite(t_s[i]) || !std::isfinite(v_m_s[i]) || !(v_m_s[i] > 0.0)) return false;
    if (i > 0 && !(t_s[i] > t_s[i - 1])) return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
double durationFromTau(double tau) noexcept {
  return tau > 0.0 ? (0.5 * tau + 1.0) * tau + 1.0 : 1.0 / ((0.5 * tau - 1.0) * tau + 1.0);
}
double durationFromTauDerivative(double tau) noexcept {
  if (tau > 0.0) return tau + 1.0;
  const double den = (0.5 * tau - 1.0) * tau + 1.0;
  return (1.0 - tau) / (den * den);
}
double tauFromDuration(double T) noexcept {
  return T > 1.0 ? std::sqrt(2.0 * T - 1.0) - 1.0 : 1.0 - std::sqrt(2.0 / T - 1.0);
}

// ---------------------------------------------------------------------------------------------
// Row r stores the absolute columns [r − kl, r + kl + ku]: row interchanges during partial
// pivoting only move entries of columns ≥ k between rows k..k+kl, which all fit in that window.
void BandedMatrix::create(int n, int kl, int ku) {
  n_ = n;
  kl_ = kl;
  ku_ = ku;
  w_ = 2 * kl + ku + 1;
  a_.assign(static_cast<std::size_t>(n) * w_, 0.0);
  piv_.assign(n, 0);
}
void BandedMatrix::setZero() { std::fill(a_.begin(), a_.end(), 0.0); }

bool BandedMatrix::factorize() noexcept {
  auto at = [&](int r, int c) -> double& { return a_[static_cast<std::size_t>(r) * w_ + (c - r + kl_)]; };
  for (int k = 0; k < n_; ++k) {
    const int rmax = std::min(n_ - 1, k + kl_);
    const int cmax = std::min(n_ - 1, k + kl_ + ku_);
    int p = k;
    double best = std::abs(at(k, k));
    for (int r = k + 1; r <= rmax; ++r)
      if (std::abs(at(r, k)) > best) {
        best = std::abs(at(r, k));
        p = r;
      }
    piv_[k] = p;
    if (!(best > 0.0) || !std::isfinite(best)) return false;
    if (p != k)
      for (int c = k; c <= cmax; ++c) std::swap(at(k, c), at(p, c));
    const double inv = 1.0 / at(k, k);
    for (int r = k + 1; r <= rmax; ++r) {
      double& l = at(r, k);
      if (l == 0.0) continue;
      l *= inv;
      for (int c = k + 1; c <= cmax; ++c) at(r, c) -= l * at(k, c);
    }
  }
  return true;
}

// The solves run on raw column pointers: the right-hand sides have 3 columns (x, y, z), and
// Eigen row expressions on a dynamic Ref cost more than the arithmetic here.
void BandedMatrix::solve(Eigen::Ref<Eigen::MatrixXd> b) const noexcept {
  const int nc = static_cast<int>(b.cols());
  const Eigen::Index ld = b.outerStride();
  double* B = b.data();
  const double* a = a_.data();
  for (int k = 0; k < n_; ++k) {
    if (piv_[k] != k)
      for (int j = 0; j < nc; ++j) std::swap(B[k + j * ld], B[piv_[k] + j * ld]);
    const int rmax = std::min(n_ - 1, k + kl_);
    for (int r = k + 1; r <= rmax; ++r) {
      const double l = a[static_cast<std::size_t>(r) * w_ + (k - r + kl_)];
      if (l != 0.0)
        for (int j = 0; j < nc; ++j) B[r + j * ld] -= l * B[k + j * ld];
    }
  }
  for (int k = n_ - 1; k >= 0; --k) {
    const int cmax = std::min(n_ - 1, k + kl_ + ku_);
    const double* row = a + static_cast<std::size_t>(k) * w_ + (kl_ - k);  // row[c] = A(k, c)
    for (int j = 0; j < nc; ++j) {
      double* col = B + j * ld;
      double v = col[k];
      for (int c = k + 1; c <= cmax; ++c) v -= row[c] * col[c];
      col[k] = v / row[k];
    }
  }
}

void BandedMatrix::solveTranspose(Eigen::Ref<Eigen::MatrixXd> b) const noexcept {
  // A = F⁻¹U with F = L_{n−1}⁻¹P_{n−1}…L_0⁻¹P_0, so Aᵀx = b ⇔ Uᵀy = b, x = Fᵀy.
  const int nc = static_cast<int>(b.cols());
  const Eigen::Index ld = b.outerStride();
  double* B = b.data();
  const double* a = a_.data();
  auto at = [&](int r, int c) { return a[static_cast<std::size_t>(r) * w_ + (c - r + kl_)]; };
  for (int k = 0; k < n_; ++k) {
    const int cmin = std::max(0, k - kl_ - ku_);
    const double d = at(k, k);
    for (int j = 0; j < nc; ++j) {
      double* col = B + j * ld;
      double v = col[k];
      for (int c = cmin; c < k; ++c) v -= at(c, k) * col[c];
      col[k] = v / d;
    }
  }
  for (int k = n_ - 1; k >= 0; --k) {
    const int rmax = std::min(n_ - 1, k + kl_);
    for (int j = 0; j < nc; ++j) {
      double* col = B + j * ld;
      double v = col[k];
      for (int r = k + 1; r <= rmax; ++r) v -= at(r, k) * col[r];
      col[k] = v;
    }
    if (piv_[k] != k)
      for (int j = 0; j < nc; ++j) std::swap(B[k + j * ld], B[piv_[k] + j * ld]);
  }
}

// ---------------------------------------------------------------------------------------------
namespace {
// β_d(τ)[j] = j!/(j−d)! τ^{j−d}: the d-th derivative of the monomial basis.
inline void basis(int d, double tau, double* out) {
  double pw[6];
  pw[0] = 1.0;
  for (int i = 1; i < 6; ++i) pw[i] = pw[i - 1] * tau;
  for (int j = 0; j < 6; ++j) {
    if (j < d) {
      out[j] = 0.0;
      continue;
    }
    double f = 1.0;
    for (int i = 0; i < d; ++i) f *= (j - i);
    out[j] = f * pw[j - d];
  }
}

inline Vec3 evalPiece(const Eigen::MatrixX3d& c, int g, int d, double tau) {
  double b[6];
  basis(d, tau, b);
  Vec3 r = Vec3::Zero();
  for (int j = 0; j < 6; ++j) r += b[j] * c.row(6 * g + j).transpose();
  return r;
}
}  // namespace

void MincoQuintic::setConditions(const BoundaryState& head, const BoundaryState& tail, int pieces) {
  DAPCF_CHECK(pieces >= 1);
  head_ = head;
  tail_ = tail;
  if (pieces != m_ || A_.size() != 6 * pieces) {
    m_ = pieces;
    A_.create(6 * m_, 4, 2);
    b_.setZero(6 * m_, 3);
    c_.setZero(6 * m_, 3);
    adj_.setZero(6 * m_, 3);
    T_.setOnes(m_);
  }
}

bool MincoQuintic::generate(const Eigen::Ref<const Eigen::Matrix3Xd>& W, const Eigen::Ref<const Eigen::VectorXd>& T) noexcept {
  if (W.cols() != m_ - 1 || T.size() != m_ || !W.allFinite() || !T.allFinite() || !head_.finite() ||
      !tail_.finite())
    return false;
  for (int g = 0; g < m_; ++g)
    if (!(T(g) > 0.0)) return false;
  T_ = T;
  A_.setZero();
  b_.setZero();
  A_(0, 0) = 1.0;
  A_(1, 1) = 1.0;
  A_(2, 2) = 2.0;
  b_.row(0) = head_.p_W.transpose();
  b_.row(1) = head_.v_W.transpose();
  b_.row(2) = head_.a_W.transpose();
  double bt[6];
  for (int g = 0; g < m_ - 1; ++g) {
    const int r0 = 6 * g + 3;
    basis(0, T(g), bt);
    for (int j = 0; j < 6; ++j) A_(r0, 6 * g + j) = bt[j];
    b_.row(r0) = W.col(g).transpose();
    for (int d = 0; d <= 4; ++d) {
      const int r = 6 * g + 4 + d;
      basis(d, T(g), bt);
      for (int j = d; j < 6; ++j) A_(r, 6 * g + j) = bt[j];
      double f = 1.0;
      for (int i = 2; i <= d; ++i) f *= i;
      A_(r, 6 * (g + 1) + d) = -f;
    }
  }
  const int gl = m_ - 1;
  for (int d = 0; d <= 2; ++d) {
    const int r = 6 * m_ - 3 + d;
    basis(d, T(gl), bt);
    for (int j = d; j < 6; ++j) A_(r, 6 * gl + j) = bt[j];
  }
  b_.row(6 * m_ - 3) = tail_.p_W.transpose();
  b_.row(6 * m_ - 2) = tail_.v_W.transpose();
  b_.row(6 * m_ - 1) = tail_.a_W.transpose();
  if (!A_.factorize()) return false;
  c_ = b_;
  A_.solve(c_);
  return c_.allFinite();
}

double MincoQuintic::jerkEnergy() const noexcept {
  double e = 0.0;
  for (int g = 0; g < m_; ++g) {
    const Vec3 a = 6.0 * c_.row(6 * g + 3).transpose(), b = 24.0 * c_.row(6 * g + 4).transpose(),
               c = 60.0 * c_.row(6 * g + 5).transpose();
    const double T = T_(g), T2 = T * T, T3 = T2 * T;
    e += a.dot(a) * T + a.dot(b) * T2 + (b.dot(b) + 2.0 * a.dot(c)) * T3 / 3.0 + b.dot(c) * T2 * T2 / 2.0 +
         c.dot(c) * T3 * T2 / 5.0;
  }
  return e;
}

void MincoQuintic::addJerkEnergyGrad(Eigen::MatrixX3d* gc, Eigen::VectorXd* gT) const noexcept {
  for (int g = 0; g < m_; ++g) {
    const Vec3 a = 6.0 * c_.row(6 * g + 3).transpose(), b = 24.0 * c_.row(6 * g + 4).transpose(),
               c = 60.0 * c_.row(6 * g + 5).transpose();
    const double T = T_(g), T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
    const Vec3 ga = 2.0 * a * T + b * T2 + 2.0 * c * T3 / 3.0;
    const Vec3 gb = a * T2 + 2.0 * b * T3 / 3.0 + c * T4 / 2.0;
    const Vec3 gcc = 2.0 * a * T3 / 3.0 + b * T4 / 2.0 + 2.0 * c * T5 / 5.0;
    gc->row(6 * g + 3) += 6.0 * ga.transpose();
    gc->row(6 * g + 4) += 24.0 * gb.transpose();
    gc->row(6 * g + 5) += 60.0 * gcc.transpose();
    const Vec3 jT = a + b * T + c * T2;
    (*gT)(g) += jT.squaredNorm();
  }
}

void MincoQuintic::propagateGrad(const Eigen::MatrixX3d& gc, Eigen::VectorXd* gT, Eigen::Matrix3Xd* gW) noexcept {
  adj_ = gc;
  A_.solveTranspose(adj_);
  gW->resize(3, m_ - 1);
  for (int g = 0; g < m_ - 1; ++g) {
    gW->col(g) = adj_.row(6 * g + 3).transpose();
    // ∂(A H)/∂Δ_g on the rows evaluating piece g at Δ_g: the next derivative at the piece end.
    double s = adj_.row(6 * g + 3).dot(evalPiece(c_, g, 1, T_(g)).transpose());
    for (int d = 0; d <= 4; ++d) s += adj_.row(6 * g + 4 + d).dot(evalPiece(c_, g, d + 1, T_(g)).transpose());
    (*gT)(g) -= s;
  }
  const int gl = m_ - 1;
  double s = 0.0;
  for (int d = 0; d <= 2; ++d) s += adj_.row(6 * m_ - 3 + d).dot(evalPiece(c_, gl, d + 1, T_(gl)).transpose());
  (*gT)(gl) -= s;
}

PolynomialTrajectory MincoQuintic::toTrajectory(double t0_s, double yaw_rad) const {
  std::vector<TrajectoryPiece> pieces(m_);
  for (int g = 0; g < m_; ++g) {
    pieces[g].duration_s = T_(g);
    pieces[g].coeffs = c_.middleRows<6>(6 * g).transpose();
  }
  return PolynomialTrajectory(std::move(pieces), t0_s, yaw_rad);
}

// ---------------------------------------------------------------------------------------------
void MincoParams::validate() const {
  requireNonNegative("weight_time", weight_time);
  requireNonNegative("weight_smoothness", weight_smoothness);
  requireNonNegative("weight_dynamics", weight_dynamics);
  requireNonNegative("weight_collision", weight_collision);
  requirePositive("a_max_m_s2", a_max_m_s2);
  requirePositive("j_max_m_s3", j_max_m_s3);
  requireNonNegative("safety_margin_m", safety_margin_m);
  if (samples_per_piece < 2 || samples_per_piece > 200)
    throw ConfigError("samples_per_piece", "must be in [2, 200], got " + detail::str(samples_per_piece));
  requirePositive("penalty_smoothing", penalty_smoothing);
  requireInRange("limit_scale", limit_scale, 0.5, 1.0);
  if (max_iterations < 1) throw ConfigError("max_iterations", "must be >= 1");
  requireNonNegative("rel_cost_tolerance", rel_cost_tolerance);
  requireNonNegative("grad_tolerance", grad_tolerance);
  if (memory < 1 || memory > 64) throw ConfigError("memory", "must be in [1, 64]");
}

MincoOptimizer::MincoOptimizer(const MincoParams& params) { reset(params); }

void MincoOptimizer::reset(const MincoParams& params) {
  params.validate();
  params_ = params;
}

void MincoOptimizer::setProblem(const BoundaryState& head, const BoundaryState& tail, int pieces,
                                const ObstacleMap* map, const SpeedLimitProfile& v_max) {
  DAPCF_CHECK(pieces >= 1);
  minco_.setConditions(head, tail, pieces);
  map_ = map;
  vmax_ = v_max;
  // The map may have changed since the last problem: start a new cache generation.
  if (++generation_ == 0) {  // wrapped: forget every entry
    std::fill(voxel_cache_.begin(), voxel_cache_.end(), VoxelStencil());
    generation_ = 1;
  }
  if (map_) {
    map_res_ = map_->resolution();
    map_min_ = map_->boundsMin();
    map_max_distance_ = map_->maxDistance();
    if (params_.collision_stencil && voxel_cache_.empty()) voxel_cache_.resize(std::size_t{1} << 13);
  }
  m_ = pieces;
  W_.resize(3, m_ - 1);
  gW_.resize(3, m_ - 1);
  T_.resize(m_);
  gT_.resize(m_);
  gc_.resize(6 * m_, 3);
  piece_slope_sum_.resize(m_);
}

Eigen::VectorXd MincoOptimizer::pack(const Eigen::Matrix3Xd& W, const Eigen::VectorXd& T) const {
  Eigen::VectorXd x(numVariables());
  for (int g = 0; g < m_ - 1; ++g) x.segment<3>(3 * g) = W.col(g);
  for (int g = 0; g < m_; ++g) x(3 * (m_ - 1) + g) = tauFromDuration(T(g));
  return x;
}

void MincoOptimizer::unpack(const Eigen::VectorXd& x, Eigen::Matrix3Xd* W, Eigen::VectorXd* T) const {
  W->resize(3, m_ - 1);
  T->resize(m_);
  for (int g = 0; g < m_ - 1; ++g) W->col(g) = x.segment<3>(3 * g);
  for (int g = 0; g < m_; ++g) (*T)(g) = durationFromTau(x(3 * (m_ - 1) + g));
}

namespace {
// C¹ hinge replacing max(x, 0): quadratic on (0, μ), linear beyond.
inline double hinge(double x, double mu, double* dh) {
  if (x <= 0.0) {
    *dh = 0.0;
    return 0.0;
  }
  if (x < mu) {
    *dh = x / mu;
    return 0.5 * x * x / mu;
  }
  *dh = 1.0;
  return x - 0.5 * mu;
}
}  // namespace

const MincoOptimizer::VoxelStencil& MincoOptimizer::fillStencil(std::int64_t i, std::int64_t j, std::int64_t k,
                                                                  std::uint64_t key) {
  VoxelStencil& e = voxel_cache_[voxelSlot(key)];
  e.key = key;
  e.generation = generation_;
  e.has_obstacle = 0;
  e.is_plane = 0;
  ObstacleQuery q;
  for (int c = 0; c < 8; ++c) {
    const Vec3 centre = map_min_ + map_res_ * Vec3(static_cast<double>(i + (c & 1)) + 0.5,
                                                   static_cast<double>(j + ((c >> 1) & 1)) + 0.5,
                                                   static_cast<double>(k + (c >> 2)) + 0.5);
    map_->nearest(centre, &q);
    if (!q.has_obstacle || !std::isfinite(q.distance_m)) continue;
    e.has_obstacle |= 1u << c;
    if (q.distance_m > 0.0) {  // free centre: its nearest obstacle point
      for (int a = 0; a < 3; ++a) e.v[c][a] = static_cast<float>(q.nearest_W(a));
      e.offset[c] = static_cast<float>((centre - q.nearest_W).norm() - q.distance_m);
    } else {  // centre inside an obstacle: its hyperplane
      const Vec3 n = q.normal_W.allFinite() ? q.normal_W : Vec3::Zero();
      e.is_plane |= 1u << c;
      for (int a = 0; a < 3; ++a) e.v[c][a] = static_cast<float>(n(a));
      e.offset[c] = static_cast<float>(q.distance_m - n.dot(centre));
    }
  }
  return e;
}

double MincoOptimizer::obstacleDistance(const Vec3& p, Vec3* normal) {
  if (!params_.collision_stencil) {
    ObstacleQuery q;
    map_->nearest(p, &q);
    *normal = q.normal_W;
    return q.distance_m;
  }
  const Vec3 u = (p - map_min_) / map_res_ - Vec3::Constant(0.5);
  if (!u.allFinite()) {
    normal->setZero();
    return 0.0;
  }
  const Eigen::Array3d f0 = u.array().floor();
  const VoxelStencil& e = stencil(static_cast<std::int64_t>(f0(0)), static_cast<std::int64_t>(f0(1)),
                                   static_cast<std::int64_t>(f0(2)));
  // The smallest candidate: |p − s| − offset for points, n·p + offset for planes (each is
  // 1-Lipschitz in p, so their minimum is too).
  double best = map_max_distance_;
  Vec3 best_normal = Vec3::Zero();
  for (int c = 0; c < 8; ++c) {
    if (!(e.has_obstacle & (1u << c))) continue;
    const Vec3 v(e.v[c][0], e.v[c][1], e.v[c][2]);
    if (e.is_plane & (1u << c)) {
      const double d = v.dot(p) + e.offset[c];
      if (d < best) {
        best = d;
        best_normal = v;
      }
    } else {
      const Vec3 diff = p - v;
      const double len = diff.norm(), d = len - e.offset[c];
      if (d < best) {
        best = d;
        best_normal = len > 1e-12 ? Vec3(diff / len) : Vec3::Zero();
      }
    }
  }
  *normal = best_normal;
  return best;
}

// Adds piece g's sampled penalties (dynamics and collision, trapezoidal in time) to J_d, J_c
// and their gradients to gc_, gT_ and piece_slope_sum_; t_start is the piece's start time.
void MincoOptimizer::addPiecePenalties(int g, double t_start, double* Jd, double* Jc) {
  const Eigen::MatrixX3d& c = minco_.coeffs();
  const int K = params_.samples_per_piece;
  const double s = params_.limit_scale, mu = params_.penalty_smoothing;
  const double a2 = std::pow(s * params_.a_max_m_s2, 2), j2 = std::pow(s * params_.j_max_m_s3, 2);
  const double lam_d = params_.weight_dynamics, lam_c = params_.weight_collision, Co = params_.safety_margin_m;
  double b0[6], b1[6], b2[6], b3[6], b4[6];
  const double T = T_(g), dt = T / K;
  const auto cg = c.middleRows<6>(6 * g);
  for (int k = 0; k <= K; ++k) {
    const double alpha = static_cast<double>(k) / K;
    const double tau = alpha * T;
    const double omega = (k == 0 || k == K) ? 0.5 : 1.0;
    // Powers once, derivative bases from them (the hot loop of every cost evaluation).
    const double t1 = tau, t2 = t1 * t1, t3 = t2 * t1, t4 = t3 * t1, t5 = t4 * t1;
    b0[0] = 1.0, b0[1] = t1, b0[2] = t2, b0[3] = t3, b0[4] = t4, b0[5] = t5;
    b1[0] = 0.0, b1[1] = 1.0, b1[2] = 2.0 * t1, b1[3] = 3.0 * t2, b1[4] = 4.0 * t3, b1[5] = 5.0 * t4;
    b2[0] = 0.0, b2[1] = 0.0, b2[2] = 2.0, b2[3] = 6.0 * t1, b2[4] = 12.0 * t2, b2[5] = 20.0 * t3;
    b3[0] = 0.0, b3[1] = 0.0, b3[2] = 0.0, b3[3] = 6.0, b3[4] = 24.0 * t1, b3[5] = 60.0 * t2;
    b4[0] = 0.0, b4[1] = 0.0, b4[2] = 0.0, b4[3] = 0.0, b4[4] = 24.0, b4[5] = 120.0 * t1;
    const Vec3 c0 = cg.row(0).transpose(), c1 = cg.row(1).transpose(), c2 = cg.row(2).transpose(),
               c3 = cg.row(3).transpose(), c4 = cg.row(4).transpose(), c5 = cg.row(5).transpose();
    const Vec3 p = c0 + t1 * c1 + t2 * c2 + t3 * c3 + t4 * c4 + t5 * c5;
    const Vec3 v = c1 + b1[2] * c2 + b1[3] * c3 + b1[4] * c4 + b1[5] * c5;
    const Vec3 a = 2.0 * c2 + b2[3] * c3 + b2[4] * c4 + b2[5] * c5;
    const Vec3 jr = 6.0 * c3 + b3[4] * c4 + b3[5] * c5;
    const Vec3 sn = 24.0 * c4 + b4[5] * c5;
    double slope = 0.0;
    const double vm = s * vmax_.at(t_start + tau, &slope);
    double dh;
    double phi_d = 0.0, phi_c = 0.0;
    Vec3 gp = Vec3::Zero(), gv = Vec3::Zero(), ga = Vec3::Zero(), gj = Vec3::Zero();
    double gvm = 0.0;  // ∂φ/∂v_max(t)
    if (lam_d > 0.0) {
      phi_d += hinge(v.squaredNorm() - vm * vm, mu, &dh);
      gv += lam_d * dh * 2.0 * v;
      gvm += lam_d * dh * (-2.0 * vm * s);
      phi_d += hinge(a.squaredNorm() - a2, mu, &dh);
      ga += lam_d * dh * 2.0 * a;
      phi_d += hinge(jr.squaredNorm() - j2, mu, &dh);
      gj += lam_d * dh * 2.0 * jr;
    }
    if (map_ && lam_c > 0.0) {
      Vec3 normal;
      const double viol = Co - obstacleDistance(p, &normal);
      if (viol > 0.0) {
        phi_c = viol * viol;
        gp += -lam_c * 2.0 * viol * normal;
      }
    }
    const double phi = lam_d * phi_d + lam_c * phi_c;
    *Jd += omega * dt * phi_d;
    *Jc += omega * dt * phi_c;
    const double w = omega * dt;
    if (phi != 0.0 || gp.squaredNorm() + gv.squaredNorm() + ga.squaredNorm() + gj.squaredNorm() > 0.0)
      for (int j = 0; j < 6; ++j)
        gc_.row(6 * g + j) += w * (b0[j] * gp + b1[j] * gv + b2[j] * ga + b3[j] * gj).transpose();
    gT_(g) += omega * phi / K + w * alpha * (gp.dot(v) + gv.dot(a) + ga.dot(jr) + gj.dot(sn));
    if (slope != 0.0 && gvm != 0.0) {
      const double qv = w * gvm * slope;
      gT_(g) += qv * alpha;
      piece_slope_sum_(g) += qv;
    }
  }
}

double MincoOptimizer::cost(const Eigen::VectorXd& x, Eigen::VectorXd* grad) {
  ++last_.evaluations;
  const int nw = 3 * (m_ - 1);
  for (int g = 0; g < m_ - 1; ++g) W_.col(g) = x.segment<3>(3 * g);
  for (int g = 0; g < m_; ++g) T_(g) = durationFromTau(x(nw + g));
  if (!minco_.generate(W_, T_)) {
    if (grad) grad->setZero(x.size());
    return 1e100;
  }
  gc_.setZero();
  gT_.setZero();
  piece_slope_sum_.setZero();

  const double Jt = T_.sum();
  const double Js = minco_.jerkEnergy();
  if (params_.weight_smoothness > 0.0) {
    Eigen::MatrixX3d gcs = Eigen::MatrixX3d::Zero(6 * m_, 3);
    Eigen::VectorXd gTs = Eigen::VectorXd::Zero(m_);
    minco_.addJerkEnergyGrad(&gcs, &gTs);
    gc_ += params_.weight_smoothness * gcs;
    gT_ += params_.weight_smoothness * gTs;
  }
  gT_.array() += params_.weight_time;

  double Jd = 0.0, Jc = 0.0;
  double t_start = 0.0;
  for (int g = 0; g < m_; ++g) {
    addPiecePenalties(g, t_start, &Jd, &Jc);
    t_start += T_(g);
  }
  // Samples of later pieces move in time with every earlier duration (per-time v_max only).
  double suffix = 0.0;
  for (int g = m_ - 1; g >= 0; --g) {
    gT_(g) += suffix;
    suffix += piece_slope_sum_(g);
  }

  const double J = params_.weight_time * Jt + params_.weight_smoothness * Js + params_.weight_dynamics * Jd + params_.weight_collision * Jc;
  last_.cost = J;
  last_.cost_time = Jt;
  last_.cost_smoothness = Js;
  last_.cost_dynamics = Jd;
  last_.cost_collision = Jc;
  if (grad) {
    minco_.propagateGrad(gc_, &gT_, &gW_);
    grad->resize(x.size());
    for (int g = 0; g < m_ - 1; ++g) grad->segment<3>(3 * g) = gW_.col(g);
    for (int g = 0; g < m_; ++g) (*grad)(nw + g) = gT_(g) * durationFromTauDerivative(x(nw + g));
  }
  return J;
}

Status MincoOptimizer::optimize(const BoundaryState& head, const BoundaryState& tail, const Eigen::Matrix3Xd& W0,
                                const Eigen::VectorXd& T0, const ObstacleMap* map, const SpeedLimitProfile& v_max,
                                double t0_s, double yaw_rad, PolynomialTrajectory* out, MincoInfo* info) {
  const int m = static_cast<int>(T0.size());
  if (m < 1 || W0.cols() != m - 1 || !W0.allFinite() || !T0.allFinite() || (T0.array() <= 0.0).any() ||
      !head.finite() || !tail.finite() || !v_max.valid() || !std::isfinite(t0_s) || !std::isfinite(yaw_rad))
    return Status::kInvalidInput;
  setProblem(head, tail, m, map, v_max);
  last_ = MincoInfo();
  Eigen::VectorXd x = pack(W0, T0);

  // Keep the best point ever evaluated: a line search that fails still leaves a usable answer.
  struct Objective {
    MincoOptimizer* self;
    Eigen::VectorXd best_x;
    double best_f = std::numeric_limits<double>::infinity();
    double operator()(const Eigen::VectorXd& xx, Eigen::VectorXd& g) {
      const double f = self->cost(xx, &g);
      if (std::isfinite(f) && f < best_f && g.allFinite()) {
        best_f = f;
        best_x = xx;
      }
      return f;
    }
  } obj{this, x};

  LBFGSpp::LBFGSParam<double> lp;
  lp.m = params_.memory;
  lp.epsilon = params_.grad_tolerance;
  lp.epsilon_rel = params_.grad_tolerance;
  lp.past = 3;
  lp.delta = params_.rel_cost_tolerance;
  lp.max_iterations = params_.max_iterations;
  lp.max_linesearch = 16;
  lp.linesearch = LBFGSpp::LBFGS_LINESEARCH_BACKTRACKING_STRONG_WOLFE;
  LBFGSpp::LBFGSSolver<double, LBFGSpp::LineSearchNocedalWright> solver(lp);
  double fx = 0.0;
  int iters = 0;
  bool converged = false, ls_failed = false;
  // The hyperplanes of J_c come from a voxelised distance field, so the cost has small jumps
  // where the nearest obstacle voxel changes; a strong-Wolfe search can fail there. Then restart
  // once from the best point with a fresh curvature history.
  for (int restart = 0; restart < 2; ++restart) {
    try {
      const int k = solver.minimize(obj, x, fx);
      iters += k;
      converged = k < lp.max_iterations;
      break;
    } catch (const std::exception&) {
      ls_failed = true;
      x = obj.best_x;
    }
  }
  if (!std::isfinite(obj.best_f)) return Status::kSolverFailed;
  const int evals = last_.evaluations;
  cost(obj.best_x, nullptr);  // re-generate the coefficients and the breakdown at the best point
  last_.iterations = iters;
  last_.evaluations = evals;
  last_.converged = converged;
  last_.line_search_failed = ls_failed;
  if (info) *info = last_;
  *out = minco_.toTrajectory(t0_s, yaw_rad);
  return Status::kOk;
}

}  // namespace dapcf
