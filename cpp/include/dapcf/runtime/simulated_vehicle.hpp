#pragma once
// The built-in simulator as a VehicleInterface: rigid body + motors (Simulator), the
// narrow-space aerodynamics of the world (AerodynamicEffect), optional extra effects,
// LiDAR and collision checking against the world geometry.
#include <memory>
#include <vector>

#include "dapcf/runtime/vehicle_interface.hpp"
#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/collision.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

struct SimulatedVehicleParams {
  SimulatorParams simulator;
  AeroParams aero;
  bool aero_enabled = true;
  LidarParams lidar;
  bool lidar_enabled = true;
  CollisionParams collision;
  void validate() const;
};

class SimulatedVehicle final : public VehicleInterface {
 public:
  SimulatedVehicle(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                   const SimulatedVehicleParams& params, const VehicleState& initial);

  // Extra effects (injected pushes, wind) on top of the world's aerodynamics.
  void addEffect(std::shared_ptr<ExternalEffect> effect);

  void reset(std::uint64_t seed) override;
  Status sendRotorCommand(const RotorCommand& cmd) noexcept override;
  Status step(double t_s, VehicleFeedback* out) noexcept override;
  const LidarScan& lastScan() const override { return scan_; }

  const Simulator& simulator() const { return sim_; }
  const World& world() const { return *world_; }

 private:
  std::shared_ptr<const World> world_;
  SimulatedVehicleParams p_;
  Simulator sim_;
  std::shared_ptr<AerodynamicEffect> aero_;
  std::unique_ptr<Lidar> lidar_;
  CollisionChecker collision_;
  VehicleState initial_;
  LidarScan scan_;
};

}  // namespace dapcf
