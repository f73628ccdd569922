#pragma once
// The vehicle behind one interface: the built-in simulator, or a flight controller over
// MAVLink. The vehicle loop calls step() at the physics/IO rate; it returns the sensor samples
// that arrived and, when the vehicle is simulated, the ground truth. Only message types from
// the model layer cross it, so the flight system needs no simulator to fly a real vehicle.
#include <cstdint>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"

namespace dapcf {

struct VehicleFeedback {
  SensorOutputs sensors;
  bool has_scan = false;           // a new LiDAR scan is in lastScan()
  // Ground truth, simulated vehicles only.
  bool has_truth = false;
  VehicleState truth;
  TrueDisturbance disturbance;
  double clearance_m = kNaN;       // collision body to the nearest surface
  bool collided = false;
  CollisionReport contact;
};

class VehicleInterface {
 public:
  virtual ~VehicleInterface() = default;
  virtual void reset(std::uint64_t seed) = 0;
  virtual Status sendRotorCommand(const RotorCommand& cmd) noexcept = 0;
  // Advances to t_s (one IO period) and reports what arrived.
  virtual Status step(double t_s, VehicleFeedback* out) noexcept = 0;
  // Latest LiDAR scan, body frame (valid after has_scan).
  virtual const LidarScan& lastScan() const = 0;
  // The most points a scan can hold (the flight system sizes its buffers once).
  virtual int maxScanPoints() const = 0;
  // A vehicle whose scans the runtime takes on a loop of its own (a simulated LiDAR: its ray
  // casts take milliseconds, far more than an IO period) reports that loop's rate (> 0) and
  // fills a scan from the state at t_s; other vehicles deliver scans through step().
  virtual double scanLoopRateHz() const { return 0.0; }
  virtual Status scanAt(double /*t_s*/, const VehicleState& /*truth*/, LidarScan* /*out*/) noexcept {
    return Status::kNotReady;
  }
};

}  // namespace dapcf
