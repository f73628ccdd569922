#include "dapcf/control/ipopt_backend.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include "dapcf/core/error.hpp"

namespace dapcf {

namespace {
using Clock = std::chrono::steady_clock;
using Ipopt::Index;
using Ipopt::Number;
constexpr int kNz = kNx + kNu;  // variables per shooting node (x_k then u_k)

// The NLP seen by Ipopt. It reads the problem data of the current solve from the backend's
// arrays and writes Ipopt's final iterate into result arrays that the backend commits only
// when the solve succeeded.
class MpcTnlp final : public Ipopt::TNLP {
 public:
  MpcTnlp(const MdnmpcProblem& problem, bool exact_hessian)
      : problem_(problem), N_(problem.horizon()), exact_(exact_hessian) {
    n_ = (N_ + 1) * kNx + N_ * kNu;
    m_ = (N_ + 1) * kNx;
    xn_.resize(N_);
    A_.resize(N_);
    B_.resize(N_);
    init_z_.assign(n_, 0.0);
    init_zl_.assign(n_, 0.0);
    init_zu_.assign(n_, 0.0);
    init_lambda_.assign(m_, 0.0);
    res_z_.assign(n_, 0.0);
    res_zl_.assign(n_, 0.0);
    res_zu_.assign(n_, 0.0);
    res_lambda_.assign(m_, 0.0);
    ref_.resize(N_);
  }

  // Problem data of one solve.
  StateVector x0;
  ExternalWrench wrench;
  MpcReference ref_;
  std::vector<double> init_z_, init_zl_, init_zu_, init_lambda_;
  bool warm_duals = false;
  // Deadline state.
  Clock::time_point start;
  double wall_limit_s = 0.0;
  bool timed_out = false;
  // Result of the last solve.
  std::vector<double> res_z_, res_zl_, res_zu_, res_lambda_;
  Ipopt::SolverReturn result = Ipopt::INTERNAL_ERROR;
  double result_obj = kNaN;

  int n() const { return n_; }
  int m() const { return m_; }
  static int xi(int k) { return k * kNz; }
  static int ui(int k) { return k * kNz + kNx; }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& style) override {
    n = n_;
    m = m_;
    nnz_jac_g = kNx + N_ * (kNx + kNx * kNx + kNx * kNu);
    nnz_h_lag = exact_ ? N_ * kBlock + kTerminal : 0;  // lower triangles of the stage blocks
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    const double inf = 2e19;  // Ipopt's default nlp_upper_bound_inf is 1e19
    for (Index i = 0; i < n; ++i) {
      x_l[i] = -inf;
      x_u[i] = inf;
    }
    for (int k = 0; k < N_; ++k)
      for (int i = 0; i < kNu; ++i) {
        x_l[ui(k) + i] = problem_.inputLower()(i);
        x_u[ui(k) + i] = problem_.inputUpper()(i);
      }
    for (Index j = 0; j < m; ++j) g_l[j] = g_u[j] = 0.0;
    for (int i = 0; i < kNx; ++i) g_l[i] = g_u[i] = x0(i);
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U, Index m,
                          bool init_lambda, Number* lambda) override {
    if (init_x) std::copy(init_z_.begin(), init_z_.begin() + n, x);
    if (init_z) {
      std::copy(init_zl_.begin(), init_zl_.begin() + n, z_L);
      std::copy(init_zu_.begin(), init_zu_.begin() + n, z_U);
    }
    if (init_lambda) std::copy(init_lambda_.begin(), init_lambda_.begin() + m, lambda);
    return true;
  }

  bool eval_f(Index, const Number* z, bool, Number& obj) override {
    obj = 0.0;
    for (int k = 0; k <= N_; ++k) obj += problem_.stateCost(state(z, k), ref_.states[k], k > 0);
    for (int k = 0; k < N_; ++k) obj += problem_.inputCost(input(z, k), ref_.inputs[k]);
    return std::isfinite(obj);
  }

