#pragma once
// Fixed-size Eigen aliases and the state layout shared by every layer.
// Conventions (DESIGN §2): SI units, world frame W z-up, body frame B x-forward/y-left/z-up,
// Hamilton quaternions body→world ordered [w, x, y, z] in every API.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>

namespace dapcf {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Quat = Eigen::Quaterniond;

// Paper state x = [p(3), q(4), v(3), ω_B(3), t(4)], input u = 4 commanded rotor thrusts.
inline constexpr int kNx = 17;
inline constexpr int kNu = 4;
using StateVector = Eigen::Matrix<double, kNx, 1>;
using InputVector = Eigen::Matrix<double, kNu, 1>;
using StateMatrix = Eigen::Matrix<double, kNx, kNx>;
using InputMatrix = Eigen::Matrix<double, kNx, kNu>;

namespace sx {  // offsets into StateVector
inline constexpr int kP = 0;
inline constexpr int kQ = 3;
inline constexpr int kV = 7;
inline constexpr int kW = 10;
inline constexpr int kT = 13;
}  // namespace sx

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Messages start as NaN so that a field nobody wrote is caught at the next boundary.
inline Vec3 nanVec3() { return Vec3::Constant(kNaN); }
inline Vec4 nanVec4() { return Vec4::Constant(kNaN); }

template <typename Derived>
inline bool allFinite(const Eigen::MatrixBase<Derived>& m) {
  return m.allFinite();
}

}  // namespace dapcf
