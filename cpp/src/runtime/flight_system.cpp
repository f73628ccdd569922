#include "dapcf/runtime/flight_system.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void LoopRates::validate() const {
  requirePositive("vehicle_hz", vehicle_hz);
  requirePositive("inner_hz", inner_hz);
  requirePositive("mpc_hz", mpc_hz);
  requirePositive("risk_hz", risk_hz);
  requirePositive("supervisor_hz", supervisor_hz);
  requirePositive("planner_hz", planner_hz);
  requirePositive("mapping_hz", mapping_hz);
  for (double r : {inner_hz, mpc_hz, risk_hz, supervisor_hz, planner_hz, mapping_hz})
    if (r > vehicle_hz) throw ConfigError("vehicle_hz", "must be the fastest loop rate");
}

void FaultParams::validate() const {
  requireFinite("planner_failure_after_s", planner_failure_after_s);
  requireFinite("odometry_nan_after_s", odometry_nan_after_s);
}

void FlightParams::validate() const {
  if (controller != ControllerKind::kMdnmpcIndi && controller != ControllerKind::kMdnmpc)
    throw ConfigError("controller", "must be mdnmpc-indi or mdnmpc");
  requireInRange("fixed_speed_m_s", fixed_speed_m_s, 0.05, 10.0);
  requireInRange("realtime_priority", realtime_priority, 0, 80);
  validateNested("rates", [&] { rates.validate(); });
  validateNested("vehicle", [&] { vehicle.validate(); });
  validateNested("sim", [&] { sim.validate(); });
  validateNested("observer", [&] { observer.validate(); });
  validateNested("indi", [&] { indi.validate(); });
  validateNested("mpc", [&] { mpc.validate(); });
  validateNested("fallback", [&] { fallback.validate(); });
  validateNested("speed", [&] { speed.validate(); });
  validateNested("planner", [&] { planner.validate(); });
  validateNested("map", [&] { map.validate(); });
  requireInRange("map_margin_m", map_margin_m, 0.0, 10.0);
  validateNested("geofence", [&] { geofence.validate(); });
  validateNested("mission", [&] { mission.validate(); });
  validateNested("faults", [&] { faults.validate(); });
  if (std::abs(sim.simulator.physics_rate_hz - rates.vehicle_hz) > 1e-9)
    throw ConfigError("rates.vehicle_hz", "must equal sim.simulator.physics_rate_hz (one physics step per IO period)");
}

// ---------------------------------------------------------------------------------------------
// Messages between loops (each written by exactly one loop).

namespace {

struct StateMsg {
  double t_s = kNaN;
  VehicleState state;          // estimate for the controllers
  bool valid = false;          // every stream fresh and finite
  double odometry_age_s = kNaN, imu_age_s = kNaN, rotor_speed_age_s = kNaN;
  bool odometry_nonfinite = false;
};

struct RateMsg {
  RateCommand rate;
  bool from_fallback = false;
  Status status = Status::kNotReady;
  double solve_ms = kNaN;
  int iterations = 0;
};

struct TruthMsg {
  double t_s = kNaN;
  VehicleState state;
  TrueDisturbance disturbance;
  double clearance_m = kNaN;
  bool collided = false;
  CollisionReport contact;
  bool has_truth = false;
};

struct PlannerMsg {
  std::shared_ptr<const PolynomialTrajectory> trajectory;
  PlannerEvent event = PlannerEvent::kNone;
  Status status = Status::kNotReady;
  bool reaches_goal = false;
  bool stop_and_hover = false;
  std::uint64_t plan_count = 0;
};

struct ActiveMsg {
  std::shared_ptr<const PolynomialTrajectory> trajectory;
  MissionPhase phase = MissionPhase::kTakeoff;
  bool planning = false;       // planner may run and its trajectory is followed
  bool use_fallback = false;   // MPC replaced by the geometric controller
  bool emergency = false;      // no odometry: level attitude, slow descent
  bool motors_off = false;
};

struct ScanW {
  double t_s = kNaN;
  Vec3 origin_W = nanVec3();
  Vec3 body_W = nanVec3();  // vehicle position at the scan
  Eigen::Matrix3Xd points_W;
  int count = 0;
};

BoundaryState boundaryOf(const FlatOutput& f) {
  BoundaryState b;
  b.p_W = f.p;
  b.v_W = f.v;
  b.a_W = f.a;
  return b;
}

}  // namespace

struct FlightSystem::Channels {
  SampleQueue<ImuSample> imu{64};
  SampleQueue<RotorSpeedSample> rpm{32};
  SampleQueue<OdometrySample> odom{16};
  Mailbox<std::shared_ptr<const ScanW>> scan;
  Mailbox<TruthMsg> truth;
  Mailbox<RotorCommand> rotor_cmd;
  Mailbox<DisturbanceEstimate> estimate;
  Mailbox<StateMsg> state;
  Mailbox<RateMsg> rate;
  Mailbox<SpeedLimit> vmax;
  Mailbox<PlannerMsg> planner;
  Mailbox<ActiveMsg> active;

  void registerAll(Executor& e) {
    for (Committable* c : std::initializer_list<Committable*>{&imu, &rpm, &odom, &scan, &truth, &rotor_cmd, &estimate,
                                                               &state, &rate, &vmax, &planner, &active})
      e.addChannel(c);
  }
};

