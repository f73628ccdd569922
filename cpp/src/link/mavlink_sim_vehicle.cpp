#include "dapcf/link/mavlink_sim_vehicle.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <random>
#include <thread>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/runtime/clock.hpp"
#include "dapcf/control/so3_attitude.hpp"
#include "mavlink_endpoint.hpp"

namespace dapcf {

const char* toString(SimVehicleMode m) {
  switch (m) {
    case SimVehicleMode::kHold: return "hold";
    case SimVehicleMode::kCompanion: return "companion";
    case SimVehicleMode::kFailsafeLand: return "failsafe_land";
    case SimVehicleMode::kFailsafeCut: return "failsafe_cut";
    case SimVehicleMode::kLanded: return "landed";
  }
  return "unknown";
}

void RatePidParams::validate(const std::string& prefix) const {
  requireInRange(prefix + ".p", p, 0.0, 10.0);
  requireInRange(prefix + ".i", i, 0.0, 20.0);
  requireInRange(prefix + ".d", d, 0.0, 1.0);
  requireInRange(prefix + ".ff", ff, 0.0, 10.0);
  requireInRange(prefix + ".imax", imax, 0.0, 1.0);
  requireInRange(prefix + ".fltt_hz", fltt_hz, 0.0, 500.0);
  requireInRange(prefix + ".flte_hz", flte_hz, 0.0, 500.0);
  requireInRange(prefix + ".fltd_hz", fltd_hz, 0.0, 500.0);
}

bool isTouchdown(const CollisionReport& contact, const VehicleState& state, const MavlinkSimVehicleParams& p) {
  const Vec3& n = contact.normal_W;
  if (!n.allFinite() || !state.v_W.allFinite() || !state.q_WB.allFinite()) return false;
  const double tilt = std::acos(std::clamp(rotationFromWxyz<double>(Vec4(state.q_WB.normalized()))(2, 2), -1.0, 1.0));
  return n.z() > std::cos(25.0 * M_PI / 180.0) && state.v_W.norm() <= p.touchdown_speed_m_s && tilt <= p.touchdown_tilt_rad;
}

void MavlinkSimVehicleParams::validate() const {
  requireInRange("port", port, 0, 65535);
  requireInRange("command_timeout_s", command_timeout_s, 0.001, 10.0);
  requireInRange("imu_rate_hz", imu_rate_hz, 1.0, 1000.0);
  requireInRange("attitude_rate_hz", attitude_rate_hz, 0.1, 100.0);
  requireInRange("heartbeat_rate_hz", heartbeat_rate_hz, 0.1, 50.0);
  requireInRange("ack_every", ack_every, 1, 1000);
  requireInRange("max_peers", max_peers, 1, 64);
  requireInRange("peer_timeout_s", peer_timeout_s, 0.1, 3600.0);
  requireFinite("hold_p_W", hold_p_W);
  requireFinite("hold_yaw_rad", hold_yaw_rad);
  requireFinite("ground_z_m", ground_z_m);
  requireInRange("max_catchup_steps", max_catchup_steps, 1, 100000);
  requireInRange("touchdown_speed_m_s", touchdown_speed_m_s, 0.0, 10.0);
  requireInRange("touchdown_tilt_rad", touchdown_tilt_rad, 0.0, 1.5);
  requireInRange("realtime_priority", realtime_priority, 0, 99);
  rate_roll.validate("rate_roll");
  rate_pitch.validate("rate_pitch");
  rate_yaw.validate("rate_yaw");
  requireInRange("max_body_rate_rad_s", max_body_rate_rad_s, 0.1, 50.0);
  requireInRange("livox_data_type", livox_data_type, 1, 2);
  requireInRange("param_list_skip_every", param_list_skip_every, 0, 1000);
}

static_assert(static_cast<int>(SimParamType::kInt8) == MAV_PARAM_TYPE_INT8 &&
                  static_cast<int>(SimParamType::kInt16) == MAV_PARAM_TYPE_INT16 &&
                  static_cast<int>(SimParamType::kInt32) == MAV_PARAM_TYPE_INT32 &&
                  static_cast<int>(SimParamType::kReal32) == MAV_PARAM_TYPE_REAL32,
              "SimParamType numbers its types as MAV_PARAM_TYPE");

namespace {

// `name` is prefix + one or two digits + suffix (SERVO12_FUNCTION, SERIAL1_BAUD).
bool numbered(const std::string& name, const char* prefix, const char* suffix) {
  const std::size_t np = std::strlen(prefix), ns = std::strlen(suffix);
  if (name.size() < np + ns + 1 || name.size() > np + ns + 2) return false;
  if (name.compare(0, np, prefix) != 0 || name.compare(name.size() - ns, ns, suffix) != 0) return false;
  for (std::size_t i = np; i < name.size() - ns; ++i)
    if (name[i] < '0' || name[i] > '9') return false;
  return true;
}

}  // namespace

SimParamType arduPilotParamType(const std::string& name) {
  using T = SimParamType;
  // Declarations in ArduPilot Copter 4.5 (Parameters.h, AP_Motors, AP_Scripting, AP_Scheduler,
  // AP_SerialManager, AP_BattMonitor, SRV_Channel, RC_Channel, AP_BoardConfig).
  static const std::pair<const char*, T> kExact[] = {
      {"FRAME_CLASS", T::kInt8},     {"FRAME_TYPE", T::kInt8},      {"MOT_PWM_TYPE", T::kInt8},
      {"MOT_PWM_MIN", T::kInt16},    {"MOT_PWM_MAX", T::kInt16},    {"MOT_SAFE_DISARM", T::kInt8},
      {"MOT_BAT_IDX", T::kInt8},     {"MOT_OPTIONS", T::kInt16},    {"BATT_MONITOR", T::kInt8},
      {"SCR_ENABLE", T::kInt8},      {"SCR_VM_I_COUNT", T::kInt32}, {"SCR_HEAP_SIZE", T::kInt32},
      {"SYSID_THISMAV", T::kInt16},  {"SYSID_MYGCS", T::kInt16},    {"FS_CRASH_CHECK", T::kInt8},
      {"SCHED_LOOP_RATE", T::kInt16}, {"FS_THR_ENABLE", T::kInt8},  {"FS_GCS_ENABLE", T::kInt8},
      {"RCMAP_THROTTLE", T::kInt8},
  };
  for (const auto& e : kExact)
    if (name == e.first) return e.second;
  if (numbered(name, "SERVO", "_FUNCTION") || numbered(name, "RC", "_OPTION")) return T::kInt16;
  if (numbered(name, "SERIAL", "_PROTOCOL") || numbered(name, "BRD_SER", "_RTSCTS")) return T::kInt8;
  if (numbered(name, "SERIAL", "_BAUD")) return T::kInt32;
  return T::kReal32;
}

float arduPilotStoredValue(SimParamType type, float value) {
  if (type == SimParamType::kReal32) return value;
  // AP_Param::set_float: 0.01 away from zero before truncation, so 2.9999 is stored as 3.
  const float v = value + (value < 0.0f ? -0.01f : 0.01f);
  double lo = -128.0, hi = 127.0;
  if (type == SimParamType::kInt16) lo = -32768.0, hi = 32767.0;
  if (type == SimParamType::kInt32) lo = -2147483648.0, hi = 2147483647.0;
  return static_cast<float>(std::trunc(std::clamp(static_cast<double>(v), lo, hi)));
}

namespace {

void sleepUntilNs(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1000000000), static_cast<long>(t_ns % 1000000000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// The flight controller's own loops for GUIDED hold and LAND (stand-in for ArduPilot's): PD on
// position → thrust direction, PD on attitude (SO(3) error) → torque, allocation M_t⁻¹.
class HoldController {
 public:
  explicit HoldController(const VehicleParams& vp) : vp_(vp), alloc_(vp) {}
  Vec4 thrusts(const VehicleState& s, const Vec3& p_ref, double yaw_ref, const double* v_z_ref) const {
    const Vec3 kp(4.0, 4.0, 6.0), kd(3.0, 3.0, 4.0);
    Vec3 a = kp.cwiseProduct(p_ref - s.p_W) - kd.cwiseProduct(s.v_W);
    if (v_z_ref) a.z() = 3.0 * (*v_z_ref - s.v_W.z());
    a = a.cwiseMax(-3.0).cwiseMin(3.0);
    const Vec3 f = vp_.mass_kg * (a + Vec3(0.0, 0.0, vp_.gravity_m_s2));
    const Mat3 R = rotationFromWxyz(s.q_WB);
    const Vec3 e_R = attitudeTarget(f, yaw_ref, R).e_R;
    const Vec3 J = vp_.inertia_kg_m2;
    const Vec3 w = s.w_B;
    const Vec3 tau = J.cwiseProduct(-60.0 * e_R - 12.0 * w) + w.cross(J.cwiseProduct(w));
    Vec4 wrench;
    wrench << f.dot(R.col(2)), tau;
    return alloc_.thrusts(wrench).cwiseMax(vp_.rotor_thrust_min_N).cwiseMin(vp_.rotor_thrust_max_N);
  }

 private:
  VehicleParams vp_;
  Allocation alloc_;
};

// One axis of the stock flight controller's rate PID (AC_PID semantics, our own code): target,
// error and derivative low-pass filters, P on the filtered error, D on its derivative, I limited
// to ±imax and frozen while the mixer saturates, FF on the filtered target.
class RatePid {
 public:
  void configure(const RatePidParams& p, double dt) {
    p_ = p;
    dt_ = dt;
    a_t_ = alpha(p.fltt_hz);
    a_e_ = alpha(p.flte_hz);
    a_d_ = alpha(p.fltd_hz);
    reset();
  }
  void reset() {
    first_ = true;
    target_ = error_ = deriv_ = integ_ = 0.0;
  }
  // Normalised output (before the mixer's limits).
  double update(double target, double measured, bool freeze_i) {
    if (first_) {
      target_ = target;
      error_ = target - measured;
      deriv_ = 0.0;
      first_ = false;
    } else {
      target_ += a_t_ * (target - target_);
      const double e_prev = error_;
      error_ += a_e_ * ((target_ - measured) - error_);
      deriv_ += a_d_ * ((error_ - e_prev) / dt_ - deriv_);
    }
    if (!freeze_i) integ_ = std::clamp(integ_ + p_.i * error_ * dt_, -p_.imax, p_.imax);
    return p_.p * error_ + integ_ + p_.d * deriv_ + p_.ff * target_;
  }

 private:
  double alpha(double hz) const { return hz > 0.0 ? dt_ / (dt_ + 1.0 / (2.0 * M_PI * hz)) : 1.0; }
  RatePidParams p_;
  double dt_ = 1e-3, a_t_ = 1.0, a_e_ = 1.0, a_d_ = 1.0;
  bool first_ = true;
  double target_ = 0.0, error_ = 0.0, deriv_ = 0.0, integ_ = 0.0;
};

// Stock firmware's rate loop and mixer: body-rate PIDs → normalised roll/pitch/yaw (1 = each
// rotor ±0.5·T_max on that axis, ArduPilot's normalised quad-X factors) → torque → rotor thrusts
// by M_t⁻¹; limits: roll/pitch scaled to fit the rotor range, then yaw reduced to what fits,
// then the collective moved (ArduPilot's output_armed_stabilizing priorities).
class StockRateLoop {
 public:
  StockRateLoop(const MavlinkSimVehicleParams& p, const VehicleParams& vp, double dt) : vp_(vp), alloc_(vp) {
    const RatePidParams* axes[3] = {&p.rate_roll, &p.rate_pitch, &p.rate_yaw};
    for (int a = 0; a < 3; ++a) {
      pid_[a].configure(*axes[a], dt);
      tau_full_(a) = 0.5 * vp.rotor_thrust_max_N / alloc_.inverse().col(a + 1).cwiseAbs().maxCoeff();
    }
  }
  void reset() {
    for (RatePid& r : pid_) r.reset();
    sat_rp_ = sat_y_ = false;
  }
  // w_sp_B, w_B: FLU [rad/s]; thrust_frac: collective / (4 T_max).
  Vec4 thrusts(const Vec3& w_sp_B, const Vec3& w_B, double thrust_frac) {
    Vec3 tau;
    for (int a = 0; a < 3; ++a)
      tau(a) = std::clamp(pid_[a].update(w_sp_B(a), w_B(a), a < 2 ? sat_rp_ : sat_y_), -1.0, 1.0) * tau_full_(a);
    const Mat4& Mi = alloc_.inverse();
    const double lo = vp_.rotor_thrust_min_N, hi = vp_.rotor_thrust_max_N, range = hi - lo;
    auto span = [](const Vec4& v) { return v.maxCoeff() - v.minCoeff(); };
    Vec4 rp = Mi.col(1) * tau.x() + Mi.col(2) * tau.y();
    const Vec4 y = Mi.col(3) * tau.z();
    double s = 1.0;
    sat_rp_ = sat_y_ = false;
    if (span(rp) > range) {
      rp *= range / span(rp);
      s = 0.0;
      sat_rp_ = sat_y_ = true;
    } else if (span(rp + y) > range) {
      double a = 0.0, b = 1.0;  // span(rp + s·y) is convex in s with span(rp) ≤ range
      for (int k = 0; k < 30; ++k) {
        const double m = 0.5 * (a + b);
        (span(rp + m * y) <= range ? a : b) = m;
      }
      s = a;
      sat_y_ = true;
    }
    const Vec4 v = rp + s * y + Mi.col(0) * (thrust_frac * 4.0 * vp_.rotor_thrust_max_N);
    const double shift = std::min(std::max(0.0, lo - v.minCoeff()), hi - v.maxCoeff());
    return (v.array() + shift).cwiseMax(lo).cwiseMin(hi).matrix();
  }

 private:
  VehicleParams vp_;
  Allocation alloc_;
  RatePid pid_[3];
  Vec3 tau_full_;
  bool sat_rp_ = false, sat_y_ = false;
};

struct Peer {
  wire::Address addr;
  std::int64_t seen_ns = 0;
};

// This boot's session (the script's DPC_BOOT): with a state file the previous boot's number + 1
// (wrapping to 1 after 2^24 - 1), written back (fsync, rename) before the vehicle serves
// anything, so no two boots share a number; without one a random number.
std::uint32_t bootSession(const std::string& path) {
  constexpr std::uint32_t kMax = link::kSeqMod - 1;
  if (path.empty()) {
    std::random_device rd;
    return 1 + static_cast<std::uint32_t>(rd() % kMax);
  }
  unsigned long long prev = 0;
  if (std::FILE* f = std::fopen(path.c_str(), "r")) {
    const int n = std::fscanf(f, "%llu", &prev);
    std::fclose(f);
    if (n != 1 || prev > kMax) throw ConfigError("state_file", path + ": not a boot counter (0.." + std::to_string(kMax) + ")");
  } else if (errno != ENOENT) {
    throw ConfigError("state_file", path + ": " + std::strerror(errno));
  }
  const auto next = static_cast<std::uint32_t>(prev % kMax + 1);
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "w");
  bool ok = f != nullptr && std::fprintf(f, "%u\n", next) > 0 && std::fflush(f) == 0 && ::fsync(::fileno(f)) == 0;
  if (f != nullptr) ok = std::fclose(f) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0)
    throw ConfigError("state_file", path + ": cannot write the boot counter: " + std::strerror(errno));
  return next;
}

}  // namespace

