#include "dapcf/control/so3_attitude.hpp"

#include <cmath>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {

AttitudeTarget attitudeTarget(const Vec3& f_W, double yaw_rad, const Mat3& R) noexcept {
  const Vec3 z_d = f_W.normalized();
  const Vec3 x_c(std::cos(yaw_rad), std::sin(yaw_rad), 0.0);
  Vec3 y_d = z_d.cross(x_c);
  if (y_d.norm() < 1e-6) y_d = R.col(1);
  y_d.normalize();
  AttitudeTarget out;
  out.R_des.col(0) = y_d.cross(z_d);
  out.R_des.col(1) = y_d;
  out.R_des.col(2) = z_d;
  out.e_R = 0.5 * vee(out.R_des.transpose() * R - R.transpose() * out.R_des);
  return out;
}

}  // namespace dapcf
