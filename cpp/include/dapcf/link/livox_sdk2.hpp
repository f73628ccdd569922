#pragma once
// Livox SDK2 point-cloud packets, as a Livox Mid-360 sends them over UDP: the companion's parser
// (LivoxSdk2Receiver, packets → body-frame LidarScan frames with per-point times) and the
// encoder of the emulated sensor in the simulated vehicle (LivoxSdk2Emulator).
//
// Layout: Livox, "Livox LiDAR Communication Protocol -- Mid360" v1.4.10, section "Point Cloud &
// IMU Data Protocol" (Livox-SDK/livox_wiki_en, source/tutorials/new_product/mid360/
// livox_eth_protocol_mid360.md) and Livox-SDK2 include/livox_lidar_def.h (LivoxLidarEthernetPacket,
// LivoxLidarCartesianHighRawPoint, LivoxLidarCartesianLowRawPoint). Little-endian, packed:
//   offset size  field
//      0    1    version (0)
//      1    2    length: bytes of the whole UDP payload, from `version` on
//      3    2    time_interval [0.1 µs]: time spanned by this packet's points
//      5    2    dot_num: points in this packet (96 on the Mid-360)
//      7    2    udp_cnt: packet number within the frame, 0 at a frame's start
//      9    1    frame_cnt
//     10    1    data_type: 0 IMU, 1 Cartesian 32 bit (mm), 2 Cartesian 16 bit (cm), 3 spherical
//     11    1    time_type: 0 time since power-on, 1 PTP/gPTP master clock, 2 GPS (all ns)
//     12   12    reserved
//     24    4    crc32 of timestamp + data (CRC-32: polynomial 0x04C11DB7 reflected, initial
//                value and final XOR 0xFFFFFFFF; the protocol's section "CRC Algorithm")
//     28    8    timestamp [ns]: the time of the packet's first point
//     36    …    points: type 1 {int32 x, y, z [mm]; uint8 reflectivity; uint8 tag} (14 bytes),
//                type 2 {int16 x, y, z [cm]; uint8 reflectivity; uint8 tag} (8 bytes)
// Point i of a packet was taken at timestamp + i·time_interval/dot_num, as Livox's own driver
// computes it (livox_ros_driver2 src/comm/pub_handler.cpp, point_interval); the protocol text
// calls time_interval "last point minus first point", one spacing in 96 less. A point at
// (0, 0, 0) is a beam without a return. Point packets have no header CRC-16: that one belongs
// to the control protocol (port 56100), which is not implemented here (docs/link.md).
//
// Points are in the sensor frame S; the mount (position and roll/pitch/yaw, z-y-x, as
// LidarParams::mount_rpy_deg and livox_ros_driver2's extrinsic_parameter) takes them to the
// body frame: p_B = R_BS p_S + t_BS.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "dapcf/core/types.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct LidarParams;

namespace livox {
inline constexpr std::size_t kHeaderBytes = 36;
inline constexpr int kMid360PointsPerPacket = 96;
// Ports of the SDK2 configuration for the Mid-360 (livox_ros_driver2 config/MID360_config.json,
// Livox-SDK2 samples/*/mid360_config.json): the sensor sends from 56300 to the host's 56301.
inline constexpr int kSensorPointPort = 56300;
inline constexpr int kHostPointPort = 56301;
// A datagram holds at most 65507 bytes: (65507 − 36) / 8 points of the smallest type.
inline constexpr int kMaxDotNum = 8183;
enum class DataType : std::uint8_t { kImu = 0, kCartesianHigh = 1, kCartesianLow = 2, kSpherical = 3 };
int pointBytes(DataType t);  // 14, 8; 0 for the types without Cartesian points
// CRC-32 of the protocol (the same as zlib's crc32).
std::uint32_t crc32(const std::uint8_t* data, std::size_t n);
// Sensor orientation in the body frame from roll, pitch, yaw in degrees (z-y-x).
Mat3 mountRotation(const Vec3& rpy_deg);
}  // namespace livox