struct MavlinkSimVehicle::Impl {
  Impl(const MavlinkSimVehicleParams& params, const VehicleParams& vehicle, std::optional<SigningKey> k,
       std::shared_ptr<SimulatedVehicle> s, std::uint64_t seed)
      : p((params.validate(), params)),
        vp((vehicle.validate(), vehicle)),
        ctrl(vehicle),
        rate_loop(p, vp, s ? s->simulator().dt() : 1e-3),
        key(k),
        sim(std::move(s)),
        ep(endpointParams(params, k)),
        session(bootSession(params.state_file)) {
    if (!sim) throw ConfigError("sim", "must not be null");
    if (p.lidar_format == SimLidarFormat::kLivoxSdk2) {
      if (!sim->params().lidar_enabled) throw ConfigError("lidar_format", "livox_sdk2 needs the simulated LiDAR (sim.lidar_enabled)");
      if (sim->params().lidar.model != LidarModel::kMid360)
        throw ConfigError("lidar_format", "livox_sdk2 needs the Mid-360 LiDAR model (sim.lidar.model: mid360)");
      livox = std::make_unique<LivoxSdk2Emulator>(sim->params().lidar, static_cast<livox::DataType>(p.livox_data_type),
                                                  p.livox_no_return_points);
    }
    sim->reset(seed);
    state = sim->simulator().state();
    hold_p = p.hold_p_W;
    cmd_thrust = Vec4::Constant(vp.hoverThrustPerRotorN());
    lidar_fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (lidar_fd < 0) throw ConfigError("socket", std::strerror(errno));
    const int sndbuf = 1 << 22;
    ::setsockopt(lidar_fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof(sndbuf));
    rx_buf.resize(1 << 16);
    scan_buf.reserve(1 << 17);
    events.reserve(256);
    peers.reserve(static_cast<std::size_t>(p.max_peers));
    t0_ns = monotonicNs();
  }
  ~Impl() {
    if (lidar_fd >= 0) ::close(lidar_fd);
  }

