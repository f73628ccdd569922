#include "dapcf/link/companion_link.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <random>
#include <thread>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/runtime/clock.hpp"
#include "mavlink_endpoint.hpp"

namespace dapcf {

void CompanionLinkParams::validate() const {
  requireInRange("vehicle_port", vehicle_port, 1, 65535);
  requireInRange("bind_port", bind_port, 0, 65535);
  requireInRange("command_rate_hz", command_rate_hz, 1.0, 2000.0);
  requireInRange("telemetry_timeout_s", telemetry_timeout_s, 0.001, 10.0);
  requireInRange("command_max_telemetry_age_s", command_max_telemetry_age_s, 0.001, 10.0);
  requireInRange("timesync_rate_hz", timesync_rate_hz, 0.1, 100.0);
  requireInRange("heartbeat_rate_hz", heartbeat_rate_hz, 0.1, 50.0);
  requireInRange("attitude_rate_time_constant_s", attitude_rate_time_constant_s, 0.001, 1.0);
  requireInRange("round_trip_capacity", round_trip_capacity, 16, 1 << 22);
  requireInRange("realtime_priority", realtime_priority, 0, 99);
  requireInRange("lidar_port", lidar_port, 0, 65535);
  wire::makeAddress("lidar_host", lidar_host.empty() ? bind_host : lidar_host, lidar_port);
  if (!lidar_source_host.empty()) wire::makeAddress("lidar_source_host", lidar_source_host, 0);
  validateNested("livox", [&] { livox.validate(); });
}

namespace {

constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::min();

void sleepUntilNs(std::int64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1000000000), static_cast<long>(t_ns % 1000000000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

bool nameIs(const char (&name)[10], const char* want) { return std::strncmp(name, want, 10) == 0; }

struct PendingAtt {
  std::uint32_t t_ms = 0;
  bool valid = false;
  Vec4 q;
  Vec3 w;
};
struct PendingPos {
  std::uint32_t t_ms = 0;
  bool valid = false;
  Vec3 p, v;
};

}  // namespace

struct CompanionLink::Impl {
  Impl(const CompanionLinkParams& params, const VehicleParams& vehicle, std::optional<SigningKey> k,
       std::shared_ptr<ExternalVehicle> external)
      : p((params.validate(), params)),
        vp((vehicle.validate(), vehicle)),
        alloc(vehicle),
        key(k),
        ev(std::move(external)),
        ep(endpointParams(params, k)),
        peer(wire::makeAddress("vehicle_host", params.vehicle_host, params.vehicle_port)) {
    if (!ev) throw ConfigError("external", "must not be null");
    const std::string lidar_host = params.lidar_host.empty() ? params.bind_host : params.lidar_host;
    const wire::Address lb = wire::makeAddress("lidar_host", lidar_host, params.lidar_port);
    if (!params.lidar_source_host.empty()) {
      lidar_source = wire::makeAddress("lidar_source_host", params.lidar_source_host, 0).sa.sin_addr.s_addr;
      filter_source = true;
    }
    if (params.lidar_input == LidarInput::kLivoxSdk2) livox = std::make_unique<LivoxSdk2Receiver>(params.livox);
    lidar_fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    const int rcvbuf = 1 << 22;
    ::setsockopt(lidar_fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    if (lidar_fd < 0 || ::bind(lidar_fd, reinterpret_cast<const sockaddr*>(&lb.sa), sizeof(lb.sa)) != 0)
      throw ConfigError(params.lidar_host.empty() ? "bind_host" : "lidar_host",
                        "LiDAR socket " + lidar_host + ":" + std::to_string(params.lidar_port) + ": " + std::strerror(errno));
    wire::Address la;
    socklen_t len = sizeof(la.sa);
    ::getsockname(lidar_fd, reinterpret_cast<sockaddr*>(&la.sa), &len);
    lidar_port = la.port();
    rx_buf.resize(1 << 16);
    scan_buf.resize(1 << 17);
    scan_pts.resize(3, 8192);
    rtts.reserve(static_cast<std::size_t>(p.round_trip_capacity));
    for (auto& s : sent) s.seq = std::numeric_limits<std::uint32_t>::max();
    std::random_device rd;  // a new session per link: the vehicle lets it take over
    companion_session = 1 + static_cast<std::uint32_t>(rd() % (link::kSeqMod - 1));
  }
  ~Impl() {
    if (lidar_fd >= 0) ::close(lidar_fd);
  }

  static wire::EndpointParams endpointParams(const CompanionLinkParams& p, const std::optional<SigningKey>& key) {
    wire::EndpointParams e;
    e.bind_host = p.bind_host;
    e.bind_port = p.bind_port;
    e.key = key;
    e.sysid = link::kCompanionSysid;
    e.compid = link::kCompanionCompid;
    e.accept_unsigned = p.allow_unsigned_telemetry;
    return e;
  }

  // ---- receive thread --------------------------------------------------------------------
  void rxLoop() {
    if (p.realtime_priority > 0 && setThreadRealtimePriority(p.realtime_priority)) ++rt_threads;
    pollfd fds[2] = {{ep.fd(), POLLIN, 0}, {lidar_fd, POLLIN, 0}};
    while (running.load()) {
      if (::poll(fds, 2, 20) <= 0) continue;
      if (fds[0].revents & POLLIN) {
        wire::Address from;
        std::size_t n;
        while ((n = ep.receive(rx_buf.data(), rx_buf.size(), &from)) > 0) {
          const std::int64_t now = monotonicNs();
          const bool ours = from == peer;
          ep.decode(rx_buf.data(), n, [&](const mavlink_message_t& m) {
            if (ours)
              handle(m, now);
            else
              ep.countForeign();  // only the vehicle we talk to
          });
        }
      }
      if (fds[1].revents & POLLIN) {
        sockaddr_in from{};
        socklen_t len = sizeof(from);
        ssize_t n;
        while ((n = ::recvfrom(lidar_fd, scan_buf.data(), scan_buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &len)) >= 0) {
          len = sizeof(from);
          if (filter_source && from.sin_addr.s_addr != lidar_source) {
            ++lidar_foreign;
            continue;
          }
          if (livox)
            handleLivox(static_cast<std::size_t>(n));
          else
            handleScan(static_cast<std::size_t>(n));
        }
      }
    }
  }

  void handleScan(std::size_t n) {
    ScanHeader h;
    const std::size_t need = n > link::kScanHeaderBytes + link::kScanTagBytes
                                 ? (n - link::kScanHeaderBytes - link::kScanTagBytes) / 12 : 0;
    if (static_cast<Eigen::Index>(need) > scan_pts.cols()) scan_pts.resize(3, static_cast<Eigen::Index>(need));
    if (!unpackScan(key, scan_buf.data(), n, p.allow_unsigned_telemetry, &h, &scan_pts)) {
      ++scans_rejected;
      return;
    }
    const double t = timeToHost(static_cast<std::int64_t>(std::llround(h.t_boot_s * 1e9)), monotonicNs());
    ev->pushScan(t, scan_pts.leftCols(h.count));
    ++scans_rx;
  }

  // A Mid-360 keeps its own clock: the parser maps it to ours from the packets' arrival times
  // (no TIMESYNC with a sensor that does not speak MAVLink).
  void handleLivox(std::size_t n) {
    if (livox->addPacket(scan_buf.data(), n, monotonicNs())) {
      ev->pushScan(livox->frame());  // more points than the vehicle holds: cut, still delivered
      ++scans_rx;
    }
    std::lock_guard<std::mutex> lock(livox_m);
    livox_stats = livox->stats();
  }

  double timeToHost(std::int64_t vehicle_ns, std::int64_t now_ns) {
    std::lock_guard<std::mutex> lock(ts_m);
    return ts.toHostSeconds(vehicle_ns, now_ns);
  }

  void handle(const mavlink_message_t& m, std::int64_t now) {
    switch (m.msgid) {
      case MAVLINK_MSG_ID_HIGHRES_IMU: return onHighresImu(m, now);
      case MAVLINK_MSG_ID_SCALED_IMU: return onScaledImu(m, now);
      case MAVLINK_MSG_ID_ESC_TELEMETRY_1_TO_4: return onEscTelemetry(m, now);
      case MAVLINK_MSG_ID_ATTITUDE_QUATERNION: return onAttitude(m, now);
      case MAVLINK_MSG_ID_LOCAL_POSITION_NED: return onPosition(m, now);
      case MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: return onNamedFloat(m, now);
      case MAVLINK_MSG_ID_TIMESYNC: return onTimesync(m, now);
      case MAVLINK_MSG_ID_HEARTBEAT: return onHeartbeat(now);
      default: return;
    }
  }

  void onHighresImu(const mavlink_message_t& m, std::int64_t now) {
    mavlink_highres_imu_t x;
    mavlink_msg_highres_imu_decode(&m, &x);
    telemetry(now);
    ImuSample s;
    s.t_s = timeToHost(static_cast<std::int64_t>(x.time_usec) * 1000, now);
    s.specific_force_B = fluToFrd(Vec3(x.xacc, x.yacc, x.zacc));
    s.gyro_B = fluToFrd(Vec3(x.xgyro, x.ygyro, x.zgyro));
    ev->pushImu(s);
    ++imu_rx;
  }

  void onScaledImu(const mavlink_message_t& m, std::int64_t now) {
    mavlink_scaled_imu_t x;
    mavlink_msg_scaled_imu_decode(&m, &x);
    telemetry(now);
    ImuSample s;
    s.t_s = timeToHost(static_cast<std::int64_t>(x.time_boot_ms) * 1000000, now);
    s.specific_force_B = fluToFrd(Vec3(x.xacc, x.yacc, x.zacc) * 9.80665e-3);  // mg
    s.gyro_B = fluToFrd(Vec3(x.xgyro, x.ygyro, x.zgyro) * 1e-3);            // mrad/s
    ev->pushImu(s);
    ++imu_rx;
  }

  void onEscTelemetry(const mavlink_message_t& m, std::int64_t now) {
    mavlink_esc_telemetry_1_to_4_t x;
    mavlink_msg_esc_telemetry_1_to_4_decode(&m, &x);
    telemetry(now);
    RotorSpeedSample s;
    s.t_s = static_cast<double>(now) * 1e-9;  // the message carries no stamp
    s.rpm = Vec4(x.rpm[0], x.rpm[1], x.rpm[2], x.rpm[3]);
    ev->pushRotorSpeed(s);
    ++rotor_speed_rx;
  }

  // Attitude and position arrive as two messages with the same time_boot_ms: the second of a
  // pair completes an odometry sample.
  void onAttitude(const mavlink_message_t& m, std::int64_t now) {
    mavlink_attitude_quaternion_t x;
    mavlink_msg_attitude_quaternion_decode(&m, &x);
    telemetry(now);
    PendingAtt a;
    a.t_ms = x.time_boot_ms;
    a.valid = true;
    a.q = quatFluEnuToFrdNed(Vec4(x.q1, x.q2, x.q3, x.q4));  // its own inverse
    a.w = fluToFrd(Vec3(x.rollspeed, x.pitchspeed, x.yawspeed));
    {
      std::lock_guard<std::mutex> lock(w_m);
      last_w_B = a.w;
    }
    for (auto& pp : pend_pos)
      if (pp.valid && pp.t_ms == a.t_ms) {
        pp.valid = false;
        pushOdometry(a, pp, now);
        return;
      }
    pend_att[next_att++ % pend_att.size()] = a;
  }

  void onPosition(const mavlink_message_t& m, std::int64_t now) {
    mavlink_local_position_ned_t x;
    mavlink_msg_local_position_ned_decode(&m, &x);
    telemetry(now);
    PendingPos q;
    q.t_ms = x.time_boot_ms;
    q.valid = true;
    q.p = enuToNed(Vec3(x.x, x.y, x.z));
    q.v = enuToNed(Vec3(x.vx, x.vy, x.vz));
    for (auto& pa : pend_att)
      if (pa.valid && pa.t_ms == q.t_ms) {
        pa.valid = false;
        pushOdometry(pa, q, now);
        return;
      }
    pend_pos[next_pos++ % pend_pos.size()] = q;
  }

  void onNamedFloat(const mavlink_message_t& m, std::int64_t now) {
    mavlink_named_value_float_t x;
    mavlink_msg_named_value_float_decode(&m, &x);
    if (nameIs(x.name, link::kSessionName)) return onSession(x.value, now);
    if (nameIs(x.name, link::kAckName)) return onAck(x, now);
    if (nameIs(x.name, link::kCollisionName) && x.value >= 1.0f) {
      if (!reported_collision.exchange(true)) event(now, "the vehicle reports a collision");
      ev->reportCollision();
    }
    if (nameIs(x.name, link::kTouchdownName) && std::isfinite(x.value) && x.value >= 0.0f) {
      if (!reported_touchdown.exchange(true)) {
        char text[80];
        std::snprintf(text, sizeof text, "the vehicle reports a touchdown at %.2f m/s", static_cast<double>(x.value));
        event(now, text);
      }
      ev->reportTouchdown(x.value);
    }
  }

  // The vehicle's boot session (signed like all telemetry when we have a key): a new number
  // means the vehicle restarted; commands carry the newest.
  void onSession(float value, std::int64_t now) {
    if (!(value >= 1.0f) || value >= static_cast<float>(link::kSeqMod) || value != std::floor(value)) return;
    const auto s = static_cast<std::uint32_t>(value);
    std::uint32_t before;
    {
      std::lock_guard<std::mutex> lock(hb_m);
      before = vehicle_session.exchange(s);
    }
    if (before == s) return;
    hb_cv.notify_all();
    char text[96];
    if (before == 0)
      std::snprintf(text, sizeof text, "vehicle session %u (companion session %u)", s, companion_session);
    else
      std::snprintf(text, sizeof text, "vehicle session %u -> %u: the vehicle restarted", before, s);
    event(now, text);
  }

  void onAck(const mavlink_named_value_float_t& x, std::int64_t now) {
    if (!(x.value >= 0.0f) || x.value >= static_cast<float>(link::kSeqMod)) return;
    const auto seq = static_cast<std::uint32_t>(x.value);
    std::int64_t sent_ns = kNever;
    {
      std::lock_guard<std::mutex> lock(sent_m);
      Sent& s = sent[seq % sent.size()];
      if (s.seq == seq) {
        sent_ns = s.t_ns;
        s.seq = std::numeric_limits<std::uint32_t>::max();
      }
    }
    if (sent_ns == kNever) return;
    ++acks;
    std::lock_guard<std::mutex> lock(rtt_m);
    if (rtts.size() < rtts.capacity()) rtts.push_back(static_cast<double>(now - sent_ns) * 1e-9);
  }

  void onTimesync(const mavlink_message_t& m, std::int64_t now) {
    mavlink_timesync_t x;
    mavlink_msg_timesync_decode(&m, &x);
    if (x.tc1 == 0) return;
    std::lock_guard<std::mutex> lock(ts_m);
    ts.add(x.tc1, x.ts1, now);
  }

  void onHeartbeat(std::int64_t now) {
    telemetry(now);
    ++heartbeats_rx;
    {
      std::lock_guard<std::mutex> lock(hb_m);
      hb_seen = true;
    }
    hb_cv.notify_all();
  }

  void pushOdometry(const PendingAtt& a, const PendingPos& q, std::int64_t now) {
    OdometrySample s;
    s.t_s = timeToHost(static_cast<std::int64_t>(a.t_ms) * 1000000, now);
    s.p_W = q.p;
    s.q_WB = a.q;
    s.v_W = q.v;
    s.w_B = a.w;
    ev->pushOdometry(s);
    ++odometry_rx;
  }

  void telemetry(std::int64_t now) {
    ++telemetry_rx;
    const std::int64_t last = last_tel_ns.exchange(now);
    if (last == kNever) return;
    const std::int64_t gap = now - last;
    if (gap > max_gap_ns.load()) max_gap_ns.store(gap);  // only this thread writes
    if (lost.load()) {
      // Logged before the flag clears, so whoever sees the link back also finds the event
      // (only this thread clears it; the watchdog sets it only after a gap, and `last` is fresh).
      char text[64];
      std::snprintf(text, sizeof text, "telemetry back after %.0f ms", static_cast<double>(gap) * 1e-6);
      event(now, text);
      lost.store(false);
    }
  }

  void event(std::int64_t t_ns, const std::string& text) {
    std::lock_guard<std::mutex> lock(ev_m);
    if (events.size() < 10000) events.push_back({static_cast<double>(t_ns) * 1e-9, text});
  }

  // ---- transmit thread -------------------------------------------------------------------
  void txLoop() {
    if (p.realtime_priority > 0 && setThreadRealtimePriority(p.realtime_priority)) ++rt_threads;
    const auto period = static_cast<std::int64_t>(1e9 / p.command_rate_hz);
    const auto sync_period = static_cast<std::int64_t>(1e9 / p.timesync_rate_hz);
    const auto hb_period = static_cast<std::int64_t>(1e9 / p.heartbeat_rate_hz);
    std::int64_t next_sync = 0, next_hb = 0, last_tx = kNever;
    std::uint64_t last_seq = ev->latestCommand(nullptr);
    RotorCommand cmd;
    while (running.load()) {
      std::uint64_t seq = ev->waitCommand(last_seq, 0.005, &cmd);
      std::int64_t now = monotonicNs();
      if (seq != last_seq) {
        // Rate limit (90 % of the period: the inner loop's own jitter must not halve the
        // rate), then send the newest command.
        if (last_tx != kNever && now < last_tx + period * 9 / 10) {
          sleepUntilNs(last_tx + period * 9 / 10);
          seq = ev->latestCommand(&cmd);
          now = monotonicNs();
        }
        last_seq = seq;
        // Blind (no telemetry for command_max_telemetry_age_s, or lost): a command now would be
        // open loop on an estimate that is no longer measured (the inner loop winds up on the
        // frozen samples); none is sent, so the flight controller flies the last one sent until
        // its own command timeout hands the motors to its failsafe, which flies on its own
        // sensors. Sending resumes with the telemetry.
        const std::int64_t last_tel = last_tel_ns.load();
        const bool stale = last_tel != kNever &&
                           now - last_tel > static_cast<std::int64_t>(p.command_max_telemetry_age_s * 1e9);
        if (lost.load() || stale) {
          ++commands_withheld;
        } else if (cmd.thrust_N.allFinite()) {
          last_tx = now;
          sendCommand(cmd.thrust_N, now);
        }
      }
      if (now >= next_sync) {
        next_sync = now + sync_period;
        ep.send(peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
          mavlink_msg_timesync_pack_status(s, c, st, m, 0, now);
        });
      }
      if (now >= next_hb) {
        next_hb = now + hb_period;
        ep.send(peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
          mavlink_msg_heartbeat_pack_status(s, c, st, m, MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                            MAV_STATE_ACTIVE);
        });
        char name[10] = {};  // the library copies all 10 bytes of the field
        std::strncpy(name, link::kLidarPortName, sizeof name);
        ep.send(peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
          mavlink_msg_named_value_int_pack_status(s, c, st, m, 0, name, lidar_port);
        });
      }
      checkLink(now);
    }
  }

