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
  requireFinite("mount_rpy_deg", mount_rpy_deg);
  if (model == LidarModel::kMid360) validateNested("mid360", [&] { mid360.validate(); });
}

void Mid360Params::validate() const {
  requirePositive("points_per_s", points_per_s);
  requirePositive("frame_rate_hz", frame_rate_hz);
  if (!(points_per_s / frame_rate_hz >= 1.0 && points_per_s / frame_rate_hz <= 1e6))
    throw ConfigError("points_per_s", "a frame must hold between 1 and 10⁶ points, got " + detail::str(points_per_s / frame_rate_hz));
  requireInRange("fov_up_deg", fov_up_deg, -90.0, 90.0);
  requireInRange("fov_down_deg", fov_down_deg, -90.0, 90.0);
  if (!(fov_up_deg > fov_down_deg)) throw ConfigError("fov_up_deg", "must exceed fov_down_deg");
  requireNonNegative("min_range_m", min_range_m);
  requirePositive("max_range_m", max_range_m);
  if (!(max_range_m > min_range_m)) throw ConfigError("max_range_m", "must exceed min_range_m");
  requireNonNegative("range_noise_near_m", range_noise_near_m);
  requireNonNegative("range_noise_far_m", range_noise_far_m);
  requireNonNegative("range_noise_near_range_m", range_noise_near_range_m);
  if (!(range_noise_far_range_m > range_noise_near_range_m))
    throw ConfigError("range_noise_far_range_m", "must exceed range_noise_near_range_m");
  requireInRange("angular_noise_deg", angular_noise_deg, 0.0, 10.0);
  if (decimation < 1 || decimation > 100000) throw ConfigError("decimation", "must be in [1, 100000], got " + detail::str(decimation));
}

double Mid360Params::rangeNoise(double r) const noexcept {
  if (r <= range_noise_near_range_m) return range_noise_near_m;
  if (r >= range_noise_far_range_m) return range_noise_far_m;
  const double a = (r - range_noise_near_range_m) / (range_noise_far_range_m - range_noise_near_range_m);
  return range_noise_near_m + a * (range_noise_far_m - range_noise_near_m);
}

namespace {
int firedPerFrame(const Mid360Params& m) { return std::max(1, static_cast<int>(std::lround(m.points_per_s / m.frame_rate_hz))); }
}  // namespace

int Mid360Params::pointsPerFrame() const noexcept {
  const int fired = firedPerFrame(*this);
  const int k = std::max(decimation, 1);
  return (fired + k - 1) / k;
}

double LidarParams::frameRateHz() const noexcept { return model == LidarModel::kMid360 ? mid360.frame_rate_hz : rate_hz; }

int LidarParams::maxPoints() const noexcept {
  return model == LidarModel::kMid360 ? mid360.pointsPerFrame() : horizontal_beams * vertical_beams;
}

