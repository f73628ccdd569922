#pragma once
// Companion side of the vehicle link: MAVLink 2 over UDP to the flight controller
// (firmware/ardupilot/dapcf_rotor.lua) or to the simulated vehicle (MavlinkSimVehicle), feeding
// an ExternalVehicle. Two threads of its own, no Python in them:
//  - receive: poll() on the MAVLink and LiDAR sockets; frames, checks signatures, converts
//    NED/FRD → ENU/FLU, maps vehicle stamps to the host monotonic clock with TIMESYNC and pushes
//    IMU, rotor speed, odometry (ATTITUDE_QUATERNION + LOCAL_POSITION_NED of one time_boot_ms)
//    and scans into the ExternalVehicle; acknowledgements give the command round trip.
//  - transmit: waits on ExternalVehicle::waitCommand and sends each new rotor command (at most
//    command_rate_hz) as the signed SET_ACTUATOR_CONTROL_TARGET of link_protocol.hpp, or in
//    attitude mode (stock firmware) as SET_ATTITUDE_TARGET body rates + thrust; TIMESYNC
//    requests, HEARTBEAT and the LiDAR port announcement; link-loss detection.
// Sessions (link_protocol.hpp): each rotor command carries the vehicle's session (the signed
// DPC_BOOT announcement; a new one, after the vehicle restarted, is adopted and logged) and our
// own, drawn at random here, so a restarted companion takes over with a sequence from 1.
// Telemetry silence > telemetry_timeout_s is logged as "telemetry lost"; the FlightSystem's
// stream watchdogs see the stale samples and run its emergency descent. From
// command_max_telemetry_age_s of silence on (before the loss is declared) no rotor command is sent (the companion is blind: the flight controller's command
// timeout hands the motors to its own failsafe, which has its sensors); sending resumes with
// the telemetry.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/link/external_vehicle.hpp"
#include "dapcf/link/link_protocol.hpp"
#include "dapcf/link/livox_sdk2.hpp"

namespace dapcf {

enum class LinkCommandMode { kRotor, kAttitude };
// What arrives on the LiDAR socket: our HMAC-tagged scan datagrams (link_protocol.hpp), or a
// Livox Mid-360's SDK2 point packets, assembled into frames here (livox_sdk2.hpp).
enum class LidarInput { kDatagram, kLivoxSdk2 };

struct CompanionLinkParams {
  std::string vehicle_host = "127.0.0.1";  // the flight controller's MAVLink UDP address
  int vehicle_port = 14560;
  std::string bind_host = "127.0.0.1";     // our MAVLink and LiDAR sockets
  int bind_port = 0;                       // 0: any free port (LiDAR: always any)
  LinkCommandMode mode = LinkCommandMode::kRotor;
  double command_rate_hz = 500.0;          // rotor commands sent at most this often
  double telemetry_timeout_s = 0.05;       // silence longer than this: link lost (logged)
  // A rotor command is sent only while the newest telemetry is at most this old: the inner
  // loop's command on inputs that stopped arriving is open loop (INDI's increments on a frozen
  // gyro wind up), and a flight controller that stalled would fly it after the stall. 10 IMU
  // periods at 500 Hz; the watchdogs declare the streams lost only at 50 ms.
  double command_max_telemetry_age_s = 0.02;
  double timesync_rate_hz = 10.0;
  double heartbeat_rate_hz = 1.0;
  bool allow_unsigned_telemetry = false;   // with a key: accept unsigned telemetry too
  double attitude_rate_time_constant_s = 0.05;  // attitude mode: FC rate loop time constant
  int round_trip_capacity = 1 << 17;       // round trips kept until takeRoundTrips()
  // LiDAR input. SDK2 packets carry no authentication (a CRC only): only those from
  // lidar_source_host are taken, and the sensor belongs on a cable of its own (docs/link.md).
  LidarInput lidar_input = LidarInput::kDatagram;
  std::string lidar_host;         // LiDAR socket address ("" = bind_host); a Mid-360 sends to 192.168.1.50
  int lidar_port = 0;             // 0: any free port (announced as DPC_LIDAR); a Mid-360: 56301
  std::string lidar_source_host;  // accept LiDAR packets from this IPv4 address only ("" = any)
  LivoxSdk2Params livox;          // the Mid-360's mount and frame assembly (lidar_input livox_sdk2)
  // SCHED_FIFO priority of both threads where permitted (above the flight loops, which the
  // link feeds); 0 = default scheduler.
  int realtime_priority = 35;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("vehicle_host", &CompanionLinkParams::vehicle_host, "the flight controller's MAVLink UDP address");
    v.field("vehicle_port", &CompanionLinkParams::vehicle_port, "the vehicle's UDP port");
    v.field("bind_host", &CompanionLinkParams::bind_host, "our MAVLink and LiDAR sockets");
    v.field("bind_port", &CompanionLinkParams::bind_port, "0: any free port (LiDAR: always any)");
    v.field("mode", &CompanionLinkParams::mode, "rotor commands (Lua script) or attitude targets (stock ArduPilot)");
    v.field("command_rate_hz", &CompanionLinkParams::command_rate_hz, "rotor commands sent at most this often");
    v.field("telemetry_timeout_s", &CompanionLinkParams::telemetry_timeout_s, "silence longer than this: link lost (logged)");
    v.field("command_max_telemetry_age_s", &CompanionLinkParams::command_max_telemetry_age_s, "a rotor command is sent only while the newest telemetry is at most this old (a command on inputs that stopped arriving is open loop; 10 IMU periods at 500 Hz)");
    v.field("timesync_rate_hz", &CompanionLinkParams::timesync_rate_hz, "TIMESYNC rate, Hz");
    v.field("heartbeat_rate_hz", &CompanionLinkParams::heartbeat_rate_hz, "companion heartbeat rate, Hz");
    v.field("allow_unsigned_telemetry", &CompanionLinkParams::allow_unsigned_telemetry, "with a key: accept unsigned telemetry too");
    v.field("attitude_rate_time_constant_s", &CompanionLinkParams::attitude_rate_time_constant_s, "attitude mode: FC rate loop time constant");
    v.field("round_trip_capacity", &CompanionLinkParams::round_trip_capacity, "round trips kept until takeRoundTrips()");
    v.field("lidar_input", &CompanionLinkParams::lidar_input, "datagram: our HMAC-tagged scans (the simulated vehicle); livox_sdk2: a Livox Mid-360's SDK2 point packets");
    v.field("lidar_host", &CompanionLinkParams::lidar_host, "the LiDAR socket's IPv4 address (empty: bind_host); a Mid-360 sends to 192.168.1.50 by default");
    v.field("lidar_port", &CompanionLinkParams::lidar_port, "the LiDAR socket's UDP port (0: any free port, announced as DPC_LIDAR); a Mid-360 sends to 56301 by default");
    v.field("lidar_source_host", &CompanionLinkParams::lidar_source_host, "accept LiDAR packets from this IPv4 address only (empty: any)");
    v.field("livox", &CompanionLinkParams::livox, "Livox SDK2 input: the sensor's mount and the frame assembly");
    v.field("realtime_priority", &CompanionLinkParams::realtime_priority, "SCHED_FIFO priority of both threads where permitted (above the flight loops, which the link feeds); 0 = default scheduler.");
  }
  void validate() const;
};