  void checkLink(std::int64_t now) {
    const std::int64_t last = last_tel_ns.load();
    const auto timeout = static_cast<std::int64_t>(p.telemetry_timeout_s * 1e9);
    if (last != kNever && now - last > timeout && !lost.exchange(true)) {
      char text[64];
      std::snprintf(text, sizeof text, "telemetry lost (> %.0f ms)", p.telemetry_timeout_s * 1e3);
      event(now, text);
    }
  }

  std::uint32_t sendCommand(const Vec4& thrust_N, std::int64_t now) {
    std::lock_guard<std::mutex> lock(cmd_m);
    seq = (seq + 1) % link::kSeqMod;
    {
      std::lock_guard<std::mutex> l2(sent_m);
      sent[seq % sent.size()] = {seq, now};
    }
    const std::uint32_t s_now = seq;
    if (p.mode == LinkCommandMode::kRotor) {
      float controls[8];
      const double tmax = vp.rotor_thrust_max_N;
      for (int i = 0; i < 4; ++i) controls[i] = static_cast<float>(std::clamp(thrust_N(i) / tmax, 0.0, 1.0));
      controls[4] = static_cast<float>(s_now);
      controls[5] = 0.0f;
      controls[6] = static_cast<float>(vehicle_session.load());  // 0 before the announcement: refused
      controls[7] = static_cast<float>(companion_session);
      ep.send(peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
        mavlink_msg_set_actuator_control_target_pack_status(s, c, st, m, static_cast<std::uint64_t>(now / 1000),
                                                            link::kCommandGroup, link::kVehicleSysid,
                                                            link::kVehicleCompid, controls);
      });
    } else {
      // Stock firmware: the torque of the command integrated over the FC rate loop's time
      // constant is the rate it should reach, ω_sp = ω + J⁻¹(τ − ω × Jω)·τ_rc; thrust ΣT/(4 T_max).
      Vec3 w;
      {
        std::lock_guard<std::mutex> l3(w_m);
        w = last_w_B;
      }
      const Vec4 wrench = alloc.wrench(thrust_N);
      const Vec3 J = vp.inertia_kg_m2;
      const Vec3 Jw = J.cwiseProduct(w);
      const Vec3 w_dot = (wrench.tail<3>() - w.cross(Jw)).cwiseQuotient(J);
      sendRateTarget(w + w_dot * p.attitude_rate_time_constant_s, thrust_N.sum() / (4.0 * vp.rotor_thrust_max_N),
                     now);
    }
    ++commands_sent;
    return s_now;
  }

  // w_sp_B: FLU [rad/s] (FRD on the wire); thrust: collective / (4 T_max), clamped to [0, 1].
  void sendRateTarget(const Vec3& w_sp_B, double thrust, std::int64_t now) {
    const Vec3 w_sp = fluToFrd(w_sp_B);
    const auto t = static_cast<float>(std::clamp(thrust, 0.0, 1.0));
    const float q[4] = {1.0f, 0.0f, 0.0f, 0.0f};
    ep.send(peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
      // type_mask 128: attitude ignored, body rates and thrust used.
      mavlink_msg_set_attitude_target_pack_status(s, c, st, m, static_cast<std::uint32_t>((now / 1000000) & 0xFFFFFFFF),
                                                  link::kVehicleSysid, link::kVehicleCompid, 128, q,
                                                  static_cast<float>(w_sp.x()), static_cast<float>(w_sp.y()),
                                                  static_cast<float>(w_sp.z()), t);
    });
  }

  CompanionLinkParams p;
  VehicleParams vp;
  Allocation alloc;
  std::optional<SigningKey> key;
  std::shared_ptr<ExternalVehicle> ev;
  std::atomic<bool> reported_collision{false};
  std::atomic<bool> reported_touchdown{false};
  wire::Endpoint ep;
  wire::Address peer;
  int lidar_fd = -1;
  int lidar_port = 0;
  bool filter_source = false;
  in_addr_t lidar_source = 0;
  std::unique_ptr<LivoxSdk2Receiver> livox;  // receive thread only
  mutable std::mutex livox_m;
  LivoxSdk2Stats livox_stats;                // copy for stats()
  std::atomic<std::uint64_t> lidar_foreign{0};
  std::thread rx, tx;
  std::atomic<bool> running{false};
  std::atomic<int> rt_threads{0};

  // receive-thread state
  std::vector<std::uint8_t> rx_buf, scan_buf;
  Eigen::Matrix3Xd scan_pts;
  std::array<PendingAtt, 8> pend_att{};
  std::array<PendingPos, 8> pend_pos{};
  std::size_t next_att = 0, next_pos = 0;
  mutable std::mutex ts_m;
  TimeSync ts;

  std::mutex cmd_m;  // command sequence and encoding
  std::uint32_t seq = 0;
  struct Sent {
    std::uint32_t seq;
    std::int64_t t_ns;
  };
  std::mutex sent_m;
  std::array<Sent, 4096> sent{};
  std::mutex rtt_m;
  std::vector<double> rtts;
  std::mutex w_m;
  Vec3 last_w_B = Vec3::Zero();

  std::atomic<std::int64_t> last_tel_ns{kNever}, max_gap_ns{0};
  std::atomic<bool> lost{false};
  std::atomic<std::uint64_t> commands_withheld{0};  // new commands not sent: telemetry stale or lost
  std::mutex ev_m;
  std::vector<LinkEvent> events;
  mutable std::mutex hb_m;
  mutable std::condition_variable hb_cv;
  bool hb_seen = false;
  std::atomic<std::uint32_t> vehicle_session{0};  // written under hb_m
  std::uint32_t companion_session = 0;            // set once, at construction
  std::atomic<std::uint64_t> telemetry_rx{0}, imu_rx{0}, rotor_speed_rx{0}, odometry_rx{0}, heartbeats_rx{0},
      commands_sent{0}, acks{0}, scans_rx{0}, scans_rejected{0};
};

