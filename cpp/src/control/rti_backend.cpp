#include "dapcf/control/rti_backend.hpp"

#include <algorithm>
#include <cmath>

namespace dapcf {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
// Fraction-to-the-boundary factor: steps stop short of the bounds so slacks and multipliers
// stay strictly positive (the barrier terms D = z/s stay finite).
constexpr double kFractionToBoundary = 0.995;
// Relative stationarity tolerance of the QP: about where Riccati rounding with barrier
// weights z/s up to 1e10 leaves the residual.
constexpr double kStationarityTol = 1e-6;
}  // namespace

RtiBackend::RtiBackend(const MpcParams& params, const VehicleParams& vehicle)
    : problem_(params, vehicle), N_(params.horizon_steps) {
  const auto n1 = static_cast<std::size_t>(N_) + 1;
  const auto n = static_cast<std::size_t>(N_);
  xbar_.resize(n1);
  ubar_.resize(n);
  A_.resize(n);
  B_.resize(n);
  c_.resize(n);
  Q_.resize(n1);
  q_.resize(n1);
  r_.resize(n);
  dx_.resize(n1);
  dx_new_.resize(n1);
  for (auto* v : {&du_, &du_new_, &lb_, &ub_, &zl_, &zu_, &D_, &rt_, &step_u_, &step_zl_, &step_zu_, &aff_u_, &aff_zl_,
                  &aff_zu_, &kff_, &prev_u_})
    v->resize(n);
  P_.resize(n1);
  p_.resize(n1);
  K_.resize(n);
  G_.resize(n);
  llt_.resize(n);
  lambda_.resize(n1);
  prev_x_.resize(n1);
  ref_.resize(N_);
  reset();
}

void RtiBackend::reset() {
  have_prev_ = false;
  prepared_ = false;
  prev_t_ = kNaN;
}

Status RtiBackend::prepare(double t, const MpcReference& reference, const ExternalWrench& wrench) noexcept {
  const auto t0 = Clock::now();
  prepared_ = false;
  if (!std::isfinite(t) || static_cast<int>(reference.states.size()) != N_ + 1 ||
      static_cast<int>(reference.inputs.size()) != N_ || !reference.finite() || !wrench.f_ext_W.allFinite() ||
      !wrench.tau_ext_B.allFinite())
    return Status::kInvalidInput;
  // Element-wise copies into preallocated storage (equal sizes: no allocation).
  std::copy(reference.states.begin(), reference.states.end(), ref_.states.begin());
  std::copy(reference.inputs.begin(), reference.inputs.end(), ref_.inputs.begin());
  wrench_ = wrench;
  t_ = t;
  const InputVector& lo = problem_.inputLower();
  const InputVector& hi = problem_.inputUpper();
  warm_ = have_prev_ && mpc_detail::shiftSolution(problem_, wrench_, prev_t_, prev_x_, prev_u_, t, &xbar_, &ubar_);
  if (!warm_) {
    // Cold start around the reference: it is (nearly) dynamically consistent, so the defects
    // are small and the first QP is well conditioned.
    for (int k = 0; k <= N_; ++k) {
      xbar_[k] = ref_.states[k].toStateVector();
      xbar_[k].segment<4>(sx::kQ).normalize();
    }
    for (int k = 0; k < N_; ++k) ubar_[k] = ref_.inputs[k].cwiseMax(lo).cwiseMin(hi);
  }
  for (int k = 0; k < N_; ++k) ubar_[k] = ubar_[k].cwiseMax(lo).cwiseMin(hi);
  linearise();
  prepared_ = true;
  prep_ms_ = msSince(t0);
  return Status::kOk;
}

void RtiBackend::linearise() noexcept {
  const InputVector& lo = problem_.inputLower();
  const InputVector& hi = problem_.inputUpper();
  StateVector xn;
  for (int k = 0; k < N_; ++k) {
    problem_.discreteStep(xbar_[k], ubar_[k], wrench_, &xn, &A_[k], &B_[k]);
    // q and −q are one attitude; keep the next node on the propagated hemisphere so the
    // defect measures a real mismatch.
    MdnmpcProblem::alignQuaternion(xn.segment<4>(sx::kQ), &xbar_[k + 1]);
    c_[k] = xn - xbar_[k + 1];
  }
  for (int k = 0; k <= N_; ++k) problem_.stateCostDerivatives(xbar_[k], ref_.states[k], k > 0, &q_[k], &Q_[k]);
  const InputVector& R = problem_.inputHessianDiagonal();
  for (int k = 0; k < N_; ++k) {
    r_[k] = R.cwiseProduct(ubar_[k] - ref_.inputs[k]);
    lb_[k] = lo - ubar_[k];
    ub_[k] = hi - ubar_[k];
  }
}

