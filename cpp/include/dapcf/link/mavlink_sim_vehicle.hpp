#pragma once
// The simulator as a MAVLink vehicle (what `python -m dapcf.vehicle` runs): speaks the
// protocol of link_protocol.hpp as a flight controller running firmware/ardupilot/dapcf_rotor.lua.
// Two threads of its own:
//  - physics: SimulatedVehicle stepped at its rate (1 kHz) to absolute deadlines on the host
//    monotonic clock (overruns counted, late ticks caught up; a stall of this process is the
//    link and script side of a real vehicle stalling: the ticks it missed fly the flight
//    controller's core as it was, with its command timeout and failsafe timed by the ticks'
//    own deadlines, not the commands that arrive after it); HIGHRES_IMU (imu_rate_hz),
//    ESC_TELEMETRY_1_TO_4, ATTITUDE_QUATERNION + LOCAL_POSITION_NED per odometry sample,
//    ATTITUDE (attitude_rate_hz) and HEARTBEAT for ground stations, LiDAR scan datagrams.
//  - receive: signed SET_ACTUATOR_CONTROL_TARGET rotor commands (the script's acceptance
//    rules; unsigned or wrongly signed ones counted and ignored), each acknowledged with
//    NAMED_VALUE_FLOAT DPC_SEQ; TIMESYNC replies; DPC_LIDAR port; ODOMETRY counted.
// Sessions (link_protocol.hpp): a boot number announced as DPC_BOOT with every HEARTBEAT;
// commands for another boot are refused, a new companion session takes over. Only senders of
// an accepted (signed) message become telemetry peers.
// Script semantics: before the first command the vehicle holds its position (GUIDED hold, its
// own position/attitude loop); no valid command for command_timeout_s after the companion took
// over → failsafe: land (its own level descent, LAND) or cut (motors to minimum); a valid
// command again hands control back (not after landing).
//
// firmware = kStock (the fallback for stock ArduPilot in GUIDED_NOGPS): no script, so
// SET_ACTUATOR_CONTROL_TARGET is ignored (counted) and signed SET_ATTITUDE_TARGET addressed to
// us with type_mask "attitude ignored, body rates and thrust used" (128) is the command: body
// rates FRD (→ FLU, DESIGN §2) and thrust 0..1 of 4·rotor_thrust_max_N (CompanionLink's
// encoding). The flight controller's rate loop then runs on every physics tick (1 kHz): per axis
// an ArduPilot-style PID with feed-forward on the rate error (AC_PID semantics of the ATC_RAT_*
// parameters: target, error and derivative low-pass filters in Hz, I limited to IMAX), output
// normalised as ArduPilot's motor mixer takes it (1 = each rotor ±0.5·rotor_thrust_max_N on the
// axis), torque → rotor thrusts by M_t⁻¹, clamped to the rotor limits with roll/pitch first,
// then yaw, then collective. No acknowledgement (stock firmware sends none). The command
// timeout and its failsafe are the same as with the script. With kLuaScript,
// SET_ATTITUDE_TARGET is ignored (counted), as the script does not handle it.
//
// Parameters and signing set-up, as ArduPilot's GCS_Param.cpp and GCS_Signing.cpp handle them
// (what `python -m dapcf.vehicle check` and `provision-key` talk to):
//  - PARAM_REQUEST_LIST: every parameter as PARAM_VALUE (value cast to float, MAV_PARAM_TYPE of
//    its ArduPilot declaration, param_count, param_index 0..count-1), name padded with NULs to 16
//    characters and not terminated at 16; PARAM_REQUEST_READ by index (that index in the reply)
//    or, with index -1, by name (index 65535 in the reply); unknown ones get no reply.
//  - PARAM_SET: an existing name with a finite value is stored (integer types rounded as
//    AP_Param::set_float does: ±0.01, truncated, clamped to the type) and echoed to every peer as
//    PARAM_VALUE with index 65535; an unknown name or NaN gets no reply.
//  - SETUP_SIGNING for this system (or 0): the key is installed on the link at once; incoming
//    frames must then be signed with it, outgoing ones are. The signing timestamp starts one
//    minute past the message's initial_timestamp (load_signing_key). An all-zero key with
//    initial_timestamp 0 turns signing off. Like every message it passes the signature check
//    first: once a key is set, only a SETUP_SIGNING signed with it is accepted on a telemetry
//    port. With usb_channel the link is ArduPilot's USB port (channel 0), whose
//    accept_unsigned_callback takes unsigned frames whatever the key, and where the script
//    refuses rotor commands (DPC_BENCH unset).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/link/companion_link.hpp"
#include "dapcf/link/link_protocol.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"

