#pragma once
// Continuous quadrotor dynamics, paper eqs. (1)-(3) with motor dynamics:
//   ṗ = v
//   m v̇ = T z_B − R Γ Rᵀ v + m g + f_ext                 (1)
//   q̇ = ½ q ⊗ [0, ω_B]                                   (2)
//   J ω̇ = τ − ω × J ω + τ_ext                             (3)
//   ṫ_i = (u_i − t_i)/σ        (thrust lag, paper)  or
//   Ω̇_i = (Ω_cmd,i − Ω_i)/σ   (speed lag, T = k_n Ω²; in thrust units ṫ = 2(√(t u) − t)/σ)
// with [T; τ] = M_t t. State x = [p, q, v, ω_B, t] (17), input u = commanded rotor thrusts.
#include "dapcf/core/types.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

class QuadrotorModel {
 public:
  explicit QuadrotorModel(const VehicleParams& params);

  const VehicleParams& params() const { return params_; }
  const Allocation& allocation() const { return alloc_; }

  // ẋ = f(x, u, w). noexcept: real-time path; callers check finiteness at their boundary.
  StateVector derivative(const StateVector& x, const InputVector& u, const ExternalWrench& w) const noexcept;

  // Analytic ∂f/∂x and ∂f/∂u of derivative().
  void jacobians(const StateVector& x, const InputVector& u, const ExternalWrench& w, StateMatrix* A,
                 InputMatrix* B) const noexcept;

  // One RK4 step of length dt with zero-order-held u and w, then quaternion renormalisation.
  StateVector rk4Step(const StateVector& x, const InputVector& u, const ExternalWrench& w, double dt) const noexcept;

  // rk4Step with the exact Jacobians of the discrete map (through every stage and the
  // renormalisation), for the NMPC.
  void rk4StepWithJacobians(const StateVector& x, const InputVector& u, const ExternalWrench& w, double dt,
                            StateVector* x_next, StateMatrix* A_d, InputMatrix* B_d) const noexcept;

 private:
  VehicleParams params_;
  Allocation alloc_;
  Mat3 J_;
  Mat3 J_inv_;
  Mat3 Gamma_;
  Vec3 g_W_;
  Eigen::Matrix<double, 3, 4> M_tau_;
};

}  // namespace dapcf