Status RtiBackend::feedback(const StateVector& x0_in, MpcSolution* solution) noexcept {
  const auto t0 = Clock::now();
  if (!prepared_) return Status::kNotReady;
  prepared_ = false;
  if (!x0_in.allFinite()) return Status::kInvalidInput;
  StateVector x0 = x0_in;
  x0.segment<4>(sx::kQ).normalize();
  MdnmpcProblem::alignQuaternion(xbar_[0].segment<4>(sx::kQ), &x0);
  int qp_iters = 0;
  const bool ok = solveQp(x0 - xbar_[0], &qp_iters);
  solution->qp_iterations = qp_iters;
  solution->iterations = 1;
  solution->feedback_time_ms = msSince(t0);
  solution->preparation_time_ms = prep_ms_;
  solution->t_s = t_;
  solution->status = Status::kSolverFailed;
  if (!ok) return Status::kSolverFailed;
  adoptIterate();
  xbar_[0] = x0;
  if (!iterateFinite()) return Status::kSolverFailed;
  commit(solution);
  return Status::kOk;
}

void RtiBackend::commit(MpcSolution* solution) noexcept {
  // Copies into the caller's and the warm-start storage (equal sizes, no allocation).
  std::copy(xbar_.begin(), xbar_.end(), solution->x.begin());
  std::copy(ubar_.begin(), ubar_.end(), solution->u.begin());
  solution->cost = problem_.trajectoryCost(xbar_, ubar_, ref_);
  solution->status = Status::kOk;
  std::copy(xbar_.begin(), xbar_.end(), prev_x_.begin());
  std::copy(ubar_.begin(), ubar_.end(), prev_u_.begin());
  prev_t_ = t_;
  have_prev_ = true;
}

Status RtiBackend::solve(double t, const StateVector& x0, const MpcReference& reference, const ExternalWrench& wrench,
                         MpcSolution* solution) noexcept {
  const auto t0 = Clock::now();
  Status s = prepare(t, reference, wrench);
  if (s != Status::kOk) {
    solution->status = s;
    solution->solve_time_ms = msSince(t0);
    return s;
  }
  s = feedback(x0, solution);
  if (s == Status::kSolverFailed && warm_) {
    // A warm start far from the measured state (after a jump in x̂ or a run of failures) can
    // make the QP ill-conditioned; retry once around the reference before giving up.
    have_prev_ = false;
    if (prepare(t, reference, wrench) == Status::kOk) s = feedback(x0, solution);
  }
  int qp_total = solution->qp_iterations;
  int iters = 1;
  bool refined = false;
  while (s == Status::kOk && iters < problem_.params().rti_iterations_per_sample) {
    // Further Gauss–Newton iterations: x̄_0 = x̂ now, so Δx_0 = 0. A failed refinement leaves
    // the feedback-phase solution (already output and committed) in place: it is a valid
    // real-time iterate, so the sample still succeeds.
    linearise();
    int qi = 0;
    const bool ok = solveQp(StateVector::Zero(), &qi);
    qp_total += qi;
    if (!ok) break;
    adoptIterate();
    if (!iterateFinite()) {
      refined = false;  // keep the committed feedback solution, not this iterate
      break;
    }
    ++iters;
    refined = true;
    double step = 0.0;
    for (int k = 0; k < N_; ++k) step = std::max(step, du_[k].cwiseAbs().maxCoeff());
    if (step < 1e-9) break;  // converged: the step no longer moves the inputs
  }
  if (refined) commit(solution);
  solution->iterations = iters;
  solution->qp_iterations = qp_total;
  solution->status = s;
  solution->t_s = t;
  solution->solve_time_ms = msSince(t0);
  return s;
}

void RtiBackend::adoptIterate() noexcept {
  const InputVector& lo = problem_.inputLower();
  const InputVector& hi = problem_.inputUpper();
  for (int k = 0; k <= N_; ++k) {
    xbar_[k] += dx_[k];
    const double n = xbar_[k].segment<4>(sx::kQ).norm();
    if (n > 0.0) xbar_[k].segment<4>(sx::kQ) /= n;
  }
  // The interior point keeps Δu strictly inside [lb, ub]; the clamp only removes rounding.
  for (int k = 0; k < N_; ++k) ubar_[k] = (ubar_[k] + du_[k]).cwiseMax(lo).cwiseMin(hi);
}

