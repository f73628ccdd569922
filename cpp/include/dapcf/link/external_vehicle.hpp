#pragma once
// A vehicle outside this process: a flight controller reached over MAVLink
// (python/dapcf/link.py), or the simulated MAVLink vehicle `python -m dapcf.vehicle`.
//
// Two sides, two threads:
//  - producer (the link's receive thread): pushes IMU, rotor-speed, odometry samples and LiDAR
//    scans as they arrive, stamped on the host's monotonic clock (CLOCK_MONOTONIC seconds, what
//    Python's time.monotonic() returns) after the link has mapped the vehicle's boot time onto
//    it with TIMESYNC. Pushes are thread-safe, bounded and allocate nothing.
//  - consumer (the FlightSystem's vehicle loop, 1 kHz): sendRotorCommand() stores the latest
//    rotor command with a sequence number the link's send thread waits on; step(t) hands over
//    what arrived since the previous step, restamped into flight time t (seconds since the
//    executor's start).
// There is no ground truth (has_truth = false). When the link goes quiet nothing is delivered
// and the stamps of the last samples age: the FlightSystem's watchdogs see it (imu_timeout_s,
// odometry_timeout_s, rotor_speed_timeout_s) exactly as they would with a silent sensor.
//
// Frames and units are DESIGN §2 (world ENU z up, body FLU, quaternion [w,x,y,z] body→world,
// thrust in N, rotor speed in rpm); the NED/FRD conversion is the link's job.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>

#include "dapcf/runtime/mailbox.hpp"
#include "dapcf/runtime/vehicle_interface.hpp"

namespace dapcf {

struct ExternalVehicleParams {
  int imu_queue_capacity = 256;          // samples held between two vehicle steps (≥ 1)
  int rotor_speed_queue_capacity = 128;
  int odometry_queue_capacity = 32;
  int max_scan_points = 8192;            // capacity of a pushed LiDAR scan (points)
  Vec3 lidar_mount_position_B = Vec3(0.0, 0.0, 0.05);  // the LiDAR's origin in the body frame
  // Samples stamped more than this after the current flight time are rejected (a broken time
  // synchronisation must not deliver samples "from the future" to the observers) [s].
  double max_future_stamp_s = 0.05;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("imu_queue_capacity", &ExternalVehicleParams::imu_queue_capacity, "samples held between two vehicle steps (≥ 1)");
    v.field("rotor_speed_queue_capacity", &ExternalVehicleParams::rotor_speed_queue_capacity, "rotor-speed samples held between two vehicle steps (≥ 1)");
    v.field("odometry_queue_capacity", &ExternalVehicleParams::odometry_queue_capacity, "odometry samples held between two vehicle steps (≥ 1)");
    v.field("max_scan_points", &ExternalVehicleParams::max_scan_points, "capacity of a pushed LiDAR scan (points)");
    v.field("lidar_mount_position_B", &ExternalVehicleParams::lidar_mount_position_B, "the LiDAR's origin in the body frame");
    v.field("max_future_stamp_s", &ExternalVehicleParams::max_future_stamp_s, "Samples stamped more than this after the current flight time are rejected (a broken time synchronisation must not deliver samples \"from the future\" to the observers) [s].");
  }
  void validate() const;
};

// Counters, all since reset(); read from any thread.
struct ExternalVehicleStats {
  std::uint64_t imu_pushed = 0, rotor_speed_pushed = 0, odometry_pushed = 0, scans_pushed = 0;
  std::uint64_t rejected_nonfinite = 0;  // pushes with a non-finite field
  std::uint64_t rejected_future = 0;     // samples stamped after t + max_future_stamp_s
  std::uint64_t dropped_full = 0;        // oldest samples overwritten (consumer too slow)
  std::uint64_t commands = 0;            // distinct rotor commands stored (= latest sequence)
  double epoch_monotonic_s = kNaN;       // host monotonic time of flight time 0
};

