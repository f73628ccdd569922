#pragma once
// Control allocation, paper eq. for M_t: [T; τ] = M_t t with rotor order FR, RL, FL, RR
// (DESIGN §2). Entries ±(√2/4) l put each rotor a = (√2/4) l from both body axes.
#include "dapcf/core/types.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

class Allocation {
 public:
  explicit Allocation(const VehicleParams& p);

  // [T; τx; τy; τz] from rotor thrusts.
  Vec4 wrench(const Vec4& thrust_N) const { return m_ * thrust_N; }
  // Rotor thrusts from [T; τ]; M_t is square and invertible, so its Moore-Penrose
  // pseudo-inverse is its inverse.
  Vec4 thrusts(const Vec4& wrench) const { return m_inv_ * wrench; }

  const Mat4& matrix() const { return m_; }
  const Mat4& inverse() const { return m_inv_; }
  // Rows 1..3 of M_t: body torque per rotor thrust.
  Eigen::Matrix<double, 3, 4> torqueMatrix() const { return m_.bottomRows<3>(); }

  // Rotor i centre in the body frame (x, y from M_t, z the rotor-plane offset).
  Vec3 rotorPositionB(int i) const { return rotor_pos_B_.col(i); }
  // Yaw torque sign s_i of rotor i: -1 for rotors 0 and 1, +1 for 2 and 3.
  double yawSign(int i) const { return yaw_sign_(i); }
  double rotorOffsetM() const { return a_; }

  double thrustFromRpm(double rpm) const { return k_n_ * rpm * rpm; }
  // Negative thrust has no real rotor speed; it maps to 0 rpm.
  double rpmFromThrust(double thrust_N) const { return thrust_N > 0.0 ? std::sqrt(thrust_N / k_n_) : 0.0; }
  Vec4 thrustFromRpm(const Vec4& rpm) const { return k_n_ * rpm.cwiseAbs2(); }
  Vec4 rpmFromThrust(const Vec4& thrust_N) const {
    return thrust_N.cwiseMax(0.0).cwiseQuotient(Vec4::Constant(k_n_)).cwiseSqrt();
  }

 private:
  Mat4 m_;
  Mat4 m_inv_;
  Eigen::Matrix<double, 3, 4> rotor_pos_B_;
  Vec4 yaw_sign_;
  double a_;
  double k_n_;
};

}  // namespace dapcf