namespace dapcf {

enum class VehicleFailsafe { kLand, kCut };
enum class SimFirmware { kLuaScript, kStock };
// How the simulated LiDAR's frames leave the vehicle: our HMAC-tagged scan datagrams, or the
// packets a Livox Mid-360 sends (Livox SDK2, livox_sdk2.hpp), from its own clock.
enum class SimLidarFormat { kDatagram, kLivoxSdk2 };
enum class SimVehicleMode { kHold, kCompanion, kFailsafeLand, kFailsafeCut, kLanded };
const char* toString(SimVehicleMode m);

// One axis of the stock rate loop, in ArduPilot's units (ATC_RAT_RLL_* / _PIT_* / _YAW_*):
// gains per rad/s of rate error to normalised output, filters in Hz (0 = off).
struct RatePidParams {
  double p = 0.0;           // proportional gain
  double i = 0.0;           // integral gain
  double d = 0.0;           // derivative gain
  double ff = 0.0;          // feed-forward of the (filtered) target rate
  double imax = 0.5;        // |I term| limit (normalised output)
  double fltt_hz = 40.0;    // target filter
  double flte_hz = 0.0;     // error filter
  double fltd_hz = 40.0;    // derivative filter
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("p", &RatePidParams::p, "proportional gain");
    v.field("i", &RatePidParams::i, "integral gain");
    v.field("d", &RatePidParams::d, "derivative gain");
    v.field("ff", &RatePidParams::ff, "feed-forward of the (filtered) target rate");
    v.field("imax", &RatePidParams::imax, "|I term| limit (normalised output)");
    v.field("fltt_hz", &RatePidParams::fltt_hz, "target filter");
    v.field("flte_hz", &RatePidParams::flte_hz, "error filter");
    v.field("fltd_hz", &RatePidParams::fltd_hz, "derivative filter");
  }
  void validate() const { validate(""); }
  void validate(const std::string& prefix) const;
};

// ArduPilot's parameter storage types, numbered as MAV_PARAM_TYPE.
enum class SimParamType : std::uint8_t { kInt8 = 2, kInt16 = 4, kInt32 = 6, kReal32 = 9 };

// One flight-controller parameter as PARAM_VALUE reports it.
struct SimParam {
  std::string name;  // 1..16 characters of [A-Z0-9_] (AP_MAX_NAME_SIZE)
  float value = 0.0f;
  SimParamType type = SimParamType::kReal32;
};

// The storage type ArduPilot Copter declares for `name` (AP_Int8/16/32 of the vehicle and
// library parameters the set-up uses); anything else is AP_Float, as every parameter a Lua
// script adds (DPC_*) is.
SimParamType arduPilotParamType(const std::string& name);

// `value` stored in a parameter of `type` as AP_Param::set_float stores it.
float arduPilotStoredValue(SimParamType type, float value);