class ExternalVehicle final : public VehicleInterface {
 public:
  // Host monotonic clock in seconds; steady_clock by default, injectable for tests.
  using MonotonicClock = std::function<double()>;
  static double steadySeconds();

  explicit ExternalVehicle(const ExternalVehicleParams& params = {}, MonotonicClock clock = &steadySeconds);

  // ---- producer side (link thread) -----------------------------------------------------------
  // t_s of every sample: host monotonic seconds. Return false when the sample was rejected
  // (non-finite) or displaced an older one (queue full).
  bool pushImu(const ImuSample& s) noexcept;
  bool pushRotorSpeed(const RotorSpeedSample& s) noexcept;
  bool pushOdometry(const OdometrySample& s) noexcept;
  // points_B: 3×N body-frame points (N ≤ max_scan_points, the rest is cut).
  bool pushScan(double t_s, const Eigen::Ref<const Eigen::Matrix3Xd>& points_B) noexcept;
  // A frame with a time per point (Livox SDK2): points, ranges, point_t_s, t_s (host monotonic)
  // and origin_B are taken as they are (the first max_scan_points points).
  bool pushScan(const LidarScan& scan) noexcept;
  // The vehicle reported a collision (its own record): the next step reports the contact.
  void reportCollision() noexcept { collided_.store(true); }
  // The vehicle reported a floor contact at speed_m_s within its touchdown limits: the next step
  // reports a contact with the floor's normal (0, 0, 1) and that speed.
  void reportTouchdown(double speed_m_s) noexcept {
    touchdown_speed_.store(speed_m_s);
    touched_down_.store(true);
  }

  // ---- command side (link thread) ------------------------------------------------------------
  // The latest rotor command and its sequence number (0: none yet).
  std::uint64_t latestCommand(RotorCommand* out) const;
  // Blocks until a command newer than after_seq is stored or timeout_s passes; returns the
  // latest sequence number (== after_seq on timeout) and the command.
  std::uint64_t waitCommand(std::uint64_t after_seq, double timeout_s, RotorCommand* out) const;
  // Host monotonic time of flight time t (NaN before the first step).
  double monotonicFromFlightTime(double t_s) const;
  ExternalVehicleStats stats() const;

  // ---- VehicleInterface (vehicle loop) -------------------------------------------------------
  void reset(std::uint64_t seed) override;
  Status sendRotorCommand(const RotorCommand& cmd) noexcept override;
  Status step(double t_s, VehicleFeedback* out) noexcept override;
  const LidarScan& lastScan() const override { return scan_; }
  int maxScanPoints() const override { return p_.max_scan_points; }
  const ExternalVehicleParams& params() const { return p_; }

 private:
  ExternalVehicleParams p_;
  MonotonicClock clock_;
  SampleQueue<ImuSample> imu_;
  SampleQueue<RotorSpeedSample> rpm_;
  SampleQueue<OdometrySample> odom_;

  // Scan hand-over: the producer fills pending_ under scan_m_, step() swaps it with scan_.
  std::mutex scan_m_;
  LidarScan pending_;
  bool pending_fresh_ = false;
  LidarScan scan_;

  mutable std::mutex cmd_m_;
  mutable std::condition_variable cmd_cv_;
  RotorCommand cmd_;
  std::uint64_t cmd_seq_ = 0;

  std::atomic<bool> collided_{false};
  std::atomic<bool> touched_down_{false};
  std::atomic<double> touchdown_speed_{kNaN};
  std::atomic<double> epoch_{kNaN};  // min over steps of (monotonic now − t): flight time 0
  std::atomic<double> flight_t_{kNaN};
  std::atomic<std::uint64_t> imu_n_{0}, rpm_n_{0}, odom_n_{0}, scan_n_{0};
  std::atomic<std::uint64_t> bad_n_{0}, future_n_{0}, full_n_{0};
};

}  // namespace dapcf
