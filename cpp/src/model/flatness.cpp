#include "dapcf/model/flatness.hpp"

#include <cmath>

#include <unsupported/Eigen/AutoDiff>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {

namespace {

// Time derivatives come from forward-mode automatic differentiation nested twice (Eigen's
// AutoDiff module): seeding v, a, ψ with their first and second time derivatives makes the
// flat map return R, Ṙ, R̈ and T without hand-deriving the drag terms.
using AD1 = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
using AD2 = Eigen::AutoDiffScalar<Eigen::Matrix<AD1, 1, 1>>;
using Vec3AD = Eigen::Matrix<AD2, 3, 1>;
using Mat3AD = Eigen::Matrix<AD2, 3, 3>;

AD2 jet(double x, double xd, double xdd) {
  AD1 value(x, Eigen::Matrix<double, 1, 1>(xd));
  AD1 deriv(xd, Eigen::Matrix<double, 1, 1>(xdd));
  return AD2(value, Eigen::Matrix<AD1, 1, 1>(deriv));
}

double val(const AD2& s) { return s.value().value(); }
double d1(const AD2& s) { return s.value().derivatives()(0); }
double d2(const AD2& s) { return s.derivatives()(0).derivatives()(0); }

Vec3AD jet3(const Vec3& x, const Vec3& xd, const Vec3& xdd) {
  return Vec3AD(jet(x.x(), xd.x(), xdd.x()), jet(x.y(), xd.y(), xdd.y()), jet(x.z(), xd.z(), xdd.z()));
}

AD2 norm(const Vec3AD& v) { return sqrt(v.x() * v.x() + v.y() * v.y() + v.z() * v.z()); }

Vec3AD cross(const Vec3AD& a, const Vec3AD& b) {
  return Vec3AD(a.y() * b.z() - a.z() * b.y(), a.z() * b.x() - a.x() * b.z(), a.x() * b.y() - a.y() * b.x());
}

// Attitude with body z along z_B and heading ψ: x_C = [cos ψ, sin ψ, 0], y_B ∝ z_B × x_C.
bool attitude(const Vec3AD& z_B, const AD2& yaw, Mat3AD* R) {
  const Vec3AD x_C(cos(yaw), sin(yaw), AD2(0.0));
  Vec3AD y_B = cross(z_B, x_C);
  const AD2 ny = norm(y_B);
  if (val(ny) < 1e-6) return false;  // thrust axis horizontal along the heading
  y_B /= ny;
  const Vec3AD x_B = cross(y_B, z_B);
  R->col(0) = x_B;
  R->col(1) = y_B;
  R->col(2) = z_B;
  return true;
}

}  // namespace

DifferentialFlatness::DifferentialFlatness(const VehicleParams& params) : params_(params), alloc_(params) {
  params_.validate();
}

bool DifferentialFlatness::compute(const FlatOutput& f, ReferenceState* out, const Vec3& f_ext_W) const noexcept {
  if (!(f.p.allFinite() && f.v.allFinite() && f.a.allFinite() && f.j.allFinite() && f.s.allFinite() &&
        std::isfinite(f.yaw) && std::isfinite(f.yaw_rate) && std::isfinite(f.yaw_acc) && f_ext_W.allFinite()))
    return false;
  const double m = params_.mass_kg;
  const Vec3 g(0.0, 0.0, -params_.gravity_m_s2);
  const Vec3& gam = params_.rotor_drag_kg_s;

  const Vec3AD v = jet3(f.v, f.a, f.j);
  const Vec3AD a = jet3(f.a, f.j, f.s);
  const AD2 yaw = jet(f.yaw, f.yaw_rate, f.yaw_acc);

  // Force balance of eq. (1): T z_B = m(a − g) − f_ext + R Γ Rᵀ v. R appears on both sides
  // through the drag; iterate to the fixed point (contraction ≈ Γ|v|/(m g), so a few steps).
  Vec3AD F0;
  for (int i = 0; i < 3; ++i) F0(i) = m * (a(i) - g(i)) - f_ext_W(i);
  Vec3AD F = F0;
  Mat3AD R;
  for (int it = 0; it < 30; ++it) {
    const AD2 nF = norm(F);
    if (val(nF) < 1e-6) return false;  // commanded free fall: attitude undefined
    if (!attitude(F / nF, yaw, &R)) return false;
    Vec3AD Fn = F0;
    for (int k = 0; k < 3; ++k) {
      const AD2 vb = R.col(k).dot(v);
      Fn += (gam(k) * vb) * R.col(k);
    }
    double change = 0.0;
    for (int i = 0; i < 3; ++i) change = std::max(change, std::abs(val(Fn(i)) - val(F(i))));
    F = Fn;
    if (change < 1e-12 * (1.0 + val(norm(F)))) break;
  }
  const AD2 nF = norm(F);
  if (!attitude(F / nF, yaw, &R)) return false;
  const AD2 T = R.col(2).dot(F);

  Mat3 Rv, Rd, Rdd;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      Rv(r, c) = val(R(r, c));
      Rd(r, c) = d1(R(r, c));
      Rdd(r, c) = d2(R(r, c));
    }
  // Ṙ = R[ω]x and R̈ = R([ω]x² + [ω̇]x).
  const Mat3 W = Rv.transpose() * Rd;
  const Vec3 w = vee(0.5 * (W - W.transpose()));
  const Mat3 Wd = Rv.transpose() * Rdd - skew(w) * skew(w);
  const Vec3 w_dot = vee(0.5 * (Wd - Wd.transpose()));

  const Vec3 J = params_.inertia_kg_m2;
  const Vec3 tau = J.cwiseProduct(w_dot) + w.cross(J.cwiseProduct(w));
  Vec4 wrench;
  wrench << val(T), tau;

  out->t_s = f.t_s;
  out->p_W = f.p;
  out->v_W = f.v;
  out->q_WB = quatToWxyz(Quat(Rv).normalized());
  out->w_B = w;
  out->w_dot_B = w_dot;
  out->collective_thrust_N = val(T);
  out->thrust_N = alloc_.thrusts(wrench);
  return out->q_WB.allFinite() && out->w_B.allFinite() && out->thrust_N.allFinite();
}

}  // namespace dapcf
