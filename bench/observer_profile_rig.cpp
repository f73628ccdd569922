#include "observer_profile_rig.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "dapcf/control/so3_attitude.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

void ObserverRigParams::validate() const {
  requireFinite("start_p_W", start_p_W);
  requireFinite("start_yaw_rad", start_yaw_rad);
  requirePositive("control_rate_hz", control_rate_hz);
  requireAllPositive("position_gain_1_s2", position_gain_1_s2);
  requireAllPositive("velocity_gain_1_s", velocity_gain_1_s);
  requirePositive("attitude_gain_1_s2", attitude_gain_1_s2);
  requirePositive("rate_damping_1_s", rate_damping_1_s);
  requirePositive("attitude_rate_gain_1_s", attitude_rate_gain_1_s);
  observer.validate();
  indi.validate();
  sim.validate();
  if (std::abs(observer.step_rate_hz - control_rate_hz) > 1e-9)
    throw ConfigError("observer.step_rate_hz", "must equal control_rate_hz");
}

void ObserverProfileParams::validate() const {
  requirePositive("tunnel_duration_s", tunnel_duration_s);
  if (timing_repeats < 1) throw ConfigError("timing_repeats", "must be >= 1");
  observer.validate();
  indi.validate();
}

namespace {
SimulatorParams checkedSim(const ObserverRigParams& p) {
  p.validate();
  return p.sim;
}
}  // namespace

ObserverRig::ObserverRig(const VehicleParams& vehicle, const ObserverRigParams& params)
    : vp_(vehicle),
      p_(params),
      sim_(vehicle, checkedSim(params)),
      obs_(vehicle, params.observer),
      indi_(vehicle, params.indi),
      alloc_(vehicle) {
  const double ratio = params.sim.physics_rate_hz / params.control_rate_hz;
  physics_per_step_ = static_cast<int>(std::lround(ratio));
  if (physics_per_step_ < 1 || std::abs(ratio - physics_per_step_) > 1e-9)
    throw ConfigError("control_rate_hz", "must divide sim.physics_rate_hz");
  VehicleState s = VehicleState::hover(params.start_p_W, vehicle.hoverThrustPerRotorN());
  s.q_WB = quatFromRotationVector(Vec3(0, 0, params.start_yaw_rad));
  sim_.reset(s, params.seed);
  p_ref_ = params.start_p_W;
  yaw_ref_ = params.start_yaw_rad;
}

void ObserverRig::setReference(const Vec3& p_W, const Vec3& v_W, const Vec3& a_W, double yaw) {
  p_ref_ = p_W;
  v_ref_ = v_W;
  a_ref_ = a_W;
  yaw_ref_ = yaw;
}

void ObserverRig::control(double t_s, const ObserverOutput& o) noexcept {
  // Harness controller on the true state: PD position loop with drag feed-forward, thrust along
  // the current body z, geometric attitude error (Lee et al. 2010).
  const VehicleState& x = sim_.state();
  const Mat3 R = rotationFromWxyz<double>(x.q_WB);
  const Vec3 g(0, 0, -vp_.gravity_m_s2);
  const Vec3 a_d = a_ref_ + p_.position_gain_1_s2.cwiseProduct(p_ref_ - x.p_W) +
                   p_.velocity_gain_1_s.cwiseProduct(v_ref_ - x.v_W);
  const Vec3 f_d = vp_.mass_kg * (a_d - g) + R * vp_.rotor_drag_kg_s.asDiagonal() * R.transpose() * x.v_W;
  const double T = std::max(0.0, f_d.dot(R.col(2)));
  const Vec3 e_R = attitudeTarget(f_d, yaw_ref_, R).e_R;
  const Mat3 J = vp_.inertia_kg_m2.asDiagonal();
  const Vec3 tau = J * (-p_.attitude_gain_1_s2 * e_R - p_.rate_damping_1_s * x.w_B) + x.w_B.cross(J * x.w_B);
  Vec4 u;
  indi_.allocate((Vec4() << T, tau).finished(), &u);
  RateCommand cmd;
  cmd.t_s = t_s;
  cmd.collective_thrust_N = T;
  cmd.w_des_B = -p_.attitude_rate_gain_1_s * e_R;
  cmd.w_dot_des_B.setZero();
  cmd.thrust_ff_N = u;  // used by the rate loop only while the filtered signals are not ready
  if (command_tap_) command_tap_(t_s, cmd, o.filtered);
  if (!p_.use_indi) {
    sim_.setRotorCommand(u);
    return;
  }
  RotorCommand rc;
  indi_.step(t_s, cmd, o.filtered, &rc);
  sim_.setRotorCommand(rc.thrust_N);
}