struct MavlinkSimVehicleParams {
  std::string host = "127.0.0.1";  // listen address
  int port = 14560;
  double command_timeout_s = 0.05;  // DPC_TIMEOUT_MS of the script
  VehicleFailsafe failsafe = VehicleFailsafe::kLand;
  double imu_rate_hz = 500.0;       // HIGHRES_IMU (≤ the simulated IMU rate)
  double attitude_rate_hz = 10.0;   // ATTITUDE for ground stations
  double heartbeat_rate_hz = 1.0;
  int ack_every = 1;                // DPC_ACK: one acknowledgement per this many commands
  int max_peers = 8;                // ground stations + companion answered
  double peer_timeout_s = 5.0;      // silent peers (not the companion) forgotten
  std::vector<std::uint32_t> allow_unsigned_ids;  // message ids accepted unsigned (none)
  Vec3 hold_p_W = nanVec3();        // GUIDED hold position (the take-off point)
  double hold_yaw_rad = 0.0;
  double ground_z_m = kNaN;         // LAND ends below ground_z_m + 0.12 m at < 0.1 m/s
  int max_catchup_steps = 50;       // physics ticks run back to back after a stall
  // A first contact that is the floor (normal within 25° of up), at most touchdown_speed_m_s
  // fast and at most touchdown_tilt_rad tilted is a touchdown, not a collision: ArduCopter's land
  // detector takes a climb rate within 1 m/s of zero (land_detector.cpp), its crash check a lean
  // beyond 30° (crash_check.cpp, CRASH_CHECK_ANGLE_DEVIATION_DEG). The vehicle then rests,
  // landed and disarmed: the physics, which has no floor support, stops (as a flight ends at
  // its first contact in the built-in simulator).
  double touchdown_speed_m_s = 1.0;
  double touchdown_tilt_rad = 0.5236;
  SimFirmware firmware = SimFirmware::kLuaScript;
  // Stock rate loop (firmware = kStock). P sets a 0.05 s rate time constant on every axis
  // (P·τ_full/J = 20 /s, the CompanionLink's attitude_rate_time_constant_s): roll 0.0675,
  // pitch 0.0744 (≈ the Holybro QAV250 frame file's 0.074; 250 class), yaw 0.45 (k_t = 0.015 m
  // gives little yaw authority); I = P on roll/pitch, P/10 on yaw, FF 0 as ArduPilot's
  // multicopter defaults; D ≈ 0.02 s·P on roll/pitch; 40 Hz target/derivative filters for
  // 5-inch props. No yaw error filter (ArduPilot's default FLTE 2 Hz would make yaw ≈ 0.1 s
  // slower than the time constant the companion assumes).
  RatePidParams rate_roll{0.0675, 0.0675, 0.0014, 0.0, 0.5, 40.0, 0.0, 40.0};
  RatePidParams rate_pitch{0.0744, 0.0744, 0.0015, 0.0, 0.5, 40.0, 0.0, 40.0};
  RatePidParams rate_yaw{0.45, 0.045, 0.0, 0.0, 0.5, 40.0, 0.0, 40.0};
  double max_body_rate_rad_s = 12.0;  // commanded body rates clamped to this
  // SCHED_FIFO priority of both threads where permitted (a flight controller's loop runs
  // above everything on its board); 0 = default scheduler.
  int realtime_priority = 40;
  // Where the boot counter lives (the script's DPC_BOOT): each start reads it, adds one, writes
  // it back (before serving) and uses it as its session; "" = a random session per start
  // (repeats with probability 2^-24).
  std::string state_file;
  // Tests of a lossy link: every Nth PARAM_VALUE of a parameter list is not sent (0 = none), as
  // a radio drops them; a reader must fetch those by PARAM_REQUEST_READ.
  int param_list_skip_every = 0;
  // The link is ArduPilot's USB port (MAVLink channel 0) instead of a telemetry UART: unsigned
  // frames are accepted whatever the key (GCS_Signing.cpp), and rotor commands are refused (the
  // script never takes commands from channel 0 unless DPC_BENCH allows it).
  bool usb_channel = false;
  // kLivoxSdk2: the LiDAR (sim.lidar.model mid360) is an emulated Mid-360 whose SDK2 packets go
  // to the port the companion announces (DPC_LIDAR), as the real sensor's go to its host port.
  SimLidarFormat lidar_format = SimLidarFormat::kDatagram;
  int livox_data_type = 1;  // 1: Cartesian 32 bit (mm), 2: Cartesian 16 bit (cm)
  // Beams without a return as points at max range in their direction, not (0, 0, 0) as a real
  // Mid-360 sends them: the companion's map then carves free space along them (the open air
  // beyond a tunnel's exit), as it does with the datagram scans.
  bool livox_no_return_points = false;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("host", &MavlinkSimVehicleParams::host, "listen address");
    v.field("port", &MavlinkSimVehicleParams::port, "listen UDP port");
    v.field("command_timeout_s", &MavlinkSimVehicleParams::command_timeout_s, "DPC_TIMEOUT_MS of the script");
    v.field("failsafe", &MavlinkSimVehicleParams::failsafe, "DPC_FS_ACT of the script: LAND mode or motor cut");
    v.field("imu_rate_hz", &MavlinkSimVehicleParams::imu_rate_hz, "HIGHRES_IMU (≤ the simulated IMU rate)");
    v.field("attitude_rate_hz", &MavlinkSimVehicleParams::attitude_rate_hz, "ATTITUDE for ground stations");
    v.field("heartbeat_rate_hz", &MavlinkSimVehicleParams::heartbeat_rate_hz, "vehicle heartbeat rate, Hz");
    v.field("ack_every", &MavlinkSimVehicleParams::ack_every, "DPC_ACK: one acknowledgement per this many commands");
    v.field("max_peers", &MavlinkSimVehicleParams::max_peers, "ground stations + companion answered");
    v.field("peer_timeout_s", &MavlinkSimVehicleParams::peer_timeout_s, "silent peers (not the companion) forgotten");
    v.field("allow_unsigned_ids", &MavlinkSimVehicleParams::allow_unsigned_ids, "message ids accepted unsigned (none)");
    v.field("hold_p_W", &MavlinkSimVehicleParams::hold_p_W, "GUIDED hold position (the take-off point)");
    v.field("hold_yaw_rad", &MavlinkSimVehicleParams::hold_yaw_rad, "GUIDED hold heading, rad");
    v.field("ground_z_m", &MavlinkSimVehicleParams::ground_z_m, "LAND ends below ground_z_m + 0.12 m at < 0.1 m/s");
    v.field("max_catchup_steps", &MavlinkSimVehicleParams::max_catchup_steps, "physics ticks run back to back after a stall");
    v.field("touchdown_speed_m_s", &MavlinkSimVehicleParams::touchdown_speed_m_s, "a first floor contact at most this fast (and upright) is a touchdown, not a collision (ArduCopter's land detector: climb rate within 1 m/s of zero), m/s");
    v.field("touchdown_tilt_rad", &MavlinkSimVehicleParams::touchdown_tilt_rad, "... and at most this tilted (ArduCopter's crash check: 30° of lean), rad");
    v.field("firmware", &MavlinkSimVehicleParams::firmware, "the Lua script's rotor commands or stock ArduPilot's attitude targets");
    v.field("rate_roll", &MavlinkSimVehicleParams::rate_roll, "Stock rate loop (firmware = kStock). P sets a 0.05 s rate time constant on every axis (P·τ_full/J = 20 /s, the CompanionLink's attitude_rate_time_constant_s): roll 0.0675, pitch 0.0744 (≈ the Holybro QAV250 frame file's 0.074; 250 class), yaw 0.45 (k_t = 0.015 m gives little yaw authority); I = P on roll/pitch, P/10 on yaw, FF 0 as ArduPilot's multicopter defaults; D ≈ 0.02 s·P on roll/pitch; 40 Hz target/derivative filters for 5-inch props. No yaw error filter (ArduPilot's default FLTE 2 Hz would make yaw ≈ 0.1 s slower than the time constant the companion assumes).");
    v.field("rate_pitch", &MavlinkSimVehicleParams::rate_pitch, "stock rate loop, pitch axis");
    v.field("rate_yaw", &MavlinkSimVehicleParams::rate_yaw, "stock rate loop, yaw axis");
    v.field("max_body_rate_rad_s", &MavlinkSimVehicleParams::max_body_rate_rad_s, "commanded body rates clamped to this");
    v.field("realtime_priority", &MavlinkSimVehicleParams::realtime_priority, "SCHED_FIFO priority of both threads where permitted (a flight controller's loop runs above everything on its board); 0 = default scheduler.");
    v.field("state_file", &MavlinkSimVehicleParams::state_file, "boot counter file (DPC_BOOT of the script): each start adds one and uses it as its session; empty = a random session per start");
    v.field("param_list_skip_every", &MavlinkSimVehicleParams::param_list_skip_every, "tests of a lossy link: every Nth PARAM_VALUE of a parameter list is not sent (0 = none)");
    v.field("usb_channel", &MavlinkSimVehicleParams::usb_channel, "the link is ArduPilot's USB port (channel 0): unsigned frames accepted whatever the key, rotor commands refused by the script");
    v.field("lidar_format", &MavlinkSimVehicleParams::lidar_format, "datagram: our HMAC-tagged scans; livox_sdk2: an emulated Livox Mid-360's SDK2 point packets (needs the mid360 LiDAR model)");
    v.field("livox_data_type", &MavlinkSimVehicleParams::livox_data_type, "livox_sdk2: point data type, 1 Cartesian 32 bit (mm) or 2 Cartesian 16 bit (cm)");
    v.field("livox_no_return_points", &MavlinkSimVehicleParams::livox_no_return_points, "livox_sdk2: beams without a return as points at max range in their direction instead of (0, 0, 0) (a real Mid-360 cannot)");
  }
  void validate() const;
};

