#pragma once
// The flying system (DESIGN §1): every component composed into fixed-rate loops on
// their own threads, exchanging latest-value mailboxes:
//   vehicle I/O + physics  1 kHz   sensors → queues, rotor command → vehicle, LiDAR scans
//   observers + inner INDI 500 Hz  f̂_ext, τ̂_ext, d, d̂_p; state estimate; rotor commands
//   MDNMPC                 100 Hz  rate command (ω_d, ω̇_d, T) from the active trajectory
//   disturbance risk       100 Hz  v_max(t) from d̂_p (or a fixed speed)
//   supervisor             100 Hz  the Supervisor's decision applied, telemetry
//   planner                10 Hz   plan / re-time / replan on the OctoMap distance field
//   LiDAR (simulated)      10 Hz   ray casts from the true pose, off the 1 kHz physics loop;
//                                  each point deskewed by the estimated pose at its own time
//   mapping                LiDAR rate  scans → OctoMap + dynamicEDT3D
// The runtime and the link above it are the only layers with threads and clocks (executor.hpp);
// components get time as an argument. Lockstep runs are bit-reproducible for a seed.
#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "dapcf/runtime/flight_metrics.hpp"
#include "dapcf/runtime/flight_params.hpp"
#include "dapcf/runtime/flight_site.hpp"
#include "dapcf/runtime/recorder.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"
#include "dapcf/runtime/supervisor.hpp"

namespace dapcf {

struct FlightChannels;
struct FlightLoopState;
struct ChannelContext;
struct RateMsg;

class FlightSystem {
 public:
  // A tunnel mission through the simulated `world`, or (MissionKind::kTrajectory) a user
  // trajectory given by setTrajectory(). Throws ConfigError for bad parameters.
  FlightSystem(std::shared_ptr<const World> world, const FlightParams& params);
  // Flies `vehicle` (e.g. a flight controller over MAVLink) instead of the built-in simulator at
  // `site`. Such a vehicle has no ground truth.
  FlightSystem(const FlightSite& site, const FlightParams& params, std::shared_ptr<VehicleInterface> vehicle);
  // The same, with the site taken from a world's corridor and bounds.
  FlightSystem(std::shared_ptr<const World> world, const FlightParams& params,
               std::shared_ptr<VehicleInterface> vehicle);
  ~FlightSystem();

  // For MissionKind::kTrajectory: the trajectory to follow (absolute times from 0) and the
  // initial hover position (the trajectory's first point when omitted).
  void setTrajectory(const PolynomialTrajectory& trajectory);
  // Extra simulated effects on top of the world (pushes, wind).
  void addEffect(std::shared_ptr<ExternalEffect> effect);

  // Runs the whole mission; blocks. Always returns a summary (a failed flight included).
  FlightSummary run();
  // Non-blocking variant: start() runs the mission on a background thread; finished() tells
  // when it is over; wait() joins and returns the summary.
  void start();
  bool finished() const { return finished_.load(); }
  FlightSummary wait();
  void requestStop() { stop_requested_.store(true); }

  Recorder& recorder() { return recorder_; }
  const FlightParams& params() const { return p_; }
  const MissionGeometry& geometry() const { return geometry_; }
  const FlightSite& site() const { return site_; }
  // Occupied voxel centres of the current map (for logs); takes the map lock.
  std::vector<Vec3> mapPoints() const;

 private:
  void build();
  void addLoops();
  void vehicleStep(double t);
  void drainSensors();
  void innerStep(double t);
  void mpcStep(double t);
  void buildControllers();
  void baselineStep(double t, const VehicleState& state, const FlatOutput& ref, RateMsg* msg);
  DisturbanceEstimate integralForce(double t, const VehicleState& state, const FlatOutput& ref);
  void riskStep(double t);
  void supervisorStep(double t);
  void plannerStep(double t);
  void mappingStep(double t);
  void lidarStep(double t);
  void publishScan(const LidarScan& scan);
  bool lidarBlackout(double t) const;  // the injected LiDAR fault (FaultParams)
  void learnAccelBias(const OdometrySample& m);  // inner loop: the emergency's dead-reckoning bias
  void publishPoses(double t, const StateEstimate& est);
  ChannelContext channelContext() const;
  FlightSummary summarize(const std::string& failure);

  std::shared_ptr<const World> world_;  // simulated flights only
  FlightSite site_;
  FlightParams p_;
  std::shared_ptr<VehicleInterface> external_vehicle_;
  MissionGeometry geometry_;
  PolynomialTrajectory user_trajectory_;
  std::vector<std::shared_ptr<ExternalEffect>> extra_effects_;
  Recorder recorder_;
  std::unique_ptr<FlightChannels> ch_;
  std::unique_ptr<FlightLoopState> s_;
  std::unique_ptr<Executor> exec_;
  std::thread bg_;
  std::atomic<bool> finished_{false};
  std::atomic<bool> stop_requested_{false};
  FlightSummary result_;
  std::exception_ptr bg_error_;
};

}  // namespace dapcf
