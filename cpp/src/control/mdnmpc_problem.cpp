#include "dapcf/control/mdnmpc_problem.hpp"

#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void MpcParams::validate() const {
  if (horizon_steps < 1 || horizon_steps > 200)
    throw ConfigError("horizon_steps", "must be in [1, 200], got " + std::to_string(horizon_steps));
  requireInRange("dt_s", dt_s, 1e-4, 1.0);
  if (rk4_substeps < 1 || rk4_substeps > 50)
    throw ConfigError("rk4_substeps", "must be in [1, 50], got " + std::to_string(rk4_substeps));
  requireAllNonNegative("q_position", q_position);
  requireAllNonNegative("q_attitude", q_attitude);
  requireAllNonNegative("q_velocity", q_velocity);
  requireAllNonNegative("q_rate", q_rate);
  requireAllNonNegative("q_thrust", q_thrust);
  // A positive input weight keeps R + BᵀPB of the Riccati recursion positive definite for
  // any state weights, so the structured QP of the rti back end always has a unique solution.
  requireAllPositive("q_input", q_input);
  requireNonNegative("yaw_rate_penalty", yaw_rate_penalty);
  requireNonNegative("q_cross_track", q_cross_track);
  if (rti_iterations_per_sample < 1 || rti_iterations_per_sample > 1000)
    throw ConfigError("rti_iterations_per_sample", "must be in [1, 1000], got " + std::to_string(rti_iterations_per_sample));
  if (qp_max_iterations < 1 || qp_max_iterations > 1000)
    throw ConfigError("qp_max_iterations", "must be in [1, 1000], got " + std::to_string(qp_max_iterations));
  requireInRange("qp_tolerance", qp_tolerance, 1e-14, 1e-2);
  if (ipopt_max_iter < 0 || ipopt_max_iter > 100000)
    throw ConfigError("ipopt_max_iter", "must be in [0, 100000], got " + std::to_string(ipopt_max_iter));
  requireNonNegative("ipopt_max_wall_time_s", ipopt_max_wall_time_s);
  requireInRange("ipopt_tolerance", ipopt_tolerance, 1e-14, 1e-2);
  if (fallback_max_steps < 0 || fallback_max_steps > 1000)
    throw ConfigError("fallback_max_steps", "must be in [0, 1000], got " + std::to_string(fallback_max_steps));
}

bool MpcReference::finite() const noexcept {
  for (const auto& s : states)
    if (!(s.p_W.allFinite() && s.q_WB.allFinite() && s.v_W.allFinite() && s.w_B.allFinite() &&
          s.thrust_N.allFinite()))
      return false;
  for (const auto& u : inputs)
    if (!u.allFinite()) return false;
  return true;
}

MdnmpcProblem::MdnmpcProblem(const MpcParams& params, const VehicleParams& vehicle)
    : params_(params), model_(vehicle) {
  params_.validate();
  w_ << params_.q_position, params_.q_attitude, params_.q_velocity, params_.q_rate, params_.q_thrust;
  r_hess_ = 2.0 * params_.q_input;
  u_min_.setConstant(vehicle.rotor_thrust_min_N);
  u_max_.setConstant(vehicle.rotor_thrust_max_N);
  yaw_rate_max_ = vehicle.yaw_rate_max_rad_s;
}

StateVector MdnmpcProblem::discreteStep(const StateVector& x, const InputVector& u,
                                        const ExternalWrench& w) const noexcept {
  const double h = params_.dt_s / params_.rk4_substeps;
  StateVector xn = x;
  for (int i = 0; i < params_.rk4_substeps; ++i) xn = model_.rk4Step(xn, u, w, h);
  return xn;
}

void MdnmpcProblem::discreteStep(const StateVector& x, const InputVector& u, const ExternalWrench& w,
                                 StateVector* x_next, StateMatrix* A, InputMatrix* B) const noexcept {
  const int n = params_.rk4_substeps;
  const double h = params_.dt_s / n;
  if (n == 1) {
    model_.rk4StepWithJacobians(x, u, w, h, x_next, A, B);
    return;
  }
  StateVector xi = x;
  StateMatrix Ai;
  InputMatrix Bi;
  StateVector xn;
  model_.rk4StepWithJacobians(xi, u, w, h, &xn, A, B);
  for (int i = 1; i < n; ++i) {
    xi = xn;
    model_.rk4StepWithJacobians(xi, u, w, h, &xn, &Ai, &Bi);
    // Chain rule through the sub-steps: u is held, so it enters every sub-step.
    *B = (Ai * *B + Bi).eval();
    *A = (Ai * *A).eval();
  }
  *x_next = xn;
}