bool RtiBackend::iterateFinite() const noexcept {
  for (const auto& x : xbar_)
    if (!x.allFinite()) return false;
  for (const auto& u : ubar_)
    if (!u.allFinite()) return false;
  return true;
}

void RtiBackend::riccatiFactor() noexcept {
  const InputVector& R = problem_.inputHessianDiagonal();
  P_[N_] = Q_[N_];
  for (int k = N_ - 1; k >= 0; --k) {
    const StateMatrix PA = P_[k + 1] * A_[k];
    const InputMatrix PB = P_[k + 1] * B_[k];
    Mat4 Hu = B_[k].transpose() * PB;
    Hu.diagonal() += R + D_[k];
    G_[k].noalias() = PB.transpose() * A_[k];
    llt_[k].compute(Hu);
    K_[k] = -llt_[k].solve(G_[k]);
    if (k > 0) {
      StateMatrix P = Q_[k];
      P.noalias() += A_[k].transpose() * PA;
      P.noalias() += G_[k].transpose() * K_[k];
      P_[k] = 0.5 * (P + P.transpose());
    }
  }
}

void RtiBackend::riccatiSolve(const StateVector& dx0) noexcept {
  p_[N_] = q_[N_];
  for (int k = N_ - 1; k >= 0; --k) {
    const StateVector h = P_[k + 1] * c_[k] + p_[k + 1];
    const InputVector gu = rt_[k] + B_[k].transpose() * h;
    kff_[k] = -llt_[k].solve(gu);
    if (k > 0) p_[k] = q_[k] + A_[k].transpose() * h + G_[k].transpose() * kff_[k];
  }
  dx_new_[0] = dx0;
  for (int k = 0; k < N_; ++k) {
    du_new_[k] = K_[k] * dx_new_[k] + kff_[k];
    dx_new_[k + 1] = A_[k] * dx_new_[k] + B_[k] * du_new_[k] + c_[k];
  }
}

// The QP is convex with only the input box as constraints, so if the unconstrained LQR
// minimiser lies inside the box it is the QP's solution (KKT with zero multipliers). One
// Riccati pass instead of the interior point's several: away from the rotor limits (most of a
// flight) that is the whole QP. Returns whether it was.
bool RtiBackend::unconstrainedStep(const StateVector& dx0) noexcept {
  for (int k = 0; k < N_; ++k) {
    D_[k].setZero();
    rt_[k] = r_[k];
  }
  riccatiFactor();
  for (int k = 0; k < N_; ++k)
    if (llt_[k].info() != Eigen::Success) return false;
  riccatiSolve(dx0);
  bool inside = true;
  for (int k = 0; k < N_ && inside; ++k)
    inside = du_new_[k].allFinite() && (du_new_[k].array() >= lb_[k].array()).all() &&
             (du_new_[k].array() <= ub_[k].array()).all();
  if (!inside) return false;
  for (int k = 0; k < N_; ++k) {
    du_[k] = du_new_[k];
    zl_[k].setZero();
    zu_[k].setZero();
  }
  for (int k = 0; k <= N_; ++k) dx_[k] = dx_new_[k];
  return true;
}

// Start strictly inside the box, at Δu = 0 where possible, with unit multipliers.
void RtiBackend::startInterior(const StateVector& dx0) noexcept {
  for (int k = 0; k < N_; ++k) {
    const InputVector width = ub_[k] - lb_[k];
    du_[k] = InputVector::Zero().cwiseMax(lb_[k] + 0.01 * width).cwiseMin(ub_[k] - 0.01 * width);
    zl_[k].setOnes();
    zu_[k].setOnes();
  }
  dx_[0] = dx0;
  for (int k = 0; k < N_; ++k) dx_[k + 1] = A_[k] * dx_[k] + B_[k] * du_[k] + c_[k];
}