Mat3 LidarParams::mountRotation() const noexcept {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const Vec3 a = mount_rpy_deg * kDeg;
  return (Eigen::AngleAxisd(a.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(a.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(a.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

StateHistory::StateHistory(std::size_t capacity) : t_(std::max<std::size_t>(capacity, 2)), s_(t_.size()) {}

void StateHistory::push(double t, const VehicleState& s) noexcept {
  if (!std::isfinite(t) || (size_ > 0 && !(t > newestTime()))) return;
  if (size_ == t_.size()) {
    head_ = (head_ + 1) % t_.size();
    --size_;
  }
  const std::size_t k = index(size_);
  t_[k] = t;
  s_[k] = s;
  ++size_;
}

double StateHistory::oldestTime() const noexcept { return size_ ? t_[index(0)] : kNaN; }
double StateHistory::newestTime() const noexcept { return size_ ? t_[index(size_ - 1)] : kNaN; }

bool StateHistory::bracket(double t, const VehicleState** a, const VehicleState** b, double* ta, double* tb) const noexcept {
  if (size_ == 0 || !std::isfinite(t)) return false;
  std::size_t lo = 0, hi = size_ - 1;
  if (t <= t_[index(0)]) {
    hi = 0;
  } else if (t >= t_[index(size_ - 1)]) {
    lo = hi;
  } else {
    while (hi - lo > 1) {  // t_[lo] < t < t_[hi]
      const std::size_t mid = (lo + hi) / 2;
      (t_[index(mid)] <= t ? lo : hi) = mid;
    }
  }
  *a = &s_[index(lo)];
  *b = &s_[index(hi)];
  *ta = t_[index(lo)];
  *tb = t_[index(hi)];
  return true;
}

bool StateHistory::at(double t, VehicleState* out) const noexcept {
  const VehicleState *a = nullptr, *b = nullptr;
  double ta = 0.0, tb = 0.0;
  if (!bracket(t, &a, &b, &ta, &tb)) return false;
  if (a == b) return *out = *a, true;
  const double u = (t - ta) / (tb - ta);
  out->p_W = a->p_W + u * (b->p_W - a->p_W);
  out->v_W = a->v_W + u * (b->v_W - a->v_W);
  out->w_B = a->w_B + u * (b->w_B - a->w_B);
  out->thrust_N = a->thrust_N + u * (b->thrust_N - a->thrust_N);
  out->q_WB = quatToWxyz(quatFromWxyz(a->q_WB).normalized().slerp(u, quatFromWxyz(b->q_WB).normalized()));
  return true;
}

bool StateHistory::copyWindow(const StateHistory& src, double t0, double t1) noexcept {
  clear();
  if (src.size_ == 0) return false;
  std::size_t first = 0, last = src.size_ - 1;
  while (first + 1 < src.size_ && src.t_[src.index(first + 1)] <= t0) ++first;
  while (last > first && src.t_[src.index(last - 1)] >= t1) --last;
  if (last - first + 1 > t_.size()) return false;
  for (std::size_t i = first; i <= last; ++i) push(src.t_[src.index(i)], src.s_[src.index(i)]);
  return true;
}

Lidar::Lidar(std::shared_ptr<const World> world, const LidarParams& params) : world_(std::move(world)), p_(params) {
  if (!world_) throw ConfigError("world", "a LiDAR needs a world");
  p_.validate();
  R_BS_ = p_.mountRotation();
  normals_W_.resize(3, p_.maxPoints());
  sigma_m_.resize(p_.maxPoints());
  rng_.seed(0);
  if (p_.model == LidarModel::kMid360) return;  // directions are computed per point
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
    const int n = p_.maxPoints();
    scan->points_B.resize(3, n);
    scan->ranges_m.resize(n);
    scan->point_t_s.resize(n);
    scan->count = 0;
    scan->t_s = kNaN;
  }
}

Status Lidar::step(double t, const VehicleState& s, LidarScan* scan) noexcept {
  if (!std::isfinite(t)) return Status::kInvalidInput;
  if (t + 1e-9 < next_t_) return Status::kNotReady;
  // Keep the scan clock on its grid, so a late call does not drift the following scans.
  const double period = 1.0 / p_.frameRateHz();
  next_t_ = std::max(next_t_ + period, std::floor(t / period + 1e-9) * period + period);
  return scanNow(t, s, scan);
}

Status Lidar::scanNow(double t, const VehicleState& s, LidarScan* scan) noexcept {
  if (p_.model == LidarModel::kMid360) return mid360Frame(t, nullptr, &s, scan);
  return gridScan(t, s, scan);
}

Status Lidar::scanSweep(double t, const StateHistory& history, LidarScan* scan) noexcept {
  if (p_.model == LidarModel::kMid360) return mid360Frame(t, &history, nullptr, scan);
  VehicleState s;
  if (!history.at(t, &s)) return Status::kInvalidInput;
  return gridScan(t, s, scan);
}

Status Lidar::gridScan(double t, const VehicleState& s, LidarScan* scan) noexcept {
  if (scan == nullptr || scan->points_B.cols() < dirs_B_.cols() || scan->ranges_m.size() < dirs_B_.cols() ||
      scan->point_t_s.size() < dirs_B_.cols())
    return Status::kInvalidInput;
  if (!std::isfinite(t) || !s.p_W.allFinite() || !s.q_WB.allFinite() || !(s.q_WB.norm() > 0.0)) return Status::kInvalidInput;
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
    d_B = R_BS_ * d_B;  // sensor frame to body frame (identity for the default mount)
    const RayHit hit = world_->raycast(origin, R * d_B, p_.max_range_m);
    if (!hit.hit) {
      if (p_.report_no_return) {
        scan->points_B.col(n) = p_.mount_position_B + p_.max_range_m * d_B;
        scan->ranges_m(n) = p_.max_range_m;
        normals_W_.col(n).setConstant(kNaN);
        sigma_m_(n) = kNaN;
        ++n;
      }
      continue;
    }
    double r = hit.distance_m;
    if (p_.range_noise_m > 0.0) r += p_.range_noise_m * normal_(rng_);
    if (r < p_.min_range_m || r > p_.max_range_m) continue;
    scan->points_B.col(n) = p_.mount_position_B + r * d_B;
    scan->ranges_m(n) = r;
    normals_W_.col(n) = hit.normal_W;
    sigma_m_(n) = p_.range_noise_m;
    ++n;
  }
  scan->count = n;
  scan->origin_B = p_.mount_position_B;
  scan->t_s = t;
  scan->point_t_s.head(n).setConstant(t);  // one pose for the whole scan
  return Status::kOk;
}

// Fired point i of frame k: the head sweeps azimuth once per frame (shifted by a golden-ratio
// fraction of one point spacing every frame); elevation follows the additive √2 sequence over
// the points fired since the start, uniform in sin(el) (equal solid angle), so a frame covers
// the field of view evenly and successive frames fill its gaps: the non-repetitive coverage of
// Livox sensors. The petal shape of Livox's proprietary pattern is not modelled.
Vec3 Lidar::mid360Direction(std::uint64_t frame, int fired) const noexcept {
  const Mid360Params& m = p_.mid360;
  constexpr double kPi = 3.14159265358979323846, kDeg = kPi / 180.0;
  const int n = firedPerFrame(m);
  const double kf = static_cast<double>(p_.non_repetitive ? frame : 0);
  const double shift = kf * 0.6180339887498949 - std::floor(kf * 0.6180339887498949);
  const double az = 2.0 * kPi * (fired + shift) / n;
  const double g = p_.non_repetitive ? kf * n + fired : static_cast<double>(fired);
  const double v = 0.5 + g * 0.4142135623730950 - std::floor(0.5 + g * 0.4142135623730950);
  const double s_lo = std::sin(m.fov_down_deg * kDeg), s_hi = std::sin(m.fov_up_deg * kDeg);
  const double sin_el = s_lo + (s_hi - s_lo) * v;
  const double cos_el = std::sqrt(std::max(0.0, 1.0 - sin_el * sin_el));
  return Vec3(cos_el * std::cos(az), cos_el * std::sin(az), sin_el);
}

bool Lidar::poseAt(double t, const StateHistory* history, const VehicleState* fixed, PoseCursor* c, Mat3* R,
                   Vec3* p) const noexcept {
  if (!history) {
    if (!fixed->p_W.allFinite() || !fixed->q_WB.allFinite() || !(fixed->q_WB.norm() > 0.0)) return false;
    *R = rotationFromWxyz(Vec4(fixed->q_WB.normalized()));
    *p = fixed->p_W;
    return true;
  }
  if (!(t >= c->ta && t <= c->tb)) {
    const VehicleState *a = nullptr, *b = nullptr;
    if (!history->bracket(t, &a, &b, &c->ta, &c->tb)) return false;
    if (!a->p_W.allFinite() || !b->p_W.allFinite() || !a->q_WB.allFinite() || !b->q_WB.allFinite()) return false;
    c->pa = a->p_W;
    c->pb = b->p_W;
    c->qa = quatFromWxyz(a->q_WB).normalized();
    c->qb = quatFromWxyz(b->q_WB).normalized();
    if (c->qa.dot(c->qb) < 0.0) c->qb.coeffs() = -c->qb.coeffs();  // the short way round
    if (a == b) c->ta = c->tb = t;  // clamped: valid for this time only
  }
  const double u = c->tb > c->ta ? (t - c->ta) / (c->tb - c->ta) : 0.0;
  *p = c->pa + u * (c->pb - c->pa);
  // Normalised linear interpolation within one physics step: it differs from the slerp by
  // O(θ³) for the step's rotation θ (1e-10 rad at 1 rad/s and 1 ms).
  const Quat q(Eigen::Vector4d((1.0 - u) * c->qa.coeffs() + u * c->qb.coeffs()).normalized());
  *R = q.toRotationMatrix();
  return true;
}

// One Mid-360 frame ending at t_end: fired point i at t_end − (N − 1 − i)/rate, from the pose at
// that time; a decimated frame keeps every k-th point counted back from the last.
Status Lidar::mid360Frame(double t_end, const StateHistory* history, const VehicleState* fixed, LidarScan* scan) noexcept {
  const Mid360Params& m = p_.mid360;
  const int kept = m.pointsPerFrame(), fired = firedPerFrame(m), k = std::max(m.decimation, 1);
  if (scan == nullptr || scan->points_B.cols() < kept || scan->ranges_m.size() < kept || scan->point_t_s.size() < kept ||
      !std::isfinite(t_end))
    return Status::kInvalidInput;
  const std::uint64_t frame = scan_index_++;
  const double dt = 1.0 / m.points_per_s, sigma_ang = m.angular_noise_deg * 3.14159265358979323846 / 180.0;
  int n = 0;
  Mat3 R;
  Vec3 p;
  PoseCursor cursor;
  for (int j = 0; j < kept; ++j) {
    const int i = fired - 1 - (kept - 1 - j) * k;
    const double t = t_end - (fired - 1 - i) * dt;
    if (!poseAt(t, history, fixed, &cursor, &R, &p)) return Status::kInvalidInput;
    const Vec3 d_S = mid360Direction(frame, i);
    const Vec3 d_B = R_BS_ * d_S;
    const RayHit hit = world_->raycast(p + R * p_.mount_position_B, R * d_B, m.max_range_m);
    if (!hit.hit) {
      if (!p_.report_no_return) continue;
      scan->points_B.col(n) = p_.mount_position_B + m.max_range_m * d_B;
      scan->ranges_m(n) = m.max_range_m;
      normals_W_.col(n).setConstant(kNaN);
      sigma_m_(n) = kNaN;
      scan->point_t_s(n++) = t;
      continue;
    }
    if (hit.distance_m < m.min_range_m) continue;  // blind zone
    const double sigma = m.rangeNoise(hit.distance_m);
    const double r = hit.distance_m + sigma * normal_(rng_);
    if (r < m.min_range_m || r > m.max_range_m) continue;
    // Angular noise: the reported direction differs from the fired one by σ in each angle.
    Vec3 d_rep = d_S;
    if (sigma_ang > 0.0) {
      const Vec3 h(-d_S.y(), d_S.x(), 0.0);
      const Vec3 e_az = h.norm() > 1e-9 ? Vec3(h.normalized()) : Vec3(Vec3::UnitY());
      const Vec3 e_el = d_S.cross(e_az);
      // Two draws in a fixed order (elevation, then azimuth: the order GCC happened to use on
      // x86-64); within one expression the order is unspecified, and aarch64 builds used the other.
      const double n_el = normal_(rng_);
      const double n_az = normal_(rng_);
      d_rep = (d_S + sigma_ang * n_az * e_az + sigma_ang * n_el * e_el).normalized();
    }
    scan->points_B.col(n) = p_.mount_position_B + r * (R_BS_ * d_rep);
    scan->ranges_m(n) = r;
    normals_W_.col(n) = hit.normal_W;
    sigma_m_(n) = sigma;
    scan->point_t_s(n++) = t;
  }
  scan->count = n;
  scan->origin_B = p_.mount_position_B;
  scan->t_s = t_end;
  return Status::kOk;
}

}  // namespace dapcf