void MdnmpcProblem::residual(const StateVector& x, const ReferenceState& ref, ResidualVector* y,
                             ResidualJacobian* J) const noexcept {
  const Vec4 q = x.segment<4>(sx::kQ);
  const Mat4 Lref = quatLeftMatrix(ref.q_WB);
  // q_ref ⊗ q* = L(q_ref) diag(1, −1, −1, −1) q.
  Mat4 G = Lref;
  G.rightCols<3>() *= -1.0;
  Vec4 qe = G * q;
  const double s = qe(0) < 0.0 ? -1.0 : 1.0;
  qe *= s;
  y->segment<3>(0) = x.segment<3>(sx::kP) - ref.p_W;
  y->segment<4>(3) = qe - Vec4(1.0, 0.0, 0.0, 0.0);
  y->segment<3>(7) = x.segment<3>(sx::kV) - ref.v_W;
  y->segment<3>(10) = x.segment<3>(sx::kW) - ref.w_B;
  y->segment<4>(13) = x.segment<4>(sx::kT) - ref.thrust_N;
  if (J) {
    J->setZero();
    J->block<3, 3>(0, sx::kP).setIdentity();
    J->block<4, 4>(3, sx::kQ) = s * G;
    J->block<3, 3>(7, sx::kV).setIdentity();
    J->block<3, 3>(10, sx::kW).setIdentity();
    J->block<4, 4>(13, sx::kT).setIdentity();
  }
}

double MdnmpcProblem::stateCost(const StateVector& x, const ReferenceState& ref, bool penalise_yaw_rate) const noexcept {
  ResidualVector y;
  residual(x, ref, &y);
  const Vec3 e = y.head<3>();
  double c = e.dot(positionWeight(ref) * e) + y.tail<kNy - 3>().dot(w_.tail<kNy - 3>().cwiseProduct(y.tail<kNy - 3>()));
  if (penalise_yaw_rate) {
    const double viol = std::abs(x(sx::kW + 2)) - yaw_rate_max_;
    if (viol > 0.0) c += params_.yaw_rate_penalty * viol * viol;
  }
  return c;
}

double MdnmpcProblem::inputCost(const InputVector& u, const InputVector& u_ref) const noexcept {
  const InputVector d = u - u_ref;
  return d.dot(params_.q_input.cwiseProduct(d));
}

double MdnmpcProblem::stateCostDerivatives(const StateVector& x, const ReferenceState& ref, bool penalise_yaw_rate,
                                           StateVector* grad, StateMatrix* hess) const noexcept {
  ResidualVector y;
  ResidualJacobian J;
  residual(x, ref, &y, &J);
  const Mat3 Wp = positionWeight(ref);
  ResidualVector wy = w_.cwiseProduct(y);
  wy.head<3>() = Wp * y.head<3>();
  double c = y.dot(wy);
  *grad = 2.0 * J.transpose() * wy;
  // J has identity blocks except the 4×4 quaternion block, so JᵀQJ is block diagonal.
  hess->setZero();
  hess->block<3, 3>(sx::kP, sx::kP) = 2.0 * Wp;
  const Mat4 Jq = J.block<4, 4>(3, sx::kQ);
  hess->block<4, 4>(sx::kQ, sx::kQ) = 2.0 * Jq.transpose() * w_.segment<4>(3).asDiagonal() * Jq;
  for (int i = 0; i < 3; ++i) (*hess)(sx::kV + i, sx::kV + i) = 2.0 * w_(7 + i);
  for (int i = 0; i < 3; ++i) (*hess)(sx::kW + i, sx::kW + i) = 2.0 * w_(10 + i);
  for (int i = 0; i < 4; ++i) (*hess)(sx::kT + i, sx::kT + i) = 2.0 * w_(13 + i);
  if (penalise_yaw_rate) {
    const double wz = x(sx::kW + 2);
    const double viol = std::abs(wz) - yaw_rate_max_;
    if (viol > 0.0) {
      const double sgn = wz > 0.0 ? 1.0 : -1.0;
      c += params_.yaw_rate_penalty * viol * viol;
      (*grad)(sx::kW + 2) += 2.0 * params_.yaw_rate_penalty * viol * sgn;
      (*hess)(sx::kW + 2, sx::kW + 2) += 2.0 * params_.yaw_rate_penalty;
    }
  }
  return c;
}

Mat3 MdnmpcProblem::positionWeight(const ReferenceState& ref) const noexcept {
  Mat3 W = w_.head<3>().asDiagonal();
  const Vec3& n = ref.cross_track_W;
  if (params_.q_cross_track > 0.0 && n.allFinite() && n.squaredNorm() > 0.25) {
    const Vec3 u = n.normalized();
    W += (params_.q_cross_track - u.dot(W * u)) * (u * u.transpose());
  }
  return W;
}