// State owned by the loops (each block is touched by one loop only, except the map, which the
// mapping and planner loops share under map_m).
struct FlightSystem::Shared {
  // vehicle loop
  std::shared_ptr<VehicleInterface> vehicle;
  std::array<std::shared_ptr<ScanW>, 3> scan_pool;
  // LiDAR loop (built-in simulator): its own sensor model, fed by the true state
  std::unique_ptr<Lidar> lidar;
  LidarScan lidar_scan;
  // inner loop
  std::unique_ptr<Allocation> alloc;  // thrust ↔ rpm (set-up once, not per sample)
  std::unique_ptr<DualLoopObserver> observer;
  std::unique_ptr<IndiRateLoop> indi;
  std::unique_ptr<IndiRateLoop> passthrough;
  double last_imu_t = kNaN, last_rpm_t = kNaN, last_odom_t = kNaN;
  OdometrySample last_odom;
  Vec4 last_thrust_N = nanVec4();
  Vec3 last_gyro_B = nanVec3();
  Vec4 emergency_q = nanVec4();  // gyro-integrated attitude once odometry is lost
  bool odom_nonfinite = false;
  // mpc loop
  std::unique_ptr<Mdnmpc> mpc;
  std::unique_ptr<GeometricController> fallback;
  // risk loop
  std::unique_ptr<SpeedScheduler> scheduler;
  // planner loop
  std::unique_ptr<DisturbanceAwarePlanner> planner;
  bool planned = false;
  std::uint64_t map_revision_seen = 0;
  std::uint64_t plan_count = 0;
  std::shared_ptr<const PolynomialTrajectory> planner_traj;
  // mapping loop
  mutable std::mutex map_m;
  std::unique_ptr<OccupancyMap> map;
  std::unique_ptr<TunnelGeofence> fence;
  std::unique_ptr<GeofencedMap> fenced_map;
  const ObstacleMap& planningMap() const { return fenced_map ? static_cast<const ObstacleMap&>(*fenced_map) : *map; }
  std::uint64_t scan_seq_seen = 0;
  double last_map_snapshot_t = -1e9;
  // supervisor loop
  MissionPhase phase = MissionPhase::kTakeoff;
  double phase_since = 0.0;
  ActiveMsg active;
  std::uint64_t planner_seq_seen = 0;
  PlannerMsg planner_last;
  int mpc_fail_count = 0;
  bool done = false;
  bool collided = false;
  bool aborted = false;
  bool reached_goal = false;
  std::string end_reason;
  double hover_start = kNaN;
  int replans = 0;
};

FlightSystem::FlightSystem(std::shared_ptr<const World> world, const FlightParams& params)
    : world_(std::move(world)), p_(params) {
  if (!world_) throw ConfigError("world", "must not be null");
  p_.validate();
  if (p_.mission.kind == MissionKind::kTunnel) geometry_ = tunnelMissionGeometry(*world_, p_.mission);
  recorder_.reserve(static_cast<std::size_t>(p_.mission.max_duration_s * p_.rates.supervisor_hz) + 16);
}

FlightSystem::FlightSystem(std::shared_ptr<const World> world, const FlightParams& params,
                           std::shared_ptr<VehicleInterface> vehicle)
    : FlightSystem(std::move(world), params) {
  if (!vehicle) throw ConfigError("vehicle", "must not be null");
  external_vehicle_ = std::move(vehicle);
}

FlightSystem::~FlightSystem() {
  if (bg_.joinable()) {
    requestStop();
    bg_.join();
  }
}

void FlightSystem::setTrajectory(const PolynomialTrajectory& trajectory) {
  if (trajectory.empty()) throw ConfigError("trajectory", "must have at least one piece");
  user_trajectory_ = trajectory;
  const FlatOutput f0 = trajectory.sample(trajectory.startTime());
  geometry_.start_W = f0.p;
  geometry_.ground_start_W = f0.p;
  geometry_.goal_W = trajectory.sample(trajectory.endTime()).p;
  geometry_.yaw_rad = trajectory.yaw();
}

void FlightSystem::addEffect(std::shared_ptr<ExternalEffect> effect) {
  if (!effect) throw ConfigError("effect", "must not be null");
  extra_effects_.push_back(std::move(effect));
}

std::vector<Vec3> FlightSystem::mapPoints() const {
  if (!s_ || !s_->map) return {};
  std::lock_guard<std::mutex> lock(s_->map_m);
  return s_->map->occupiedCenters();
}

void FlightSystem::setPhase(double t, MissionPhase phase, const std::string& reason) {
  if (s_->phase == phase) return;
  recorder_.event(t, "supervisor", std::string(toString(s_->phase)) + " -> " + toString(phase) + ": " + reason);
  s_->phase = phase;
  s_->phase_since = t;
}

