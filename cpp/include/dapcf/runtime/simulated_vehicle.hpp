#pragma once
// The built-in simulator as a VehicleInterface: rigid body + motors (Simulator), the
// narrow-space aerodynamics of the world (AerodynamicEffect), optional extra effects,
// LiDAR and collision checking against the world geometry. The one place where the runtime
// wires the simulator (DESIGN §3): everything above it sees a VehicleInterface.
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "dapcf/runtime/flight_site.hpp"
#include "dapcf/runtime/vehicle_interface.hpp"
#include "dapcf/sim/aerodynamics.hpp"
#include "dapcf/sim/collision.hpp"
#include "dapcf/sim/lidar.hpp"
#include "dapcf/sim/lio_odometry.hpp"
#include "dapcf/sim/simulator.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

// The site a simulated flight flies: the world's name, corridor and bounds.
FlightSite siteOf(const World& world);
// Throws ConfigError(field) when the box reaches into the world's surfaces (sampled 9³).
void requireClear(const World& world, const Eigen::AlignedBox3d& box, const std::string& field);
// The same for the part of the box that `inside` accepts, sampled every 5 cm.
void requireClearWhere(const World& world, const Eigen::AlignedBox3d& box, const std::function<bool(const Vec3&)>& inside,
                       const std::string& field);

// Where the vehicle's odometry comes from: the sensor suite's truth plus white noise
// (SensorParams::odometry), or the LiDAR-inertial odometry model fed with the LiDAR's frames.
enum class OdometrySource { kTruthNoise = 0, kLio = 1 };

struct SimulatedVehicleParams {
  SimulatorParams simulator;
  AeroParams aero;
  bool aero_enabled = true;
  LidarParams lidar;
  bool lidar_enabled = true;
  CollisionParams collision;
  OdometrySource odometry_source = OdometrySource::kTruthNoise;
  LioOdometryParams lio;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("simulator", &SimulatedVehicleParams::simulator, "rigid body, motors and sensors");
    v.field("aero", &SimulatedVehicleParams::aero, "near-wall aerodynamics of the world");
    v.field("aero_enabled", &SimulatedVehicleParams::aero_enabled, "apply the world's aerodynamics");
    v.field("lidar", &SimulatedVehicleParams::lidar, "the simulated LiDAR");
    v.field("lidar_enabled", &SimulatedVehicleParams::lidar_enabled, "simulate the LiDAR (off: no scans, no map)");
    v.field("collision", &SimulatedVehicleParams::collision, "collision checking against the world");
    v.field("odometry_source", &SimulatedVehicleParams::odometry_source, "truth_noise: the sensor suite's truth plus noise; lio: the LiDAR-inertial odometry model on the LiDAR's frames (needs lidar_enabled)");
    v.field("lio", &SimulatedVehicleParams::lio, "the LiDAR-inertial odometry model (odometry_source lio)");
  }
  void validate() const;
};

// Where the LiDAR is stepped: inside step() (scans reported through has_scan), or by the
// runtime's own LiDAR loop through scanAt().
enum class LidarStepping { kInStep = 0, kOwnLoop = 1 };

class SimulatedVehicle final : public VehicleInterface {
 public:
  SimulatedVehicle(std::shared_ptr<const World> world, const VehicleParams& vehicle,
                   const SimulatedVehicleParams& params, const VehicleState& initial,
                   LidarStepping lidar_stepping = LidarStepping::kInStep);

  // Extra effects (injected pushes, wind) on top of the world's aerodynamics.
  void addEffect(std::shared_ptr<ExternalEffect> effect);

  void reset(std::uint64_t seed) override;
  Status sendRotorCommand(const RotorCommand& cmd) noexcept override;
  Status step(double t_s, VehicleFeedback* out) noexcept override;
  const LidarScan& lastScan() const override { return scan_; }
  int maxScanPoints() const override;
  double scanLoopRateHz() const override;
  // The LiDAR loop's scan from the true state at t_s (kOwnLoop; out sized by maxScanPoints()).
  Status scanAt(double t_s, const VehicleState& truth, LidarScan* out) noexcept override;

  const Simulator& simulator() const { return sim_; }
  const SimulatedVehicleParams& params() const { return p_; }
  const World& world() const { return *world_; }
  // The LIO model (null unless odometry_source is lio); read it between steps only.
  const LioOdometry* lio() const { return lio_.get(); }

 private:
  Status takeScan(double t_s, const VehicleState& truth, LidarScan* out) noexcept;
  void recordTruth() noexcept;

  std::shared_ptr<const World> world_;
  SimulatedVehicleParams p_;
  Simulator sim_;
  std::shared_ptr<AerodynamicEffect> aero_;
  std::unique_ptr<Lidar> lidar_;
  CollisionChecker collision_;
  VehicleState initial_;
  LidarStepping lidar_stepping_;
  LidarScan scan_;
  // True states per physics step over the last LiDAR frame, for the sweeping sensor: written by
  // step(), read by scanAt() on the LiDAR loop (its own thread in real time), hence the lock;
  // scanAt copies its frame's window out and casts its rays unlocked.
  StateHistory history_, window_;
  std::mutex history_m_;
  double next_scan_s_ = 0.0;
  std::unique_ptr<LioOdometry> lio_;
  std::mutex lio_m_;  // frames come in on the LiDAR loop, samples go out through step()
};

}  // namespace dapcf
