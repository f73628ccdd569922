#pragma once
// Private to the runtime layer: the one adapter around the MAVLink C library generated at build
// time (cmake/DapcfMavlink.cmake). A UDP socket plus the library's framing, CRC and MAVLink 2
// signing (mavlink_signing_t, mavlink_signing_streams_t); each datagram is framed on its own so
// a truncated or corrupt one is counted and dropped without desynchronising the next.
#include <netinet/in.h>

#include <atomic>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <ardupilotmega/mavlink.h>

#include "dapcf/link/link_protocol.hpp"

namespace dapcf::wire {

struct Address {
  sockaddr_in sa{};
  bool operator==(const Address& o) const {
    return sa.sin_addr.s_addr == o.sa.sin_addr.s_addr && sa.sin_port == o.sa.sin_port;
  }
  bool operator!=(const Address& o) const { return !(*this == o); }
  int port() const { return ntohs(sa.sin_port); }
};

// host: dotted IPv4 ("127.0.0.1", "0.0.0.0" = any); throws ConfigError(field) on a bad address.
Address makeAddress(const std::string& field, const std::string& host, int port);

struct EndpointParams {
  std::string bind_host = "127.0.0.1";
  int bind_port = 0;                      // 0: any free port
  std::optional<SigningKey> key;          // none: no signing, anything accepted
  std::uint8_t sysid = 0, compid = 0;
  bool accept_unsigned = false;           // with a key: still accept unsigned packets
  std::vector<std::uint32_t> unsigned_ids;  // with a key: message ids accepted unsigned
  int receive_buffer_bytes = 1 << 20;
};

class Endpoint {
 public:
  explicit Endpoint(const EndpointParams& p);
  ~Endpoint();
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  int fd() const { return fd_; }
  int localPort() const { return local_.port(); }
  bool signing() const { return signing_on_.load(); }

  // Installs a new signing key (none: signing off), as ArduPilot's load_signing_key does after
  // SETUP_SIGNING: incoming frames are checked with it from the next packet on, outgoing ones
  // signed with it, starting at `timestamp` (10 µs since 2015). The rx side is only touched by
  // the receive thread, so it must be called from there (between packets, e.g. from decode's
  // callback) or before the receive thread starts.
  void setKey(const std::optional<SigningKey>& key, std::uint64_t timestamp);

  // One datagram, non-blocking: its size (0: nothing waiting).
  std::size_t receive(std::uint8_t* buf, std::size_t cap, Address* from);

  // Frames one datagram; calls on(const mavlink_message_t&) for every accepted packet. Only
  // the receive thread calls it.
  template <typename F>
  void decode(const std::uint8_t* data, std::size_t n, F&& on) {
    ++c_.rx_datagrams;
    bool junk = false;
    for (std::size_t i = 0; i < n; ++i) {
      const auto before = rx_.status.parse_state;
      const std::uint8_t r = mavlink_frame_char_buffer(&rx_buf_, &rx_.status, data[i], &msg_, &msg_status_);
      const auto after = rx_.status.parse_state;
      const bool idle_before = before == MAVLINK_PARSE_STATE_IDLE || before == MAVLINK_PARSE_STATE_UNINIT;
      if (r == MAVLINK_FRAMING_OK) {
        ++c_.rx_packets;
        on(static_cast<const mavlink_message_t&>(msg_));
      } else if (r == MAVLINK_FRAMING_BAD_CRC) {
        if (mavlink_get_msg_entry(msg_.msgid) == nullptr)
          ++c_.unknown;
        else
          ++c_.malformed;
      } else if (r == MAVLINK_FRAMING_BAD_SIGNATURE) {
        if (msg_.incompat_flags & MAVLINK_IFLAG_SIGNED)
          ++c_.rejected_signature;
        else
          ++c_.rejected_unsigned;
      } else if (idle_before && after == MAVLINK_PARSE_STATE_IDLE) {
        junk = true;  // a byte outside any packet
      } else if (!idle_before && after == MAVLINK_PARSE_STATE_IDLE) {
        junk = true;  // header the library refused (length, incompatibility flags)
      }
    }
    if (rx_.status.parse_state != MAVLINK_PARSE_STATE_IDLE && rx_.status.parse_state != MAVLINK_PARSE_STATE_UNINIT) {
      ++c_.truncated;
      rx_.status.parse_state = MAVLINK_PARSE_STATE_IDLE;  // the next datagram starts afresh
    }
    if (junk) ++c_.malformed;
  }

  // Packs under the transmit lock (sequence number, signature timestamp) and sends:
  // pack(sysid, compid, mavlink_status_t*, mavlink_message_t*). Thread-safe.
  template <typename Pack>
  bool send(const Address& to, Pack&& pack) {
    if (!tx_enabled_.load(std::memory_order_relaxed)) return false;
    std::lock_guard<std::mutex> lock(tx_m_);
    if (tx_.signing) refreshSigningTime();
    mavlink_message_t m;
    pack(p_.sysid, p_.compid, &tx_status_, &m);
    std::uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    const std::uint16_t len = mavlink_msg_to_send_buffer(buf, &m);
    return sendRaw(to, buf, len);
  }
  bool sendRaw(const Address& to, const std::uint8_t* data, std::size_t n);
  // Tests: silence every transmission (a link that stops sending).
  void setTransmitEnabled(bool on) { tx_enabled_.store(on); }

  LinkCounters counters() const;
  void countForeign() { ++c_.foreign; }

 private:
  struct RxState {  // standard layout: the library's callback gets &status, we recover this
    mavlink_status_t status;
    const Endpoint* self;
  };
  static bool acceptUnsigned(const mavlink_status_t* status, uint32_t msgid);
  void refreshSigningTime();

  EndpointParams p_;
  int fd_ = -1;
  Address local_;
  RxState rx_{};
  mavlink_message_t rx_buf_{}, msg_{};
  mavlink_status_t msg_status_{};
  mavlink_signing_t rx_signing_{};
  mavlink_signing_streams_t rx_streams_{};

  std::mutex tx_m_;
  struct {
    bool signing = false;
  } tx_;
  mavlink_status_t tx_status_{};
  mavlink_signing_t tx_signing_{};
  std::atomic<bool> tx_enabled_{true};
  std::atomic<bool> signing_on_{false};

  struct Counters {
    std::atomic<std::uint64_t> rx_datagrams{0}, rx_packets{0}, malformed{0}, truncated{0}, rejected_signature{0},
        rejected_unsigned{0}, unknown{0}, foreign{0}, tx_packets{0}, tx_errors{0};
  } c_;
};

// MAVLink 2 signing timestamp now: 10 µs units since 2015-01-01 (wall clock).
std::uint64_t signingTimestampNow();

}  // namespace dapcf::wire