void FlightSystem::build() {
  if (p_.mission.kind == MissionKind::kTrajectory && user_trajectory_.empty())
    throw ConfigError("mission.kind", "trajectory missions need setTrajectory()");
  ch_ = std::make_unique<Channels>();
  s_ = std::make_unique<Shared>();
  const VehicleParams& v = p_.vehicle;

  VehicleState initial = VehicleState::hover(geometry_.ground_start_W, v.hoverThrustPerRotorN());
  initial.q_WB = quatFromRotationVector(Vec3(0.0, 0.0, geometry_.yaw_rad));
  if (external_vehicle_) {
    if (!extra_effects_.empty()) throw ConfigError("effects", "extra effects need the built-in simulator");
    s_->vehicle = external_vehicle_;
  } else {
    // The LiDAR runs in a loop of its own (its ray casts take milliseconds, far more than a
    // 1 kHz physics step), so the simulated vehicle itself gets none.
    SimulatedVehicleParams sp = p_.sim;
    sp.lidar_enabled = false;
    auto sim = std::make_shared<SimulatedVehicle>(world_, v, sp, initial);
    for (auto& e : extra_effects_) sim->addEffect(e);
    s_->vehicle = sim;
    if (p_.sim.lidar_enabled) {
      s_->lidar = std::make_unique<Lidar>(world_, p_.sim.lidar);
      s_->lidar->reset(p_.seed ^ 0x5bd1e995ULL, &s_->lidar_scan);
    }
  }
  s_->vehicle->reset(p_.seed);
  const int beams = std::max(p_.sim.lidar.horizontal_beams * p_.sim.lidar.vertical_beams, 1);
  for (auto& buf : s_->scan_pool) {
    buf = std::make_shared<ScanW>();
    buf->points_W.resize(3, beams);
  }

  s_->alloc = std::make_unique<Allocation>(v);
  s_->observer = std::make_unique<DualLoopObserver>(v, p_.observer);
  IndiParams indi = p_.indi;
  indi.mode = RateLoopMode::kIndi;
  s_->indi = std::make_unique<IndiRateLoop>(v, indi);
  indi.mode = RateLoopMode::kPassThrough;
  s_->passthrough = std::make_unique<IndiRateLoop>(v, indi);

  MdnmpcParams mpc = p_.mpc;
  if (p_.controller == ControllerKind::kMdnmpc) mpc.use_disturbance_estimate = false;
  s_->mpc = std::make_unique<Mdnmpc>(v, mpc);
  s_->fallback = std::make_unique<GeometricController>(v, p_.fallback);
  s_->scheduler = std::make_unique<SpeedScheduler>(p_.speed);
  s_->planner = std::make_unique<DisturbanceAwarePlanner>(p_.planner);
  OccupancyMapParams map = p_.map;
  if (p_.map_bounds_from_world) {
    const Aabb b = world_->bounds();
    Vec3 lo = b.min_m.cwiseMin(geometry_.ground_start_W).cwiseMin(geometry_.goal_W);
    Vec3 hi = b.max_m.cwiseMax(geometry_.start_W).cwiseMax(geometry_.goal_W);
    map.bounds_min_W = lo - Vec3::Constant(p_.map_margin_m);
    map.bounds_max_W = hi + Vec3::Constant(p_.map_margin_m);
    map.validate();
  }
  s_->map = std::make_unique<OccupancyMap>(map);
  if (p_.mission.kind == MissionKind::kTunnel && p_.geofence_enabled) {
    s_->fence = std::make_unique<TunnelGeofence>(world_, p_.geofence);
    s_->fenced_map = std::make_unique<GeofencedMap>(*s_->map, *s_->fence);
    if (p_.map_geofence_only) {
      const TunnelGeofence* fence = s_->fence.get();
      s_->map->setRegion([fence](const Vec3& q) { return fence->inside(q); });
    }
    for (const Vec3& q : {geometry_.ground_start_W, geometry_.start_W, geometry_.goal_W})
      if (!s_->fence->inside(q))
        throw ConfigError("geofence", "the mission's start or goal lies outside the tunnel geofence");
  }
  // The operator declares the volume around the take-off point clear (the LiDAR cannot see
  // below ±30° around itself); it must not touch the world's surfaces.
  {
    const double hw = p_.mission.initial_free_half_width_m;
    const Vec3 lo(geometry_.start_W.x() - hw, geometry_.start_W.y() - hw, geometry_.ground_z_m + 0.02);
    const Vec3 hi(geometry_.start_W.x() + hw, geometry_.start_W.y() + hw, geometry_.start_W.z() + hw);
    if (hw > 0.0) {
      for (int i = 0; i <= 8; ++i)
        for (int j = 0; j <= 8; ++j)
          for (int k = 0; k <= 8; ++k) {
            const Vec3 q = lo + (hi - lo).cwiseProduct(Vec3(i, j, k) / 8.0);
            if (world_->signedDistance(q) < 0.0)
              throw ConfigError("mission.initial_free_half_width_m",
                                "the declared clear volume at the start reaches into the world's surfaces");
          }
      s_->map->setBox(lo, hi, Occupancy::kFree);
    }
  }

  // The first trajectory: take-off (tunnel) or the user trajectory after a short settle.
  ActiveMsg a;
  if (p_.mission.kind == MissionKind::kTunnel) {
    const double climb = (geometry_.start_W - geometry_.ground_start_W).norm();
    const double T = std::max(1.0, 1.875 * climb / p_.mission.takeoff_speed_m_s);  // peak speed of a quintic: 1.875 × mean
    a.trajectory = std::make_shared<PolynomialTrajectory>(
        restToRest(geometry_.ground_start_W, geometry_.start_W, T, 0.0, geometry_.yaw_rad));
    a.phase = MissionPhase::kTakeoff;
  } else {
    a.trajectory = std::make_shared<PolynomialTrajectory>(user_trajectory_);
    a.phase = MissionPhase::kTrajectory;
  }
  s_->active = a;
  s_->phase = a.phase;
  ch_->active.reset(a);
  SpeedLimit vl;
  vl.t_s = 0.0;
  vl.v_max_m_s = p_.speed_policy == SpeedPolicy::kFixed ? p_.fixed_speed_m_s : p_.speed.v_nom_m_s;
  ch_->vmax.reset(vl);
  RotorCommand hover;
  hover.t_s = 0.0;
  hover.thrust_N = Vec4::Constant(v.hoverThrustPerRotorN());
  hover.rpm = s_->alloc->rpmFromThrust(hover.thrust_N);
  ch_->rotor_cmd.reset(hover);

  const double tick = 1.0 / p_.rates.vehicle_hz;
  exec_ = std::make_unique<Executor>(p_.clock, tick);
  ch_->registerAll(*exec_);
  // Phases keep the 10 Hz loops apart (mapping right after the scan, planning half a period
  // later) so they never run in the same lockstep tick.
  exec_->addLoop({"vehicle", p_.rates.vehicle_hz, 0.0, [this](double t) { vehicleStep(t); }});
  exec_->addLoop({"inner", p_.rates.inner_hz, 0.0, [this](double t) { innerStep(t); }});
  exec_->addLoop({"mpc", p_.rates.mpc_hz, 0.0, [this](double t) { mpcStep(t); }});
  exec_->addLoop({"risk", p_.rates.risk_hz, 0.0, [this](double t) { riskStep(t); }});
  exec_->addLoop({"supervisor", p_.rates.supervisor_hz, 0.0, [this](double t) { supervisorStep(t); }});
  exec_->addLoop({"planner", p_.rates.planner_hz, 0.5 / p_.rates.planner_hz, [this](double t) { plannerStep(t); }});
  if (s_->lidar)
    exec_->addLoop({"lidar", p_.sim.lidar.rate_hz, 0.0, [this](double t) { lidarStep(t); }});
  // Map updates take milliseconds: in lockstep they overlap the following ticks (on the other
  // core) and must be complete 40 ms after release, before the planner (phase 50 ms) reads the
  // map. The step writes no mailbox; the scan it reads changes only at the LiDAR ticks.
  LoopSpec mapping{"mapping", p_.rates.mapping_hz, 2.0 * tick, [this](double t) { mappingStep(t); }};
  mapping.budget_s = std::min(0.04, 0.4 / p_.rates.mapping_hz);
  exec_->addLoop(std::move(mapping));
  exec_->useRateMonotonicPriorities(p_.realtime_priority, 100.0);
  recorder_.event(0.0, "supervisor",
                  std::string("mission start: ") + (p_.mission.kind == MissionKind::kTunnel ? "tunnel " : "trajectory ") +
                      world_->name());
}

