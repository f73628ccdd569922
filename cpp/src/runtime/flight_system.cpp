#include "dapcf/runtime/flight_system.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/estimation/state_estimator.hpp"
#include "dapcf/planning/passage_probe.hpp"
#include "dapcf/sim/external_effect.hpp"
#include "flight_channels.hpp"

namespace dapcf {

FlightSystem::FlightSystem(std::shared_ptr<const World> world, const FlightParams& params)
    : world_(std::move(world)), p_(params) {
  if (!world_) throw ConfigError("world", "must not be null");
  site_ = siteOf(*world_);
  p_.validate();
  if (p_.mission.kind == MissionKind::kTunnel) {
    if (!site_.corridor) throw ConfigError("mission.kind", "tunnel missions need a tunnel world");
    geometry_ = tunnelMissionGeometry(*site_.corridor, p_.mission);
  }
  recorder_.reserve(static_cast<std::size_t>(p_.mission.max_duration_s * p_.rates.supervisor_hz) + 16);
}

FlightSystem::FlightSystem(const FlightSite& site, const FlightParams& params, std::shared_ptr<VehicleInterface> vehicle)
    : site_(site), p_(params), external_vehicle_(std::move(vehicle)) {
  if (!external_vehicle_) throw ConfigError("vehicle", "must not be null");
  if (!(site_.bounds_min_W.allFinite() && site_.bounds_max_W.allFinite()))
    throw ConfigError("site", "needs finite bounds");
  p_.validate();
  if (p_.mission.kind == MissionKind::kTunnel) {
    if (!site_.corridor) throw ConfigError("mission.kind", "tunnel missions need a site corridor (a tunnel file)");
    geometry_ = tunnelMissionGeometry(*site_.corridor, p_.mission);
  }
  recorder_.reserve(static_cast<std::size_t>(p_.mission.max_duration_s * p_.rates.supervisor_hz) + 16);
}

FlightSystem::FlightSystem(std::shared_ptr<const World> world, const FlightParams& params,
                           std::shared_ptr<VehicleInterface> vehicle)
    : FlightSystem(world ? siteOf(*world) : FlightSite{}, params, std::move(vehicle)) {}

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

void FlightSystem::build() {
  if (p_.mission.kind == MissionKind::kTrajectory && user_trajectory_.empty())
    throw ConfigError("mission.kind", "trajectory missions need setTrajectory()");
  ch_ = std::make_unique<FlightChannels>();
  s_ = std::make_unique<FlightLoopState>();
  const VehicleParams& v = p_.vehicle;

  VehicleState initial = VehicleState::hover(geometry_.ground_start_W, v.hoverThrustPerRotorN());
  initial.q_WB = quatFromRotationVector(Vec3(0.0, 0.0, geometry_.yaw_rad));
  if (external_vehicle_) {
    if (!extra_effects_.empty()) throw ConfigError("effects", "extra effects need the built-in simulator");
    s_->vehicle = external_vehicle_;
  } else {
    auto sim = std::make_shared<SimulatedVehicle>(world_, v, p_.sim, initial, LidarStepping::kOwnLoop);
    for (auto& e : extra_effects_) sim->addEffect(e);
    if (p_.faults.rotor_loss_after_s >= 0.0)
      sim->addEffect(std::make_shared<RotorLossEffect>(p_.faults.rotor_loss_index, p_.faults.rotor_loss_thrust_ratio,
                                                       p_.faults.rotor_loss_after_s));
    s_->vehicle = sim;
  }
  s_->vehicle->reset(p_.seed);
  const int points = std::max(s_->vehicle->maxScanPoints(), 1);
  s_->lidar_scan.points_B.resize(3, points);
  s_->lidar_scan.ranges_m.resize(points);
  s_->lidar_scan.point_t_s.resize(points);
  for (auto& buf : s_->scan_pool) {
    buf = std::make_shared<ScanW>();
    buf->points_W.resize(3, points);
  }

  s_->alloc = std::make_unique<Allocation>(v);
  s_->observer = std::make_unique<DualLoopObserver>(v, p_.observer);
  s_->estimator = std::make_unique<StateEstimator>(v, p_.estimator, p_.eskf);
  // Poses over the last 0.5 s (a 100 ms frame plus any latency, with margin: chosen); a scan's
  // newest points may be up to 10 ms (5 inner periods) newer than the newest pose (chosen).
  const auto pose_capacity = static_cast<std::size_t>(std::ceil(0.5 * p_.rates.inner_hz)) + 8;
  s_->pose_log = std::make_unique<PoseHistory>(pose_capacity, 0.0);
  s_->scan_poses = std::make_unique<PoseHistory>(pose_capacity, 0.01);
  IndiParams indi = p_.indi;
  indi.mode = RateLoopMode::kIndi;
  s_->indi = std::make_unique<IndiRateLoop>(v, indi);
  indi.mode = RateLoopMode::kPassThrough;
  s_->passthrough = std::make_unique<IndiRateLoop>(v, indi);
  s_->emergency = std::make_unique<EmergencyDescent>(v, p_.emergency);

  buildControllers();
  s_->scheduler = std::make_unique<SpeedScheduler>(p_.speed);
  s_->planner = std::make_unique<DisturbanceAwarePlanner>(p_.planner);
  GoalArea goal_area;
  const Eigen::AlignedBox3d clear = buildFlightMap(*s_, p_, geometry_, site_, &goal_area);
  if (world_ && !clear.isEmpty()) requireClear(*world_, clear, "mission.initial_free_half_width_m");
  if (world_ && !goal_area.empty())
    requireClearWhere(*world_, Eigen::AlignedBox3d(goal_area.boundsMin(), goal_area.boundsMax()),
                      [&goal_area](const Vec3& q) { return goal_area.contains(q); }, "mission.goal_free_half_width_m");

  // The first trajectory: take-off (tunnel) or the user trajectory after a short settle.
  std::shared_ptr<const PolynomialTrajectory> first;
  MissionPhase phase = MissionPhase::kTakeoff;
  if (p_.mission.kind == MissionKind::kTunnel) {
    const double climb = (geometry_.start_W - geometry_.ground_start_W).norm();
    first = std::make_shared<PolynomialTrajectory>(restToRest(geometry_.ground_start_W, geometry_.start_W,
                                                              restToRestDuration(climb, p_.mission.takeoff_speed_m_s, 1.0),
                                                              0.0, geometry_.yaw_rad));
  } else {
    first = std::make_shared<PolynomialTrajectory>(user_trajectory_);
    phase = MissionPhase::kTrajectory;
  }
  s_->supervisor = std::make_unique<Supervisor>(p_.mission, geometry_, v.collision_radius_m, v.collision_height_m);
  s_->supervisor->reset(first, phase);
  ch_->active.reset(activeFrom(s_->supervisor->decision()));
  SpeedLimit vl;
  vl.t_s = 0.0;
  vl.v_max_m_s = p_.speed_policy == SpeedPolicy::kFixed ? p_.fixed_speed_m_s : p_.speed.v_nom_m_s;
  ch_->vmax.reset(vl);
  RotorCommand hover;
  hover.t_s = 0.0;
  hover.thrust_N = Vec4::Constant(v.hoverThrustPerRotorN());
  hover.rpm = s_->alloc->rpmFromThrust(hover.thrust_N);
  ch_->rotor_cmd.reset(hover);
  addLoops();
  recorder_.event(0.0, "supervisor",
                  std::string("mission start: ") + (p_.mission.kind == MissionKind::kTunnel ? "tunnel " : "trajectory ") +
                      site_.name);
}

void FlightSystem::addLoops() {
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
  const double scan_hz = s_->vehicle->scanLoopRateHz();
  if (scan_hz > 0.0) exec_->addLoop({"lidar", scan_hz, 0.0, [this](double t) { lidarStep(t); }});
  // Map updates take milliseconds: in lockstep they overlap the following ticks (on the other
  // core) and must be complete 40 ms after release, before the planner (phase 50 ms) reads the
  // map. The step writes no mailbox; the scan it reads changes only at the LiDAR ticks.
  LoopSpec mapping{"mapping", p_.rates.mapping_hz, 2.0 * tick, [this](double t) { mappingStep(t); }};
  mapping.budget_s = std::min(0.04, 0.4 / p_.rates.mapping_hz);
  exec_->addLoop(std::move(mapping));
  exec_->useRateMonotonicPriorities(p_.realtime_priority, 100.0);
}

// --- vehicle I/O + physics, 1 kHz --------------------------------------------------------------
void FlightSystem::vehicleStep(double t) {
  const double tick = 1.0 / p_.rates.vehicle_hz;
  const RotorCommand cmd = ch_->rotor_cmd.read();
  TruthMsg tr;
  tr.vehicle_status = s_->vehicle->sendRotorCommand(cmd);
  VehicleFeedback fb;
  const Status step = s_->vehicle->step(t + tick, &fb);
  if (step != Status::kOk) tr.vehicle_status = step;
  const FaultParams& f = p_.faults;
  if (fb.sensors.has_imu) {
    ImuSample m = fb.sensors.imu;
    if (FaultParams::on(f.imu_saturation_after_s, f.imu_saturation_duration_s, m.t_s)) {
      // Each axis at the rail its true reading points to.
      for (int i = 0; i < 3; ++i) {
        m.specific_force_B[i] = std::copysign(p_.mission.imu_accel_range_m_s2, m.specific_force_B[i]);
        m.gyro_B[i] = std::copysign(p_.mission.imu_gyro_range_rad_s, m.gyro_B[i]);
      }
    }
    ch_->imu.push(m);
  }
  if (fb.sensors.has_rotor_speed) ch_->rpm.push(fb.sensors.rotor_speed);
  if (fb.sensors.has_odometry) {
    OdometrySample o = fb.sensors.odometry;
    if (FaultParams::on(f.odometry_nan_after_s, f.odometry_nan_duration_s, o.t_s)) o.p_W.setConstant(kNaN);
    if (f.odometry_jump_after_s >= 0.0 && o.t_s >= f.odometry_jump_after_s) o.p_W += f.odometry_jump_m;
    ch_->odom.push(o);
  }
  tr.t_s = t + tick;
  tr.has_truth = fb.has_truth;
  tr.state = fb.truth;
  tr.disturbance = fb.disturbance;
  tr.clearance_m = fb.clearance_m;
  tr.collided = fb.collided;
  tr.contact = fb.contact;
  ch_->truth.write(tr);
  if (fb.has_scan && !lidarBlackout(t)) publishScan(s_->vehicle->lastScan());
}

bool FlightSystem::lidarBlackout(double t) const {
  return FaultParams::on(p_.faults.lidar_blackout_after_s, p_.faults.lidar_blackout_duration_s, t);
}

// --- LiDAR on its own loop (simulated vehicles), its rate --------------------------------------
void FlightSystem::lidarStep(double t) {
  const TruthMsg truth = ch_->truth.read();
  if (!truth.has_truth || !truth.state.finite() || lidarBlackout(t)) return;
  if (s_->vehicle->scanAt(t, truth.state, &s_->lidar_scan) == Status::kOk) publishScan(s_->lidar_scan);
}

// Registers a body-frame scan with the estimated poses, as on the vehicle: each point by the
// pose at its own time (deskewing), the sensor origin and the body at the frame's end. Hands it
// to the mapping loop through a pool buffer that nobody else holds (use_count 1: only the pool).
void FlightSystem::publishScan(const LidarScan& scan) {
  PoseHistory& poses = *s_->scan_poses;
  ch_->poses.drain([&](const StampedPose& x) { poses.insert(x); });
  if (!ch_->state.read().valid) return;
  Vec3 p_end;
  Mat3 R_end;
  if (poses.at(scan.t_s, &p_end, &R_end) != Status::kOk) return;
  for (auto& buf : s_->scan_pool) {
    if (buf.use_count() != 1) continue;
    // The pool is sized by maxScanPoints(): a larger scan is refused (kInvalidInput), not cut.
    if (deskewScan(scan, poses, &buf->points_W) != Status::kOk) return;
    buf->t_s = scan.t_s;
    buf->origin_W = p_end + R_end * (scan.origin_B.allFinite() ? scan.origin_B : Vec3::Zero());
    buf->body_W = p_end;
    buf->count = scan.count;
    ch_->scan.write(buf);
    ch_->scan_t.write(scan.t_s);
    return;
  }
}

// The estimate's pose for deskewing; after a delayed odometry update of the filter, the poses
// already sent since that measurement's time are re-sent as the filter now estimates them.
void FlightSystem::publishPoses(double t, const StateEstimate& est) {
  FlightLoopState& s = *s_;
  StampedPose x;
  x.t_s = t;
  x.p_W = est.state.p_W;
  x.q_WB = est.state.q_WB;
  x.v_W = est.state.v_W;
  if (s.pose_log->insert(x)) ch_->poses.push(x);
  const ErrorStateFilter* f = s.estimator->filter();
  if (!f || !std::isfinite(f->lastUpdateTime()) || f->lastUpdateTime() == s.pose_revised_t) return;
  s.pose_revised_t = f->lastUpdateTime();
  s.pose_log->reviseSince(s.pose_revised_t, t, [&](StampedPose* old) {
    FilterState fx;
    if (f->stateAt(old->t_s, &fx) != Status::kOk) return false;
    old->p_W = fx.p_W;
    old->q_WB = fx.q_WB;
    old->v_W = fx.v_W;
    ch_->poses.push(*old);
    return true;
  });
}

// --- observers + state estimate + inner INDI loop, 500 Hz ---------------------------------------
// The sensor queues into the observer and the state estimator: observer_prediction takes what
// the observer accepted; the filter (eskf) checks its own samples.
void FlightSystem::drainSensors() {
  FlightLoopState& s = *s_;
  const bool eskf = p_.estimator == EstimatorKind::kEskf;
  const MissionParams& mp = p_.mission;
  ch_->imu.drain([&](const ImuSample& m) {
    // A sample at full scale measured nothing but the rail: dropped, and the watchdog told.
    s.imu_saturated = m.specific_force_B.cwiseAbs().maxCoeff() >= mp.imu_accel_range_m_s2 ||
                      m.gyro_B.cwiseAbs().maxCoeff() >= mp.imu_gyro_range_rad_s;
    if (s.imu_saturated) return;
    if (m.specific_force_B.allFinite() && m.gyro_B.allFinite()) s.last_imu = m;
    if (s.observer->addImu(m) == Status::kOk || eskf) s.estimator->addImu(m);
  });
  ch_->rpm.drain([&](const RotorSpeedSample& m) {
    if (s.observer->addRotorSpeed(m) == Status::kOk) s.estimator->addRotorSpeed(m);
  });
  ch_->odom.drain([&](const OdometrySample& m) {
    if (!s.estimator->usable(m)) {
      s.estimator->rejectOdometry();
      return;
    }
    // A jump against the last accepted sample, predicted by its velocity: refused (all later
    // samples are compared with the same accepted one, so a lasting offset stays refused).
    // In the emergency the reference is the position the descent law dead-reckons from the
    // IMU, so odometry that returns after a gap is taken back and a lasting offset is not.
    // With no dead-reckoned position (every stream was gone) a prediction from a sample older
    // than the odometry timeout is no reference either: the returning sample is taken.
    const OdometrySample& last = s.last_odom;
    Vec3 predicted = nanVec3();
    if (s.emergency->active() && s.emergency->position().allFinite()) predicted = s.emergency->position();
    else if (std::isfinite(last.t_s) && last.p_W.allFinite() && m.t_s - last.t_s <= mp.odometry_timeout_s)
      predicted = last.p_W + (last.v_W.allFinite() ? last.v_W : Vec3::Zero()) * (m.t_s - last.t_s);
    if (predicted.allFinite()) {
      s.odom_jumped = (m.p_W - predicted).norm() > mp.odometry_jump_gate_m;
      if (s.odom_jumped) {
        s.jumped_odom = m;
        return;
      }
    }
    learnAccelBias(m);
    s.last_odom = m;
    if (s.observer->addOdometry(m) == Status::kOk || eskf) s.estimator->addOdometry(m);
  });
}

// Between two accepted odometry samples (both healthy, 5-250 ms apart: 100 Hz odometry or one
// LIO frame): the IMU's Δv minus odometry's, per second, low-passed over 2 s.
void FlightSystem::learnAccelBias(const OdometrySample& m) {
  FlightLoopState& s = *s_;
  const OdometrySample& a = s.bias_odom;
  const double dt = m.t_s - a.t_s;
  if (std::isfinite(dt) && dt >= 0.005 && dt <= 0.25 && a.v_W.allFinite() && m.v_W.allFinite() && s.imu_dv_W.allFinite() &&
      !s.emergency->active()) {
    const Vec3 b = (s.imu_dv_W - (m.v_W - a.v_W)) / dt;
    if (b.allFinite() && b.norm() < 5.0) s.accel_bias_W += std::min(1.0, dt / 2.0) * (b - s.accel_bias_W);
  }
  s.imu_dv_W.setZero();
  s.bias_odom = m;
}

void FlightSystem::innerStep(double t) {
  FlightLoopState& s = *s_;
  drainSensors();
  if (ch_->active.read().level_trim && !s.level_trim_started) {
    s.observer->startCalibration(CalibrationScope::levelTrim());
    s.level_trim_started = true;
  }
  ObserverOutput obs;
  const Status os = s.observer->step(t, &obs);
  // The accelerometer's own error (bias, misalignment) enters f̂ as a force nobody feels; the
  // error learnt against the odometry is independent of the real external force (it cancels
  // in IMU Δv − odometry Δv), so subtracting it leaves the disturbance.
  if (p_.observer_accel_correction && s.accel_bias_W.allFinite()) obs.estimate.f_ext_W -= p_.vehicle.mass_kg * s.accel_bias_W;
  if (isUsable(os) || os == Status::kSaturated) ch_->estimate.write(obs.estimate);

  StateMsg st;
  StateEstimatorInputs ein;
  ein.q_WB_observer = s.observer->attitude();
  ein.v_W_observer = s.observer->velocity();
  ein.w_B_filtered = obs.filtered.w_f_B;
  s.estimator->step(t, ein, &st.est);
  StreamHealth h;
  h.odometry_age_s = st.est.odometry_age_s;
  h.imu_age_s = st.est.imu_age_s;
  h.rotor_speed_age_s = st.est.rotor_speed_age_s;
  h.odometry_nonfinite = st.est.odometry_nonfinite;
  h.odometry_jumped = st.odometry_jumped = s.odom_jumped;
  h.imu_saturated = st.imu_saturated = s.imu_saturated;
  st.valid = st.est.state.finite() && streamsHealthy(h, p_.mission);
  if (st.valid) {
    s.last_valid_state = st.est.state;
    if (std::isfinite(s.last_imu.t_s) && t - s.last_imu.t_s <= p_.mission.imu_timeout_s)
      s.imu_dv_W += (rotationFromWxyz<double>(st.est.state.q_WB) * s.last_imu.specific_force_B -
                     Vec3(0, 0, p_.vehicle.gravity_m_s2)) / p_.rates.inner_hz;
    if ((isUsable(os) || os == Status::kSaturated) && obs.estimate.f_ext_W.allFinite()) s.last_f_ext_W = obs.estimate.f_ext_W;
  }
  ch_->state.write(st);
  if (st.est.state.finite()) publishPoses(t, st.est);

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
    // The estimate is not trusted and the observers may have stopped: the descent law on what
    // is left (fresh odometry, the IMU from the last valid estimate), through the
    // pass-through loop, which needs no filtered signals.
    if (!s.emergency->active()) {
      s.emergency->reset(s.last_valid_state.q_WB, s.last_valid_state.p_W, s.last_valid_state.v_W, s.last_f_ext_W,
                         s.accel_bias_W);
      // The observers and INDI's filters integrated streams that stopped or lied: they start
      // again from the samples that come after (the estimate takes odometry's attitude and
      // velocity until the observer has its own).
      s.observer->reset();
      s.indi->reset();
    }
    EmergencySensors es;
    const MissionParams& mp = p_.mission;
    if (t - s.last_imu.t_s <= mp.imu_timeout_s) {
      es.gyro_B = s.last_imu.gyro_B;
      es.specific_force_B = s.last_imu.specific_force_B;
    }
    const OdometrySample& o = s.last_odom;
    if (!st.est.odometry_nonfinite && !s.odom_jumped && t - o.t_s <= mp.odometry_timeout_s &&
        StateEstimator::finite(o)) {
      es.p_W = o.p_W + o.v_W * (t - o.t_s);
      es.v_W = o.v_W;
      es.q_WB = o.q_WB;
      es.w_B = o.w_B;
    } else if (s.odom_jumped && t - s.jumped_odom.t_s <= mp.odometry_timeout_s && StateEstimator::finite(s.jumped_odom)) {
      // A jump (a relocalisation) moved the position; the velocity and attitude, local
      // measurements, are still good: the position is dead-reckoned on them, not on the IMU.
      const OdometrySample& j = s.jumped_odom;
      es.v_W = j.v_W;
      es.q_WB = j.q_WB;
      es.w_B = j.w_B;
    }
    // The corridor's axis where the vehicle is (measured, else dead-reckoned, else where the
    // estimate was last good): the brake across it comes first.
    if (site_.corridor) {
      const Vec3 at = es.p_W.allFinite()                    ? es.p_W
                      : s.emergency->position().allFinite() ? s.emergency->position()
                                                            : s.last_valid_state.p_W;
      if (at.allFinite()) es.along_W = site_.corridor->locate(at).tangent;
    }
    s.emergency->step(t, es, 1.0 / p_.rates.inner_hz, &rc);
  } else if (s.emergency->active()) {
    s.emergency->stop();  // left: the next emergency starts from the estimate of its time
  }
  // Rate loop: INDI for DAPCF and the fallback, the baselines' own without INDI.
  RateController* loop = s.indi.get();
  if (active.emergency) loop = s.passthrough.get();
  else if (!fallback && p_.controller == ControllerKind::kPidCascade) loop = s.pid_rate.get();
  else if (!fallback && p_.controller != ControllerKind::kMdnmpcIndi) loop = s.passthrough.get();
  InnerMsg inner;
  inner.rate_loop = loop->step(t, rc, obs.filtered, &out);
  ch_->inner.write(inner);
  ch_->rotor_cmd.write(out);
}