  static wire::EndpointParams endpointParams(const MavlinkSimVehicleParams& p, const std::optional<SigningKey>& key) {
    wire::EndpointParams e;
    e.bind_host = p.host;
    e.bind_port = p.port;
    e.key = key;
    e.sysid = link::kVehicleSysid;
    e.compid = link::kVehicleCompid;
    e.unsigned_ids = p.allow_unsigned_ids;
    e.accept_unsigned = p.usb_channel;  // ArduPilot's accept_unsigned_callback on channel 0
    return e;
  }

  double boot(std::int64_t now_ns) const { return static_cast<double>(now_ns - t0_ns) * 1e-9; }

  void event(std::int64_t now_ns, const std::string& text) {
    std::lock_guard<std::mutex> lock(ev_m);
    if (events.size() < 10000) events.push_back({boot(now_ns), text});
  }

  // ---- sending ---------------------------------------------------------------------------
  template <typename Pack>
  void toCompanion(Pack&& pack) {
    wire::Address to;
    {
      std::lock_guard<std::mutex> lock(peers_m);
      if (!companion) return;
      to = *companion;
    }
    ep.send(to, pack);
  }

  template <typename Pack>
  void broadcast(std::int64_t now, Pack&& pack) {
    wire::Address to[65];
    int n = 0;
    {
      std::lock_guard<std::mutex> lock(peers_m);
      const auto timeout = static_cast<std::int64_t>(p.peer_timeout_s * 1e9);
      peers.erase(std::remove_if(peers.begin(), peers.end(),
                                 [&](const Peer& q) {
                                   return now - q.seen_ns > timeout && !(companion && q.addr == *companion);
                                 }),
                  peers.end());
      bool companion_listed = false;
      for (const Peer& q : peers) {
        to[n++] = q.addr;
        companion_listed = companion_listed || (companion && q.addr == *companion);
      }
      if (companion && !companion_listed) to[n++] = *companion;  // a full table never drops it
    }
    for (int i = 0; i < n; ++i) ep.send(to[i], pack);
  }

  auto sessionPack() {
    return [this](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      char name[10] = {};  // the library copies all 10 bytes of the field
      std::strncpy(name, link::kSessionName, sizeof name);
      const auto t_ms = static_cast<std::uint32_t>((monotonicNs() - t0_ns) / 1000000);
      mavlink_msg_named_value_float_pack_status(s, c, st, msg, t_ms, name, static_cast<float>(session));
    };
  }

  auto collisionPack() {
    return [this](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      char name[10] = {};
      std::strncpy(name, link::kCollisionName, sizeof name);
      const auto t_ms = static_cast<std::uint32_t>((monotonicNs() - t0_ns) / 1000000);
      mavlink_msg_named_value_float_pack_status(s, c, st, msg, t_ms, name, 1.0f);
    };
  }

  auto touchdownPack(double speed_m_s) {
    return [this, speed_m_s](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      char name[10] = {};
      std::strncpy(name, link::kTouchdownName, sizeof name);
      const auto t_ms = static_cast<std::uint32_t>((monotonicNs() - t0_ns) / 1000000);
      mavlink_msg_named_value_float_pack_status(s, c, st, msg, t_ms, name, static_cast<float>(speed_m_s));
    };
  }