void ObserverRig::run(double duration_s, const std::function<void(const RigSample&)>& on_step,
                      const std::function<void(double, ObserverRig&)>& reference) {
  const long n = std::lround(duration_s * p_.sim.physics_rate_hz);
  SensorOutputs so;
  for (long i = 0; i < n; ++i) {
    sim_.step(&so);
    ++physics_count_;
    if (sensor_tap_) sensor_tap_(so);
    if (so.has_imu) obs_.addImu(so.imu);
    if (so.has_rotor_speed) obs_.addRotorSpeed(so.rotor_speed);
    if (so.has_odometry) obs_.addOdometry(so.odometry);
    if (physics_count_ % physics_per_step_ != 0) continue;
    const double t = sim_.time();
    if (reference) reference(t, *this);
    ObserverOutput o;
    const Status s = obs_.step(t, &o);
    control(t, o);
    if (on_step) {
      RigSample r;
      r.t_s = t;
      r.observer_status = s;
      r.estimate = o.estimate;
      r.filtered = o.filtered;
      r.truth = sim_.trueDisturbance();
      r.state = sim_.state();
      r.p_ref_W = p_ref_;
      on_step(r);
    }
  }
}

namespace {

// Piecewise schedule of external force (world) and torque (body): steps and ramps.
class ProfileEffect final : public ExternalEffect {
 public:
  struct Segment {
    double t0, t1;
    Vec3 f0, f1, tau0, tau1;  // linear from (f0, tau0) at t0 to (f1, tau1) at t1
  };
  explicit ProfileEffect(std::vector<Segment> s) : segs_(std::move(s)) {}
  void reset(std::uint64_t) override {}
  EffectOutput evaluate(double t_s, const VehicleState&, double) noexcept override {
    EffectOutput o;
    for (const Segment& s : segs_) {
      if (t_s < s.t0 || t_s >= s.t1) continue;
      const double a = (t_s - s.t0) / (s.t1 - s.t0);
      o.force_W = (1 - a) * s.f0 + a * s.f1;
      o.torque_B = (1 - a) * s.tau0 + a * s.tau1;
    }
    return o;
  }

 private:
  std::vector<Segment> segs_;
};

struct RecordedStep {
  int n_imu = 0;
  ImuSample imu[4];
  bool has_rpm = false;
  RotorSpeedSample rpm;
  bool has_odom = false;
  OdometrySample odom;
  double t_s = 0.0;
  RateCommand cmd;
  FilteredSignals filtered;
};

struct Series {
  std::vector<Vec3> f_est, f_true, tau_est, tau_true;
  std::vector<double> intensity;
  std::vector<int> segment;  // 0 = profile, 1 = tunnel
};

double rms(const std::vector<Vec3>& a, const std::vector<Vec3>& b, int lag, const std::vector<int>& seg, int which) {
  double sum = 0.0;
  long n = 0;
  for (std::size_t k = static_cast<std::size_t>(lag); k < a.size(); ++k) {
    if (which >= 0 && seg[k] != which) continue;
    if (seg[k] != seg[k - lag]) continue;
    sum += (a[k] - b[k - lag]).squaredNorm();
    ++n;
  }
  return n ? std::sqrt(sum / n) : kNaN;
}

}  // namespace