// Predictor (affine scaling, τ = 0): r̃ = r − D Δu; returns μ after the affine step.
double RtiBackend::affinePredictor(const StateVector& dx0) noexcept {
  for (int k = 0; k < N_; ++k) rt_[k] = r_[k] - D_[k].cwiseProduct(du_[k]);
  riccatiSolve(dx0);
  double a_aff = 1.0;
  for (int k = 0; k < N_; ++k) {
    const InputVector sl = du_[k] - lb_[k];
    const InputVector su = ub_[k] - du_[k];
    aff_u_[k] = du_new_[k] - du_[k];
    aff_zl_[k] = -zl_[k] - zl_[k].cwiseProduct(aff_u_[k]).cwiseQuotient(sl);
    aff_zu_[k] = -zu_[k] + zu_[k].cwiseProduct(aff_u_[k]).cwiseQuotient(su);
    for (int i = 0; i < kNu; ++i) {
      if (aff_u_[k](i) < 0.0) a_aff = std::min(a_aff, -sl(i) / aff_u_[k](i));
      if (aff_u_[k](i) > 0.0) a_aff = std::min(a_aff, su(i) / aff_u_[k](i));
      if (aff_zl_[k](i) < 0.0) a_aff = std::min(a_aff, -zl_[k](i) / aff_zl_[k](i));
      if (aff_zu_[k](i) < 0.0) a_aff = std::min(a_aff, -zu_[k](i) / aff_zu_[k](i));
    }
  }
  double mu_aff = 0.0;
  for (int k = 0; k < N_; ++k) {
    const InputVector sl = du_[k] - lb_[k] + a_aff * aff_u_[k];
    const InputVector su = ub_[k] - du_[k] - a_aff * aff_u_[k];
    mu_aff += (zl_[k] + a_aff * aff_zl_[k]).dot(sl) + (zu_[k] + a_aff * aff_zu_[k]).dot(su);
  }
  return mu_aff / (2.0 * N_ * kNu);
}

// Corrector: complementarity targets τ = σμ − Δs_aff Δz_aff, same factorisation; returns the
// fraction-to-boundary step length.
double RtiBackend::centredCorrector(const StateVector& dx0, double sigma_mu) noexcept {
  for (int k = 0; k < N_; ++k) {
    const InputVector sl = du_[k] - lb_[k];
    const InputVector su = ub_[k] - du_[k];
    const InputVector tau_l = InputVector::Constant(sigma_mu) - aff_u_[k].cwiseProduct(aff_zl_[k]);
    const InputVector tau_u = InputVector::Constant(sigma_mu) + aff_u_[k].cwiseProduct(aff_zu_[k]);
    rt_[k] = r_[k] - D_[k].cwiseProduct(du_[k]) - tau_l.cwiseQuotient(sl) + tau_u.cwiseQuotient(su);
    step_zl_[k] = tau_l;  // kept for the multiplier step below
    step_zu_[k] = tau_u;
  }
  riccatiSolve(dx0);
  double alpha = 1.0;
  for (int k = 0; k < N_; ++k) {
    const InputVector sl = du_[k] - lb_[k];
    const InputVector su = ub_[k] - du_[k];
    step_u_[k] = du_new_[k] - du_[k];
    step_zl_[k] = (step_zl_[k] - zl_[k].cwiseProduct(sl) - zl_[k].cwiseProduct(step_u_[k])).cwiseQuotient(sl);
    step_zu_[k] = (step_zu_[k] - zu_[k].cwiseProduct(su) + zu_[k].cwiseProduct(step_u_[k])).cwiseQuotient(su);
    for (int i = 0; i < kNu; ++i) {
      if (step_u_[k](i) < 0.0) alpha = std::min(alpha, -kFractionToBoundary * sl(i) / step_u_[k](i));
      if (step_u_[k](i) > 0.0) alpha = std::min(alpha, kFractionToBoundary * su(i) / step_u_[k](i));
      if (step_zl_[k](i) < 0.0) alpha = std::min(alpha, -kFractionToBoundary * zl_[k](i) / step_zl_[k](i));
      if (step_zu_[k](i) < 0.0) alpha = std::min(alpha, -kFractionToBoundary * zu_[k](i) / step_zu_[k](i));
    }
  }
  return alpha;
}