// --- MDNMPC, 100 Hz --------------------------------------------------------------------------
void FlightSystem::mpcStep(double t) {
  const StateMsg st = ch_->state.read();
  const ActiveMsg active = ch_->active.read();
  if (active.emergency) s_->mpc_after_emergency = true;
  if (!st.valid || !active.trajectory || active.emergency || active.motors_off) return;
  if (s_->mpc_after_emergency) {
    // The warm start is a plan from before the emergency: solved afresh from the estimate.
    s_->mpc->reset();
    s_->mpc_after_emergency = false;
  }
  const DisturbanceEstimate est = ch_->estimate.read();
  RateMsg msg;
  if (active.use_fallback) {
    const FlatOutput ref = active.trajectory->sample(t);
    const Vec3 f = (p_.controller == ControllerKind::kMdnmpcIndi && est.f_ext_W.allFinite()) ? est.f_ext_W : Vec3::Zero();
    msg.status = s_->fallback->step(t, st.est.state, ref, f, &msg.rate);
    msg.from_fallback = true;
  } else if (p_.controller == ControllerKind::kSe3 || p_.controller == ControllerKind::kSe3Integral ||
             p_.controller == ControllerKind::kPidCascade) {
    baselineStep(t, st.est.state, active.trajectory->sample(t), &msg);
  } else {
    MdnmpcInput in;
    in.state = st.est.state;
    in.trajectory = active.trajectory.get();
    in.disturbance = est;
    if (p_.controller == ControllerKind::kMdnmpcIntegral) in.disturbance = integralForce(t, st.est.state, active.trajectory->sample(t));
    if (!in.disturbance.f_ext_W.allFinite()) in.disturbance.f_ext_W.setZero();
    if (!in.disturbance.tau_ext_B.allFinite()) in.disturbance.tau_ext_B.setZero();
    MdnmpcOutput out;
    s_->mpc->forceFailure(FaultParams::on(p_.faults.mpc_failure_after_s, p_.faults.mpc_failure_duration_s, t));
    msg.status = s_->mpc->step(t, in, &out);
    msg.rate = out.rate;
    msg.solve_ms = out.solve_time_ms;
    msg.iterations = out.iterations;
    s_->baseline_status = msg.status;
  }
  ch_->rate.write(msg);
}

