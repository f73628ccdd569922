#include "dapcf/control/mpc_solver.hpp"

#include <cmath>

#include "dapcf/control/ipopt_backend.hpp"
#include "dapcf/control/rti_backend.hpp"
#include "dapcf/core/error.hpp"

namespace dapcf {

std::unique_ptr<MpcSolver> makeMpcSolver(const std::string& name, const MpcParams& params,
                                         const VehicleParams& vehicle) {
  if (name == "rti") return std::make_unique<RtiBackend>(params, vehicle);
  if (name == "ipopt") return std::make_unique<IpoptBackend>(params, vehicle);
  throw ConfigError("solver", "unknown MPC back end '" + name + "' (choose rti or ipopt)");
}

std::vector<std::string> mpcSolverNames() { return {"rti", "ipopt"}; }

namespace mpc_detail {

bool shiftSolution(const MdnmpcProblem& problem, const ExternalWrench& wrench, double t_prev,
                   const std::vector<StateVector>& x_prev, const std::vector<InputVector>& u_prev, double t,
                   std::vector<StateVector>* x, std::vector<InputVector>* u) noexcept {
  const int N = problem.horizon();
  const double dt = problem.dt();
  const double shift = (t - t_prev) / dt;
  // A solution older than its horizon (or from the future) says nothing about now.
  if (!std::isfinite(shift) || shift < -1e-9 || shift >= N) return false;
  for (int k = 0; k <= N; ++k) {
    const double tau = std::max(0.0, shift) + k;
    const int i = static_cast<int>(std::floor(tau));
    if (i < N) {
      const double f = tau - i;
      StateVector xi = x_prev[i + 1];
      MdnmpcProblem::alignQuaternion(x_prev[i].segment<4>(sx::kQ), &xi);
      (*x)[k] = (1.0 - f) * x_prev[i] + f * xi;
      (*x)[k].segment<4>(sx::kQ).normalize();
      if (k < N) (*u)[k] = u_prev[i];
    } else {
      // Past the old horizon: hold the last input and roll the model on.
      (*x)[k] = problem.discreteStep((*x)[k - 1], u_prev[N - 1], wrench);
      if (k < N) (*u)[k] = u_prev[N - 1];
    }
  }
  return true;
}

}  // namespace mpc_detail

}  // namespace dapcf
