#pragma once
// The simulator as a MAVLink vehicle (issue 9; what `python -m dapcf.vehicle` runs): speaks the
// protocol of link_protocol.hpp as a flight controller running firmware/ardupilot/dapcf_rotor.lua.
// Two threads of its own:
//  - physics: SimulatedVehicle stepped at its rate (1 kHz) to absolute deadlines on the host
//    monotonic clock (overruns counted, late ticks caught up); HIGHRES_IMU (imu_rate_hz),
//    ESC_TELEMETRY_1_TO_4, ATTITUDE_QUATERNION + LOCAL_POSITION_NED per odometry sample,
//    ATTITUDE (attitude_rate_hz) and HEARTBEAT for ground stations, LiDAR scan datagrams.
//  - receive: signed SET_ACTUATOR_CONTROL_TARGET rotor commands (the script's acceptance
//    rules; unsigned or wrongly signed ones counted and ignored), each acknowledged with
//    NAMED_VALUE_FLOAT DPC_SEQ; TIMESYNC replies; DPC_LIDAR port; ODOMETRY counted.
// Script semantics: before the first command the vehicle holds its position (GUIDED hold, its
// own position/attitude loop); no valid command for command_timeout_s after the companion took
// over → failsafe: land (its own level descent, LAND) or cut (motors to minimum); a valid
// command again hands control back (not after landing).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/runtime/companion_link.hpp"
#include "dapcf/runtime/link_protocol.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"

namespace dapcf {

enum class VehicleFailsafe { kLand, kCut };
enum class SimVehicleMode { kHold, kCompanion, kFailsafeLand, kFailsafeCut, kLanded };
const char* toString(SimVehicleMode m);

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
  // SCHED_FIFO priority of both threads where permitted (a flight controller's loop runs
  // above everything on its board); 0 = default scheduler.
  int realtime_priority = 40;
  void validate() const;
};

// The vehicle's own record (ground truth), read any time.
struct MavlinkSimVehicleRecord {
  double duration_s = 0.0;          // wall time since start
  std::uint64_t physics_steps = 0;
  double sim_time_s = 0.0;
  double max_lag_s = 0.0;           // wall clock ahead of the physics
  std::uint64_t overruns = 0;       // ticks that started more than one period late
  double max_step_s = 0.0;          // longest physics tick (sensors, LiDAR, collisions)
  double max_wake_late_s = 0.0;     // longest start after a tick's deadline
  bool collided = false;
  Vec3 contact_point_W = nanVec3();
  double min_clearance_m = kNaN;
  SimVehicleMode mode = SimVehicleMode::kHold;
  std::uint64_t commands_accepted = 0, commands_rejected = 0, odometry_in = 0, scans_sent = 0;
  LinkCounters mavlink;
  bool realtime = false;            // both threads run under SCHED_FIFO
};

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
  double bootSeconds() const;  // vehicle clock (0 at start)
  MavlinkSimVehicleRecord record() const;
  SimVehicleMode mode() const;
  Vec4 commandThrust() const;   // last accepted command [N]
  VehicleState state() const;   // physics state after the latest tick
  std::vector<LinkEvent> events() const;  // stamps: vehicle boot seconds
  // Tests: stop all transmissions (telemetry, acknowledgements) while false.
  void setTransmitEnabled(bool on);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dapcf
