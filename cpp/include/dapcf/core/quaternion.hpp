#pragma once
// Quaternion helpers on Hamilton quaternions stored as [w, x, y, z] 4-vectors (the layout of
// the state vector) or Eigen::Quaterniond. R(q) rotates body vectors into the world frame.
#include "dapcf/core/types.hpp"

namespace dapcf {

inline Quat quatFromWxyz(const Vec4& q) { return Quat(q(0), q(1), q(2), q(3)); }
inline Vec4 quatToWxyz(const Quat& q) { return Vec4(q.w(), q.x(), q.y(), q.z()); }

inline Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return s;
}

// Vector part of the quaternion log for small rotations is rarely what we need; vee(skew) is.
inline Vec3 vee(const Mat3& s) { return Vec3(s(2, 1), s(0, 2), s(1, 0)); }

// Rotation matrix of a [w,x,y,z] quaternion by R = I + 2w[u]x + 2[u]x^2 (u the vector part).
// The same polynomial is differentiated in rotationJacobian, so the two stay consistent even
// when an integrator drifts slightly off the unit sphere.
template <typename Scalar>
inline Eigen::Matrix<Scalar, 3, 3> rotationFromWxyz(const Eigen::Matrix<Scalar, 4, 1>& q) {
  const Scalar w = q(0), x = q(1), y = q(2), z = q(3);
  Eigen::Matrix<Scalar, 3, 3> r;
  r << Scalar(1) - Scalar(2) * (y * y + z * z), Scalar(2) * (x * y - w * z), Scalar(2) * (x * z + w * y),
      Scalar(2) * (x * y + w * z), Scalar(1) - Scalar(2) * (x * x + z * z), Scalar(2) * (y * z - w * x),
      Scalar(2) * (x * z - w * y), Scalar(2) * (y * z + w * x), Scalar(1) - Scalar(2) * (x * x + y * y);
  return r;
}

// d(R(q) a)/dq, 3x4, for the polynomial of rotationFromWxyz.
inline Eigen::Matrix<double, 3, 4> rotationJacobian(const Vec4& q, const Vec3& a) {
  const double w = q(0);
  const Vec3 u = q.tail<3>();
  Eigen::Matrix<double, 3, 4> j;
  j.col(0) = 2.0 * u.cross(a);
  j.rightCols<3>() = -2.0 * w * skew(a) + 2.0 * u.dot(a) * Mat3::Identity() + 2.0 * u * a.transpose() -
                     4.0 * a * u.transpose();
  return j;
}

// d(R(q)^T a)/dq: R^T(q) = R(conj q), so the vector-part columns flip sign.
inline Eigen::Matrix<double, 3, 4> rotationTransposeJacobian(const Vec4& q, const Vec3& a) {
  const Vec4 qc(q(0), -q(1), -q(2), -q(3));
  Eigen::Matrix<double, 3, 4> j = rotationJacobian(qc, a);
  j.rightCols<3>() *= -1.0;
  return j;
}

// Matrices of the Hamilton product: q ⊗ p = L(q) p = R(p) q.
inline Mat4 quatLeftMatrix(const Vec4& q) {
  Mat4 m;
  m << q(0), -q(1), -q(2), -q(3), q(1), q(0), -q(3), q(2), q(2), q(3), q(0), -q(1), q(3), -q(2), q(1), q(0);
  return m;
}

inline Mat4 quatRightMatrix(const Vec4& p) {
  Mat4 m;
  m << p(0), -p(1), -p(2), -p(3), p(1), p(0), p(3), -p(2), p(2), -p(3), p(0), p(1), p(3), p(2), -p(1), p(0);
  return m;
}

inline Vec4 quatMultiply(const Vec4& q, const Vec4& p) { return quatLeftMatrix(q) * p; }
inline Vec4 quatConjugate(const Vec4& q) { return Vec4(q(0), -q(1), -q(2), -q(3)); }

// Unit quaternion of a rotation vector (axis * angle).
inline Vec4 quatFromRotationVector(const Vec3& rv) {
  const double angle = rv.norm();
  if (angle < 1e-12) return Vec4(1.0, 0.5 * rv.x(), 0.5 * rv.y(), 0.5 * rv.z()).normalized();
  const Vec3 axis = rv / angle;
  const double s = std::sin(0.5 * angle);
  return Vec4(std::cos(0.5 * angle), s * axis.x(), s * axis.y(), s * axis.z());
}

// Rotation angle between two attitudes, in [0, pi].
inline double attitudeErrorAngle(const Vec4& qa, const Vec4& qb) {
  const double d = std::abs(qa.normalized().dot(qb.normalized()));
  return 2.0 * std::acos(std::min(1.0, d));
}

}  // namespace dapcf
