#pragma once
// Ipopt back end of the MDNMPC (the design's back end): the OCP of mdnmpc_problem.hpp
// as a multiple-shooting NLP, solved by Debian's Ipopt 3.11 through its C++ TNLP interface.
//
//  - variables z = [x_0, u_0, x_1, u_1, …, x_N], constraints x_0 = x̂ and
//    x_{k+1} − f(x_k, u_k, f̂_ext, τ̂_ext) = 0, rotor thrust bounds as variable bounds;
//  - exact derivatives: the analytic Jacobians of the RK4 map (model/dynamics.hpp), the
//    analytic cost gradient; no finite differences anywhere;
//  - exact Hessian of the Lagrangian (ipopt_exact_hessian, default): the cost Hessian plus the
//    constraint curvature ∇²(λᵀ f_d) by the second-order adjoint of the RK4 step
//    (MdnmpcProblem::discreteStepHessian); with ipopt_exact_hessian = false, or rk4_substeps
//    > 1, Ipopt's limited-memory quasi-Newton update instead (measured ≈5× slower per solve);
//  - warm start from the previous primal–dual solution shifted by the elapsed time;
//  - deadline: ipopt_max_wall_time_s on the steady clock, checked in Ipopt's intermediate
//    callback (Ipopt 3.11 only offers max_cpu_time, which is also set), plus ipopt_max_iter.
// A solve that fails or times out leaves the warm start untouched, so it cannot poison the next.
// Ipopt allocates inside every solve: this back end is for the desktop and for reference,
// the vehicle flies the rti back end.
#include <memory>

#include "dapcf/control/mpc_solver.hpp"

namespace dapcf {

class IpoptBackend final : public MpcSolver {
 public:
  IpoptBackend(const MpcParams& params, const VehicleParams& vehicle);
  ~IpoptBackend() override;
  IpoptBackend(const IpoptBackend&) = delete;
  IpoptBackend& operator=(const IpoptBackend&) = delete;

  void reset() override;
  Status solve(double t, const StateVector& x0, const MpcReference& reference, const ExternalWrench& wrench,
               MpcSolution* solution) noexcept override;
  const char* name() const noexcept override { return "ipopt"; }
  const MdnmpcProblem& problem() const noexcept override { return problem_; }

  // Overrides the deadline of the following solves (tests inject zero time limits).
  void setWallTimeLimit(double seconds) noexcept;

 private:
  struct Impl;
  MdnmpcProblem problem_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dapcf