void FlightSystem::buildControllers() {
  const VehicleParams& v = p_.vehicle;
  MdnmpcParams mpc = p_.mpc;
  if (p_.controller == ControllerKind::kMdnmpc) mpc.use_disturbance_estimate = false;
  if (p_.controller == ControllerKind::kMdnmpcIntegral) {
    // The model carries the integral term in the disturbance's place, and no torque estimate.
    mpc.use_disturbance_estimate = true;
    mpc.use_torque_estimate = false;
  }
  s_->mpc = std::make_unique<Mdnmpc>(v, mpc);
  s_->fallback = std::make_unique<GeometricController>(v, p_.fallback);
  s_->se3 = std::make_unique<GeometricController>(v, p_.se3);
  s_->pid = std::make_unique<PidCascade>(v, p_.pid);
  s_->pid_rate = std::make_unique<PidRateLoop>(v, p_.pid);
  s_->integrator = std::make_unique<PositionIntegrator>(p_.integrator);
}

// The integral term as a fictitious external force f = −m a_I: the controllers cancel it,
// adding m a_I toward the reference. It stops growing while the last command saturated.
DisturbanceEstimate FlightSystem::integralForce(double t, const VehicleState& state, const FlatOutput& ref) {
  Vec3 a_I;
  s_->integrator->step(t, ref.p - state.p_W, s_->baseline_status == Status::kSaturated, &a_I);
  DisturbanceEstimate d;
  d.t_s = t;
  d.f_ext_W = -p_.vehicle.mass_kg * a_I;
  d.tau_ext_B.setZero();
  return d;
}

