#pragma once
// The MDNMPC optimal control problem, paper §III-B "Controller Formulation", Table II: the one
// definition every solver back end (rti, ipopt) optimises.
//
//   min  Σ_{k=0}^{N-1} ( y_kᵀ Q y_k + (u_k − u_ref,k)ᵀ Q_u (u_k − u_ref,k) ) + y_Nᵀ Q_N y_N,  Q_N = Q
//   s.t. x_{k+1} = f(x_k, u_k, f̂_ext, τ̂_ext)   (RK4 of model/dynamics.hpp, wrench held over the horizon)
//        x_0 = x̂ (measured state),  t_min ≤ u_k ≤ t_max (per rotor, N),  |ω_z| ≤ r_max (rad/s)
//   y = [p − p_ref (m), q_e − [1,0,0,0], v − v_ref (m/s), ω_B − ω_ref (rad/s), t − t_ref (N)]
//
// Quaternion error (paper: q̃_e = q_ref ⊗ q⁻¹): q⁻¹ = q* for the unit quaternions the RK4 map
// produces, so q_e = L(q_ref) diag(1,−1,−1,−1) q is linear in q. The double cover is resolved by
// taking the hemisphere with w ≥ 0, q_e ← sign(w_e) q_e; the residual is q_e − [1,0,0,0] =
// [cos(θ/2) − 1, sin(θ/2) n], and the four entries of Q_q weight its four components (the w
// entry is second order in θ, the vector entries first order). |y_q|² = 2 − 2 cos(θ/2) rises
// monotonically with the rotation angle θ ∈ [0, π], so no attitude is a spurious minimum.
//
// The paper's input penalty uᵀQ_u u is taken relative to the reference input (the flatness
// rotor thrusts), so that exact tracking and hover cost nothing.
//
// The yaw-rate bound is a soft constraint: a quadratic penalty w_r · max(0, |ω_z| − r_max)² in
// the stage cost of nodes 1..N. A hard state bound is infeasible whenever the vehicle is pushed
// beyond it (a wall gust, a collision), and a solver that then fails leaves no controller; with
// the weight default (1e4 per (rad/s)²) the bound is met to within millirad/s in normal flight.
// Rotor thrust bounds are hard.
//
// Cross-track weight (q_cross_track > 0, a departure from Table II's world-frame Q_p): where a
// reference node carries the horizontal direction n across its path (ReferenceState::
// cross_track_W), the position term is eᵀ W e with W = Q_p + (q_cross_track − nᵀQ_p n) n nᵀ:
// the error across the path gets q_cross_track, along it and vertically Q_p's weights hold. In a
// tunnel the error across the section is what meets the wall; the one along it only shifts the
// vehicle in time (docs/mdnmpc.md measures the trade). 0 restores the paper's cost.
#include <vector>