CompanionLink::CompanionLink(const CompanionLinkParams& params, const VehicleParams& vehicle,
                             std::optional<SigningKey> key, std::shared_ptr<ExternalVehicle> external)
    : impl_(std::make_unique<Impl>(params, vehicle, key, std::move(external))) {}

CompanionLink::~CompanionLink() { stop(); }

void CompanionLink::start() {
  if (impl_->running.exchange(true)) return;
  impl_->rx = std::thread([this] { impl_->rxLoop(); });
  impl_->tx = std::thread([this] { impl_->txLoop(); });
}

void CompanionLink::stop() {
  impl_->running.store(false);
  if (impl_->rx.joinable()) impl_->rx.join();
  if (impl_->tx.joinable()) impl_->tx.join();
}

bool CompanionLink::waitHeartbeat(double timeout_s) const {
  std::unique_lock<std::mutex> lock(impl_->hb_m);
  return impl_->hb_cv.wait_for(lock, std::chrono::duration<double>(std::max(0.0, timeout_s)),
                               [&] {
                                 return impl_->hb_seen &&
                                        (impl_->p.mode != LinkCommandMode::kRotor || impl_->vehicle_session.load() != 0);
                               });
}

std::uint32_t CompanionLink::sendCommandNow(const Vec4& thrust_N) {
  if (!thrust_N.allFinite()) throw ConfigError("thrust_N", "must be finite");
  return impl_->sendCommand(thrust_N, monotonicNs());
}