// The SE3 and PID baselines on the estimate, without the disturbance estimate.
void FlightSystem::baselineStep(double t, const VehicleState& state, const FlatOutput& ref, RateMsg* msg) {
  if (p_.controller == ControllerKind::kPidCascade) {
    msg->status = s_->pid->step(t, state, ref, &msg->rate);
  } else {
    const Vec3 f = p_.controller == ControllerKind::kSe3Integral ? integralForce(t, state, ref).f_ext_W : Vec3::Zero();
    msg->status = s_->se3->step(t, state, ref, f, &msg->rate);
  }
  s_->baseline_status = msg->status;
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
    const PlannerMsg plan = ch_->planner.read();
    SpeedContext ctx;  // the optional terms' inputs (off by default)
    ctx.clearance_m = plan.map_distance_m - p_.vehicle.collision_radius_m;
    ctx.free_ahead_m = plan.free_ahead_m;
    ctx.degenerate = ch_->state.read().est.degenerate_directions > 0;
    if (s_->scheduler->step(t, peak, &lim, ctx) != Status::kOk) return;
  }
  ch_->vmax.write(lim);
}

// --- planner, 10 Hz ------------------------------------------------------------------------------
void FlightSystem::plannerStep(double t) {
  FlightLoopState& s = *s_;
  const ActiveMsg active = ch_->active.read();
  const StateMsg state = ch_->state.read();
  PlannerMsg msg = ch_->planner.read();
  PlannerReport& rep = msg.report;
  std::lock_guard<std::mutex> lock(s.map_m);
  // The map distance at the estimate, for the supervisor's imminent-collision rule.
  if (state.valid) {
    ObstacleQuery q;
    s.planningMap().nearest(state.est.state.p_W, &q);
    msg.map_distance_m = q.distance_m;
    msg.away_W = q.has_obstacle ? q.normal_W : Vec3::Zero();
    msg.map_t_s = t;
  }
  if (active.planning && active.trajectory) {
    const double v_max = ch_->vmax.read().v_max_m_s;
    const BoundaryState current = boundaryOf(active.trajectory->sample(t));
    PlannerOutput out;
    Status st;
    const std::uint64_t rev = s.map->revision();
    if (!s.planned) {
      st = s.planner->plan(t, current, geometry_.goal_W, v_max, s.planningMap(), &out);
      if (st == Status::kOk) s.planned = true;
    } else {
      st = s.planner->step(t, current, v_max, rev != s.map_revision_seen, s.planningMap(), &out);
    }
    s.map_revision_seen = rev;
    const bool injected = FaultParams::on(p_.faults.planner_failure_after_s, p_.faults.planner_failure_duration_s, t);
    const bool new_traj = st == Status::kOk && (out.event == PlannerEvent::kPlanned ||
                                                out.event == PlannerEvent::kRetimed || out.event == PlannerEvent::kReplanned);
    if (new_traj && !injected) {
      rep.trajectory = std::make_shared<PolynomialTrajectory>(s.planner->trajectory());
      ++s.plan_count;
      recorder_.plan(PlanRecord::of(t, toString(out.event), out.pieces, v_max, *rep.trajectory, s.planner->viaPoints()));
    }
    if (out.event != PlannerEvent::kNone)
      recorder_.event(t, "planner", std::string(toString(out.event)) + " (" + toString(st) + ", " +
                                          std::to_string(out.pieces) + " pieces" +
                                          (*out.failed_stage ? std::string("; failed: ") + out.failed_stage : "") + ")");
    rep.reaches_goal = out.reaches_goal;
    msg.free_ahead_m = s.planner->hasTrajectory() ? remainingPathLength(s.planner->trajectory(), t, out.reaches_goal) : kNaN;
    rep.stop_and_hover = injected || s.planner->stopAndHover();
    // No traversable path: (re)planning failed and only the old plan or a stop is left.
    const bool failed = st != Status::kOk && (out.event == PlannerEvent::kKeptLast || out.event == PlannerEvent::kStopAndHover ||
                                              out.event == PlannerEvent::kNone);
    rep.no_path = (failed && s.planned) || (!s.planned && st != Status::kOk);
    if (rep.no_path && !std::isfinite(rep.passage_width_m)) {
      if (state.valid && site_.corridor) {
        const double s_now = site_.corridor->project(state.est.state.p_W).s_m;
        rep.passage_width_m = probeCorridorPassage(s.planningMap(), *site_.corridor, s_now, p_.map.max_range_m).free_width_m;
      }
      rep.needed_width_m = 2.0 * p_.planner.astar.required_clearance_m;
    } else if (!rep.no_path) {
      rep.passage_width_m = rep.needed_width_m = kNaN;
    }
    rep.plan_count = s.plan_count;
  }
  ch_->planner.write(msg);
}

