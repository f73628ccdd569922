#include "dapcf/link/link_protocol.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "dapcf/core/quaternion.hpp"

namespace dapcf {

Vec3 enuToNed(const Vec3& v) { return Vec3(v.y(), v.x(), -v.z()); }
Vec3 fluToFrd(const Vec3& v) { return Vec3(v.x(), -v.y(), -v.z()); }

Vec4 quatFluEnuToFrdNed(const Vec4& q) {
  static const Vec4 q_ned_enu(0.0, std::sqrt(0.5), std::sqrt(0.5), 0.0);  // π about (x+y)/√2
  static const Vec4 q_flu_frd(0.0, 1.0, 0.0, 0.0);                         // π about x
  const Vec4 r = quatMultiply(quatMultiply(q_ned_enu, q), q_flu_frd);
  return r(0) < 0.0 ? Vec4(-r) : r;
}

Vec3 eulerZyx(const Vec4& q) {
  const double w = q(0), x = q(1), y = q(2), z = q(3);
  return Vec3(std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
              std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0)),
              std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)));
}

std::int64_t monotonicNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

TimeSync::TimeSync(int window) : samples_(static_cast<std::size_t>(std::max(1, window))), window_(std::max(1, window)) {}

void TimeSync::add(std::int64_t tc1_ns, std::int64_t ts1_ns, std::int64_t now_ns) {
  const std::int64_t rtt = now_ns - ts1_ns;
  if (rtt < 0 || tc1_ns <= 0) return;
  // (ts1 + now) / 2 without overflow: the host time the vehicle most likely stamped tc1.
  samples_[static_cast<std::size_t>(next_)] = {rtt, tc1_ns - (ts1_ns + rtt / 2)};
  next_ = (next_ + 1) % window_;
  count_ = std::min(count_ + 1, window_);
  auto best = std::min_element(samples_.begin(), samples_.begin() + count_);
  rtt_ns_ = best->first;
  offset_ns_ = best->second;
}

double TimeSync::toHostSeconds(std::int64_t vehicle_ns, std::int64_t arrival_ns) const {
  if (count_ == 0) return static_cast<double>(arrival_ns) * 1e-9;
  return static_cast<double>(vehicle_ns - offset_ns_) * 1e-9;
}

namespace {

void hmacTag(const SigningKey& key, const std::uint8_t* body, std::size_t n, std::uint8_t tag[link::kScanTagBytes]) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), body, n, md, &len);
  std::memcpy(tag, md, link::kScanTagBytes);
}

}  // namespace

bool packScan(const std::optional<SigningKey>& key, std::uint32_t seq, double t_boot_s,
              const Eigen::Ref<const Eigen::Matrix3Xd>& points_B, std::vector<std::uint8_t>* out,
              std::size_t max_bytes) {
  const auto n = static_cast<std::size_t>(points_B.cols());
  const std::size_t body = link::kScanHeaderBytes + 12 * n;
  if (body + link::kScanTagBytes > max_bytes) return false;
  out->resize(body + link::kScanTagBytes);
  std::uint8_t* p = out->data();
  const auto count = static_cast<std::uint32_t>(n);
  std::memcpy(p, "DPCL", 4);  // little-endian fields, as struct "<4sIdI"
  std::memcpy(p + 4, &seq, 4);
  std::memcpy(p + 8, &t_boot_s, 8);
  std::memcpy(p + 16, &count, 4);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const auto f = static_cast<float>(points_B(k, static_cast<Eigen::Index>(i)));
      std::memcpy(p + link::kScanHeaderBytes + 12 * i + 4 * k, &f, 4);
    }
  if (key)
    hmacTag(*key, p, body, p + body);
  else
    std::memset(p + body, 0, link::kScanTagBytes);
  return true;
}

bool unpackScan(const std::optional<SigningKey>& key, const std::uint8_t* data, std::size_t n, bool allow_bad_tag,
                ScanHeader* header, Eigen::Matrix3Xd* points_B) {
  if (n < link::kScanHeaderBytes + link::kScanTagBytes || std::memcmp(data, "DPCL", 4) != 0) return false;
  ScanHeader h;
  std::memcpy(&h.seq, data + 4, 4);
  std::memcpy(&h.t_boot_s, data + 8, 8);
  std::memcpy(&h.count, data + 16, 4);
  const std::size_t body = link::kScanHeaderBytes + 12 * static_cast<std::size_t>(h.count);
  if (n != body + link::kScanTagBytes || !std::isfinite(h.t_boot_s)) return false;
  if (key && !allow_bad_tag) {
    std::uint8_t tag[link::kScanTagBytes];
    hmacTag(*key, data, body, tag);
    if (CRYPTO_memcmp(tag, data + body, link::kScanTagBytes) != 0) return false;
  }
  if (points_B->cols() < static_cast<Eigen::Index>(h.count)) points_B->resize(3, h.count);
  for (std::uint32_t i = 0; i < h.count; ++i)
    for (int k = 0; k < 3; ++k) {
      float f;
      std::memcpy(&f, data + link::kScanHeaderBytes + 12 * i + 4 * k, 4);
      if (!std::isfinite(f)) return false;
      (*points_B)(k, i) = f;
    }
  *header = h;
  return true;
}

}  // namespace dapcf