// The vehicle's own record (ground truth), read any time.
struct MavlinkSimVehicleRecord {
  double duration_s = 0.0;          // wall time since start
  std::uint64_t physics_steps = 0;
  double sim_time_s = 0.0;
  double max_lag_s = 0.0;           // wall clock ahead of the physics
  std::uint64_t overruns = 0;       // ticks that started more than one period late
  // Late starts after an on-time tick (the process was stopped or not scheduled), and the
  // ticks due in the meantime, flown on the core's state of the last on-time tick.
  std::uint64_t fc_stalls = 0;
  std::uint64_t fc_held_ticks = 0;
  double max_step_s = 0.0;          // longest physics tick (sensors, LiDAR, collisions)
  double max_wake_late_s = 0.0;     // longest start after a tick's deadline
  bool collided = false;
  Vec3 contact_point_W = nanVec3();
  // The first contact was a touchdown (touchdown_* limits; collided stays false): its speed.
  bool touched_down = false;
  double touchdown_speed_m_s = kNaN;
  double min_clearance_m = kNaN;
  SimVehicleMode mode = SimVehicleMode::kHold;
  std::uint64_t commands_accepted = 0, commands_rejected = 0, odometry_in = 0, scans_sent = 0;
  std::uint64_t lidar_packets_sent = 0;  // datagrams of the scans (one each, or the SDK2 packets)
  // Rejected commands bound to another vehicle session (recorded in an earlier boot, or sent
  // before the companion learnt this one); included in commands_rejected.
  std::uint64_t rejected_session = 0;
  std::uint32_t session = 0;        // this boot's session (DPC_BOOT)
  std::uint32_t companion_session = 0;  // the companion session in control (0: none yet)
  // Signed command messages the firmware does not act on: SET_ATTITUDE_TARGET with the Lua
  // script, SET_ACTUATOR_CONTROL_TARGET on stock firmware.
  std::uint64_t commands_ignored = 0;
  SimFirmware firmware = SimFirmware::kLuaScript;
  LinkCounters mavlink;
  bool realtime = false;            // both threads run under SCHED_FIFO
  bool signing = false;             // a signing key is installed (at start or by SETUP_SIGNING)
  std::uint64_t setup_signing = 0;  // SETUP_SIGNING messages accepted
  std::uint64_t param_sets = 0;     // PARAM_SET messages that changed a stored parameter's value
};