#include "dapcf/core/types.hpp"
#include "dapcf/model/dynamics.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct MpcParams {
  int horizon_steps = 20;        // N (paper §IV)
  double dt_s = 0.05;            // shooting interval dt (paper §IV)
  int rk4_substeps = 1;          // RK4 steps per shooting interval
  // Table II weights (diagonals of Q = diag(Q_p, Q_q, Q_v, Q_ω, Q_t), Q_N = Q, and Q_u).
  Vec3 q_position = Vec3(300.0, 300.0, 800.0);  // per m²
  Vec4 q_attitude = Vec4(20.0, 20.0, 20.0, 20.0);  // on q_e − [1,0,0,0], [w,x,y,z]
  Vec3 q_velocity = Vec3(1.0, 1.0, 1.0);        // per (m/s)²
  Vec3 q_rate = Vec3(1.0, 1.0, 1.0);            // per (rad/s)²
  Vec4 q_thrust = Vec4(0.5, 0.5, 0.5, 0.5);     // per N² (Table II prints three entries; one per rotor)
  Vec4 q_input = Vec4(1.0, 1.0, 1.0, 1.0);      // per N², on u − u_ref
  double yaw_rate_penalty = 1e4;  // per (rad/s)² of yaw-rate bound violation (soft bound)
  double q_cross_track = 0.0;     // per m², across the path (above); 0: Q_p in the world frame (Table II)

  // rti back end
  int rti_iterations_per_sample = 1;  // Gauss–Newton SQP iterations per sample (1 = real-time iteration)
  int qp_max_iterations = 40;         // interior-point iterations of the structured QP
  double qp_tolerance = 1e-6;         // on the mean complementarity z·s (relative to the gradient and multiplier scale)

  // ipopt back end
  int ipopt_max_iter = 100;
  bool ipopt_exact_hessian = true;      // false: Ipopt's limited-memory quasi-Newton Hessian
  double ipopt_max_wall_time_s = 0.05;  // deadline of one solve (enforced in the intermediate callback)
  double ipopt_tolerance = 1e-8;

  // Fallback (Mdnmpc): samples that may reuse the shifted previous solution after failures.
  int fallback_max_steps = 5;

  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("horizon_steps", &MpcParams::horizon_steps, "N (paper §IV)");
    v.field("dt_s", &MpcParams::dt_s, "shooting interval dt (paper §IV)");
    v.field("rk4_substeps", &MpcParams::rk4_substeps, "RK4 steps per shooting interval");
    v.field("q_position", &MpcParams::q_position, "per m²");
    v.field("q_attitude", &MpcParams::q_attitude, "on q_e − [1,0,0,0], [w,x,y,z]");
    v.field("q_velocity", &MpcParams::q_velocity, "per (m/s)²");
    v.field("q_rate", &MpcParams::q_rate, "per (rad/s)²");
    v.field("q_thrust", &MpcParams::q_thrust, "per N² (Table II prints three entries; one per rotor)");
    v.field("q_input", &MpcParams::q_input, "per N², on u − u_ref");
    v.field("yaw_rate_penalty", &MpcParams::yaw_rate_penalty, "per (rad/s)² of yaw-rate bound violation (soft bound)");
    v.field("q_cross_track", &MpcParams::q_cross_track, "per m², on the horizontal position error across the reference's path (docs/mdnmpc.md); 0: Q_p in the world frame (paper Table II)");
    v.field("rti_iterations_per_sample", &MpcParams::rti_iterations_per_sample, "Gauss–Newton SQP iterations per sample (1 = real-time iteration)");
    v.field("qp_max_iterations", &MpcParams::qp_max_iterations, "interior-point iterations of the structured QP");
    v.field("qp_tolerance", &MpcParams::qp_tolerance, "on the mean complementarity z·s (relative to the gradient and multiplier scale)");
    v.field("ipopt_max_iter", &MpcParams::ipopt_max_iter, "ipopt back end");
    v.field("ipopt_exact_hessian", &MpcParams::ipopt_exact_hessian, "false: Ipopt's limited-memory quasi-Newton Hessian");
    v.field("ipopt_max_wall_time_s", &MpcParams::ipopt_max_wall_time_s, "deadline of one solve (enforced in the intermediate callback)");
    v.field("ipopt_tolerance", &MpcParams::ipopt_tolerance, "Ipopt convergence tolerance (Ipopt back end)");
    v.field("fallback_max_steps", &MpcParams::fallback_max_steps, "Fallback (Mdnmpc): samples that may reuse the shifted previous solution after failures.");
  }
  // Throws ConfigError naming the field and the bound.
  void validate() const;
};

// The reference of one solve: N+1 states (from differential flatness) and N rotor thrusts.
struct MpcReference {
  std::vector<ReferenceState> states;  // size N+1, at t + k·dt
  std::vector<InputVector> inputs;     // size N
  // Sizes for a horizon; every entry starts as NaN (ReferenceState's default, and inputs).
  void resize(int horizon_steps) {
    states.assign(static_cast<std::size_t>(horizon_steps) + 1, ReferenceState{});
    inputs.assign(static_cast<std::size_t>(horizon_steps), InputVector::Constant(kNaN));
  }
  bool finite() const noexcept;
};