struct LivoxPacketHeader {
  std::uint8_t version = 0;
  std::uint16_t length = 0, time_interval = 0, dot_num = 0, udp_cnt = 0;
  std::uint8_t frame_cnt = 0, data_type = 0, time_type = 0;
  std::uint32_t crc32 = 0;
  std::uint64_t timestamp_ns = 0;
};

// Why a datagram was refused (kOk: a point packet of type 1 or 2, its CRC correct).
enum class LivoxPacketCheck {
  kOk,
  kTruncated,    // shorter than the header, or than its own length field
  kBadLength,    // length field ≠ datagram size, or ≠ 36 + dot_num × point size
  kBadHeader,    // version ≠ 0, dot_num 0 or > kMaxDotNum, time_type > 2
  kBadCrc,
  kImu,          // an IMU packet (data_type 0): not used
  kUnsupported,  // spherical, dual-echo or unknown data type
};
const char* toString(LivoxPacketCheck c);
// Reads and checks one datagram; the header is filled whenever its 36 bytes are there.
LivoxPacketCheck checkLivoxPacket(const std::uint8_t* data, std::size_t n, LivoxPacketHeader* header);

struct LivoxSdk2Params {
  Vec3 mount_position_B = Vec3(0.0, 0.0, 0.05);  // sensor origin in the body frame
  Vec3 mount_rpy_deg = Vec3::Zero();             // sensor orientation in the body frame (z-y-x)
  // Frames are cut at the sensor's frame starts (udp_cnt 0) and, failing those, after this
  // long: the Mid-360's 10 Hz (datasheet; livox_ros_driver2 publish_freq).
  double frame_rate_hz = 10.0;
  int max_frame_points = 32768;  // a frame's capacity; points beyond it are counted and dropped
  // The sensor's clock is mapped to the host's by the lower envelope of (arrival − stamp of a
  // packet's last point): its minimum delay, let rise by at most this rate for the two clocks'
  // drift (crystals ±50 ppm each: chosen with margin).
  double max_clock_drift = 2e-4;
  // A delay that moves by more than this restarts the mapping (sensor rebooted, or its time
  // source changed) and drops the frame being assembled.
  double clock_jump_s = 1.0;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("mount_position_B", &LivoxSdk2Params::mount_position_B, "the sensor's origin in the body frame, m");
    v.field("mount_rpy_deg", &LivoxSdk2Params::mount_rpy_deg, "the sensor's orientation in the body frame: roll, pitch, yaw, deg (z-y-x), as livox_ros_driver2's extrinsic_parameter");
    v.field("frame_rate_hz", &LivoxSdk2Params::frame_rate_hz, "frames are cut at the sensor's frame starts (udp_cnt 0), failing those after 1/frame_rate_hz (Mid-360: 10 Hz)");
    v.field("max_frame_points", &LivoxSdk2Params::max_frame_points, "points one frame holds; beyond: counted and dropped");
    v.field("max_clock_drift", &LivoxSdk2Params::max_clock_drift, "how fast the sensor-to-host clock offset may rise (its lower envelope of packet delays), s/s");
    v.field("clock_jump_s", &LivoxSdk2Params::clock_jump_s, "a delay change larger than this restarts the clock mapping (sensor reboot, new time source)");
  }
  void validate() const;
};

// Counters since construction. packets = every datagram given; each lands in exactly one of
// accepted, truncated … unsupported, out_of_order.
struct LivoxSdk2Stats {
  std::uint64_t packets = 0, accepted = 0;
  std::uint64_t truncated = 0, bad_length = 0, bad_header = 0, bad_crc = 0, imu = 0, unsupported = 0;
  std::uint64_t out_of_order = 0;    // first point older than the frame's newest: dropped
  std::uint64_t lost_packets = 0;    // gaps in udp_cnt within a frame
  std::uint64_t no_return = 0;       // (0, 0, 0) points, dropped
  std::uint64_t points = 0;          // points delivered in frames
  std::uint64_t points_dropped = 0;  // beyond max_frame_points
  std::uint64_t frames = 0;
  std::uint64_t frames_dropped = 0;  // frames lost to a clock restart
  std::uint64_t clock_resets = 0;
  double clock_offset_s = kNaN;      // host monotonic − sensor clock (NaN before the first packet)
};