// The first contact `contact` of a vehicle in state `state` is a touchdown (touchdown_speed_m_s,
// touchdown_tilt_rad; the floor: the surface normal within 25° of up), not a collision.
bool isTouchdown(const CollisionReport& contact, const VehicleState& state, const MavlinkSimVehicleParams& p);

class MavlinkSimVehicle {
 public:
  // key: none = no signing (accepts unsigned commands). The SimulatedVehicle is reset(seed).
  MavlinkSimVehicle(const MavlinkSimVehicleParams& params, const VehicleParams& vehicle, std::optional<SigningKey> key,
                    std::shared_ptr<SimulatedVehicle> sim, std::uint64_t seed);
  ~MavlinkSimVehicle();  // stops
  MavlinkSimVehicle(const MavlinkSimVehicle&) = delete;
  MavlinkSimVehicle& operator=(const MavlinkSimVehicle&) = delete;

  // Starts both threads; the physics ends by itself after duration_s of boot time.
  void start(double duration_s);
  void stop();
  // Blocks until the physics thread ended or timeout_s passed; true when it ended.
  bool wait(double timeout_s);

  int localPort() const;
  std::uint32_t session() const;  // this boot's session, announced as DPC_BOOT
  double bootSeconds() const;  // vehicle clock (0 at start)
  MavlinkSimVehicleRecord record() const;
  SimVehicleMode mode() const;
  Vec4 commandThrust() const;   // last accepted rotor command [N] (Lua script)
  // Last accepted SET_ATTITUDE_TARGET (stock): [thrust 0..1, body rates FLU rad/s]; NaN before.
  Vec4 attitudeTarget() const;
  VehicleState state() const;   // physics state after the latest tick
  std::vector<LinkEvent> events() const;  // stamps: vehicle boot seconds
  // Tests: stop all transmissions (telemetry, acknowledgements) while false.
  void setTransmitEnabled(bool on);

  // The parameter table served over PARAM_* (replaces the whole table; the type of each comes
  // from arduPilotParamType, the value is stored as that type stores it). Throws ConfigError
  // naming the parameter for a bad or repeated name or a non-finite value. Any time.
  void setParameters(const std::vector<std::pair<std::string, double>>& values);
  std::vector<SimParam> parameters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dapcf