  auto heartbeatPack() {
    SimVehicleMode m;
    {
      std::lock_guard<std::mutex> lock(cmd_m);
      m = mode;
    }
    const std::uint32_t custom = m == SimVehicleMode::kHold        ? link::kCopterModeGuided
                                 : m == SimVehicleMode::kCompanion ? link::kCopterModeGuidedNoGps
                                                                   : link::kCopterModeLand;
    const bool armed = m != SimVehicleMode::kLanded && m != SimVehicleMode::kFailsafeCut;
    const std::uint8_t base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0);
    return [=](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      mavlink_msg_heartbeat_pack_status(s, c, st, msg, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, base, custom,
                                        MAV_STATE_ACTIVE);
    };
  }

  // ---- receive thread --------------------------------------------------------------------
  void rxLoop() {
    if (p.realtime_priority > 0 && setThreadRealtimePriority(p.realtime_priority)) ++rt_threads;
    pollfd fds[1] = {{ep.fd(), POLLIN, 0}};
    while (running.load()) {
      if (::poll(fds, 1, 20) <= 0) continue;
      wire::Address from;
      std::size_t n;
      while ((n = ep.receive(rx_buf.data(), rx_buf.size(), &from)) > 0) {
        const std::int64_t now = monotonicNs();
        ep.decode(rx_buf.data(), n, [&](const mavlink_message_t& m) {
          notePeer(from, now);
          handle(m, from, now);
        });
      }
    }
  }

  // The sender of an accepted (with a key: signed) message becomes a telemetry peer, as
  // ArduPilot's UDP link answers whoever talks to it; junk, unsigned or wrongly signed datagrams
  // never take a place in the table (eight of them would otherwise fill it and starve the
  // companion).
  void notePeer(const wire::Address& from, std::int64_t now) {
    bool is_new = false;
    {
      std::lock_guard<std::mutex> lock(peers_m);
      auto it = std::find_if(peers.begin(), peers.end(), [&](const Peer& q) { return q.addr == from; });
      if (it != peers.end()) {
        it->seen_ns = now;
      } else if (static_cast<int>(peers.size()) < p.max_peers) {
        peers.push_back({from, now});
        is_new = true;
      }
    }
    if (is_new) {
      ep.send(from, heartbeatPack());
      ep.send(from, sessionPack());
    }
  }

  void handle(const mavlink_message_t& m, const wire::Address& from, std::int64_t now) {
    switch (m.msgid) {
      case MAVLINK_MSG_ID_HEARTBEAT: {
        std::lock_guard<std::mutex> lock(peers_m);
        if (!companion) companion = from;
        break;
      }
      case MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: {
        if (p.firmware != SimFirmware::kLuaScript) {  // stock Copter does not handle it
          std::lock_guard<std::mutex> lock(cmd_m);
          ++commands_ignored;
          break;
        }
        mavlink_set_actuator_control_target_t x;
        mavlink_msg_set_actuator_control_target_decode(&m, &x);
        command(x, m.sysid, m.compid, from, now);
        break;
      }
      case MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: {
        if (p.firmware != SimFirmware::kStock) {  // the script registers only for #139
          std::lock_guard<std::mutex> lock(cmd_m);
          ++commands_ignored;
          break;
        }
        mavlink_set_attitude_target_t x;
        mavlink_msg_set_attitude_target_decode(&m, &x);
        attitudeTarget(x, from, now);
        break;
      }
      case MAVLINK_MSG_ID_TIMESYNC: {
        mavlink_timesync_t x;
        mavlink_msg_timesync_decode(&m, &x);
        if (x.tc1 == 0) {
          const std::int64_t tc1 = std::max<std::int64_t>(1, now - t0_ns);
          const std::int64_t ts1 = x.ts1;
          ep.send(from, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
            mavlink_msg_timesync_pack_status(s, c, st, msg, tc1, ts1);
          });
        }
        break;
      }
      case MAVLINK_MSG_ID_NAMED_VALUE_INT: {
        mavlink_named_value_int_t x;
        mavlink_msg_named_value_int_decode(&m, &x);
        if (std::strncmp(x.name, link::kLidarPortName, 10) != 0 || x.value <= 0 || x.value > 65535) break;
        std::lock_guard<std::mutex> lock(peers_m);
        if (!companion || *companion == from) {
          companion = from;
          lidar_port = x.value;
        }
        break;
      }
      case MAVLINK_MSG_ID_ODOMETRY:
        ++odometry_in;
        break;
      case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: {
        mavlink_param_request_list_t x;
        mavlink_msg_param_request_list_decode(&m, &x);
        if (forUs(x.target_system)) sendParameterList(from);
        break;
      }
      case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t x;
        mavlink_msg_param_request_read_decode(&m, &x);
        if (forUs(x.target_system)) readParameter(x, from);
        break;
      }
      case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t x;
        mavlink_msg_param_set_decode(&m, &x);
        if (forUs(x.target_system)) setParameter(x, now);
        break;
      }
      case MAVLINK_MSG_ID_SETUP_SIGNING: {
        mavlink_setup_signing_t x;
        mavlink_msg_setup_signing_decode(&m, &x);
        if (forUs(x.target_system)) setupSigning(x, now);
        break;
      }
      default:
        break;
    }
  }

  // ArduPilot's routing handles a message locally when it is addressed to it or broadcast.
  static bool forUs(std::uint8_t target_system) {
    return target_system == 0 || target_system == link::kVehicleSysid;
  }

  // ---- parameters (GCS_Param.cpp) ---------------------------------------------------------
  void sendParamValue(const wire::Address& to, const SimParam& q, std::uint16_t count, std::uint16_t index) {
    char id[16] = {};  // NUL-padded, no terminator at 16 characters (the library copies 16)
    std::memcpy(id, q.name.data(), std::min<std::size_t>(q.name.size(), sizeof id));
    ep.send(to, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      mavlink_msg_param_value_pack_status(s, c, st, msg, id, q.value, static_cast<std::uint8_t>(q.type), count, index);
    });
  }

  void sendParameterList(const wire::Address& to) {
    std::vector<SimParam> table;
    {
      std::lock_guard<std::mutex> lock(param_m);
      table = params;
    }
    const auto count = static_cast<std::uint16_t>(table.size());
    const int skip = p.param_list_skip_every;
    for (std::size_t i = 0; i < table.size(); ++i) {
      if (skip > 0 && static_cast<int>(i % static_cast<std::size_t>(skip)) == skip - 1) continue;
      sendParamValue(to, table[i], count, static_cast<std::uint16_t>(i));
    }
  }

  // Index of the parameter named by a 16-character, possibly unterminated field; -1 if none.
  int findParameter(const char (&id)[16]) const {
    const std::string name(id, strnlen(id, sizeof id));
    for (std::size_t i = 0; i < params.size(); ++i)
      if (params[i].name == name) return static_cast<int>(i);
    return -1;
  }

  void readParameter(const mavlink_param_request_read_t& x, const wire::Address& to) {
    SimParam q;
    std::uint16_t count = 0, index = 0;
    {
      std::lock_guard<std::mutex> lock(param_m);
      count = static_cast<std::uint16_t>(params.size());
      int i = -1;
      if (x.param_index != -1) {
        i = x.param_index >= 0 && x.param_index < static_cast<int>(params.size()) ? x.param_index : -1;
        index = static_cast<std::uint16_t>(x.param_index);
      } else {
        i = findParameter(x.param_id);
        index = 0xFFFF;  // the request's -1, as ArduPilot echoes it
      }
      if (i < 0) return;  // unknown: no reply
      q = params[static_cast<std::size_t>(i)];
    }
    sendParamValue(to, q, count, index);
  }

  void setParameter(const mavlink_param_set_t& x, std::int64_t now) {
    if (!std::isfinite(x.param_value)) return;
    SimParam q;
    std::uint16_t count = 0;
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(param_m);
      const int i = findParameter(x.param_id);
      if (i < 0) return;
      SimParam& stored = params[static_cast<std::size_t>(i)];
      const float v = arduPilotStoredValue(stored.type, x.param_value);
      changed = v != stored.value;
      stored.value = v;
      q = stored;
      count = static_cast<std::uint16_t>(params.size());
      if (changed) ++param_sets;
    }
    if (changed) {
      char text[96];
      std::snprintf(text, sizeof text, "parameter %s set to %g", q.name.c_str(), static_cast<double>(q.value));
      event(now, text);
    }
    broadcast(now, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
      char id[16] = {};
      std::memcpy(id, q.name.data(), std::min<std::size_t>(q.name.size(), sizeof id));
      mavlink_msg_param_value_pack_status(s, c, st, msg, id, q.value, static_cast<std::uint8_t>(q.type), count, 0xFFFF);
    });
  }

  // ---- SETUP_SIGNING (GCS_Signing.cpp) ----------------------------------------------------
  void setupSigning(const mavlink_setup_signing_t& x, std::int64_t now) {
    bool all_zero = x.initial_timestamp == 0;
    for (std::uint8_t b : x.secret_key) all_zero = all_zero && b == 0;
    std::optional<SigningKey> k;
    if (!all_zero) {
      SigningKey nk;
      std::memcpy(nk.data(), x.secret_key, 32);
      k = nk;
    }
    // load_signing_key: one minute past the stored timestamp, so frames signed before the
    // key's last save cannot be replayed.
    constexpr std::uint64_t kOneMinute = 60ULL * 100ULL * 1000ULL;  // 10 µs units
    ep.setKey(k, x.initial_timestamp + kOneMinute);
    {
      std::lock_guard<std::mutex> lock(key_m);
      key = k;
      ++setup_signing;
    }
    event(now, all_zero ? "SETUP_SIGNING: signing off" : "SETUP_SIGNING: new signing key");
  }

  // The checks of one message on its own: sender, group, target, all eight controls finite,
  // fractions in [0, 1], integral sequence number and companion session (≥ 1).
  static bool wellFormed(const mavlink_set_actuator_control_target_t& x, std::uint8_t sysid, std::uint8_t compid) {
    bool ok = sysid == link::kCompanionSysid && compid == link::kCompanionCompid &&
              x.group_mlx == link::kCommandGroup && x.target_system == link::kVehicleSysid &&
              (x.target_component == link::kVehicleCompid || x.target_component == 0);
    for (int i = 0; i < 8 && ok; ++i) ok = std::isfinite(x.controls[i]);
    for (int i = 0; i < 4 && ok; ++i) ok = x.controls[i] >= 0.0f && x.controls[i] <= 1.0f;
    const auto integral = [](float v) { return v >= 0.0f && v < static_cast<float>(link::kSeqMod) && v == std::floor(v); };
    return ok && integral(x.controls[4]) && integral(x.controls[7]) && x.controls[7] >= 1.0f;
  }

  // The script's acceptance rules (dapcf_rotor.lua): from the companion (DPC_SYSID/COMPID),
  // our group, addressed to us, all eight controls finite, fractions in [0, 1], an integral
  // sequence number, bound to this boot's session, and a companion session: the current one with
  // a sequence newer than the last (mod 2^24), or a new one, which takes over.
  void command(const mavlink_set_actuator_control_target_t& x, std::uint8_t sysid, std::uint8_t compid,
               const wire::Address& from, std::int64_t now) {
    bool ok = wellFormed(x, sysid, compid) && !p.usb_channel;  // the script refuses channel 0
    const bool this_boot = ok && x.controls[6] == static_cast<float>(session);
    const auto seq = ok ? static_cast<std::uint32_t>(x.controls[4]) : 0u;
    const auto csession = ok ? static_cast<std::uint32_t>(x.controls[7]) : 0u;
    std::uint64_t accepted = 0;
    std::string takeover;
    {
      std::lock_guard<std::mutex> lock(cmd_m);
      if (ok && !this_boot) ++rejected_session;
      ok = ok && this_boot;
      const bool new_companion = csession != companion_session;
      if (ok && last_seq >= 0 && !new_companion) {
        const std::uint32_t d = (seq - static_cast<std::uint32_t>(last_seq)) % link::kSeqMod;
        ok = d != 0 && d < link::kSeqMod / 2;
      }
      // The cut failsafe disarms (as the script does): nothing hands the motors back.
      if (mode == SimVehicleMode::kFailsafeCut) ok = false;
      if (!ok) {
        ++commands_rejected;
        return;
      }
      if (new_companion && companion_session != 0)
        takeover = "companion session " + std::to_string(csession) + " took over from " + std::to_string(companion_session);
      companion_session = csession;
      last_seq = seq;
      accepted = ++commands_accepted;
      last_cmd_ns = now;
      for (int i = 0; i < 4; ++i) cmd_thrust(i) = static_cast<double>(x.controls[i]) * vp.rotor_thrust_max_N;
      if (x.controls[5] >= 0.5f) cmd_thrust.setConstant(vp.rotor_thrust_min_N);
      takeControl();
    }
    if (!takeover.empty()) event(now, takeover);
    if (!pending_event.empty()) {
      event(now, pending_event);
      pending_event.clear();
    }
    {
      std::lock_guard<std::mutex> lock(peers_m);
      companion = from;
    }
    if (accepted % static_cast<std::uint64_t>(p.ack_every) == 0) {
      const auto t_ms = static_cast<std::uint32_t>((now - t0_ns) / 1000000);
      const auto value = static_cast<float>(seq);
      char name[10] = {};  // the library copies all 10 bytes of the field
      std::strncpy(name, link::kAckName, sizeof name);
      ep.send(from, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* msg) {
        mavlink_msg_named_value_float_pack_status(s, c, st, msg, t_ms, name, value);
      });
    }
  }

  // Stock GUIDED_NOGPS: addressed to us, attitude ignored with body rates and thrust used
  // (type_mask bits 0-2 and 6 clear, bit 7 set), finite, thrust in [0, 1]. Replays are the
  // signature's business (MAVLink 2 timestamps); the message has no sequence of its own.
  void attitudeTarget(const mavlink_set_attitude_target_t& x, const wire::Address& from, std::int64_t now) {
    constexpr std::uint8_t kRates = 0b00000111, kThrust = 0b01000000, kAttitude = 0b10000000;
    const bool ok = x.target_system == link::kVehicleSysid &&
                    (x.target_component == link::kVehicleCompid || x.target_component == 0) &&
                    (x.type_mask & (kRates | kThrust | kAttitude)) == kAttitude && std::isfinite(x.body_roll_rate) &&
                    std::isfinite(x.body_pitch_rate) && std::isfinite(x.body_yaw_rate) && std::isfinite(x.thrust) &&
                    x.thrust >= 0.0f && x.thrust <= 1.0f;
    {
      std::lock_guard<std::mutex> lock(cmd_m);
      if (!ok) {
        ++commands_rejected;
        return;
      }
      ++commands_accepted;
      last_cmd_ns = now;
      const Vec3 w_frd(x.body_roll_rate, x.body_pitch_rate, x.body_yaw_rate);
      att_w_B = fluToFrd(w_frd).cwiseMax(-p.max_body_rate_rad_s).cwiseMin(p.max_body_rate_rad_s);  // FRD → FLU
      att_thrust = x.thrust;
      have_att = true;
      takeControl();
    }
    if (!pending_event.empty()) {
      event(now, pending_event);
      pending_event.clear();
    }
    std::lock_guard<std::mutex> lock(peers_m);
    companion = from;
  }

  // Under cmd_m: an accepted command hands control to the companion.
  void takeControl() {
    if (mode == SimVehicleMode::kHold) {
      mode = SimVehicleMode::kCompanion;
      pending_event = "companion took control";
      rate_reset = true;
    } else if (mode == SimVehicleMode::kFailsafeLand) {
      pending_event = std::string("commands back: control to the companion (was ") + toString(mode) + ")";
      mode = SimVehicleMode::kCompanion;
      rate_reset = true;
    }
  }

  // ---- physics thread --------------------------------------------------------------------
  // What the flight controller's core acts on: the receive thread's accepted commands, the mode
  // and the hold point. Copied under cmd_m for a normal tick; a stalled stretch flies a copy.
  struct FcState {
    SimVehicleMode mode = SimVehicleMode::kHold;
    Vec4 cmd_thrust = Vec4::Zero();
    std::int64_t last_cmd_ns = 0;
    Vec3 hold_p = Vec3::Zero();
    Vec3 att_w_B = Vec3::Zero();
    double att_thrust = 0.0;
    bool rate_reset = false;
  };
  FcState fcState() const {  // under cmd_m
    return {mode, cmd_thrust, last_cmd_ns, hold_p, att_w_B, att_thrust, rate_reset};
  }

  // The core's rotor outputs at tick time now: the override while it is live (the command
  // timeout), else the failsafe's own controllers. w_meas_B: its gyro (FLU), for the rate loop.
  Vec4 fcThrusts(FcState& c, std::int64_t now, const VehicleState& st, const Vec3& w_meas_B) {
    if (c.mode == SimVehicleMode::kCompanion && now - c.last_cmd_ns > static_cast<std::int64_t>(p.command_timeout_s * 1e9)) {
      c.mode = p.failsafe == VehicleFailsafe::kLand ? SimVehicleMode::kFailsafeLand : SimVehicleMode::kFailsafeCut;
      char text[96];
      std::snprintf(text, sizeof text, "command timeout (%.0f ms > %.0f ms): %s",
                    static_cast<double>(now - c.last_cmd_ns) * 1e-6, p.command_timeout_s * 1e3,
                    p.failsafe == VehicleFailsafe::kLand ? "land" : "cut");
      pending_phys_event = text;
      c.hold_p = st.p_W;
    }
    switch (c.mode) {
      case SimVehicleMode::kCompanion:
        if (p.firmware == SimFirmware::kStock) {
          if (c.rate_reset) {
            rate_loop.reset();
            c.rate_reset = false;
          }
          return rate_loop.thrusts(c.att_w_B, w_meas_B, c.att_thrust);
        }
        return c.cmd_thrust;
      case SimVehicleMode::kHold:
        return ctrl.thrusts(st, c.hold_p, p.hold_yaw_rad, nullptr);
      case SimVehicleMode::kFailsafeLand: {
        if (st.p_W.z() < p.ground_z_m + 0.12 && std::abs(st.v_W.z()) < 0.1) {
          c.mode = SimVehicleMode::kLanded;
          pending_phys_event = "landed (failsafe)";
        }
        const double v_down = -0.5;
        return ctrl.thrusts(st, c.hold_p, p.hold_yaw_rad, &v_down);
      }
      default:
        return Vec4::Constant(vp.rotor_thrust_min_N);
    }
  }

  // A normal tick: the live state, the physics thread's changes written back.
  Vec4 rotorThrusts(std::int64_t now, const VehicleState& st, const Vec3& w_meas_B, FcState* seen) {
    std::lock_guard<std::mutex> lock(cmd_m);
    FcState c = fcState();
    const Vec4 out = fcThrusts(c, now, st, w_meas_B);
    mode = c.mode;
    hold_p = c.hold_p;
    rate_reset = c.rate_reset;
    *seen = c;
    return out;
  }

  // After a stalled stretch: what the core did in it becomes the live state, unless a command
  // accepted after the stall (the receive thread runs again) has handed control back already.
  void endStall(const FcState& c, std::int64_t stall_cmd_ns) {
    std::lock_guard<std::mutex> lock(cmd_m);
    const bool commanded_since = last_cmd_ns != stall_cmd_ns;
    if (c.mode == SimVehicleMode::kFailsafeCut || c.mode == SimVehicleMode::kLanded || !commanded_since) {
      mode = c.mode;
      hold_p = c.hold_p;
    } else if (c.mode == SimVehicleMode::kFailsafeLand && mode == SimVehicleMode::kCompanion) {
      pending_phys_event = "commands back after the stall: control to the companion (was failsafe_land)";
    }
  }

  void physicsLoop(double duration_s) {
    if (p.realtime_priority > 0 && setThreadRealtimePriority(p.realtime_priority)) ++rt_threads;
    const double dt = sim->simulator().dt();
    const auto dt_ns = static_cast<std::int64_t>(std::llround(dt * 1e9));
    const int imu_every = std::max(1, static_cast<int>(std::lround(1.0 / (dt * p.imu_rate_hz))));
    std::int64_t k = 0, imu_n = 0, catchup = 0;
    std::int64_t stalled_until_ns = 0;  // ticks due before this were missed by a stall
    FcState last_fc, stall_fc;          // the core's state at the last on-time tick; in a stall
    bool in_stall = false;
    bool collision_sent = false;  // DPC_COLL broadcast once at the contact (then with each heartbeat)
    bool resting = false;         // touched down: landed and disarmed, nothing left to simulate
    double next_att = 0.0, next_hb = 0.0;
    VehicleFeedback fb;
    VehicleState st = sim->simulator().state();
    RotorCommand rc;
    std::uint32_t scan_seq = 0;
    Vec3 gyro_B = st.w_B;  // until the first IMU sample
    while (running.load()) {
      const double t = static_cast<double>(k + 1) * dt;
      if (t > duration_s) break;
      const std::int64_t deadline = t0_ns + (k + 1) * dt_ns;
      std::int64_t now = monotonicNs();
      if (now < deadline) {
        sleepUntilNs(deadline);
        catchup = 0;
      } else if (now - deadline > dt_ns) {
        ++overruns;
        // Late ticks run back to back, at most max_catchup_steps before one pause to let
        // the receive thread in.
        if (++catchup >= p.max_catchup_steps) {
          catchup = 0;
          std::this_thread::yield();
        }
      }
      now = monotonicNs();
      const std::int64_t late_ns = now - deadline;
      // A tick found more than one period late: this process was stopped (or not scheduled),
      // and the ticks due before now are physical time that passed meanwhile. What stalls on a
      // real vehicle is its link and script side (the MAVLink stream, the Lua script); the
      // flight controller's core keeps its 400 Hz loop: the last override runs out after the
      // command timeout (set_output_pwm_chan_timeout) and its failsafe flies on its own sensors.
      // So those ticks fly the core's state of the last on-time tick, timed by their own
      // deadlines; commands the receive thread accepts after the stall count from now.
      if (k > 0 && deadline >= stalled_until_ns && late_ns > dt_ns) {
        stalled_until_ns = now;
        if (!in_stall) {  // not the catching up of the stall before: a new one
          stall_fc = last_fc;
          ++fc_stalls;
        }
      }
      if (resting) {  // on the floor, disarmed: only the heartbeat and the touchdown record
        ++k;
        if (t >= next_hb) {
          next_hb = t + 1.0 / p.heartbeat_rate_hz;
          broadcast(now, heartbeatPack());
          broadcast(now, sessionPack());
          broadcast(now, touchdownPack(touchdown_speed));
        }
        continue;
      }
      const bool stalled = k > 0 && deadline < stalled_until_ns;
      rc.t_s = sim->simulator().time();
      if (stalled) {
        ++fc_held_ticks;
        rc.thrust_N = fcThrusts(stall_fc, deadline, st, gyro_B);
        in_stall = true;
      } else {
        if (in_stall) endStall(stall_fc, last_fc.last_cmd_ns);
        in_stall = false;
        rc.thrust_N = rotorThrusts(now, st, gyro_B, &last_fc);
      }
      if (!pending_phys_event.empty()) {
        event(now, pending_phys_event);
        pending_phys_event.clear();
      }
      sim->sendRotorCommand(rc);
      sim->step(t, &fb);
      const std::int64_t step_ns = monotonicNs() - now;
      st = sim->simulator().state();
      if (fb.sensors.has_imu && fb.sensors.imu.gyro_B.allFinite()) gyro_B = fb.sensors.imu.gyro_B;
      ++k;
      {
        std::lock_guard<std::mutex> lock(state_m);
        max_step_s = std::max(max_step_s, static_cast<double>(step_ns) * 1e-9);
        max_wake_late_s = std::max(max_wake_late_s, static_cast<double>(late_ns) * 1e-9);
        state = st;
        steps = static_cast<std::uint64_t>(k);
        sim_time = sim->simulator().time();
        max_lag = std::max(max_lag, boot(now) - sim_time);
        if (std::isfinite(fb.clearance_m))
          min_clearance = std::isfinite(min_clearance) ? std::min(min_clearance, fb.clearance_m) : fb.clearance_m;
        if (fb.collided && !collided && !touched_down) {
          contact = fb.contact.point_W;
          const double speed = st.v_W.norm();
          const double tilt = std::acos(std::clamp(rotationFromWxyz<double>(st.q_WB)(2, 2), -1.0, 1.0));
          char text[128];
          if (isTouchdown(fb.contact, st, p)) {
            touched_down = true;
            touchdown_speed = speed;
            std::snprintf(text, sizeof text, "touchdown at [%.3f, %.3f, %.3f], %.2f m/s, tilt %.0f deg: landed",
                          contact.x(), contact.y(), contact.z(), speed, tilt * 180.0 / M_PI);
          } else {
            collided = true;
            std::snprintf(text, sizeof text, "collision at [%.3f, %.3f, %.3f]", contact.x(), contact.y(), contact.z());
          }
          pending_phys_event = text;
        }
      }
      if (!pending_phys_event.empty()) {
        event(now, pending_phys_event);
        pending_phys_event.clear();
      }
      telemetry(fb, t, now, &imu_n, imu_every, &next_att, &scan_seq);
      bool now_resting = false;
      {
        std::lock_guard<std::mutex> lock(state_m);
        now_resting = touched_down;
      }
      if (now_resting) {
        {
          std::lock_guard<std::mutex> lock(cmd_m);
          mode = SimVehicleMode::kLanded;
        }
        resting = true;
        broadcast(now, touchdownPack(touchdown_speed));
        continue;
      }
      const bool just_collided = fb.collided && !collision_sent;
      if (just_collided) {
        collision_sent = true;
        broadcast(now, collisionPack());
      }
      if (t >= next_hb) {
        next_hb = t + 1.0 / p.heartbeat_rate_hz;
        broadcast(now, heartbeatPack());
        broadcast(now, sessionPack());
        if (collision_sent) broadcast(now, collisionPack());
      }
    }
    {
      std::lock_guard<std::mutex> lock(done_m);
      done = true;
    }
    done_cv.notify_all();
  }

  void telemetry(const VehicleFeedback& fb, double t, std::int64_t now, std::int64_t* imu_n, int imu_every,
                 double* next_att, std::uint32_t* scan_seq) {
    const SensorOutputs& s = fb.sensors;
    if (s.has_imu && ++*imu_n % imu_every == 0) {
      const Vec3 f = fluToFrd(s.imu.specific_force_B), w = fluToFrd(s.imu.gyro_B);
      const auto t_us = static_cast<std::uint64_t>(std::llround(s.imu.t_s * 1e6));
      toCompanion([&](std::uint8_t sy, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
        mavlink_msg_highres_imu_pack_status(sy, c, st, m, t_us, static_cast<float>(f.x()), static_cast<float>(f.y()),
                                            static_cast<float>(f.z()), static_cast<float>(w.x()),
                                            static_cast<float>(w.y()), static_cast<float>(w.z()), 0, 0, 0, 0, 0, 0,
                                            0, 0b111111, 0);
      });
    }
    if (s.has_rotor_speed) {
      std::uint16_t rpm[4];
      for (int i = 0; i < 4; ++i)
        rpm[i] = static_cast<std::uint16_t>(std::clamp(std::round(s.rotor_speed.rpm(i)), 0.0, 65535.0));
      const std::uint8_t z8[4] = {0, 0, 0, 0};
      const std::uint16_t z16[4] = {0, 0, 0, 0};
      toCompanion([&](std::uint8_t sy, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
        mavlink_msg_esc_telemetry_1_to_4_pack_status(sy, c, st, m, z8, z16, z16, z16, rpm, z16);
      });
    }
    if (s.has_odometry) {
      const OdometrySample& o = s.odometry;
      const auto t_ms = static_cast<std::uint32_t>(std::llround(o.t_s * 1e3) & 0xFFFFFFFF);
      const Vec4 q = quatFluEnuToFrdNed(o.q_WB);
      const Vec3 w = fluToFrd(o.w_B), pn = enuToNed(o.p_W), vn = enuToNed(o.v_W);
      const float zero4[4] = {0, 0, 0, 0};
      broadcast(now, [&](std::uint8_t sy, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
        mavlink_msg_attitude_quaternion_pack_status(sy, c, st, m, t_ms, static_cast<float>(q(0)),
                                                    static_cast<float>(q(1)), static_cast<float>(q(2)),
                                                    static_cast<float>(q(3)), static_cast<float>(w.x()),
                                                    static_cast<float>(w.y()), static_cast<float>(w.z()), zero4);
      });
      broadcast(now, [&](std::uint8_t sy, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
        mavlink_msg_local_position_ned_pack_status(sy, c, st, m, t_ms, static_cast<float>(pn.x()),
                                                   static_cast<float>(pn.y()), static_cast<float>(pn.z()),
                                                   static_cast<float>(vn.x()), static_cast<float>(vn.y()),
                                                   static_cast<float>(vn.z()));
      });
      if (o.t_s >= *next_att) {  // ATTITUDE for ground stations
        *next_att = o.t_s + 1.0 / p.attitude_rate_hz;
        const Vec3 e = eulerZyx(q);
        broadcast(now, [&](std::uint8_t sy, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
          mavlink_msg_attitude_pack_status(sy, c, st, m, t_ms, static_cast<float>(e.x()), static_cast<float>(e.y()),
                                           static_cast<float>(e.z()), static_cast<float>(w.x()),
                                           static_cast<float>(w.y()), static_cast<float>(w.z()));
        });
      }
    }
    if (fb.has_scan) {
      wire::Address to;
      {
        std::lock_guard<std::mutex> lock(peers_m);
        if (!companion || lidar_port <= 0) return;
        to = *companion;
        to.sa.sin_port = htons(static_cast<std::uint16_t>(lidar_port));
      }
      const LidarScan& sc = sim->lastScan();
      if (!tx_enabled.load()) return;
      if (livox) {
        const int n = livox->encodeFrame(sc, &livox_packets);
        int sent = 0;
        for (int i = 0; i < n; ++i) {
          const std::vector<std::uint8_t>& b = livox_packets[static_cast<std::size_t>(i)];
          sent += ::sendto(lidar_fd, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&to.sa), sizeof(to.sa)) ==
                  static_cast<ssize_t>(b.size());
        }
        lidar_packets_sent += static_cast<std::uint64_t>(sent);
        if (n > 0 && sent == n) ++scans_sent;
        return;
      }
      std::optional<SigningKey> k;
      {
        std::lock_guard<std::mutex> lock(key_m);
        k = key;
      }
      if (packScan(k, ++*scan_seq, sc.t_s, sc.points_B.leftCols(sc.count), &scan_buf) &&
          ::sendto(lidar_fd, scan_buf.data(), scan_buf.size(), 0, reinterpret_cast<const sockaddr*>(&to.sa),
                   sizeof(to.sa)) == static_cast<ssize_t>(scan_buf.size())) {
        ++scans_sent;
        ++lidar_packets_sent;
      }
    }
    (void)t;
  }

  MavlinkSimVehicleParams p;
  VehicleParams vp;
  HoldController ctrl;
  StockRateLoop rate_loop;  // physics thread
  std::optional<SigningKey> key;
  std::shared_ptr<SimulatedVehicle> sim;
  wire::Endpoint ep;
  int lidar_fd = -1;
  std::unique_ptr<LivoxSdk2Emulator> livox;  // lidar_format livox_sdk2; physics thread
  std::vector<std::vector<std::uint8_t>> livox_packets;
  std::int64_t t0_ns = 0;
  std::thread phys, rx;
  std::atomic<bool> running{false}, tx_enabled{true};
  std::atomic<int> rt_threads{0};
  std::int64_t start_ns = 0;

  std::mutex done_m;
  std::condition_variable done_cv;
  bool done = false;

  std::vector<std::uint8_t> rx_buf, scan_buf;

  mutable std::mutex peers_m;
  std::vector<Peer> peers;
  std::optional<wire::Address> companion;
  int lidar_port = 0;

  mutable std::mutex cmd_m;
  SimVehicleMode mode = SimVehicleMode::kHold;
  Vec4 cmd_thrust;
  std::int64_t last_cmd_ns = 0;
  std::int64_t last_seq = -1;
  const std::uint32_t session;          // this boot's (DPC_BOOT)
  std::uint32_t companion_session = 0;  // in control; 0 = none yet
  std::uint64_t rejected_session = 0;
  Vec3 hold_p;
  std::uint64_t commands_accepted = 0, commands_rejected = 0, commands_ignored = 0;
  Vec3 att_w_B = Vec3::Zero();     // stock: rate setpoint FLU
  double att_thrust = 0.0;         // stock: collective / (4 T_max)
  bool have_att = false;
  bool rate_reset = true;
  std::string pending_event;       // receive thread
  std::string pending_phys_event;  // physics thread (set under cmd_m or state_m, sent after)

  mutable std::mutex ev_m;
  std::vector<LinkEvent> events;

  mutable std::mutex state_m;
  VehicleState state;
  std::uint64_t steps = 0;
  double sim_time = 0.0, max_lag = 0.0, min_clearance = kNaN, max_step_s = 0.0, max_wake_late_s = 0.0;
  bool collided = false;
  bool touched_down = false;
  double touchdown_speed = kNaN;
  Vec3 contact = nanVec3();

  std::atomic<std::uint64_t> overruns{0}, fc_stalls{0}, fc_held_ticks{0}, odometry_in{0}, scans_sent{0}, lidar_packets_sent{0};

  mutable std::mutex param_m;
  std::vector<SimParam> params;
  std::uint64_t param_sets = 0;

  mutable std::mutex key_m;  // `key` (the LiDAR tags use it; SETUP_SIGNING replaces it)
  std::uint64_t setup_signing = 0;
};