// --- vehicle I/O + physics, 1 kHz --------------------------------------------------------------
void FlightSystem::vehicleStep(double t) {
  const double tick = 1.0 / p_.rates.vehicle_hz;
  const RotorCommand cmd = ch_->rotor_cmd.read();
  s_->vehicle->sendRotorCommand(cmd);
  VehicleFeedback fb;
  s_->vehicle->step(t + tick, &fb);
  if (fb.sensors.has_imu) ch_->imu.push(fb.sensors.imu);
  if (fb.sensors.has_rotor_speed) ch_->rpm.push(fb.sensors.rotor_speed);
  if (fb.sensors.has_odometry) {
    OdometrySample o = fb.sensors.odometry;
    if (p_.faults.odometry_nan_after_s >= 0.0 && o.t_s >= p_.faults.odometry_nan_after_s) o.p_W.setConstant(kNaN);
    ch_->odom.push(o);
  }
  TruthMsg tr;
  tr.t_s = t + tick;
  tr.has_truth = fb.has_truth;
  tr.state = fb.truth;
  tr.disturbance = fb.disturbance;
  tr.clearance_m = fb.clearance_m;
  tr.collided = fb.collided;
  tr.contact = fb.contact;
  ch_->truth.write(tr);
  if (fb.has_scan) publishScan(s_->vehicle->lastScan());
}

// --- simulated LiDAR, 10 Hz --------------------------------------------------------------------
void FlightSystem::lidarStep(double t) {
  const TruthMsg truth = ch_->truth.read();
  if (!truth.has_truth || !truth.state.finite()) return;
  if (s_->lidar->scanNow(t, truth.state, &s_->lidar_scan) == Status::kOk) publishScan(s_->lidar_scan);
}

// Registers a body-frame scan with the estimated pose, as on the vehicle, and hands it to the
// mapping loop through a pool buffer that nobody else holds (use_count 1: only the pool).
void FlightSystem::publishScan(const LidarScan& scan) {
  const StateMsg est = ch_->state.read();
  if (!est.valid) return;
  for (auto& buf : s_->scan_pool) {
    if (buf.use_count() != 1) continue;
    const Mat3 R = rotationFromWxyz<double>(est.state.q_WB);
    buf->t_s = scan.t_s;
    buf->origin_W = est.state.p_W + R * p_.sim.lidar.mount_position_B;
    buf->body_W = est.state.p_W;
    buf->count = std::min<int>(scan.count, static_cast<int>(buf->points_W.cols()));
    for (int i = 0; i < buf->count; ++i) buf->points_W.col(i) = est.state.p_W + R * scan.points_B.col(i);
    ch_->scan.write(buf);
    return;
  }
}

// --- observers + inner INDI loop, 500 Hz --------------------------------------------------------
void FlightSystem::innerStep(double t) {
  Shared& s = *s_;
  ch_->imu.drain([&](const ImuSample& m) {
    if (s.observer->addImu(m) == Status::kOk) {
      s.last_imu_t = m.t_s;
      s.last_gyro_B = m.gyro_B;
    }
  });
  ch_->rpm.drain([&](const RotorSpeedSample& m) {
    if (s.observer->addRotorSpeed(m) == Status::kOk) {
      s.last_rpm_t = m.t_s;
      s.last_thrust_N = s.alloc->thrustFromRpm(m.rpm);
    }
  });
  ch_->odom.drain([&](const OdometrySample& m) {
    const bool finite = m.p_W.allFinite() && m.q_WB.allFinite() && m.v_W.allFinite() && m.w_B.allFinite();
    if (!finite) {
      s.odom_nonfinite = true;
      return;
    }
    if (s.observer->addOdometry(m) == Status::kOk) {
      s.last_odom_t = m.t_s;
      s.last_odom = m;
      s.odom_nonfinite = false;
    }
  });
  ObserverOutput obs;
  const Status os = s.observer->step(t, &obs);
  if (isUsable(os) || os == Status::kSaturated) ch_->estimate.write(obs.estimate);

  // State estimate for the controllers: odometry forward-predicted over its latency, attitude
  // and velocity propagated by the observer with the IMU, rates from the filter, rotor thrusts
  // from the ESC telemetry.
  StateMsg st;
  st.t_s = t;
  st.odometry_age_s = std::isfinite(s.last_odom_t) ? t - s.last_odom_t : kNaN;
  st.imu_age_s = std::isfinite(s.last_imu_t) ? t - s.last_imu_t : kNaN;
  st.rotor_speed_age_s = std::isfinite(s.last_rpm_t) ? t - s.last_rpm_t : kNaN;
  st.odometry_nonfinite = s.odom_nonfinite;
  if (std::isfinite(s.last_odom_t)) {
    st.state.p_W = s.last_odom.p_W + s.last_odom.v_W * (t - s.last_odom_t);
    st.state.q_WB = s.observer->attitude().allFinite() ? s.observer->attitude() : s.last_odom.q_WB;
    st.state.v_W = s.observer->velocity().allFinite() ? s.observer->velocity() : s.last_odom.v_W;
    st.state.w_B = obs.filtered.w_f_B.allFinite() ? obs.filtered.w_f_B : s.last_gyro_B;
    st.state.thrust_N = s.last_thrust_N;
  }
  const MissionParams& m = p_.mission;
  st.valid = st.state.finite() && !s.odom_nonfinite && st.odometry_age_s <= m.odometry_timeout_s &&
             st.imu_age_s <= m.imu_timeout_s && st.rotor_speed_age_s <= m.rotor_speed_timeout_s;
  ch_->state.write(st);

  const ActiveMsg active = ch_->active.read();
  RotorCommand out;
  if (active.motors_off) {
    out.t_s = t;
    out.thrust_N = Vec4::Constant(p_.vehicle.rotor_thrust_min_N);
    out.rpm = s.alloc->rpmFromThrust(out.thrust_N);
    ch_->rotor_cmd.write(out);
    return;
  }
  const RateMsg rate = ch_->rate.read();
  RateCommand rc = rate.rate;
  const bool fallback = rate.from_fallback;
  if (active.emergency) {
    // No position feedback, and the observers stop once odometry is gone: integrate the gyro
    // from the last attitude estimate, level the vehicle with a rate law folded into the rotor
    // thrusts (sent through the pass-through loop, which needs no filtered signals), sink.
    if (!s.emergency_q.allFinite())
      s.emergency_q = s.observer->attitude().allFinite() ? s.observer->attitude() : Vec4(1, 0, 0, 0);
    const Vec3 gyro = s.last_gyro_B.allFinite() ? s.last_gyro_B : Vec3::Zero();
    const double dt = 1.0 / p_.rates.inner_hz;
    s.emergency_q = quatMultiply(s.emergency_q, quatFromRotationVector(gyro * dt)).normalized();
    const Mat3 R = rotationFromWxyz<double>(s.emergency_q);
    // Rotating about e3 × (world up in B) turns the body z axis toward world up.
    const Vec3 level_axis = Vec3(0, 0, 1).cross(R.transpose() * Vec3(0, 0, 1));
    const GeometricControllerParams& g = p_.fallback;
    rc.t_s = t;
    rc.collective_thrust_N = m.emergency_descent_thrust_ratio * p_.vehicle.mass_kg * p_.vehicle.gravity_m_s2;
    rc.w_des_B = g.attitude_gain_1_s.cwiseProduct(level_axis);
    rc.w_des_B.z() = 0.0;
    rc.w_dot_des_B.setZero();
    const Vec3 J = p_.vehicle.inertia_kg_m2;
    const Vec3 tau = J.cwiseProduct(g.pass_through_rate_gain_1_s * (rc.w_des_B - gyro)) + gyro.cross(J.cwiseProduct(gyro));
    Vec4 wrench;
    wrench << rc.collective_thrust_N, tau;
    rc.thrust_ff_N = s.alloc->thrusts(wrench);
  }
  const bool pass = active.emergency || (p_.controller == ControllerKind::kMdnmpc && !fallback);
  const Status rs = pass ? s.passthrough->step(t, rc, obs.filtered, &out) : s.indi->step(t, rc, obs.filtered, &out);
  (void)rs;
  ch_->rotor_cmd.write(out);
}