// --- mapping, LiDAR rate ------------------------------------------------------------------------
void FlightSystem::mappingStep(double t) {
  FlightLoopState& s = *s_;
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
  Supervisor& sup = *s_->supervisor;
  const SupervisorDecision& d = sup.update(supervisorInputs(t, *ch_, channelContext()));
  SupervisorEvent e;
  while (sup.popEvent(&e)) recorder_.event(e.t_s, e.source.data(), e.text.data());
  if (d.changed) ch_->active.write(activeFrom(d));
  if (d.done) exec_->stop();
  recorder_.telemetry(telemetryRecord(t, *ch_, channelContext(), d));
}

ChannelContext FlightSystem::channelContext() const {
  ChannelContext c;
  c.site = &site_;
  c.gravity_m_s2 = p_.vehicle.gravity_m_s2;
  c.fence = s_->fence.get();
  c.planner_hz = p_.rates.planner_hz;
  c.stop_requested = stop_requested_.load();
  return c;
}

// ---------------------------------------------------------------------------------------------

FlightSummary FlightSystem::run() {
  build();
  std::string failure;
  try {
    exec_->run(p_.mission.max_duration_s + 1.0);
  } catch (const std::exception& e) {
    failure = std::string("loop failure: ") + e.what();
    recorder_.event(exec_->simulatedSeconds(), "runtime", failure);
  }
  return summarize(failure);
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

FlightSummary FlightSystem::summarize(const std::string& failure) {
  FlightSummary out;
  const SupervisorDecision& d = s_->supervisor->decision();
  out.collided = d.collided;
  out.reached_goal = d.reached_goal;
  out.refused = d.refused;
  if (!failure.empty()) {
    out.aborted = true;
    out.reason = failure;
  } else if (!d.done) {
    out.aborted = true;
    out.reason = stop_requested_.load() ? "stop requested" : "mission time limit";
  } else {
    out.aborted = d.aborted;
    out.reason = d.reason;
  }
  out.success = !out.collided && !out.aborted && !out.refused && out.reached_goal;
  out.replans = s_->supervisor->adoptedPlans();
  out.flight_time_s = exec_->simulatedSeconds();
  out.wall_time_s = exec_->wallSeconds();
  out.realtime_factor = out.wall_time_s > 0.0 ? out.flight_time_s / out.wall_time_s : kNaN;
  out.loops = exec_->summaries();
  for (const LoopSummary& l : out.loops) out.deadline_misses += l.deadline_misses;
  MetricsWindow w;
  w.tunnel = p_.mission.kind == MissionKind::kTunnel;
  w.tunnel_length_m = geometry_.tunnel_length_m;
  if (!user_trajectory_.empty()) {
    w.t0_s = user_trajectory_.startTime();
    w.t1_s = user_trajectory_.endTime();
  }
  const FlightMetrics m = dapcf::summarize(recorder_.telemetryHistory(), w);
  out.setFigures(m);
  if (w.tunnel && !m.traversed) out.success = false;
  return out;
}

}  // namespace dapcf
