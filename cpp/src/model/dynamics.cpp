#include "dapcf/model/dynamics.hpp"

#include <cmath>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {
// Below this thrust the speed-lag law's √ terms are singular; rotors never run that slowly
// in flight, so clamping only matters for degenerate inputs.
constexpr double kMinSpeedLagThrustN = 1e-6;
}  // namespace

QuadrotorModel::QuadrotorModel(const VehicleParams& params) : params_(params), alloc_(params) {
  params_.validate();
  J_ = params_.inertia_kg_m2.asDiagonal();
  J_inv_ = params_.inertia_kg_m2.cwiseInverse().asDiagonal();
  Gamma_ = params_.rotor_drag_kg_s.asDiagonal();
  g_W_ = Vec3(0.0, 0.0, -params_.gravity_m_s2);
  M_tau_ = alloc_.torqueMatrix();
}

StateVector QuadrotorModel::derivative(const StateVector& x, const InputVector& u,
                                       const ExternalWrench& w) const noexcept {
  const Vec4 q = x.segment<4>(sx::kQ);
  const Vec3 v = x.segment<3>(sx::kV);
  const Vec3 om = x.segment<3>(sx::kW);
  const Vec4 t = x.segment<4>(sx::kT);
  const Mat3 R = rotationFromWxyz<double>(q);
  const double T = t.sum();
  const Vec3 tau = M_tau_ * t;

  StateVector xd;
  xd.segment<3>(sx::kP) = v;
  xd.segment<4>(sx::kQ) = 0.5 * quatLeftMatrix(q) * Vec4(0.0, om.x(), om.y(), om.z());
  const Vec3 drag = R * (Gamma_ * (R.transpose() * v));
  xd.segment<3>(sx::kV) = (T * R.col(2) - drag + w.f_ext_W) / params_.mass_kg + g_W_;
  xd.segment<3>(sx::kW) = J_inv_ * (tau - om.cross(J_ * om) + w.tau_ext_B);
  const double sigma = params_.motor_time_constant_s;
  if (params_.motor_model == MotorModel::kThrustLag) {
    xd.segment<4>(sx::kT) = (u - t) / sigma;
  } else {
    for (int i = 0; i < 4; ++i) {
      const double ti = std::max(t(i), kMinSpeedLagThrustN);
      const double ui = std::max(u(i), 0.0);
      xd(sx::kT + i) = 2.0 * (std::sqrt(ti * ui) - ti) / sigma;
    }
  }
  return xd;
}

void QuadrotorModel::jacobians(const StateVector& x, const InputVector& u, const ExternalWrench& /*w*/,
                               StateMatrix* A, InputMatrix* B) const noexcept {
  const Vec4 q = x.segment<4>(sx::kQ);
  const Vec3 v = x.segment<3>(sx::kV);
  const Vec3 om = x.segment<3>(sx::kW);
  const Vec4 t = x.segment<4>(sx::kT);
  const Mat3 R = rotationFromWxyz<double>(q);
  const double m = params_.mass_kg;
  const double T = t.sum();

  A->setZero();
  B->setZero();
  A->block<3, 3>(sx::kP, sx::kV).setIdentity();
  // q̇ = ½ q ⊗ [0, ω] = ½ R([0, ω]) q = ½ L(q) [0, ω].
  A->block<4, 4>(sx::kQ, sx::kQ) = 0.5 * quatRightMatrix(Vec4(0.0, om.x(), om.y(), om.z()));
  A->block<4, 3>(sx::kQ, sx::kW) = 0.5 * quatLeftMatrix(q).rightCols<3>();
  // v̇ = (T R e3 − R Γ Rᵀ v + f_ext)/m + g.
  const Vec3 body_v = R.transpose() * v;
  const Eigen::Matrix<double, 3, 4> d_thrust_dq = T * rotationJacobian(q, Vec3::UnitZ());
  const Eigen::Matrix<double, 3, 4> d_drag_dq =
      rotationJacobian(q, Gamma_ * body_v) + R * Gamma_ * rotationTransposeJacobian(q, v);
  A->block<3, 4>(sx::kV, sx::kQ) = (d_thrust_dq - d_drag_dq) / m;
  A->block<3, 3>(sx::kV, sx::kV) = -(R * Gamma_ * R.transpose()) / m;
  A->block<3, 4>(sx::kV, sx::kT) = (R.col(2) / m) * Eigen::RowVector4d::Ones();
  // J ω̇ = τ − ω × Jω + τ_ext.
  A->block<3, 3>(sx::kW, sx::kW) = J_inv_ * (skew(J_ * om) - skew(om) * J_);
  A->block<3, 4>(sx::kW, sx::kT) = J_inv_ * M_tau_;
  const double sigma = params_.motor_time_constant_s;
  if (params_.motor_model == MotorModel::kThrustLag) {
    A->block<4, 4>(sx::kT, sx::kT) = -Mat4::Identity() / sigma;
    B->block<4, 4>(sx::kT, 0) = Mat4::Identity() / sigma;
  } else {
    for (int i = 0; i < 4; ++i) {
      const double ti = std::max(t(i), kMinSpeedLagThrustN);
      const double ui = std::max(u(i), kMinSpeedLagThrustN);
      (*A)(sx::kT + i, sx::kT + i) = (std::sqrt(ui / ti) - 2.0) / sigma;
      (*B)(sx::kT + i, i) = std::sqrt(ti / ui) / sigma;
    }
  }
}

