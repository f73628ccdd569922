#include "dapcf/runtime/simulated_vehicle.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

FlightSite siteOf(const World& world) {
  FlightSite site;
  site.name = world.name();
  site.corridor = world.sharedCorridor();
  site.bounds_min_W = world.bounds().min_m;
  site.bounds_max_W = world.bounds().max_m;
  return site;
}

void requireClear(const World& world, const Eigen::AlignedBox3d& box, const std::string& field) {
  const Vec3 lo = box.min(), hi = box.max();
  for (int i = 0; i <= 8; ++i)
    for (int j = 0; j <= 8; ++j)
      for (int k = 0; k <= 8; ++k) {
        const Vec3 q = lo + (hi - lo).cwiseProduct(Vec3(i, j, k) / 8.0);
        if (world.signedDistance(q) < 0.0)
          throw ConfigError(field, "the declared clear volume at the start reaches into the world's surfaces");
      }
}

void requireClearWhere(const World& world, const Eigen::AlignedBox3d& box, const std::function<bool(const Vec3&)>& inside,
                       const std::string& field) {
  const Vec3 lo = box.min(), hi = box.max();
  const double step = 0.05;
  for (double x = lo.x(); x <= hi.x() + 1e-9; x += step)
    for (double y = lo.y(); y <= hi.y() + 1e-9; y += step)
      for (double z = lo.z(); z <= hi.z() + 1e-9; z += step) {
        const Vec3 q(x, y, z);
        if (inside(q) && world.signedDistance(q) < 0.0)
          throw ConfigError(field, "the declared clear volume reaches into the world's surfaces");
      }
}

void SimulatedVehicleParams::validate() const {
  validateNested("simulator", [&] { simulator.validate(); });
  validateNested("aero", [&] { aero.validate(); });
  validateNested("lidar", [&] { lidar.validate(); });
  validateNested("collision", [&] { collision.validate(); });
  validateNested("lio", [&] { lio.validate(); });
  if (odometry_source == OdometrySource::kLio && !lidar_enabled)
    throw ConfigError("odometry_source", "lio needs the LiDAR (lidar_enabled: true)");
}

namespace {
// Physics steps over one LiDAR frame plus 50 ms of slack for a late LiDAR loop.
std::size_t historyCapacity(const SimulatedVehicleParams& p) {
  return static_cast<std::size_t>(std::ceil((1.0 / p.lidar.frameRateHz() + 0.05) * p.simulator.physics_rate_hz)) + 4;
}
}  // namespace

SimulatedVehicle::SimulatedVehicle(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                                   const SimulatedVehicleParams& params, const VehicleState& initial,
                                   LidarStepping lidar_stepping)
    : world_(std::move(world)),
      p_(params),
      sim_(vehicle, params.simulator),
      collision_(world_, vehicle, params.collision),
      initial_(initial),
      lidar_stepping_(lidar_stepping),
      history_(historyCapacity(params)),
      window_(historyCapacity(params)) {
  if (!world_) throw ConfigError("world", "must not be null");
  p_.validate();
  if (p_.odometry_source == OdometrySource::kLio) lio_ = std::make_unique<LioOdometry>(p_.lio);
  if (p_.aero_enabled) {
    aero_ = std::make_shared<AerodynamicEffect>(world_, vehicle, p_.aero);
    sim_.addEffect(aero_);
  }
  if (p_.lidar_enabled) lidar_ = std::make_unique<Lidar>(world_, p_.lidar);
}

void SimulatedVehicle::addEffect(std::shared_ptr<ExternalEffect> effect) { sim_.addEffect(std::move(effect)); }

void SimulatedVehicle::reset(std::uint64_t seed) {
  sim_.reset(initial_, seed);
  collision_.reset();
  if (lidar_) lidar_->reset(seed ^ 0x5bd1e995ULL, &scan_);
  if (lio_) {
    std::lock_guard<std::mutex> lock(lio_m_);
    lio_->reset(seed ^ 0x27d4eb2fULL);
  }
  {
    std::lock_guard<std::mutex> lock(history_m_);
    history_.clear();
  }
  next_scan_s_ = 0.0;
  recordTruth();
}

void SimulatedVehicle::recordTruth() noexcept {
  if (!lidar_ || p_.lidar.model != LidarModel::kMid360) return;
  std::lock_guard<std::mutex> lock(history_m_);
  history_.push(sim_.time(), sim_.state());
}