void CompanionLink::sendRateTargetNow(const Vec3& w_B, double thrust_fraction) {
  if (!w_B.allFinite() || !std::isfinite(thrust_fraction)) throw ConfigError("w_B", "must be finite");
  impl_->sendRateTarget(w_B, thrust_fraction, monotonicNs());
  ++impl_->commands_sent;
}

void CompanionLink::sendOdometry(double t_mono_s, const Vec3& p_W, const Vec4& q_WB, const Vec3& v_W,
                                 const Vec3& w_B) {
  const Vec3 p = enuToNed(p_W);
  const Vec4 q = quatFluEnuToFrdNed(q_WB);
  const Vec3 v_b = rotationFromWxyz(q).transpose() * enuToNed(v_W);  // child frame BODY_FRD
  const Vec3 w = fluToFrd(w_B);
  float qf[4], cov[21];
  for (int i = 0; i < 4; ++i) qf[i] = static_cast<float>(q(i));
  for (float& c : cov) c = std::numeric_limits<float>::quiet_NaN();
  impl_->ep.send(impl_->peer, [&](std::uint8_t s, std::uint8_t c, mavlink_status_t* st, mavlink_message_t* m) {
    mavlink_msg_odometry_pack_status(s, c, st, m, static_cast<std::uint64_t>(t_mono_s * 1e6), MAV_FRAME_LOCAL_FRD,
                                     MAV_FRAME_BODY_FRD, static_cast<float>(p.x()), static_cast<float>(p.y()),
                                     static_cast<float>(p.z()), qf, static_cast<float>(v_b.x()),
                                     static_cast<float>(v_b.y()), static_cast<float>(v_b.z()),
                                     static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z()),
                                     cov, cov, 0, MAV_ESTIMATOR_TYPE_VIO, 100);
  });
}