// --- MDNMPC, 100 Hz --------------------------------------------------------------------------
void FlightSystem::mpcStep(double t) {
  const StateMsg st = ch_->state.read();
  const ActiveMsg active = ch_->active.read();
  if (!st.valid || !active.trajectory || active.emergency || active.motors_off) return;
  const DisturbanceEstimate est = ch_->estimate.read();
  RateMsg msg;
  if (active.use_fallback) {
    const FlatOutput ref = active.trajectory->sample(t);
    const Vec3 f = (p_.controller == ControllerKind::kMdnmpcIndi && est.f_ext_W.allFinite()) ? est.f_ext_W : Vec3::Zero();
    msg.status = s_->fallback->step(t, st.state, ref, f, &msg.rate);
    msg.from_fallback = true;
  } else {
    MdnmpcInput in;
    in.state = st.state;
    in.trajectory = active.trajectory.get();
    in.disturbance = est;
    if (!in.disturbance.f_ext_W.allFinite()) in.disturbance.f_ext_W.setZero();
    if (!in.disturbance.tau_ext_B.allFinite()) in.disturbance.tau_ext_B.setZero();
    MdnmpcOutput out;
    msg.status = s_->mpc->step(t, in, &out);
    msg.rate = out.rate;
    msg.solve_ms = out.solve_time_ms;
    msg.iterations = out.iterations;
  }
  ch_->rate.write(msg);
}

// --- disturbance risk → v_max, 100 Hz -----------------------------------------------------------
void FlightSystem::riskStep(double t) {
  SpeedLimit lim;
  if (p_.speed_policy == SpeedPolicy::kFixed) {
    lim.t_s = t;
    lim.v_max_m_s = p_.fixed_speed_m_s;
  } else {
    const DisturbanceEstimate est = ch_->estimate.read();
    const double peak = std::isfinite(est.peak_intensity) ? est.peak_intensity : 0.0;
    if (s_->scheduler->step(t, peak, &lim) != Status::kOk) return;
  }
  ch_->vmax.write(lim);
}

// --- planner, 10 Hz ------------------------------------------------------------------------------
void FlightSystem::plannerStep(double t) {
  Shared& s = *s_;
  const ActiveMsg active = ch_->active.read();
  if (!active.planning || !active.trajectory) return;
  const double v_max = ch_->vmax.read().v_max_m_s;
  const BoundaryState current = boundaryOf(active.trajectory->sample(t));
  PlannerOutput out;
  Status st;
  {
    std::lock_guard<std::mutex> lock(s.map_m);
    const std::uint64_t rev = s.map->revision();
    if (!s.planned) {
      st = s.planner->plan(t, current, geometry_.goal_W, v_max, s.planningMap(), &out);
      if (st == Status::kOk) s.planned = true;
    } else {
      st = s.planner->step(t, current, v_max, rev != s.map_revision_seen, s.planningMap(), &out);
    }
    s.map_revision_seen = rev;
  }
  const bool injected = p_.faults.planner_failure_after_s >= 0.0 && t >= p_.faults.planner_failure_after_s;
  PlannerMsg msg = ch_->planner.read();
  const bool new_traj = st == Status::kOk && (out.event == PlannerEvent::kPlanned ||
                                              out.event == PlannerEvent::kRetimed || out.event == PlannerEvent::kReplanned);
  if (new_traj && !injected) {
    s.planner_traj = std::make_shared<PolynomialTrajectory>(s.planner->trajectory());
    msg.trajectory = s.planner_traj;
    ++s.plan_count;
    PlanRecord rec;
    rec.t_s = t;
    rec.event = toString(out.event);
    rec.pieces = out.pieces;
    rec.duration_s = s.planner_traj->duration();
    rec.v_limit_m_s = v_max;
    for (double tau = s.planner_traj->startTime(); tau <= s.planner_traj->endTime(); tau += 0.05)
      rec.path_W.push_back(s.planner_traj->sample(tau).p);
    rec.via_points_W = s.planner->viaPoints();
    recorder_.plan(std::move(rec));
  }
  if (out.event != PlannerEvent::kNone)
    recorder_.event(t, "planner", std::string(toString(out.event)) + " (" + toString(st) + ", " +
                                        std::to_string(out.pieces) + " pieces)");
  msg.event = injected ? PlannerEvent::kStopAndHover : out.event;
  msg.status = injected ? Status::kInfeasible : st;
  msg.reaches_goal = out.reaches_goal;
  msg.stop_and_hover = injected || s.planner->stopAndHover();
  msg.plan_count = s.plan_count;
  ch_->planner.write(msg);
}