Status SimulatedVehicle::sendRotorCommand(const RotorCommand& cmd) noexcept {
  return sim_.setRotorCommand(cmd.thrust_N);
}

Status SimulatedVehicle::step(double t_s, VehicleFeedback* out) noexcept {
  // The simulator advances in physics steps until it reaches t_s (one step at 1 kHz).
  Status status = Status::kOk;
  out->sensors.has_imu = out->sensors.has_rotor_speed = out->sensors.has_odometry = false;
  SensorOutputs s;
  while (sim_.time() + 0.5 * sim_.dt() < t_s) {
    const Status st = sim_.step(&s);
    if (st != Status::kOk) status = st;
    // A step that fails does not advance time: report it instead of trying forever.
    if (st == Status::kInvalidInput || st == Status::kSolverFailed) return st;
    recordTruth();
    // Keep the newest sample of each stream (one physics step per IO period by default).
    if (s.has_imu) out->sensors.has_imu = true, out->sensors.imu = s.imu;
    if (s.has_rotor_speed) out->sensors.has_rotor_speed = true, out->sensors.rotor_speed = s.rotor_speed;
    if (lio_) {
      std::lock_guard<std::mutex> lock(lio_m_);
      if (lio_->poll(sim_.time(), &s.odometry)) out->sensors.has_odometry = true, out->sensors.odometry = s.odometry;
    } else if (s.has_odometry) {
      out->sensors.has_odometry = true, out->sensors.odometry = s.odometry;
    }
  }
  out->has_truth = true;
  out->truth = sim_.state();
  out->disturbance = sim_.trueDisturbance();
  collision_.step(sim_.time(), out->truth, &out->contact);
  out->clearance_m = collision_.lastClearance();
  out->collided = collision_.collided();
  out->has_scan = false;
  if (lidar_ && lidar_stepping_ == LidarStepping::kInStep && sim_.time() + 1e-9 >= next_scan_s_) {
    // On the frame grid, as Lidar::step keeps it, so a late call does not drift later frames.
    const double period = 1.0 / p_.lidar.frameRateHz();
    next_scan_s_ = std::max(next_scan_s_ + period, std::floor(sim_.time() / period + 1e-9) * period + period);
    if (takeScan(sim_.time(), out->truth, &scan_) == Status::kOk) out->has_scan = true;
  }
  return status;
}

int SimulatedVehicle::maxScanPoints() const { return p_.lidar_enabled ? std::max(p_.lidar.maxPoints(), 1) : 1; }

double SimulatedVehicle::scanLoopRateHz() const {
  return lidar_ && lidar_stepping_ == LidarStepping::kOwnLoop ? p_.lidar.frameRateHz() : 0.0;
}

Status SimulatedVehicle::scanAt(double t_s, const VehicleState& truth, LidarScan* out) noexcept {
  if (!lidar_ || lidar_stepping_ != LidarStepping::kOwnLoop) return Status::kNotReady;
  return takeScan(t_s, truth, out);
}

// A Mid-360 frame ending at t_s from the true states over it (the spinning preset's scan is
// instantaneous, from `truth`), then the LIO's sample of it. `truth` (the state at t_s) ends the
// window when the physics has not yet recorded t_s (a LiDAR loop running ahead in real time).
Status SimulatedVehicle::takeScan(double t_s, const VehicleState& truth, LidarScan* out) noexcept {
  Status st = Status::kOk;
  VehicleState end = truth;
  if (p_.lidar.model == LidarModel::kMid360) {
    {
      std::lock_guard<std::mutex> lock(history_m_);
      window_.copyWindow(history_, t_s - 1.0 / p_.lidar.frameRateHz(), t_s);
    }
    if (window_.size() == 0 || window_.newestTime() < t_s - 1e-9) window_.push(t_s, truth);
    st = lidar_->scanSweep(t_s, window_, out);
    if (st == Status::kOk && !window_.at(t_s, &end)) st = Status::kInvalidInput;
  } else {
    st = lidar_->scanNow(t_s, truth, out);
  }
  if (st != Status::kOk || !lio_) return st;
  std::lock_guard<std::mutex> lock(lio_m_);
  return lio_->addFrame(t_s, lidar_->lastNormalsW(), lidar_->lastRangeSigma(), out->count, end);
}

}  // namespace dapcf