  bool eval_grad_f(Index n, const Number* z, bool, Number* grad) override {
    std::fill(grad, grad + n, 0.0);
    StateVector g;
    StateMatrix H;
    for (int k = 0; k <= N_; ++k) {
      problem_.stateCostDerivatives(state(z, k), ref_.states[k], k > 0, &g, &H);
      Eigen::Map<StateVector>(grad + xi(k)) = g;
    }
    const InputVector& R = problem_.inputHessianDiagonal();
    for (int k = 0; k < N_; ++k)
      Eigen::Map<InputVector>(grad + ui(k)) = R.cwiseProduct(input(z, k) - ref_.inputs[k]);
    return Eigen::Map<const Eigen::VectorXd>(grad, n).allFinite();
  }

  bool eval_g(Index, const Number* z, bool new_x, Index, Number* g) override {
    if (new_x) jac_valid_ = false;
    Eigen::Map<StateVector> g0(g);
    g0 = state(z, 0);
    for (int k = 0; k < N_; ++k) {
      const StateVector xn = jac_valid_ ? xn_[k] : problem_.discreteStep(state(z, k), input(z, k), wrench);
      Eigen::Map<StateVector>(g + (k + 1) * kNx) = state(z, k + 1) - xn;
    }
    return Eigen::Map<const Eigen::VectorXd>(g, m_).allFinite();
  }

  bool eval_jac_g(Index, const Number* z, bool new_x, Index, Index, Index* iRow, Index* jCol, Number* values) override {
    Index e = 0;
    if (values == nullptr) {
      // Structure: identity on x_0; per interval identity on x_{k+1}, dense −A_k and −B_k.
      for (int i = 0; i < kNx; ++i, ++e) {
        iRow[e] = i;
        jCol[e] = xi(0) + i;
      }
      for (int k = 0; k < N_; ++k) {
        const int row0 = (k + 1) * kNx;
        for (int i = 0; i < kNx; ++i, ++e) {
          iRow[e] = row0 + i;
          jCol[e] = xi(k + 1) + i;
        }
        for (int i = 0; i < kNx; ++i)
          for (int j = 0; j < kNx; ++j, ++e) {
            iRow[e] = row0 + i;
            jCol[e] = xi(k) + j;
          }
        for (int i = 0; i < kNx; ++i)
          for (int j = 0; j < kNu; ++j, ++e) {
            iRow[e] = row0 + i;
            jCol[e] = ui(k) + j;
          }
      }
      return true;
    }
    if (new_x || !jac_valid_) {
      for (int k = 0; k < N_; ++k) problem_.discreteStep(state(z, k), input(z, k), wrench, &xn_[k], &A_[k], &B_[k]);
      jac_valid_ = true;
    }
    for (int i = 0; i < kNx; ++i) values[e++] = 1.0;
    for (int k = 0; k < N_; ++k) {
      for (int i = 0; i < kNx; ++i) values[e++] = 1.0;
      for (int i = 0; i < kNx; ++i)
        for (int j = 0; j < kNx; ++j) values[e++] = -A_[k](i, j);
      for (int i = 0; i < kNx; ++i)
        for (int j = 0; j < kNu; ++j) values[e++] = -B_[k](i, j);
    }
    return Eigen::Map<const Eigen::VectorXd>(values, e).allFinite();
  }

