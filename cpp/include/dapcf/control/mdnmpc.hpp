#pragma once
// MDNMPC controller component, paper §III-B: the motor-dynamics NMPC of mdnmpc_problem.hpp,
// run at 100 Hz by the runtime with a back end chosen by name (rti | ipopt).
//
// Each step at time t:
//  1. rejects a non-finite or non-unit-quaternion state (kInvalidInput, hover output);
//  2. builds the reference at t + k·dt, k = 0..N, from the PolynomialTrajectory through
//     DifferentialFlatness (q_ref, ω_ref, t_ref), the rotor-thrust references including f̂_ext;
//  3. solves with the external wrench (f̂_ext, τ̂_ext) held over the horizon — or zero for
//     the paper's "mdnmpc" baseline (use_disturbance_estimate = false);
//  4. outputs u_0 (N), and a RateCommand for the inner INDI loop: collective thrust Σu_0,
//     ω_d = ω of the model prediction from x̂ under u_0 at t + rate_lookahead_s, ω̇_d = the
//     angular acceleration the commanded thrusts u_0 produce at that state (the INDI loop
//     closes the motor lag itself) (body frame, rad/s and rad/s²), thrust_ff_N = u_0.
// Fallback: when a solve fails or times out, the previous good solution shifted to t is used
// for up to fallback_max_steps samples (kFallback); after that, and whenever nothing usable
// exists, the output is hover thrust with kSolverFailed for the supervisor. Every output
// command is finite and inside [rotor_thrust_min_N, rotor_thrust_max_N].
#include <memory>
#include <string>

#include "dapcf/control/mpc_solver.hpp"
#include "dapcf/model/flatness.hpp"
#include "dapcf/model/trajectory.hpp"

namespace dapcf {

struct MdnmpcParams {
  MpcParams mpc;
  std::string solver = "rti";           // back end: rti | ipopt
  bool use_disturbance_estimate = true; // false: the paper's "mdnmpc" baseline (no f̂/τ̂ in the model)
  bool use_torque_estimate = true;      // also hold τ̂_ext over the horizon (with the force)
  double rate_lookahead_s = 0.005;      // instant of ω_d, ω̇_d after t: mid-point of a 100 Hz period
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("mpc", &MdnmpcParams::mpc, "the optimal control problem");
    v.field("solver", &MdnmpcParams::solver, "back end: rti | ipopt");
    v.field("use_disturbance_estimate", &MdnmpcParams::use_disturbance_estimate, "false: the paper's \"mdnmpc\" baseline (no f̂/τ̂ in the model)");
    v.field("use_torque_estimate", &MdnmpcParams::use_torque_estimate, "also hold τ̂_ext over the horizon (with the force)");
    v.field("rate_lookahead_s", &MdnmpcParams::rate_lookahead_s, "instant of ω_d, ω̇_d after t: mid-point of a 100 Hz period");
  }
  void validate() const;
};

struct MdnmpcInput {
  VehicleState state;                               // x̂ (estimated or true state)
  const PolynomialTrajectory* trajectory = nullptr; // reference r(t); not owned
  DisturbanceEstimate disturbance;                  // f̂_ext (W, N), τ̂_ext (B, N·m)
};

struct MdnmpcOutput {
  double t_s = kNaN;
  Vec4 thrust_N = nanVec4();  // u_0, rotor thrust commands
  RateCommand rate;
  Status solver_status = Status::kNotReady;  // what the back end returned this step
  int iterations = 0;
  int qp_iterations = 0;
  int fallback_steps = 0;     // consecutive samples served by the fallback
  double cost = kNaN;
  double solve_time_ms = kNaN;
  double preparation_time_ms = kNaN;
  double feedback_time_ms = kNaN;
};

class Mdnmpc {
 public:
  Mdnmpc(const VehicleParams& vehicle, const MdnmpcParams& params);

  void reset();
  // kOk, kFallback, kSolverFailed, kInvalidInput or kNotReady (no trajectory); see above.
  Status step(double t, const MdnmpcInput& in, MdnmpcOutput* out) noexcept;
  // Fault injection: while on, every solve is reported failed (the fallback path runs).
  void forceFailure(bool on) noexcept { forced_failure_ = on; }

  // The reference of a solve at t (states at t + k·dt and clamped rotor-thrust references).
  // Returns false for non-finite flat outputs; nodes where flatness degenerates (commanded
  // free fall) keep position and velocity and take a level attitude at hover thrust.
  // Each node's cross-track direction (MpcParams::q_cross_track) is the horizontal normal of
  // its own direction of travel; a node at rest takes the nearest moving node's, later ones
  // first (where the path is heading), and with none moving in the horizon `tangent_W`, the
  // last direction of travel (zero: none, the world-frame Q_p).
  bool buildReference(double t, const PolynomialTrajectory& trajectory, const Vec3& f_ext_W, MpcReference* ref,
                      const Vec3& tangent_W = Vec3::Zero()) const noexcept;

  const MdnmpcParams& params() const { return params_; }
  const MdnmpcProblem& problem() const { return solver_->problem(); }
  MpcSolver& solver() { return *solver_; }
  const MpcSolution& solution() const { return solution_; }
  const MpcReference& reference() const { return ref_; }

 private:
  bool forced_failure_ = false;
  void safeOutput(double t, MdnmpcOutput* out) const noexcept;
  void commandFrom(double t, const StateVector& x0, const InputVector& u0, const ExternalWrench& w,
                   MdnmpcOutput* out) const noexcept;

  MdnmpcParams params_;
  VehicleParams vehicle_;
  std::unique_ptr<MpcSolver> solver_;
  DifferentialFlatness flatness_;
  MpcReference ref_;
  MpcSolution solution_;
  // Last good solution for the fallback.
  std::vector<StateVector> good_x_, shift_x_;
  std::vector<InputVector> good_u_, shift_u_;
  double good_t_ = kNaN;
  bool have_good_ = false;
  int fallback_steps_ = 0;
  Vec3 last_tangent_W_ = Vec3::Zero();  // the horizontal direction of travel step() last weighted across
};

}  // namespace dapcf