// Assembles a Mid-360's point packets into frames. One thread; allocates nothing after
// construction.
class LivoxSdk2Receiver {
 public:
  explicit LivoxSdk2Receiver(const LivoxSdk2Params& params);
  // One datagram that arrived at host monotonic time arrival_ns. True when a frame was
  // completed; frame() holds it until the next call.
  bool addPacket(const std::uint8_t* data, std::size_t n, std::int64_t arrival_ns) noexcept;
  // The last completed frame: body-frame points, point_t_s and t_s (its last point) in host
  // monotonic seconds, origin_B the mount position.
  const LidarScan& frame() const noexcept { return done_; }
  const LivoxSdk2Stats& stats() const noexcept { return stats_; }
  const LivoxSdk2Params& params() const noexcept { return p_; }

 private:
  void emit() noexcept;
  void restartFrame() noexcept;

  LivoxSdk2Params p_;
  Mat3 R_BS_;
  LidarScan done_;
  Eigen::Matrix3Xd pts_;              // frame being assembled, body frame
  std::vector<std::int64_t> t_ns_;    // its points' sensor times
  int count_ = 0;
  std::int64_t frame_start_ns_ = 0, newest_ns_ = 0;
  std::uint16_t last_udp_cnt_ = 0;
  bool in_frame_ = false;
  std::int64_t period_ns_ = 0;
  // Clock mapping: host = sensor + offset.
  bool clock_valid_ = false;
  std::int64_t offset_ns_ = 0, last_arrival_ns_ = 0;
  std::uint8_t time_type_ = 0;
  LivoxSdk2Stats stats_;
};

// The emulated Mid-360: splits a simulated frame (LidarParams model mid360; body-frame points
// with their times on the vehicle clock) into the packets the sensor would send. Fired slots
// are equally spaced (Mid360Params points_per_s / decimation); a slot without a return (blind
// zone, beyond range, or a no-return point at max_range_m) goes out as (0, 0, 0). The sensor's
// clock is the vehicle's (time_type 0, "time since power-on"). Reflectivity is not simulated
// and sent as 0; tags as 0 (high confidence).
class LivoxSdk2Emulator {
 public:
  // Throws ConfigError("lidar.model") unless the model is mid360, ("data_type") unless 1 or 2.
  // no_return_at_max_range: send the simulator's no-return points (at max_range_m, in their
  // beam's direction) as points instead of (0, 0, 0). A real Mid-360 cannot (it does not report
  // where a beam without a return went); it keeps the free space along them for the map.
  LivoxSdk2Emulator(const LidarParams& lidar, livox::DataType type = livox::DataType::kCartesianHigh,
                    bool no_return_at_max_range = false);
  // The packets of one frame, appended to packets (each a datagram; reuses the vectors).
  // Returns how many were written.
  int encodeFrame(const LidarScan& scan, std::vector<std::vector<std::uint8_t>>* packets);
  int pointsPerPacket() const noexcept { return per_packet_; }

 private:
  livox::DataType type_;
  Mat3 R_BS_;
  Vec3 t_BS_;
  double max_range_m_;
  bool no_return_points_;
  int slots_;                 // fired points kept per frame
  std::int64_t slot_ns_;      // their spacing
  int per_packet_;
  std::uint16_t interval_units_;
  std::uint8_t frame_cnt_ = 0;
  std::vector<std::int32_t> raw_;  // 3 per slot, in the type's unit; all 0 = no return
};

}  // namespace dapcf