  // Exact Hessian of the Lagrangian σ f + λᵀ g: block diagonal over the nodes (x_k, u_k).
  // Stage block: σ ∇²ℓ_k + ∇²(−λ_{k+1}ᵀ f_d(x_k, u_k)); terminal block: σ ∇²ℓ_N.
  bool eval_h(Index, const Number* z, bool, Number obj_factor, Index, const Number* lambda, bool, Index,
              Index* iRow, Index* jCol, Number* values) override {
    Index e = 0;
    if (values == nullptr) {
      for (int k = 0; k <= N_; ++k) {
        const int nb = k < N_ ? kNz : kNx;
        for (int i = 0; i < nb; ++i)
          for (int j = 0; j <= i; ++j, ++e) {
            iRow[e] = xi(k) + i;
            jCol[e] = xi(k) + j;
          }
      }
      return true;
    }
    StateVector g;
    StateMatrix Hx;
    MdnmpcProblem::StageHessian H;
    const InputVector& R = problem_.inputHessianDiagonal();
    for (int k = 0; k <= N_; ++k) {
      problem_.stateCostDerivatives(state(z, k), ref_.states[k], k > 0, &g, &Hx);
      if (k < N_) {
        const StateVector mu = -Eigen::Map<const StateVector>(lambda + (k + 1) * kNx);
        if (!problem_.discreteStepHessian(state(z, k), input(z, k), wrench, mu, &H)) return false;
        H.topLeftCorner<kNx, kNx>() += obj_factor * Hx;
        H.bottomRightCorner<kNu, kNu>().diagonal() += obj_factor * R;
        for (int i = 0; i < kNz; ++i)
          for (int j = 0; j <= i; ++j) values[e++] = H(i, j);
      } else {
        for (int i = 0; i < kNx; ++i)
          for (int j = 0; j <= i; ++j) values[e++] = obj_factor * Hx(i, j);
      }
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* z, const Number* z_L, const Number* z_U,
                         Index m, const Number*, const Number* lambda, Number obj, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    result = status;
    result_obj = obj;
    std::copy(z, z + n, res_z_.begin());
    std::copy(z_L, z_L + n, res_zl_.begin());
    std::copy(z_U, z_U + n, res_zu_.begin());
    std::copy(lambda, lambda + m, res_lambda_.begin());
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Index, Number, Number, Number, Number, Number, Number, Number,
                             Number, Index, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    // Wall-clock deadline: returning false makes Ipopt stop with User_Requested_Stop.
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (elapsed >= wall_limit_s) {
      timed_out = true;
      return false;
    }
    return true;
  }

 private:
  StateVector state(const Number* z, int k) const { return Eigen::Map<const StateVector>(z + xi(k)); }
  InputVector input(const Number* z, int k) const { return Eigen::Map<const InputVector>(z + ui(k)); }

  static constexpr int kBlock = kNz * (kNz + 1) / 2;
  static constexpr int kTerminal = kNx * (kNx + 1) / 2;
  const MdnmpcProblem& problem_;
  int N_;
  bool exact_;
  int n_, m_;
  bool jac_valid_ = false;
  std::vector<StateVector> xn_;
  std::vector<StateMatrix> A_;
  std::vector<InputMatrix> B_;
};

}  // namespace

struct IpoptBackend::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<MpcTnlp> nlp;
  double wall_limit_s = 0.0;
  // Warm start: the last successful primal–dual solution and its time.
  bool have_prev = false;
  double prev_t = kNaN;
  std::vector<double> prev_zl, prev_zu, prev_lambda;
  std::vector<StateVector> prev_x, shift_x;
  std::vector<InputVector> prev_u, shift_u;
};

