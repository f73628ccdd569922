#pragma once
// The common interface of the MDNMPC solver back ends: every back end optimises the
// one OCP of mdnmpc_problem.hpp. The runtime picks one by name through makeMpcSolver.
#include <memory>
#include <string>
#include <vector>

#include "dapcf/control/mdnmpc_problem.hpp"
#include "dapcf/core/status.hpp"

namespace dapcf {

// Result of one solve. x: N+1 predicted states (x[0] = x̂), u: N rotor thrust commands (N).
struct MpcSolution {
  std::vector<StateVector> x;
  std::vector<InputVector> u;
  Status status = Status::kNotReady;
  int iterations = 0;        // SQP iterations (rti) or Ipopt iterations (ipopt)
  int qp_iterations = 0;     // Riccati passes of the QPs: 1 if the unconstrained LQR step fits the box, else 1 + interior-point iterations (rti only)
  double cost = kNaN;        // OCP objective at (x, u)
  double solve_time_ms = kNaN;       // wall time of the whole solve (statistics only)
  double preparation_time_ms = kNaN; // rti: linearisation before x̂ is known
  double feedback_time_ms = kNaN;    // rti: QP after x̂ arrives
  double t_s = kNaN;         // time of x̂

  // Sizes for a horizon and fills with NaN (nothing solved yet).
  void resize(int horizon_steps) {
    x.assign(static_cast<std::size_t>(horizon_steps) + 1, StateVector::Constant(kNaN));
    u.assign(static_cast<std::size_t>(horizon_steps), InputVector::Constant(kNaN));
  }
};

class MpcSolver {
 public:
  virtual ~MpcSolver() = default;
  // Forget the warm start (cold start at the next solve).
  virtual void reset() = 0;
  // Solve the OCP for the measured state x0 at time t. On kOk/kSaturated the solution holds
  // finite states and in-bound inputs; on any other status it is left unchanged except for
  // status, iterations and times, and the back end's warm start is not modified.
  virtual Status solve(double t, const StateVector& x0, const MpcReference& reference, const ExternalWrench& wrench,
                       MpcSolution* solution) noexcept = 0;
  virtual const char* name() const noexcept = 0;
  virtual const MdnmpcProblem& problem() const noexcept = 0;
};

// "rti" or "ipopt"; throws ConfigError("solver", ...) for any other name.
std::unique_ptr<MpcSolver> makeMpcSolver(const std::string& name, const MpcParams& params,
                                         const VehicleParams& vehicle);

// Names accepted by makeMpcSolver.
std::vector<std::string> mpcSolverNames();

namespace mpc_detail {
// Warm start shifted by the elapsed time: the previous solution interpolated at t + k·dt
// (linear between nodes, quaternions renormalised; inputs piecewise constant), extended past
// its end by holding the last input and rolling the model. Returns false if nothing to shift.
bool shiftSolution(const MdnmpcProblem& problem, const ExternalWrench& wrench, double t_prev,
                   const std::vector<StateVector>& x_prev, const std::vector<InputVector>& u_prev, double t,
                   std::vector<StateVector>* x, std::vector<InputVector>* u) noexcept;
}  // namespace mpc_detail

}  // namespace dapcf