CompanionLinkStats CompanionLink::stats() const {
  const Impl& i = *impl_;
  CompanionLinkStats s;
  s.mavlink = i.ep.counters();
  s.telemetry_rx = i.telemetry_rx.load();
  s.imu_rx = i.imu_rx.load();
  s.rotor_speed_rx = i.rotor_speed_rx.load();
  s.odometry_rx = i.odometry_rx.load();
  s.heartbeats_rx = i.heartbeats_rx.load();
  s.commands_sent = i.commands_sent.load();
  s.acks = i.acks.load();
  s.scans_rx = i.scans_rx.load();
  s.scans_rejected = i.scans_rejected.load();
  s.lidar_foreign = i.lidar_foreign.load();
  {
    std::lock_guard<std::mutex> lock(i.livox_m);
    s.livox = i.livox_stats;
  }
  s.max_gap_s = static_cast<double>(i.max_gap_ns.load()) * 1e-9;
  const std::int64_t last = i.last_tel_ns.load();
  s.last_telemetry_mono_s = last == kNever ? kNaN : static_cast<double>(last) * 1e-9;
  s.link_lost = i.lost.load();
  s.commands_withheld = i.commands_withheld.load();
  {
    std::lock_guard<std::mutex> lock(i.ts_m);
    s.timesync_valid = i.ts.synced();
    if (s.timesync_valid) {
      s.timesync_rtt_s = static_cast<double>(i.ts.rttNs()) * 1e-9;
      s.timesync_offset_s = static_cast<double>(i.ts.offsetNs()) * 1e-9;
    }
  }
  s.local_port = i.ep.localPort();
  s.lidar_port = i.lidar_port;
  s.realtime = i.rt_threads.load() == 2;
  s.vehicle_session = i.vehicle_session.load();
  s.companion_session = i.companion_session;
  return s;
}

std::vector<double> CompanionLink::takeRoundTrips() {
  std::vector<double> out;
  out.reserve(impl_->rtts.capacity());
  std::lock_guard<std::mutex> lock(impl_->rtt_m);
  out.swap(impl_->rtts);  // the receive thread keeps a reserved buffer
  return out;
}

std::vector<LinkEvent> CompanionLink::takeEvents() {
  std::lock_guard<std::mutex> lock(impl_->ev_m);
  std::vector<LinkEvent> out;
  out.swap(impl_->events);
  return out;
}

const std::shared_ptr<ExternalVehicle>& CompanionLink::external() const { return impl_->ev; }

}  // namespace dapcf