IpoptBackend::IpoptBackend(const MpcParams& params, const VehicleParams& vehicle)
    : problem_(params, vehicle), impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.wall_limit_s = params.ipopt_max_wall_time_s;
  // The exact Hessian needs the second-order adjoint of one RK4 step (rk4_substeps = 1).
  const bool exact = params.ipopt_exact_hessian && params.rk4_substeps == 1;
  s.nlp = new MpcTnlp(problem_, exact);
  s.app = IpoptApplicationFactory();
  auto opt = s.app->Options();
  opt->SetIntegerValue("print_level", 0);
  opt->SetStringValue("sb", "yes");
  opt->SetStringValue("hessian_approximation", exact ? "exact" : "limited-memory");
  opt->SetIntegerValue("max_iter", params.ipopt_max_iter);
  opt->SetNumericValue("tol", params.ipopt_tolerance);
  opt->SetNumericValue("acceptable_tol", std::max(1e3 * params.ipopt_tolerance, 1e-6));
  // The dynamics are equality constraints and x_0 is pinned by one, so the only inequalities
  // are the thrust boxes; keep them exact rather than relaxed by 1e-8.
  opt->SetNumericValue("bound_relax_factor", 0.0);
  opt->SetStringValue("mu_strategy", "adaptive");  // measured: fewer warm iterations than monotone
  if (s.app->Initialize() != Ipopt::Solve_Succeeded)
    throw ConfigError("ipopt", "Ipopt failed to initialise");
  const auto n = static_cast<std::size_t>(s.nlp->n());
  const auto m = static_cast<std::size_t>(s.nlp->m());
  s.prev_zl.assign(n, 0.0);
  s.prev_zu.assign(n, 0.0);
  s.prev_lambda.assign(m, 0.0);
  const auto N = static_cast<std::size_t>(problem_.horizon());
  s.prev_x.resize(N + 1);
  s.shift_x.resize(N + 1);
  s.prev_u.resize(N);
  s.shift_u.resize(N);
}

IpoptBackend::~IpoptBackend() = default;

void IpoptBackend::reset() {
  impl_->have_prev = false;
  impl_->prev_t = kNaN;
}

void IpoptBackend::setWallTimeLimit(double seconds) noexcept { impl_->wall_limit_s = std::max(0.0, seconds); }

