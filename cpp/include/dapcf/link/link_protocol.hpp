#pragma once
// The vehicle link's protocol, shared by the companion side (CompanionLink), the
// simulated MAVLink vehicle (MavlinkSimVehicle) and firmware/ardupilot/dapcf_rotor.lua.
// MAVLink itself stays in the runtime's .cpp files (DESIGN §3); this header has no MAVLink type.
//
// - Rotor command, companion → FC: SET_ACTUATOR_CONTROL_TARGET (#139), group_mlx = kCommandGroup,
//   controls[0..3] rotor thrust / rotor_thrust_max_N (0..1, DESIGN §2 rotor order = quad-X
//   motors 1..4), controls[4] sequence number (0..2^24-1, exact in a float), controls[5] ≥ 0.5
//   stops the motors, controls[6] the vehicle's session, controls[7] the companion's session
//   (both integers in [1, 2^24)); time_usec = companion monotonic clock.
// - Sessions (docs/link.md, "Sessions and replays"): the vehicle numbers its boots (a counter it
//   persists, DPC_BOOT) and announces the current one, signed, as NAMED_VALUE_FLOAT "DPC_BOOT"
//   once a second; a command counts only with that number, so a recording from an earlier boot
//   is refused. The companion draws its session at random when it starts; a signed command with
//   a companion session other than the current one takes over (its sequence starts afresh), so
//   a restarted companion regains control; within one boot, replays are refused by the signing
//   timestamp, which only grows on a stream.
// - Acknowledgement, FC → companion: NAMED_VALUE_FLOAT "DPC_SEQ" = sequence of an accepted command.
// - Telemetry, FC → companion: HIGHRES_IMU (FRD), ESC_TELEMETRY_1_TO_4 (rpm), ATTITUDE_QUATERNION
//   + LOCAL_POSITION_NED sharing one time_boot_ms (one odometry sample), HEARTBEAT, TIMESYNC.
// - LiDAR: datagrams on their own UDP port (the companion announces it with NAMED_VALUE_INT
//   "DPC_LIDAR"): header "<4sIdI" = "DPCL", sequence, stamp (vehicle boot s), point count N;
//   N×3 float32 body-frame points; a 16-byte HMAC-SHA256 tag of header + points under the
//   signing key (zeros without a key).
// Frames: ArduPilot is NED / FRD, DAPCF ENU / FLU (DESIGN §2); each map is its own inverse.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dapcf/core/types.hpp"

namespace dapcf {

using SigningKey = std::array<std::uint8_t, 32>;  // MAVLink 2 signing secret

namespace link {
inline constexpr int kCommandGroup = 4;
inline constexpr std::uint32_t kSeqMod = 1u << 24;
inline constexpr const char* kAckName = "DPC_SEQ";
inline constexpr const char* kSessionName = "DPC_BOOT";  // the vehicle's session announcement
inline constexpr const char* kLidarPortName = "DPC_LIDAR";
// A simulated vehicle's collision record, FC → companion: NAMED_VALUE_FLOAT "DPC_COLL" = 1 once
// it touched a wall, sent at the contact and with every heartbeat after it.
inline constexpr const char* kCollisionName = "DPC_COLL";
// ... and its touchdown: NAMED_VALUE_FLOAT "DPC_TDOWN" = the speed [m/s] of a first contact that
// was the floor, slow and upright (MavlinkSimVehicleParams::touchdown_*), sent at the contact
// and with every heartbeat after it; DPC_COLL is not sent for it. The companion's supervisor
// judges it as it judges a simulated floor contact (a touchdown while landing, else a collision).
inline constexpr const char* kTouchdownName = "DPC_TDOWN";
inline constexpr int kVehicleSysid = 1, kVehicleCompid = 1;
inline constexpr int kCompanionSysid = 42, kCompanionCompid = 191;  // MAV_COMP_ID_ONBOARD_COMPUTER
inline constexpr int kCopterModeGuided = 4, kCopterModeLand = 9, kCopterModeGuidedNoGps = 20;
inline constexpr std::size_t kScanHeaderBytes = 20, kScanTagBytes = 16;
}  // namespace link

// World ENU ↔ NED, body FLU ↔ FRD, attitude body(FLU)→world(ENU) ↔ body(FRD)→world(NED)
// ([w,x,y,z], returned with w ≥ 0).
Vec3 enuToNed(const Vec3& v);
Vec3 fluToFrd(const Vec3& v);
Vec4 quatFluEnuToFrdNed(const Vec4& q_wxyz);
// Roll, pitch, yaw (ZYX) of a [w,x,y,z] quaternion (for the ATTITUDE message).
Vec3 eulerZyx(const Vec4& q_wxyz);

// Vehicle boot clock ↔ host monotonic clock from TIMESYNC exchanges: the offset of the
// exchange with the smallest round trip among the last `window` (the least queueing).
class TimeSync {
 public:
  explicit TimeSync(int window = 20);
  // tc1: vehicle clock of the reply, ts1: host clock of the request, now: host clock of the reply [ns].
  void add(std::int64_t tc1_ns, std::int64_t ts1_ns, std::int64_t now_ns);
  bool synced() const { return count_ > 0; }
  std::int64_t offsetNs() const { return offset_ns_; }  // vehicle − host
  std::int64_t rttNs() const { return rtt_ns_; }
  // Host monotonic seconds of a vehicle stamp; the arrival time until the first exchange.
  double toHostSeconds(std::int64_t vehicle_ns, std::int64_t arrival_ns) const;

 private:
  std::vector<std::pair<std::int64_t, std::int64_t>> samples_;  // (rtt, offset), ring
  int window_, count_ = 0, next_ = 0;
  std::int64_t offset_ns_ = 0, rtt_ns_ = 0;
};

// LiDAR datagrams (format above). packScan writes into out (resized); returns false when the
// datagram would exceed max_bytes. unpackScan: false for a malformed datagram, a bad tag
// (unless allow_bad_tag) or non-finite points; fills points_B (3×N, resized).
bool packScan(const std::optional<SigningKey>& key, std::uint32_t seq, double t_boot_s,
              const Eigen::Ref<const Eigen::Matrix3Xd>& points_B, std::vector<std::uint8_t>* out,
              std::size_t max_bytes = 65507);
struct ScanHeader {
  std::uint32_t seq = 0;
  double t_boot_s = kNaN;
  std::uint32_t count = 0;
};
bool unpackScan(const std::optional<SigningKey>& key, const std::uint8_t* data, std::size_t n, bool allow_bad_tag,
                ScanHeader* header, Eigen::Matrix3Xd* points_B);

// Counters of one MAVLink endpoint since it opened.
struct LinkCounters {
  std::uint64_t rx_datagrams = 0, rx_packets = 0;
  std::uint64_t malformed = 0;           // junk bytes, bad CRC, bad header
  std::uint64_t truncated = 0;           // datagram ends inside a packet
  std::uint64_t rejected_signature = 0;  // signed, wrong key / replayed
  std::uint64_t rejected_unsigned = 0;   // unsigned while signing is required
  std::uint64_t unknown = 0;             // message id not in the dialect
  std::uint64_t foreign = 0;             // valid packets from an address we do not talk to
  std::uint64_t tx_packets = 0, tx_errors = 0;
};

// A host monotonic clock reading in nanoseconds (steady_clock = CLOCK_MONOTONIC, the clock of
// ExternalVehicle::steadySeconds and Python's time.monotonic()).
std::int64_t monotonicNs();

}  // namespace dapcf