// Complementarity μ and the stationarity residual through the adjoint
// λ_N = Q_N Δx_N + q_N, λ_k = Q_k Δx_k + q_k + A_kᵀ λ_{k+1}; and the largest multiplier.
void RtiBackend::qpResiduals(double* mu, double* rd, double* zmax) noexcept {
  const InputVector& R = problem_.inputHessianDiagonal();
  double m_sum = 0.0;
  for (int k = 0; k < N_; ++k) m_sum += zl_[k].dot(du_[k] - lb_[k]) + zu_[k].dot(ub_[k] - du_[k]);
  *mu = m_sum / (2.0 * N_ * kNu);
  lambda_[N_] = Q_[N_] * dx_[N_] + q_[N_];
  *rd = 0.0;
  for (int k = N_ - 1; k >= 0; --k) {
    const InputVector res = R.cwiseProduct(du_[k]) + r_[k] + B_[k].transpose() * lambda_[k + 1] - zl_[k] + zu_[k];
    *rd = std::max(*rd, res.cwiseAbs().maxCoeff());
    lambda_[k] = Q_[k] * dx_[k] + q_[k] + A_[k].transpose() * lambda_[k + 1];
  }
  *zmax = 0.0;
  for (int k = 0; k < N_; ++k) *zmax = std::max(*zmax, std::max(zl_[k].maxCoeff(), zu_[k].maxCoeff()));
}

bool RtiBackend::solveQp(const StateVector& dx0, int* iters) noexcept {
  const double tol = problem_.params().qp_tolerance;
  const int max_it = problem_.params().qp_max_iterations;
  const double m = 2.0 * N_ * kNu;
  double scale = 1.0;
  for (int k = 0; k < N_; ++k) scale = std::max(scale, r_[k].cwiseAbs().maxCoeff());
  for (int k = 0; k <= N_; ++k) scale = std::max(scale, q_[k].cwiseAbs().maxCoeff());
  if (!std::isfinite(scale)) return false;
  if (unconstrainedStep(dx0)) {
    *iters = 1;
    return dx_[N_].allFinite();
  }
  startInterior(dx0);
  double rd = kNaN;
  double rd_scale = scale;
  for (int it = 1; it <= max_it; ++it) {
    *iters = 1 + it;  // after the unconstrained pass
    double mu = 0.0;
    for (int k = 0; k < N_; ++k) {
      const InputVector sl = du_[k] - lb_[k];
      const InputVector su = ub_[k] - du_[k];
      D_[k] = zl_[k].cwiseQuotient(sl) + zu_[k].cwiseQuotient(su);
      mu += zl_[k].dot(sl) + zu_[k].dot(su);
    }
    mu /= m;
    riccatiFactor();
    for (int k = 0; k < N_; ++k)
      if (llt_[k].info() != Eigen::Success) return false;
    const double mu_aff = affinePredictor(dx0);
    const double ratio = (mu > 0.0 && std::isfinite(mu_aff)) ? std::clamp(mu_aff / mu, 0.0, 1.0) : 0.0;
    // Mehrotra's centring σμ = (μ_aff/μ)³ μ, floored at a tenth of the tolerance: complementarity
    // far below it only conditions the Riccati factors worse (D = z/s grows without bound on
    // active rotor limits) while stationarity still has to converge.
    const double sigma_mu = std::max(ratio * ratio * ratio * mu, 0.1 * tol * rd_scale);
    const double alpha = centredCorrector(dx0, sigma_mu);
    if (!std::isfinite(alpha)) return false;
    // Δx is affine in Δu with Δx_0 fixed, so the convex combination stays dynamically feasible.
    for (int k = 0; k < N_; ++k) {
      du_[k] += alpha * step_u_[k];
      zl_[k] += alpha * step_zl_[k];
      zu_[k] += alpha * step_zu_[k];
    }
    for (int k = 0; k <= N_; ++k) dx_[k] += alpha * (dx_new_[k] - dx_[k]);
    double mu_new = 0.0, zmax = 0.0;
    qpResiduals(&mu_new, &rd, &zmax);
    if (!std::isfinite(mu_new) || !std::isfinite(rd)) return false;
    // Stationarity is measured against the size of its terms (multipliers grow like 1/s on
    // active bounds, and rounding in the Riccati solve scales with them); complementarity on
    // the same scale: z·s ≤ tol·max z leaves a slack of at most tol (N) on an active rotor
    // limit, whatever its multiplier.
    rd_scale = std::max(scale, zmax);
    if (mu_new <= tol * rd_scale && rd <= kStationarityTol * rd_scale) return true;
  }
  // Out of iterations: the iterate is strictly feasible (inputs inside the box, dynamics
  // exact), so it is a usable if suboptimal command when nearly converged.
  double mu_end = 0.0;
  for (int k = 0; k < N_; ++k) mu_end += zl_[k].dot(du_[k] - lb_[k]) + zu_[k].dot(ub_[k] - du_[k]);
  return std::isfinite(mu_end) && mu_end / m <= std::sqrt(tol) * rd_scale && rd <= std::sqrt(kStationarityTol) * rd_scale;
}

}  // namespace dapcf