MavlinkSimVehicle::MavlinkSimVehicle(const MavlinkSimVehicleParams& params, const VehicleParams& vehicle,
                                     std::optional<SigningKey> key, std::shared_ptr<SimulatedVehicle> sim,
                                     std::uint64_t seed)
    : impl_(std::make_unique<Impl>(params, vehicle, key, std::move(sim), seed)) {}

MavlinkSimVehicle::~MavlinkSimVehicle() { stop(); }

void MavlinkSimVehicle::start(double duration_s) {
  if (std::isnan(duration_s) || duration_s <= 0.0) throw ConfigError("duration_s", "must be > 0");
  if (impl_->running.exchange(true)) return;
  impl_->t0_ns = monotonicNs();
  impl_->start_ns = impl_->t0_ns;
  impl_->rx = std::thread([this] { impl_->rxLoop(); });
  impl_->phys = std::thread([this, duration_s] { impl_->physicsLoop(duration_s); });
}

void MavlinkSimVehicle::stop() {
  impl_->running.store(false);
  if (impl_->phys.joinable()) impl_->phys.join();
  if (impl_->rx.joinable()) impl_->rx.join();
}

bool MavlinkSimVehicle::wait(double timeout_s) {
  std::unique_lock<std::mutex> lock(impl_->done_m);
  return impl_->done_cv.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_s)),
                                 [&] { return impl_->done; });
}