Status IpoptBackend::solve(double t, const StateVector& x0_in, const MpcReference& reference,
                           const ExternalWrench& wrench, MpcSolution* solution) noexcept {
  const auto t0 = Clock::now();
  Impl& s = *impl_;
  MpcTnlp& nlp = *s.nlp;
  const int N = problem_.horizon();
  auto finish = [&](Status st) {
    solution->status = st;
    solution->solve_time_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    return st;
  };
  if (!std::isfinite(t) || !x0_in.allFinite() || static_cast<int>(reference.states.size()) != N + 1 ||
      static_cast<int>(reference.inputs.size()) != N || !reference.finite() || !wrench.f_ext_W.allFinite() ||
      !wrench.tau_ext_B.allFinite())
    return finish(Status::kInvalidInput);
  try {
    StateVector x0 = x0_in;
    x0.segment<4>(sx::kQ).normalize();
    std::copy(reference.states.begin(), reference.states.end(), nlp.ref_.states.begin());
    std::copy(reference.inputs.begin(), reference.inputs.end(), nlp.ref_.inputs.begin());
    nlp.wrench = wrench;
    const InputVector& lo = problem_.inputLower();
    const InputVector& hi = problem_.inputUpper();

    // Primal initial guess: the shifted previous solution, or the reference (cold).
    const bool warm = s.have_prev &&
                      mpc_detail::shiftSolution(problem_, wrench, s.prev_t, s.prev_x, s.prev_u, t, &s.shift_x, &s.shift_u);
    if (!warm) {
      for (int k = 0; k <= N; ++k) {
        s.shift_x[k] = reference.states[k].toStateVector();
        s.shift_x[k].segment<4>(sx::kQ).normalize();
      }
      for (int k = 0; k < N; ++k) s.shift_u[k] = reference.inputs[k];
    }
    MdnmpcProblem::alignQuaternion(s.shift_x[0].segment<4>(sx::kQ), &x0);
    s.shift_x[0] = x0;
    for (int k = 1; k <= N; ++k) MdnmpcProblem::alignQuaternion(s.shift_x[k - 1].segment<4>(sx::kQ), &s.shift_x[k]);
    nlp.x0 = x0;
    for (int k = 0; k <= N; ++k) Eigen::Map<StateVector>(nlp.init_z_.data() + MpcTnlp::xi(k)) = s.shift_x[k];
    for (int k = 0; k < N; ++k)
      Eigen::Map<InputVector>(nlp.init_z_.data() + MpcTnlp::ui(k)) = s.shift_u[k].cwiseMax(lo).cwiseMin(hi);

    auto opt = s.app->Options();
    if (warm) {
      // Duals shifted by the nearest whole number of nodes; at 100 Hz against dt = 50 ms that
      // is usually zero, and the multipliers change slowly between samples anyway.
      const int shift = std::min(N, static_cast<int>(std::lround((t - s.prev_t) / problem_.dt())));
      const int n = nlp.n();
      const int m = nlp.m();
      for (int i = 0; i < n; ++i) {
        const int j = std::min(n - 1, i + shift * kNz);
        nlp.init_zl_[i] = s.prev_zl[j];
        nlp.init_zu_[i] = s.prev_zu[j];
      }
      for (int i = 0; i < m; ++i) nlp.init_lambda_[i] = s.prev_lambda[std::min(m - 1, i + shift * kNx)];
      opt->SetStringValue("warm_start_init_point", "yes");
      opt->SetNumericValue("warm_start_bound_push", 1e-6);
      opt->SetNumericValue("warm_start_slack_bound_push", 1e-6);
      opt->SetNumericValue("warm_start_mult_bound_push", 1e-6);
      opt->SetNumericValue("mu_init", 1e-4);
    } else {
      opt->SetStringValue("warm_start_init_point", "no");
      opt->SetNumericValue("mu_init", 0.1);
    }
    opt->SetNumericValue("max_cpu_time", std::max(s.wall_limit_s, 1e-6));
    nlp.wall_limit_s = s.wall_limit_s;
    nlp.timed_out = false;
    nlp.result = Ipopt::INTERNAL_ERROR;
    nlp.start = Clock::now();
    // OptimizeTNLP, not ReOptimizeTNLP: in Ipopt 3.11 the latter keeps counting max_cpu_time
    // from the first solve, so every solve after the first few would report a timeout (and
    // it measured no faster here).
    const Ipopt::ApplicationReturnStatus rs = s.app->OptimizeTNLP(s.nlp);
    int iters = 0;
    if (IsValid(s.app->Statistics())) iters = s.app->Statistics()->IterationCount();
    solution->iterations = iters;
    solution->qp_iterations = 0;
    solution->t_s = t;
    if (nlp.timed_out || rs == Ipopt::Maximum_CpuTime_Exceeded) return finish(Status::kTimeout);
    if (rs != Ipopt::Solve_Succeeded && rs != Ipopt::Solved_To_Acceptable_Level) return finish(Status::kSolverFailed);
    for (double v : nlp.res_z_)
      if (!std::isfinite(v)) return finish(Status::kSolverFailed);
    for (int k = 0; k <= N; ++k) solution->x[k] = Eigen::Map<const StateVector>(nlp.res_z_.data() + MpcTnlp::xi(k));
    for (int k = 0; k < N; ++k)
      solution->u[k] = Eigen::Map<const InputVector>(nlp.res_z_.data() + MpcTnlp::ui(k)).cwiseMax(lo).cwiseMin(hi);
    solution->cost = problem_.trajectoryCost(solution->x, solution->u, nlp.ref_);
    // Commit the warm start only now: a failed or timed-out solve leaves it as it was.
    std::copy(nlp.res_zl_.begin(), nlp.res_zl_.end(), s.prev_zl.begin());
    std::copy(nlp.res_zu_.begin(), nlp.res_zu_.end(), s.prev_zu.begin());
    std::copy(nlp.res_lambda_.begin(), nlp.res_lambda_.end(), s.prev_lambda.begin());
    std::copy(solution->x.begin(), solution->x.end(), s.prev_x.begin());
    std::copy(solution->u.begin(), solution->u.end(), s.prev_u.begin());
    s.prev_t = t;
    s.have_prev = true;
    return finish(Status::kOk);
  } catch (...) {
    // Ipopt reports errors through exceptions in some paths; the hot interface does not throw.
    return finish(Status::kSolverFailed);
  }
}

}  // namespace dapcf