// Cumulative since start(); any thread.
struct CompanionLinkStats {
  LinkCounters mavlink;
  std::uint64_t telemetry_rx = 0, imu_rx = 0, rotor_speed_rx = 0, odometry_rx = 0, heartbeats_rx = 0;
  std::uint64_t commands_sent = 0, acks = 0, scans_rx = 0, scans_rejected = 0;
  std::uint64_t lidar_foreign = 0;         // LiDAR datagrams from another address than lidar_source_host
  LivoxSdk2Stats livox;                    // lidar_input livox_sdk2: the packet parser's counters
  double max_gap_s = 0.0;                  // longest telemetry silence seen
  double last_telemetry_mono_s = kNaN;
  bool link_lost = false;
  std::uint64_t commands_withheld = 0;     // new commands not sent: the telemetry was older than command_max_telemetry_age_s
  bool timesync_valid = false;
  double timesync_rtt_s = kNaN, timesync_offset_s = kNaN;  // vehicle − host
  int local_port = 0, lidar_port = 0;
  bool realtime = false;                   // both threads run under SCHED_FIFO
  std::uint32_t vehicle_session = 0;       // the vehicle's announced boot session (0: not yet)
  std::uint32_t companion_session = 0;     // ours, drawn at random when the link is made
};

struct LinkEvent {
  double t_mono_s;  // host monotonic (companion) or vehicle boot (vehicle side) seconds
  std::string text;
};

class CompanionLink {
 public:
  // key: none = no MAVLink signing (then unsigned telemetry is accepted as well).
  CompanionLink(const CompanionLinkParams& params, const VehicleParams& vehicle, std::optional<SigningKey> key,
                std::shared_ptr<ExternalVehicle> external);
  ~CompanionLink();  // stops
  CompanionLink(const CompanionLink&) = delete;
  CompanionLink& operator=(const CompanionLink&) = delete;

  void start();
  void stop();
  // Blocks until an accepted HEARTBEAT came from the vehicle (in rotor mode also its session
  // announcement, DPC_BOOT, which commands must carry) or timeout_s passed.
  bool waitHeartbeat(double timeout_s) const;

  // Sends one rotor command at once, outside the transmit thread (bench, tests); its sequence.
  std::uint32_t sendCommandNow(const Vec4& thrust_N);
  // Sends one SET_ATTITUDE_TARGET at once, whatever the mode (tests, bench): body rates w_B in
  // FLU [rad/s] (FRD on the wire), thrust_fraction = collective / (4·rotor_thrust_max_N).
  void sendRateTargetNow(const Vec3& w_B, double thrust_fraction);
  // External odometry to the FC (ODOMETRY, local NED, body FRD).
  void sendOdometry(double t_mono_s, const Vec3& p_W, const Vec4& q_WB, const Vec3& v_W, const Vec3& w_B);

  CompanionLinkStats stats() const;
  // Command round trips [s] since the previous call (oldest first).
  std::vector<double> takeRoundTrips();
  std::vector<LinkEvent> takeEvents();
  const std::shared_ptr<ExternalVehicle>& external() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dapcf