int MavlinkSimVehicle::localPort() const { return impl_->ep.localPort(); }

std::uint32_t MavlinkSimVehicle::session() const { return impl_->session; }

double MavlinkSimVehicle::bootSeconds() const { return impl_->boot(monotonicNs()); }

MavlinkSimVehicleRecord MavlinkSimVehicle::record() const {
  const Impl& i = *impl_;
  MavlinkSimVehicleRecord r;
  r.duration_s = i.start_ns ? static_cast<double>(monotonicNs() - i.start_ns) * 1e-9 : 0.0;
  {
    std::lock_guard<std::mutex> lock(i.state_m);
    r.physics_steps = i.steps;
    r.sim_time_s = i.sim_time;
    r.max_lag_s = i.max_lag;
    r.max_step_s = i.max_step_s;
    r.max_wake_late_s = i.max_wake_late_s;
    r.collided = i.collided;
    r.touched_down = i.touched_down;
    r.touchdown_speed_m_s = i.touchdown_speed;
    r.contact_point_W = i.contact;
    r.min_clearance_m = i.min_clearance;
  }
  {
    std::lock_guard<std::mutex> lock(i.cmd_m);
    r.mode = i.mode;
    r.commands_accepted = i.commands_accepted;
    r.commands_rejected = i.commands_rejected;
    r.commands_ignored = i.commands_ignored;
    r.rejected_session = i.rejected_session;
    r.companion_session = i.companion_session;
  }
  r.session = i.session;
  r.firmware = i.p.firmware;
  r.overruns = i.overruns.load();
  r.fc_stalls = i.fc_stalls.load();
  r.fc_held_ticks = i.fc_held_ticks.load();
  r.odometry_in = i.odometry_in.load();
  r.scans_sent = i.scans_sent.load();
  r.lidar_packets_sent = i.lidar_packets_sent.load();
  r.mavlink = i.ep.counters();
  r.realtime = i.rt_threads.load() == 2;
  r.signing = i.ep.signing();
  {
    std::lock_guard<std::mutex> lock(i.key_m);
    r.setup_signing = i.setup_signing;
  }
  {
    std::lock_guard<std::mutex> lock(i.param_m);
    r.param_sets = i.param_sets;
  }
  return r;
}

