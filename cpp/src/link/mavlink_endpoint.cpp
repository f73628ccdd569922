#include "mavlink_endpoint.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "dapcf/core/error.hpp"

namespace dapcf::wire {

Address makeAddress(const std::string& field, const std::string& host, int port) {
  if (port < 0 || port > 65535) throw ConfigError(field, "port must be in [0, 65535], got " + std::to_string(port));
  Address a;
  a.sa.sin_family = AF_INET;
  a.sa.sin_port = htons(static_cast<std::uint16_t>(port));
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  if (inet_pton(AF_INET, h.c_str(), &a.sa.sin_addr) != 1)
    throw ConfigError(field, "not an IPv4 address: '" + host + "'");
  return a;
}

std::uint64_t signingTimestampNow() {
  using namespace std::chrono;
  constexpr std::int64_t kEpoch2015_s = 1420070400;
  const auto us = duration_cast<microseconds>(system_clock::now().time_since_epoch()).count();
  return static_cast<std::uint64_t>((us - kEpoch2015_s * 1000000) / 10);
}

Endpoint::Endpoint(const EndpointParams& p) : p_(p) {
  const Address bind = makeAddress("bind", p.bind_host, p.bind_port);
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw ConfigError("socket", std::strerror(errno));
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &p.receive_buffer_bytes, sizeof(int));
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&bind.sa), sizeof(bind.sa)) != 0) {
    const int e = errno;
    ::close(fd_);
    throw ConfigError("bind", p.bind_host + ":" + std::to_string(p.bind_port) + ": " + std::strerror(e));
  }
  socklen_t len = sizeof(local_.sa);
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&local_.sa), &len);

  rx_.self = this;
  rx_.status.parse_state = MAVLINK_PARSE_STATE_IDLE;
  setKey(p_.key, signingTimestampNow());
}

void Endpoint::setKey(const std::optional<SigningKey>& key, std::uint64_t timestamp) {
  if (key) {
    for (auto* s : {&rx_signing_}) {
      std::memcpy(s->secret_key, key->data(), 32);
      s->link_id = 0;
      s->timestamp = timestamp;
      s->accept_unsigned_callback = &Endpoint::acceptUnsigned;
    }
    rx_.status.signing = &rx_signing_;
    rx_.status.signing_streams = &rx_streams_;
  } else {
    rx_.status.signing = nullptr;
    rx_.status.signing_streams = nullptr;
  }
  std::lock_guard<std::mutex> lock(tx_m_);
  p_.key = key;
  if (key) {
    std::memcpy(tx_signing_.secret_key, key->data(), 32);
    tx_signing_.link_id = 0;
    tx_signing_.timestamp = timestamp;
    tx_signing_.accept_unsigned_callback = &Endpoint::acceptUnsigned;
    tx_signing_.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    tx_status_.signing = &tx_signing_;
  } else {
    tx_status_.signing = nullptr;
  }
  tx_.signing = key.has_value();
  signing_on_.store(key.has_value());
}

Endpoint::~Endpoint() {
  if (fd_ >= 0) ::close(fd_);
}

bool Endpoint::acceptUnsigned(const mavlink_status_t* status, uint32_t msgid) {
  // The library passes our RxState::status (first member of a standard-layout struct).
  const Endpoint* self = reinterpret_cast<const RxState*>(status)->self;
  if (self->p_.accept_unsigned) return true;
  const auto& ids = self->p_.unsigned_ids;
  return std::find(ids.begin(), ids.end(), msgid) != ids.end();
}

void Endpoint::refreshSigningTime() {
  // The library advances the timestamp by one per packet; keep it near the wall clock too so a
  // restarted peer's fresh stream is not taken for a replay.
  tx_signing_.timestamp = std::max(tx_signing_.timestamp, signingTimestampNow());
}

std::size_t Endpoint::receive(std::uint8_t* buf, std::size_t cap, Address* from) {
  socklen_t len = sizeof(from->sa);
  const ssize_t n = ::recvfrom(fd_, buf, cap, 0, reinterpret_cast<sockaddr*>(&from->sa), &len);
  return n > 0 ? static_cast<std::size_t>(n) : 0;
}

bool Endpoint::sendRaw(const Address& to, const std::uint8_t* data, std::size_t n) {
  const ssize_t r = ::sendto(fd_, data, n, 0, reinterpret_cast<const sockaddr*>(&to.sa), sizeof(to.sa));
  if (r == static_cast<ssize_t>(n)) {
    ++c_.tx_packets;
    return true;
  }
  ++c_.tx_errors;
  return false;
}

LinkCounters Endpoint::counters() const {
  LinkCounters c;
  c.rx_datagrams = c_.rx_datagrams.load();
  c.rx_packets = c_.rx_packets.load();
  c.malformed = c_.malformed.load();
  c.truncated = c_.truncated.load();
  c.rejected_signature = c_.rejected_signature.load();
  c.rejected_unsigned = c_.rejected_unsigned.load();
  c.unknown = c_.unknown.load();
  c.foreign = c_.foreign.load();
  c.tx_packets = c_.tx_packets.load();
  c.tx_errors = c_.tx_errors.load();
  return c;
}

}  // namespace dapcf::wire