// --- mapping, LiDAR rate ------------------------------------------------------------------------
void FlightSystem::mappingStep(double t) {
  Shared& s = *s_;
  std::uint64_t seq = 0;
  const std::shared_ptr<const ScanW> scan = ch_->scan.read(&seq);
  if (!scan || seq == s.scan_seq_seen) return;
  s.scan_seq_seen = seq;
  std::lock_guard<std::mutex> lock(s.map_m);
  // The vehicle's own footprint is free (the LiDAR cannot see it), in the same map update.
  const double r = p_.vehicle.collision_radius_m / std::sqrt(2.0), h = 0.5 * p_.vehicle.collision_height_m;
  const Eigen::AlignedBox3d body(scan->body_W - Vec3(r, r, h), scan->body_W + Vec3(r, r, h));
  s.map->insertScan(scan->origin_W, scan->points_W.leftCols(scan->count), &body);
  if (t - s.last_map_snapshot_t >= 1.0) {
    s.last_map_snapshot_t = t;
    recorder_.map(MapRecord{t, s.map->occupiedCenters()});
  }
}

// --- supervisor, 100 Hz ------------------------------------------------------------------------
void FlightSystem::supervisorStep(double t) {
  Shared& s = *s_;
  const MissionParams& m = p_.mission;
  const StateMsg st = ch_->state.read();
  const TruthMsg truth = ch_->truth.read();
  ActiveMsg& a = s.active;
  const ActiveMsg before = a;
  auto finish = [&](bool aborted, const std::string& reason) {
    if (s.done) return;
    s.done = true;
    s.aborted = aborted;
    s.end_reason = reason;
    recorder_.event(t, "supervisor", (aborted ? "abort: " : "done: ") + reason);
    exec_->stop();
  };

  // Collisions end the flight at once (the simulator's contact report), except the floor meeting
  // a landing vehicle slowly: that is the touchdown, a little before the landing's end.
  const bool touchdown = truth.collided && s.phase == MissionPhase::kLand && truth.contact.normal_W.z() > 0.9 &&
                         truth.state.v_W.norm() <= m.touchdown_speed_m_s;
  if (touchdown && !s.done) {
    a.motors_off = true;
    setPhase(t, MissionPhase::kLanded, "touchdown (floor contact)");
    finish(false, s.reached_goal ? "mission complete" : "landed without reaching the goal");
  }
  if (truth.collided && !s.collided && !s.done) {
    s.collided = true;
    setPhase(t, MissionPhase::kAborted, "collision");
    a.motors_off = true;
    finish(true, "collision at (" + std::to_string(truth.contact.point_W.x()) + ", " +
                     std::to_string(truth.contact.point_W.y()) + ", " + std::to_string(truth.contact.point_W.z()) +
                     "), penetration " + std::to_string(truth.contact.penetration_m) + " m");
  }
  if (stop_requested_.load()) finish(true, "stop requested");
  if (t > m.max_duration_s) finish(true, "mission time limit " + std::to_string(m.max_duration_s) + " s");

  // Watchdogs: a stale or non-finite stream means the estimate cannot be trusted.
  if (!s.done && t > 0.1 && s.phase != MissionPhase::kEmergency) {
    std::string why;
    if (st.odometry_nonfinite) why = "odometry non-finite";
    else if (!(st.odometry_age_s <= m.odometry_timeout_s)) why = "odometry silent";
    else if (!(st.imu_age_s <= m.imu_timeout_s)) why = "IMU silent";
    else if (!(st.rotor_speed_age_s <= m.rotor_speed_timeout_s)) why = "rotor speed telemetry silent";
    if (!why.empty()) {
      recorder_.event(t, "watchdog", why);
      setPhase(t, MissionPhase::kEmergency, why);
      a.emergency = true;
      a.planning = false;
    }
  }

  // Controller health: consecutive unusable NMPC outputs → fallback controller.
  const RateMsg rate = ch_->rate.read();
  if (!a.use_fallback && !a.emergency) {
    if (rate.status == Status::kSolverFailed || rate.status == Status::kInvalidInput) ++s.mpc_fail_count;
    else if (isUsable(rate.status)) s.mpc_fail_count = 0;
    if (s.mpc_fail_count >= m.mpc_fail_limit) {
      a.use_fallback = true;
      recorder_.event(t, "supervisor", std::string("MDNMPC failing (") + toString(rate.status) + "): fallback controller");
    }
  }

  // Planner messages.
  const PlannerMsg pm = ch_->planner.read();
  if (pm.plan_count != s.planner_seq_seen && pm.trajectory && a.planning &&
      (s.phase == MissionPhase::kApproach || s.phase == MissionPhase::kTraverse || s.phase == MissionPhase::kExit)) {
    a.trajectory = pm.trajectory;
    s.planner_seq_seen = pm.plan_count;
    ++s.replans;
  }
  s.planner_last = pm;

  const Vec3 p = st.state.p_W;
  const bool have_state = st.valid;
  const double L = geometry_.tunnel_length_m;
  switch (s.phase) {
    case MissionPhase::kTakeoff:
      if (have_state && t >= a.trajectory->endTime() && (p - geometry_.start_W).norm() < m.settle_tolerance_m) {
        setPhase(t, MissionPhase::kApproach, "take-off complete");
        a.planning = true;  // keep the take-off end point as reference until the first plan
        a.trajectory = std::make_shared<PolynomialTrajectory>(holdAt(geometry_.start_W, t, 1e3, geometry_.yaw_rad));
      }
      break;
    case MissionPhase::kApproach:
    case MissionPhase::kTraverse:
    case MissionPhase::kExit: {
      if (pm.stop_and_hover && a.planning) {
        const Vec3 here = a.trajectory->sample(t).p;
        a.trajectory = std::make_shared<PolynomialTrajectory>(holdAt(here, t, 1e3, geometry_.yaw_rad));
        setPhase(t, MissionPhase::kHold, "planner: stop and hover");
        break;
      }
      const double s_now = have_state ? world_->project(p).s_m : kNaN;
      if (s.phase == MissionPhase::kApproach && s_now >= 0.0) setPhase(t, MissionPhase::kTraverse, "entered the tunnel");
      if (s.phase == MissionPhase::kTraverse && s_now >= L) setPhase(t, MissionPhase::kExit, "left the tunnel");
      if (have_state && pm.reaches_goal && a.trajectory && t >= a.trajectory->endTime() &&
          (p - geometry_.goal_W).norm() < m.goal_tolerance_m) {
        s.reached_goal = true;
        a.planning = false;
        a.trajectory = std::make_shared<PolynomialTrajectory>(holdAt(geometry_.goal_W, t, 1e3, geometry_.yaw_rad));
        setPhase(t, MissionPhase::kHover, "goal reached");
      }
      break;
    }
    case MissionPhase::kHold:
      if (!pm.stop_and_hover && pm.plan_count != s.planner_seq_seen) {
        setPhase(t, MissionPhase::kApproach, "planner recovered");
      } else if (t - s.phase_since > m.hold_timeout_s) {
        a.planning = false;
        const Vec3 here = a.trajectory->sample(t).p;
        Vec3 down = here;
        down.z() = geometry_.ground_z_m + 0.5 * p_.vehicle.collision_height_m + 0.03;
        a.trajectory = std::make_shared<PolynomialTrajectory>(
            restToRest(here, down, std::max(1.0, 1.875 * (here - down).norm() / m.land_speed_m_s), t, geometry_.yaw_rad));
        setPhase(t, MissionPhase::kLand, "hold timeout");
      }
      break;
    case MissionPhase::kHover:
      if (t - s.phase_since >= m.hover_time_s) {
        Vec3 down = geometry_.goal_W;
        down.z() = geometry_.ground_z_m + 0.5 * p_.vehicle.collision_height_m + 0.03;
        a.trajectory = std::make_shared<PolynomialTrajectory>(restToRest(
            geometry_.goal_W, down, std::max(1.0, 1.875 * (geometry_.goal_W - down).norm() / m.land_speed_m_s), t,
            geometry_.yaw_rad));
        setPhase(t, MissionPhase::kLand, "hover complete");
      }
      break;
    case MissionPhase::kLand:
      if (t >= a.trajectory->endTime() + 0.5) {
        a.motors_off = true;
        setPhase(t, MissionPhase::kLanded, "touchdown");
        finish(false, s.reached_goal ? "mission complete" : "landed without reaching the goal");
      }
      break;
    case MissionPhase::kTrajectory:
      if (t >= a.trajectory->endTime() + m.hover_time_s) {
        s.reached_goal = have_state && (p - geometry_.goal_W).norm() < m.goal_tolerance_m;
        finish(false, "trajectory complete");
      }
      break;
    case MissionPhase::kEmergency:
      if (t - s.phase_since > 3.0) finish(true, "emergency descent: odometry lost");
      break;
    case MissionPhase::kLanded:
    case MissionPhase::kAborted:
      break;
  }

  // Imminent collision (map distance at the estimated position) or geofence breach → stop.
  if (have_state && !s.done && (s.phase == MissionPhase::kApproach || s.phase == MissionPhase::kTraverse ||
                                s.phase == MissionPhase::kExit)) {
    const Aabb b = world_->bounds();
    const double gm = m.geofence_margin_m;
    const bool outside = s.fence ? s.fence->slack(p) < -gm
                                 : (p.array() < b.min_m.array() - gm).any() || (p.array() > b.max_m.array() + gm).any();
    if (outside) {
      a.planning = false;
      a.trajectory = std::make_shared<PolynomialTrajectory>(holdAt(p, t, 1e3, geometry_.yaw_rad));
      setPhase(t, MissionPhase::kHold, "geofence breach");
    }
  }

  if (a.trajectory != before.trajectory || a.phase != s.phase || a.planning != before.planning ||
      a.use_fallback != before.use_fallback || a.emergency != before.emergency || a.motors_off != before.motors_off) {
    a.phase = s.phase;
    ch_->active.write(a);
  }

  // Telemetry at the supervisor rate.
  TelemetryRecord r;
  r.t_s = t;
  r.phase = static_cast<int>(s.phase);
  if (truth.has_truth) {
    r.p_true = truth.state.p_W;
    r.v_true = truth.state.v_W;
    r.w_true = truth.state.w_B;
    r.q_true = truth.state.q_WB;
    r.f_true_W = truth.disturbance.force_W;
    r.tau_true_B = truth.disturbance.torque_B;
    r.clearance_m = truth.clearance_m;
    if (world_->hasTunnel()) r.tunnel_s_m = world_->project(truth.state.p_W).s_m;
  } else if (world_->hasTunnel() && st.state.p_W.allFinite()) {
    // A vehicle without ground truth (MAVLink): tunnel progress from the estimate.
    r.tunnel_s_m = world_->project(st.state.p_W).s_m;
  }
  r.p_est = st.state.p_W;
  r.v_est = st.state.v_W;
  r.q_est = st.state.q_WB;
  if (a.trajectory) {
    const FlatOutput f = a.trajectory->sample(t);
    r.p_ref = f.p;
    r.v_ref = f.v;
    r.a_ref = f.a;
  }
  const DisturbanceEstimate est = ch_->estimate.read();
  r.f_hat_W = est.f_ext_W;
  r.tau_hat_B = est.tau_ext_B;
  r.intensity = est.intensity;
  r.peak_intensity = est.peak_intensity;
  r.v_max_m_s = ch_->vmax.read().v_max_m_s;
  const RotorCommand rc = ch_->rotor_cmd.read();
  r.thrust_cmd_N = rc.thrust_N;
  r.rpm_cmd = rc.rpm;
  r.w_des_B = rate.rate.w_des_B;
  r.collective_N = rate.rate.collective_thrust_N;
  r.mpc_solve_ms = rate.solve_ms;
  r.mpc_status = static_cast<int>(rate.status);
  r.mpc_iterations = rate.iterations;
  r.controller = rate.from_fallback ? 1 : 0;
  recorder_.telemetry(r);
}