ObserverProfileResult runObserverProfile(const VehicleParams& vehicle, const ObserverProfileParams& params) {
  params.validate();
  ObserverRigParams rp;
  rp.use_indi = params.use_indi;
  rp.observer = params.observer;
  rp.indi = params.indi;
  rp.seed = params.seed;
  rp.control_rate_hz = params.observer.step_rate_hz;

  // Profile timing: settle, calibrate, then score from t_score on.
  const double t_cal = 0.5, t_score = 2.0;
  std::vector<ProfileEffect::Segment> segs;
  double t = t_score;
  const Vec3 Z = Vec3::Zero();
  for (int axis = 0; axis < 3; ++axis) {  // 1 N force steps
    Vec3 f = Z;
    f(axis) = 1.0;
    segs.push_back({t, t + 0.6, f, f, Z, Z});
    t += 1.2;
  }
  for (int axis = 0; axis < 3; ++axis) {  // 0.02 N·m torque steps
    Vec3 tau = Z;
    tau(axis) = 0.02;
    segs.push_back({t, t + 0.6, Z, Z, tau, tau});
    t += 1.2;
  }
  const Vec3 fr(0.8, -0.6, 1.2), tr(0.015, -0.01, 0.008);  // ramps up and down
  segs.push_back({t, t + 2.0, Z, fr, Z, tr});
  segs.push_back({t + 2.0, t + 4.0, fr, Z, tr, Z});
  t += 4.5;
  const double t_end = t;

  Series ser;
  std::vector<RecordedStep> rec;
  rec.reserve(static_cast<std::size_t>((t_end + params.tunnel_duration_s + 1.0) * rp.control_rate_hz));
  RecordedStep cur;
  auto record = [&](int segment, double t_from) {
    return [&, segment, t_from](const RigSample& r) {
      if (r.t_s < t_from || !r.estimate.f_ext_W.allFinite()) return;
      ser.f_est.push_back(r.estimate.f_ext_W);
      ser.f_true.push_back(r.truth.force_W);
      ser.tau_est.push_back(r.estimate.tau_ext_B);
      ser.tau_true.push_back(r.truth.torque_B);
      ser.intensity.push_back(r.estimate.intensity);
      ser.segment.push_back(segment);
    };
  };

  ObserverRig rig(vehicle, rp);
  rig.addEffect(std::make_shared<ProfileEffect>(segs));
  rig.setTaps(
      [&](const SensorOutputs& so) {
        if (so.has_imu && cur.n_imu < 4) cur.imu[cur.n_imu++] = so.imu;
        if (so.has_rotor_speed) cur.has_rpm = true, cur.rpm = so.rotor_speed;
        if (so.has_odometry) cur.has_odom = true, cur.odom = so.odometry;
      },
      [&](double t_s, const RateCommand& cmd, const FilteredSignals& f) {
        cur.t_s = t_s;
        cur.cmd = cmd;
        cur.filtered = f;
        rec.push_back(cur);
        cur = RecordedStep{};
      });
  rig.run(t_cal);
  rig.observer().startCalibration();
  rig.run(t_end - t_cal, record(0, t_score));
  rig.setTaps({}, {});
  const Vec3 f_off = rig.observer().forceOffsetB(), tau_off = rig.observer().torqueOffsetB();

  if (params.include_tunnel) {
    // Hover on the centre line of the default 0.6 × 0.6 m straight tunnel, with the same IMU
    // (same seed → same bias) and the free-air calibration carried over.
    auto world = std::make_shared<World>(TunnelSpec{});
    const Vec3 c = world->centerlinePoint(0.5 * world->tunnelLength());
    ObserverRigParams tp = rp;
    tp.start_p_W = c;
    ObserverRig tunnel(vehicle, tp);
    tunnel.observer().setCalibration(f_off, tau_off);
    tunnel.addEffect(std::make_shared<AerodynamicEffect>(world, vehicle, AeroParams{}));
    tunnel.run(0.5);  // filters and controller settle
    tunnel.run(params.tunnel_duration_s, record(1, 0.5));
  }

  ObserverProfileResult res;
  res.steps = static_cast<int>(ser.f_est.size());
  res.duration_s = t_end + (params.include_tunnel ? 0.5 + params.tunnel_duration_s : 0.0);
  res.force_rms_error_N = rms(ser.f_est, ser.f_true, 0, ser.segment, -1);
  res.torque_rms_error_Nm = rms(ser.tau_est, ser.tau_true, 0, ser.segment, -1);
  const double dt = 1.0 / rp.control_rate_hz;
  double best_f = rms(ser.f_est, ser.f_true, 0, ser.segment, 0), best_t = rms(ser.tau_est, ser.tau_true, 0, ser.segment, 0);
  int lag_f = 0, lag_t = 0;
  for (int lag = 1; lag <= 60; ++lag) {
    const double ef = rms(ser.f_est, ser.f_true, lag, ser.segment, 0);
    const double et = rms(ser.tau_est, ser.tau_true, lag, ser.segment, 0);
    if (ef < best_f) best_f = ef, lag_f = lag;
    if (et < best_t) best_t = et, lag_t = lag;
  }
  res.force_delay_s = lag_f * dt;
  res.torque_delay_s = lag_t * dt;
  res.force_rms_error_delay_comp_N = best_f;
  if (params.include_tunnel) {
    res.tunnel_force_rms_error_N = rms(ser.f_est, ser.f_true, 0, ser.segment, 1);
    double s = 0.0;
    int n = 0;
    for (std::size_t k = 0; k < ser.intensity.size(); ++k)
      if (ser.segment[k] == 1) s += ser.intensity[k], ++n;
    res.tunnel_mean_intensity = n ? s / n : kNaN;
  }

  // Per-step cost: replay the sensor stream and rate commands recorded during the profile
  // (rec, filled by the rig's taps) through fresh components, observer and INDI together and
  // apart; the fastest of the repeats is the cost without scheduler noise.
  {
    const ObserverRigParams& qp = rp;
    using Clock = std::chrono::steady_clock;
    double best_both = 1e30, best_obs = 1e30, best_indi = 1e30;
    volatile double sink = 0.0;
    for (int r = 0; r < params.timing_repeats; ++r) {
      DualLoopObserver obs(vehicle, qp.observer);
      IndiRateLoop indi(vehicle, qp.indi);
      ObserverOutput o;
      RotorCommand rc;
      auto t0 = Clock::now();
      for (const RecordedStep& s : rec) {
        for (int k = 0; k < s.n_imu; ++k) obs.addImu(s.imu[k]);
        if (s.has_rpm) obs.addRotorSpeed(s.rpm);
        if (s.has_odom) obs.addOdometry(s.odom);
        obs.step(s.t_s, &o);
        indi.step(s.t_s, s.cmd, o.filtered, &rc);
        sink = sink + rc.thrust_N(0);
      }
      auto t1 = Clock::now();
      obs.reset();
      for (const RecordedStep& s : rec) {
        for (int k = 0; k < s.n_imu; ++k) obs.addImu(s.imu[k]);
        if (s.has_rpm) obs.addRotorSpeed(s.rpm);
        if (s.has_odom) obs.addOdometry(s.odom);
        obs.step(s.t_s, &o);
        sink = sink + o.estimate.f_ext_W(0);
      }
      auto t2 = Clock::now();
      for (const RecordedStep& s : rec) {
        indi.step(s.t_s, s.cmd, s.filtered, &rc);
        sink = sink + rc.thrust_N(1);
      }
      auto t3 = Clock::now();
      const double m = static_cast<double>(rec.size());
      best_both = std::min(best_both, std::chrono::duration<double, std::nano>(t1 - t0).count() / m);
      best_obs = std::min(best_obs, std::chrono::duration<double, std::nano>(t2 - t1).count() / m);
      best_indi = std::min(best_indi, std::chrono::duration<double, std::nano>(t3 - t2).count() / m);
    }
    res.step_ns = best_both;
    res.observer_step_ns = best_obs;
    res.indi_step_ns = best_indi;
  }
  return res;
}

}  // namespace dapcf
