// Simulated LiDAR: ray casts against the world's analytic planes, boxes and tunnel mesh.
#include "dapcf/sim/lidar.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void LidarParams::validate() const {
  if (horizontal_beams < 1 || horizontal_beams > 100000)
    throw ConfigError("horizontal_beams", "must be in [1, 100000], got " + detail::str(horizontal_beams));
  if (vertical_beams < 1 || vertical_beams > 1000)
    throw ConfigError("vertical_beams", "must be in [1, 1000], got " + detail::str(vertical_beams));
  requireInRange("fov_up_deg", fov_up_deg, -90.0, 90.0);
  requireInRange("fov_down_deg", fov_down_deg, -90.0, 90.0);
  if (!(fov_up_deg >= fov_down_deg)) throw ConfigError("fov_up_deg", "must be >= fov_down_deg");
  requirePositive("rate_hz", rate_hz);
  requireNonNegative("min_range_m", min_range_m);
  requirePositive("max_range_m", max_range_m);
  if (!(max_range_m > min_range_m)) throw ConfigError("max_range_m", "must exceed min_range_m");
  requireNonNegative("range_noise_m", range_noise_m);
  requireFinite("mount_position_B", mount_position_B);
}

Lidar::Lidar(std::shared_ptr<const World> world, const LidarParams& params) : world_(std::move(world)), p_(params) {
  if (!world_) throw ConfigError("world", "a LiDAR needs a world");
  p_.validate();
  const int nh = p_.horizontal_beams, nv = p_.vertical_beams;
  dirs_B_.resize(3, nh * nv);
  az_rad_.resize(nh);
  el_rad_.resize(nv);
  cos_az_.resize(nh);
  sin_az_.resize(nh);
  cos_el_.resize(nv);
  sin_el_.resize(nv);
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  az_step_rad_ = 360.0 / nh * kDeg;
  el_step_rad_ = nv == 1 ? 0.0 : (p_.fov_up_deg - p_.fov_down_deg) / (nv - 1) * kDeg;
  for (int v = 0; v < nv; ++v) {
    const double el = nv == 1 ? 0.5 * (p_.fov_up_deg + p_.fov_down_deg)
                              : p_.fov_down_deg + (p_.fov_up_deg - p_.fov_down_deg) * v / (nv - 1);
    el_rad_(v) = el * kDeg;
    for (int h = 0; h < nh; ++h) {
      const double az = 360.0 * h / nh;
      az_rad_(h) = az * kDeg;
      dirs_B_.col(v * nh + h) = Vec3(std::cos(el * kDeg) * std::cos(az * kDeg), std::cos(el * kDeg) * std::sin(az * kDeg),
                                     std::sin(el * kDeg));
    }
  }
  rng_.seed(0);
}

void Lidar::reset(std::uint64_t seed, LidarScan* scan) {
  rng_.seed(seed);
  normal_.reset();
  next_t_ = 0.0;
  scan_index_ = 0;
  if (scan) {
    scan->points_B.resize(3, dirs_B_.cols());
    scan->ranges_m.resize(dirs_B_.cols());
    scan->point_t_s.resize(dirs_B_.cols());
    scan->count = 0;
    scan->t_s = kNaN;
  }
}

Status Lidar::step(double t, const VehicleState& s, LidarScan* scan) noexcept {
  if (!std::isfinite(t)) return Status::kInvalidInput;
  if (t + 1e-9 < next_t_) return Status::kNotReady;
  // Keep the scan clock on its grid, so a late call does not drift the following scans.
  const double period = 1.0 / p_.rate_hz;
  next_t_ = std::max(next_t_ + period, std::floor(t / period + 1e-9) * period + period);
  return scanNow(t, s, scan);
}

Status Lidar::scanNow(double t, const VehicleState& s, LidarScan* scan) noexcept {
  if (scan == nullptr || scan->points_B.cols() < dirs_B_.cols() || scan->ranges_m.size() < dirs_B_.cols())
    return Status::kInvalidInput;
  if (!s.p_W.allFinite() || !s.q_WB.allFinite() || !(s.q_WB.norm() > 0.0)) return Status::kInvalidInput;
  const Mat3 R = rotationFromWxyz(Vec4(s.q_WB.normalized()));
  const Vec3 origin = s.p_W + R * p_.mount_position_B;
  // Pattern shift of this scan (zero for the first scan and for a repetitive sensor).
  double d_az = 0.0, d_el = 0.0;
  if (p_.non_repetitive) {
    const double k = static_cast<double>(scan_index_);
    d_az = (k * 0.6180339887498949 - std::floor(k * 0.6180339887498949)) * az_step_rad_;
    d_el = (k * 0.4142135623730950 - std::floor(k * 0.4142135623730950) - 0.5) * el_step_rad_;
  }
  ++scan_index_;
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const double el_lo = p_.fov_down_deg * kDeg, el_hi = p_.fov_up_deg * kDeg;
  const bool shifted = d_az != 0.0 || d_el != 0.0;
  const Eigen::Index nh = az_rad_.size();
  if (shifted) {
    for (Eigen::Index h = 0; h < nh; ++h) {
      cos_az_(h) = std::cos(az_rad_(h) + d_az);
      sin_az_(h) = std::sin(az_rad_(h) + d_az);
    }
    for (Eigen::Index v = 0; v < el_rad_.size(); ++v) {
      const double el = std::clamp(el_rad_(v) + d_el, el_lo, el_hi);
      cos_el_(v) = std::cos(el);
      sin_el_(v) = std::sin(el);
    }
  }
  int n = 0;
  for (Eigen::Index i = 0; i < dirs_B_.cols(); ++i) {
    Vec3 d_B = dirs_B_.col(i);
    if (shifted) {
      const Eigen::Index v = i / nh, h = i % nh;  // beams are stored line by line
      d_B = Vec3(cos_el_(v) * cos_az_(h), cos_el_(v) * sin_az_(h), sin_el_(v));
    }
    const RayHit hit = world_->raycast(origin, R * d_B, p_.max_range_m);
    if (!hit.hit) {
      if (p_.report_no_return) {
        scan->points_B.col(n) = p_.mount_position_B + p_.max_range_m * d_B;
        scan->ranges_m(n) = p_.max_range_m;
        ++n;
      }
      continue;
    }
    double r = hit.distance_m;
    if (p_.range_noise_m > 0.0) r += p_.range_noise_m * normal_(rng_);
    if (r < p_.min_range_m || r > p_.max_range_m) continue;
    scan->points_B.col(n) = p_.mount_position_B + r * d_B;
    scan->ranges_m(n) = r;
    ++n;
  }
  scan->count = n;
  scan->origin_B = p_.mount_position_B;
  scan->t_s = t;
  scan->point_t_s.head(n).setConstant(t);  // one pose for the whole scan
  return Status::kOk;
}

}  // namespace dapcf
