#include "dapcf/link/external_vehicle.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void ExternalVehicleParams::validate() const {
  requireInRange("imu_queue_capacity", imu_queue_capacity, 1, 1 << 16);
  requireInRange("rotor_speed_queue_capacity", rotor_speed_queue_capacity, 1, 1 << 16);
  requireInRange("odometry_queue_capacity", odometry_queue_capacity, 1, 1 << 16);
  requireInRange("max_scan_points", max_scan_points, 1, 1 << 20);
  requireFinite("lidar_mount_position_B", lidar_mount_position_B);
  requireInRange("max_future_stamp_s", max_future_stamp_s, 0.0, 10.0);
}

double ExternalVehicle::steadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

namespace {
int checkedCapacity(const ExternalVehicleParams& p, int cap) {
  p.validate();
  return cap;
}
}  // namespace

ExternalVehicle::ExternalVehicle(const ExternalVehicleParams& params, MonotonicClock clock)
    : p_(params),
      clock_(std::move(clock)),
      imu_(static_cast<std::size_t>(checkedCapacity(params, params.imu_queue_capacity))),
      rpm_(static_cast<std::size_t>(params.rotor_speed_queue_capacity)),
      odom_(static_cast<std::size_t>(params.odometry_queue_capacity)) {
  if (!clock_) throw ConfigError("clock", "must be callable");
  pending_.points_B.resize(3, p_.max_scan_points);
  pending_.ranges_m.resize(p_.max_scan_points);
  pending_.point_t_s.resize(p_.max_scan_points);
  scan_.points_B.resize(3, p_.max_scan_points);
  scan_.ranges_m.resize(p_.max_scan_points);
  scan_.point_t_s.resize(p_.max_scan_points);
  imu_.setImmediate(true);
  rpm_.setImmediate(true);
  odom_.setImmediate(true);
}

void ExternalVehicle::reset(std::uint64_t /*seed*/) {
  imu_.drain([](const ImuSample&) {});
  rpm_.drain([](const RotorSpeedSample&) {});
  odom_.drain([](const OdometrySample&) {});
  {
    std::lock_guard<std::mutex> lock(scan_m_);
    pending_fresh_ = false;
    pending_.count = 0;
    pending_.t_s = kNaN;
  }
  scan_.count = 0;
  scan_.t_s = kNaN;
  {
    std::lock_guard<std::mutex> lock(cmd_m_);
    cmd_ = RotorCommand{};
    cmd_seq_ = 0;
  }
  epoch_.store(kNaN);
  flight_t_.store(kNaN);
  for (auto* c : {&imu_n_, &rpm_n_, &odom_n_, &scan_n_, &bad_n_, &future_n_, &full_n_}) c->store(0);
}

bool ExternalVehicle::pushImu(const ImuSample& s) noexcept {
  if (!std::isfinite(s.t_s) || !s.specific_force_B.allFinite() || !s.gyro_B.allFinite()) {
    ++bad_n_;
    return false;
  }
  ++imu_n_;
  if (!imu_.push(s)) {
    ++full_n_;
    return false;
  }
  return true;
}

bool ExternalVehicle::pushRotorSpeed(const RotorSpeedSample& s) noexcept {
  if (!std::isfinite(s.t_s) || !s.rpm.allFinite()) {
    ++bad_n_;
    return false;
  }
  ++rpm_n_;
  if (!rpm_.push(s)) {
    ++full_n_;
    return false;
  }
  return true;
}

bool ExternalVehicle::pushOdometry(const OdometrySample& s) noexcept {
  // A non-finite odometry sample is still delivered (stamped, flagged by its NaNs): the
  // supervisor's "odometry non-finite" watchdog must see it rather than a silent stream.
  if (!std::isfinite(s.t_s)) {
    ++bad_n_;
    return false;
  }
  if (!(s.p_W.allFinite() && s.q_WB.allFinite() && s.v_W.allFinite() && s.w_B.allFinite())) ++bad_n_;
  ++odom_n_;
  if (!odom_.push(s)) {
    ++full_n_;
    return false;
  }
  return true;
}

bool ExternalVehicle::pushScan(double t_s, const Eigen::Ref<const Eigen::Matrix3Xd>& points_B) noexcept {
  if (!std::isfinite(t_s) || !points_B.allFinite()) {
    ++bad_n_;
    return false;
  }
  const int n = std::min<int>(static_cast<int>(points_B.cols()), p_.max_scan_points);
  std::lock_guard<std::mutex> lock(scan_m_);
  pending_.points_B.leftCols(n) = points_B.leftCols(n);
  pending_.ranges_m.head(n) = points_B.leftCols(n).colwise().norm().transpose();
  pending_.count = n;
  pending_.t_s = t_s;
  pending_.point_t_s.head(n).setConstant(t_s);  // the datagram carries one time per scan
  pending_.origin_B = p_.lidar_mount_position_B;
  pending_fresh_ = true;
  ++scan_n_;
  return n == points_B.cols();
}

