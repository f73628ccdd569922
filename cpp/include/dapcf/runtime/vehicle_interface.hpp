#pragma once
// The vehicle behind one interface (issue 7): the built-in simulator, or a flight controller
// over MAVLink (issue 9). The vehicle loop calls step() at the physics/IO rate; it returns the
// sensor samples that arrived and, when the vehicle is simulated, the ground truth.
#include <cstdint>

#include "dapcf/core/status.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/sim/collision.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/sensors.hpp"
#include "dapcf/sim/simulator.hpp"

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
};

}  // namespace dapcf