// ---------------------------------------------------------------------------------------------

FlightSummary FlightSystem::run() {
  build();
  FlightSummary summary;
  try {
    exec_->run(p_.mission.max_duration_s + 1.0);
  } catch (const std::exception& e) {
    recorder_.event(exec_->simulatedSeconds(), "runtime", std::string("loop failure: ") + e.what());
    s_->aborted = true;
    s_->done = true;
    s_->end_reason = std::string("loop failure: ") + e.what();
  }
  if (!s_->done) {
    s_->done = true;
    s_->aborted = true;
    s_->end_reason = stop_requested_.load() ? "stop requested" : "mission time limit";
  }
  return summarize();
}

void FlightSystem::start() {
  if (bg_.joinable()) throw ConfigError("flight", "already started");
  finished_.store(false);
  bg_ = std::thread([this] {
    try {
      result_ = run();
    } catch (...) {
      bg_error_ = std::current_exception();
    }
    finished_.store(true);
  });
}

FlightSummary FlightSystem::wait() {
  if (bg_.joinable()) bg_.join();
  if (bg_error_) std::rethrow_exception(bg_error_);
  return result_;
}

FlightSummary FlightSystem::summarize() {
  FlightSummary out;
  const Shared& s = *s_;
  out.collided = s.collided;
  out.aborted = s.aborted;
  out.reached_goal = s.reached_goal;
  out.reason = s.end_reason;
  out.success = !s.collided && !s.aborted && s.reached_goal;
  out.replans = s.replans;
  out.flight_time_s = exec_->simulatedSeconds();
  out.wall_time_s = exec_->wallSeconds();
  out.realtime_factor = out.wall_time_s > 0.0 ? out.flight_time_s / out.wall_time_s : kNaN;
  for (int i = 0; i < exec_->numLoops(); ++i) {
    const LoopStats ls = exec_->stats(i);
    LoopSummary l;
    l.name = exec_->loopName(i);
    l.steps = ls.steps;
    l.deadline_misses = ls.deadline_misses;
    l.mean_latency_ms = 1e3 * ls.meanLatency();
    l.max_latency_ms = 1e3 * ls.max_latency_s;
    out.deadline_misses += ls.deadline_misses;
    out.loops.push_back(l);
  }
  const std::vector<TelemetryRecord> tel = recorder_.telemetryHistory();
  double err2 = 0.0, max_err = 0.0, max_verr = 0.0, min_clear = kNaN;
  int n_err = 0;
  double t_in = kNaN, t_out = kNaN, d_sum = 0.0, v_sum = 0.0, v_max = 0.0;
  int n_tr = 0;
  const double L = geometry_.tunnel_length_m;
  const bool tunnel = p_.mission.kind == MissionKind::kTunnel;
  const double t_traj0 = user_trajectory_.empty() ? kNaN : user_trajectory_.startTime();
  const double t_traj1 = user_trajectory_.empty() ? kNaN : user_trajectory_.endTime();
  for (const TelemetryRecord& r : tel) {
    if (std::isfinite(r.clearance_m)) min_clear = std::isfinite(min_clear) ? std::min(min_clear, r.clearance_m) : r.clearance_m;
    const auto phase = static_cast<MissionPhase>(r.phase);
    const bool airborne = phase != MissionPhase::kLanded && phase != MissionPhase::kAborted && phase != MissionPhase::kEmergency;
    const bool tracked = tunnel ? airborne : (r.t_s >= t_traj0 && r.t_s <= t_traj1);
    if (tracked && r.p_true.allFinite() && r.p_ref.allFinite()) {
      const double e = (r.p_true - r.p_ref).norm();
      err2 += e * e;
      max_err = std::max(max_err, e);
      if (r.v_ref.allFinite()) max_verr = std::max(max_verr, (r.v_true - r.v_ref).norm());
      ++n_err;
    }
    const bool in_segment = tunnel ? (std::isfinite(r.tunnel_s_m) && r.tunnel_s_m >= 0.0 && r.tunnel_s_m <= L &&
                                      std::isnan(t_out))
                                   : tracked;
    if (tunnel && std::isnan(t_in) && std::isfinite(r.tunnel_s_m) && r.tunnel_s_m >= 0.0) t_in = r.t_s;
    if (tunnel && std::isfinite(t_in) && std::isnan(t_out) && std::isfinite(r.tunnel_s_m) && r.tunnel_s_m >= L) t_out = r.t_s;
    if (in_segment && r.v_true.allFinite()) {
      const double sp = r.v_true.norm();
      v_sum += sp;
      v_max = std::max(v_max, sp);
      if (std::isfinite(r.intensity)) d_sum += r.intensity;
      ++n_tr;
    }
  }
  out.min_clearance_m = min_clear;
  if (n_err > 0) {
    out.tracking_rmse_m = std::sqrt(err2 / n_err);
    out.max_tracking_error_m = max_err;
    out.max_velocity_error_m_s = max_verr;
  }
  if (n_tr > 0) {
    out.avg_speed_m_s = v_sum / n_tr;
    out.max_speed_m_s = v_max;
    out.avg_disturbance = d_sum / n_tr;
  }
  out.duration_s = tunnel ? (std::isfinite(t_out) ? t_out - t_in : kNaN) : (t_traj1 - t_traj0);
  if (tunnel && std::isnan(t_out)) out.success = false;
  return out;
}

}  // namespace dapcf