// Residual of the state cost: y (17) = [p(3), q(4), v(3), ω(3), t(4)] minus references; its
// Jacobian is taken w.r.t. the 17-state.
inline constexpr int kNy = 17;
using ResidualVector = Eigen::Matrix<double, kNy, 1>;
using ResidualJacobian = Eigen::Matrix<double, kNy, kNx>;

class MdnmpcProblem {
 public:
  MdnmpcProblem(const MpcParams& params, const VehicleParams& vehicle);

  const MpcParams& params() const { return params_; }
  const QuadrotorModel& model() const { return model_; }
  int horizon() const { return params_.horizon_steps; }
  double dt() const { return params_.dt_s; }
  const InputVector& inputLower() const { return u_min_; }
  const InputVector& inputUpper() const { return u_max_; }
  double yawRateMax() const { return yaw_rate_max_; }

  // Discrete dynamics x_{k+1} = f(x_k, u_k, w): rk4_substeps RK4 steps of dt/rk4_substeps.
  StateVector discreteStep(const StateVector& x, const InputVector& u, const ExternalWrench& w) const noexcept;
  // The same with the exact Jacobians of the discrete map (chained through the sub-steps).
  void discreteStep(const StateVector& x, const InputVector& u, const ExternalWrench& w, StateVector* x_next,
                    StateMatrix* A, InputMatrix* B) const noexcept;

  // y and ∂y/∂x (exact for the chosen hemisphere; the sign switch has zero derivative a.e.).
  void residual(const StateVector& x, const ReferenceState& ref, ResidualVector* y,
                ResidualJacobian* J = nullptr) const noexcept;

  // State part of the stage cost (yᵀQy + yaw-rate penalty when penalise_yaw_rate); node 0 is
  // fixed by x̂, so back ends pass penalise_yaw_rate = false there (constant either way).
  double stateCost(const StateVector& x, const ReferenceState& ref, bool penalise_yaw_rate = true) const noexcept;
  double inputCost(const InputVector& u, const InputVector& u_ref) const noexcept;

  // Gradient and Hessian of stateCost. The cost is exactly quadratic in x for a fixed
  // hemisphere and yaw-rate activity, so H = 2 JᵀQJ (+ the active penalty) is its exact Hessian.
  double stateCostDerivatives(const StateVector& x, const ReferenceState& ref, bool penalise_yaw_rate,
                              StateVector* grad, StateMatrix* hess) const noexcept;
  // Gradient 2 Q_u (u − u_ref), Hessian 2 Q_u (diagonal, returned as its diagonal).
  const InputVector& inputHessianDiagonal() const { return r_hess_; }

  // ∇²_{(x,u)} (μᵀ f_d(x, u, w)) of the discrete map, 21×21 with z = [x; u]: the constraint
  // curvature of the Lagrangian, by a second-order adjoint through the RK4 stages and the
  // quaternion renormalisation (exact; analytic second derivatives of the model terms).
  // Only for rk4_substeps == 1 (returns false otherwise).
  using StageHessian = Eigen::Matrix<double, kNx + kNu, kNx + kNu>;
  bool discreteStepHessian(const StateVector& x, const InputVector& u, const ExternalWrench& w,
                           const StateVector& mu, StageHessian* H) const noexcept;

  // The position block of Q at a reference node: diag(Q_p), or with the cross-track weight.
  Mat3 positionWeight(const ReferenceState& ref) const noexcept;

  // Total cost of a trajectory (x: N+1 states, u: N inputs).
  double trajectoryCost(const std::vector<StateVector>& x, const std::vector<InputVector>& u,
                        const MpcReference& ref) const noexcept;

  // Closest representative of x's quaternion to q_near (q and −q are the same attitude).
  static void alignQuaternion(const Vec4& q_near, StateVector* x) noexcept;

 private:
  MpcParams params_;
  QuadrotorModel model_;
  ResidualVector w_;   // diag Q
  InputVector r_hess_; // 2 diag Q_u
  InputVector u_min_, u_max_;
  double yaw_rate_max_;
};

}  // namespace dapcf