bool ExternalVehicle::pushScan(const LidarScan& scan) noexcept {
  const int count = std::clamp(scan.count, 0, static_cast<int>(std::min({scan.points_B.cols(), scan.ranges_m.size(),
                                                                           scan.point_t_s.size()})));
  if (!std::isfinite(scan.t_s) || !scan.points_B.leftCols(count).allFinite() ||
      !scan.point_t_s.head(count).allFinite() || !scan.origin_B.allFinite()) {
    ++bad_n_;
    return false;
  }
  const int n = std::min(count, p_.max_scan_points);
  std::lock_guard<std::mutex> lock(scan_m_);
  pending_.points_B.leftCols(n) = scan.points_B.leftCols(n);
  pending_.ranges_m.head(n) = scan.ranges_m.head(n);
  pending_.point_t_s.head(n) = scan.point_t_s.head(n);
  pending_.count = n;
  pending_.t_s = scan.t_s;
  pending_.origin_B = scan.origin_B;
  pending_fresh_ = true;
  ++scan_n_;
  return n == count;
}

std::uint64_t ExternalVehicle::latestCommand(RotorCommand* out) const {
  std::lock_guard<std::mutex> lock(cmd_m_);
  if (out) *out = cmd_;
  return cmd_seq_;
}

std::uint64_t ExternalVehicle::waitCommand(std::uint64_t after_seq, double timeout_s, RotorCommand* out) const {
  std::unique_lock<std::mutex> lock(cmd_m_);
  cmd_cv_.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_s)),
                   [&] { return cmd_seq_ != after_seq; });
  if (out) *out = cmd_;
  return cmd_seq_;
}

double ExternalVehicle::monotonicFromFlightTime(double t_s) const { return epoch_.load() + t_s; }

ExternalVehicleStats ExternalVehicle::stats() const {
  ExternalVehicleStats s;
  s.imu_pushed = imu_n_.load();
  s.rotor_speed_pushed = rpm_n_.load();
  s.odometry_pushed = odom_n_.load();
  s.scans_pushed = scan_n_.load();
  s.rejected_nonfinite = bad_n_.load();
  s.rejected_future = future_n_.load();
  s.dropped_full = full_n_.load() + imu_.dropped() + rpm_.dropped() + odom_.dropped();
  s.commands = latestCommand(nullptr);
  s.epoch_monotonic_s = epoch_.load();
  return s;
}

Status ExternalVehicle::sendRotorCommand(const RotorCommand& cmd) noexcept {
  if (!cmd.thrust_N.allFinite()) return Status::kInvalidInput;
  {
    std::lock_guard<std::mutex> lock(cmd_m_);
    // The vehicle loop re-sends the inner loop's latest command every tick; only a new one
    // (new stamp or new values) is a new command for the link.
    if (cmd_seq_ != 0 && cmd.t_s == cmd_.t_s && cmd.thrust_N == cmd_.thrust_N) return Status::kOk;
    cmd_ = cmd;
    ++cmd_seq_;
  }
  cmd_cv_.notify_all();
  return Status::kOk;
}

Status ExternalVehicle::step(double t_s, VehicleFeedback* out) noexcept {
  // Flight time 0 on the host clock: a step runs at or after its release, so the smallest
  // (now − t) seen is the closest to the executor's start.
  const double now = clock_();
  const double e = now - t_s;
  const double old = epoch_.load();
  const double epoch = std::isfinite(old) ? std::min(old, e) : e;
  epoch_.store(epoch);
  flight_t_.store(t_s);
  const double horizon = t_s + p_.max_future_stamp_s;

  SensorOutputs& s = out->sensors;
  s.has_imu = s.has_rotor_speed = s.has_odometry = false;
  // One sample per stream and step, the newest (as SimulatedVehicle does); older ones in the
  // same period are superseded.
  imu_.drain([&](const ImuSample& x) {
    ImuSample y = x;
    y.t_s = x.t_s - epoch;
    if (y.t_s > horizon) return static_cast<void>(++future_n_);
    if (!s.has_imu || y.t_s >= s.imu.t_s) s.imu = y, s.has_imu = true;
  });
  rpm_.drain([&](const RotorSpeedSample& x) {
    RotorSpeedSample y = x;
    y.t_s = x.t_s - epoch;
    if (y.t_s > horizon) return static_cast<void>(++future_n_);
    if (!s.has_rotor_speed || y.t_s >= s.rotor_speed.t_s) s.rotor_speed = y, s.has_rotor_speed = true;
  });
  odom_.drain([&](const OdometrySample& x) {
    OdometrySample y = x;
    y.t_s = x.t_s - epoch;
    if (y.t_s > horizon) return static_cast<void>(++future_n_);
    if (!s.has_odometry || y.t_s >= s.odometry.t_s) s.odometry = y, s.has_odometry = true;
  });

  out->has_scan = false;
  {
    std::lock_guard<std::mutex> lock(scan_m_);
    if (pending_fresh_) {
      pending_fresh_ = false;
      std::swap(pending_, scan_);  // swaps the buffers, allocates nothing
      scan_.t_s -= epoch;
      scan_.point_t_s.head(scan_.count).array() -= epoch;
      out->has_scan = scan_.t_s <= horizon;
      if (!out->has_scan) ++future_n_;
    }
  }
  out->has_truth = false;
  out->truth = VehicleState{};
  out->disturbance = TrueDisturbance{};
  out->clearance_m = kNaN;
  out->collided = collided_.load();  // what the vehicle reported; it has no contact geometry
  out->contact = CollisionReport{};
  if (!out->collided && touched_down_.load()) {
    out->collided = true;
    out->contact.collided = true;
    out->contact.normal_W = Vec3::UnitZ();
    out->contact.speed_m_s = touchdown_speed_.load();
  }
  return Status::kOk;
}

}  // namespace dapcf