StateVector QuadrotorModel::rk4Step(const StateVector& x, const InputVector& u, const ExternalWrench& w,
                                    double dt) const noexcept {
  const StateVector k1 = derivative(x, u, w);
  const StateVector k2 = derivative(x + 0.5 * dt * k1, u, w);
  const StateVector k3 = derivative(x + 0.5 * dt * k2, u, w);
  const StateVector k4 = derivative(x + dt * k3, u, w);
  StateVector xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  xn.segment<4>(sx::kQ).normalize();
  return xn;
}

void QuadrotorModel::rk4StepWithJacobians(const StateVector& x, const InputVector& u, const ExternalWrench& w,
                                          double dt, StateVector* x_next, StateMatrix* A_d,
                                          InputMatrix* B_d) const noexcept {
  StateMatrix A;
  InputMatrix B;
  // Stage i: k_i = f(x_i), x_i = x + c_i dt k_{i−1}; dk_i = A_i (I + c_i dt dk_{i−1}) etc.
  const StateVector k1 = derivative(x, u, w);
  jacobians(x, u, w, &A, &B);
  const StateMatrix dk1x = A;
  const InputMatrix dk1u = B;

  const StateVector x2 = x + 0.5 * dt * k1;
  const StateVector k2 = derivative(x2, u, w);
  jacobians(x2, u, w, &A, &B);
  const StateMatrix dk2x = A + 0.5 * dt * (A * dk1x);
  const InputMatrix dk2u = 0.5 * dt * (A * dk1u) + B;

  const StateVector x3 = x + 0.5 * dt * k2;
  const StateVector k3 = derivative(x3, u, w);
  jacobians(x3, u, w, &A, &B);
  const StateMatrix dk3x = A + 0.5 * dt * (A * dk2x);
  const InputMatrix dk3u = 0.5 * dt * (A * dk2u) + B;

  const StateVector x4 = x + dt * k3;
  const StateVector k4 = derivative(x4, u, w);
  jacobians(x4, u, w, &A, &B);
  const StateMatrix dk4x = A + dt * (A * dk3x);
  const InputMatrix dk4u = dt * (A * dk3u) + B;

  StateVector xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  StateMatrix Ad = StateMatrix::Identity() + (dt / 6.0) * (dk1x + 2.0 * dk2x + 2.0 * dk3x + dk4x);
  InputMatrix Bd = (dt / 6.0) * (dk1u + 2.0 * dk2u + 2.0 * dk3u + dk4u);

  // Renormalisation q ← q/|q| has Jacobian (I − n nᵀ)/|q| on the quaternion rows.
  const Vec4 qn = xn.segment<4>(sx::kQ);
  const double norm = qn.norm();
  const Vec4 n = qn / norm;
  const Mat4 N = (Mat4::Identity() - n * n.transpose()) / norm;
  Ad.middleRows<4>(sx::kQ) = (N * Ad.middleRows<4>(sx::kQ)).eval();
  Bd.middleRows<4>(sx::kQ) = (N * Bd.middleRows<4>(sx::kQ)).eval();
  xn.segment<4>(sx::kQ) = n;

  *x_next = xn;
  *A_d = Ad;
  *B_d = Bd;
}

}  // namespace dapcf
