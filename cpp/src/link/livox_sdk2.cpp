#include "dapcf/link/livox_sdk2.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "dapcf/core/error.hpp"
#include "dapcf/sim/lidar.hpp"

namespace dapcf {

namespace livox {

int pointBytes(DataType t) {
  switch (t) {
    case DataType::kCartesianHigh: return 14;
    case DataType::kCartesianLow: return 8;
    default: return 0;
  }
}

namespace {
std::array<std::uint32_t, 256> crcTable() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;  // 0x04C11DB7 reflected
    t[i] = c;
  }
  return t;
}
}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = crcTable();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

Mat3 mountRotation(const Vec3& rpy_deg) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const Vec3 a = rpy_deg * kDeg;
  return (Eigen::AngleAxisd(a.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(a.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(a.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

}  // namespace livox

namespace {

template <typename T>
T readLe(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));  // the protocol is little-endian, as every host we build for
  return v;
}

template <typename T>
void writeLe(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace

const char* toString(LivoxPacketCheck c) {
  switch (c) {
    case LivoxPacketCheck::kOk: return "ok";
    case LivoxPacketCheck::kTruncated: return "truncated";
    case LivoxPacketCheck::kBadLength: return "bad_length";
    case LivoxPacketCheck::kBadHeader: return "bad_header";
    case LivoxPacketCheck::kBadCrc: return "bad_crc";
    case LivoxPacketCheck::kImu: return "imu";
    case LivoxPacketCheck::kUnsupported: return "unsupported";
  }
  return "unknown";
}

LivoxPacketCheck checkLivoxPacket(const std::uint8_t* data, std::size_t n, LivoxPacketHeader* h) {
  if (data == nullptr || n < livox::kHeaderBytes) return LivoxPacketCheck::kTruncated;
  h->version = data[0];
  h->length = readLe<std::uint16_t>(data + 1);
  h->time_interval = readLe<std::uint16_t>(data + 3);
  h->dot_num = readLe<std::uint16_t>(data + 5);
  h->udp_cnt = readLe<std::uint16_t>(data + 7);
  h->frame_cnt = data[9];
  h->data_type = data[10];
  h->time_type = data[11];
  h->crc32 = readLe<std::uint32_t>(data + 24);
  h->timestamp_ns = readLe<std::uint64_t>(data + 28);
  if (h->length > n) return LivoxPacketCheck::kTruncated;
  if (h->length != n) return LivoxPacketCheck::kBadLength;
  // 2^62 ns is 146 years: beyond it the stamp cannot be a clock the sensor keeps (and would
  // overflow the signed arithmetic below).
  if (h->version != 0 || h->time_type > 2 || h->timestamp_ns >= (std::uint64_t{1} << 62))
    return LivoxPacketCheck::kBadHeader;
  const auto type = static_cast<livox::DataType>(h->data_type);
  if (type == livox::DataType::kImu) return LivoxPacketCheck::kImu;
  const int bytes = livox::pointBytes(type);
  if (bytes == 0) return LivoxPacketCheck::kUnsupported;
  if (h->dot_num == 0 || h->dot_num > livox::kMaxDotNum) return LivoxPacketCheck::kBadHeader;
  if (livox::kHeaderBytes + static_cast<std::size_t>(h->dot_num) * static_cast<std::size_t>(bytes) != n)
    return LivoxPacketCheck::kBadLength;
  if (livox::crc32(data + 28, n - 28) != h->crc32) return LivoxPacketCheck::kBadCrc;
  return LivoxPacketCheck::kOk;
}

void LivoxSdk2Params::validate() const {
  requireFinite("mount_position_B", mount_position_B);
  requireFinite("mount_rpy_deg", mount_rpy_deg);
  if (mount_position_B.cwiseAbs().maxCoeff() > 5.0) throw ConfigError("mount_position_B", "must be within 5 m of the body origin");
  if (mount_rpy_deg.cwiseAbs().maxCoeff() > 360.0) throw ConfigError("mount_rpy_deg", "every angle must be in [-360, 360] deg");
  requireInRange("frame_rate_hz", frame_rate_hz, 1.0, 100.0);
  requireInRange("max_frame_points", max_frame_points, 1, 1 << 20);
  requireInRange("max_clock_drift", max_clock_drift, 0.0, 0.01);
  requireInRange("clock_jump_s", clock_jump_s, 0.001, 3600.0);
}

LivoxSdk2Receiver::LivoxSdk2Receiver(const LivoxSdk2Params& params)
    : p_((params.validate(), params)), R_BS_(livox::mountRotation(params.mount_rpy_deg)) {
  const auto cap = static_cast<Eigen::Index>(p_.max_frame_points);
  pts_.resize(3, cap);
  t_ns_.resize(static_cast<std::size_t>(cap));
  done_.points_B.resize(3, cap);
  done_.ranges_m.resize(cap);
  done_.point_t_s.resize(cap);
  done_.origin_B = p_.mount_position_B;
  period_ns_ = static_cast<std::int64_t>(std::llround(1e9 / p_.frame_rate_hz));
}

void LivoxSdk2Receiver::restartFrame() noexcept {
  in_frame_ = false;
  count_ = 0;
}

// Hands the frame being assembled to done_, its times on the host clock.
void LivoxSdk2Receiver::emit() noexcept {
  const int n = count_;
  in_frame_ = false;
  count_ = 0;
  if (n == 0) return;  // only beams without a return: nothing to map
  done_.points_B.leftCols(n) = pts_.leftCols(n);
  done_.ranges_m.head(n) = (pts_.leftCols(n).colwise() - p_.mount_position_B).colwise().norm().transpose();
  for (int i = 0; i < n; ++i) done_.point_t_s(i) = static_cast<double>(t_ns_[static_cast<std::size_t>(i)] + offset_ns_) * 1e-9;
  done_.count = n;
  done_.t_s = static_cast<double>(newest_ns_ + offset_ns_) * 1e-9;
  done_.origin_B = p_.mount_position_B;
  ++stats_.frames;
  stats_.points += static_cast<std::uint64_t>(n);
}

bool LivoxSdk2Receiver::addPacket(const std::uint8_t* data, std::size_t n, std::int64_t arrival_ns) noexcept {
  ++stats_.packets;
  LivoxPacketHeader h;
  switch (checkLivoxPacket(data, n, &h)) {
    case LivoxPacketCheck::kOk: break;
    case LivoxPacketCheck::kTruncated: return ++stats_.truncated, false;
    case LivoxPacketCheck::kBadLength: return ++stats_.bad_length, false;
    case LivoxPacketCheck::kBadHeader: return ++stats_.bad_header, false;
    case LivoxPacketCheck::kBadCrc: return ++stats_.bad_crc, false;
    case LivoxPacketCheck::kImu: return ++stats_.imu, false;
    case LivoxPacketCheck::kUnsupported: return ++stats_.unsupported, false;
  }
  const double spacing_ns = h.time_interval * 100.0 / h.dot_num;
  const auto t0 = static_cast<std::int64_t>(h.timestamp_ns);
  const std::int64_t t_last = t0 + std::llround(spacing_ns * (h.dot_num - 1));

  // Clock mapping: the packet that travelled fastest bounds the offset from above; every
  // packet's delay is ≥ the true one, so the minimum is the best estimate (let rise slowly
  // for the clocks' drift).
  const std::int64_t d = arrival_ns - t_last;
  const auto jump_ns = static_cast<std::int64_t>(p_.clock_jump_s * 1e9);
  if (!clock_valid_ || h.time_type != time_type_ || d - offset_ns_ > jump_ns || offset_ns_ - d > jump_ns) {
    if (clock_valid_) {
      ++stats_.clock_resets;
      if (in_frame_ && count_ > 0) ++stats_.frames_dropped;
    }
    restartFrame();
    clock_valid_ = true;
    offset_ns_ = d;
    time_type_ = h.time_type;
  } else if (d < offset_ns_) {
    offset_ns_ = d;
  } else {
    const auto rise = static_cast<std::int64_t>(p_.max_clock_drift * static_cast<double>(std::max<std::int64_t>(0, arrival_ns - last_arrival_ns_)));
    offset_ns_ += std::min(d - offset_ns_, rise);
  }
  last_arrival_ns_ = arrival_ns;
  stats_.clock_offset_s = static_cast<double>(offset_ns_) * 1e-9;

  bool completed = false;
  if (in_frame_) {
    if (t0 < newest_ns_) return ++stats_.out_of_order, false;
    if (h.udp_cnt == 0 || t0 >= frame_start_ns_ + period_ns_) {
      const std::uint64_t before = stats_.frames;
      emit();  // the sensor started a new frame, or the previous one ran out of time
      completed = stats_.frames > before;
    } else if (h.udp_cnt != static_cast<std::uint16_t>(last_udp_cnt_ + 1)) {
      stats_.lost_packets += static_cast<std::uint16_t>(h.udp_cnt - last_udp_cnt_ - 1);
    }
  }
  if (!in_frame_) {
    in_frame_ = true;
    count_ = 0;
    frame_start_ns_ = t0;
  }
  ++stats_.accepted;
  last_udp_cnt_ = h.udp_cnt;
  newest_ns_ = t_last;

  const auto type = static_cast<livox::DataType>(h.data_type);
  const int bytes = livox::pointBytes(type);
  const double scale = type == livox::DataType::kCartesianHigh ? 1e-3 : 1e-2;  // mm, cm
  const std::uint8_t* q = data + livox::kHeaderBytes;
  for (int i = 0; i < h.dot_num; ++i, q += bytes) {
    Vec3 raw;
    if (type == livox::DataType::kCartesianHigh)
      raw = Vec3(readLe<std::int32_t>(q), readLe<std::int32_t>(q + 4), readLe<std::int32_t>(q + 8));
    else
      raw = Vec3(readLe<std::int16_t>(q), readLe<std::int16_t>(q + 2), readLe<std::int16_t>(q + 4));
    if (raw.x() == 0.0 && raw.y() == 0.0 && raw.z() == 0.0) {
      ++stats_.no_return;
      continue;
    }
    if (count_ >= p_.max_frame_points) {
      ++stats_.points_dropped;
      continue;
    }
    pts_.col(count_) = R_BS_ * (raw * scale) + p_.mount_position_B;
    t_ns_[static_cast<std::size_t>(count_)] = t0 + std::llround(spacing_ns * i);
    ++count_;
  }
  // Complete once the frame spans its period (its last point one spacing before the next
  // frame's first): deliver now, not when the next frame begins.
  if (!completed && t_last >= frame_start_ns_ + period_ns_ - std::llround(1.5 * spacing_ns)) {
    const std::uint64_t before = stats_.frames;
    emit();
    completed = stats_.frames > before;
  }
  return completed;
}

LivoxSdk2Emulator::LivoxSdk2Emulator(const LidarParams& lidar, livox::DataType type, bool no_return_at_max_range)
    : type_(type), R_BS_(lidar.mountRotation()), t_BS_(lidar.mount_position_B), no_return_points_(no_return_at_max_range) {
  lidar.validate();
  if (lidar.model != LidarModel::kMid360)
    throw ConfigError("lidar.model", "the Livox SDK2 emulator needs the Mid-360 model (mid360)");
  if (type != livox::DataType::kCartesianHigh && type != livox::DataType::kCartesianLow)
    throw ConfigError("data_type", "must be 1 (Cartesian 32 bit) or 2 (Cartesian 16 bit)");
  const Mid360Params& m = lidar.mid360;
  max_range_m_ = m.max_range_m;
  slots_ = m.pointsPerFrame();
  slot_ns_ = std::max<std::int64_t>(1, std::llround(1e9 * std::max(m.decimation, 1) / m.points_per_s));
  const std::int64_t units = std::max<std::int64_t>(1, std::llround(static_cast<double>(slot_ns_) / 100.0));
  per_packet_ = static_cast<int>(std::clamp<std::int64_t>(65535 / units, 1, livox::kMid360PointsPerPacket));
  interval_units_ = static_cast<std::uint16_t>(std::min<std::int64_t>(65535, units));
  raw_.resize(3 * static_cast<std::size_t>(slots_));
}

int LivoxSdk2Emulator::encodeFrame(const LidarScan& scan, std::vector<std::vector<std::uint8_t>>* packets) {
  if (packets == nullptr || !std::isfinite(scan.t_s) || scan.count < 0 || scan.count > scan.points_B.cols() ||
      scan.count > scan.point_t_s.size() || scan.count > scan.ranges_m.size())
    return 0;
  const double slot_s = static_cast<double>(slot_ns_) * 1e-9;
  const double t_first = scan.t_s - (slots_ - 1) * slot_s;
  if (!(t_first >= 0.0)) return 0;  // the sensor's clock starts at power-on
  std::fill(raw_.begin(), raw_.end(), 0);
  const double unit = type_ == livox::DataType::kCartesianHigh ? 1e3 : 1e2;  // per metre
  const double lim = type_ == livox::DataType::kCartesianHigh ? 2147483647.0 : 32767.0;
  for (int i = 0; i < scan.count; ++i) {
    const long long j = std::llround((scan.point_t_s(i) - t_first) / slot_s);
    if (j < 0 || j >= slots_ || !std::isfinite(scan.ranges_m(i))) continue;
    if (!no_return_points_ && !(scan.ranges_m(i) < max_range_m_ - 1e-6)) continue;  // no return: stays 0
    const Vec3 p_S = R_BS_.transpose() * (scan.points_B.col(i) - t_BS_);
    for (int k = 0; k < 3; ++k)
      raw_[3 * static_cast<std::size_t>(j) + k] = static_cast<std::int32_t>(std::clamp(std::round(p_S(k) * unit), -lim, lim));
  }
  const auto t_first_ns = static_cast<std::int64_t>(std::llround(t_first * 1e9));
  const int bytes = livox::pointBytes(type_);
  const std::uint8_t frame_cnt = frame_cnt_++;
  int written = 0;
  for (int start = 0; start < slots_; start += per_packet_, ++written) {
    const int m = std::min(per_packet_, slots_ - start);
    if (static_cast<std::size_t>(written) >= packets->size()) packets->emplace_back();
    std::vector<std::uint8_t>& b = (*packets)[static_cast<std::size_t>(written)];
    const std::size_t size = livox::kHeaderBytes + static_cast<std::size_t>(m) * static_cast<std::size_t>(bytes);
    b.assign(size, 0);
    std::uint8_t* p = b.data();
    p[0] = 0;  // version
    writeLe<std::uint16_t>(p + 1, static_cast<std::uint16_t>(size));
    writeLe<std::uint16_t>(p + 3, static_cast<std::uint16_t>(std::min<std::int64_t>(65535, std::int64_t{m} * interval_units_)));
    writeLe<std::uint16_t>(p + 5, static_cast<std::uint16_t>(m));
    writeLe<std::uint16_t>(p + 7, static_cast<std::uint16_t>(written));
    p[9] = frame_cnt;
    p[10] = static_cast<std::uint8_t>(type_);
    p[11] = 0;  // time since power-on
    writeLe<std::uint64_t>(p + 28, static_cast<std::uint64_t>(t_first_ns + std::int64_t{start} * slot_ns_));
    std::uint8_t* q = p + livox::kHeaderBytes;
    for (int s = start; s < start + m; ++s, q += bytes) {
      const std::int32_t* r = &raw_[3 * static_cast<std::size_t>(s)];
      if (type_ == livox::DataType::kCartesianHigh) {
        for (int k = 0; k < 3; ++k) writeLe<std::int32_t>(q + 4 * k, r[k]);
      } else {
        for (int k = 0; k < 3; ++k) writeLe<std::int16_t>(q + 2 * k, static_cast<std::int16_t>(r[k]));
      }
      // reflectivity and tag stay 0 (not simulated; high confidence)
    }
    writeLe<std::uint32_t>(p + 24, livox::crc32(p + 28, size - 28));
  }
  return written;
}

}  // namespace dapcf
