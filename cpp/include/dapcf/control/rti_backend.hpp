#pragma once
// Real-time-iteration back end of the MDNMPC (the flying system's default): Gauss–Newton
// SQP on the multiple-shooting OCP of mdnmpc_problem.hpp, one iteration per sample by default
// (Diehl et al., "Real-time optimization and nonlinear model predictive control of processes
// governed by differential-algebraic equations", J. Process Control 2002).
//
//  - preparation (before x̂ is known): shift the previous solution by the elapsed time,
//    linearise the RK4 map at every node (A_k, B_k, defects c_k) and build the Gauss–Newton
//    cost model (the cost is quadratic in x and u, so this Hessian is exact for the cost);
//  - feedback (once x̂ arrives): solve the structured QP in (Δx, Δu) with the rotor thrust box
//    by a Mehrotra predictor–corrector primal–dual interior point whose Newton systems are
//    LQR problems solved by one Riccati factorisation per iteration (the corrector reuses it).
//
// The QP keeps the full 17-state, quaternion included: the Jacobians of the RK4 map contain
// the renormalisation q ← q/|q|, so a perturbation along q never propagates, and after each
// step the iterate's quaternions are projected back to the unit sphere. Every array is sized
// in the constructor; prepare/feedback/solve do not allocate.
#include <chrono>
#include <vector>

#include <Eigen/Cholesky>

#include "dapcf/control/mpc_solver.hpp"

namespace dapcf {

class RtiBackend final : public MpcSolver {
 public:
  RtiBackend(const MpcParams& params, const VehicleParams& vehicle);

  void reset() override;
  // prepare + feedback, then rti_iterations_per_sample − 1 further Gauss–Newton iterations.
  // If the warm-started QP fails, one cold retry around the reference follows.
  Status solve(double t, const StateVector& x0, const MpcReference& reference, const ExternalWrench& wrench,
               MpcSolution* solution) noexcept override;
  const char* name() const noexcept override { return "rti"; }
  const MdnmpcProblem& problem() const noexcept override { return problem_; }

  // Preparation phase: linearise around the previous solution shifted to time t (or, on a cold
  // start, around the reference). Copies the reference and wrench for the feedback phase.
  Status prepare(double t, const MpcReference& reference, const ExternalWrench& wrench) noexcept;
  // Feedback phase: one QP for the measured state, then the solution update, written to
  // *solution and kept as the next warm start. Requires a successful prepare() since the last
  // feedback.
  Status feedback(const StateVector& x0, MpcSolution* solution) noexcept;

  double lastPreparationMs() const { return prep_ms_; }

 private:
  using Gain = Eigen::Matrix<double, kNu, kNx>;
  void linearise() noexcept;
  // Structured QP: Δx_0 = dx0, Δx_{k+1} = A Δx + B Δu + c, lb ≤ Δu ≤ ub. Returns false if it
  // did not converge or went non-finite; iterations in *iters.
  bool solveQp(const StateVector& dx0, int* iters) noexcept;
  bool unconstrainedStep(const StateVector& dx0) noexcept;
  void startInterior(const StateVector& dx0) noexcept;
  double affinePredictor(const StateVector& dx0) noexcept;
  double centredCorrector(const StateVector& dx0, double sigma_mu) noexcept;
  void qpResiduals(double* mu, double* rd, double* zmax) noexcept;
  void riccatiFactor() noexcept;
  void riccatiSolve(const StateVector& dx0) noexcept;  // uses rt_ (modified gradient)
  void adoptIterate() noexcept;  // x̄ += Δx, ū += Δu, renormalise
  void commit(MpcSolution* solution) noexcept;  // output the iterate and keep it as warm start
  bool iterateFinite() const noexcept;

  MdnmpcProblem problem_;
  int N_;
  // Linearisation point and its model.
  std::vector<StateVector> xbar_;
  std::vector<InputVector> ubar_;
  std::vector<StateMatrix> A_;
  std::vector<InputMatrix> B_;
  std::vector<StateVector> c_;
  std::vector<StateMatrix> Q_;
  std::vector<StateVector> q_;
  std::vector<InputVector> r_;
  // QP iterate and interior-point variables.
  std::vector<StateVector> dx_, dx_new_;
  std::vector<InputVector> du_, du_new_, lb_, ub_, zl_, zu_, D_, rt_;
  std::vector<InputVector> step_u_, step_zl_, step_zu_, aff_u_, aff_zl_, aff_zu_;
  // Riccati factorisation.
  std::vector<StateMatrix> P_;
  std::vector<StateVector> p_;
  std::vector<Gain> K_, G_;
  std::vector<InputVector> kff_;
  std::vector<Eigen::LLT<Mat4>> llt_;
  std::vector<StateVector> lambda_;
  // Warm start: the last successful solution and its time.
  std::vector<StateVector> prev_x_;
  std::vector<InputVector> prev_u_;
  double prev_t_ = kNaN;
  bool have_prev_ = false;
  // Problem data of the current sample.
  MpcReference ref_;
  ExternalWrench wrench_;
  double t_ = kNaN;
  bool prepared_ = false;
  bool warm_ = false;  // the current linearisation point is a shifted previous solution
  double prep_ms_ = kNaN;
};

}  // namespace dapcf
