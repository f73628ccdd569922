#pragma once
// The SO(3) attitude law shared by every position controller in the project (Lee, Leok &
// McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010):
//   z_d = f / ‖f‖                          desired body z along the desired force f (W frame)
//   x_c = (cos ψ, sin ψ, 0)                the heading ψ
//   y_d = z_d × x_c / ‖z_d × x_c‖          (the current body y when z_d ∥ x_c: the singular case)
//   R_d = [y_d × z_d, y_d, z_d]
//   e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨            attitude error, B frame (zero at R = R_d)
// Rate-command controllers use ω_des = −K_R ∘ e_R; torque-command ones τ = J(−K_R e_R − K_ω ω) + ω × Jω.
#include "dapcf/core/types.hpp"

namespace dapcf {

struct AttitudeTarget {
  Mat3 R_des = Mat3::Identity();
  Vec3 e_R = Vec3::Zero();
};

// f_W must be non-zero; R is the current attitude (body → world).
AttitudeTarget attitudeTarget(const Vec3& f_W, double yaw_rad, const Mat3& R) noexcept;

}  // namespace dapcf
