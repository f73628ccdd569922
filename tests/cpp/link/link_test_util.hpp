#pragma once
// Both ends of the MAVLink link on loopback: the simulated vehicle (hovering before the straight
// test tunnel) and a companion link feeding an ExternalVehicle.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <poll.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "dapcf/link/companion_link.hpp"
#include "dapcf/link/mavlink_sim_vehicle.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf::test {

inline SigningKey keyOf(std::uint8_t seed) {
  SigningKey k;
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(seed * 31 + i * 7 + 1);
  return k;
}

inline void sleepS(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

// Polls cond every millisecond for up to timeout_s.
inline bool eventually(double timeout_s, const std::function<bool()>& cond) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    sleepS(0.001);
  }
  return cond();
}

struct SimVehicleEnd {
  explicit SimVehicleEnd(std::optional<SigningKey> key, MavlinkSimVehicleParams p = {}) {
    auto world = std::make_shared<World>(TunnelSpec{});
    VehicleParams vp;
    const Vec3 start(-0.6, 0.0, 0.3);
    SimulatedVehicleParams sp;
    sp.lidar_enabled = true;
    sim = std::make_shared<SimulatedVehicle>(world, vp, sp, VehicleState::hover(start, vp.hoverThrustPerRotorN()));
    p.port = 0;
    p.hold_p_W = start;
    p.ground_z_m = 0.0;
    vehicle = std::make_unique<MavlinkSimVehicle>(p, vp, key, sim, 1);
  }
  std::shared_ptr<SimulatedVehicle> sim;
  std::unique_ptr<MavlinkSimVehicle> vehicle;
};

struct CompanionEnd {
  CompanionEnd(int vehicle_port, std::optional<SigningKey> key, CompanionLinkParams p = {}) {
    p.vehicle_port = vehicle_port;
    external = std::make_shared<ExternalVehicle>();
    link = std::make_unique<CompanionLink>(p, VehicleParams{}, key, external);
  }
  // Starts the link and waits for the vehicle's signed heartbeat and session (DPC_BOOT): only
  // then do its rotor commands carry the vehicle's session.
  bool bind(double timeout_s = 3.0) {
    link->start();
    return link->waitHeartbeat(timeout_s);
  }
  std::shared_ptr<ExternalVehicle> external;
  std::unique_ptr<CompanionLink> link;
};

// A plain UDP socket on 127.0.0.1 (attacker, or a fake vehicle capturing what the link sends).
class RawSocket {
 public:
  RawSocket() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    timeval tv{0, 200000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawSocket() { ::close(fd_); }
  int port() const { return port_; }
  int fd() const { return fd_; }
  void sendTo(int port, const std::vector<std::uint8_t>& data) const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    ::sendto(fd_, data.data(), data.size(), 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
  }
  // The next datagram whose first byte is `magic` and whose MAVLink 2 message id is msgid.
  std::vector<std::uint8_t> receiveMessage(std::uint32_t msgid) const {
    std::vector<std::uint8_t> buf(2048);
    for (int i = 0; i < 200; ++i) {
      const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
      if (n < 12) continue;
      const std::uint32_t id = buf[7] | (buf[8] << 8) | (buf[9] << 16);
      if (buf[0] == 0xFD && id == msgid) return {buf.begin(), buf.begin() + n};
    }
    return {};
  }

 private:
  int fd_ = -1;
  int port_ = 0;
};

// A man in the middle on loopback: the companion talks to port(), which passes the vehicle's
// datagrams to the companion and records (and, while forwarding, passes on) the companion's.
class UdpRelay {
 public:
  explicit UdpRelay(int vehicle_port) : vehicle_port_(vehicle_port) {
    th_ = std::thread([this] { loop(); });
  }
  ~UdpRelay() {
    running_ = false;
    th_.join();
  }
  int port() const { return sock_.port(); }
  void setForwarding(bool on) { forward_ = on; }
  std::vector<std::vector<std::uint8_t>> recorded() const {
    std::lock_guard<std::mutex> lock(m_);
    return recorded_;
  }

 private:
  void loop() {
    std::vector<std::uint8_t> buf(65536);
    while (running_) {
      sockaddr_in from{};
      socklen_t len = sizeof from;
      const ssize_t n = ::recvfrom(sock_.fd(), buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
      if (n <= 0) continue;
      const std::vector<std::uint8_t> d(buf.begin(), buf.begin() + n);
      const int src = ntohs(from.sin_port);
      if (src == vehicle_port_) {
        if (companion_port_ > 0) sock_.sendTo(companion_port_, d);
        continue;
      }
      companion_port_ = src;
      {
        std::lock_guard<std::mutex> lock(m_);
        recorded_.push_back(d);
      }
      if (forward_) sock_.sendTo(vehicle_port_, d);
    }
  }
  RawSocket sock_;
  int vehicle_port_, companion_port_ = 0;
  std::atomic<bool> running_{true}, forward_{true};
  mutable std::mutex m_;
  std::vector<std::vector<std::uint8_t>> recorded_;
  std::thread th_;
};

}  // namespace dapcf::test
