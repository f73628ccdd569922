#include "dapcf/model/allocation.hpp"

#include <cmath>

#include <Eigen/LU>

#include "dapcf/core/error.hpp"

namespace dapcf {

Allocation::Allocation(const VehicleParams& p)
    : a_(std::sqrt(2.0) / 4.0 * p.arm_length_m), k_n_(p.thrust_coeff_N_per_rpm2) {
  const double a = a_;
  const double kt = p.yaw_torque_coeff_m;
  // Paper's M_t, exactly as printed (DESIGN §2).
  m_ << 1.0, 1.0, 1.0, 1.0,
        -a, a, a, -a,
        -a, a, -a, a,
        -kt, -kt, kt, kt;
  m_inv_ = m_.inverse();
  DAPCF_CHECK(m_inv_.allFinite());
  // τ = r × (0, 0, T): τx = y T, τy = −x T, so y_i = M[1,i] and x_i = −M[2,i].
  for (int i = 0; i < 4; ++i) {
    rotor_pos_B_.col(i) = Vec3(-m_(2, i), m_(1, i), p.rotor_plane_offset_m);
    yaw_sign_(i) = m_(3, i) / kt;
  }
}

}  // namespace dapcf