SimVehicleMode MavlinkSimVehicle::mode() const {
  std::lock_guard<std::mutex> lock(impl_->cmd_m);
  return impl_->mode;
}

Vec4 MavlinkSimVehicle::commandThrust() const {
  std::lock_guard<std::mutex> lock(impl_->cmd_m);
  return impl_->cmd_thrust;
}

Vec4 MavlinkSimVehicle::attitudeTarget() const {
  std::lock_guard<std::mutex> lock(impl_->cmd_m);
  if (!impl_->have_att) return nanVec4();
  Vec4 out;
  out << impl_->att_thrust, impl_->att_w_B;
  return out;
}

VehicleState MavlinkSimVehicle::state() const {
  std::lock_guard<std::mutex> lock(impl_->state_m);
  return impl_->state;
}

std::vector<LinkEvent> MavlinkSimVehicle::events() const {
  std::lock_guard<std::mutex> lock(impl_->ev_m);
  return impl_->events;
}

void MavlinkSimVehicle::setTransmitEnabled(bool on) {
  impl_->tx_enabled.store(on);
  impl_->ep.setTransmitEnabled(on);
}

void MavlinkSimVehicle::setParameters(const std::vector<std::pair<std::string, double>>& values) {
  std::vector<SimParam> table;
  table.reserve(values.size());
  if (values.size() > 0xFFFF) throw ConfigError("parameters", "more than 65535 parameters");
  for (const auto& [name, value] : values) {
    const std::string field = "parameters." + name.substr(0, 40);
    if (name.empty() || name.size() > 16) throw ConfigError(field, "a parameter name has 1 to 16 characters");
    for (char ch : name)
      if (!((ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_'))
        throw ConfigError(field, "a parameter name is made of A-Z, 0-9 and _");
    if (!std::isfinite(value)) throw ConfigError(field, "must be finite");
    for (const SimParam& q : table)
      if (q.name == name) throw ConfigError(field, "given twice");
    SimParam q;
    q.name = name;
    q.type = arduPilotParamType(name);
    q.value = arduPilotStoredValue(q.type, static_cast<float>(value));
    table.push_back(q);
  }
  std::lock_guard<std::mutex> lock(impl_->param_m);
  impl_->params = std::move(table);
}

std::vector<SimParam> MavlinkSimVehicle::parameters() const {
  std::lock_guard<std::mutex> lock(impl_->param_m);
  return impl_->params;
}

}  // namespace dapcf