double MdnmpcProblem::trajectoryCost(const std::vector<StateVector>& x, const std::vector<InputVector>& u,
                                     const MpcReference& ref) const noexcept {
  const int N = horizon();
  double c = 0.0;
  for (int k = 0; k <= N; ++k) c += stateCost(x[k], ref.states[k], k > 0);
  for (int k = 0; k < N; ++k) c += inputCost(u[k], ref.inputs[k]);
  return c;
}

void MdnmpcProblem::alignQuaternion(const Vec4& q_near, StateVector* x) noexcept {
  if (x->segment<4>(sx::kQ).dot(q_near) < 0.0) x->segment<4>(sx::kQ) *= -1.0;
}

}  // namespace dapcf

namespace dapcf {

namespace {
using Mat34 = Eigen::Matrix<double, 3, 4>;
constexpr int kZ = kNx + kNu;
constexpr double kMinSpeedLagThrustN = 1e-6;  // as in model/dynamics.cpp

// Hess_q (aᵀ R(q) c) for R = I + 2w[u]× + 2[u]×² (the polynomial of core/quaternion.hpp).
Mat4 rotationBilinearHessian(const Vec3& a, const Vec3& c) {
  Mat4 H = Mat4::Zero();
  const Vec3 ca = c.cross(a);
  H.block<1, 3>(0, 1) = 2.0 * ca.transpose();
  H.block<3, 1>(1, 0) = 2.0 * ca;
  H.block<3, 3>(1, 1) = 2.0 * (a * c.transpose() + c * a.transpose()) - 4.0 * a.dot(c) * Mat3::Identity();
  return H;
}
}  // namespace

// ∇²_{(x,u)} (wᵀ f(x, u)) of the continuous model of dynamics.hpp, term by term.
static void modelHessian(const QuadrotorModel& model, const StateVector& x, const InputVector& u, const StateVector& w,
                         MdnmpcProblem::StageHessian* H) noexcept {
  const VehicleParams& p = model.params();
  const Vec4 q = x.segment<4>(sx::kQ);
  const Vec3 v = x.segment<3>(sx::kV);
  const Vec4 t = x.segment<4>(sx::kT);
  const Vec4 wq = w.segment<4>(sx::kQ);
  const Vec3 a = w.segment<3>(sx::kV) / p.mass_kg;
  const Vec3 c = w.segment<3>(sx::kW).cwiseQuotient(p.inertia_kg_m2);
  const Mat3 R = rotationFromWxyz<double>(q);
  const Mat3 Gam = p.rotor_drag_kg_s.asDiagonal();
  H->setZero();
  // q̇ = ½ q ⊗ [0, ω] = ½ Σ_j ω_j R(e_{j+1}) q: bilinear in (q, ω).
  for (int j = 0; j < 3; ++j) {
    Vec4 e = Vec4::Zero();
    e(j + 1) = 1.0;
    const Vec4 col = 0.5 * quatRightMatrix(e).transpose() * wq;
    H->block<4, 1>(sx::kQ, sx::kW + j) += col;
    H->block<1, 4>(sx::kW + j, sx::kQ) += col.transpose();
  }
  // Thrust: (T/m) wᵀ R(q) e3 with T = Σ t.
  const double T = t.sum();
  H->block<4, 4>(sx::kQ, sx::kQ) += T * rotationBilinearHessian(a, Vec3::UnitZ());
  const Vec4 dq_thrust = rotationJacobian(q, Vec3::UnitZ()).transpose() * a;
  for (int i = 0; i < 4; ++i) {
    H->block<4, 1>(sx::kQ, sx::kT + i) += dq_thrust;
    H->block<1, 4>(sx::kT + i, sx::kQ) += dq_thrust.transpose();
  }
  // Drag: −(Rᵀa)ᵀ Γ (Rᵀv).
  const Vec3 alpha = R.transpose() * a;
  const Vec3 beta = R.transpose() * v;
  const Mat34 Ja = rotationTransposeJacobian(q, a);
  const Mat34 Jb = rotationTransposeJacobian(q, v);
  H->block<4, 4>(sx::kQ, sx::kQ) -= Ja.transpose() * Gam * Jb + Jb.transpose() * Gam * Ja +
                                    rotationBilinearHessian(a, Gam * beta) + rotationBilinearHessian(v, Gam * alpha);
  const Mat34 dv_dq = -(rotationJacobian(q, Gam * alpha) + R * Gam * Ja);  // ∂/∂q of ∂s/∂v = −RΓRᵀa
  H->block<3, 4>(sx::kV, sx::kQ) += dv_dq;
  H->block<4, 3>(sx::kQ, sx::kV) += dv_dq.transpose();
  // Gyroscopic: −cᵀ(ω × Jω) = ωᵀ [c]× J ω.
  const Mat3 M = skew(c) * p.inertia_kg_m2.asDiagonal();
  H->block<3, 3>(sx::kW, sx::kW) += M + M.transpose();
  // Motor law: linear for the thrust lag; the speed lag 2(√(t u) − t)/σ is not.
  if (p.motor_model == MotorModel::kSpeedLag) {
    const double s = p.motor_time_constant_s;
    for (int i = 0; i < 4; ++i) {
      if (t(i) <= kMinSpeedLagThrustN || u(i) <= kMinSpeedLagThrustN) continue;
      const double wt = w(sx::kT + i);
      (*H)(sx::kT + i, sx::kT + i) += wt * (-0.5 * std::sqrt(u(i)) * std::pow(t(i), -1.5) / s);
      (*H)(kNx + i, kNx + i) += wt * (-0.5 * std::sqrt(t(i)) * std::pow(u(i), -1.5) / s);
      const double tu = wt * 0.5 / (std::sqrt(t(i) * u(i)) * s);
      (*H)(sx::kT + i, kNx + i) += tu;
      (*H)(kNx + i, sx::kT + i) += tu;
    }
  }
}

bool MdnmpcProblem::discreteStepHessian(const StateVector& x, const InputVector& u, const ExternalWrench& w,
                                        const StateVector& mu, StageHessian* H) const noexcept {
  if (params_.rk4_substeps != 1) return false;
  const double h = params_.dt_s;
  using Sens = Eigen::Matrix<double, kNx, kZ>;
  StateMatrix A[4];
  InputMatrix B[4];
  StateVector xs[4], k[4];
  Sens S[4], K[4];
  const double c_stage[4] = {0.0, 0.5 * h, 0.5 * h, h};
  // Forward: stage points, their sensitivities S_i = ∂x_i/∂z and K_i = ∂k_i/∂z.
  for (int i = 0; i < 4; ++i) {
    if (i == 0) {
      xs[0] = x;
      S[0].setZero();
      S[0].leftCols<kNx>().setIdentity();
    } else {
      xs[i] = x + c_stage[i] * k[i - 1];
      S[i] = S[0] + c_stage[i] * K[i - 1];
    }
    k[i] = model_.derivative(xs[i], u, w);
    model_.jacobians(xs[i], u, w, &A[i], &B[i]);
    K[i] = A[i] * S[i];
    K[i].rightCols<kNu>() += B[i];
  }
  const StateVector y = x + (h / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3]);
  const Sens Y = S[0] + (h / 6.0) * (K[0] + 2.0 * K[1] + 2.0 * K[2] + K[3]);
  // Renormalisation N(y): its Jacobian maps μ to ν, its Hessian acts on the quaternion.
  const Vec4 qy = y.segment<4>(sx::kQ);
  const double r = qy.norm();
  const Vec4 n = qy / r;
  StateVector nu = mu;
  nu.segment<4>(sx::kQ) = (Mat4::Identity() - n * n.transpose()) * mu.segment<4>(sx::kQ) / r;
  const Vec4 mq = mu.segment<4>(sx::kQ);
  const double mqq = mq.dot(qy);
  const Mat4 Hn = -(mq * qy.transpose() + qy * mq.transpose()) / (r * r * r) - mqq / (r * r * r) * Mat4::Identity() +
                  3.0 * mqq / std::pow(r, 5) * qy * qy.transpose();
  // Reverse: adjoints w_i of the stage derivatives k_i.
  StateVector wk[4];
  wk[3] = (h / 6.0) * nu;
  wk[2] = (2.0 * h / 6.0) * nu + h * (A[3].transpose() * wk[3]);
  wk[1] = (2.0 * h / 6.0) * nu + 0.5 * h * (A[2].transpose() * wk[2]);
  wk[0] = (h / 6.0) * nu + 0.5 * h * (A[1].transpose() * wk[1]);
  // H = Σ_i T_iᵀ ∇²(w_iᵀ f)(x_i, u) T_i + Yᵀ ∇²(μᵀN)(y) Y, with T_i = ∂(x_i, u)/∂z.
  H->setZero();
  StageHessian Hf, Ti;
  Ti.setZero();
  Ti.bottomRightCorner<kNu, kNu>().setIdentity();
  for (int i = 0; i < 4; ++i) {
    modelHessian(model_, xs[i], u, wk[i], &Hf);
    Ti.topRows<kNx>() = S[i];
    H->noalias() += Ti.transpose() * Hf * Ti;
  }
  const Eigen::Matrix<double, 4, kZ> Yq = Y.middleRows<4>(sx::kQ);
  H->noalias() += Yq.transpose() * Hn * Yq;
  *H = 0.5 * (*H + H->transpose());
  return H->allFinite();
}

}  // namespace dapcf
